"""The recorder node's parameter table (:data:`RECORDER`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from arm_msgs_py import names
from arm_msgs_py.paramspec import NodeParameters, ParamError, ParamSpec
from arm_msgs_py.sources import GRAPH_ID, check_graph_id

__all__ = [
    "RECORDER",
]


def _check_recorder(p: Mapping[str, Any]) -> Any:
    check_graph_id(p["graph_id"])
    unknown = [t for t in p["topics"] if t not in names.TOPIC_TYPES]
    if unknown:
        raise ParamError(f"topics: unknown {unknown}; known: {sorted(names.TOPIC_TYPES)}")
    recorded = list(p["topics"]) or sorted(names.TOPIC_TYPES)
    waits = list(p["wait_for_publishers"])
    if waits:
        not_recorded = [t for t in waits if t not in recorded]
        if not_recorded:
            raise ParamError(
                f"wait_for_publishers: {not_recorded} not among the recorded topics {recorded}"
            )
        if names.JOINT_STATES in waits or names.JOINT_STATES not in recorded:
            raise ParamError(
                f"wait_for_publishers: the recorder holds back its {names.JOINT_STATES} "
                f"subscription until these topics have a publisher (the simulator's start "
                f"waits for it), so {names.JOINT_STATES} must be recorded and not waited for"
            )
    return RECORDER.values(p)  # typed and frozen


RECORDER = NodeParameters(
    "recorder",
    (
        GRAPH_ID,
        ParamSpec(
            "output",
            "string",
            "",
            "bag directory to create (must not exist); '' = bags/run_<date>_<time>",
            read_only=True,
        ),
        ParamSpec(
            "topics",
            "string_array",
            [],
            f"topics to record; [] = all of {sorted(names.TOPIC_TYPES)}",
            read_only=True,
        ),
        ParamSpec(
            "wait_for_publishers",
            "string_array",
            [],
            f"topics that must be recorded from their first message: {names.JOINT_STATES} "
            "is subscribed to (a simulator waiting for the recorder starts) only once each has "
            "a matched publisher; bringup names its nodes' control topics; [] = at once",
            read_only=True,
        ),
        ParamSpec(
            "scenario_files",
            "string_array",
            [],
            "scenario parameter files of the run, merged into the bag's metadata (custom_data "
            "arm.scenario); optional: the nodes' /arm/configuration in the bag says the same",
            read_only=True,
        ),
        ParamSpec(
            "compression",
            "string",
            "zstd",
            "MCAP chunk compression: zstd (Foxglove reads it natively) or none",
            choices=names.BAG_COMPRESSIONS,
            read_only=True,
        ),
        ParamSpec(
            "max_bag_size",
            "integer",
            0,
            "split the bag into files of about this many bytes, as rosbag2 does (0 = one file)",
            low=0,
            read_only=True,
        ),
        ParamSpec(
            "max_bag_duration",
            "double",
            0.0,
            "split the bag into files of this much sim time [s], as rosbag2 does (0 = one file)",
            low=0.0,
            read_only=True,
        ),
    ),
    _check_recorder,
)
