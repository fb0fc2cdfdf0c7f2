"""``sensor_msgs/PointCloud2`` bytes -> named point columns in the message's own types, vectorised.

The message layout is data, not a convention: fields come in any order at any offset, a point may
carry padding (``point_step`` larger than its fields), rows may carry padding (``row_step`` larger
than ``width * point_step``), the bytes may be big-endian (``is_bigendian``) and the cloud may be
organised (``height`` rows of ``width`` points) or not (``height`` 1). One NumPy structured dtype
with explicit offsets, laid over the buffer with (row_step, point_step) strides, reads every case
without copying the message or looping over points.

Works on any object with the message's attributes (rosbags' ROS 1 and ROS 2 classes alike);
problems are ``CloudError`` so the caller can name the bag, topic and timestamp.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from .binary import CloudError, check_budget

# sensor_msgs/PointField datatype constants -> NumPy type codes (without byte order)
DATATYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}
XYZ = ("x", "y", "z")


def field_names(msg: Any) -> list[str]:
    """The message's field names; CloudError for a name given twice (which of the two would be read?)."""
    names = [str(f.name) for f in msg.fields]
    twice = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if twice is not None:
        raise CloudError(f"field {twice!r} appears twice (fields: {', '.join(names)})")
    return names


def _layout(msg: Any) -> tuple[int, int, int, int, bool]:
    """(height, width, point_step, row_step, big-endian) after checking they describe the buffer."""
    height, width = int(msg.height), int(msg.width)
    point_step, row_step = int(msg.point_step), int(msg.row_step)
    if height < 0 or width < 0:
        raise CloudError(f"negative size {height} x {width}")
    if height * width == 0:
        raise CloudError(f"cloud has no points ({height} x {width})")
    if point_step <= 0:
        raise CloudError(f"point_step {point_step} must be positive")
    if row_step < width * point_step:
        raise CloudError(f"row_step {row_step} is less than width {width} x point_step {point_step}")
    check_budget(height * width, point_step)
    need = (height - 1) * row_step + width * point_step
    size = len(msg.data)
    if size < need:
        raise CloudError(f"data holds {size} bytes, the layout {height} x {width} (row_step {row_step}, "
                         f"point_step {point_step}) needs {need}; truncated message")
    return height, width, point_step, row_step, bool(msg.is_bigendian)


def _field_formats(msg: Any, point_step: int, order: str) -> dict[str, tuple[str, int, int]]:
    """name -> (NumPy format, offset, count) of every field, each checked to lie inside a point."""
    formats: dict[str, tuple[str, int, int]] = {}
    for f in msg.fields:
        name, datatype, offset, count = str(f.name), int(f.datatype), int(f.offset), int(f.count)
        if datatype not in DATATYPES:
            raise CloudError(f"field {name!r} has unknown datatype {datatype} (PointField types are 1..8)")
        code = order + DATATYPES[datatype]
        if offset < 0 or count < 0 or offset + np.dtype(code).itemsize * count > point_step:
            raise CloudError(f"field {name!r} (offset {offset}, count {count}, {DATATYPES[datatype]}) "
                             f"does not fit in point_step {point_step}")
        formats[name] = (code, offset, count)
    return formats


def decode(msg: Any, wanted: Sequence[str]) -> tuple[dict[str, np.ndarray], tuple[int, int]]:
    """The ``wanted`` fields (x, y, z always) as [height * width] arrays of their own types in
    row-major point order (views of the message where its rows are unpadded), and the cloud's
    (height, width). CloudError for a layout that does not describe the buffer or exceeds the
    readers' budget (binary.check_budget), an unknown field type, a field given twice, or a
    missing wanted field."""
    field_names(msg)
    height, width, point_step, row_step, big = _layout(msg)
    formats = _field_formats(msg, point_step, ">" if big else "<")
    names = list(dict.fromkeys([*XYZ, *wanted]))
    for name in names:
        if name not in formats:
            raise CloudError(f"cloud has no {name!r} field (fields: {', '.join(formats) or 'none'})")
        if formats[name][2] != 1:
            raise CloudError(f"field {name!r} has count {formats[name][2]}; a scalar (count 1) is needed")
    dtype = np.dtype({"names": names, "formats": [formats[n][0] for n in names],
                      "offsets": [formats[n][1] for n in names], "itemsize": point_step})
    data = np.ascontiguousarray(msg.data, dtype=np.uint8)  # no copy for the deserialised uint8 array
    grid = np.ndarray((height, width), dtype=dtype, buffer=data, strides=(row_step, point_step))
    return {n: grid[n].reshape(-1) for n in names}, (height, width)
