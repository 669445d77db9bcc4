"""Padded map -> extremitypathfinder -> path, and the arc-length bookkeeping along it.

The hull is covered by three circles of radius R (docs/formulation.md, "Safety geometry"); obstacles
are padded outward and the boundary inward by ``R + safety_margin``, so the path is a path for a
point. Padded obstacles often overlap each other or the padded boundary, and extremitypathfinder
2.7.2 does not accept overlapping polygons, so the free water is built with shapely (padded
boundary minus the union of padded obstacles) and each connected piece of it is handed to the
library as one boundary (counter-clockwise) with holes (clockwise).

The berth always lies partly inside the padding (a boat lies about 1 m from a pier, the padding
is about 3.35 m). Start and goal are therefore snapped into the free water, the library plans
between the snapped points, and the true start and goal are put back at the ends: the MPC's
terminal cost does the last metres.

Obstacle indices in messages are 0-based positions in ``Harbor.obstacles``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import shapely
import shapely.ops
import shapely.validation
from extremitypathfinder import PolygonEnvironment
from shapely.geometry import LineString, MultiPolygon, Point, Polygon
from shapely.geometry.polygon import orient

from .. import geometry
from ..scenario import Harbor, Vessel

__all__ = ["PlanningError", "PaddedMap", "check_start", "padded_map", "plan_path", "PathTracker", "snap_point"]

# m: padded obstacles are grown and the padded boundary shrunk by this much more before the free
# water is built, so that shapes which merely touch (a corner on an edge) overlap instead and are
# merged. A zero-width gap is no gap for a boat, and the library sees through one.
_MERGE_EPS = 1e-3
# m^2: free-water pieces and holes smaller than this are slivers from numerical noise.
_MIN_AREA = 1e-2
# m: vertices closer than this to the line of their neighbours are dropped (library input).
_SIMPLIFY = 1e-6
# m: every vertex of the free water is moved by up to this much, at random (fixed seed). A union
# of convex pads has exactly collinear vertices (an edge cut by a neighbouring pad leaves its
# pieces on one line), and extremitypathfinder 2.7.2 then sees along that line straight through
# the overlap of two pads. Breaking the exact collinearity removes those false sight lines.
_JITTER = 1e-6
# rad: the library works in a frame rotated by this angle. Its angle representation (a quadrant
# plus a sine or cosine) loses precision for directions within about 1e-8 rad of an axis, and
# harbors are usually drawn with axis-aligned piers: sight lines along a pier's padded face
# then pass through the overlap of two pads. Any angle far from multiples of 45 degrees will do.
_LIB_ROTATION = 0.3183
_R_LIB = np.array(
    [[math.cos(_LIB_ROTATION), -math.sin(_LIB_ROTATION)],
     [math.sin(_LIB_ROTATION), math.cos(_LIB_ROTATION)]]
)
# m: a snapped start or goal is put this far inside the free water, so the library's own
# point-in-polygon test counts it as inside.
_SNAP_INSET = 0.1
# m: a start or goal closer than this to the edge of the free water is snapped too.
_EDGE_TOL = 1e-3
# m: a goal snaps into the start's piece of free water unless another piece is nearer by more.
_SAME_PIECE_SLACK = 0.5
# m: tolerance when checking the library's path against the free water.
_CHECK_TOL = 1e-6


class PlanningError(ValueError):
    """No usable path. The message is one line naming start, goal and the reason.

    Attributes
    ----------
    about : "start", "berth" or None
        Which end of the path is the problem (None: neither, or not known).
    detail : str
        For ``about``: what is wrong with it, to follow "the start" or "the berth" (for
        example "is 9.2 m from free water (...), more than the 6.7 m allowed").
    obstacles : tuple of int
        The obstacles the message names (indices into ``PaddedMap.source_obstacles``).
    """

    def __init__(self, message: str = "", *, about: str | None = None, detail: str = "",
                 obstacles: tuple[int, ...] = ()):
        super().__init__(message)
        self.about, self.detail, self.obstacles = about, detail, tuple(obstacles)


def _xy(p) -> str:
    return f"({float(p[0]):.1f}, {float(p[1]):.1f})"


@dataclass(frozen=True, eq=False)
class PaddedMap:
    """The harbor as seen by a point: padded shapes and the free water between them.

    Attributes
    ----------
    padding : float
        m, ``hull_radius(L, B) + safety_margin`` unless given.
    boundary : np.ndarray, shape (m, 2)
        The boundary's convex hull shrunk inward by ``padding`` (``pad_convex(-padding)``),
        counter-clockwise; the boundary itself when it is convex.
    obstacles : tuple of np.ndarray
        One per scenario obstacle, then one per notch of a non-convex boundary, grown by
        ``padding``: ``pad_convex`` (same vertex count) for a strictly convex one, else a mitred
        offset. Counter-clockwise; they may overlap.
    free : shapely.Polygon or shapely.MultiPolygon
        Free water for planning: padded boundary minus the union of padded obstacles (both grown
        by 1 mm more so touching shapes merge), slivers removed, vertices moved by up to 1e-6 m
        (see ``_JITTER``). A MultiPolygon when the padded
        obstacles cut the harbor into pieces; `plan_path` plans in the piece containing the
        (snapped) start.
    source_obstacles : tuple of np.ndarray
        The unpadded obstacles and notches, counter-clockwise (for messages and the
        final-approach check).
    obstacle_names : tuple of (str or None)
        Optional names, same length as ``obstacles`` or empty (notches are always named).

    The map is immutable; prepared library environments are cached on it, so re-planning with
    the same map does not rebuild the visibility graph.
    """

    padding: float
    boundary: np.ndarray
    obstacles: tuple[np.ndarray, ...]
    free: Polygon | MultiPolygon
    source_obstacles: tuple[np.ndarray, ...] = ()
    obstacle_names: tuple[str | None, ...] = ()
    _cache: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @property
    def components(self) -> tuple[Polygon, ...]:
        """The connected pieces of free water, largest first."""
        cached = self._cache.get("components")
        if cached is None:
            geoms = list(getattr(self.free, "geoms", [self.free]))
            geoms = [g for g in geoms if not g.is_empty]
            cached = tuple(sorted(geoms, key=lambda g: -g.area))
            self._cache["components"] = cached
        return cached

    def _obstacle_label(self, indices) -> str:
        indices = sorted(set(int(i) for i in indices))
        parts = []
        for i in indices:
            name = self.obstacle_names[i] if i < len(self.obstacle_names) else None
            parts.append(f"{i} ({name})" if name else f"{i}")
        if not parts:
            return ""
        word = "obstacle" if len(parts) == 1 else "obstacles"
        body = parts[0] if len(parts) == 1 else ", ".join(parts[:-1]) + " and " + parts[-1]
        return f"{word} {body}"

    def _environment(self, k: int) -> PolygonEnvironment:
        """The prepared library environment of component k (built once)."""
        env = self._cache.get(k)
        if env is None:
            comp = orient(self.components[k], sign=1.0)  # exterior CCW, interiors CW
            boundary = np.asarray(comp.exterior.coords, dtype=float)[:-1] @ _R_LIB.T
            holes = [np.asarray(r.coords, dtype=float)[:-1] @ _R_LIB.T for r in comp.interiors]
            env = PolygonEnvironment()
            # The free water is validated here with shapely, not by the library: extremitypathfinder
            # 2.7.2's self-intersection test does not treat the last and the first edge of a ring
            # as neighbours, and rounding at their shared vertex can report a valid ring as
            # self-intersecting.
            if not comp.is_valid:
                raise PlanningError("cannot prepare the free water for the path planner: "
                                    f"{shapely.validation.explain_validity(comp)}")
            try:
                env.store(boundary, holes, validate=False)
            except (ValueError, TypeError, np.linalg.LinAlgError) as exc:
                raise PlanningError(
                    f"cannot prepare the free water for the path planner: {exc}"
                ) from exc
            self._cache[k] = env
        return env


def padded_map(harbor: Harbor, vessel: Vessel, padding: float | None = None) -> PaddedMap:
    """Pad the harbor for planning.

    Parameters
    ----------
    harbor : autoberth.scenario.Harbor
        Boundary and obstacles may be any simple polygons. A non-convex boundary is planned as
        its convex hull with the notches (``geometry.boundary_notches``) as extra obstacles,
        named ``"boundary notch k"``, after the harbor's own.
    vessel : autoberth.scenario.Vessel
    padding : float, optional
        m. Default ``hull_radius(vessel.length, vessel.beam) + harbor.safety_margin``.

    Raises
    ------
    PlanningError
        The boundary is too small to shrink by the padding.
    TypeError
        ``harbor`` or ``vessel`` is not one (both validate themselves when built).
    """
    if not isinstance(harbor, Harbor) or not isinstance(vessel, Vessel):
        raise TypeError(f"padded_map needs a Harbor and a Vessel, got {type(harbor).__name__} and "
                        f"{type(vessel).__name__}")
    if padding is None:
        padding = geometry.hull_radius(vessel.length, vessel.beam) + harbor.safety_margin
    if not _is_number(padding):
        raise PlanningError(f"padding must be a finite number >= 0, got {padding!r}")
    padding = float(padding)
    if not (math.isfinite(padding) and 0 <= padding <= geometry.MAX_COORD):
        raise PlanningError(f"padding must be a finite number from 0 to {geometry.MAX_COORD:g} m, "
                            f"got {padding!r}")

    pieces = geometry.convex_pieces(harbor)  # the boundary's hull and notches
    try:
        boundary = geometry.pad_convex(pieces.hull, -padding)
    except ValueError as exc:
        raise PlanningError(f"the harbor boundary is too small for the padding: {exc}") from exc

    names = tuple(harbor.obstacle_names)
    sources, padded = [], []
    for obstacle in harbor.obstacles:
        sources.append(geometry.orient_ccw(obstacle))
        padded.append(_pad(sources[-1], padding))
    if pieces.notches:  # a non-convex boundary: the water it leaves out of its hull
        names = (names or (None,) * len(sources)) + tuple(
            f"boundary notch {k}" for k in range(len(pieces.notches)))
        for notch in pieces.notches:
            sources.append(np.array(notch))
            padded.append(_pad(sources[-1], padding, within=pieces.hull))

    free = _free_water(boundary, padded)
    return PaddedMap(
        padding=padding,
        boundary=boundary,
        obstacles=tuple(padded),
        free=free,
        source_obstacles=tuple(sources),
        obstacle_names=names,
    )


def _pad(polygon: np.ndarray, padding: float, within: np.ndarray | None = None) -> np.ndarray:
    """A polygon grown by ``padding``: ``pad_convex`` when strictly convex, else shapely's
    mitred offset (mitre limit 10, as for the free water), counter-clockwise. ``within``: a
    convex polygon to clip the result to (a notch's padding beyond the boundary's hull is
    land either way)."""
    if within is None and geometry.is_convex(polygon):
        return geometry.pad_bevelled(polygon, padding)  # pad_convex unless a corner is sharp
    grown = Polygon(polygon).buffer(padding, join_style="mitre", mitre_limit=10.0)
    if padding > 0 and _reach(polygon, grown) > geometry.MITRE_LIMIT * padding * (1 + 1e-9):
        # a sharp corner's mitre (issue 23): cut by the bevelled padding of the convex pieces,
        # which holds every point within ``padding`` and nothing beyond 1.5 x (GEOS's own mitre
        # limit clips at the limit's distance, whose ends reach farther)
        pieces = [Polygon(geometry.pad_bevelled(p, padding))
                  for p in geometry.convex_decomposition(polygon)]
        cut = grown.intersection(shapely.union_all(pieces))
        grown = cut if cut.geom_type == "Polygon" else grown
    if within is not None:
        clipped = grown.intersection(Polygon(within))  # connected: the notch lies in its hull
        grown = clipped if clipped.geom_type == "Polygon" else grown
    return geometry.orient_ccw(np.asarray(grown.exterior.coords, dtype=float)[:-1])


def _reach(polygon: np.ndarray, grown: Polygon) -> float:
    """m: how far the grown polygon's farthest vertex lies from the polygon."""
    source = Polygon(polygon)
    return max(source.distance(Point(*q)) for q in np.asarray(grown.exterior.coords)[:-1])


def _is_number(x) -> bool:
    return (not isinstance(x, (bool, np.bool_)) and isinstance(x, (int, float, np.integer, np.floating))
            and math.isfinite(float(x)))


def _clean_polygon(poly: Polygon) -> Polygon | None:
    """Drop tiny holes and near-collinear vertices; None for a sliver."""
    if poly.area < _MIN_AREA:
        return None
    holes = [r for r in poly.interiors if Polygon(r).area >= _MIN_AREA]
    poly = Polygon(poly.exterior, holes)
    poly = poly.simplify(_SIMPLIFY, preserve_topology=True)
    if not poly.is_valid:
        poly = poly.buffer(0)
    if poly.geom_type != "Polygon" or poly.area < _MIN_AREA:
        return None
    return orient(poly, sign=1.0)


def _jitter(poly: Polygon, rng: np.random.Generator) -> Polygon:
    """Move each vertex by up to ``_JITTER`` (see there); unchanged if that breaks validity."""

    def shake(ring) -> np.ndarray:
        v = np.asarray(ring.coords, dtype=float)[:-1]
        return v + rng.uniform(-_JITTER, _JITTER, size=v.shape)

    shaken = Polygon(shake(poly.exterior), [shake(r) for r in poly.interiors])
    if not shaken.is_valid or _rings_touch(shaken):
        return poly
    return orient(shaken, sign=1.0)


def _rings_touch(poly: Polygon) -> bool:
    """Whether two rings of a polygon share a point (a pinch the library would see through)."""
    rings = [poly.exterior, *poly.interiors]
    for i in range(len(rings)):
        for j in range(i + 1, len(rings)):
            if rings[i].intersects(rings[j]):
                return True
    return False


def _free_water(boundary: np.ndarray, padded: list[np.ndarray]) -> Polygon | MultiPolygon:
    inner = Polygon(boundary)
    blocked = shapely.union_all([Polygon(p) for p in padded]) if padded else Polygon()
    eps = _MERGE_EPS
    for _ in range(4):
        region = inner.buffer(-eps, join_style="mitre", mitre_limit=10.0)
        if not blocked.is_empty:
            region = region.difference(blocked.buffer(eps, join_style="mitre", mitre_limit=10.0))
        region = region.buffer(0)
        pieces = []
        for geom in getattr(region, "geoms", [region]):
            if geom.geom_type != "Polygon":
                continue
            cleaned = _clean_polygon(geom)
            if cleaned is not None:
                pieces.append(cleaned)
        if not any(_rings_touch(p) for p in pieces):
            break
        eps *= 10.0  # exact touches survived: merge harder (still millimetres to centimetres)
    pieces = [_jitter(p, np.random.default_rng(k)) for k, p in enumerate(pieces)]
    pieces.sort(key=lambda g: -g.area)
    if not pieces:
        return Polygon()
    if len(pieces) == 1:
        return pieces[0]
    return MultiPolygon(pieces)


def snap_point(pmap: PaddedMap, p) -> np.ndarray:
    """Where :func:`plan_path` snaps a start at ``p`` into the free water (the nearest piece)."""
    p = np.asarray(p, float)[:2]
    comps = pmap.components
    piece = int(np.argmin([c.distance(Point(p)) for c in comps]))
    return _snap_into(comps[piece], p)


def _snap_into(comp: Polygon, p: np.ndarray) -> np.ndarray:
    """p if it is well inside comp, else the nearest point a little inside comp."""
    pt = Point(p)
    if comp.contains(pt) and comp.boundary.distance(pt) >= _EDGE_TOL:
        return p.copy()
    inner = comp.buffer(-_SNAP_INSET)
    if inner.is_empty:
        inner = comp.buffer(-_SNAP_INSET * 0.1)
    if inner.is_empty:
        q = comp.representative_point()
    else:
        q = shapely.ops.nearest_points(inner, pt)[0]
    return np.array([q.x, q.y], dtype=float)


def _crosses_obstacle(pmap: PaddedMap, a: np.ndarray, b: np.ndarray) -> list[int]:
    """Indices of real (unpadded) obstacles whose interior the segment ab enters."""
    if np.allclose(a, b):
        return []
    seg = LineString([a, b])
    return [
        i
        for i, o in enumerate(pmap.source_obstacles)
        if shapely.relate_pattern(seg, Polygon(o), "T********")
    ]


def _padded_containing(pmap: PaddedMap, p: np.ndarray) -> list[int]:
    pt = Point(p)
    return [i for i, o in enumerate(pmap.obstacles) if Polygon(o).covers(pt)]


def _touching(pmap: PaddedMap, comp: Polygon) -> tuple[list[int], bool]:
    """Padded obstacles bounding a piece of free water, and whether the boundary does too."""
    tol = 20 * _MERGE_EPS
    idx = [i for i, o in enumerate(pmap.obstacles) if Polygon(o).distance(comp) < tol]
    on_boundary = LineString(np.vstack([pmap.boundary, pmap.boundary[:1]])).distance(comp) < tol
    return idx, on_boundary


def plan_path(
    pmap: PaddedMap, start_xy, goal_xy, max_snap: float | None = None, via=None
) -> np.ndarray:
    """Shortest path for a point from start to goal through the free water of ``pmap``.

    Parameters
    ----------
    pmap : PaddedMap
    start_xy, goal_xy : array_like, shape (2,)
        m. Either may lie inside the padding; it is then snapped to the nearest free water.
    max_snap : float, optional
        m, the farthest a start or goal may be snapped. Default ``2 * pmap.padding``.
    via : array_like, shape (2,), optional
        m: the point of the free water the path leaves a start in the padding by, instead of
        the start snapped to the nearest free water (a boat leaving a slip along its own axis:
        the caller has checked the hull along the way). The straight line to it may enter no
        obstacle; ``max_snap`` does not bound it.

    Returns
    -------
    np.ndarray, shape (K, 2), K >= 2
        First row exactly ``start_xy``, last row exactly ``goal_xy``; no zero-length segments
        (if start equals goal the two rows are equal). The inner vertices lie in ``pmap.free``;
        only the first and last segments (start to its snapped point, snapped goal to the goal)
        may enter the padding.

    Raises
    ------
    PlanningError
        Start or goal too far from free water, goal cut off from the start, or no path.
    """
    start, goal, max_snap, head, k, s_snap = _start_in(pmap, start_xy, goal_xy, max_snap, via)
    comps = pmap.components
    # The goal normally snaps into the same piece. If another piece is clearly nearer, the berth
    # lies in water that the padded obstacles close off from the start.
    g_pt = Point(goal)
    dists = [c.distance(g_pt) for c in comps]
    j = int(np.argmin(dists))
    if j != k and dists[k] > dists[j] + _SAME_PIECE_SLACK and dists[j] <= max_snap:
        idx, on_boundary = _touching(pmap, comps[j])
        what = pmap._obstacle_label(idx)
        if on_boundary:
            what = f"{what} and the boundary" if what else "the boundary"
        detail = f"is enclosed by {what} (their padded shapes close it off from the start)"
        raise PlanningError(f"{head}: the berth {detail}", about="berth", detail=detail,
                            obstacles=tuple(idx))
    _, g_snap = _snap_end(pmap, goal, "berth", max_snap, head, piece=k)

    env = pmap._environment(k)
    if np.array_equal(s_snap, g_snap):
        inner = [s_snap]
    else:
        try:
            found, _ = env.find_shortest_path(
                tuple(_R_LIB @ s_snap), tuple(_R_LIB @ g_snap), free_space_after=True, verify=False
            )
        except (ValueError, TypeError, np.linalg.LinAlgError) as exc:
            raise PlanningError(f"{head}: the path planner failed ({exc})") from exc
        if not found:
            raise PlanningError(f"{head}: the path planner found no route through the free water")
        inner = [np.asarray(p, dtype=float) @ _R_LIB for p in found]  # back to the map frame
        inner[0], inner[-1] = s_snap, g_snap
        _check_inside(comps[k], inner, head)

    points = [start, *inner, goal]
    path = [points[0]]
    for p in points[1:]:
        if np.linalg.norm(p - path[-1]) > 1e-9:
            path.append(p)
    if len(path) == 1:
        path.append(goal)
    path[0], path[-1] = start, goal  # exact ends, whatever the de-duplication kept
    return np.array(path, dtype=float)


def check_start(pmap: PaddedMap, start_xy, goal_xy, max_snap: float | None = None, via=None) -> None:
    """Raise the PlanningError that :func:`plan_path` raises for this start, if any, whatever
    the goal: the start lies in an obstacle, too far from free water (``max_snap``, default
    ``2 * pmap.padding``), or across an obstacle from it (``about == "start"``), or the map
    has no free water. ``goal_xy`` only goes into the message; ``via`` as for plan_path."""
    _start_in(pmap, start_xy, goal_xy, max_snap, via)


def _start_in(pmap: PaddedMap, start_xy, goal_xy, max_snap: float | None, via=None):
    """plan_path's checks of its arguments and the start's snap: (start, goal, max_snap, the
    messages' head, the start's piece of free water, the snapped start)."""
    if not isinstance(pmap, PaddedMap):
        raise TypeError(f"plan_path needs a PaddedMap (from padded_map), got {type(pmap).__name__}")
    ends = []
    for what, p in (("start", start_xy), ("goal", goal_xy)):
        try:
            p = np.asarray(p, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise PlanningError(f"{what} must be two finite numbers (x, y), got {p!r}") from None
        if p.shape != (2,) or not np.all(np.isfinite(p)):
            raise PlanningError(f"{what} must be two finite numbers (x, y), got {p.tolist()}")
        if np.any(np.abs(p) > geometry.MAX_COORD):
            raise PlanningError(f"{what} must lie within {geometry.MAX_COORD:g} m of the origin, "
                                f"got {p.tolist()}")
        ends.append(p)
    start, goal = ends
    if max_snap is None:
        max_snap = 2.0 * pmap.padding
    if not (_is_number(max_snap) and max_snap >= 0):
        raise ValueError(f"max_snap must be a finite number >= 0, got {max_snap!r}")
    max_snap = float(max_snap)
    head = f"no path from start {_xy(start)} to the berth {_xy(goal)}"
    if not pmap.components:
        raise PlanningError(f"{head}: the padded map has no free water at all")
    if via is not None:
        return (start, goal, max_snap, head, *_via(pmap, start, via, head))
    # The start's piece of free water: the one containing it, else the nearest.
    k, s_snap = _snap_end(pmap, start, "start", max_snap, head)
    return start, goal, max_snap, head, k, s_snap


def _via(pmap: PaddedMap, start: np.ndarray, via, head: str) -> tuple[int, np.ndarray]:
    """The piece of free water holding ``via`` and the point itself: plan_path's way out of a
    start in the padding by a given point."""
    q = np.asarray(via, dtype=float).reshape(-1)
    if q.shape != (2,) or not np.all(np.isfinite(q)):
        raise ValueError(f"via must be two finite numbers (x, y), got {via!r}")
    inside = [i for i, o in enumerate(pmap.source_obstacles) if Polygon(o).contains(Point(start))]
    if inside:
        detail = f"lies inside {pmap._obstacle_label(inside)}"
        raise PlanningError(f"{head}: the start {detail}", about="start", detail=detail, obstacles=tuple(inside))
    pieces = [i for i, c in enumerate(pmap.components) if c.covers(Point(q))]
    if not pieces:
        raise PlanningError(f"{head}: the way out of the start at {_xy(q)} is not in free water",
                            about="start", detail=f"has its way out at {_xy(q)} outside the free water")
    blocking = _crosses_obstacle(pmap, start, q)
    if blocking:
        label = pmap._obstacle_label(blocking)
        raise PlanningError(f"{head}: the way out of the start crosses {label}", about="start",
                            detail=f"has its way out across {label}", obstacles=tuple(blocking))
    return pieces[0], q


def _check_inside(comp: Polygon, points: list[np.ndarray], head: str) -> None:
    """Guard against library faults: the planned polygonal line must stay in the free water."""
    if len(points) < 2:
        return
    grown = comp.buffer(_CHECK_TOL, join_style="mitre")
    shapely.prepare(grown)
    line = LineString(points)
    if not grown.covers(line):
        raise PlanningError(
            f"{head}: the path planner returned a path that leaves the free water "
            "(an extremitypathfinder fault; please report the scenario)"
        )


def _snap_end(
    pmap: PaddedMap, p: np.ndarray, what: str, max_snap: float, head: str, piece: int | None = None
) -> tuple[int, np.ndarray]:
    """Snap a start or goal into free water (piece ``piece``, else the nearest piece).

    Returns the piece index and the snapped point; raises PlanningError if the point lies in an
    obstacle, is more than ``max_snap`` from its snapped point, or the straight line to it
    crosses an obstacle.
    """
    comps = pmap.components
    pt = Point(p)
    if piece is None:
        piece = int(np.argmin([c.distance(pt) for c in comps]))
    the = "the start" if what == "start" else "the berth"
    about = "start" if what == "start" else "berth"
    inside = [i for i, o in enumerate(pmap.source_obstacles) if Polygon(o).contains(pt)]
    if inside:
        detail = f"lies inside {pmap._obstacle_label(inside)}"
        raise PlanningError(f"{head}: {the} {detail}", about=about, detail=detail, obstacles=tuple(inside))
    snapped = _snap_into(comps[piece], p)
    gap = float(np.linalg.norm(snapped - p))
    if gap > max_snap:
        around = _padded_containing(pmap, p)
        padded = pmap._obstacle_label(around)
        limit = f"more than the {max_snap:.1f} m allowed"
        if what == "start":
            where = f" (in the padding of {padded})" if padded else ""
            detail = f"is {gap:.1f} m from free water{where}, {limit}"
        elif padded:
            detail = (f"is enclosed by {padded}: the nearest free water reachable from the "
                      f"start is {gap:.1f} m away, {limit}")
        else:
            detail = f"is {gap:.1f} m from free water reachable from the start, {limit}"
        raise PlanningError(f"{head}: {the} {detail}", about=about, detail=detail, obstacles=tuple(around))
    blocking = _crosses_obstacle(pmap, snapped, p)
    if blocking:
        label = pmap._obstacle_label(blocking)
        raise PlanningError(f"{head}: the nearest free water to {the} lies across {label}", about=about,
                            detail=f"has its nearest free water across {label}", obstacles=tuple(blocking))
    return piece, snapped


class PathTracker:
    """Arc-length bookkeeping along a polygonal path.

    Parameters
    ----------
    path : array_like, shape (K, 2), K >= 1
        Consecutive duplicate points are dropped.

    Attributes
    ----------
    length : float
        m, total arc length.
    """

    def __init__(self, path: np.ndarray):
        try:
            p = np.asarray(path, dtype=float)
        except (TypeError, ValueError):
            raise ValueError("path must be a (K, 2) array of numbers") from None
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1:
            raise ValueError(f"path must have shape (K, 2) with K >= 1, got {p.shape}")
        if not np.all(np.isfinite(p)):
            i = int(np.argmax(~np.all(np.isfinite(p), axis=1)))
            raise ValueError(f"path must contain finite coordinates, got point {i} = {p[i].tolist()}")
        if np.any(np.abs(p) > geometry.MAX_COORD):
            i = int(np.argmax(np.any(np.abs(p) > geometry.MAX_COORD, axis=1)))
            raise ValueError(f"path point {i} = {p[i].tolist()} is more than "
                             f"{geometry.MAX_COORD:g} m from the origin")
        keep = np.ones(len(p), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(p, axis=0), axis=1) > 1e-9
        p = p[keep]
        self.path = p
        self._d = np.diff(p, axis=0)  # (K-1, 2)
        self._len = np.linalg.norm(self._d, axis=1)
        self._s = np.concatenate([[0.0], np.cumsum(self._len)])  # (K,)
        self.length = float(self._s[-1])

    def _clip(self, s) -> np.ndarray:
        return np.clip(_arc(s), 0.0, self.length)

    def project(
        self, position, s_hint: float | None = None, search: float = 30.0, back: float = 2.0
    ) -> float:
        """Arc length of the nearest point of the path to ``position``.

        With ``s_hint`` only ``[s_hint - back, s_hint + search]`` is searched, so progress does
        not jump to a later or an earlier pass of a path that doubles back. Ties go to the
        smaller arc length.
        """
        q = _position(position)
        if s_hint is not None:
            s_hint = float(_arc(s_hint, "s_hint"))
        for what, value in (("search", search), ("back", back)):
            if not (_is_number(value) and value >= 0):
                raise ValueError(f"{what} must be a finite number >= 0, got {value!r}")
        if len(self._len) == 0:
            return 0.0
        if s_hint is None:
            lo, hi = 0.0, self.length
        else:
            hi = float(np.clip(s_hint + search, 0.0, self.length))
            lo = min(float(np.clip(s_hint - back, 0.0, self.length)), hi)
        s0 = self._s[:-1]
        t_lo = np.clip((lo - s0) / self._len, 0.0, 1.0)
        t_hi = np.clip((hi - s0) / self._len, 0.0, 1.0)
        usable = (s0 <= hi) & (self._s[1:] >= lo)
        rel = q - self.path[:-1]
        t = np.einsum("ij,ij->i", rel, self._d) / self._len**2
        t = np.clip(t, t_lo, t_hi)
        nearest = self.path[:-1] + t[:, None] * self._d
        dist2 = np.sum((nearest - q) ** 2, axis=1)
        dist2[~usable] = np.inf
        i = int(np.argmin(dist2))
        return float(np.clip(s0[i] + t[i] * self._len[i], lo, hi))

    def point_at(self, s) -> np.ndarray:
        """Point(s) at arc length s (clamped to the path): shape (2,) or (n, 2)."""
        s = self._clip(s)
        if len(self._len) == 0:
            out = np.broadcast_to(self.path[0], s.shape + (2,)).copy()
            return out
        return np.stack(
            [np.interp(s, self._s, self.path[:, 0]), np.interp(s, self._s, self.path[:, 1])],
            axis=-1,
        )

    def heading_at(self, s) -> float:
        """Direction (rad) of the segment at arc length s; at a vertex, the segment leaving it."""
        s = float(_arc(s))
        if len(self._len) == 0:
            return 0.0
        i = int(np.searchsorted(self._s, float(self._clip(s)), side="right")) - 1
        i = min(max(i, 0), len(self._len) - 1)
        return float(math.atan2(self._d[i, 1], self._d[i, 0]))

    def normal_at(self, s) -> np.ndarray:
        """The unit normal to the left of the segment at arc length s (see :meth:`heading_at`)."""
        h = self.heading_at(s)
        return np.array([-math.sin(h), math.cos(h)])

    def window(self, s, n_points: int, spacing: float, offset: float = 0.0) -> np.ndarray:
        """``n_points`` points at s, s + spacing, ...; past the end the last point repeats.
        ``offset`` m moves each point to the left of the path (its segment's normal)."""
        if (isinstance(n_points, (bool, np.bool_)) or not isinstance(n_points, (int, np.integer))
                or n_points < 1):
            raise ValueError(f"n_points must be an integer >= 1, got {n_points!r}")
        if not (_is_number(spacing) and spacing >= 0):
            raise ValueError(f"spacing must be a finite number >= 0, got {spacing!r}")
        if not _is_number(offset):
            raise ValueError(f"offset must be a finite number, got {offset!r}")
        s = float(_arc(s))
        ss = s + float(spacing) * np.arange(n_points)
        pts = self.point_at(ss)
        if offset:
            pts = pts + float(offset) * np.array([self.normal_at(x) for x in ss])
        return pts

    def remaining(self, s) -> float:
        """Arc length left from s to the end of the path."""
        return float(self.length - self._clip(s))


def _arc(s, what: str = "arc length s") -> np.ndarray:
    """s (a number or an array) as floats, all finite, else ValueError."""
    try:
        a = np.asarray(s, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be a number, got {s!r}") from None
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be finite, got {a.tolist()}")
    return a


def _position(position) -> np.ndarray:
    try:
        q = np.asarray(position, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ValueError(f"position must be numbers (x, y), got {position!r}") from None
    if q.size < 2 or not np.all(np.isfinite(q[:2])):
        raise ValueError(f"position must be two finite numbers (x, y), got {q.tolist()}")
    if np.any(np.abs(q[:2]) > geometry.MAX_COORD):
        raise ValueError(f"position must lie within {geometry.MAX_COORD:g} m of the origin, got "
                         f"{q[:2].tolist()}")
    return q[:2]
