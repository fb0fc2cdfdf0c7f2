"""A LiDAR simulator: ray-cast a real beam pattern against procedural street scenes.

Rays from a spinning sensor are intersected, vectorised, with the scene of ``sim.scene``: the
heightfield ground by a horizon search along each azimuth column (the first crossing, so curb
faces and occluding bumps are found) refined by bisection, and each obstacle analytically on
the block of rays its bounding cylinder can reach. Remission follows material reflectance,
incidence angle and range, with noise; reflectivity (``os128``) is the calibrated,
range-independent reflectance. Output follows SemanticKITTI (``hdl64``) or the 5-channel
kitti5 layout (``os128``), labels as SemanticKITTI ids with instance ids in the upper 16 bits.

Every number comes from ``numpy.random.default_rng((seed, sequence, index, sensor))``: the
same arguments give identical bytes on a given platform (the hot path uses only arithmetic,
but ray directions use libm's sin/cos, which may differ in the last bit between platforms).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..atomic import atomic_path, write_text_atomic
from ..data.scan import Scan
from ..errors import InputError, given
from .scene import GROUND_RANGE, LANE_MARKING, Obstacle, Scene, random_scene

BISECTIONS = 7
REMISSION_GAIN = 1.6


@dataclass(frozen=True)
class Sensor:
    """A spinning multi-beam LiDAR: ``code`` keys its random stream."""

    name: str
    code: int
    elevations_deg: np.ndarray  # per beam, top to bottom
    n_azimuth: int
    height: float  # above the ground at the sensor's foot (m)
    max_range: float
    reflectivity: bool  # write the 5th channel (kitti5 layout)


def _hdl64_elevations() -> np.ndarray:
    # HDL-64E: upper block of 32 lasers +2.0 .. -8.33 deg, lower block -8.83 .. -24.8 deg
    return np.concatenate([np.linspace(2.0, -8.33, 32), np.linspace(-8.83, -24.8, 32)])


SENSORS = {
    "hdl64": Sensor("hdl64", 1, _hdl64_elevations(), 2000, 1.73, 120.0, False),
    "os128": Sensor("os128", 2, np.linspace(22.5, -22.5, 128), 1024, 1.0, 120.0, True),
}


def sensor(name: str) -> Sensor:
    if name not in SENSORS:
        raise InputError(f"{given('sensor', name)}: unknown sensor; choose one of {', '.join(SENSORS)}")
    return SENSORS[name]


@dataclass
class Hits:
    """Closest hit per ray (a z-buffer over the [beams, azimuth] image, flattened)."""

    t: np.ndarray
    label: np.ndarray
    rho: np.ndarray
    cos_inc: np.ndarray
    noise: np.ndarray  # range-noise scale

    @staticmethod
    def empty(n: int) -> "Hits":
        return Hits(np.full(n, np.inf), np.zeros(n, np.uint32), np.zeros(n), np.ones(n), np.ones(n))

    def update(self, idx: np.ndarray, t: np.ndarray, label, rho, cos_inc, noise=1.0) -> None:
        """Keep the new hits at rays ``idx`` that are closer than what the rays already hold."""
        closer = t < self.t[idx]
        if not closer.any():
            return
        sel = idx[closer]
        self.t[sel] = t[closer]
        for name, value in (("label", label), ("rho", rho), ("cos_inc", cos_inc), ("noise", noise)):
            arr = getattr(self, name)
            arr[sel] = value[closer] if np.ndim(value) else value


def beam_angles(s: Sensor, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Beam elevations (rad; each with a small fixed calibration offset) and column azimuths (rad)."""
    elev = np.deg2rad(s.elevations_deg + rng.normal(0, 0.03, s.elevations_deg.size))
    az = np.pi - 2 * np.pi * (np.arange(s.n_azimuth) + 0.5) / s.n_azimuth
    return elev, az


def ray_directions(elev: np.ndarray, az: np.ndarray) -> np.ndarray:
    """Unit directions [beams * azimuth, 3] (beam-major), x forward, y left, z up."""
    ce = np.cos(elev)[:, None]
    d = np.stack([ce * np.cos(az), ce * np.sin(az), np.broadcast_to(np.sin(elev)[:, None], (elev.size, az.size))], -1)
    return d.reshape(-1, 3)


def _profile_ranges() -> np.ndarray:
    """Planar sample ranges for the ground profiles: 10 cm steps near the sensor, 1.5 % of the range beyond 6 m."""
    near = np.arange(0.3, 6.0, 0.1)
    far = 6.0 * np.exp(np.arange(0.0, np.log(GROUND_RANGE / 6.0), 0.015))
    return np.concatenate([near, far])


PROFILE = _profile_ranges()


def cast_ground(scene: Scene, height: float, elev: np.ndarray, az: np.ndarray, hits: Hits) -> None:
    """First intersection of every ray with the heightfield.

    All beams of one azimuth column share a vertical plane, so the ground is sampled once per
    column along ``PROFILE``. A ray at elevation e first meets the ground where the running
    maximum of (h(rho) - height)/rho exceeds tan(e), a monotone sequence searched by
    ``searchsorted``; this finds curb faces and occluding bumps. Bisection then refines each
    bracket to a few millimetres (below the 12 mm range noise).
    """
    g = scene.ground
    n_az, n_p = az.size, PROFILE.size
    cos_az, sin_az = np.cos(az), np.sin(az)
    h = g.height(PROFILE[None, :] * cos_az[:, None], PROFILE[None, :] * sin_az[:, None])
    horizon = np.maximum.accumulate(np.clip((h - height) / PROFILE[None, :], -50.0, 50.0), axis=1)
    keys = (horizon + 200.0 * np.arange(n_az)[:, None]).ravel()
    tan_e = np.tan(elev)
    col = np.arange(n_az)[None, :]
    pos = np.searchsorted(keys, (tan_e[:, None] + 200.0 * col).ravel(), side="right")
    pos -= np.tile(col.ravel() * n_p, elev.size)
    idx = np.flatnonzero(pos < n_p)  # flat ray index b * n_az + j
    pos = pos[idx]
    beam, j = idx // n_az, idx % n_az
    hi = PROFILE[pos]
    lo = np.where(pos > 0, PROFILE[np.maximum(pos - 1, 0)], 0.0)
    cx, sy, te = cos_az[j], sin_az[j], tan_e[beam]
    for _ in range(BISECTIONS):
        mid = 0.5 * (lo + hi)
        up = height + mid * te > g.height(mid * cx, mid * sy)
        lo = np.where(up, mid, lo)
        hi = np.where(up, hi, mid)
    x, y = hi * cx, hi * sy
    label, rho, noise = g.surface(x, y)
    e = 0.05
    h0 = g.height(x, y)
    gx = (g.height(x + e, y) - h0) / e
    gy = (g.height(x, y + e) - h0) / e
    ce = np.cos(elev)[beam]
    cos_inc = np.abs(-gx * ce * cx - gy * ce * sy + np.sin(elev)[beam]) / np.sqrt(gx * gx + gy * gy + 1)
    hits.update(idx, 0.5 * (lo + hi) / ce, label, rho, cos_inc, noise)


def _ray_block(ob: Obstacle, s: Sensor, origin_z: float, elev: np.ndarray, az_step: float) -> np.ndarray:
    """Flat indices of the rays that can reach ``ob``'s bounding cylinder (azimuth wedge x beam band)."""
    r, z0, z1 = ob.bounds()
    dist = float(np.hypot(ob.cx, ob.cy))
    if dist - r > s.max_range:
        return np.empty(0, np.intp)
    if dist <= r + 0.05:
        cols = np.arange(s.n_azimuth)
    else:
        centre = np.arctan2(ob.cy, ob.cx)
        half = np.arcsin(min(1.0, r / dist)) + az_step
        # column j looks along az_j = pi - (j + 0.5) * az_step
        j0 = int(np.floor((np.pi - centre - half) / az_step - 0.5))
        j1 = int(np.ceil((np.pi - centre + half) / az_step - 0.5))
        cols = np.arange(j0, j1 + 1) % s.n_azimuth
    near = max(dist - r, 0.1)
    lo = min(np.arctan2(z0 - origin_z, near), np.arctan2(z0 - origin_z, dist + r)) - 0.02
    hi = max(np.arctan2(z1 - origin_z, near), np.arctan2(z1 - origin_z, dist + r)) + 0.02
    rows = np.flatnonzero((elev >= lo) & (elev <= hi))
    return (rows[:, None] * s.n_azimuth + cols[None, :]).reshape(-1)


def _hit_box(ob: Obstacle, o: np.ndarray, d: np.ndarray, rng: np.random.Generator):
    """Slab test in the box frame; returns (t, cos_inc) for the rays that hit, else t = inf."""
    c, sn = np.cos(ob.yaw), np.sin(ob.yaw)
    ox, oy = (o[0] - ob.cx) * c + (o[1] - ob.cy) * sn, -(o[0] - ob.cx) * sn + (o[1] - ob.cy) * c
    dx, dy = d[:, 0] * c + d[:, 1] * sn, -d[:, 0] * sn + d[:, 1] * c
    hz, cz = 0.5 * (ob.z1 - ob.z0), 0.5 * (ob.z1 + ob.z0)
    with np.errstate(divide="ignore", invalid="ignore"):
        near, far = [], []
        for oo, dd, h in ((ox, dx, ob.size[0]), (oy, dy, ob.size[1]), (o[2] - cz, d[:, 2], hz)):
            t1, t2 = (-h - oo) / dd, (h - oo) / dd
            near.append(np.minimum(t1, t2))
            far.append(np.maximum(t1, t2))
    near_a, far_a = np.stack(near), np.stack(far)
    t_in, t_out = np.nan_to_num(near_a, nan=-np.inf).max(0), np.nan_to_num(far_a, nan=np.inf).min(0)
    axis = np.argmax(near_a, axis=0)
    cos_inc = np.abs(np.choose(axis, [dx, dy, d[:, 2]]))
    if ob.porosity:
        t_in = t_in + rng.exponential(ob.porosity, t_in.size)
        cos_inc = rng.uniform(0.2, 1.0, t_in.size)
    hit = (t_in <= t_out) & (t_in > 0)
    return np.where(hit, t_in, np.inf), cos_inc


def _hit_cylinder(ob: Obstacle, o: np.ndarray, d: np.ndarray, rng: np.random.Generator):
    """Vertical cylinder (pole, trunk): the nearer root of the circle in the plane, within z0..z1."""
    r = ob.size[0]
    px, py = o[0] - ob.cx, o[1] - ob.cy
    a = d[:, 0] ** 2 + d[:, 1] ** 2
    b = px * d[:, 0] + py * d[:, 1]
    disc = b * b - a * (px * px + py * py - r * r)
    with np.errstate(invalid="ignore", divide="ignore"):
        t = (-b - np.sqrt(disc)) / a
    z = o[2] + t * d[:, 2]
    hit = (disc > 0) & (t > 0) & (z >= ob.z0) & (z <= ob.z1)
    t = np.where(hit, t, np.inf)
    cos_inc = np.abs((px + t * d[:, 0]) * d[:, 0] + (py + t * d[:, 1]) * d[:, 1]) / (r * np.sqrt(np.maximum(a, 1e-12)))
    return t, np.nan_to_num(np.minimum(cos_inc, 1.0))


def _hit_blob(ob: Obstacle, o: np.ndarray, d: np.ndarray, rng: np.random.Generator):
    """Porous ellipsoid: the return comes from an exponential depth inside, or the ray passes through."""
    r, rz = ob.size
    k = r / rz
    p = np.array([o[0] - ob.cx, o[1] - ob.cy, (o[2] - ob.z0) * k])
    dd = d * np.array([1.0, 1.0, k])
    a = (dd * dd).sum(1)
    b = dd @ p
    disc = b * b - a * (p @ p - r * r)
    root = np.sqrt(np.maximum(disc, 0))
    t_in, t_out = (-b - root) / a, (-b + root) / a
    t = t_in + rng.exponential(ob.porosity, t_in.size)
    hit = (disc > 0) & (t_in > 0) & (t < t_out)
    return np.where(hit, t, np.inf), rng.uniform(0.2, 1.0, t.size)


HIT = {"box": _hit_box, "hedge": _hit_box, "cylinder": _hit_cylinder, "blob": _hit_blob}


def cast_obstacles(
    scene: Scene, s: Sensor, elev: np.ndarray, origin: np.ndarray, d: np.ndarray, hits: Hits, rng: np.random.Generator
) -> None:
    """Each obstacle against the block of rays that can reach it, through the z-buffer in ``hits``."""
    az_step = 2 * np.pi / s.n_azimuth
    for ob in scene.obstacles:
        idx = _ray_block(ob, s, origin[2], elev, az_step)
        if idx.size == 0:
            continue
        t, cos_inc = HIT[ob.kind](ob, origin, d[idx], rng)
        label = np.uint32(ob.label | (ob.instance << 16))
        noise = 3.0 if ob.porosity else 1.0
        hits.update(idx, t, np.full(idx.size, label), np.full(idx.size, ob.rho), cos_inc, noise)


def simulate_points(
    seed: int, index: int, sensor_name: str = "hdl64", sequence: str = "00"
) -> tuple[np.ndarray, np.ndarray]:
    """One scan: float32 records [n, 4] (x, y, z, remission) or [n, 5] (+ reflectivity), uint32 labels [n]."""
    s = sensor(sensor_name)
    rng = np.random.default_rng((seed, _sequence_number(sequence), index, s.code))
    scene = random_scene(rng)
    elev, az = beam_angles(s, rng)
    d = ray_directions(elev, az)
    hits = Hits.empty(d.shape[0])
    cast_ground(scene, s.height, elev, az, hits)
    cast_obstacles(scene, s, elev, np.array([0.0, 0.0, s.height]), d, hits, rng)
    return _returns(hits, d, s, rng)


def _sequence_number(sequence: str) -> int:
    if not (sequence.isdigit() and sequence.isascii()):
        raise InputError(f"{given('sequences', sequence)}: sequence names are digits, e.g. 00 or 08")
    return int(sequence)


def _returns(hits: Hits, d: np.ndarray, s: Sensor, rng: np.random.Generator):
    """Noise, dropouts and the remission / reflectivity models, for the rays that hit something.

    Remission (KITTI-like, 0..0.99 in steps of 0.01) = gain * reflectance * weak incidence term
    * range fall-off + noise; reflectivity (Ouster-like, 0..255) = 100 * reflectance, 3.5x for
    retro-reflective paint, with noise and no range or incidence dependence.
    """
    idx = np.flatnonzero(np.isfinite(hits.t) & (hits.t < s.max_range))
    t = hits.t[idx] + rng.normal(0, 0.012, idx.size) * hits.noise[idx]
    rho = hits.rho[idx] * (1 + rng.normal(0, 0.08, idx.size))
    cos_inc = np.clip(hits.cos_inc[idx], 0.0, 1.0)
    remission = REMISSION_GAIN * rho * (0.7 + 0.3 * cos_inc) / np.sqrt(1 + (t / 60.0) ** 2)
    remission = np.round(np.clip(remission + rng.normal(0, 0.04, idx.size), 0.0, 0.99), 2)
    # dropouts: random, dark targets, and weak far returns
    p_drop = 0.02 + 0.4 * (remission < 0.03) + 0.3 * (t / s.max_range) ** 2
    ok = (rng.random(idx.size) >= p_drop) & (t > 0.5)
    idx, t, rho, remission = idx[ok], t[ok], rho[ok], remission[ok]
    label = hits.label[idx]
    cols = [d[idx] * t[:, None], remission[:, None]]
    if s.reflectivity:
        retro = np.where((label & 0xFFFF) == LANE_MARKING, 3.5, 1.0)
        refl = np.clip(np.round(100.0 * rho * retro + rng.normal(0, 1.5, idx.size)), 0, 255)
        cols.append(refl[:, None])
    return np.hstack(cols).astype(np.float32), label


def simulate_scan(seed: int, index: int, sensor_name: str = "hdl64", sequence: str = "00") -> Scan:
    """The scan that ``simulate`` writes, as a ``Scan`` (float32-rounded, labels masked), without disk."""
    points, labels = simulate_points(seed, index, sensor_name, sequence)
    wide = points.astype(np.float64)
    return Scan(
        xyz=np.ascontiguousarray(wide[:, :3]),
        remission=np.ascontiguousarray(wide[:, 3]),
        reflectivity=np.ascontiguousarray(wide[:, 4]) if points.shape[1] == 5 else None,
        labels=labels & 0xFFFF,
        source=f"simulated:{sensor_name}:seed={seed}:sequence={sequence}:scan={index}",
        frame_id=f"{sequence}/{index:06d}",
    )


SIMULATION_INFO = "simulation.json"  # written last: marks a folder as a complete simulate output
MAX_SCANS = 100_000  # per sequence: some 200 GB of hdl64 scans


def check_sequences(sequences: Sequence[str]) -> None:
    """InputError for a sequence name that is not a number, before any scan is simulated."""
    for seq in sequences:
        _sequence_number(seq)


def prepare_dataset(out: Path, sequences: Sequence[str]) -> None:
    """Check the sequence names and create the output folders (InputError before any scan is simulated)."""
    check_sequences(sequences)
    try:
        for seq in sequences:
            for sub in ("velodyne", "labels"):
                (Path(out) / "sequences" / seq / sub).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"{given('out', out)}: cannot write there ({exc.strerror or exc})") from None


def write_dataset(
    out: Path,
    n_scans: int,
    seed: int,
    sensor_name: str,
    sequences: Sequence[str] = ("00",),
    progress: Callable[[int], None] | None = None,
) -> list[Path]:
    """Write ``out/sequences/SS/{velodyne,labels}/NNNNNN.*`` for each sequence, then ``out/simulation.json``.

    Each file is written atomically, so an interrupted run leaves whole scans only.
    """
    s = sensor(sensor_name)
    if n_scans < 1:
        raise InputError(f"{given('scans', n_scans)}: must be at least 1")
    out = Path(out)
    prepare_dataset(out, sequences)
    written = []
    try:
        for seq in sequences:
            folder = out / "sequences" / seq
            for i in range(n_scans):
                points, labels = simulate_points(seed, i, s.name, seq)
                bin_path = folder / "velodyne" / f"{i:06d}.bin"
                with atomic_path(bin_path) as tmp:
                    points.astype("<f4").tofile(tmp)
                with atomic_path(folder / "labels" / f"{i:06d}.label") as tmp:
                    labels.astype("<u4").tofile(tmp)
                written.append(bin_path)
                if progress:
                    progress(1)
        info = {"generator": "travkan-codegen simulate", "sensor": s.name, "seed": seed, "scans_per_sequence": n_scans,
                "sequences": list(sequences), "dataset": "kitti5" if s.reflectivity else "semantickitti",
                "sensor_height_m": s.height}
        write_text_atomic(out / SIMULATION_INFO, json.dumps(info, indent=1, sort_keys=True) + "\n")
    except OSError as exc:
        raise InputError(f"{given('out', out)}: cannot write there ({exc.strerror or exc})") from None
    return written
