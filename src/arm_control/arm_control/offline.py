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
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from arm_control.config import TRAJECTORY_PARAMS, trajectory_from_params
from arm_control.controller import Controller
from arm_control.errors import ConfigError
from arm_control.metrics import compute_metrics, format_table
from arm_control.setpoints import SetpointGenerator, start_values
from arm_sim.params import SIMULATOR_NODE_PARAMS, ParamError, check_params, physics_from_params
from arm_sim.scenario import load_scenario, scenario_duration

__all__ = ["RunData", "check_scenario", "run_scenario", "scenario_duration"]


@dataclass
class RunData:
    """Time series of one run (offline or read back from a bag), K samples."""

    t: np.ndarray  # (K,) [s]
    q: np.ndarray  # (K, N) [rad]
    qd: np.ndarray  # (K, N) [rad/s]
    tau: np.ndarray  # (K, N) torque applied over [t_k, t_k+1) [N m]
    ee: np.ndarray  # (K, 3) theta, x, y of the end effector
    setpoint: dict[str, np.ndarray] = field(
        default_factory=dict
    )  # coord -> (K, 3) pos, vel, acc (NaN: none)
    task_errors: dict[str, np.ndarray] = field(default_factory=dict)  # task -> (K, m) X_des - X
    activation: dict[str, np.ndarray] = field(default_factory=dict)  # task -> (K, m)
    task_stack: tuple[str, ...] = ()
    params: dict[str, dict[str, Any]] = field(default_factory=dict)  # per node


def _build(scen: Mapping[str, Mapping[str, Any]]):
    try:
        sim_p = check_params(SIMULATOR_NODE_PARAMS, scen.get("simulator", {}))
        traj_p = check_params(TRAJECTORY_PARAMS, scen.get("trajectory", {}))
        rec = scen.get("recorder", {})
        unknown_rec = sorted(
            k for k in rec if k not in ("topics", "output", "scenario_files", "use_sim_time")
        )
        if unknown_rec:
            raise ParamError(f"recorder: unknown parameter(s) {unknown_rec}")
    except ParamError as exc:
        raise ConfigError(str(exc)) from exc
    physics, q0, qd0 = physics_from_params(sim_p)
    controller = Controller.from_params(scen.get("controller", {}))
    trajectory = trajectory_from_params(traj_p)
    n = physics.arm.n
    if controller.arm.n != n:
        raise ConfigError(f"controller.arm has {controller.arm.n} links, simulator.arm has {n}")
    if int(traj_p["num_joints"]) != n:
        raise ConfigError(
            f"trajectory.num_joints is {traj_p['num_joints']}, the arm has {n} joints"
        )
    return physics, q0, qd0, controller, trajectory, traj_p


def check_scenario(scenario: Mapping[str, Mapping[str, Any]] | str | Path) -> None:
    """Validate a whole scenario (every section, strictly: a mistyped name is an error)
    without running it; ConfigError/ScenarioError name the field and say why."""
    scen = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    _build(scen)
    scenario_duration(scen)


def run_scenario(
    scenario: Mapping[str, Mapping[str, Any]] | str | Path,
    duration: float | None = None,
) -> RunData:
    """Run a scenario (a file path or ``load_scenario`` output) closed loop, offline."""
    scen = load_scenario(scenario) if isinstance(scenario, (str, Path)) else scenario
    physics, q0, qd0, controller, trajectory, traj_p = _build(scen)
    generator = SetpointGenerator(trajectory, traj_p["start_from_measured"])
    T = scenario_duration(scen) if duration is None else float(duration)
    dt = physics.dt
    steps = int(round(T / dt))
    n = physics.arm.n
    state = physics.reset(q0, qd0)
    truth = physics.arm

    K = steps + 1
    t = np.empty(K)
    q = np.empty((K, n))
    qd = np.empty((K, n))
    tau = np.zeros((K, n))
    ee = np.empty((K, 3))
    coords = generator.planned.coordinates
    sp = {c: np.full((K, 3), np.nan) for c in coords}
    errors: dict[str, list] = {name: [] for name in controller.stack.names}
    act: dict[str, list] = {name: [] for name in controller.stack.names}
    for k in range(K):
        t[k], q[k], qd[k] = state.t, state.q, state.qd
        X = truth.forward_kinematics(state.q)
        ee[k] = X
        if not generator.started:
            generator.start(start_values(state.q, X[1:]))
        setpoint = generator.sample(state.t)
        for c in coords:
            sp[c][k] = setpoint[c]
        out = controller.update(state.t, state.q, state.qd, setpoint)
        for level in out.result.levels:
            errors[level.name].append(level.error)
            act[level.name].append(level.activation)
        if k < steps:
            state = physics.step(out.tau)
            tau[k] = state.tau_applied
    if steps:
        tau[-1] = tau[-2]
    return RunData(
        t=t,
        q=q,
        qd=qd,
        tau=tau,
        ee=ee,
        setpoint=sp,
        task_errors={k: np.array(v) for k, v in errors.items()},
        activation={k: np.array(v) for k, v in act.items()},
        task_stack=controller.stack.names,
        params={k: dict(v) for k, v in scen.items()},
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
