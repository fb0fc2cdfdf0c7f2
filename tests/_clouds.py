"""Real ROS bags and PCD files for the reader and map tests, written by the tools users have.

rosbag2 (.db3) and ROS 1 bags: rosbags' writers and serialisers. rosbag2 .mcap: the messages as
rosbags serialises them (CDR), in an MCAP container written by the ``mcap`` library (the format's
reference Python writer; the installed rosbags writes only sqlite3), with the bag folder's
metadata.yaml. PCD: pypcd4.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import numpy as np

from travkan_codegen.data.scan import Scan

DTYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
PC2 = "sensor_msgs/msg/PointCloud2"


@dataclass
class Field:
    name: str
    values: np.ndarray  # [height * width], row-major
    datatype: int = 7  # FLOAT32
    offset: int | None = None  # None: right after the previous field


def pack_cloud(fields: Sequence[Field], height: int, width: int, point_step: int | None = None,
               row_step: int | None = None, big_endian: bool = False) -> tuple[bytes, list[tuple[str, int, int]], int, int]:
    """The data bytes of a PointCloud2 and its (name, offset, datatype) fields, point_step, row_step;
    padding bytes are 0xAB so a decoder that reads them gives wrong values."""
    order = ">" if big_endian else "<"
    layout, at = [], 0
    for f in fields:
        off = at if f.offset is None else f.offset
        layout.append((f.name, off, f.datatype))
        at = off + np.dtype(DTYPES[f.datatype]).itemsize
    point_step = point_step or at
    row_step = row_step or point_step * width
    dtype = np.dtype({"names": [f.name for f in fields], "formats": [order + DTYPES[f.datatype] for f in fields],
                      "offsets": [o for _, o, _ in layout], "itemsize": point_step})
    rec = np.zeros(height * width, dtype=dtype)
    raw = rec.view(np.uint8).reshape(height * width, point_step)
    raw[:] = 0xAB
    for f in fields:
        rec[f.name] = f.values
    data = np.full((height, row_step), 0xAB, dtype=np.uint8)
    data[:, :width * point_step] = raw.reshape(height, width * point_step)
    return data.tobytes(), layout, point_step, row_step


def cloud_message(typestore, fields: Sequence[Field], *, height: int = 1, width: int | None = None,
                  point_step: int | None = None, row_step: int | None = None, big_endian: bool = False,
                  stamp_ns: int = 1_700_000_000_000_000_000, frame: str = "lidar"):
    """A sensor_msgs/PointCloud2 of ``typestore`` (ROS 1 or ROS 2 classes)."""
    T = typestore.types
    width = width if width is not None else fields[0].values.size // height
    data, layout, point_step, row_step = pack_cloud(fields, height, width, point_step, row_step, big_endian)
    stamp = T["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    header_cls = T["std_msgs/msg/Header"]
    header = header_cls(seq=0, stamp=stamp, frame_id=frame) if "seq" in header_cls.__dataclass_fields__ else \
        header_cls(stamp=stamp, frame_id=frame)
    pf = [T["sensor_msgs/msg/PointField"](name=n, offset=o, datatype=d, count=1) for n, o, d in layout]
    return T[PC2](header=header, height=height, width=width, fields=pf, is_bigendian=big_endian,
                  point_step=point_step, row_step=row_step, data=np.frombuffer(data, dtype=np.uint8),
                  is_dense=False)


def typestores():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE), get_typestore(Stores.ROS1_NOETIC)


def write_rosbag2(path: Path, messages: Sequence[tuple[str, int, object, str]], storage: str = "sqlite3",
                  raw: dict[int, bytes] | None = None) -> Path:
    """A rosbag2 folder of (topic, log time ns, message, msgtype); ``raw`` replaces the serialised
    bytes of message i (a corrupt message)."""
    from rosbags.rosbag2 import Writer

    ts2, _ = typestores()
    path = Path(path)
    blobs = [(raw or {}).get(i) or ts2.serialize_cdr(m, t) for i, (_, _, m, t) in enumerate(messages)]
    with Writer(path) as w:
        conns = {}
        for (topic, t_ns, _, msgtype), blob in zip(messages, blobs):
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts2)
            w.write(conns[topic], t_ns, blob)
    if storage == "mcap":
        _to_mcap(path, messages, blobs, ts2)
    return path


def _to_mcap(path: Path, messages, blobs, ts2) -> None:
    """Swap the folder's sqlite3 storage for an MCAP file holding the same CDR messages."""
    from mcap.writer import Writer as McapWriter

    mcap_path = path / f"{path.name}_0.mcap"
    with open(mcap_path, "wb") as fh:
        w = McapWriter(fh)
        w.start(profile="ros2", library="travkan-codegen tests")
        schemas, channels = {}, {}
        for (topic, t_ns, _, msgtype), blob in zip(messages, blobs):
            if msgtype not in schemas:
                schemas[msgtype] = w.register_schema(name=msgtype, encoding="ros2msg",
                                                     data=ts2.generate_msgdef(msgtype, ros_version=2)[0].encode())
            if topic not in channels:
                channels[topic] = w.register_channel(topic=topic, message_encoding="cdr", schema_id=schemas[msgtype])
            w.add_message(channels[topic], log_time=t_ns, data=blob, publish_time=t_ns)
        w.finish()
    (path / f"{path.name}.db3").unlink()
    meta = (path / "metadata.yaml").read_text()
    meta = meta.replace("storage_identifier: sqlite3", "storage_identifier: mcap").replace(f"{path.name}.db3", mcap_path.name)
    (path / "metadata.yaml").write_text(meta)


def write_ros1(path: Path, messages: Sequence[tuple[str, int, object, str]]) -> Path:
    from rosbags.rosbag1 import Writer

    _, ts1 = typestores()
    with Writer(Path(path)) as w:
        conns = {}
        for topic, t_ns, msg, msgtype in messages:
            if topic not in conns:
                conns[topic] = w.add_connection(topic, msgtype, typestore=ts1)
            w.write(conns[topic], t_ns, ts1.serialize_ros1(msg, msgtype))
    return Path(path)


def kitti_fields(scan: Scan, intensity: str = "intensity", shuffled: bool = False) -> list[Field]:
    """x, y, z, intensity float32 fields of a KITTI scan (optionally in another order with gaps)."""
    cols = [Field("x", scan.xyz[:, 0]), Field("y", scan.xyz[:, 1]), Field("z", scan.xyz[:, 2]),
            Field(intensity, scan.remission)]
    if shuffled:  # intensity first, then z, x, y, with 4-byte holes between
        return [Field(intensity, scan.remission, offset=0), Field("z", scan.xyz[:, 2], offset=8),
                Field("x", scan.xyz[:, 0], offset=16), Field("y", scan.xyz[:, 1], offset=24)]
    return cols


def write_pcd(path: Path, columns: dict[str, np.ndarray], types: dict[str, type], encoding: str,
              height: int = 1) -> Path:
    """A .pcd file by pypcd4 (organised when ``height`` > 1)."""
    from pypcd4 import Encoding, PointCloud

    names = list(columns)
    pc = PointCloud.from_points([np.asarray(columns[n]) for n in names], names, [types[n] for n in names])
    if height > 1:
        n = len(next(iter(columns.values())))
        pc.metadata = pc.metadata.derive(width=n // height, height=height)
    pc.save(Path(path), encoding=Encoding(encoding))
    return Path(path)


def copy_tree(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    return dst
