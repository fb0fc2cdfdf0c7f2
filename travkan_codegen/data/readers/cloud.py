"""Named point columns (a PointCloud2 message, a PCD file) -> ``Scan``.

Such clouds name their channels, so the intensity is chosen by name: ``intensity_field`` or
else the first of intensity, reflectivity, remission the cloud has; it becomes ``Scan.remission``,
and a separate ``reflectivity`` field, where there is one, becomes ``Scan.reflectivity`` (the
Ouster driver publishes both). Each field's full scale is declared by its name (``FIELD_SCALES``:
the ROS drivers of Velodyne, Ouster, Hesai and Livox publish 8-bit intensity and reflectivity;
a "remission" field is KITTI's 0..1) unless ``intensity_scale`` / ``reflectivity_scale`` set it;
a field of another name needs the flag. The fields and scales are recorded in ``Scan.meta``.

In an organised cloud (height > 1) a point whose x, y and z are all NaN is a pixel without a return:
it is dropped and counted in ``meta["no_return"]``; any other non-finite point is dropped and
counted in ``dropped_nonfinite``, as by every reader. The columns stay in the cloud's own types
until ``finite_scan`` converts each to float64, once. Labels (a sidecar, one per point of the
cloud, in its point order) are dropped with their points.
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ...errors import InputError, given, param
from ..intensity import PARAMS
from ..scan import Scan
from .binary import CloudError, finite_scan, read_labels
from .scanfile import INTENSITY_FIELDS, ReaderOptions

FIELD_SCALES = {"intensity": 255.0, "reflectivity": 255.0, "remission": 1.0}


def channel_fields(names: Sequence[str], options: ReaderOptions) -> tuple[str, str | None]:
    """(intensity field, reflectivity field or None) of a cloud with these field names."""
    available = ", ".join(names) or "none"
    if options.intensity_field is not None:
        if options.intensity_field not in names:
            raise CloudError(f"{given('intensity_field', options.intensity_field)}: the cloud has no such field "
                             f"(fields: {available})")
        intensity = options.intensity_field
    else:
        intensity = next((n for n in INTENSITY_FIELDS if n in names), None)
        if intensity is None:
            raise CloudError(f"no intensity field (looked for {', '.join(INTENSITY_FIELDS)}; fields: {available}); "
                             f"name one with {param('intensity_field')}")
    reflectivity = "reflectivity" if "reflectivity" in names and intensity != "reflectivity" else None
    return intensity, reflectivity


def field_scale(field: str | None, override: float | None, prefix: str) -> float:
    """The full scale of a cloud's channel field: the user's, else the field name's declared one."""
    if override is not None:
        return float(override)
    if field is None:
        return 1.0  # no such channel in the cloud: nothing is divided
    if field not in FIELD_SCALES:
        raise InputError(f"{param(PARAMS[prefix])}: the field {field!r} has no declared full scale; give its full-scale "
                         "value (255 for 8-bit, 65535 for 16-bit counts, 1 for 0..1 floats)")
    return FIELD_SCALES[field]


def sidecar_labels(path: Path | None, n_points: int, cloud: str) -> np.ndarray | None:
    """SemanticKITTI-style labels (uint32 per point, semantic id = low 16 bits), or None."""
    if path is None:
        return None
    return read_labels(path, "<u4", n_points, Path(cloud)) & 0xFFFF


def cloud_scan(
    columns: dict[str, np.ndarray],
    shape: tuple[int, int],
    fields: tuple[str, str | None],
    options: ReaderOptions,
    source: str,
    frame_id: str,
    labels: np.ndarray | None = None,
    meta: dict | None = None,
) -> Scan:
    """A Scan from decoded columns ([height * width] each in the cloud's own types, x/y/z and the
    chosen ``fields``), converted to float64 once (``finite_scan``)."""
    intensity, reflectivity = fields
    x, y, z = columns["x"], columns["y"], columns["z"]
    returns = ~(np.isnan(x) & np.isnan(y) & np.isnan(z)) if shape[0] > 1 else None
    n_returns = x.size if returns is None else int(np.count_nonzero(returns))
    if n_returns == 0:
        raise CloudError(f"no point has a return (all {x.size} are NaN)")
    names = ["x", "y", "z", intensity] + ([reflectivity] if reflectivity else [])
    scales = (field_scale(intensity, options.intensity_scale, "rem"),
              field_scale(reflectivity, options.reflectivity_scale, "refl"))
    info = {"intensity_field": intensity, "intensity_scale": scales[0],
            "reflectivity_field": reflectivity, "reflectivity_scale": scales[1] if reflectivity else None,
            "height": shape[0], "width": shape[1], "no_return": int(x.size - n_returns), **(meta or {})}
    return finite_scan([columns[n] for n in names], source, frame_id, labels=labels, meta=info, scales=scales,
                       returns=returns)
