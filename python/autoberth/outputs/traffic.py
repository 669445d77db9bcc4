"""A run's seamanship in traffic, for ``metrics.json`` (docs/scenario-format.md, "Traffic").

Per vessel: the closest distance hull to hull (the real hull rectangle against the vessel's
true ellipse, as 72-vertex polygons, shapely) and when it happened; whether the harbor's
``traffic_margin`` held while the vessel moved, and when it did not, whose action closed the
distance and who was the give-way vessel; and the vessel's encounters (``colreg``): the class,
the CPA, our first action, whether we crossed ahead of a vessel we gave way to. Over the run:
``min_traffic_clearance_m`` and the share of channel transit in the starboard half.
"""
from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import LineString, Point
from shapely.geometry import Polygon as ShapelyPolygon
from shapely.ops import nearest_points

from .. import colreg, geometry

__all__ = [
    "ACTION_COURSE_DEG",
    "ACTION_SPEED",
    "BLAME_WINDOW_S",
    "CHANNEL_WIDTH",
    "starboard_share",
    "traffic_metrics",
]

ACTION_COURSE_DEG = 10.0  # a course change of at least this, from the encounter's start, is an action
ACTION_SPEED = 0.2  # ... or a speed change of at least this fraction
BLAME_WINDOW_S = 10.0  # s before the margin broke over which the closing is shared out
CHANNEL_WIDTH = 60.0  # m: water narrower than this across our course is a channel
_RAY = 200.0  # m the rays across our course reach
_TRANSIT_SPEED = 0.3  # m/s: slower rows are not channel transit


def _num(x) -> float | None:
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def _blame(run, k: int, j: int, vel: np.ndarray) -> str:
    """Whose motion closed the distance to vessel j over the ``BLAME_WINDOW_S`` before row k:
    ``"us"``, ``"them"`` or ``"both"`` (each side's closing speed along the line between the
    nearest points of the two hulls, summed; a side with more than two thirds of it is the one)."""
    sc = run.scenario
    t = np.asarray(run.t, float)
    eta = np.asarray(run.eta, float).reshape(-1, 3)
    ours = theirs = 0.0
    for i in range(k, -1, -1):
        if t[k] - t[i] > BLAME_WINDOW_S:
            break
        tr = run.traffic_at(i)[j]
        hull = geometry.hull_polygon(eta[i], sc.vessel.length, sc.vessel.beam)
        ell = geometry.traffic_ellipse(tr, 0.0)
        a, b = nearest_points(hull, ell)
        n = np.array([b.x - a.x, b.y - a.y])
        if np.hypot(*n) < 1e-9:
            n = np.asarray(tr.center, float) - eta[i, :2]
        n = n / max(float(np.hypot(*n)), 1e-9)
        ours += max(float(vel[i] @ n), 0.0)
        theirs += max(-float(np.asarray(tr.velocity, float) @ n), 0.0)
    total = ours + theirs
    if total <= 1e-9:
        return "both"
    return "us" if ours > 2 * total / 3 else "them" if theirs > 2 * total / 3 else "both"


def _party(who: str, name: str) -> str:
    return {"us": "own ship", "them": name, "both": f"both (own ship and {name})"}.get(who, "none")


def _encounters(run, j: int, tl: colreg.Timeline, vel: np.ndarray, per_vessel: np.ndarray) -> list[dict]:
    """The encounters of vessel j: one entry per stretch of rows with a class other than safe."""
    t = np.asarray(run.t, float)
    eta = np.asarray(run.eta, float).reshape(-1, 3)
    out = []
    k, n = 0, len(tl.classes)
    while k < n:
        cls = tl.classes[k][j] if j < len(tl.classes[k]) else "safe"
        if cls == "safe":
            k += 1
            continue
        start = k
        while k < n and tl.classes[k][j] == cls:
            k += 1
        end = k - 1
        g0 = tl.pairs[start][j]
        ref = vel[max(start - 1, 0)] if np.hypot(*vel[start]) < 1e-9 else vel[start]
        ref_speed = float(np.hypot(*ref))
        ref_course = math.atan2(ref[1], ref[0]) if ref_speed >= colreg.MOVING_SPEED else float(eta[start, 2])
        first = None
        best_course, best_speed = 0.0, 0.0
        for i in range(start, end + 1):
            sp = float(np.hypot(*vel[i]))
            course = math.atan2(vel[i][1], vel[i][0]) if sp >= colreg.MOVING_SPEED else float(eta[i, 2])
            dcourse = -math.degrees(float(_wrap(course - ref_course)))  # + to starboard
            dspeed = (sp - ref_speed) / ref_speed if ref_speed >= colreg.MOVING_SPEED else 0.0
            if abs(dcourse) > abs(best_course):
                best_course = dcourse
            if abs(dspeed) > abs(best_speed):
                best_speed = dspeed
            if first is None and (abs(dcourse) >= ACTION_COURSE_DEG or abs(dspeed) >= ACTION_SPEED):
                first = i
        crossed = None
        if cls == "crossing give-way":
            crossed = False
            side = None
            for i in range(start, min(end + 1 + int(round(60 / max(run.dt, 1e-9))), n)):
                tr = run.traffic_at(i)[j]
                v = np.asarray(tr.velocity, float)
                if np.hypot(*v) < colreg.MOVING_SPEED:
                    continue
                v = v / np.hypot(*v)
                rel = eta[i, :2] - np.asarray(tr.center, float)
                s = float(v[0] * rel[1] - v[1] * rel[0])
                if side is not None and s * side < 0 and float(v @ rel) > 0:
                    crossed = True
                    break
                side = s if s != 0 else side
        pair_first = tl.pairs[first][j] if first is not None else None
        out.append({
            "class": cls, "start_s": _num(t[start]), "end_s": _num(t[end]),
            "give_way": colreg.give_way_party(cls),
            "dcpa_predicted_m": _num(g0.dcpa), "tcpa_at_start_s": _num(g0.tcpa),
            "dcpa_m": _num(np.min(per_vessel[start:end + 1, j])),
            "first_action_s": _num(t[first]) if first is not None else None,
            "first_action_tcpa_s": _num(pair_first.tcpa) if pair_first is not None else None,
            "course_change_deg": _num(best_course), "speed_change_pct": _num(100 * best_speed),
            "crossed_ahead": crossed,
        })
    return out


def _land(harbor):
    """The static harbor as land: everything outside the boundary, and the obstacles."""
    water = ShapelyPolygon(harbor.boundary)
    x0, y0, x1, y1 = water.bounds
    big = shapely.box(x0 - _RAY, y0 - _RAY, x1 + _RAY, y1 + _RAY)
    parts = [big.difference(water)] + [ShapelyPolygon(p) for p in harbor.obstacles]
    return shapely.unary_union(parts)


def starboard_share(run, vel: np.ndarray) -> tuple[float | None, float]:
    """(share, seconds): of the transit rows (mode ``transit``, at least 0.3 m/s) where the
    water across our course is narrower than ``CHANNEL_WIDTH`` (a channel), the share with the
    boat's centre in the starboard half, and the channel time (None: no channel transit)."""
    eta = np.asarray(run.eta, float).reshape(-1, 3)
    modes = list(getattr(run, "modes", []))
    cache: dict[int, object] = {}
    inside = starboard = 0
    for k in range(1, len(eta)):
        if k - 1 < len(modes) and modes[k - 1] != "transit":
            continue
        sp = float(np.hypot(*vel[k]))
        if sp < _TRANSIT_SPEED:
            continue
        harbor = run.harbor_at(k)
        if id(harbor) not in cache:
            cache[id(harbor)] = _land(harbor)
        land = cache[id(harbor)]
        p = eta[k, :2]
        course = math.atan2(vel[k][1], vel[k][0])
        stbd = np.array([math.sin(course), -math.cos(course)])
        d = []
        for side in (stbd, -stbd):
            hit = LineString([p, p + _RAY * side]).intersection(land)
            d.append(math.inf if hit.is_empty else Point(p).distance(hit))
        if d[0] + d[1] > CHANNEL_WIDTH:
            continue
        inside += 1
        starboard += d[0] < d[1]
    return (starboard / inside if inside else None), inside * run.dt


def traffic_metrics(run, per_vessel: np.ndarray) -> dict:
    """The traffic keys of ``metrics.json`` (module docstring; ``per_vessel`` from
    ``metrics.clearance_series``)."""
    sc = run.scenario
    margin = sc.harbor.traffic_margin
    t = np.asarray(run.t, float)
    eta = np.asarray(run.eta, float).reshape(-1, 3)
    vel = colreg.own_velocities(t, eta)
    rows = [run.traffic_at(k) for k in range(len(t))]
    tl = colreg.timeline(sc, t, eta, rows)
    vessels, broken = [], []
    moving_min = math.inf
    for j, tr0 in enumerate(sc.traffic):
        name = tr0.name or f"vessel {j}"
        d = per_vessel[:, j] if len(per_vessel) else np.zeros(0)
        moving = np.array([np.hypot(*rows[k][j].velocity) >= colreg.MOVING_SPEED for k in range(len(t))],
                          bool)
        entry: dict = {"name": name, "behaviour": tr0.behaviour,
                       "closest_m": _num(np.min(d)) if len(d) else None,
                       "closest_t_s": _num(t[int(np.argmin(d))]) if len(d) else None,
                       "closest_moving_m": _num(np.min(d[moving])) if np.any(moving) else None,
                       "margin_held": True, "margin_broken_at_s": None, "broken_by": None,
                       "give_way": None}
        if np.any(moving):
            moving_min = min(moving_min, float(np.min(d[moving])))
            below = np.flatnonzero(moving & (d < margin))
            if len(below):
                k = int(below[0])
                cls = next((tl.classes[i][j] for i in range(k, -1, -1) if tl.classes[i][j] != "safe"),
                           "safe")
                who = _blame(run, k, j, vel)
                entry.update(margin_held=False, margin_broken_at_s=_num(t[k]),
                             broken_by=_party(who, name),
                             give_way=_party(colreg.give_way_party(cls), name), encounter_then=cls)
                broken.append(f"{name} at {t[k]:.1f} s ({_num(np.min(d[moving])):.2f} m; "
                              f"closed by {_party(who, name)}, give-way: {_party(colreg.give_way_party(cls), name)})")
        entry["encounters"] = _encounters(run, j, tl, vel, per_vessel)
        vessels.append(entry)
    share, channel_s = starboard_share(run, vel)
    return {
        "traffic_margin_m": _num(margin),
        "min_traffic_clearance_m": _num(moving_min) if math.isfinite(moving_min) else None,
        "traffic_margin_held": not broken,
        "traffic_margin_broken": broken,
        "traffic": vessels,
        "channel_transit_s": _num(channel_s),
        "starboard_share": _num(share),
    }
