"""Metrics of a run (offline or from a bag): tracking errors, torques, obstacle clearance."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from arm_control.tasks import TASKS
from arm_msgs_py.names import is_angle
from arm_sim.arm_params import ARM_PARAMS, arm_from_params
from arm_sim.world import Obstacles

if TYPE_CHECKING:
    from arm_control.rundata import RunData

__all__ = [
    "compute_metrics",
    "format_table",
    "barrier_tasks",
    "run_obstacles",
    "settle_time",
    "tracking_tasks",
]

SETTLE_TOLERANCE = 1e-2  # [rad or m] error norm that counts as settled


def settle_time(t: np.ndarray, err_norm: np.ndarray, tol: float = SETTLE_TOLERANCE) -> float | None:
    """First time after which ``err_norm`` stays below ``tol`` (None if it never does)."""
    above = np.flatnonzero(err_norm >= tol)
    if above.size == 0:
        return float(t[0])
    if above[-1] == len(t) - 1:
        return None
    return float(t[above[-1] + 1])


def tracking_tasks(names) -> list[str]:
    """The tasks among ``names`` whose error is a tracking error (the registry says;
    a name the registry does not know is reported as it is)."""
    return [n for n in names if n not in TASKS or TASKS[n].tracking_error]


def barrier_tasks(names) -> list[str]:
    """The tasks among ``names`` that keep the arm off the world's obstacles (barriers)."""
    return [n for n in names if n in TASKS and TASKS[n].needs_obstacles]


def run_obstacles(data: RunData) -> Obstacles:
    """The world's obstacles of a run (from its scenario; none if it has none)."""
    return Obstacles.from_params(data.params.get("simulator", {}))


def run_joint_positions(data: RunData) -> np.ndarray:
    """(K, N+1, d) the joint positions of a run (base, joints, end effector) from its
    joint angles and the simulator's arm (the plant's geometry): d = 2 for a planar arm,
    3 for a spatial one."""
    arm = run_arm(data)
    return np.array([arm.joint_positions(q) for q in data.q]).reshape(len(data.q), arm.n + 1, -1)


def run_arm(data: RunData):
    """The simulator's robot model of a run (from its arm.* parameters)."""
    p = {s.name: s.default for s in ARM_PARAMS}
    p.update({k: v for k, v in data.params.get("simulator", {}).items() if k in p})
    return arm_from_params(p)


def clearances(data: RunData, world: Obstacles) -> tuple[np.ndarray, np.ndarray]:
    """The end effector's (K,) and each link's (K, N) least distance to the obstacles [m]
    (a spatial arm: the clearance of its hand, the capsules the last joint carries, and of
    each link capsule (K, m), surface to surface).

    Both come from the joint states and the plant's geometry, so a state is measured
    whether or not its end-effector pose reached the recording (a recorder on a busy
    machine can lose stretches of one topic and not of another)."""
    if world.solids:  # a spatial arm: its link capsules against the solids
        arm = run_arm(data)
        names, joint, _, _, radius = arm.link_capsules
        segs = [arm.capsule_segments(q) for q in data.q]
        a = np.array([s[0] for s in segs]).reshape(len(data.q), len(names), 3)
        b = np.array([s[1] for s in segs]).reshape(a.shape)
        links = world.capsule_distances(a, b, radius).min(axis=2)
        return links[:, joint == arm.n - 1].min(axis=1), links
    positions = run_joint_positions(data)
    ee = world.distances(positions[:, -1]).min(axis=1)
    links = world.link_distances(positions).min(axis=2)
    return ee, links


def _final_ee(X: np.ndarray) -> dict[str, Any]:
    """The end effector at the end: a planar arm's theta, x, y; a spatial arm's origin
    and its orientation as a rotation vector."""
    X = [float(v) for v in X]
    if len(X) == 6:
        return {
            "x_m": round(X[0], 6),
            "y_m": round(X[1], 6),
            "z_m": round(X[2], 6),
            "rotation_vector_rad": [round(v, 6) for v in X[3:]],
        }
    return {"theta_deg": round(math.degrees(X[0]), 4), "x_m": round(X[1], 6), "y_m": round(X[2], 6)}


def _unit(coords) -> str:
    """The unit of a task's error norm: rad for angles, m for positions."""
    if not coords:
        return "rad or m"
    angles = {is_angle(c) for c in coords}
    return "rad" if angles == {True} else "m" if angles == {False} else "m, rad"


def _settle_error(data: RunData, name: str, err: np.ndarray) -> np.ndarray:
    """The distance to where the task ends up: ``X_final - X = (X_des - X) + (X_final -
    X_des)`` for coordinates the trajectory drives (a tracking error that is small all
    along is not yet "settled" while the reference still moves), the error itself for a
    fixed reference."""
    coords = data.task_coordinates.get(name, ())
    out = err.copy()
    for i, c in enumerate(coords):
        sp = data.setpoint.get(c)
        if sp is None or i >= out.shape[1]:
            continue
        ref = sp[:, 0]
        given = np.flatnonzero(np.isfinite(ref))
        if given.size:
            held = np.where(np.isfinite(ref), ref, np.nan)
            # after the last setpoint the reference is held where it was
            held[given[-1] :] = ref[given[-1]]
            out[:, i] = err[:, i] + (ref[given[-1]] - held)
    return out


def _task_metrics(data: RunData, names, mask: np.ndarray) -> dict[str, Any]:
    tasks = {}
    for name in tracking_tasks(names):
        if name not in data.task_errors:
            continue
        err = data.task_errors[name]
        norm = np.linalg.norm(err, axis=1)
        settle = np.linalg.norm(_settle_error(data, name, err), axis=1)
        ok = mask & np.isfinite(norm) & np.isfinite(settle)
        if not ok.any():  # a bag may lack the errors of some ticks (a stack switch)
            continue
        t, n = data.t[ok], norm[ok]
        tasks[name] = {
            "unit": _unit(data.task_coordinates.get(name, ())),
            **_error_figures(n),
            "settle_time_s": settle_time(t, settle[ok]),
            "parts": _parts(data.task_coordinates.get(name, ()), err[ok]),
        }
    return tasks


def _error_figures(norm: np.ndarray) -> dict[str, float]:
    return {
        "rms_error": float(np.sqrt(np.mean(norm**2))),
        "max_error": float(norm.max()),
        "final_error": float(norm[-1]),
    }


def _parts(coords, err: np.ndarray) -> dict[str, dict[str, float]]:
    """The error norm of a task's positions [m] and of its angles [deg], apart: the
    units a reader sees in the figures (empty where the coordinates are not known)."""
    if len(coords) != err.shape[1]:
        return {}
    angle = np.array([is_angle(c) for c in coords])
    parts = {}
    if (~angle).any():
        parts["m"] = _error_figures(np.linalg.norm(err[:, ~angle], axis=1))
    if angle.any():
        parts["deg"] = _error_figures(np.degrees(np.linalg.norm(err[:, angle], axis=1)))
    return parts


def compute_metrics(data: RunData) -> dict[str, Any]:
    """JSON-ready metrics: per task RMS/final/max error and settle time (in each segment
    of the run, with that segment's stack), peak torques, final joint angles and
    end-effector pose, minimum obstacle distance."""
    everywhere = np.ones(data.t.size, dtype=bool)
    out: dict[str, Any] = {
        "duration_s": float(data.t[-1] - data.t[0]),
        "samples": int(data.t.size),
        "task_stack": list(data.task_stack),
        "configured_by": data.configured_by or "nothing: the bag has no configuration",
        "peak_torque_Nm": np.max(np.abs(data.tau), axis=0).round(6).tolist(),
        "final_q_deg": np.degrees(data.q[-1]).round(4).tolist(),
        "final_ee": _final_ee(data.ee[-1]),
        "tasks": _task_metrics(data, data.task_errors, everywhere),
        "segments": [],
    }
    segs = data.stack_segments()
    for k, seg in enumerate(segs):
        mask = data.segment_mask(k)
        if not mask.any():
            continue
        out["segments"].append(
            {
                # where its configuration took over (a recording may lack the first states)
                "start_s": max(float(seg.start), float(data.t[0])),
                "end_s": float(data.t[mask][-1]),
                "task_stack": list(seg.task_stack),
                "tasks": _task_metrics(data, seg.task_stack, mask),
            }
        )
    world = run_obstacles(data)
    if len(world):
        ee, links = clearances(data, world)
        beta = world.safety_distance
        entry = {
            "min_distance_m": float(ee.min()),
            "min_link_distance_m": links.min(axis=0).round(6).tolist(),
            "safety_distance_m": beta,
            "inside_safety_distance": bool(min(ee.min(), links.min()) < beta),
        }
        barriers = barrier_tasks(data.activation)
        if barriers:
            h = np.nan_to_num(data.activation[barriers[0]], nan=0.0).max(axis=1)
            on = np.flatnonzero(h > 0.0)
            entry["active_fraction"] = float(on.size / h.size)
            entry["first_active_s"] = float(data.t[on[0]]) if on.size else None
        if data.contact_force is not None:
            norm = np.hypot(data.contact_force[:, 0], data.contact_force[:, 1])
            touching = np.flatnonzero(norm > 0.0)
            entry["contact"] = {
                "peak_force_N": float(norm.max()) if norm.size else 0.0,
                "contact_samples": int(touching.size),
                "first_contact_s": float(data.t[touching[0]]) if touching.size else None,
            }
        out["obstacles"] = entry
    return out


def _task_lines(tasks: dict[str, Any]) -> list[str]:
    """A row per task and unit: positions in m, angles in deg (as the figures draw them);
    the settle time, of the whole task, on its first row."""
    lines = [
        f"{'task':<12} {'unit':>8} {'rms error':>12} {'max error':>12} {'final error':>12} {'settle [s]':>11}"
    ]
    for name, m in tasks.items():
        settle = "never" if m["settle_time_s"] is None else f"{m['settle_time_s']:.3f}"
        rows = list(m.get("parts", {}).items()) or [(m["unit"], m)]
        for k, (unit, f) in enumerate(rows):
            lines.append(
                f"{name if k == 0 else '':<12} {unit:>8} {f['rms_error']:>12.3e} "
                f"{f['max_error']:>12.3e} {f['final_error']:>12.3e} {settle if k == 0 else '':>11}"
            )
    return lines


def format_table(metrics: dict[str, Any]) -> str:
    """A short human-readable table of :func:`compute_metrics` output: one block per
    segment of the run (what ran when), then the run's torques, pose and clearance."""
    segments = metrics["segments"]
    lines = [
        f"duration {metrics['duration_s']:.3f} s, {metrics['samples']} samples, "
        f"configured by {metrics['configured_by']}"
    ]
    for k, seg in enumerate(segments):
        head = f"task stack: {' > '.join(seg['task_stack'])}"
        if len(segments) > 1:
            head = f"segment {k + 1}: {seg['start_s']:.3f} - {seg['end_s']:.3f} s, {head}"
        lines.append(head)
        lines += _task_lines(seg["tasks"])
    lines.append("peak torque [N m]: " + ", ".join(f"{v:.3f}" for v in metrics["peak_torque_Nm"]))
    lines.append("final q [deg]: " + ", ".join(f"{v:.2f}" for v in metrics["final_q_deg"]))
    e = metrics["final_ee"]
    if "z_m" in e:
        r = ", ".join(f"{v:.4f}" for v in e["rotation_vector_rad"])
        lines.append(
            f"final end effector: x {e['x_m']:.4f} m, y {e['y_m']:.4f} m, z {e['z_m']:.4f} m, "
            f"rotation vector [{r}] rad"
        )
    else:
        lines.append(
            f"final end effector: theta {e['theta_deg']:.3f} deg, x {e['x_m']:.4f} m, "
            f"y {e['y_m']:.4f} m"
        )
    if "obstacles" in metrics:
        o = metrics["obstacles"]
        links = ", ".join(f"{v:.4f}" for v in o["min_link_distance_m"])
        lines.append(
            f"obstacle: min distance {o['min_distance_m']:.4f} m, links {links} m "
            f"(safety {o['safety_distance_m']:.3f} m, "
            f"{'VIOLATED' if o['inside_safety_distance'] else 'kept'})"
        )
        if "contact" in o:
            c = o["contact"]
            first = (
                "never" if c["first_contact_s"] is None else f"from {c['first_contact_s']:.3f} s"
            )
            lines.append(
                f"contact: {c['contact_samples']} samples in contact ({first}), peak force "
                f"{c['peak_force_N']:.2f} N"
            )
    return "\n".join(lines)
