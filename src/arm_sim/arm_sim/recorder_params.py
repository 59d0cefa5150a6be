"""The recorder node's parameter table (:data:`RECORDER`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from arm_msgs_py import names
from arm_msgs_py.paramspec import NodeParameters, ParamError, ParamSpec

__all__ = [
    "RECORDER",
]


def _check_recorder(p: Mapping[str, Any]) -> Any:
    unknown = [t for t in p["topics"] if t not in names.TOPIC_TYPES]
    if unknown:
        raise ParamError(f"topics: unknown {unknown}; known: {sorted(names.TOPIC_TYPES)}")
    return RECORDER.values(p)  # typed and frozen


RECORDER = NodeParameters(
    "recorder",
    (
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
