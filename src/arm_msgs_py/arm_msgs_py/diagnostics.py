"""The /diagnostics contract: status names, value keys and reading a status back.

Pure Python: :func:`parse_diagnostics` reads any object with the fields of
``diagnostic_msgs/DiagnosticArray`` (an rclpy message or one that rosbags
deserialised).  :func:`arm_msgs_py.convert.diagnostics_msg` builds the message.
"""

from __future__ import annotations

from typing import Any, NamedTuple

__all__ = [
    "ERROR",
    "OK",
    "SIMULATOR",
    "STOPPED",
    "HOLDING",
    "WARN",
    "Status",
    "parse_diagnostics",
    "status_name",
]

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels

SIMULATOR = "simulator"  # the simulator's node name: its status is arm/simulator

# simulator status messages and keys
STOPPED = "stopped"
HOLDING = "holding"  # lockstep: a state held back at a time of hold_at
SIM_TIME = "sim_time"
TICKS = "ticks"
TICKS_PER_S = "ticks_per_s"
LATE_TICKS = "late_ticks"  # real-time steps that started over one period after their deadline
MAX_LATENESS_US = "max_lateness_us"  # the worst start of a real-time step after its deadline
WORST_TICK_S = "worst_tick_s"  # the sim time of that step [s]
REAL_TIME = "real_time"  # real time: "real time held", or "real time did not hold: ..."
LATENCY_P50_US = "latency_p50_us"
LATENCY_P99_US = "latency_p99_us"
REJECTED_COMMANDS = "rejected_commands"
STALE_COMMANDS = "stale_commands"
COMMAND_FAULTS = "command_faults"
SATURATED = "saturated"
ANSWERED = "answered"  # fraction of published states answered by their own command
PUBLISHED_STATES = "states_published"  # states published so far (ANSWERED's denominator)
ANSWERED_STATES = "states_answered"  # of them, answered by their own command while current
ENGINE = "engine"  # native | mujoco
COMMAND_PUBLISHERS = "command_publishers"  # publishers of /arm/joint_commands (one: the controller)
STATE_PUBLISHERS = "state_publishers"  # publishers of /joint_states (one: the simulator)
GRAPH = "graph"  # the graph's identity (arm_msgs_py.sources)
FOREIGN_COMMANDS = "foreign_commands"  # commands of another graph's controller: refused
CONTACT_TICKS = "contact_ticks"  # ticks that ended with the arm touching an obstacle
PEAK_CONTACT_FORCE = "peak_contact_force_n"  # the largest net contact force so far [N]
LOOP = "loop"  # composed (the controller in the simulator's loop) | separate
PUBLISH_DROPPED = "publish_batches_dropped"  # real-time ticks whose messages the hand-off dropped
PUBLISH_ERRORS = "publish_errors"  # publications that raised on the publishing thread

# controller keys
REJECTED_STATES = "rejected_states"
FOREIGN_STATES = "foreign_states"  # states of another graph's simulator: refused, never answered
REJECTED_SETPOINTS = "rejected_setpoints"
SETPOINT_WAITS_TIMED_OUT = "setpoint_waits_timed_out"
STACK_FALLBACKS = "stack_fallbacks"  # ticks whose stack could not be evaluated: fallback torque
TORQUE_LIMITED = "torque_limited"  # ticks whose torque the controller's torque_limits cut
LEVELS_CUT = "levels_cut"  # the levels cut last, as name:scale (1: untouched, 0: dropped)
BARRIER_TICKS = "barrier_ticks"  # ticks at which an obstacle barrier row was in the hierarchy
BARRIER_ROWS_MAX = "barrier_rows_max"  # the most barrier rows in the hierarchy at one tick
DISTURBANCE = "disturbance_estimate_Nm"  # the disturbance observer's last estimate, per joint
SIMULATOR_LOST = "simulator lost"


def status_name(node: str) -> str:
    """The DiagnosticStatus name of a node of the graph: ``arm/<node>``."""
    return f"arm/{node}"


class Status(NamedTuple):
    level: int
    message: str
    hardware_id: str
    values: dict[str, str]

    def number(self, key: str, default: float = float("nan")) -> float:
        """A value as a float (``default`` if absent or not a number)."""
        try:
            return float(self.values[key])
        except (KeyError, ValueError):
            return default


def parse_diagnostics(msg: Any) -> dict[str, Status]:
    """``{status name: Status}`` of a DiagnosticArray."""
    out = {}
    for st in msg.status:
        out[str(st.name)] = Status(
            int.from_bytes(st.level, "little") if isinstance(st.level, bytes) else int(st.level),
            str(st.message),
            str(st.hardware_id),
            {str(kv.key): str(kv.value) for kv in st.values},
        )
    return out
