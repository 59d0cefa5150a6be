"""Offline closed loop: the graph's three protocol cores, without ROS.

The simulator's :class:`~arm_sim.stepping.SteppingCore`, the trajectory's
:class:`~arm_control.schedule.SetpointSchedule` and the controller's
:class:`~arm_control.control_loop.ControlLoop` are the objects the nodes drive;
here an in-memory transport (:class:`Bus`) carries their messages in the order
the lockstep graph does, on a virtual wall clock that advances only while
nothing is in flight (so a wait times out exactly as a node's would, and
otherwise never).  The graph and the offline loop therefore step alike by
construction.  A :class:`ControllerOutage` replays a controller that stops
answering (the simulator's fault) and comes back.  Overlays (``--params``) and
timed parameter changes (``bringup.set_parameters``) are taken as bringup takes
them: a change lands before the state of the first tick at or after its time is
answered, as the lockstep graph's simulator holds that state until bringup has
made it.

    python -m arm_control.offline config/scenarios/q5_obstacle_avoidance.yaml \
        [--params config/drills/q5_lose_barrier.yaml ...] [--duration S] [--json]

prints the run's metrics.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import NamedTuple

import numpy as np

from arm_control.controller_params import OPTION_NAMES, apply_options
from arm_control.metrics import compute_metrics, format_table
from arm_control.rundata import RunData
from arm_sim.scenario import (
    Scenario,
    add_scenario_arguments,
    check_scenario,
    checked_changes,
    load_scenario,
    scenario_arguments,
)
from arm_sim.stepping import PROTOCOL_PARAMS, TIME_EPS, SteppingCore

__all__ = ["Bus", "ControllerOutage", "RunData", "run_scenario"]

# the nodes the closed loop runs
NODES = ("simulator", "controller", "trajectory")


class ControllerOutage(NamedTuple):
    """A controller that stops answering and comes back (a drill of the simulator's
    fault): it takes no state stamped ``silent_from_ns`` or later until the simulator
    has published ``resume_ns``; then it answers the state ``answer_ns`` (one it had
    received, ``silent_from_ns <= answer_ns <= resume_ns``) and is live again."""

    silent_from_ns: int
    answer_ns: int
    resume_ns: int
    # the torque of that answer, when it is known (a bag has it): what a stopped controller
    # answers on its return depends on where the stop caught it (a state waiting for its
    # setpoint is answered with what was there), so a replay may take it as given
    answer_tau: tuple[float, ...] | None = None


class Bus:
    """The in-memory transport of one run: messages between the cores, first in, first
    out, and the virtual wall clock :attr:`now` [s]."""

    def __init__(self, n: int, steps: int, dt: float, coords, rows: int, frame: int = 3) -> None:
        K = steps + 1
        self.now = 0.0
        self.dt = dt
        self._dt_ns = int(round(dt * 1e9))
        self._half_ns = self._dt_ns // 2
        self._setpoints: list = []  # (sample, Reference) as published, written out at the end
        self.queue: deque = deque()
        self.t = np.full(K, np.nan)
        self.q = np.full((K, n), np.nan)
        self.qd = np.full((K, n), np.nan)
        self.tau = np.zeros((K, n))
        self.ee = np.full((K, frame), np.nan)  # the frame's operational coordinates
        self.sp = {c: np.full((K, 3), np.nan) for c in coords}
        self.errors = np.full((K, rows), np.nan)
        self.act = np.full((K, rows), np.nan)
        self.coords = tuple(coords)
        self.stepping_on = False
        self.outages: list[ControllerOutage] = []  # those still to come, in time order
        self.held_state = None  # the outage's answer state, kept for the comeback
        self.sim: SteppingCore | None = None
        self.schedule = None
        self.loop = None
        self.log_lines: list[tuple[str, str]] = []
        self.changes: list = []  # timed parameter changes still to come, in time order
        self.controller = None  # the controller and its node options, for the changes
        self.options = None  # CONTROLLER_OPTIONS.Values
        self.stack_names: tuple = ()  # the stack the task-error columns are of

    def clock(self) -> float:
        return self.now

    def index(self, stamp_ns: int) -> int:
        """The sample of a stamp (the run starts at t = 0, one sample per period)."""
        return (stamp_ns + self._half_ns) // self._dt_ns

    # --------------------------------------------------- the simulator's outputs
    def state(self, stamp_ns: int, ticks: int) -> None:
        ph = self.sim.physics
        k = ph.steps  # the sample of this state: the run starts at t = 0
        if k >= len(self.t):
            return
        self.t[k] = ph.t
        q, qd = self.q[k], self.qd[k]  # rows written once: the messages' contents
        ph.write_state(q, qd, self.tau[k - 1] if ticks > 0 else None)
        ph.arm.end_effector(q, self.ee[k])
        # a timed change lands before this state is answered (the graph holds it till then)
        while self.changes and ticks > 0 and self.changes[0].t <= ph.t + TIME_EPS:
            self._change(self.changes.pop(0))
        # as the graph delivers them: the trajectory's inputs (what its node still listens
        # to: the states until /clock drives it), then the controller's
        put = self.queue.append
        for call in self.schedule.inputs_of_state(stamp_ns, q, self.sim.clock_due(ticks)):
            put(call)
        put((self._to_controller, stamp_ns, q, qd))

    def stepping(self, on: bool) -> None:
        self.stepping_on = on

    def _change(self, c) -> None:
        """One timed parameter change, as the node takes it (checked before the run)."""
        if c.node == "controller":
            if c.name in OPTION_NAMES:
                self.options = apply_options(self.loop, self.options, {c.name: c.value})
            else:
                self.controller.commit(self.controller.prepare({c.name: c.value}))
        elif c.node == "simulator":
            if c.name in PROTOCOL_PARAMS and c.name != "hold_at":
                self.sim.set(**{c.name: c.value})
        else:
            raise ValueError(
                f"offline: a timed change of {c.node} {c.name} is not replayed offline "
                "(the controller's and the simulator's are)"
            )

    def log(self, level: str, message: str, every_tick: bool = False) -> None:
        self.log_lines.append((level, message))

    # ---------------------------------------------------- the trajectory's output
    def setpoint(self, stamp_ns: int, ref) -> None:
        self._setpoints.append((self.index(stamp_ns), ref))
        self.queue.append((self.loop.setpoint, stamp_ns, ref))

    def finish(self) -> None:
        """Write the setpoints published into the run's arrays."""
        K = len(self.t)
        for k, ref in self._setpoints:
            if k < K:
                for i, c in enumerate(ref.coordinates):
                    if c in self.sp:
                        self.sp[c][k] = (ref.position[i], ref.velocity[i], ref.acceleration[i])

    # ---------------------------------------------------- the controller's output
    def resend(self, stamp_ns: int, tau) -> None:
        raise AssertionError("offline: no state is sent twice (nothing is lost)")

    def command(self, stamp_ns: int, out, tick: int) -> None:
        k = self.index(stamp_ns)
        if out.result is not None and self.controller.stack.names == self.stack_names:
            errors, act, _ = out.result.columns()  # (the first stack's columns)
            self.errors[k], self.act[k] = errors, act
        self.queue.append((self.sim.command, stamp_ns, out.tau))  # new each tick: no copy

    @property
    def outage(self) -> ControllerOutage | None:
        return self.outages[0] if self.outages else None

    def _to_controller(self, stamp_ns: int, q, qd) -> None:
        o = self.outage
        if o is not None and stamp_ns >= o.silent_from_ns:
            if stamp_ns == o.answer_ns:
                self.held_state = (stamp_ns, q, qd)
            if stamp_ns < o.resume_ns:
                return  # silent
            self.outages.pop(0)  # back: the state it had first, then this one
            held, self.held_state = self.held_state, None
            if o.answer_tau is not None:  # the answer as it was given
                self.loop.last_state_ns = max(self.loop.last_state_ns, o.answer_ns)
                self.queue.append((self.sim.command, o.answer_ns, np.array(o.answer_tau)))
                if stamp_ns == o.answer_ns:
                    return
            elif held is not None and held[0] != stamp_ns:
                self.loop.state(*held, clock_ns=held[0])
        self.loop.state(stamp_ns, q, qd, clock_ns=stamp_ns)

    @property
    def controller_live(self) -> bool:
        o = self.outage
        return o is None or self.sim.stamp_ns < o.silent_from_ns

    # ---------------------------------------------------------------- the run
    def run(self) -> None:
        """Start the simulator, then deliver until it stops: while nothing is in flight,
        the virtual wall clock advances one period, the watches run, and in real-time
        stepping (a fault) the simulator steps."""
        sim = self.sim
        sim.watch(ready=True)
        idle = 0
        while not sim.stopped:
            if self.queue:
                fn, *args = self.queue.popleft()
                fn(*args)
                idle = 0
                continue
            self.now += self.dt
            idle += 1
            if idle > 10**7:
                raise RuntimeError("offline: the loop stalled (nothing in flight, no step)")
            # an outage is a controller gone from the graph: lockstep faults on that
            sim.watch(ready=True, controller=self.controller_live)
            if self.controller_live:
                self.loop.watch()
            if self.stepping_on:
                sim.realtime_tick()


def run_scenario(
    scenario: Scenario | str | Path,
    duration: float | None = None,
    outage: ControllerOutage | Sequence[ControllerOutage] | None = None,
    params: Sequence[str | Path] = (),
) -> RunData:
    """Run a scenario (a file path or a loaded :class:`Scenario`) closed loop, offline.

    The scenario is validated as a whole, as bringup does; the run ends at
    ``duration`` (default: the scenario's), as bringup's does, with the state at
    that time.  ``outage``: a controller fault drill (see :class:`ControllerOutage`), or
    several, in time order.  ``params``: overlays on a scenario file, later ones win.
    The task errors are recorded for the scenario's own stack (until a timed change
    switches it).
    """
    if isinstance(scenario, (str, Path)):
        scen = load_scenario(scenario, *params)
    elif params:
        raise ValueError("params: overlays go with a scenario file, not a loaded Scenario")
    else:
        scen = scenario
    built = check_scenario(scen, required=(*NODES, "bringup"))
    changes = checked_changes(scen, NODES, built["bringup"]["set_parameters"])
    sim, ctl, traj = (built[n] for n in NODES)
    physics, controller = sim.physics, ctl.controller
    T = scen.duration() if duration is None else float(duration)
    dt = physics.dt
    steps = int(round(T / dt))
    physics.reset(sim.q0, sim.qd0)
    rows = controller.stack.row_slices()
    bus = Bus(
        physics.arm.n,
        steps,
        dt,
        traj.trajectory.coordinates,
        rows[-1].stop if rows else 0,
        len(physics.arm.coordinates),
    )
    protocol = {k: sim.params[k] for k in PROTOCOL_PARAMS}
    # (the bus makes the timed changes itself: nothing to hold for)
    protocol.update(start_delay=0.0, stop_time=steps * dt, hold_at=())
    bus.sim = SteppingCore(physics, bus, lockstep=True, clock=bus.clock, **protocol)
    bus.schedule = traj.schedule(bus)
    # setpoints are expected until the trajectory stops (its node then leaves the topic)
    bus.loop = ctl.loop(bus, expected=lambda: not bus.schedule.stopped, clock=bus.clock)
    bus.controller, bus.options = controller, ctl.options
    bus.stack_names = controller.stack.names
    coordinates = {t.name: tuple(t.coordinates) for t in controller.stack.tasks}
    bus.changes = sorted(changes, key=lambda c: c.t)
    bus.outages = (
        [] if outage is None else [outage] if isinstance(outage, ControllerOutage) else list(outage)
    )
    bus.run()
    bus.finish()
    if steps:
        bus.tau[-1] = bus.tau[-2]
    names = bus.stack_names
    return RunData(
        t=bus.t,
        q=bus.q,
        qd=bus.qd,
        tau=bus.tau,
        ee=bus.ee,
        setpoint=bus.sp,
        task_errors={name: bus.errors[:, r] for name, r in zip(names, rows)},
        activation={name: bus.act[:, r] for name, r in zip(names, rows)},
        task_stack=names,
        params={node: scen.params(node) for node in built},
        task_coordinates=coordinates,
        configured_by="scenario files",
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="offline", description="Run a scenario closed loop without ROS."
    )
    add_scenario_arguments(parser)
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON")
    args = parser.parse_args(argv)
    scenario_arguments(parser, args)
    try:
        data = run_scenario(args.scenario, args.duration, params=args.params)
    except (ValueError, OSError) as exc:
        print(f"offline: {exc}", file=sys.stderr)
        return 2
    metrics = compute_metrics(data)
    print(json.dumps(metrics, indent=2) if args.json else format_table(metrics))
    return 0


if __name__ == "__main__":
    sys.exit(main())
