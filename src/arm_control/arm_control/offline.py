"""Offline closed loop: physics + trajectory + controller, without ROS.

The same objects the nodes use, in the same order as the lockstep graph: the
simulator publishes the state for t_k, the trajectory (started from the state
at t_0) gives the setpoint for t_k, the controller answers with a torque, and
the physics integrates one control period with that torque held.

    python -m arm_control.offline config/scenarios/q5_obstacle_avoidance.yaml

prints the run's metrics.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from arm_control.metrics import compute_metrics, format_table
from arm_control.rundata import RunData
from arm_control.setpoints import SetpointGenerator, measured_start
from arm_sim.scenario import Scenario, check_scenario, load_scenario

__all__ = ["RunData", "run_scenario"]

# the nodes the closed loop runs
NODES = ("simulator", "controller", "trajectory")


def run_scenario(scenario: Scenario | str | Path, duration: float | None = None) -> RunData:
    """Run a scenario (a file path or a loaded :class:`Scenario`) closed loop, offline.

    The scenario is validated as a whole, as bringup does.  The controller's
    :class:`~arm_control.setpoint_buffer.SetpointBuffer` decides which setpoint
    each state gets, as in the node: after the trajectory's ``stop_time`` it
    holds the last setpoint at rest.
    """
    scen = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    built = check_scenario(scen, required=NODES)
    sim, ctl, traj = (built[n] for n in NODES)
    physics, controller, buffer = sim.physics, ctl.controller, ctl.buffer
    generator = SetpointGenerator(traj.trajectory, traj.start_from_measured)
    T = scen.duration() if duration is None else float(duration)
    dt = physics.dt
    steps = int(round(T / dt))
    n = physics.arm.n
    physics.reset(sim.q0, sim.qd0)
    truth = physics.arm

    K = steps + 1
    t = np.empty(K)
    q = np.empty((K, n))
    qd = np.empty((K, n))
    tau = np.zeros((K, n))
    ee = np.empty((K, 3))
    coords = generator.planned.coordinates
    sp = {c: np.full((K, 3), np.nan) for c in coords}
    rows = controller.stack.row_slices()
    total = rows[-1].stop if rows else 0
    errors = np.empty((K, total))
    act = np.empty((K, total))
    for k in range(K):
        tk = t[k] = physics.t
        q[k], qd[k] = physics.q, physics.qd
        stamp_ns = int(round(tk * 1e9))
        ee[k] = truth.forward_kinematics(q[k])
        if not generator.started:
            generator.start(measured_start(q[k], ee[k, 1:]))
        if traj.publishes_at(tk):
            ref = generator.sample(tk)
            buffer.add(stamp_ns, ref)
            for i, c in enumerate(coords):
                sp[c][k] = (ref.position[i], ref.velocity[i], ref.acceleration[i])
        # every setpoint that will come has come: waiting longer changes nothing
        found = buffer.lookup(stamp_ns, waited=math.inf)
        out = controller.update(tk, q[k], qd[k], found.reference)
        if out.result is not None:
            errors[k], act[k], _ = out.result.columns()
        else:  # the fallback torque: no task rows this tick
            errors[k] = act[k] = np.nan
        if k < steps:
            physics.advance(out.tau)
            tau[k] = physics.tau_applied
    if steps:
        tau[-1] = tau[-2]
    names = controller.stack.names
    return RunData(
        t=t,
        q=q,
        qd=qd,
        tau=tau,
        ee=ee,
        setpoint=sp,
        task_errors={name: errors[:, r] for name, r in zip(names, rows)},
        activation={name: act[:, r] for name, r in zip(names, rows)},
        task_stack=controller.stack.names,
        params={node: scen.params(node) for node in built},
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="offline", description="Run a scenario closed loop without ROS."
    )
    parser.add_argument("scenario", help="scenario parameter file (config/scenarios/*.yaml)")
    parser.add_argument(
        "--duration", type=float, default=None, help="sim time to run [s] (default: the scenario's)"
    )
    parser.add_argument("--json", action="store_true", help="print the metrics as JSON")
    args = parser.parse_args(argv)
    try:
        data = run_scenario(args.scenario, args.duration)
    except (ValueError, OSError) as exc:
        print(f"offline: {exc}", file=sys.stderr)
        return 2
    metrics = compute_metrics(data)
    print(json.dumps(metrics, indent=2) if args.json else format_table(metrics))
    return 0


if __name__ == "__main__":
    sys.exit(main())
