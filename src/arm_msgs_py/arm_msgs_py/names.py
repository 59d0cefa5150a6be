"""Topic names, frames, joint and coordinate names (pure Python, no ROS import)."""

from __future__ import annotations

__all__ = [
    "CLOCK",
    "COMMANDS",
    "CONTACT_FORCE",
    "DIAGNOSTICS",
    "EE_POSE",
    "GOAL",
    "JOINT_TRAJECTORY",
    "BAG_COMPRESSIONS",
    "CONFIGURATION",
    "EVENT_TOPICS",
    "INPUT_TOPICS",
    "ROBOT_DESCRIPTION",
    "JOINT_STATES",
    "LOOP_TOPICS",
    "MARKERS",
    "OPERATIONAL",
    "SETPOINT",
    "TASK_ERRORS",
    "TOPIC_TYPES",
    "WORLD_FRAME",
    "POSITIONS",
    "coordinate_names",
    "check_namespace",
    "is_angle",
    "local",
    "joint_names",
    "split_task_error_label",
    "task_error_label",
]

CLOCK = "/clock"
JOINT_STATES = "/joint_states"
SETPOINT = "/arm/setpoint"
COMMANDS = "/arm/joint_commands"
MARKERS = "/arm/markers"
EE_POSE = "/arm/ee_pose"
GOAL = "/arm/goal"  # a clicked point: the trajectory re-plans x, y to it
# a whole trajectory (many points, time_from_start), as joint_trajectory_controller takes
# one: the trajectory node re-plans through its points
JOINT_TRAJECTORY = "/arm/joint_trajectory"
TASK_ERRORS = "/arm/task_errors"
DIAGNOSTICS = "/diagnostics"
# the net force the obstacles exert on the arm (the MuJoCo engine's contacts), in world:
# published on every tick in contact, and once with zeros when the contact ends
CONTACT_FORCE = "/arm/contact_force"
# each node's configuration (its parameters, YAML in a std_msgs/String), latched: published
# when it starts and after every change, so a bag knows what ran when
CONFIGURATION = "/arm/configuration"
# the URDF of the simulated arm (std_msgs/String, latched), as robot_state_publisher publishes it
ROBOT_DESCRIPTION = "/robot_description"
WORLD_FRAME = "world"

# every topic of the graph and its type (what the recorder records by default)
TOPIC_TYPES = {
    CLOCK: "rosgraph_msgs/msg/Clock",
    JOINT_STATES: "sensor_msgs/msg/JointState",
    SETPOINT: "trajectory_msgs/msg/JointTrajectory",
    COMMANDS: "sensor_msgs/msg/JointState",
    MARKERS: "visualization_msgs/msg/MarkerArray",
    EE_POSE: "geometry_msgs/msg/PoseStamped",
    GOAL: "geometry_msgs/msg/PointStamped",
    JOINT_TRAJECTORY: "trajectory_msgs/msg/JointTrajectory",
    TASK_ERRORS: "sensor_msgs/msg/JointState",
    DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray",
    CONTACT_FORCE: "geometry_msgs/msg/WrenchStamped",
    CONFIGURATION: "std_msgs/msg/String",
    ROBOT_DESCRIPTION: "std_msgs/msg/String",
}

_BY_LENGTH = sorted(TOPIC_TYPES, key=len, reverse=True)  # the longest name that fits first

# the control topics the loop's nodes other than the simulator publish from their first
# answer on (the simulator's writers are there before it starts): a recording of the whole
# run has a matched publisher of each before the first state goes out (bringup's recorder
# waits for them: arm_sim.recording_start)
LOOP_TOPICS = {"controller": (COMMANDS, TASK_ERRORS), "trajectory": (SETPOINT,)}

# MCAP chunk compressions a recording may use: zstd (rosbag2's zstd_fast preset writes it;
# Foxglove reads it natively), or none
BAG_COMPRESSIONS = ("zstd", "none")

# topics the graph reads from outside it (a user's goals and trajectories): a run may have none
INPUT_TOPICS = frozenset({GOAL, JOINT_TRAJECTORY})
# topics published when something happens (a contact, in the MuJoCo engine): a run may have none
EVENT_TOPICS = frozenset({CONTACT_FORCE})

OPERATIONAL = ("theta", "x", "y")
POSITIONS = ("x", "y", "z")  # a frame's origin [m]; every other coordinate is an angle [rad]


def local(topic: str) -> str:
    """The name a node gives a graph topic when it creates its reader or writer: relative,
    so that the node's namespace holds it (``-r __ns:=/left``: ``/left/joint_states``), as
    every ROS node names its topics.  The constants above are the graph's names in the root
    namespace; they name the topics of a bag and of the analysis, whatever the namespace.
    ``/clock`` stays absolute: rclpy's time source reads ``/clock`` itself, so a namespaced
    graph remaps it (``-r /clock:=/left/clock``), as bringup ``--namespace`` does."""
    if not topic.startswith("/"):
        raise ValueError(f"{topic!r}: a graph topic is named from the root, with a leading /")
    return topic if topic == CLOCK else topic[1:]


def split_namespace(topic: str) -> tuple[str, str | None]:
    """``(namespace, graph topic)`` of a topic's full name: ``/left/arm/joint_commands`` is
    ``("/left", "/arm/joint_commands")``, ``/joint_states`` is ``("", "/joint_states")``;
    ``(topic, None)`` for a topic that is not one of the graph's (:data:`TOPIC_TYPES`)."""
    for base in _BY_LENGTH:
        if topic.endswith(base):  # (base starts with /: a whole name)
            return topic[: -len(base)], base
    return topic, None


def check_namespace(ns: str) -> str:
    """``ns`` as a ROS namespace (``/left``, ``/lab/left``): absolute, tokens of letters,
    digits and underscores not starting with a digit, no trailing ``/``; ValueError says
    what is wrong.  ``/`` is the root."""
    if ns == "/":
        return ns
    if not isinstance(ns, str) or not ns.startswith("/") or ns.endswith("/"):
        raise ValueError(
            f"namespace {ns!r}: a namespace starts with / and does not end with one (/left)"
        )
    for token in ns[1:].split("/"):
        if (
            not token
            or not (token[0].isalpha() or token[0] == "_")
            or not all(c.isascii() and (c.isalnum() or c == "_") for c in token)
        ):
            raise ValueError(
                f"namespace {ns!r}: {token!r} is not a name (letters, digits and _, "
                "not starting with a digit)"
            )
    return ns


def is_angle(coordinate: str) -> bool:
    """Whether a coordinate is an angle [rad]: a joint (the arms' joints are revolute),
    theta, a rotation vector's rx, ry, rz; not x, y, z [m]."""
    return coordinate not in POSITIONS


def joint_names(n: int) -> tuple[str, ...]:
    """``joint1 .. jointN``."""
    return tuple(f"joint{i + 1}" for i in range(n))


def coordinate_names(n: int) -> tuple[str, ...]:
    """Every coordinate a setpoint may name: joint1..N, theta, x, y."""
    return (*joint_names(n), *OPERATIONAL)


def task_error_label(task: str, coordinate: str) -> str:
    """The name of one entry of /arm/task_errors: ``<task>/<coordinate>``."""
    return f"{task}/{coordinate}"


def split_task_error_label(label: str) -> tuple[str, str]:
    """``(task, coordinate)`` of a /arm/task_errors entry name; ValueError if it has no ``/``."""
    task, sep, coordinate = label.partition("/")
    if not sep or not task or not coordinate:
        raise ValueError(f"{TASK_ERRORS}: entry {label!r} is not <task>/<coordinate>")
    return task, coordinate
