"""Radar and lidar against the true world (the vessels as their ellipses, the harbor's
obstacles and shore), seeded.

Radar (:class:`Radar`)
    One scan every ``period`` s: a range and bearing (world frame, north-stabilised as a
    radar with a heading sensor gives it) of each vessel's centre and of points every
    ``EDGE_SPACING`` m along the obstacles' and the shore's edges, each seen with probability
    ``detection_probability``, between ``blind_zone`` and ``range``; with Gaussian noise on
    range and bearing; plus Poisson(``clutter``) false returns uniform over the covered
    annulus. There is no occlusion and no target extent: one return per vessel.
Lidar (:class:`Lidar`)
    One scan every ``period`` s: 360 / ``angle_resolution`` beams from the boat's reference
    point, each the range to the first edge it meets (the obstacles, the shore and every
    vessel's ellipse as a 72-gon), up to ``range`` (at most 100 m), with Gaussian range noise;
    a beam that meets nothing returns no point.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import geometry

__all__ = ["EDGE_SPACING", "Lidar", "LidarScan", "Radar", "RadarReturn", "segments"]

EDGE_SPACING = 5.0  # m between the radar's returns along an obstacle's or the shore's edge


@dataclass(frozen=True)
class RadarReturn:
    t: float
    range: float  # m
    bearing: float  # rad, world frame, anticlockwise from east
    origin: tuple[float, float]  # m, where the boat was
    source: str  # "vessel", "edge" or "clutter" (the truth, for the tracker's quality only)


@dataclass(frozen=True)
class LidarScan:
    t: float
    origin: tuple[float, float]  # m
    angles: np.ndarray  # (n,) rad, world frame
    ranges: np.ndarray  # (n,) m, inf where the beam met nothing

    def points(self) -> np.ndarray:
        """(m, 2) the returns in the local frame."""
        ok = np.isfinite(self.ranges)
        r, a = self.ranges[ok], self.angles[ok]
        return np.column_stack([self.origin[0] + r * np.cos(a), self.origin[1] + r * np.sin(a)])


def _rings(harbor) -> list[np.ndarray]:
    return [np.asarray(harbor.boundary, float)] + [np.asarray(p, float) for p in harbor.obstacles]


def segments(harbor, traffic) -> tuple[np.ndarray, np.ndarray]:
    """(m, 2) starts and (m, 2) ends of every edge in the world: the shore, the obstacles and
    the vessels' ellipses."""
    rings = _rings(harbor) + [np.asarray(geometry.ellipse_polygon(tr.center, tr.semi_axes, tr.heading)
                                         .exterior.coords)[:-1] for tr in traffic]
    a = np.vstack(rings)
    b = np.vstack([np.roll(r, -1, axis=0) for r in rings])
    return a, b


class Radar:
    def __init__(self, settings, rng: np.random.Generator):
        self.s, self.rng = settings, rng
        self._next = 0.0

    def due(self, t: float) -> bool:
        return t + 1e-9 >= self._next

    def scan(self, t: float, own_xy, traffic, harbor) -> list[RadarReturn]:
        s, rng = self.s, self.rng
        self._next = t + s.period
        o = np.asarray(own_xy, float)
        targets = [(np.asarray(tr.center, float), "vessel") for tr in traffic]
        for ring in _rings(harbor):
            pts: list[np.ndarray] = []
            for p, q in zip(ring, np.roll(ring, -1, axis=0)):
                n = max(int(math.ceil(np.hypot(*(q - p)) / EDGE_SPACING)), 1)
                for k in range(n):  # one return per EDGE_SPACING: the radar resolves no finer
                    x = p + (q - p) * (k / n)
                    if all(np.hypot(*(x - y)) >= EDGE_SPACING for y in pts[-4:] + pts[:1]):
                        pts.append(x)
            targets += [(x, "edge") for x in pts]
        out = []
        for pos, source in targets:
            d = pos - o
            r = float(np.hypot(*d))
            if not s.blind_zone <= r <= s.range or rng.random() >= s.detection_probability:
                continue
            out.append(RadarReturn(t, r + float(rng.normal(0.0, s.range_noise)),
                                   math.atan2(d[1], d[0]) + float(rng.normal(0.0, math.radians(s.bearing_noise))),
                                   (float(o[0]), float(o[1])), source))
        for _ in range(int(rng.poisson(s.clutter))):
            r = math.sqrt(rng.uniform(s.blind_zone ** 2, s.range ** 2))  # uniform over the annulus
            out.append(RadarReturn(t, r, float(rng.uniform(-math.pi, math.pi)), (float(o[0]), float(o[1])),
                                   "clutter"))
        return out


class Lidar:
    def __init__(self, settings, rng: np.random.Generator):
        self.s, self.rng = settings, rng
        n = int(round(360.0 / settings.angle_resolution))
        self.angles = np.arange(n) * (2 * math.pi / n) - math.pi
        self._next = 0.0

    def due(self, t: float) -> bool:
        return t + 1e-9 >= self._next

    def scan(self, t: float, own_xy, traffic, harbor) -> LidarScan:
        self._next = t + self.s.period
        o = np.asarray(own_xy, float)
        a, b = segments(harbor, traffic)
        ranges = ray_cast(o, self.angles, a, b, self.s.range)
        hit = np.isfinite(ranges)
        ranges[hit] += self.rng.normal(0.0, self.s.range_noise, int(hit.sum()))
        return LidarScan(t, (float(o[0]), float(o[1])), self.angles, ranges)


def ray_cast(o: np.ndarray, angles: np.ndarray, a: np.ndarray, b: np.ndarray, max_range: float) -> np.ndarray:
    """(n,) range along each ray from ``o`` to the nearest segment a-b within ``max_range``,
    inf where none is."""
    near = np.minimum(np.hypot(*(a - o).T), np.hypot(*(b - o).T)) <= max_range + np.hypot(*(b - a).T)
    a, b = a[near], b[near]
    d = np.column_stack([np.cos(angles), np.sin(angles)])  # (n, 2)
    e = b - a  # (m, 2)
    w = a - o  # (m, 2)
    den = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]  # d x e
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (w[None, :, 0] * e[None, :, 1] - w[None, :, 1] * e[None, :, 0]) / den  # along the ray
        u = (w[None, :, 0] * d[:, None, 1] - w[None, :, 1] * d[:, None, 0]) / den  # along the segment
    ok = (np.abs(den) > 1e-12) & (t > 1e-6) & (u >= 0) & (u <= 1)
    t = np.where(ok, t, np.inf)
    r = t.min(axis=1) if t.shape[1] else np.full(len(angles), np.inf)
    r[r > max_range] = np.inf
    return r
