"""Writing rosbag2 bags (MCAP storage): the one home of bag writing, for the recorder
and for recovery alike.  No ROS import: recovering a bag needs rosbags only.
"""

from __future__ import annotations

import functools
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

try:  # rosbags' own zstd: the standard library's from Python 3.14, the backport before
    from compression import zstd
except ImportError:
    from backports import zstd

from arm_msgs_py.names import BAG_COMPRESSIONS
from arm_msgs_py.qos import TOPIC_QOS, QosSpec

__all__ = ["ZSTD_LEVEL", "BagWriter", "offered_qos", "open_writer", "rosbags_qos"]

ZSTD_LEVEL = 1  # the chunk compression level (rosbag2's zstd_fast preset)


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
    if compression == "zstd":
        # level 1, as rosbag2's zstd_fast preset: a recorder that keeps up matters more than
        # the last few percent of size (the q5 bag: 2.6 MiB instead of 2.3)
        storage.compressor = functools.partial(zstd.compress, level=ZSTD_LEVEL)
    close_chunk = storage.close_chunk

    def close_and_flush() -> None:
        close_chunk()
        storage.bio.flush()

    storage.close_chunk = close_and_flush
    close = writer.close

    def close_and_name_the_distro() -> None:
        close()
        name_the_distro(Path(path) / "metadata.yaml")

    writer.close = close_and_name_the_distro
    return writer


ROS_DISTRO = "jazzy"  # the message definitions the bags are written with (ROS2_JAZZY)


def name_the_distro(metadata: Path) -> None:
    """``ros_distro: jazzy`` in a bag's metadata.yaml, where rosbags writes its own name
    (``ros2 bag info`` prints it as the bag's ROS Distro)."""
    import yaml

    doc = yaml.safe_load(metadata.read_text())
    doc["rosbag2_bagfile_information"]["ros_distro"] = ROS_DISTRO
    metadata.write_text(yaml.safe_dump(doc, sort_keys=False))


class BagWriter:
    """A rosbag2 bag, written as one .mcap or split by size and duration, as rosbag2's
    ``max_bag_size`` [bytes] and ``max_bag_duration`` [s of log time] split it (0: never).

    Split bags are one directory with ``<name>_0.mcap``, ``<name>_1.mcap``, ... and one
    metadata.yaml listing them; rosbags (so ``analyze``) and Foxglove read each file.
    Each split is written by :func:`open_writer` (flushed chunks) in a hidden directory
    beside them and moved into place when it is finished: a killed recorder leaves the
    finished splits and the chunks of the current one, which ``--recover`` reads in
    order.
    """

    def __init__(
        self,
        path: Path,
        compression: str = "zstd",
        max_size: int = 0,
        max_duration_ns: int = 0,
        custom_data: dict[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.compression = compression
        self.max_size = int(max_size)
        self.max_duration_ns = int(max_duration_ns)
        self.custom_data = dict(custom_data or {})
        self.split = self.max_size > 0 or self.max_duration_ns > 0
        self._connections: list[tuple[str, str, object, list]] = []
        self._conns: list = []  # the current writer's connection of each added one
        self._done: list[dict] = []  # the finished splits' metadata
        self._start_ns: int | None = None
        if self.split:
            self.path.mkdir(parents=True)
        self._open()

    def _part(self, k: int) -> Path:
        return self.path / f".{self.path.name}_{k}"

    def _open(self) -> None:
        path = self._part(len(self._done)) if self.split else self.path
        self.writer = open_writer(path, self.compression)
        for key, value in self.custom_data.items():
            self.writer.set_custom_data(key, value)
        self._conns = [
            self.writer.add_connection(t, m, typestore=ts, offered_qos_profiles=q)
            for t, m, ts, q in self._connections
        ]
        self._start_ns = None

    def add_connection(self, topic: str, msgtype: str, typestore, offered_qos_profiles) -> int:
        """Add a topic; returns the key to :meth:`write` its messages with."""
        self._connections.append((topic, msgtype, typestore, offered_qos_profiles))
        self._conns.append(
            self.writer.add_connection(
                topic, msgtype, typestore=typestore, offered_qos_profiles=offered_qos_profiles
            )
        )
        return len(self._conns) - 1

    def write(self, key: int, t_ns: int, data: bytes) -> None:
        if self.split and self._start_ns is not None and self._full(t_ns):
            self._rotate()
        if self._start_ns is None:
            self._start_ns = t_ns
        self.writer.write(self._conns[key], t_ns, data)

    def _full(self, t_ns: int) -> bool:
        if self.max_duration_ns and t_ns - self._start_ns >= self.max_duration_ns:
            return True
        storage = self.writer.storage  # the file so far and the chunk being filled
        return (
            bool(self.max_size) and storage.bio.tell() + storage.chunk.bio.tell() >= self.max_size
        )

    def _rotate(self) -> None:
        import shutil

        import yaml

        k = len(self._done)
        self.writer.close()
        part = self._part(k)
        name = f"{self.path.name}_{k}.mcap"
        (part / f"{part.name}.mcap").rename(self.path / name)
        info = yaml.safe_load((part / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        info["files"][0]["path"] = name
        self._done.append(info)
        shutil.rmtree(part)
        self._open()

    def close(self) -> None:
        import shutil

        import yaml

        if not self.split:
            self.writer.close()
            return
        if self._start_ns is not None or not self._done:
            self._rotate()  # the last split in place (then an empty one is opened, and dropped)
        self.writer.close()
        shutil.rmtree(self._part(len(self._done)), ignore_errors=True)
        first = self._done[0]
        files = [i["files"][0] for i in self._done]
        topics: dict[str, dict] = {}
        for info in self._done:
            for entry in info["topics_with_message_count"]:
                name = entry["topic_metadata"]["name"]
                if name in topics:
                    topics[name]["message_count"] += entry["message_count"]
                else:
                    topics[name] = dict(entry)
        start = min(f["starting_time"]["nanoseconds_since_epoch"] for f in files)
        end = max(
            f["starting_time"]["nanoseconds_since_epoch"] + f["duration"]["nanoseconds"]
            for f in files
        )
        info = {
            **first,
            "relative_file_paths": [f["path"] for f in files],
            "files": files,
            "message_count": sum(f["message_count"] for f in files),
            "topics_with_message_count": list(topics.values()),
            "starting_time": {"nanoseconds_since_epoch": start},
            "duration": {"nanoseconds": end - start},
        }
        text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
        (self.path / "metadata.yaml").write_text(text)
