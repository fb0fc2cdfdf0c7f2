"""PCL ``.pcd`` point clouds (DATA ascii, binary or binary_compressed), one Scan per file.

Read by a checked decoder rather than pypcd4's reader, which on hostile input allocates whatever a
forged binary_compressed header claims, returns a silently shortened cloud from a truncated binary
file and takes POINTS != WIDTH x HEIGHT. Here the header is checked line by line, and its sizes
against the file and the readers' budget (``binary.check_budget``), before anything is allocated;
LZF (binary_compressed) goes through the ``lzf`` C extension with the exact decompressed size as its
bound. The columns stay in the file's types (ascii values are checked against them) until the Scan
converts each once. (The tests write their files with pypcd4.)

``root`` is one ``.pcd`` file, a folder of them (frame ids ``<stem>``) or, with ``sequences``,
sequence folders ``root/SS/*.pcd`` (frame ids ``SS/<stem>``). Labels: a ``<stem>.label`` file beside
the cloud (SemanticKITTI uint32 ids, one per point in file order). Channels are chosen by name as
for ROS clouds (``cloud.py``); an organised cloud (HEIGHT > 1) drops its no-return (NaN) points.
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Iterator

import lzf
import numpy as np

from ...errors import InputError
from ..scan import Scan
from .cloud import channel_fields, cloud_scan, sidecar_labels
from .binary import MAX_CLOUD_BYTES, CloudError, check_budget
from .scanfile import ReaderOptions, ScanFile, sequence_dirs

DATASET = "pcd"
SUFFIX = ".pcd"
HEADER_MAX_BYTES = 65536
TYPES = {("F", 4): "f4", ("F", 8): "f8", ("U", 1): "u1", ("U", 2): "u2", ("U", 4): "u4", ("U", 8): "u8",
         ("I", 1): "i1", ("I", 2): "i2", ("I", 4): "i4", ("I", 8): "i8"}
ENCODINGS = ("ascii", "binary", "binary_compressed")
KEYS = ("VERSION", "FIELDS", "SIZE", "TYPE", "COUNT", "WIDTH", "HEIGHT", "VIEWPOINT", "POINTS", "DATA")
# LZF's densest code is a 264-byte back-reference in 3 bytes (88x): any larger claim is corrupt.
LZF_MAX_RATIO = 88


@dataclass(frozen=True)
class Header:
    """A checked PCD header: one entry per field in file order ("_" fields are padding)."""

    fields: tuple[str, ...]
    codes: tuple[str, ...]  # NumPy type codes, little-endian
    counts: tuple[int, ...]
    width: int
    height: int
    data: str
    data_offset: int  # first byte after the DATA line

    @property
    def points(self) -> int:
        return self.width * self.height

    @property
    def point_bytes(self) -> int:
        return sum(np.dtype(c).itemsize * n for c, n in zip(self.codes, self.counts))

    @property
    def decoded_bytes(self) -> int:
        """Bytes of one decoded point: its record, or for ascii the float64 values it is parsed into."""
        return 8 * sum(self.counts) if self.data == "ascii" else self.point_bytes


def _ints(values: list[str], key: str, lo: int) -> list[int]:
    try:
        out = [int(v) for v in values]
    except ValueError:
        raise CloudError(f"header {key}: expected integers, got {' '.join(values)[:60]!r}") from None
    if any(v < lo for v in out):
        raise CloudError(f"header {key}: values must be >= {lo}")
    return out


def parse_header(blob: bytes) -> Header:
    """The header of a PCD file's bytes; CloudError for anything PCL would not write."""
    entries: dict[str, list[str]] = {}
    pos = 0
    while "DATA" not in entries:
        nl = blob.find(b"\n", pos, HEADER_MAX_BYTES)
        if nl < 0:
            if len(blob) >= HEADER_MAX_BYTES or pos >= len(blob):
                raise CloudError(f"no DATA line in the first {HEADER_MAX_BYTES} bytes: not a PCD file, or a truncated one")
            nl = len(blob)
        try:
            line = blob[pos:nl].decode("ascii").strip()
        except UnicodeDecodeError:
            raise CloudError(f"header line at byte {pos} is not ASCII text: not a PCD file") from None
        pos = nl + 1
        words = line.split()
        if not words or words[0].startswith("#"):
            continue
        key = words[0].upper()
        if key not in KEYS:
            raise CloudError(f"unknown header line {line[:40]!r}")
        if key in entries:
            raise CloudError(f"header {key} appears twice")
        entries[key] = words[1:]
    missing = [k for k in ("FIELDS", "SIZE", "TYPE", "WIDTH", "DATA") if k not in entries]
    if missing:
        raise CloudError(f"header lacks {', '.join(missing)}")
    fields = tuple(entries["FIELDS"])
    sizes = _ints(entries["SIZE"], "SIZE", 1)
    types = [t.upper() for t in entries["TYPE"]]
    counts = _ints(entries.get("COUNT", ["1"] * len(fields)), "COUNT", 1)
    if not fields or not len(fields) == len(sizes) == len(types) == len(counts):
        raise CloudError(f"header FIELDS, SIZE, TYPE and COUNT disagree on the number of fields "
                         f"({len(fields)}, {len(sizes)}, {len(types)}, {len(counts)})")
    for name, t, s in zip(fields, types, sizes):
        if (t, s) not in TYPES:
            raise CloudError(f"field {name!r} has unknown type {t} of size {s} (PCD types: F 4/8, U and I 1/2/4/8)")
    named = [f for f in fields if f != "_"]
    if len(set(named)) != len(named):
        raise CloudError("a field name appears twice in FIELDS")
    (width,) = _ints(entries["WIDTH"][:1] or ["?"], "WIDTH", 0)
    (height,) = _ints(entries.get("HEIGHT", ["1"])[:1] or ["?"], "HEIGHT", 1)
    if "POINTS" in entries:
        (points,) = _ints(entries["POINTS"][:1] or ["?"], "POINTS", 0)
        if points != width * height:
            raise CloudError(f"header POINTS {points} is not WIDTH {width} x HEIGHT {height}")
    data = (entries["DATA"] or ["?"])[0].lower()
    if data not in ENCODINGS:
        raise CloudError(f"header DATA {data!r} is not one of {', '.join(ENCODINGS)}")
    return Header(fields, tuple("<" + TYPES[(t, s)] for t, s in zip(types, sizes)), tuple(counts), width, height,
                  data, min(pos, len(blob)))


def _binary(blob: bytes, h: Header) -> dict[str, np.ndarray]:
    """Row-major records (DATA binary)."""
    need = h.points * h.point_bytes
    have = len(blob) - h.data_offset
    if have != need:
        raise CloudError(f"holds {have} data bytes, the header's {h.points} points of {h.point_bytes} bytes need {need}"
                         f"{'; truncated file' if have < need else ''}")
    # positional names: padding fields ("_") may repeat, and a field may be called anything
    dtype = np.dtype([(f"f{i}", c, (k,)) if k > 1 else (f"f{i}", c) for i, (c, k) in enumerate(zip(h.codes, h.counts))])
    records = np.frombuffer(blob, dtype=dtype, count=h.points, offset=h.data_offset)
    return {f: records[f"f{i}"] for i, f in enumerate(h.fields) if f != "_"}


def _compressed(blob: bytes, h: Header) -> dict[str, np.ndarray]:
    """LZF-compressed columns, one field after the other (DATA binary_compressed)."""
    if len(blob) < h.data_offset + 8:
        raise CloudError("binary_compressed data lacks its 8-byte size header; truncated file")
    packed, unpacked = np.frombuffer(blob, dtype="<u4", count=2, offset=h.data_offset).tolist()
    have = len(blob) - h.data_offset - 8
    if packed != have:
        raise CloudError(f"compressed size {packed} does not match the {have} bytes that follow"
                         f"{'; truncated file' if have < packed else ''}")
    need = h.points * h.point_bytes
    if unpacked != need:
        raise CloudError(f"decompressed size {unpacked} is not the header's {h.points} points x {h.point_bytes} bytes")
    if unpacked > LZF_MAX_RATIO * max(packed, 1):
        raise CloudError(f"decompressed size {unpacked} exceeds what {packed} LZF bytes can hold; corrupt file")
    try:
        raw = lzf.decompress(blob[h.data_offset + 8:], unpacked) if unpacked else b""
    except ValueError as exc:
        raise CloudError(f"corrupt LZF data ({exc})") from None
    if raw is None or len(raw) != unpacked:
        raise CloudError("corrupt LZF data (wrong decompressed size)")
    columns, offset = {}, 0
    for f, c, k in zip(h.fields, h.codes, h.counts):
        values = np.frombuffer(raw, dtype=c, count=h.points * k, offset=offset)
        offset += values.nbytes
        if f != "_":
            columns[f] = values.reshape(h.points, k) if k > 1 else values
    return columns


def _ascii(blob: bytes, h: Header) -> dict[str, np.ndarray]:
    """One line of numbers per point, each column checked against and stored in its field's type
    (F4 rounded to float32, as a binary file holds it; an integer field holds integers in its range)."""
    width = sum(h.counts)
    try:
        text = blob[h.data_offset:].decode("ascii")
        table = np.loadtxt(io.StringIO(text), dtype=np.float64, ndmin=2, comments=None)
    except (UnicodeDecodeError, ValueError) as exc:
        reason = str(exc).split(";")[0].splitlines()[0] if str(exc).strip() else "not text"
        raise CloudError(f"unreadable ascii data ({reason})") from None
    if table.size == 0:
        table = table.reshape(0, width)
    if table.shape != (h.points, width):
        raise CloudError(f"ascii data has {table.shape[0]} lines of {table.shape[1]} values, the header says "
                         f"{h.points} of {width}")
    columns, col = {}, 0
    for f, c, k in zip(h.fields, h.codes, h.counts):
        values = table[:, col:col + k] if k > 1 else table[:, col]
        col += k
        _check_type(values, f, np.dtype(c))
        if f != "_":
            columns[f] = values.astype(c)
    return columns


def _check_type(values: np.ndarray, field: str, dtype: np.dtype) -> None:
    """CloudError where an ascii value does not fit its field's declared type: an integer field holds
    integers in its range, a float field numbers in its range, NaN or Inf."""
    v = values.reshape(values.shape[0], -1)
    if dtype.kind == "f":
        lo, hi, what = -float(np.finfo(dtype).max), float(np.finfo(dtype).max), "numbers"
        ok = ~np.isfinite(v) | (np.abs(v) <= hi)
    else:
        lo, hi, what = int(np.iinfo(dtype).min), int(np.iinfo(dtype).max), "integers"
        ok = (v >= lo) & (v <= hi) & (v == np.floor(v))
    if not ok.all():
        row, col = np.argwhere(~ok)[0]
        raise CloudError(f"field {field!r} ({dtype.kind.upper()} {dtype.itemsize}) holds {v[row, col]:g} on data line "
                         f"{row + 1}, outside its type's {what} {lo:g}..{hi:g}")


def decode(blob: bytes) -> tuple[Header, dict[str, np.ndarray]]:
    """(header, raw columns by field name) of a PCD file's bytes."""
    h = parse_header(blob)
    check_budget(h.points, h.decoded_bytes)
    reader = {"ascii": _ascii, "binary": _binary, "binary_compressed": _compressed}[h.data]
    return h, reader(blob, h)


def read_cloud(path: Path, label_path: Path | None, frame_id: str, options: ReaderOptions) -> Scan:
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: PCD file not found")
    try:
        if path.stat().st_size > HEADER_MAX_BYTES + 8 + MAX_CLOUD_BYTES:
            raise CloudError(f"a file of {path.stat().st_size / 2**30:.1f} GiB exceeds the {MAX_CLOUD_BYTES >> 30} GiB "
                             "a cloud may take (README: memory limits)")
        h, raw = decode(path.read_bytes())
        if h.points == 0:
            raise CloudError("the cloud has no points (WIDTH x HEIGHT = 0)")
        fields = channel_fields([f for f in h.fields if f != "_"], options)
        for name in ("x", "y", "z", *[f for f in fields if f]):
            if name not in raw:
                raise CloudError(f"the cloud has no {name!r} field (fields: {', '.join(raw)})")
            if raw[name].ndim != 1:
                raise CloudError(f"field {name!r} has COUNT {raw[name].shape[1]}; a scalar (COUNT 1) is needed")
        labels = sidecar_labels(label_path, h.points, str(path))
        return cloud_scan(raw, (h.height, h.width), fields, options, str(path), frame_id or path.stem, labels,
                          meta={"pcd_data": h.data})
    except CloudError as exc:
        raise InputError(f"{path}: {exc}") from None


def iter_file(item: ScanFile, warn: Callable[[str], None] | None = None) -> Iterator[Scan]:
    yield read_cloud(item.path, item.label_path, item.frame_id, item.options)


def count_scans(item: ScanFile) -> int:
    return 1


def list_files(root: Path, sequences: list[str] | None, options: ReaderOptions = ReaderOptions()) -> list[ScanFile]:
    """``root`` itself (a .pcd file), its ``*.pcd`` files, or those of the chosen sequence folders; sorted."""
    root = Path(root)
    if root.is_file() and root.suffix == SUFFIX and sequences is None:
        return [_item(root, root.stem, options)]
    if not root.is_dir():
        raise InputError(f"{root}: no such .pcd file or folder")
    folders = [root] if sequences is None else sequence_dirs(root, sequences)
    files = []
    for folder in folders:
        clouds = sorted(folder.glob(f"*{SUFFIX}"))
        if not clouds:
            raise InputError(f"{folder}: no {SUFFIX} files")
        prefix = "" if folder == root else f"{folder.name}/"
        files += [_item(p, f"{prefix}{p.stem}", options) for p in clouds]
    return files


def _item(path: Path, frame_id: str, options: ReaderOptions) -> ScanFile:
    label = path.with_suffix(".label")
    return ScanFile(DATASET, path, frame_id, label_path=label if label.is_file() else None, options=options)
