"""Recovering what a killed recorder left behind (no ROS import: rosbags and mcap only).

A recorder stopped by SIGKILL leaves a ``.mcap`` without summary or footer and
no metadata.yaml.  Every chunk it finished was flushed to disk; :func:`recover`
reads the file record by record with the mcap library's stream reader (which
decompresses and checks each chunk) up to the first incomplete record, and
writes the messages it got into a new, valid rosbag2 directory.

    ros2 run arm_sim recorder --recover bags/killed_run [--out bags/killed_run_recovered]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from arm_sim.bagwriter import offered_qos, open_writer

__all__ = ["RecoveryResult", "main", "recover"]


class RecoveryResult:
    def __init__(
        self, out: Path, messages: int, topics: dict[str, int], truncated: bool, reason: str
    ) -> None:
        self.out = out
        self.messages = messages
        self.topics = topics
        self.truncated = truncated
        self.reason = reason


def _split_index(f: Path) -> int:
    tail = f.parent.name if f.parent.name.startswith(".") else f.stem
    head, _, k = tail.rpartition("_")
    return int(k) if head and k.isdigit() else 0


def _mcap_files(path: Path) -> list[Path]:
    """A bag's .mcap files in order: one, or the splits (``<name>_<k>.mcap``) and the
    unfinished one a killed recorder left in ``.<name>_<k>/``."""
    if path.is_file():
        return [path]
    files = [*path.glob("*.mcap"), *path.glob(".*/*.mcap")]
    if not files:
        raise FileNotFoundError(f"{path}: no .mcap file")
    return sorted(files, key=_split_index)


def recover(src: str | Path, out: str | Path | None = None) -> RecoveryResult:
    """Copy every complete message of ``src`` (a bag directory or .mcap) into a new bag ``out``."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    src = Path(src)
    mcap_paths = _mcap_files(src)
    out = (
        Path(out)
        if out is not None
        else src.with_name(src.name.removesuffix(".mcap") + "_recovered")
    )
    counts: dict[str, int] = {}
    truncated, reason = False, "complete"
    writer = open_writer(out)
    conns: dict[tuple[str, str], object] = {}  # (topic, type) -> the new bag's connection
    total = 0
    try:
        for mcap_path in mcap_paths:  # each split in order; each has its own channel ids
            schemas: dict[int, Schema] = {}
            channels: dict[int, Channel] = {}
            with mcap_path.open("rb") as stream:
                try:
                    for record in StreamReader(stream, validate_crcs=True).records:
                        if isinstance(record, Schema):
                            schemas[record.id] = record
                        elif isinstance(record, Channel):
                            channels[record.id] = record
                        elif isinstance(record, Message):
                            ch = channels[record.channel_id]
                            schema = schemas[ch.schema_id]
                            key = (ch.topic, schema.name)
                            if key not in conns:
                                if schema.name not in typestore.types:  # a type Jazzy lacks
                                    typestore.register(
                                        get_types_from_msg(schema.data.decode(), schema.name)
                                    )
                                conns[key] = writer.add_connection(
                                    ch.topic,
                                    schema.name,
                                    typestore=typestore,
                                    offered_qos_profiles=offered_qos(ch.topic),
                                )
                            writer.write(conns[key], record.log_time, record.data)
                            counts[ch.topic] = counts.get(ch.topic, 0) + 1
                            total += 1
                except (McapError, EOFError, ValueError, KeyError, OSError) as exc:
                    truncated, reason = True, f"{mcap_path.name}: {type(exc).__name__}: {exc}"
    finally:
        writer.close()
    return RecoveryResult(out, total, counts, truncated, reason)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog="recorder --recover", description=__doc__.split("\n\n")[0]
    )
    parser.add_argument("bag", help="bag directory or .mcap left by a killed recorder")
    parser.add_argument("--out", default=None, help="new bag directory (default: <bag>_recovered)")
    args = parser.parse_args(argv)
    try:
        res = recover(args.bag, args.out)
    except OSError as exc:
        print(f"recover: {exc}", file=sys.stderr)
        return 2
    print(
        f"recovered {res.messages} messages into {res.out} ({'stopped at: ' + res.reason if res.truncated else 'file was complete'})"
    )
    for topic, n in sorted(res.topics.items()):
        print(f"  {topic}: {n}")
    return 0
