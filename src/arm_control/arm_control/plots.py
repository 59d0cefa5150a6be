"""The figures of a recorded run (the seed's lost figures), written by ``analyze``: which
figure a run gets is described in :mod:`arm_control.analyze`.  The tasks are rebuilt from
the run's controller parameters through the task registry, and each task's coordinates
are evaluated by the task itself, so a new task gets its plots without a change here.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from arm_control.controller import Controller
from arm_control.metrics import (
    barrier_tasks,
    clearances,
    run_joint_positions,
    run_obstacles,
    tracking_tasks,
)
from arm_control.rundata import RunData
from arm_control.state import ControlState
from arm_control.tasks import Task
from arm_msgs_py.names import is_angle
from arm_msgs_py.paramspec import ParamError
from arm_sim.arm_params import joint_limits
from arm_sim.world import safety_band_outline

__all__ = ["plot_comparison", "plot_run"]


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


def _mark_switches(ax, data: RunData, label: bool = False) -> None:
    """A dotted line where the controller's configuration changed (a stack switch, new
    gains), with the new stack written at the top of the panel when ``label``."""
    for seg in data.stack_segments()[1:]:
        ax.axvline(seg.start, color="0.35", ls=":", lw=1.2)
        if label:
            ax.annotate(
                " > ".join(seg.task_stack), (seg.start, 1.0), xycoords=("data", "axes fraction"),
                xytext=(3, -10), textcoords="offset points", fontsize=7, color="0.3",
            )  # fmt: skip


def _torques(data: RunData, out: Path) -> Path:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 3.2))
    for j in range(data.tau.shape[1]):
        ax.plot(data.t, data.tau[:, j], label=f"joint{j + 1}")
    ax.set(xlabel="time [s]", ylabel="torque [N m]", title="applied joint torques")
    _mark_switches(ax, data, label=True)
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return _save(fig, out / "torques.png")


def _unit(coords) -> str:
    """The unit of a panel of coordinates as plotted (angles in degrees)."""
    angles = [is_angle(c) for c in coords]
    return "deg" if all(angles) else "m" if not any(angles) else "m, deg"


def _task_errors(data: RunData, out: Path, coordinates: dict[str, tuple[str, ...]]) -> Path | None:
    """X_des - X of each tracking task, a line per coordinate (named where the run's
    configuration names them; angles in degrees)."""
    tasks = tracking_tasks(data.task_errors)
    if not tasks:
        return None
    plt = _plt()
    fig, axes = plt.subplots(len(tasks), 1, figsize=(7, 2.4 * len(tasks)), squeeze=False)
    for ax, task in zip(axes[:, 0], tasks):
        err = data.task_errors[task]
        coords = coordinates.get(task)
        if coords is None or len(coords) != err.shape[1]:
            coords = tuple(f"{task} row {i + 1}" for i in range(err.shape[1]))
        for i, c in enumerate(coords):
            scale = 180.0 / math.pi if is_angle(c) else 1.0
            ax.plot(data.t, err[:, i] * scale, label=c)
        known = task in coordinates
        unit = _unit(coords) if known else "rad or m"
        ax.set(ylabel=f"error [{unit}]", title=f"{task}: X_des - X")
        _mark_switches(ax, data)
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
        angle = is_angle(c)
        scale = 180.0 / math.pi if angle else 1.0
        if c in data.setpoint:
            ax.plot(
                data.t, data.setpoint[c][:, 0] * scale, "--", color="k", lw=1.2, label="desired"
            )
        ax.plot(data.t, actual[:, i] * scale, label="actual")
        ax.set(ylabel=f"{c} [{'deg' if angle else 'm'}]")
        _mark_switches(ax, data, label=i == 0)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, out / name)


def _task_values(data: RunData, tasks: tuple[Task, ...], controller: Controller) -> dict:
    """(K, m) values X(q) of each task's coordinates over the run, from the task itself."""
    values: dict[str, list] = {task.name: [] for task in tasks}
    for k in range(data.t.size):
        state = ControlState.compute(controller.arm, data.t[k], data.q[k], data.qd[k])
        for task in tasks:
            values[task.name].append(np.array(task.value(state), dtype=float))
    return {name: np.array(v) for name, v in values.items()}


def _references(data: RunData, task: Task) -> np.ndarray:
    """(K, m) reference positions of a task: its fixed one, or the recorded setpoints."""
    if task.fixed_reference is not None:
        return np.tile(task.fixed_reference.position, (data.t.size, 1))
    nan = np.full(data.t.size, np.nan)
    return np.column_stack(
        [data.setpoint[c][:, 0] if c in data.setpoint else nan for c in task.coordinates]
    )


def _hierarchy(
    data: RunData, tasks: tuple[Task, ...], values: dict[str, np.ndarray], out: Path
) -> Path:
    plt = _plt()
    fig, axes = plt.subplots(
        len(tasks), 1, figsize=(7, 2.5 * len(tasks)), sharex=True, squeeze=False
    )
    for level, (ax, task) in enumerate(zip(axes[:, 0], tasks), start=1):
        ref = _references(data, task)
        for i, c in enumerate(task.coordinates):
            scale = 180.0 / math.pi if is_angle(c) else 1.0
            (line,) = ax.plot(data.t, values[task.name][:, i] * scale, label=c)
            ax.plot(data.t, ref[:, i] * scale, "--", color=line.get_color(), lw=1)
        unit = _unit(task.coordinates)
        ax.set(ylabel=f"[{unit}]", title=f"level {level}: {task.name} (dashed: reference)")
        _mark_switches(ax, data)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7, ncol=min(4, len(task.coordinates)))
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, out / "hierarchy.png")


def _obstacle_plots(data: RunData, out: Path) -> list[Path]:
    world = run_obstacles(data)
    segs, beta, infinite = world.segments, world.safety_distance, world.infinite_lines
    plt = _plt()
    fig, ax = plt.subplots(figsize=(8.5, 6))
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
    joints = run_joint_positions(data)
    for i, k in enumerate(np.linspace(0, len(joints) - 1, 9).astype(int)):
        ax.plot(
            joints[k, :, 0], joints[k, :, 1], "-o", color="0.55", lw=1, ms=2.5,
            label="the arm, every 1/8 of the run" if i == 0 else None,
        )  # fmt: skip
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
    # beside the plane, never over the arm
    ax.legend(uniq.values(), uniq.keys(), loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    paths = [_save(fig, out / "path.png")]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
    ee, links = clearances(data, world)
    a1.plot(data.t, ee, lw=2, label="end effector")
    for k in range(links.shape[1]):
        a1.plot(data.t, links[:, k], lw=1, label=f"link {k + 1}")
    a1.axhline(beta, color="firebrick", ls="--", label="safety distance beta")
    a1.set(ylabel="distance [m]", title="obstacle clearance", ylim=(0.0, None))
    a1.legend(loc="best", fontsize=8, ncol=2)
    for name in barrier_tasks(data.activation):
        a2.plot(data.t, np.nansum(data.activation[name], axis=1), color="firebrick")
    a2.set(
        xlabel="time [s]",
        ylabel="rows [count]",
        title="barrier rows in the hierarchy",
    )
    from matplotlib.ticker import MaxNLocator

    a2.yaxis.set_major_locator(MaxNLocator(integer=True))  # whole rows, no fractions
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    paths.append(_save(fig, out / "clearance.png"))
    return paths


def _contact_plot(data: RunData, out: Path) -> Path:
    """The contact force of the obstacles on the arm over time, under the link clearance."""
    plt = _plt()
    f = data.contact_force
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
    a1.plot(data.t, np.hypot(f[:, 0], f[:, 1]), color="tab:purple", lw=2, label="|F|")
    a1.plot(data.t, f[:, 0], lw=1, label="F_x")
    a1.plot(data.t, f[:, 1], lw=1, label="F_y")
    a1.set(ylabel="force [N]", title="contact force of the obstacles on the arm")
    norm = np.hypot(f[:, 0], f[:, 1])
    touching = norm[norm > 0.0]
    if touching.size and norm.max() > 3.0 * np.percentile(touching, 95):
        # an impact's spike would flatten the rest: clip the axis, and say where it went
        top = 1.5 * np.percentile(touching, 95)
        a1.set_ylim(-top, top)
        k = int(np.argmax(norm))
        a1.annotate(
            f"impact: {norm[k]:.0f} N at {data.t[k]:.3f} s (off the scale)",
            (data.t[k], top), xytext=(8, -26), textcoords="offset points", fontsize=8,
        )  # fmt: skip
    a1.legend(loc="lower right", fontsize=8)
    _mark_switches(a1, data, label=True)
    world = run_obstacles(data)
    ee, links = clearances(data, world)
    for k in range(links.shape[1]):
        a2.plot(data.t, links[:, k], lw=1, label=f"link {k + 1}")
    sim = data.params.get("simulator", {})
    touch = float(sim.get("arm.link_radius", 0.04)) + world.radius
    a2.axhline(touch, color="k", ls=":", label="touching (link + obstacle radius)")
    a2.axhline(world.safety_distance, color="firebrick", ls="--", label="safety distance beta")
    a2.set(xlabel="time [s]", ylabel="distance [m]", title="link clearance", ylim=(0.0, None))
    a2.legend(loc="best", fontsize=8, ncol=2)
    _mark_switches(a2, data)
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    return _save(fig, out / "contact.png")


def _joint_limits_of(data: RunData):
    """The plant's joint limits of the run (None: unlimited, or not known)."""
    sim = data.params.get("simulator", {})
    try:
        return joint_limits(sim, data.q.shape[1])
    except ParamError:
        return None


def _joint_limit_plot(data: RunData, lower, upper, out: Path) -> Path:
    """Each joint's angle between its limits [deg]."""
    plt = _plt()
    n = data.q.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(7, 1.3 * n + 0.8), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(data.t, np.degrees(data.q[:, j]), lw=1.5, label=f"joint{j + 1}")
        for v in (lower[j], upper[j]):
            ax.axhline(math.degrees(v), color="firebrick", ls="--", lw=1)
        ax.set(ylabel=f"q{j + 1} [deg]")
        _mark_switches(ax, data)
        ax.grid(alpha=0.3)
    axes[0, 0].set_title("joint angles and their limits (dashed)")
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, out / "joint_limits.png")


def plot_run(data: RunData, out: Path) -> list[Path]:
    """Every plot that fits the run's task stack and world, written into ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [_torques(data, out)]
    controllers = []
    for seg in data.stack_segments():
        try:
            controllers.append(Controller.from_params(seg.controller, strict=False))
        except ParamError:
            pass  # a bag without its configuration: no task plots for it
    tasks: dict[str, Task] = {}  # every task that ran, in the order it first did
    for c in controllers:
        for task in c.stack.tasks:
            tasks.setdefault(task.name, task)
    coordinates = {name: tuple(t.coordinates) for name, t in tasks.items()}
    err = _task_errors(data, out, {**coordinates, **data.task_coordinates})
    if err is not None:
        paths.append(err)
    if controllers:
        values = _task_values(data, tuple(tasks.values()), controllers[0])
        for task in tasks.values():
            if task.fixed_reference is None:  # it follows the trajectory
                paths.append(
                    _desired_vs_actual(
                        data,
                        list(task.coordinates),
                        values[task.name],
                        out,
                        f"{task.name}.png",
                        f"{task.name}: desired and actual",
                    )
                )
        first = controllers[0].stack.tasks
        if len(first) > 1:
            paths.append(_hierarchy(data, first, values, out))
    if data.ee.shape[1] == 6:  # a spatial arm's hand: x, y, z and a rotation vector
        from arm_control.plots_spatial import spatial_plots

        paths += spatial_plots(data, out, _plt(), _save)
    elif len(run_obstacles(data)):
        paths += _obstacle_plots(data, out)
        if data.contact_force is not None:
            paths.append(_contact_plot(data, out))
    limits = _joint_limits_of(data)
    if limits is not None:
        paths.append(_joint_limit_plot(data, *limits, out))
    return paths


def _observer_label(data: RunData) -> str:
    p = data.params.get("controller", {})
    if not p.get("disturbance_observer.enabled", False):
        return "observer off"
    return f"observer on (K_O {p.get('disturbance_observer.gain', 50.0):g} /s)"


def plot_comparison(first: RunData, second: RunData, out: Path) -> Path:
    """``compare.png``: the tracking error norm of each task of two runs of one scenario
    (log scale; named by their disturbance observer setting), and their joint angles."""
    plt = _plt()
    tasks = [n for n in tracking_tasks(first.task_errors) if n in second.task_errors]
    fig, axes = plt.subplots(len(tasks) + 1, 1, figsize=(7, 2.6 * (len(tasks) + 1)))
    runs = ((first, "tab:red"), (second, "tab:blue"))
    for ax, name in zip(axes, tasks):
        for data, color in runs:
            err = np.linalg.norm(data.task_errors[name], axis=1)
            rms = float(np.sqrt(np.nanmean(err**2)))
            ax.semilogy(
                data.t, np.maximum(err, 1e-9), color=color,
                label=f"{_observer_label(data)}: RMS {rms:.2e}",
            )  # fmt: skip
        ax.set(ylabel="|X_des - X|", title=f"{name}: tracking error")
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3, which="both")
    ax = axes[-1]
    for data, color in runs:
        final = ", ".join(f"{v:.2f}" for v in np.degrees(data.q[-1]))
        for j in range(data.q.shape[1]):
            ax.plot(
                data.t, np.degrees(data.q[:, j]), color=color, lw=1,
                label=f"{_observer_label(data)}: final {final} deg" if j == 0 else None,
            )  # fmt: skip
    ax.set(xlabel="time [s]", ylabel="q [deg]", title="joint angles")
    ax.legend(loc="best", fontsize=8)
    ax.grid(alpha=0.3)
    out.mkdir(parents=True, exist_ok=True)
    return _save(fig, out / "compare.png")
