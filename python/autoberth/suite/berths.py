"""Generated berths and random starts, for testing a harbor beyond its shipped scenarios.

``pier_berths`` puts a berth alongside every face of every obstacle that is long enough for the
hull, in both headings, ``offset`` m off the face (hull side to face), and keeps the poses that
are valid scenario goals (hull inside the boundary and ``safety_margin`` from every obstacle).
Only the part of a face in the water counts: a finger pier drawn across the shore line gets its
berth centred on the wet part of its face (which must be a hull long), not on the whole edge.
``random_starts`` draws start poses in free water with a random heading, seeded: the hull keeps
``clearance`` from the boundary, every obstacle, every obstacle that an ``add_obstacle`` event adds
later (``event_obstacle_clearance``) and every traffic vessel at t = 0.
``variants`` combines them into scenarios.
"""
from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, replace

import numpy as np
from shapely.geometry import LineString
from shapely.geometry import Polygon as ShapelyPolygon

from .. import geometry
from ..scenario import FieldError, Goal, Scenario

__all__ = ["Berth", "event_obstacle_clearance", "pier_berths", "random_starts", "variants"]


@dataclass(frozen=True)
class Berth:
    obstacle: int  # index in harbor.obstacles
    face: int  # edge index of that obstacle (vertex face -> face + 1)
    pose: tuple[float, float, float]  # x, y (m), psi (rad)

    @property
    def label(self) -> str:
        return f"o{self.obstacle}f{self.face}h{round(math.degrees(self.pose[2])) % 360:03d}"


def pier_berths(scenario: Scenario, offset: float = 1.0, min_face: float | None = None) -> list[Berth]:
    """Every face at least ``min_face`` long (default: the hull length), both headings."""
    v, harbor = scenario.vessel, scenario.harbor
    min_face = v.length if min_face is None else min_face
    water = ShapelyPolygon(harbor.boundary)
    out = []
    for i, poly in enumerate(harbor.obstacles):
        p = geometry.orient_ccw(np.asarray(poly, float))
        for j in range(len(p)):
            a, b = p[j], p[(j + 1) % len(p)]
            d = b - a
            length = float(np.hypot(*d))
            if length < min_face:
                continue
            wet = _wet_part(water, a, b)
            if wet is None or wet[1] < min_face:
                continue
            t = d / length
            n = np.array([t[1], -t[0]])  # outward normal of a counter-clockwise polygon
            centre = wet[0] + n * (offset + v.beam / 2)
            psi = math.atan2(t[1], t[0])
            for heading in (psi, psi + math.pi):
                pose = (float(centre[0]), float(centre[1]), float(math.remainder(heading, 2 * math.pi)))
                if _valid_goal(scenario, pose):
                    out.append(Berth(i, j, pose))
    return out


def _wet_part(water, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, float] | None:
    """(midpoint, length) of the longest stretch of the face a-b inside the water, or None."""
    seg = LineString([a, b])
    if water.covers(seg):
        return (a + b) / 2, float(seg.length)
    cut = water.intersection(seg)
    parts = [g for g in getattr(cut, "geoms", [cut]) if isinstance(g, LineString) and g.length > 0]
    if not parts:
        return None
    best = max(parts, key=lambda g: g.length)
    (x0, y0), (x1, y1) = best.coords[0], best.coords[-1]
    return np.array([(x0 + x1) / 2, (y0 + y1) / 2]), float(best.length)


def _valid_goal(scenario: Scenario, pose) -> bool:
    try:
        replace(scenario, goal=replace(scenario.goal, pose=pose))
    except (FieldError, ValueError):
        return False
    return True


def event_obstacle_clearance(scenario: Scenario, hull) -> float:
    """Smallest signed distance (``geometry.signed_distance``) from ``hull`` to an obstacle that
    an ``add_obstacle`` event of ``scenario`` adds during the run; ``inf`` if none does.

    A start must keep clear of these too: the boat would be hit where it waits (the obstacle
    appears on top of it) or boxed in before it has moved."""
    gaps = [geometry.signed_distance(hull, ShapelyPolygon(e.polygon)) for e in scenario.events
            if e.kind == "add_obstacle" and e.polygon is not None]
    return min(gaps, default=math.inf)


def random_starts(scenario: Scenario, n: int, seed: int, clearance: float = 3.0,
                  tries: int = 10000) -> list[tuple[float, float, float]]:
    """``n`` start poses in free water, random heading: the hull ``clearance`` m from the
    boundary, every obstacle, every obstacle an event adds later and every traffic vessel at
    t = 0."""
    rng = np.random.default_rng(seed)
    v, harbor = scenario.vessel, scenario.harbor
    box = np.asarray(harbor.boundary, float)
    lo, hi = box.min(axis=0), box.max(axis=0)
    vessels = [geometry.traffic_ellipse(tr, 0.0) for tr in scenario.traffic]
    out: list[tuple[float, float, float]] = []
    for _ in range(tries):
        if len(out) == n:
            break
        pose = (float(rng.uniform(lo[0], hi[0])), float(rng.uniform(lo[1], hi[1])),
                float(rng.uniform(-math.pi, math.pi)))
        hull = geometry.hull_polygon(pose, v.length, v.beam)
        if (geometry.clearance(hull, harbor, vessels) < clearance
                or event_obstacle_clearance(scenario, hull) < clearance):
            continue
        try:
            out.append(replace(scenario, start=pose).start)
        except (FieldError, ValueError):
            continue
    if len(out) < n:
        raise ValueError(f"found only {len(out)} of {n} random starts in {tries} tries")
    return out


def variants(scenario: Scenario, starts: int = 3, seed: int = 0, offset: float = 1.0
             ) -> Iterator[Scenario]:
    """One scenario per (generated berth, random start), named ``<name>-<berth>-s<k>``."""
    berths = pier_berths(scenario, offset)
    for b_i, berth in enumerate(berths):
        for k, start in enumerate(random_starts(scenario, starts, seed + 1000 * b_i)):
            goal = Goal(pose=berth.pose, position_tolerance=scenario.goal.position_tolerance,
                        heading_tolerance=scenario.goal.heading_tolerance,
                        time_limit=max(scenario.goal.time_limit, 600.0),
                        approach=scenario.goal.approach, settle_time=scenario.goal.settle_time)
            try:
                yield replace(scenario, name=f"{scenario.name}-{berth.label}-s{k}", start=start,
                              goal=goal, traffic=(), events=())
            except (FieldError, ValueError):
                continue  # the start is too close to the berth pose itself
