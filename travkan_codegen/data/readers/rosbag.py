"""ROS bags: rosbag2 recordings (a folder with ``metadata.yaml`` and ``.db3`` or ``.mcap`` storage)
and ROS 1 ``.bag`` files, read with the pure-Python ``rosbags`` library (no ROS install).

``root`` is one bag or a folder of bags; ``sequences`` picks bags by name (the ``.bag`` file's
stem, the rosbag2 folder's name), which is also the sequence part of the frame ids
``<bag name>/<sec>.<nanosec>`` (each message's header stamp; the bag's log time where the stamp is
0). One ``Scan`` per ``sensor_msgs/PointCloud2`` message of the chosen topic (``topic``; default
the bag's only PointCloud2 topic), decoded by ``pointcloud2.decode`` and turned into a Scan by
``cloud.cloud_scan``. Labels, where a folder ``<bag name>.labels/`` sits beside the bag, come from
its ``<sec>.<nanosec>.label`` files (SemanticKITTI uint32 ids, one per point of the message).

A message that cannot be read is an error naming the bag, the topic and its log time; with
``ReaderOptions.skip_bad`` it is reported through ``warn`` and skipped.
"""

from __future__ import annotations

import contextlib
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Iterator

from ...errors import InputError, given, param
from ..scan import Scan
from .binary import CloudError
from .cloud import channel_fields, cloud_scan, sidecar_labels
from .pointcloud2 import decode, field_names
from .scanfile import ReaderOptions, ScanFile

DATASET = "rosbag"
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
LABELS_SUFFIX = ".labels"


def _shown(text: str) -> str:
    """A name from the bag, safe on one line."""
    return text if text.isprintable() else repr(text)


def _first_line(exc: BaseException) -> str:
    lines = [s.strip() for s in str(exc).splitlines() if s.strip()]
    return _shown(lines[0]) if lines else type(exc).__name__


def is_bag(path: Path) -> bool:
    return (path.is_file() and path.suffix == ".bag") or (path.is_dir() and (path / "metadata.yaml").is_file())


def bag_name(bag: Path) -> str:
    return bag.stem if bag.suffix == ".bag" else bag.name


@contextlib.contextmanager
def open_bag(bag: Path) -> Iterator[Any]:
    """An open ``rosbags`` AnyReader; any failure to open is an InputError naming the bag."""
    # imported here: rosbags builds its type stores on import (~0.3 s), which only bag users should pay
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    try:
        reader = AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))
        reader.open()
    except Exception as exc:  # rosbags raises its own, sqlite3's, yaml's and struct's errors on corrupt bags
        raise InputError(f"{bag}: cannot open the bag ({_first_line(exc)})") from None
    try:
        yield reader
    finally:
        with contextlib.suppress(Exception):
            reader.close()


def choose_topic(reader: Any, bag: Path, topic: str | None) -> str:
    """``topic`` checked against the bag, or the bag's only PointCloud2 topic."""
    types = {c.topic: c.msgtype for c in reader.connections}
    clouds = sorted(t for t, m in types.items() if m == POINTCLOUD2)
    listed = ", ".join(_shown(t) for t in clouds) or "none"
    if topic is not None:
        if topic not in types:
            raise InputError(f"{given('topic', _shown(topic))}: not in {bag} (PointCloud2 topics: {listed})")
        if types[topic] != POINTCLOUD2:
            raise InputError(f"{given('topic', _shown(topic))}: is {_shown(types[topic])} in {bag}, not {POINTCLOUD2}")
        return topic
    if not clouds:
        others = ", ".join(f"{_shown(t)} [{_shown(m)}]" for t, m in sorted(types.items())) or "none"
        raise InputError(f"{bag}: no {POINTCLOUD2} topic (topics: {others})")
    if len(clouds) > 1:
        raise InputError(f"{bag}: several PointCloud2 topics ({listed}); choose one with {param('topic')}")
    return clouds[0]


def _bags(root: Path) -> list[Path]:
    if is_bag(root):
        return [root]
    if not root.is_dir():
        raise InputError(f"{root}: no such bag or folder")
    bags = sorted(p for p in root.iterdir() if is_bag(p))
    if not bags:
        stray = sorted(p.name for p in root.iterdir() if p.suffix in (".db3", ".mcap"))
        hint = f"; {', '.join(stray)} lack the metadata.yaml of a rosbag2 folder: give that folder" if stray else ""
        raise InputError(f"{root}: no ROS bag (.bag files or rosbag2 folders with metadata.yaml){hint}")
    return bags


def list_files(root: Path, sequences: list[str] | None, options: ReaderOptions = ReaderOptions()) -> list[ScanFile]:
    """The bags under ``root`` (or ``root`` itself), each opened once to settle its topic."""
    root = Path(root)
    bags = _bags(root)
    if sequences is not None:
        by_name = {bag_name(b): b for b in bags}
        missing = [s for s in sequences if s not in by_name]
        if missing:
            raise InputError(f"{param('sequences')}: no bag named {', '.join(missing)} under {root} (bags: {', '.join(by_name)})")
        bags = [by_name[s] for s in sequences]
    files = []
    for bag in bags:
        with open_bag(bag) as reader:
            topic = choose_topic(reader, bag, options.topic)
        labels = bag.parent / f"{bag_name(bag)}{LABELS_SUFFIX}"
        files.append(ScanFile(DATASET, bag, bag_name(bag), label_path=labels if labels.is_dir() else None,
                              options=replace(options, topic=topic)))
    return files


def count_scans(item: ScanFile) -> int:
    """Messages on the file's topic (from the bag's index; nothing is decoded)."""
    with open_bag(item.path) as reader:
        return sum(c.msgcount for c in reader.connections if c.topic == item.options.topic)


def _time(ns: int) -> str:
    return f"{ns // 1_000_000_000}.{ns % 1_000_000_000:09d}"


def _stamp(msg: Any, log_time: int) -> str:
    """The header stamp as sec.nanosec, or the log time where the stamp is 0."""
    stamp = getattr(getattr(msg, "header", None), "stamp", None)
    sec, nsec = int(getattr(stamp, "sec", 0)), int(getattr(stamp, "nanosec", 0))
    ns = sec * 1_000_000_000 + nsec
    return _time(ns if ns > 0 else log_time)


def _message_scan(msg: Any, stamp: str, item: ScanFile) -> Scan:
    fields = channel_fields(field_names(msg), item.options)
    columns, shape = decode(msg, [f for f in fields if f])
    topic = item.options.topic
    labels = None
    if item.label_path is not None:
        labels = sidecar_labels(item.label_path / f"{stamp}.label", shape[0] * shape[1], f"{item.path} {topic} {stamp}")
    return cloud_scan(columns, shape, fields, item.options, f"{item.path} {topic} {stamp}", f"{item.frame_id}/{stamp}",
                      labels, meta={"topic": topic, "stamp": stamp, "frame": _shown(str(msg.header.frame_id))})


def _stderr(message: str) -> None:
    print(f"travkan-codegen: warning: {message}", file=sys.stderr)


def iter_file(item: ScanFile, warn: Callable[[str], None] | None = None) -> Iterator[Scan]:
    """Every message of the file's topic as a Scan, in log-time order (one message in memory at a time)."""
    topic = item.options.topic
    n_good = n_bad = 0
    seen: dict[str, int] = {}
    with open_bag(item.path) as reader:
        conns = [c for c in reader.connections if c.topic == topic]
        messages = reader.messages(connections=conns)
        index = -1
        while True:
            try:
                conn, log_time, raw = next(messages)
            except StopIteration:
                break
            except Exception as exc:  # a corrupt chunk, page or record: the bag, not one message
                raise InputError(f"{item.path}: corrupt bag after message {index} of {_shown(topic)} "
                                 f"({_first_line(exc)})") from None
            index += 1
            where = f"{item.path}: {_shown(topic)} message {index} at bag time {_time(log_time)}"
            try:
                try:
                    msg = reader.deserialize(raw, conn.msgtype)
                except Exception as exc:  # the deserialiser's errors on truncated or garbled bytes
                    raise CloudError(f"cannot deserialise the message ({_first_line(exc)})") from None
                stamp = _stamp(msg, log_time)
                seen[stamp] = seen.get(stamp, 0) + 1
                if seen[stamp] > 1:
                    stamp = f"{stamp}-{seen[stamp]}"
                scan = _message_scan(msg, stamp, item)
            except (CloudError, InputError) as exc:
                if not item.options.skip_bad:
                    raise InputError(f"{where}: {exc} ({param('skip_bad')} skips such messages)") from None
                n_bad += 1
                (warn or _stderr)(f"{where}: {exc}; skipped")
                continue
            n_good += 1
            yield scan
    if n_good == 0:
        raise InputError(f"{item.path}: no readable {POINTCLOUD2} message on {_shown(topic)}"
                         + (f" ({n_bad} bad, skipped)" if n_bad else " (the topic has no messages)"))
