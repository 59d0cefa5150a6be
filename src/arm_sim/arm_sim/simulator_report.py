"""What the simulator node reports of its run: its ``/diagnostics`` values, its real-time
figures and their verdict (:mod:`arm_sim.realtime_verdict`), and the line it logs when
it stops.  Read from the node's core, stepper, physics and hand-off (no ROS import)."""

from __future__ import annotations

from arm_msgs_py import diagnostics as diag
from arm_sim.realtime_verdict import RealTimeFigures, verdict_text

__all__ = ["diagnostics", "realtime_figures", "stop_line"]


def realtime_figures(node, latencies=None) -> RealTimeFigures:
    """The run's real-time figures (``latencies``: a snapshot taken under the lock)."""
    core, stepper = node.core, node.stepper
    return RealTimeFigures(
        ticks=core.stats.ticks,
        late=stepper.late,
        p50_us=core.latency(50, latencies),
        p99_us=core.latency(99, latencies),
        answered=core.answered(),
        worst_us=stepper.max_lateness * 1e6,
        worst_at_s=stepper.max_lateness_stamp,
        period_s=node.physics.dt,
    )


def stop_line(node) -> str:
    """The line the simulator logs when it stops: every figure of the run."""
    core, stepper, handoff = node.core, node.stepper, node.handoff
    return (
        f"stopping after {core.stats.ticks} ticks: {core.rate():.0f} ticks/s, late ticks "
        f"{stepper.late}, state-to-command latency p50 {core.latency(50):.0f} us, p99 "
        f"{core.latency(99):.0f} us, answered {100.0 * core.answered():.2f} %, worst lateness "
        f"{stepper.max_lateness * 1e6:.0f} us (at t = {stepper.max_lateness_stamp:.3f} s, "
        f"monotonic {stepper.max_lateness_at:.3f} s), publish batches dropped "
        f"{handoff.dropped}, publish errors {handoff.errors}"
        + (f" (last: {handoff.last_error})" if handoff.errors else "")
    )


def diagnostics(node) -> tuple[float, int, str, dict]:
    """``(sim time, level, message, values)`` of the simulator's status now."""
    core, physics, stepper = node.core, node.physics, node.stepper
    with core.lock:  # one consistent snapshot of the core (the percentiles after it)
        status = core.status()
        s = core.stats
        latencies = s.latencies.values()
        values = {
            diag.SIM_TIME: f"{physics.t:.6f}",
            diag.TICKS: s.ticks,
            diag.TICKS_PER_S: f"{core.rate():.1f}",
            diag.LATE_TICKS: stepper.late,
            diag.MAX_LATENESS_US: f"{stepper.max_lateness * 1e6:.0f}",
            diag.REJECTED_COMMANDS: s.rejected,
            diag.STALE_COMMANDS: s.stale,
            diag.COMMAND_FAULTS: s.faults,
            diag.SATURATED: physics.saturated.tolist(),
            diag.ANSWERED: f"{core.answered():.5f}",
            diag.PUBLISHED_STATES: s.published,
            diag.ANSWERED_STATES: s.answered,
            diag.ENGINE: physics.engine,
            diag.GRAPH: node.graph,
            **node.path.diagnostics(),
            diag.PUBLISH_DROPPED: node.handoff.dropped,
            diag.PUBLISH_ERRORS: node.handoff.errors,
            diag.CONTACT_TICKS: node.contact_ticks,
            diag.PEAK_CONTACT_FORCE: f"{node.peak_contact_force:.3f}",
        }
        t = physics.t
    figures = realtime_figures(node, latencies)
    values[diag.LATENCY_P50_US] = f"{figures.p50_us:.0f}"
    values[diag.LATENCY_P99_US] = f"{figures.p99_us:.0f}"
    values[diag.WORST_TICK_S] = f"{figures.worst_at_s:.6f}"
    if not node.lockstep:
        values[diag.REAL_TIME] = verdict_text(figures)
    message = {"stopped": diag.STOPPED, "fault": "no command: safe torque applied"}.get(
        status, status
    )
    level = diag.ERROR if status == "fault" else diag.OK
    refusing = node.path.fault_reason
    if refusing is not None:
        level, message = diag.ERROR, refusing
    return t, level, message, values
