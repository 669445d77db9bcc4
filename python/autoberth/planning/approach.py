"""The approach: the last part of a docking, from open water into the berth, in (x, y, psi).

The transit is the thesis's visibility-graph path for a point. The approach is planned against
the real hull rectangle, because that is where the point model breaks: the boat must arrive
lined up with the berth, enter it bow first, stern first or sideways, and turn only where there
is room to turn.

An :class:`Approach` is a *staging pose* (the berth heading, at some distance out along one of
the berth's axes) and a straight *leg* from it into the berth. The boat sails the path to the
staging point, turns there to the berth heading (on the spot, in the direction whose swept
footprint is clear), then follows the leg: ahead (``bow``), astern (``stern``) or crabbing
(``side``). A candidate is feasible when, on the real hull rectangle,

- the transit path reaches the staging point (when the point lies in the planner's padding, the
  path's last stretch into it, sailed at its heading, keeps the margin on the real hull);
- the hull sweeping the leg (the convex hull of the rectangles at its two ends) keeps the margin;
- the turn at the staging point, from the heading the path arrives with to the berth heading,
  sampled every 5 degrees, keeps the margin. Where there is no room to turn there (a berth at
  the far end of a canal or a dead-end fairway, facing out), the boat turns round earlier: at
  the point of the path nearest the staging point where the turn on the spot to the path's
  heading reversed keeps the margin. It sails the rest of the path astern, and at the staging
  point turns only from that heading to the berth heading, which must keep the margin too. The
  astern stretch is the transit's path, planned for the hull's circles as the transit is.

Every path, to a staging point or the direct one, gets a *lead-in* before each corner round
which the hull has no room to turn half a hull length on (the mouth of a canal or a fairway,
the face of a pier): a point back along the next leg, in free water, where the hull has room to
line up with it (:func:`lead_ins`). The MPC rounds a corner as it comes; without the lead-in the
hull is half in the passage before it has turned, and stops against the mouth's wall.

A start in the planner's padding leaves it by the planner's snap, or else by a straight way out
along its own axis that the hull clears (:func:`ways_out`). Where the planner's map closes the
berth off (a canal narrowed by moored boats to less than the hull's turning circle), the route
is planned in the widest padding that joins them, down to the hull lined up (:func:`widest_map`).

"Keeps the margin" means ``harbor.safety_margin`` plus a buffer from every obstacle and inside
the boundary: the MPC's ``HULL_BUFFER``, or more for a boat that tracks its plan less closely
(``MpcConfig.approach_buffer``: the dynamic boat drifts off it in wind and over a lossy bus),
falling back to ``HULL_BUFFER`` when no candidate keeps the larger one;
an obstacle the berth itself is closer to (its own pier, the boats beside a slip) is cleared by
what the berth pose leaves it, less 2 cm. Candidates are ranked by the time they take (path at
cruise speed, the leg at its slow speed, the turn at a gentle yaw rate); ``goal.approach``
restricts the kinds. When no candidate is feasible, an explicit ``bow`` or ``stern`` is an error
naming the berth and why each candidate failed; ``auto`` falls back to the direct path to the
berth (the last resort), so a cramped berth is still tried.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np
import shapely
from shapely.geometry import LineString, Point
from shapely.geometry import Polygon as ShapelyPolygon

from .. import geometry
from ..scenario import Harbor, Scenario
from . import planner

__all__ = ["Approach", "ApproachPlan", "KINDS", "berth_requirements", "lead_ins", "plan_approach", "route_maps",
           "turn_room", "ways_out"]

KINDS = ("bow", "stern", "side")
#: body-frame direction of travel on the leg, per kind (side: set by which side the boat is on)
_LEG_SPEED = {"bow": 0.5, "stern": 0.4, "side": 0.25}  # m/s, for ranking only
_TURN_RATE = 0.12  # rad/s, for ranking only
_TURN_STEP = math.radians(5.0)
_ASTERN_SPEED = 0.5  # m/s, for ranking only: the path sailed astern after turning round on it
_ROUND_STEP = 2.0  # m between the points of a path tried for turning round on it
#: m: the least distance from the turn round to the staging point (the supervisor's stage zone
#: and the distance past the turn point at which the boat is backing, whatever its heading): the
#: two turns stay apart
_ROUND_CLEAR = 6.0
_OWN_SLACK = 0.02  # m below the berth pose's own clearance that the leg may come
#: m the MPC's hull terms keep beyond the safety margin (they are soft); the approach is planned
#: with it too, so that the MPC never has to fight its way into a staging pose
HULL_BUFFER = 0.15
DIRECT = "direct"


@dataclass(frozen=True, eq=False)
class Approach:
    """One way into the berth."""

    kind: str  # "bow", "stern", "side" or "direct" (the fallback: the path straight to the berth)
    staging: np.ndarray  # (3,) x, y (m), psi (rad): lined up with the berth
    travel: np.ndarray  # (3,) body-frame unit direction of travel on the leg (u, v, 0)
    distance: float  # m, staging point to the berth
    turn: float  # rad, signed turn at the staging point (+ to port)

    @property
    def key(self) -> tuple[str, float]:
        return (self.kind, round(self.distance, 3))

    def describe(self) -> str:
        if self.kind == DIRECT:
            return "direct (no staging pose fits)"
        return (f"{self.kind} from {self.distance:.1f} m out, staging ({self.staging[0]:.1f}, "
                f"{self.staging[1]:.1f}), turn {math.degrees(self.turn):+.0f}°")


@dataclass(frozen=True, eq=False)
class ApproachPlan:
    """A transit path to the staging point plus the approach that follows it."""

    approach: Approach
    path: np.ndarray  # (M, 2): start ... staging point, berth
    s_stage: float  # m along ``path`` of the staging point
    cost: float  # s, the ranking estimate
    rejected: tuple[str, ...] = ()  # why other candidates were not taken (for messages)
    #: m along ``path`` where the boat turns round and from where it sails the path astern to
    #: the staging point (inf: it arrives ahead, no turn before the staging point)
    s_astern: float = math.inf
    astern_turn: float = 0.0  # rad, signed turn there (+ to port)
    #: m: the padding of the map the path was planned in when it is narrower than the planner's
    #: (:func:`widest_map`: a canal narrower than the hull's turning circle); None: the planner's
    padding: float | None = None


def berth_requirements(scenario: Scenario, harbor: Harbor, buffer: float = 0.0, pose=None
                       ) -> tuple[np.ndarray, float]:
    """The clearance the hull must keep: per obstacle, and to the boundary.

    ``safety_margin`` (plus ``buffer``) everywhere, except where the berth pose itself is
    closer: there, what the berth leaves, less 2 cm (the berth's own pier, the neighbours of a
    slip). With ``buffer = 0`` this is the rule runs are measured by; the approach is planned
    with ``HULL_BUFFER``. ``pose``: another pose whose own clearances count so (the start, for
    the way out of a berth); default the berth's.
    """
    v, m = scenario.vessel, harbor.safety_margin + buffer
    hull = geometry.hull_polygon(scenario.goal.pose if pose is None else pose, v.length, v.beam)
    own = geometry.obstacle_clearances(hull, harbor) if harbor.obstacles else np.zeros(0)
    req = np.minimum(m, np.maximum(own - _OWN_SLACK, 0.0))
    inside = geometry.boundary_clearance(hull, harbor.boundary)
    return req, float(min(m, max(inside - _OWN_SLACK, 0.0)))


class _Checker:
    """Real-hull clearance tests against one harbor."""

    def __init__(self, scenario: Scenario, harbor: Harbor, buffer: float = HULL_BUFFER, pose=None):
        self.v = scenario.vessel
        self.obstacles = [ShapelyPolygon(o) for o in harbor.obstacles]
        shapely.prepare(self.obstacles)
        self.req, self.req_boundary = berth_requirements(scenario, harbor, buffer, pose)
        self.inside = ShapelyPolygon(harbor.boundary).buffer(-self.req_boundary, join_style="mitre")
        shapely.prepare(self.inside)

    def clear(self, shape) -> str | None:
        """None if ``shape`` keeps the required clearances, else what it comes too close to."""
        if not self.inside.covers(shape):
            return "the boundary"
        for i, (obs, need) in enumerate(zip(self.obstacles, self.req)):
            if obs.distance(shape) < need - 1e-9:
                return f"obstacle {i}"
        return None

    def hull(self, pose):
        return geometry.hull_polygon(pose, self.v.length, self.v.beam)

    def leg(self, staging, goal):
        return shapely.convex_hull(shapely.union(self.hull(staging), self.hull(goal)))

    def turn(self, xy, psi_from: float, turn: float) -> str | None:
        n = max(int(math.ceil(abs(turn) / _TURN_STEP)), 1)
        for k in range(n + 1):
            why = self.clear(self.hull((xy[0], xy[1], psi_from + turn * k / n)))
            if why:
                return why
        return None


@lru_cache(maxsize=32)
def _checker(scenario: Scenario, harbor: Harbor, buffer: float = HULL_BUFFER, pose=None) -> _Checker:
    return _Checker(scenario, harbor, buffer, pose)


_EXIT_STEP = 0.25  # m between the points of the start's axis tried as its way out
_EXIT_REACH = 3.0  # hull lengths: the farthest along its axis a start looks for free water


def ways_out(scenario: Scenario, harbor: Harbor, pmap, start) -> tuple[np.ndarray | None, ...]:
    """The ways a start in the planner's padding may leave it by, in order: None (the
    planner's own snap to the nearest free water, within twice the padding), then the points
    of free water (``plan_path``'s ``via``) that the hull reaches in a straight line at the
    start heading: the nearest, when it lies farther than the planner snaps, and the first
    free water along the start's own axis, ahead and astern.

    A boat moored stern-to between long neighbours, or deep in a slip, is farther from the
    padded free water than any snap the planner allows, and the free water nearest to it may
    be a pocket at the end of the fairway that the padded neighbours close off: it leaves
    along its own axis. A way counts when the hull sweeping it at the start heading (ahead or
    astern: the same footprint) keeps the margin, with what the start pose itself leaves its
    neighbours (less 2 cm) as the berth's does for the way in."""
    start = np.asarray(start, float)
    if not pmap.components or pmap.free.covers(Point(start[:2])):
        return (None,)
    v = scenario.vessel
    near = planner.snap_point(pmap, start)
    points = [near] if float(np.hypot(*(near - start[:2]))) > 2.0 * pmap.padding else []
    h = np.array([math.cos(start[2]), math.sin(start[2])])
    inner = _inner_free(pmap)
    for sign in (1.0, -1.0):
        for d in np.arange(_EXIT_STEP, _EXIT_REACH * v.length, _EXIT_STEP):
            q = start[:2] + sign * d * h
            if inner.contains(Point(q)):
                points.append(q)
                break
    check = _checker(scenario, harbor, HULL_BUFFER, (float(start[0]), float(start[1]), float(start[2])))
    out: list[np.ndarray | None] = [None]
    for q in points:
        sweep = shapely.convex_hull(shapely.union(check.hull(start), check.hull((q[0], q[1], start[2]))))
        if check.clear(sweep) is None and not any(p is not None and np.allclose(p, q) for p in out):
            out.append(q)
    return tuple(out)


@lru_cache(maxsize=32)
def _inner_free(pmap):
    """The planner's free water less a few centimetres (a way out ends inside it), prepared."""
    inner = pmap.free.buffer(-0.05)
    shapely.prepare(inner)
    return inner


def _path_out(pmap, start: np.ndarray, to, exits) -> np.ndarray:
    """``plan_path`` from ``start`` to ``to`` by the first of ``exits`` (:func:`ways_out`) that
    leads there. Raises the refusal of the first way that got past the start (the berth, or
    the path, is then the problem), else the first way's."""
    errors: list[planner.PlanningError] = []
    for via in exits:
        try:
            return planner.plan_path(pmap, start[:2], to[:2], via=via)
        except planner.PlanningError as exc:
            errors.append(exc)
    past = [e for e in errors if e.about != "start"]
    raise (past or errors)[0]


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _candidates(scenario: Scenario, kinds: Sequence[str]):
    """(kind, staging pose, travel, distance), nearest first within each kind."""
    v, goal = scenario.vessel, np.asarray(scenario.goal.pose, float)
    psi = goal[2]
    h = np.array([math.cos(psi), math.sin(psi)])
    n = np.array([-math.sin(psi), math.cos(psi)])
    out = []
    for kind in kinds:
        if kind in ("bow", "stern"):
            sign = -1.0 if kind == "bow" else 1.0  # bow: staging behind the berth, drive ahead
            for d in np.arange(1.0, 5.01, 0.25):
                dist = d * v.length
                out.append((kind, np.array([*(goal[:2] + sign * dist * h), psi]),
                            np.array([-sign, 0.0, 0.0]), dist))
        else:
            for d in (1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 8.0, 11.0, 15.0):  # far ones: a deep slip
                dist = d * v.beam
                for side in (1.0, -1.0):  # staging to port (+n) or starboard of the berth
                    out.append(("side", np.array([*(goal[:2] + side * dist * n), psi]),
                                np.array([0.0, -side, 0.0]), dist))
    return out


PLAN_BUFFER = 0.3  # m of extra padding the transit path keeps when the harbor leaves room


@lru_cache(maxsize=32)
def route_maps(harbor: Harbor, vessel) -> tuple[planner.PaddedMap, ...]:
    """The padded maps a route is planned in, in order of preference: padded by ``PLAN_BUFFER``
    more than the MPC's circles need (a path that hugs a padded corner leaves the real hull
    exactly the margin there, and the MPC's soft terms give a little of it away), then exact."""
    exact = planner.padded_map(harbor, vessel)
    try:
        roomy = planner.padded_map(harbor, vessel, exact.padding + PLAN_BUFFER)
    except planner.PlanningError:
        return (exact,)
    return (roomy, exact)


_WIDEST_TOL = 0.025  # m: the resolution of widest_map's search


@lru_cache(maxsize=64)
def narrow_map(harbor: Harbor, vessel, padding: float) -> planner.PaddedMap:
    """The planner's map of ``harbor`` padded by ``padding`` m (for :func:`widest_map`)."""
    return planner.padded_map(harbor, vessel, padding)


def widest_map(scenario: Scenario, harbor: Harbor, exact: planner.PaddedMap, start: np.ndarray,
               goal: np.ndarray) -> planner.PaddedMap | None:
    """Where the planner's map closes the berth off from the start, the map padded by the most
    that still joins them, or None.

    The planner pads by the hull's circle, R + margin, so that the hull can turn anywhere on
    the path. A canal narrowed by boats moored in it can be narrower than that turning circle
    and still wide enough for the hull lined up with it: B/2 + margin + ``HULL_BUFFER`` each
    side. Between the two, the path is planned in the widest padding that joins start and berth
    (the bottleneck's clearance, found by bisection to ``_WIDEST_TOL``), so that it keeps all
    the room the harbor has; the MPC's real-hull terms hold the margin where the hull cannot
    turn."""
    v = scenario.vessel

    def joins(padding: float) -> planner.PaddedMap | None:
        try:
            m = narrow_map(harbor, v, round(padding, 3))
            _path_out(m, start, goal, ways_out(scenario, harbor, m, start))
        except planner.PlanningError:
            return None
        return m

    lo, hi = v.beam / 2 + harbor.safety_margin + HULL_BUFFER, exact.padding
    best = joins(lo) if lo < hi else None
    if best is None:
        return None
    while hi - lo > _WIDEST_TOL:
        mid = 0.5 * (lo + hi)
        found = joins(mid)
        if found is not None:
            lo, best = mid, found
        else:
            hi = mid
    return best


def plan_approach(scenario: Scenario, harbor: Harbor, pmap, start_eta,
                  exclude: Sequence[tuple[str, float]] = (), kinds: Sequence[str] | None = None,
                  buffer: float = HULL_BUFFER) -> ApproachPlan:
    """The cheapest feasible approach from ``start_eta``, and the path to its staging point.

    Parameters
    ----------
    pmap : a ``planner.PaddedMap``, or several to try in order (the first in which some
        approach is feasible is used; see :func:`route_maps`).
    exclude : approach keys (``Approach.key``) not to use again (they got stuck).
    kinds : the kinds to try; default from ``goal.approach`` ("auto": all of them).
    buffer : m beyond ``safety_margin`` the real hull keeps in the checks; when no candidate
        keeps it, they are tried again with ``HULL_BUFFER`` (when that is smaller).

    Raises
    ------
    planner.PlanningError
        Not even the direct path to the berth exists; the message names the berth.
    """
    pmaps = list(pmap) if isinstance(pmap, (list, tuple)) else [pmap]
    rejected: list[str] = []
    for b in [float(buffer)] + ([HULL_BUFFER] if buffer > HULL_BUFFER else []):
        rejected.clear()  # the messages of the last (the most lenient) attempt
        for m in pmaps:
            plan = _plan_in(scenario, harbor, m, start_eta, exclude, kinds, rejected, b)
            if plan is not None:
                return plan
    goal = np.asarray(scenario.goal.pose, float)
    start = np.asarray(start_eta, float)
    problem = _start_problem(scenario, harbor, pmaps, start, goal)
    if problem is not None:  # no route leaves the start, whatever the berth
        raise planner.PlanningError(
            f"the start {_pose(start)} {problem.detail}; {_nearest(scenario, harbor, pmaps[-1], start, 'the start')}",
            about="start", detail=problem.detail, obstacles=problem.obstacles)
    # The last resort: the direct path to the berth (the MPC's circles find their own way in).
    errors: list[planner.PlanningError] = []
    for m in reversed(pmaps):  # the exact map first: it leaves the most water
        try:
            path = _direct(scenario, harbor, m, start, goal)
        except planner.PlanningError as exc:
            errors.append(exc)
            continue
        _explicit_kind(scenario, exclude, rejected, goal)
        return ApproachPlan(_direct_approach(goal), path, _length(path), math.inf, tuple(rejected))
    # The berth is closed off in the planner's map: plan again in the widest water that joins it.
    narrow = widest_map(scenario, harbor, pmaps[-1], start, goal) if errors[0].about == "berth" else None
    if narrow is None:
        _explicit_kind(scenario, exclude, rejected, goal)
        raise _berth_error(scenario, harbor, pmaps[-1], start, errors[0]) from None  # the exact map's
    plan = _plan_in(scenario, harbor, narrow, start_eta, exclude, kinds, rejected, HULL_BUFFER)
    if plan is not None:
        return replace(plan, padding=narrow.padding)
    _explicit_kind(scenario, exclude, rejected, goal)
    path = _direct(scenario, harbor, narrow, start, goal)
    return ApproachPlan(_direct_approach(goal), path, _length(path), math.inf, tuple(rejected),
                        padding=narrow.padding)


def _direct_approach(goal: np.ndarray) -> Approach:
    return Approach(DIRECT, goal.copy(), np.array([1.0, 0.0, 0.0]), 0.0, 0.0)


def _direct(scenario: Scenario, harbor: Harbor, pmap, start: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """The direct path from the start into the berth in ``pmap``, with its lead-ins."""
    path = _path_out(pmap, start, goal, ways_out(scenario, harbor, pmap, start))
    return lead_ins(_checker(scenario, harbor), pmap, path)


def _explicit_kind(scenario: Scenario, exclude, rejected: list[str], goal: np.ndarray) -> None:
    """Raise when the file asks for one kind of approach (``bow``, ``stern``, ``side``) and no
    candidate of it is feasible: the direct fallback is for ``auto`` only."""
    if scenario.goal.approach != "auto" and not exclude:
        why = "; ".join(rejected[:3]) + ("; ..." if len(rejected) > 3 else "")
        raise planner.PlanningError(f"no {scenario.goal.approach} approach into the berth "
                                    f"{_pose(goal)}: {why or 'no candidate'}")


def _start_problem(scenario, harbor, pmaps, start: np.ndarray, goal: np.ndarray) -> planner.PlanningError | None:
    """The exact map's refusal of the start when every map refuses it (no route can leave it,
    whatever the staging pose), else None."""
    errors = []
    for m in pmaps:
        first = None
        for via in ways_out(scenario, harbor, m, start):
            try:
                planner.check_start(m, start[:2], goal[:2], via=via)
            except planner.PlanningError as exc:
                if exc.about != "start":
                    return None
                first = first or exc
            else:
                return None
        errors.append(first)
    return errors[-1]


def _nearest(scenario: Scenario, harbor: Harbor, pmap, pose, what: str) -> str:
    """'the nearest obstacle is 2 (boat-w1), 1.00 m from the hull' for the real hull at ``pose``
    (several within a centimetre are all named; the boundary when it is nearer)."""
    v = scenario.vessel
    hull = geometry.hull_polygon(pose, v.length, v.beam)
    d = geometry.obstacle_clearances(hull, harbor) if harbor.obstacles else np.zeros(0)
    wall = geometry.boundary_clearance(hull, harbor.boundary)
    where = f"from the hull at {what}"
    if not len(d) or wall < float(d.min()) - 0.01:
        return f"the nearest obstacle is the boundary, {wall:.2f} m {where}"
    near = [int(i) for i in np.flatnonzero(d <= float(d.min()) + 0.01)]
    label = pmap._obstacle_label(near)
    verb = "is" if len(near) == 1 else "are"
    return f"the nearest {label.replace(' ', f' {verb} ', 1)}, {float(d.min()):.2f} m {where}"


def _berth_error(scenario: Scenario, harbor: Harbor, pmap, start: np.ndarray,
                 error: planner.PlanningError) -> planner.PlanningError:
    """The refusal when not even the direct path to the berth exists: the planner's, which
    says when the berth is the problem and names the obstacles; the nearest obstacle added
    when it names none."""
    goal = np.asarray(scenario.goal.pose, float)
    near = ""
    if error.about == "berth" and not error.obstacles:
        near = f"; {_nearest(scenario, harbor, pmap, goal, 'the berth')}"
    return planner.PlanningError(f"no approach into the berth {_pose(goal)}: {error}{near}",
                                 about=error.about, detail=error.detail, obstacles=error.obstacles)


def _plan_in(scenario, harbor, pmap, start_eta, exclude, kinds, rejected,
             buffer: float = HULL_BUFFER) -> ApproachPlan | None:
    """The cheapest feasible approach with the transit path planned in ``pmap``, or None."""
    v, goal = scenario.vessel, np.asarray(scenario.goal.pose, float)
    if kinds is None:
        kinds = KINDS if scenario.goal.approach == "auto" else (scenario.goal.approach,)
    check = _checker(scenario, harbor, float(buffer))
    start = np.asarray(start_eta, float)
    exits = ways_out(scenario, harbor, pmap, start)
    best: ApproachPlan | None = None
    excluded = set(exclude)
    for kind, staging, travel, dist in _candidates(scenario, kinds):
        if (kind, round(dist, 3)) in excluded:
            continue
        if best is not None and dist / _LEG_SPEED[kind] >= best.cost:
            continue  # cannot beat the best: its leg alone takes longer
        label = f"{kind} {dist:.1f} m"
        why = check.clear(check.leg(staging, goal))
        if why:
            rejected.append(f"{label}: leg too close to {why}")
            continue
        try:
            path = _path_out(pmap, start, staging, exits)
        except (planner.PlanningError, ValueError) as exc:
            rejected.append(f"{label}: {exc}")
            continue
        in_padding = not pmap.free.covers(Point(staging[:2]))
        if in_padding:  # the way in is checked on the real hull below, straight from the vertex before
            path = _without_stub(path, v.length / 2)
        path = lead_ins(check, pmap, path)
        arrive, before = _arrival(path, start[2], v.length / 2)
        if in_padding:
            # the path ends in the padding (snapped into it): the last stretch must clear the
            # real hull, sailed at the heading it arrives with
            a = (*before, arrive)
            why = check.clear(shapely.convex_hull(shapely.union(check.hull(a), check.hull((*staging[:2], arrive)))))
            if why:
                rejected.append(f"{label}: the way into the staging point comes too close to {why}")
                continue
        turn, why = _turn_at(check, staging, arrive)
        length = _length(path)
        s_astern, round_turn = math.inf, 0.0
        if why:
            back = _turn_round(check, path, start[2], staging, arrive)
            if back is None:
                rejected.append(f"{label}: no room to turn at the staging point ({why}), "
                                "nor to turn round before it and back there")
                continue
            s_astern, round_turn, turn = back
        elif length < v.length and _turn_at(check, staging, start[2])[1]:
            # a way in shorter than the hull: the boat does not turn round to follow it, it
            # arrives about as it starts, and must have room to turn from there
            rejected.append(f"{label}: no room to turn at the staging point from the start heading")
            continue
        ahead = min(length, s_astern)
        cost = (ahead / v.cruise_speed + (length - ahead) / _ASTERN_SPEED + dist / _LEG_SPEED[kind]
                + (abs(turn) + abs(round_turn)) / _TURN_RATE)
        if best is None or cost < best.cost:
            full = np.vstack([path, goal[None, :2]])
            best = ApproachPlan(Approach(kind, staging, travel, dist, turn), full, length, cost,
                                s_astern=s_astern, astern_turn=round_turn)
    if best is not None:
        return replace(best, rejected=tuple(rejected))
    return None


_LEAD_TURN = math.radians(30)  # rad: corners of the path sharper than this may need a lead-in
_LEAD_STEP = 1.0  # m between the lead-in points tried


def lead_ins(check: _Checker, pmap, path: np.ndarray) -> np.ndarray:
    """``path`` with a lead-in before every corner into a passage too narrow to turn in.

    The point path turns on the spot at its corners; where the corner is the mouth of a canal
    or a narrow fairway (the hull has no room to turn half a hull length into the passage), the
    MPC, which rounds a corner as it comes, has the hull half in the passage before it has
    turned, and stops against the mouth's wall. There the boat must arrive lined up with the
    passage. The lead-in
    is the point nearest the corner, back along the passage's axis (every ``_LEAD_STEP`` m, from
    half a hull length to three), that the path reaches in free water, where the hull has room
    to turn to the passage's heading, and from where the hull sailing into the corner at that
    heading keeps the margin. A corner with room, or with no such point, is left as it is."""
    v = check.v
    out = [np.asarray(path[0], float)]
    for i in range(1, len(path) - 1):
        a, b, c = out[-1], np.asarray(path[i], float), np.asarray(path[i + 1], float)
        t_in, t_out = _heading(b - a), _heading(c - b)
        turn = _wrap(t_out - t_in)
        u_out = np.array([math.cos(t_out), math.sin(t_out)])
        inside = b + min(v.length / 2, float(np.hypot(*(c - b)))) * u_out
        if abs(turn) > _LEAD_TURN and check.turn(inside, t_in, turn):
            lead = _lead_in(check, pmap, a, b, t_out)
            if lead is not None:
                out.append(lead)
        out.append(b)
    out.append(np.asarray(path[-1], float))
    return np.asarray(out) if len(out) > len(path) else path


def _lead_in(check: _Checker, pmap, a: np.ndarray, b: np.ndarray, t_out: float) -> np.ndarray | None:
    """The lead-in into corner ``b`` reached from ``a`` (see :func:`lead_ins`), or None."""
    v = check.v
    u_out = np.array([math.cos(t_out), math.sin(t_out)])
    for d in np.arange(v.length / 2, 3 * v.length + 1e-9, _LEAD_STEP):
        p = b - float(d) * u_out
        if float(np.hypot(*(p - a))) < 1e-6 or not pmap.free.covers(LineString([a, p])):
            continue
        if _turn_at(check, np.array([p[0], p[1], t_out]), _heading(p - a))[1]:
            continue  # no room to line up there, either way round
        if check.clear(shapely.convex_hull(shapely.union(check.hull((*p, t_out)), check.hull((*b, t_out))))):
            continue
        return p
    return None


def _heading(d: np.ndarray) -> float:
    return float(math.atan2(d[1], d[0]))


def _turn_round(check: _Checker, path: np.ndarray, start_psi: float, staging: np.ndarray,
                arrive: float) -> tuple[float, float, float] | None:
    """Where the boat turns round on ``path`` to sail the rest of it astern into the staging
    point, when it has no room to turn there from ``arrive`` (the heading the path arrives with).

    The staging turn is then from ``arrive`` reversed to the staging heading, which must be
    clear; the turn round is tried every ``_ROUND_STEP`` m back along the path, from
    ``_ROUND_CLEAR`` m before the staging point, down to the start (where the boat arrives with ``start_psi``): the
    first point where the hull has room to turn from the path's heading before it to the
    heading after it, reversed, is taken. Returns (m along the path, the signed turn round, the
    signed staging turn), or None."""
    turn, why = _turn_at(check, staging, _wrap(arrive + math.pi))
    if why:
        return None
    tracker = planner.PathTracker(path)
    length = tracker.length
    for s in np.append(np.arange(length - _ROUND_CLEAR, 0.0, -_ROUND_STEP), 0.0):
        s = float(s)
        before = start_psi if s <= 1e-9 else tracker.heading_at(s - 1e-6)
        back = _wrap(tracker.heading_at(s + 1e-6) + math.pi)
        xy = tracker.point_at(s)
        spin, why = _turn_at(check, np.array([xy[0], xy[1], back]), before)
        if why is None:
            return s, spin, turn
    return None


def _turn_at(check: _Checker, staging: np.ndarray, psi_from: float) -> tuple[float, str | None]:
    """The turn on the spot at ``staging`` from ``psi_from`` to its heading, the short way round
    or, if that has no room (and the turn is over 30 degrees), the long way; and None, or what
    the hull comes too close to both ways."""
    turn = _wrap(staging[2] - psi_from)
    why = check.turn(staging[:2], psi_from, turn)
    if why and abs(turn) > math.radians(30):  # the other way round
        alt = turn - math.copysign(2 * math.pi, turn)
        if check.turn(staging[:2], psi_from, alt) is None:
            return alt, None
    return turn, why


def turn_room(scenario: Scenario, eta, psi_to: float, buffer: float = HULL_BUFFER,
              harbor: Harbor | None = None) -> tuple[float, str | None]:
    """The turn on the spot at pose ``eta`` to heading ``psi_to`` (the short way round, or the
    long way when only that has room) and None, or what the real hull comes too close to
    either way: the check of the staging turn, on ``harbor`` (None: the scenario's)."""
    check = _checker(scenario, harbor if harbor is not None else scenario.harbor, buffer)
    return _turn_at(check, np.array([eta[0], eta[1], psi_to], float), float(eta[2]))


def _without_stub(path: np.ndarray, shortest: float) -> np.ndarray:
    """``path`` without the vertex before a last segment shorter than ``shortest`` m.

    A staging point inside the planner's padding is reached through the nearest free point, a
    few centimetres from it and at any angle: the stub that leaves would give the path's end a
    heading the boat never sails (the targets look ahead along the path). The last stretch then
    runs straight from the vertex before into the staging point; it is checked on the real hull
    like any way into the padding (so this is only for a staging point in the padding: elsewhere
    a short last segment may round a real corner)."""
    if len(path) >= 3 and float(np.hypot(*(path[-1] - path[-2]))) < shortest:
        return np.vstack([path[:-2], path[-1:]])
    return path


def _arrival(path: np.ndarray, start_psi: float, back: float) -> tuple[float, np.ndarray]:
    """The heading the boat arrives at the end of ``path`` with, and the vertex it comes from.

    That is the heading of the segment that holds the point ``back`` m before the end: a hull
    cannot round a corner within a stub of a last segment (a staging point snapped into the
    padding ends the path with one a few centimetres long), so the turn at the staging point is
    checked from the heading before the stub.
    """
    left = float(back)
    for k in range(len(path) - 1, 0, -1):
        d = path[k] - path[k - 1]
        n = float(np.hypot(*d))
        if n > 1e-6 and (n >= left or k == 1):
            return float(math.atan2(d[1], d[0])), path[k - 1]
        left -= n
    return float(start_psi), path[0]


def _length(path: np.ndarray) -> float:
    return float(np.sum(np.linalg.norm(np.diff(path, axis=0), axis=1))) if len(path) > 1 else 0.0


def _pose(goal) -> str:
    return f"({goal[0]:g}, {goal[1]:g}, {math.degrees(goal[2]):g}°)"
