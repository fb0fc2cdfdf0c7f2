"""Procedural street scenes for the LiDAR simulator: a heightfield ground with a label map, and
analytic obstacles (boxes, vertical cylinders, porous ellipsoids).

The ground is laid out in road coordinates: a curved road (centre line y = c0 + c1·x + c2·x²)
with lane markings, optional parking lanes, sidewalks behind a curb, and per-side zones along
the road (buildings, gardens, parks, parking lots, plazas), plus an optional cross street. Everything a
scene holds is drawn from one ``numpy.random.Generator``, so a seed fixes the scene.
Heights are metres above the road at the sensor's foot (z = 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# SemanticKITTI semantic ids
ROAD, PARKING, SIDEWALK, OTHER_GROUND, LANE_MARKING = 40, 44, 48, 49, 60
CAR, BUILDING, FENCE, VEGETATION, TRUNK, TERRAIN, POLE = 10, 50, 51, 70, 71, 72, 80

# ground regions (an int code per ground point; REGION_LABEL maps them to semantic ids)
R_ROAD, R_PARKLANE, R_SIDEWALK, R_BUILDINGS, R_GARDEN, R_PARK, R_LOT, R_PLAZA = range(8)
REGION_LABEL = np.array([ROAD, PARKING, SIDEWALK, SIDEWALK, TERRAIN, TERRAIN, PARKING, OTHER_GROUND], dtype=np.uint32)
# mean diffuse reflectance (905 nm) per region; patches vary around it
REGION_RHO = np.array([0.16, 0.22, 0.24, 0.24, 0.26, 0.26, 0.22, 0.23])
ZONES = (R_BUILDINGS, R_GARDEN, R_PARK, R_LOT, R_PLAZA)
ZONE_P = (0.22, 0.25, 0.42, 0.07, 0.04)
GROUND_RANGE = 90.0  # the ground is only ray-cast this far (m)
CROSS_WALK = 2.5  # sidewalk width along a cross street (m)
SLOPE_RUN = 10.0  # terrain beyond a sidewalk slopes for this far, then levels off (m)
SLOPE_TAPER = 6.0  # ... and eases to flat over this far before a zone boundary, so slopes meet without cliffs


@dataclass(frozen=True)
class Waves:
    """A smooth random field: a sum of a few plane waves, roughly unit variance.

    Each wave is a parabolic sine (C1, within 6 % of sin): only +, *, abs and floor, three
    times cheaper than ``np.sin`` here and bit-identical on every platform.
    """

    fx: np.ndarray  # cycles per metre along x
    fy: np.ndarray
    phase: np.ndarray  # cycles
    amp: float

    @staticmethod
    def random(rng: np.random.Generator, n: int, wavelength: tuple[float, float]) -> "Waves":
        ang = rng.uniform(0, 2 * np.pi, n)
        f = 1.0 / np.exp(rng.uniform(np.log(wavelength[0]), np.log(wavelength[1]), n))
        return Waves(f * np.cos(ang), f * np.sin(ang), rng.uniform(0, 1, n), float(np.sqrt(2.0 / n)))

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        out = _parabolic_sine(self.fx[0] * x + self.fy[0] * y + self.phase[0])
        for i in range(1, self.fx.size):
            out += _parabolic_sine(self.fx[i] * x + self.fy[i] * y + self.phase[i])
        out *= self.amp
        return out


def _parabolic_sine(u: np.ndarray) -> np.ndarray:
    """A period-1 wave like sin(2*pi*u): 8 g (2|g| - 1) with g = frac(u) - 1/2 (modifies nothing)."""
    g = u - np.floor(u)
    g -= 0.5
    w = np.abs(g)
    w *= 2.0
    w -= 1.0
    w *= g
    w *= 8.0
    return w


@dataclass(frozen=True)
class Swell:
    """A gentle random cubic surface, |value| <= 1 over the ground's extent (cheap: no trig)."""

    coef: np.ndarray  # [10] for 1, u, v, u², uv, v², u³, u²v, uv², v³

    @staticmethod
    def random(rng: np.random.Generator) -> "Swell":
        c = rng.normal(size=10)
        return Swell(c / np.abs(c).sum())

    def __call__(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        u, v = x / GROUND_RANGE, y / GROUND_RANGE
        c = self.coef
        cubic_u = u * (c[1] + u * (c[3] + u * c[6] + v * c[7]))
        return c[0] + cubic_u + v * (c[2] + v * (c[5] + v * c[9] + u * c[8]) + u * c[4])


@dataclass(frozen=True)
class Obstacle:
    """One analytic primitive: ``kind`` is "box" (oriented, solid), "hedge" (oriented box, porous),
    "cylinder" (vertical) or "blob" (vertical ellipsoid, porous); ``size`` is (hx, hy) for boxes,
    (r,) for cylinders and (r_xy, r_z) for blobs; z0..z1 its vertical extent (blobs: centre z0)."""

    kind: str
    label: int
    cx: float
    cy: float
    size: tuple[float, ...]
    z0: float
    z1: float
    yaw: float = 0.0
    rho: float = 0.3
    instance: int = 0
    porosity: float = 0.0

    def bounds(self) -> tuple[float, float, float]:
        """Bounding circle radius in the plane, and the z extent."""
        if self.kind in ("box", "hedge"):
            return float(np.hypot(*self.size)), self.z0, self.z1
        if self.kind == "cylinder":
            return self.size[0], self.z0, self.z1
        return self.size[0], self.z0 - self.size[1], self.z0 + self.size[1]


@dataclass(frozen=True)
class Ground:
    """The heightfield and label map; ``height``/``surface`` are vectorised over points."""

    c0: float
    c1: float
    c2: float
    width: float
    sidewalk: np.ndarray  # float [2, M] sidewalk width per side and segment (0 = terrain meets the curb)
    curb: float
    grade: float
    seg_bounds: np.ndarray  # [M-1] segment boundaries along x
    zone: np.ndarray  # int [2, M] region code beyond the sidewalk, per side (0 left, 1 right) and segment
    parklane: np.ndarray  # float [2, M] parking-lane width (0 = none)
    tslope: np.ndarray  # float [2, M] terrain slope beyond the sidewalk (park zones)
    trough: np.ndarray  # float [2, M] terrain roughness amplitude (m)
    tcurb: np.ndarray  # float [2, M] terrain level relative to the sidewalk top (m)
    cross_x: float  # centre of a cross street along x (nan = none)
    cross_w: float
    undulation: Swell
    und_amp: float
    bumps: Waves  # short-wavelength roughness
    patches: Waves  # where the asphalt is rough / worn
    road_rough: float
    vegmask: Waves  # low vegetation in parks
    veg_height: float
    tint: Waves  # slow reflectance variation

    def lateral(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Signed distance from the road centre line (approximately), + to the left."""
        slope = self.c1 + 2 * self.c2 * x
        return (y - (self.c0 + (self.c1 + self.c2 * x) * x)) / np.sqrt(1 + slope * slope)

    def road_point(self, s: np.ndarray, lat: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """World (x, y, yaw) of road coordinates: ``s`` along x, ``lat`` off the centre line."""
        slope = self.c1 + 2 * self.c2 * s
        norm = np.sqrt(1 + slope * slope)
        y = self.c0 + (self.c1 + self.c2 * s) * s
        return s - lat * slope / norm, y + lat / norm, np.arctan(slope)

    def regions(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Region code per point, the signed lateral offset, the distance beyond the sidewalk's outer
        edge, and the (side, segment) flat index."""
        lat = self.lateral(x, y)
        a = np.abs(lat)
        cell = (lat < 0).astype(np.intp) * self.zone.shape[1] + np.searchsorted(self.seg_bounds, x)
        e_park = 0.5 * self.width + self.parklane.reshape(-1)[cell]
        e_side = e_park + self.sidewalk.reshape(-1)[cell]
        region = self.zone.reshape(-1)[cell].astype(np.int8)
        region[a < e_side] = R_SIDEWALK
        region[a < e_park] = R_PARKLANE
        if np.isfinite(self.cross_x):
            dx = np.abs(x - self.cross_x)
            region[(dx < 0.5 * self.cross_w + CROSS_WALK) & (a >= e_park)] = R_SIDEWALK
            region[dx < 0.5 * self.cross_w] = R_ROAD
        region[a < 0.5 * self.width] = R_ROAD
        return region, lat, a - e_side, cell

    def height(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        """Ground height (m) at (x, y)."""
        region, lat, beyond, cell = self.regions(x, y)
        h = self.grade * x + self.und_amp * self.undulation(x, y)
        h -= 0.015 * np.minimum(np.abs(lat), 0.5 * self.width)  # road crown
        h[region >= R_SIDEWALK] += self.curb
        road = np.flatnonzero(region == R_ROAD)
        patch = self.patches(x.flat[road], y.flat[road])
        road, patch = road[patch > 0], patch[patch > 0]
        h.flat[road] += self.road_rough * patch * self.bumps(x.flat[road], y.flat[road])
        garden = np.flatnonzero(region == R_GARDEN)
        h.flat[garden] += self.trough.reshape(-1)[cell.flat[garden]] * self.bumps(x.flat[garden], y.flat[garden])
        park = np.flatnonzero(region == R_PARK)
        if park.size:
            c, b = cell.flat[park], np.maximum(beyond.flat[park], 0)
            xp, yp = x.flat[park], y.flat[park]
            m = c % self.zone.shape[1]
            edges = np.concatenate([[-np.inf], self.seg_bounds, [np.inf]])
            taper = np.clip(np.minimum(xp - edges[m], edges[m + 1] - xp) / SLOPE_TAPER, 0.0, 1.0)
            lift = self.tcurb.reshape(-1)[c] + self.tslope.reshape(-1)[c] * np.minimum(b, SLOPE_RUN) * taper
            lift += self.veg_height * _veg_cover(self.vegmask(xp, yp))
            lift += self.trough.reshape(-1)[c] * self.bumps(xp, yp)
            h.flat[park] += lift
        return h

    def surface(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(semantic label, reflectance, extra range-noise scale) at ground points."""
        region, lat, _, _ = self.regions(x, y)
        label = REGION_LABEL[region]
        rho = REGION_RHO[region] * (1 + 0.18 * self.tint(x, y))
        noise = np.ones_like(x)
        road = region == R_ROAD
        rough = road & (self.patches(x, y) > 0.6)
        rho[rough] *= 0.75  # patched asphalt is darker
        edge = np.abs(np.abs(lat) - (0.5 * self.width - 0.3)) < 0.075
        centre = (np.abs(lat) < 0.06) & (np.mod(x, 9.0) < 3.0)
        marking = road & (edge | centre)
        if np.isfinite(self.cross_x):
            marking &= np.abs(x - self.cross_x) > 0.5 * self.cross_w
        label[marking] = LANE_MARKING
        rho[marking] = 0.45
        noise[region == R_GARDEN] = 2.0
        park = region == R_PARK
        if park.any():
            veg = _veg_cover(self.vegmask(x[park], y[park])) > 0.3
            idx = np.flatnonzero(park)[veg]
            label[idx] = VEGETATION
            rho[idx] = 0.30
            noise[park] = 2.0
            noise[idx] = 4.0
        return label, rho, noise


def _veg_cover(mask: np.ndarray) -> np.ndarray:
    """0..1 low-vegetation cover from a smooth field (patches where it exceeds 0.5)."""
    return np.clip((mask - 0.5) * 2.5, 0, 1)


@dataclass(frozen=True)
class Scene:
    ground: Ground
    obstacles: list[Obstacle]


def random_scene(rng: np.random.Generator) -> Scene:
    """Draw a street scene: road geometry, zones, then the obstacles that furnish them."""
    width = rng.uniform(6.0, 10.0)
    n_seg = int(rng.integers(6, 11))
    bounds = np.sort(rng.uniform(-GROUND_RANGE, GROUND_RANGE, n_seg - 1))
    zone = rng.choice(ZONES, size=(2, n_seg), p=ZONE_P)
    parklane = np.where(rng.random((2, n_seg)) < 0.35, rng.uniform(2.0, 2.6, (2, n_seg)), 0.0)
    cross = rng.random() < 0.3
    ground = Ground(
        c0=rng.uniform(-0.3, 0.3) * width,
        c1=rng.uniform(-0.08, 0.08),
        c2=rng.uniform(-1, 1) / rng.uniform(120, 600),
        width=width,
        sidewalk=np.where((zone == R_PARK) & (rng.random((2, n_seg)) < 0.5), 0.0, rng.uniform(1.2, 3.0, (2, n_seg))),
        curb=rng.uniform(0.10, 0.16),
        grade=rng.uniform(-0.03, 0.03),
        seg_bounds=bounds,
        zone=zone,
        parklane=parklane,
        tslope=rng.uniform(-0.10, 0.18, (2, n_seg)),
        trough=np.exp(rng.uniform(np.log(0.004), np.log(0.07), (2, n_seg))),
        tcurb=rng.uniform(-0.12, 0.05, (2, n_seg)),
        cross_x=float(rng.choice([-1, 1]) * rng.uniform(12, 35)) if cross else float("nan"),
        cross_w=rng.uniform(6.0, 9.0),
        undulation=Swell.random(rng),
        und_amp=rng.uniform(0.0, 1.0),
        bumps=Waves.random(rng, 3, (0.15, 0.9)),
        patches=Waves.random(rng, 3, (6.0, 25.0)),
        road_rough=rng.uniform(0.005, 0.03),
        vegmask=Waves.random(rng, 3, (3.0, 12.0)),
        veg_height=rng.uniform(0.15, 0.5),
        tint=Waves.random(rng, 3, (3.0, 20.0)),
    )
    return Scene(ground, _furnish(rng, ground))


def _segments(ground: Ground) -> list[tuple[float, float]]:
    edges = np.concatenate([[-GROUND_RANGE], ground.seg_bounds, [GROUND_RANGE]])
    return list(zip(edges[:-1].tolist(), edges[1:].tolist()))


def _furnish(rng: np.random.Generator, g: Ground) -> list[Obstacle]:
    """Obstacles per side and segment, placed in road coordinates so none blocks the road."""
    parts: list[dict] = []  # obstacle fields with (s, lat) instead of world (cx, cy)
    instance = iter(range(1, 1 << 16))
    for side, sign in ((0, 1.0), (1, -1.0)):
        for m, (s0, s1) in enumerate(_segments(g)):
            e_park = 0.5 * g.width + g.parklane[side, m]
            e_side = e_park + g.sidewalk[side, m]
            zone = g.zone[side, m]
            if g.parklane[side, m] > 0:
                for s in np.arange(s0 + 3, s1 - 3, rng.uniform(5.5, 7.5)):
                    if rng.random() < 0.65:
                        parts += _car(rng, s, sign * (0.5 * g.width + 1.1), 0.0, next(instance))
            for s in np.arange(s0 + rng.uniform(2, 10), s1 - 1, rng.uniform(14, 35)):
                parts.append(_pole(rng, s, sign * (e_side - rng.uniform(0.3, 0.6))))
            if zone in (R_BUILDINGS, R_GARDEN):
                parts += _buildings(rng, g, s0, s1, sign, e_side)
            elif zone == R_PARK:
                parts += _park(rng, g, s0, s1, sign, e_side)
            elif zone == R_LOT:
                for row in np.arange(e_side + 3.0, e_side + 30.0, 6.0):
                    for s in np.arange(s0 + 2, s1 - 2, rng.uniform(2.5, 3.0)):
                        if rng.random() < 0.55:
                            parts += _car(rng, s, sign * row, np.pi / 2, next(instance))
            elif zone == R_PLAZA:
                for _ in range(int(rng.integers(0, 4))):
                    parts.append(_pole(rng, rng.uniform(s0, s1), sign * (e_side + rng.uniform(1, 15))))
    for _ in range(int(rng.integers(1, 7))):  # traffic: cars in the road, away from the ego vehicle
        s = rng.choice([-1, 1]) * rng.uniform(8, 45)
        parts += _car(rng, s, rng.choice([-1, 1]) * rng.uniform(0.15, 0.3) * g.width, 0.0, next(instance))
    return _place(g, parts)


def _place(g: Ground, parts: list[dict]) -> list[Obstacle]:
    """Road coordinates -> world, obstacles standing on the ground (sunk a little into slopes)."""
    if not parts:
        return []
    s = np.array([p.pop("s") for p in parts])
    lat = np.array([p.pop("lat") for p in parts])
    x, y, yaw = g.road_point(s, lat)
    base = g.height(x, y) - 0.05
    out = []
    for p, xi, yi, yawi, zi in zip(parts, x.tolist(), y.tolist(), yaw.tolist(), base.tolist()):
        p["yaw"] = p.get("yaw", 0.0) + yawi
        p["z0"] += zi
        p["z1"] += zi
        out.append(Obstacle(cx=xi, cy=yi, **p))
    return out


def _car(rng: np.random.Generator, s: float, lat: float, yaw: float, inst: int) -> list[dict]:
    length, width = rng.uniform(3.8, 4.9), rng.uniform(1.65, 1.95)
    rho = float(rng.uniform(0.03, 0.35))
    body = dict(kind="box", label=CAR, s=s, lat=lat, size=(length / 2, width / 2), z0=0.3, z1=rng.uniform(0.9, 1.1),
                yaw=yaw, rho=rho, instance=inst)
    cabin = dict(kind="box", label=CAR, s=s, lat=lat, size=(length * 0.28, width * 0.45), z0=0.9,
                 z1=rng.uniform(1.35, 1.65), yaw=yaw, rho=rho * 0.6, instance=inst)
    return [body, cabin]


def _pole(rng: np.random.Generator, s: float, lat: float) -> dict:
    return dict(kind="cylinder", label=POLE, s=s, lat=lat, size=(rng.uniform(0.05, 0.13),), z0=0.0,
                z1=rng.uniform(3.5, 8.0), rho=rng.uniform(0.1, 0.35))


def _tree(rng: np.random.Generator, s: float, lat: float) -> list[dict]:
    top = rng.uniform(1.8, 3.5)
    crown = rng.uniform(1.2, 3.2)
    trunk = dict(kind="cylinder", label=TRUNK, s=s, lat=lat, size=(rng.uniform(0.12, 0.35),), z0=0.0, z1=top + crown,
                 rho=rng.uniform(0.18, 0.3))
    leaves = dict(kind="blob", label=VEGETATION, s=s, lat=lat, size=(crown, crown * rng.uniform(0.7, 1.1)),
                  z0=top + crown * 0.8, z1=top + crown * 0.8, rho=rng.uniform(0.18, 0.32), porosity=0.4)
    return [trunk, leaves]


def _bush(rng: np.random.Generator, s: float, lat: float) -> dict:
    r = rng.uniform(0.3, 1.4)
    rz = r * rng.uniform(0.4, 0.9)
    return dict(kind="blob", label=VEGETATION, s=s, lat=lat, size=(r, rz), z0=rz * 0.4, z1=rz * 0.4,
                rho=rng.uniform(0.18, 0.32), porosity=0.25)


def _buildings(rng: np.random.Generator, g: Ground, s0: float, s1: float, sign: float, e_side: float) -> list[dict]:
    out: list[dict] = []
    setback = rng.uniform(0.0, 5.0)
    if setback > 1.5 and rng.random() < 0.5:  # a hedge in the front garden
        for s in np.arange(s0, s1 - 4, 8.0):
            out.append(dict(kind="hedge", label=VEGETATION, s=s + 4, lat=sign * (e_side + 0.6), size=(3.8, 0.4),
                            z0=0.0, z1=rng.uniform(0.7, 1.6), rho=rng.uniform(0.18, 0.32), porosity=0.2))
    if rng.random() < 0.5:  # street trees on the sidewalk
        for s in np.arange(s0 + 3, s1 - 3, rng.uniform(7, 14)):
            out += _tree(rng, s, sign * (e_side - 0.8))
    s = s0 + rng.uniform(0, 3)
    while s < s1 - 4:
        length = min(rng.uniform(8, 25), s1 - s)
        depth = rng.uniform(8, 18)
        bow = abs(g.c2) * (length / 2) ** 2 + 0.3  # keep the facade off the sidewalk where the road curves
        out.append(dict(kind="box", label=BUILDING, s=s + length / 2, lat=sign * (e_side + setback + bow + depth / 2),
                        size=(length / 2, depth / 2), z0=-0.5, z1=rng.uniform(4, 18), rho=rng.uniform(0.15, 0.4)))
        s += length + rng.uniform(0, 4)
    return out


def _park(rng: np.random.Generator, g: Ground, s0: float, s1: float, sign: float, e_side: float) -> list[dict]:
    out: list[dict] = []
    area = (s1 - s0) * 30.0
    for _ in range(int(rng.poisson(area * rng.uniform(0.002, 0.01)))):
        out += _tree(rng, rng.uniform(s0, s1), sign * (e_side + rng.uniform(1.0, 30.0)))
    for _ in range(int(rng.poisson(area * rng.uniform(0.002, 0.012)))):
        out.append(_bush(rng, rng.uniform(s0, s1), sign * (e_side + rng.uniform(0.5, 25.0))))
    if rng.random() < 0.3:
        for s in np.arange(s0, s1 - 5, 10.0):
            out.append(dict(kind="box", label=FENCE, s=s + 5, lat=sign * (e_side + 0.4), size=(4.9, 0.03), z0=0.0,
                            z1=rng.uniform(0.9, 1.8), rho=rng.uniform(0.15, 0.35)))
    return out
