"""The figures of a spatial arm's run: the hand's path in 3D as a top and a side view
(with the obstacles and their safety distance), its pose error (the position in mm, the
orientation in degrees on SO(3)), and the clearance of every link capsule."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arm_control import so3
from arm_control.metrics import clearances, run_joint_positions, run_obstacles
from arm_control.rundata import RunData
from arm_sim.world import Obstacles, safety_band_outline

__all__ = ["spatial_plots"]


def spatial_plots(data: RunData, out: Path, plt, save) -> list[Path]:
    """``path.png`` (top: x-y, side: x-z; the arm every 1/8 of the run, the hand's path
    and the trajectory's, the obstacles), ``pose_error.png`` where the trajectory drives
    the hand, and ``clearance.png`` when the world has obstacles."""
    joints = run_joint_positions(data)
    world = run_obstacles(data)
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
        _draw_obstacles(ax, world, i, j)
        ax.set(xlabel=f"{names[i]} [m]", ylabel=f"{names[j]} [m]", title=view, aspect="equal")
        ax.grid(alpha=0.3)
    axes[1].legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    fig.suptitle("the hand's path")
    paths = [save(fig, out / "path.png")]
    if all(c in data.setpoint for c in ("x", "y", "z")):
        paths.append(_pose_error(data, out, plt, save))
    if world.solids:
        paths.append(_clearance(data, world, out, plt, save))
    return paths


def _outline(ax, p1, p2, r: float, **style) -> None:
    """A capsule's outline in a view: the segment ``p1 -> p2`` grown by ``r``."""
    if np.linalg.norm(np.subtract(p2, p1)) < 1e-9:
        ang = np.linspace(0.0, 2.0 * np.pi, 48)
        ax.plot(p1[0] + r * np.cos(ang), p1[1] + r * np.sin(ang), **style)
        return
    pts = np.array(safety_band_outline(np.array([*p1, *p2], dtype=float), r, False))
    ax.plot(pts[:, 0], pts[:, 1], **style)


def _draw_obstacles(ax, world: Obstacles, i: int, j: int) -> None:
    """The solids projected on the view's axes ``i, j``, and (dashed) the safety distance
    around them; the floor as a line in a side view."""
    beta = world.safety_distance
    for k, grow in enumerate((0.0, beta)):
        style = dict(color="tab:red", lw=1.5 if k == 0 else 0.8, ls="-" if k == 0 else "--")
        label = {"label": "obstacles" if k == 0 else f"safety distance {beta:g} m"}
        for c in world.spheres:
            _outline(ax, c[[i, j]], c[[i, j]], c[3] + grow, **style, **label)
            label = {}
        for c in world.capsules:
            _outline(ax, c[[i, j]], c[[i + 3, j + 3]], c[6] + grow, **style, **label)
            label = {}
        for b in world.boxes:
            lo = b[[i, j]] - 0.5 * b[[i + 3, j + 3]] - grow
            hi = b[[i, j]] + 0.5 * b[[i + 3, j + 3]] + grow
            ax.plot([lo[0], hi[0], hi[0], lo[0], lo[0]], [lo[1], lo[1], hi[1], hi[1], lo[1]],
                    **style, **label)  # fmt: skip
            label = {}
        if world.floor and j == 2:
            ax.axhline(world.floor_z + grow, **style, **label)


def _clearance(data: RunData, world: Obstacles, out: Path, plt, save) -> Path:
    """Each link capsule's least clearance to the obstacles over time, and the safety
    distance."""
    from arm_control.metrics import run_arm

    _, links = clearances(data, world)
    names = run_arm(data).link_capsules[0]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for k, name in enumerate(names):
        ax.plot(data.t, links[:, k], lw=1.2, label=name)
    ax.axhline(world.safety_distance, color="tab:red", ls="--", label="safety distance")
    ax.set(
        xlabel="time [s]", ylabel="clearance [m]", title="each link's clearance to the obstacles"
    )
    ax.set_ylim(bottom=min(0.0, float(np.nanmin(links))), top=max(0.3, 2.0 * world.safety_distance))
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7)
    return save(fig, out / "clearance.png")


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
