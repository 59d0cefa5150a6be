"""The figures of a recorded run (the assignment's lost figures), written by ``analyze``: which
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
    run_obstacles,
    tracking_tasks,
)
from arm_control.rundata import RunData
from arm_control.state import ControlState
from arm_control.tasks import Task
from arm_msgs_py.names import is_angle
from arm_msgs_py.paramspec import ParamError
from arm_sim.arm_params import joint_limits

__all__ = ["plot_comparison", "plot_run"]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


DPI = 90


def _save(fig, path: Path) -> Path:
    """The figure as PNG, cut to what it draws: a legend beside an equal-aspect plane (the
    path plot) can push the y label off a fixed canvas, so the image takes every label."""
    fig.tight_layout()
    fig.savefig(path, dpi=DPI, bbox_inches="tight", pad_inches=0.08)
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


def _level_title(level: int, entries: list[tuple[float, Task | None]]) -> str:
    """``level 2: posture``, or with a stack switch the task of each stretch:
    ``level 2: posture to 3 s, joint_limits from 3 s``."""
    names = [(start, task.name if task is not None else "none") for start, task in entries]
    if len({n for _, n in names}) == 1:
        return f"level {level}: {names[0][1]} (dashed: reference)"
    parts = []
    for k, (start, name) in enumerate(names):
        if k == 0:
            parts.append(f"{name} to {names[1][0]:g} s")
        else:
            parts.append(f"{name} from {start:g} s")
    return f"level {level}: " + ", ".join(parts) + " (dashed: reference)"


def _hierarchy(
    data: RunData,
    stacks: list[tuple[Task, ...] | None],
    values: dict[str, np.ndarray],
    out: Path,
) -> Path:
    """A panel per level of the hierarchy, each segment of the run drawing the task its
    own stack had at that level (a switch changes what a level holds)."""
    plt = _plt()
    levels = max(len(s) for s in stacks if s is not None)
    fig, axes = plt.subplots(levels, 1, figsize=(7, 2.5 * levels), sharex=True, squeeze=False)
    segs = data.stack_segments()
    for level, ax in enumerate(axes[:, 0], start=1):
        entries: list[tuple[float, Task | None]] = []
        for k, stack in enumerate(stacks):
            task = stack[level - 1] if stack is not None and len(stack) >= level else None
            name = task.name if task is not None else None
            if not entries or (entries[-1][1].name if entries[-1][1] else None) != name:
                entries.append((segs[k].start, task))
        named = {t.name for _, t in entries if t is not None}
        colors: dict[str, str] = {}
        units: set[str] = set()
        for k, stack in enumerate(stacks):
            if stack is None or len(stack) < level:
                continue
            task, mask = stack[level - 1], data.segment_mask(k)
            ref = _references(data, task)
            for i, (c, angle) in enumerate(zip(task.coordinates, task.angles())):
                scale = 180.0 / math.pi if angle else 1.0
                label = c if len(named) == 1 else f"{task.name}: {c}"
                y = np.where(mask, values[task.name][:, i] * scale, np.nan)
                first = label not in colors
                (line,) = ax.plot(
                    data.t, y, color=colors.get(label), label=label if first else None
                )
                colors.setdefault(label, line.get_color())
                ax.plot(data.t, np.where(mask, ref[:, i] * scale, np.nan), "--",
                        color=colors[label], lw=1)  # fmt: skip
                units.add("deg" if angle else "m")
        ax.set(
            ylabel=f"[{', '.join(sorted(units, reverse=True))}]", title=_level_title(level, entries)
        )
        _mark_switches(ax, data, label=level == 1)
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=7, ncol=min(4, max(1, len(colors))))
    axes[-1, 0].set_xlabel("time [s]")
    return _save(fig, out / "hierarchy.png")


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
    controllers: list[Controller | None] = []  # each segment's, None without its configuration
    for seg in data.stack_segments():
        try:
            controllers.append(Controller.from_params(seg.controller, strict=False))
        except ParamError:
            controllers.append(None)  # a bag without its configuration: no task plots for it
    known = [c for c in controllers if c is not None]
    tasks: dict[str, Task] = {}  # every task that ran, in the order it first did
    for c in known:
        for task in c.stack.tasks:
            tasks.setdefault(task.name, task)
    coordinates = {name: tuple(t.coordinates) for name, t in tasks.items()}
    err = _task_errors(data, out, {**coordinates, **data.task_coordinates})
    if err is not None:
        paths.append(err)
    if known:
        values = _task_values(data, tuple(tasks.values()), known[0])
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
        stacks = [c.stack.tasks if c is not None else None for c in controllers]
        if max(len(s) for s in stacks if s is not None) > 1:
            paths.append(_hierarchy(data, stacks, values, out))
    if data.ee.shape[1] == 6:  # a spatial arm's hand: x, y, z and a rotation vector
        from arm_control.plots_spatial import spatial_plots

        paths += spatial_plots(data, out, _plt(), _save)
    elif len(run_obstacles(data)):
        from arm_control.plots_planar import planar_world_plots

        paths += planar_world_plots(data, out, _plt(), _save, _mark_switches)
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
