"""The figures of a spatial arm's run: the hand's path in 3D as a top and a side view,
and its pose error (the position in mm, the orientation in degrees on SO(3))."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arm_control import so3
from arm_control.metrics import run_joint_positions
from arm_control.rundata import RunData

__all__ = ["spatial_plots"]


def spatial_plots(data: RunData, out: Path, plt, save) -> list[Path]:
    """``path.png`` (top: x-y, side: x-z; the arm every 1/8 of the run, the hand's path
    and the trajectory's) and ``pose_error.png`` where the trajectory drives the hand."""
    joints = run_joint_positions(data)
    ee = data.ee
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.8))
    for ax, (i, j), view in zip(axes, ((0, 1), (0, 2)), ("top view", "side view")):
        for k, at in enumerate(np.linspace(0, len(joints) - 1, 9).astype(int)):
            ax.plot(
                joints[at, :, i], joints[at, :, j], "-o", color="0.6", lw=1, ms=2.5,
                label="the arm, every 1/8 of the run" if k == 0 else None,
            )  # fmt: skip
        names = "xyz"
        if names[i] in data.setpoint and names[j] in data.setpoint:
            ax.plot(
                data.setpoint[names[i]][:, 0], data.setpoint[names[j]][:, 0], "--",
                color="k", lw=1, label="desired path",
            )  # fmt: skip
        ax.plot(ee[:, i], ee[:, j], color="tab:blue", lw=2, label="hand")
        ax.plot(ee[0, i], ee[0, j], "o", color="tab:green", label="start")
        ax.plot(ee[-1, i], ee[-1, j], "s", color="tab:orange", label="end")
        ax.plot(0.0, 0.0, "k^", label="base")
        ax.set(xlabel=f"{names[i]} [m]", ylabel=f"{names[j]} [m]", title=view, aspect="equal")
        ax.grid(alpha=0.3)
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    fig.suptitle("the hand's path")
    paths = [save(fig, out / "path.png")]
    if all(c in data.setpoint for c in ("x", "y", "z")):
        paths.append(_pose_error(data, out, plt, save))
    return paths


def _pose_error(data: RunData, out: Path, plt, save) -> Path:
    ee = data.ee
    desired = np.column_stack([data.setpoint[c][:, 0] for c in ("x", "y", "z")])
    position = 1e3 * np.linalg.norm(desired - ee[:, :3], axis=1)
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 5), sharex=True)
    a1.plot(data.t, position, color="tab:blue")
    a1.set(ylabel="position error [mm]", title="the hand's pose error")
    if all(c in data.setpoint for c in ("rx", "ry", "rz")):
        r_des = np.column_stack([data.setpoint[c][:, 0] for c in ("rx", "ry", "rz")])
        angle = np.array(
            [
                np.degrees(np.linalg.norm(so3.orientation_error(a, b)))
                if np.isfinite(a).all() and np.isfinite(b).all()
                else np.nan
                for a, b in zip(r_des, ee[:, 3:])
            ]
        )
        a2.plot(data.t, angle, color="tab:red")
    a2.set(xlabel="time [s]", ylabel="orientation error [deg]")
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    return save(fig, out / "pose_error.png")
