"""Writing rosbag2 bags (MCAP storage): the one home of bag writing, for the recorder
and for recovery alike.  No ROS import: recovering a bag needs rosbags only.
"""

from __future__ import annotations

from pathlib import Path

from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

from arm_msgs_py.names import BAG_COMPRESSIONS
from arm_msgs_py.qos import TOPIC_QOS, QosSpec

__all__ = ["offered_qos", "open_writer", "rosbags_qos"]


def rosbags_qos(spec: QosSpec) -> Qos:
    """A :class:`~arm_msgs_py.qos.QosSpec` as rosbags stores it in the metadata."""
    zero = QosTime(0, 0)
    return Qos(
        history=QosHistory.KEEP_LAST if spec.history == "keep_last" else QosHistory.KEEP_ALL,
        depth=int(spec.depth),
        reliability=QosReliability.RELIABLE
        if spec.reliability == "reliable"
        else QosReliability.BEST_EFFORT,
        durability=QosDurability.VOLATILE
        if spec.durability == "volatile"
        else QosDurability.TRANSIENT_LOCAL,
        deadline=zero,
        lifespan=zero,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=zero,
        avoid_ros_namespace_conventions=False,
    )


def offered_qos(topic: str) -> list[Qos]:
    """The offered QoS profiles to store for a topic of the graph ([] for another topic)."""
    spec = TOPIC_QOS.get(topic)
    return [rosbags_qos(spec)] if spec is not None else []


def open_writer(path: Path, compression: str = "zstd") -> Writer:
    """A rosbag2 (v9, MCAP) writer whose finished chunks are flushed to disk at once,
    so that a killed recorder leaves every finished chunk readable; with ``zstd`` each
    chunk is compressed (MCAP chunk compression, what rosbag2's ``zstd_fast`` preset
    writes: the bag stays one readable .mcap, about a fifth of the size here)."""
    if compression not in BAG_COMPRESSIONS:
        raise ValueError(f"compression: one of {list(BAG_COMPRESSIONS)}, got {compression!r}")
    writer = Writer(path, version=9, storage_plugin=StoragePlugin.MCAP)
    if compression == "zstd":
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    storage = writer.storage
    close_chunk = storage.close_chunk

    def close_and_flush() -> None:
        close_chunk()
        storage.bio.flush()

    storage.close_chunk = close_and_flush
    return writer
