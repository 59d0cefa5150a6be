"""analyze: metrics and plots of a recorded run (the seed's lost figures).

    ros2 run arm_control analyze bags/demo [--out DIR]

Reads the bag with rosbags, prints a metrics table, writes ``metrics.json``
and PNG plots into ``DIR`` (default: ``<bag>/analysis``):

* every run: ``torques.png`` (applied joint torques) and ``task_errors.png``;
* a joint stack (Q2): ``joints.png``, each joint's desired and actual angle;
* an operational stack (Q3): ``operational.png``, theta, x, y desired and actual;
* orientation > posture (Q4): ``hierarchy.png``, the end-effector angle
  reaching 90 degrees and the three joints converging;
* with obstacles (Q5): ``path.png``, the end-effector path in the plane with
  the obstacle and its safety band, and ``repulsion.png``, the distance to the
  obstacle and the repulsion's activation over time.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from arm_control.bagdata import BagError, read_bag
from arm_control.metrics import compute_metrics, format_table, obstacle_distances
from arm_control.offline import RunData
from arm_control.tasks.obstacle import parse_segments

__all__ = ["main", "plot_run"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    _plt().close(fig)
    return path


def _torques(data: RunData, out: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for j in range(data.tau.shape[1]):
        ax.plot(data.t, data.tau[:, j], label=f"joint{j + 1}")
    ax.set(xlabel="time [s]", ylabel="torque [N m]", title="applied joint torques")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, out / "torques.png")


def _task_errors(data: RunData, out: Path) -> Path | None:
    tasks = [k for k in data.task_errors if k != "obstacle"]
    if not tasks:
        return None
    plt = _plt()
    fig, axes = plt.subplots(len(tasks), 1, figsize=(7, 2.4 * len(tasks)), squeeze=False)
    for ax, task in zip(axes[:, 0], tasks):
        err = data.task_errors[task]
        for i in range(err.shape[1]):
            ax.plot(data.t, err[:, i], label=f"{task} {i + 1}")
        ax.set(ylabel="error", title=f"{task}: X_des - X")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7)
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, out / "task_errors.png")


def _desired_vs_actual(
    data: RunData, coords: list[str], actual: np.ndarray, out: Path, name: str, title: str
) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(
        len(coords), 1, figsize=(7, 2.2 * len(coords)), sharex=True, squeeze=False
    )
    for i, (ax, c) in enumerate(zip(axes[:, 0], coords)):
        angle = c.startswith("joint") or c == "theta"
        scale = 180.0 / math.pi if angle else 1.0
        if c in data.setpoint:
            ax.plot(
                data.t, data.setpoint[c][:, 0] * scale, "--", color="k", lw=1.2, label="desired"
            )
        ax.plot(data.t, actual[:, i] * scale, label="actual")
        ax.set(ylabel=f"{c} [{'deg' if angle else 'm'}]")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, out / name)


def _hierarchy(data: RunData, out: Path) -> Path:
    plt = _plt()
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    if "theta" in data.setpoint:
        a1.plot(
            data.t,
            np.degrees(data.setpoint["theta"][:, 0]),
            "--",
            color="k",
            lw=1.2,
            label="desired",
        )
    a1.plot(data.t, np.degrees(data.ee[:, 0]), label="theta = q1 + q2 + q3")
    a1.axhline(90.0, color="gray", lw=0.8)
    a1.set(ylabel="end-effector angle [deg]", title="task 1: end-effector angle to 90 deg")
    a1.legend(loc="best", fontsize=8)
    for j in range(data.q.shape[1]):
        a2.plot(data.t, np.degrees(data.q[:, j]), label=f"joint{j + 1}")
    a2.axhline(90.0 / data.q.shape[1], color="gray", lw=0.8, ls=":")
    a2.set(
        xlabel="time [s]",
        ylabel="joint angle [deg]",
        title="task 2: zero posture in the null space of task 1",
    )
    a2.legend(loc="best", fontsize=8)
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    return _save(fig, out / "hierarchy.png")


def _obstacle_plots(data: RunData, out: Path) -> list[Path]:
    from arm_msgs_py.convert import safety_band_outline

    ctrl = data.params.get("controller", {})
    segs = parse_segments(ctrl["obstacles.segments"])
    beta = float(ctrl.get("obstacles.safety_distance", 0.1))
    infinite = bool(ctrl.get("obstacles.infinite_lines", False))
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 6))
    for seg in segs:
        ax.plot(seg[[0, 2]], seg[[1, 3]], color="firebrick", lw=3, label="obstacle")
        band = np.array(safety_band_outline(seg, beta, infinite))
        ax.fill(
            band[:, 0],
            band[:, 1],
            color="firebrick",
            alpha=0.15,
            label=f"safety band beta = {beta:g} m",
        )
    if "x" in data.setpoint and "y" in data.setpoint:
        ax.plot(
            data.setpoint["x"][:, 0],
            data.setpoint["y"][:, 0],
            "--",
            color="k",
            lw=1,
            label="desired path",
        )
    ax.plot(data.ee[:, 1], data.ee[:, 2], color="tab:blue", lw=2, label="end effector")
    ax.plot(*data.ee[0, 1:], "o", color="tab:green", label="start")
    ax.plot(*data.ee[-1, 1:], "s", color="tab:orange", label="end")
    ax.plot(0, 0, "k^", label="base")
    ax.set(
        xlabel="x [m]",
        ylabel="y [m]",
        title="end-effector path around the obstacle",
        aspect="equal",
    )
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    ax.legend(uniq.values(), uniq.keys(), loc="best", fontsize=8)
    paths = [_save(fig, out / "path.png")]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
    d = obstacle_distances(data.ee[:, 1:], segs, infinite)
    a1.plot(data.t, d.min(axis=1), label="distance to the obstacle")
    a1.axhline(beta, color="firebrick", ls="--", label="safety distance beta")
    a1.set(ylabel="distance [m]", title="obstacle clearance")
    a1.legend(loc="best", fontsize=8)
    if "obstacle" in data.activation:
        a2.plot(data.t, np.nanmax(data.activation["obstacle"], axis=1), color="firebrick")
    a2.set(
        xlabel="time [s]",
        ylabel="activation h",
        title="repulsion task activation",
        ylim=(-0.05, 1.05),
    )
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "repulsion.png"))
    return paths


def plot_run(data: RunData, out: Path) -> list[Path]:
    """Every plot that fits the run's task stack, written into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    stack = list(data.task_stack)
    paths = [_torques(data, out)]
    err = _task_errors(data, out)
    if err is not None:
        paths.append(err)
    n = data.q.shape[1]
    if "joint" in stack:
        coords = [f"joint{i + 1}" for i in range(n)]
        paths.append(
            _desired_vs_actual(
                data, coords, data.q, out, "joints.png", "joint space: desired and actual"
            )
        )
    if "operational" in stack:
        coords = list(
            data.params.get("controller", {}).get(
                "tasks.operational.coordinates", ["theta", "x", "y"]
            )
        )
        rows = [("theta", "x", "y").index(c) for c in coords]
        paths.append(
            _desired_vs_actual(
                data,
                coords,
                data.ee[:, rows],
                out,
                "operational.png",
                "operational space: desired and actual",
            )
        )
    if "orientation" in stack:
        paths.append(_hierarchy(data, out))
    if data.params.get("controller", {}).get("obstacles.segments"):
        paths += _obstacle_plots(data, out)
    return paths


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="analyze", description="Metrics (JSON + table) and PNG plots of a recorded run."
    )
    parser.add_argument("bag", help="bag directory (metadata.yaml + .mcap) or .mcap file")
    parser.add_argument(
        "--out",
        default=None,
        help="directory for metrics.json and the plots (default: <bag>/analysis)",
    )
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    try:
        data = read_bag(args.bag)
    except BagError as exc:
        print(f"analyze: {exc}", file=sys.stderr)
        return 2
    bag = Path(args.bag)
    out = Path(args.out) if args.out else (bag if bag.is_dir() else bag.parent) / "analysis"
    metrics = compute_metrics(data)
    out.mkdir(parents=True, exist_ok=True)
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2))
    paths = plot_run(data, out)
    print(format_table(metrics))
    print(f"metrics: {out / 'metrics.json'}")
    print("plots:   " + "\n         ".join(str(p) for p in paths))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
