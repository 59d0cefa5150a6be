"""The figures of a planar arm's run in a world with obstacles: the end-effector path in
the plane with the obstacles and their safety band (titled with what happened: a contact,
an entry into the band, or how close it came), the clearance of the end effector and of
each link with the barrier rows the hierarchy held, and, with the MuJoCo engine, the
contact force beside the links' clearance."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from arm_control.metrics import barrier_tasks, clearances, run_joint_positions, run_obstacles
from arm_control.rundata import RunData
from arm_sim.world import safety_band_outline

__all__ = ["planar_world_plots"]


def planar_world_plots(data: RunData, out: Path, plt, save, mark_switches) -> list[Path]:
    """``path.png`` and ``clearance.png``; ``contact.png`` where the run has contact forces."""
    paths = _obstacle_plots(data, out, plt, save)
    if data.contact_force is not None:
        paths.append(_contact_plot(data, out, plt, save, mark_switches))
    return paths


def _path_title(data: RunData, ee: np.ndarray, links: np.ndarray, beta: float) -> str:
    """What happened on the way: the first contact, the first entry into the safety band,
    or the closest the arm came while it kept out of it."""
    if data.contact_force is not None:
        touching = np.flatnonzero(np.linalg.norm(data.contact_force, axis=1) > 0.0)
        if touching.size:
            return f"end-effector path: contact at {data.t[touching[0]]:.2f} s"
    closest = np.minimum(ee, links.min(axis=1)) if links.size else ee
    inside = np.flatnonzero(closest < beta)
    if inside.size:
        return f"end-effector path: inside the safety band from {data.t[inside[0]]:.2f} s"
    return f"end-effector path around the obstacle (closest {np.nanmin(closest):.3f} m)"


def _obstacle_plots(data: RunData, out: Path, plt, save) -> list[Path]:
    world = run_obstacles(data)
    segs, beta, infinite = world.segments, world.safety_distance, world.infinite_lines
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
    ee, links = clearances(data, world)
    ax.set(xlabel="x [m]", ylabel="y [m]", title=_path_title(data, ee, links, beta), aspect="equal")
    ax.grid(alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    uniq = dict(zip(labels, handles))
    # beside the plane, never over the arm
    ax.legend(uniq.values(), uniq.keys(), loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=8)
    paths = [save(fig, out / "path.png")]
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(7, 4.5), sharex=True)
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
    paths.append(save(fig, out / "clearance.png"))
    return paths


def _contact_plot(data: RunData, out: Path, plt, save, mark_switches) -> Path:
    """The contact force of the obstacles on the arm over time, under the link clearance."""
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
    mark_switches(a1, data, label=True)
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
    mark_switches(a2, data)
    for ax in (a1, a2):
        ax.grid(alpha=0.3)
    return save(fig, out / "contact.png")
