"""The supervisor: the controller's mode, and the targets each MPC step is given.

It turns a world snapshot into immutable :class:`Targets` (terminal pose, velocity reference,
weights, the path position) and decides when the path must be planned again; it never plans
and never touches the parameter vector. Every mode change and every decision is an event
(``{"t", "event", "detail"}``) in :attr:`Supervisor.log`.

Modes (:class:`Mode`):

- ``transit``: follow the path, the terminal target one cruise-horizon ahead on it;
- ``staging``: near the approach's staging point (:mod:`autoberth.planning.approach`): slow down, stop
  there and turn to the berth heading, in the direction whose footprint was checked clear;
- ``approach``: the leg into the berth bow first (or, on the direct fallback route, the final
  approach where the berth heading ramps in and the surge reference slows to zero);
- ``astern``: the leg into the berth stern first;
- ``sideways``: the leg into the berth crabbing sideways;
- ``turn``: pointing back along the path after a hard dodge: stop and turn on the spot;
- ``hold``: no path (boxed in): stop within the deceleration limit and keep station.

Progress is supervised: no progress towards the berth for ``MpcConfig.stuck_time`` seconds (by
``stuck_distance`` metres of route, a heading error counting L/2 metres per radian) asks for a
re-plan from where the boat is with another approach; after ``max_stuck`` of them, or a hold
longer than ``boxed_in_after``, :attr:`Supervisor.verdict` ends the run (``stuck``,
``boxed_in``). Each step's speed caps (:meth:`Supervisor.speed_cap`) keep the boat under the
harbor's speed limit, slow near obstacles and at berthing speed in the last metres. With
``MpcConfig.give_way`` (a dynamic boat) it stops short of a vessel crossing the path ahead that
will be there when the boat gets there, and waits for it to pass (:meth:`Supervisor._give_way`).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
import shapely
import shapely.ops
from shapely.geometry import LineString
from shapely.geometry import Polygon as ShapelyPolygon

from .. import geometry
from ..ocp import WEIGHT_NAMES, weights_vector
from ..planning.approach import DIRECT, Approach, ApproachPlan, turn_room
from ..planning.planner import PathTracker
from ..scenario import Scenario, Traffic
from ..sim.world import Snapshot

__all__ = ["Mode", "ReplanRequest", "Route", "Supervisor", "Targets"]


class Mode(StrEnum):
    TRANSIT = "transit"
    APPROACH = "approach"
    STAGING = "staging"
    ASTERN = "astern"
    SIDEWAYS = "sideways"
    TURN = "turn"
    HOLD = "hold"


def wrap(a: float) -> float:
    """An angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


_LEG_MODE = {"bow": "approach", "stern": "astern", "side": "sideways"}
# the modes in which the boat turns near what is beside it (staging: the last stretch to the
# staging point and the turn there; a turn back): there a lagging boat's slow zone bounds its
# whole speed (_SpeedCaps)
_TURNING = (Mode.STAGING, Mode.TURN)


@dataclass(frozen=True, eq=False)
class Route:
    """A planned path and how it ends: an approach leg from a staging pose, or (the direct
    fallback) the path straight into the berth, stern first from a staging point on it when the
    berth heading opposes the arrival."""

    path: np.ndarray  # (M, 2): ... staging point, berth
    tracker: PathTracker
    astern: bool  # the leg into the berth is sailed astern
    s_stage: float  # m along the path: the staging point (the path's end when there is none)
    approach: Approach | None = None  # None: the direct route

    @property
    def kind(self) -> str:
        return self.approach.kind if self.approach is not None else DIRECT

    @property
    def staged_leg(self) -> bool:
        """The route ends in a planned approach leg (not the direct fallback)."""
        return self.kind != DIRECT

    @classmethod
    def from_plan(cls, plan: ApproachPlan, scenario: Scenario) -> Route:
        if plan.approach.kind == DIRECT:
            return cls.from_path(plan.path, scenario)
        return cls(path=np.asarray(plan.path, float), tracker=PathTracker(plan.path),
                   astern=plan.approach.kind == "stern", s_stage=plan.s_stage, approach=plan.approach)

    @classmethod
    def from_path(cls, path, scenario: Scenario) -> Route:
        """The direct route along ``path`` (no approach planned)."""
        v = scenario.vessel
        path = np.asarray(path, float)
        tracker = PathTracker(path)
        # A berth entered stern first: the goal heading opposes the path's last leg. The boat
        # first stops at a staging pose on the path, one hull length before the last leg,
        # already turned to the berth heading; then it backs in.
        d = path[-1] - tracker.point_at(max(tracker.length - v.length, 0.0))
        astern = math.cos(scenario.goal.pose[2] - math.atan2(d[1], d[0])) < -0.5
        s_stage = tracker.length
        if astern:
            legs = np.linalg.norm(np.diff(path, axis=0), axis=1)
            s_stage = max(tracker.length - float(np.sum(legs[-2:])) - v.length, 0.0)
        return cls(path=path, tracker=tracker, astern=astern, s_stage=s_stage)

    def leg_only(self, xy) -> Route:
        """The same approach, from ``xy`` straight along its leg (a re-plan once staged)."""
        path = np.array([np.asarray(xy, float)[:2], self.path[-1]])
        return Route(path=path, tracker=PathTracker(path), astern=self.astern, s_stage=0.0,
                     approach=self.approach)


@dataclass(frozen=True, eq=False)
class Targets:
    """What one MPC step aims at: the supervisor's output, the problem builder's input."""

    mode: Mode
    eta_f: np.ndarray  # (3,) terminal pose
    nu_ref: np.ndarray  # (3,) velocity reference
    weights: np.ndarray  # in ocp.WEIGHT_NAMES order
    route: Route
    s: float  # m: the boat's position along the route's path
    speed_cap: float = math.inf  # m/s: this step's bound on |u| and |v| (and on their norm)
    surge_max: float = math.inf  # m/s: this step's bound on the surge ahead (giving way)
    point: np.ndarray | None = None  # (2,): the path window collapsed onto this point (every
    # stage pulled towards it, not only the last): the berth in the final metres, the staging
    # point while turning there
    lane_offset: float = 0.0  # m to the left of the path that the window and target move
    # (keeping clear of an overtaking vessel: Supervisor._keep_clear)


@dataclass(frozen=True)
class ReplanRequest:
    """The supervisor asks for a new path from where the boat is."""

    reason: str
    avoid: tuple[int, ...]  # traffic indices to plan around as obstacles (stopped vessels)
    release: bool = False  # a success ends a hold
    hold_on_failure: str | None = None  # a failure starts a hold, for this reason
    exclude: tuple[tuple[str, float], ...] = ()  # approaches not to plan again (they got stuck)


@dataclass(frozen=True)
class _Turn:
    direction: int  # +1 to port, -1 to starboard
    spot: np.ndarray  # where the turn began: the boat stops there


class Supervisor:
    """The mode machine of one docking run (see the module docstring).

    Parameters
    ----------
    scenario : the run's scenario (vessel, berth).
    config : ``autoberth.control.mpc.MpcConfig``.
    route : the first planned route.
    vessel_axes : callable, a ``Traffic`` -> the semi-axes of its ellipse as the MPC sees it
        (``problem.ProblemSpec.mpc_axes``); needed for ``config.give_way``.
    """

    STAGE_ZONE = 3.0  # m before the staging point where the boat stops to turn
    POINT_ZONE = 2.0  # m before the berth where every stage is pulled towards it
    PIVOT_TOLERANCE = 0.75  # m from the staging point within which the turn there may begin
    # state that starts as None (in __init__, _set_route or targets)
    _deferred: tuple[float, str] | None  # (when, why) a turn back last had no room
    _blocked_since: float | None
    _giving_way: str | None  # the vessel given way to
    _keeping_clear: str | None  # the vessel moved over for
    _best_t: float | None  # when the progress was last best
    _point: np.ndarray | None  # the point this step pulls towards (Targets.point)

    def __init__(self, scenario: Scenario, config, route: Route, vessel_axes=None):
        if config.give_way and vessel_axes is None:
            raise ValueError("MpcConfig.give_way needs vessel_axes (ProblemSpec.mpc_axes)")
        self.scenario, self.config, self._vessel_axes = scenario, config, vessel_axes
        v, sizes = scenario.vessel, config.sizes
        self.dt = sizes.dt
        self.lookahead = max(v.cruise_speed * sizes.horizon * sizes.dt, 2.0)
        # astern the boat is slower: a target one cruise-horizon back would be out of reach, and
        # an unreachable target pins the plan to its bounds (PANOC's slowest steps)
        self.astern_lookahead = max(min(v.cruise_speed, abs(v.surge[0])) * sizes.horizon * sizes.dt, 2.0)
        self.approach = config.final_approach * self.lookahead
        self.horizon_time = sizes.horizon * sizes.dt
        self.base_weights = weights_vector(**config.full_weights())
        self.log: list[dict] = []
        self.replans, self.turn_backs, self.time_held = 0, 0, 0.0
        self._hold_pose: np.ndarray | None = None
        self._turn: _Turn | None = None
        # when the current (or last) turn back began; (when, why) a turn back last had no room
        self._turn_since, self._deferred = -np.inf, None
        self._last_replan, self._blocked_since = -np.inf, None
        self._avoided: tuple[int, ...] = ()  # traffic the current route plans around
        self._reported: Mode | None = None
        self.verdict: str | None = None  # set when the run cannot dock: "stuck", "boxed_in"
        self.stuck = 0  # no-progress re-plans so far
        self._excluded: list[tuple[str, float]] = []  # approaches that got stuck
        self._hold_since: float | None = None
        # the vessel given way to (it bounds the surge), whether yielding, the vessel moved over for
        self._giving_way, self._yielding, self._keeping_clear = None, False, None
        self._lane_offset = 0.0  # m: the lane this step keeps (:meth:`_keep_clear`)
        self._near_since: float | None = None  # since when the boat is within 1 m of the berth
        self._stuck_pending = False
        self._caps = _SpeedCaps(scenario, config)
        # the harbor in force (the last snapshot's) and the planner's free water in it, for the
        # terminal target's line of sight and the lane kept; computed again when the harbor changes
        self._harbor = scenario.harbor
        self._free = self._free_water(scenario.harbor)
        self._set_route(route)

    def _free_water(self, harbor):
        """The planner's free water in ``harbor`` (prepared), or None: no map (a hand-built
        harbor the planner rejects), aim along the path."""
        try:
            from ..planning.approach import route_maps
            free = route_maps(harbor, self.scenario.vessel)[-1].free
            shapely.prepare(free)
            return free
        except Exception:  # noqa: BLE001 - no map (a hand-built harbor the planner rejects): aim along the path
            return None

    def _in_force(self, snap: Snapshot) -> None:
        """Take the snapshot's harbor (None: the scenario's) as the one in force; the free water
        follows it when it changed (a harbor event makes a new ``Harbor`` object)."""
        harbor = snap.harbor if snap.harbor is not None else self.scenario.harbor
        if harbor is not self._harbor:
            self._harbor, self._free = harbor, self._free_water(harbor)

    # -- state ------------------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        if self._hold_pose is not None:
            return Mode.HOLD
        if self._turn is not None:
            return Mode.TURN
        route = self.route
        if route.staged_leg:
            if self.staged:
                return Mode(_LEG_MODE[route.kind])
            return Mode.STAGING if self._remaining() <= self.approach else Mode.TRANSIT
        if route.astern:
            return Mode.ASTERN if self.staged else Mode.STAGING
        return Mode.APPROACH if self._remaining() <= self.approach else Mode.TRANSIT

    @property
    def turn_direction(self) -> int:
        """+1 turning to port, -1 to starboard, 0 not turning."""
        return 0 if self._turn is None else self._turn.direction

    def _set_route(self, route: Route, staged: bool | None = None) -> None:
        self.route, self.s = route, 0.0
        self.staged = (not route.astern and not route.staged_leg) if staged is None else staged
        self._best, self._best_t = math.inf, None  # progress is measured afresh on a new route

    def _remaining(self) -> float:
        """m of path left to the end of the current leg (the staging point or the berth)."""
        s_end = self.route.tracker.length if self.staged else self.route.s_stage
        return max(s_end - self.s, 0.0)

    def note(self, t: float, event: str, detail: str) -> None:
        self.log.append({"t": float(t), "event": event, "detail": detail})

    # -- targets ----------------------------------------------------------------------------
    def targets(self, snap: Snapshot) -> Targets:
        """Advance along the path, start or end a turn back, and give this step's targets."""
        self._in_force(snap)
        if self._hold_pose is not None:
            self.time_held += self.dt
        self._point = None
        cap = self.speed_cap(snap)  # before the targets: a leg's target stays within its reach
        self.s = self.route.tracker.project(snap.eta[:2], s_hint=self.s)
        s_stop = self._give_way(snap) if self.config.give_way else None
        self._check_heading(snap.eta, snap.t)
        if self._hold_pose is not None:
            eta_f, nu_ref, weights = self._hold_targets(snap.eta)
        elif self._turn is not None:
            eta_f, nu_ref, weights = self._turn_targets(snap.eta)
        else:
            eta_f, nu_ref, weights = self._path_targets(snap.eta)
        mode = self.mode
        surge_max = math.inf
        if s_stop is not None and mode in (Mode.TRANSIT, Mode.STAGING):
            eta_f, nu_ref, surge_max = self._stop_short(eta_f, nu_ref, s_stop)
        lane, eta_f = self._lane(snap, mode, eta_f)
        # waiting for a crossing vessel to pass is not being stuck
        self._yielding = surge_max < self.scenario.vessel.cruise_speed
        if mode != self._reported:
            if self._reported is not None:
                self.note(snap.t, "mode", f"{self._reported} -> {mode}")
            self._reported = mode
        self._watch_progress(snap)
        cap = cap if mode is not Mode.HOLD else math.inf
        if mode is not Mode.HOLD:
            nu_ref = np.array([float(np.clip(nu_ref[0], -cap, cap)), float(np.clip(nu_ref[1], -cap, cap)),
                               nu_ref[2]])
        return Targets(mode=mode, eta_f=eta_f, nu_ref=nu_ref, weights=weights, route=self.route,
                       s=self.s, speed_cap=cap, point=self._point, surge_max=surge_max,
                       lane_offset=lane)

    def _stop_short(self, eta_f: np.ndarray, nu_ref: np.ndarray,
                    s_stop: float) -> tuple[np.ndarray, np.ndarray, float]:
        """Stop short of a crossing vessel's zone at arc length ``s_stop``: the target no farther,
        the reference and the surge ahead braking to it (backing and crabbing stay free: the boat
        may dodge). Returns the target, the reference and the surge bound (m/s)."""
        tr = self.route.tracker
        if tr.project(eta_f[:2], s_hint=self.s) > s_stop:
            eta_f = np.array([*tr.point_at(s_stop), eta_f[2]])
        surge_max = math.sqrt(2.0 * 0.5 * self.config.stop_decel[0] * max(s_stop - self.s, 0.0))
        nu_ref = np.array([float(np.clip(nu_ref[0], -surge_max, surge_max)), nu_ref[1], nu_ref[2]])
        return eta_f, nu_ref, surge_max

    def speed_cap(self, snap: Snapshot) -> float:
        """m/s: the bound on |u|, |v| and their norm at ``snap`` (see :class:`_SpeedCaps`)."""
        return self._caps.cap(snap, closing_only=self.mode not in _TURNING)

    HEAD_ON_BEND = math.radians(20.0)  # a head-on vessel is met on a straight stretch of path
    HEAD_ON_STARBOARD = 1.0  # m: a head-on vessel is passed to starboard unless port is this much less
    KEEP_CLEAR_TIME = 30.0  # s: a vessel on the boat's line this close in time is kept clear of

    def _lane(self, snap: Snapshot, mode: Mode, eta_f: np.ndarray) -> tuple[float, np.ndarray]:
        """This step's lane offset (:meth:`_keep_clear`; transit with ``give_way`` only) and the
        terminal target moved over by it."""
        lane = self._keep_clear(snap) if self.config.give_way and mode is Mode.TRANSIT else 0.0
        self._lane_offset = lane
        if lane:
            tr = self.route.tracker
            eta_f = np.array([*(eta_f[:2] + lane * tr.normal_at(tr.project(eta_f[:2], s_hint=self.s))), eta_f[2]])
        return lane, eta_f

    def _keep_clear(self, snap: Snapshot) -> float:
        """m to the left of the path that the boat moves over to let a vessel on its line by.

        Two kinds of vessel under way along the path, whose zone as the MPC sees it
        (``vessel_axes``: inflated by the hull padding and the traffic margin) covers the boat's
        line: one overtaking (:meth:`_overtaker_offset`) and one coming head-on
        (:meth:`_oncoming_offset`). The boat moves to the side away from it (from one dead
        ahead to starboard, as COLREG rule 14 asks) until its line is outside that zone, as far
        as the free water allows (for a head-on vessel the other way if the water allows only
        that, and not at all if it allows neither move in full, :meth:`_move_over`), and keeps
        there until the zone is past. The MPC sees a vessel only within its horizon, and a
        lagging boat that dodges at the last moment at speed asks for sway and yaw together,
        which the drives cannot give; moving over early asks for neither."""
        tr = self.route.tracker
        n = tr.normal_at(self.s)
        frame = (tr.point_at(self.s), np.array([n[1], -n[0]]), n)  # the point, along, to the left
        best, who, kind = 0.0, None, ""
        for i, t in enumerate(snap.traffic):
            name = t.name or f"vessel {i}"
            for how, offset, whole in (("overtakes", self._overtaker_offset, False),
                                       ("comes head-on", self._oncoming_offset, True)):
                got = self._move_over(offset(t, frame, float(snap.nu[0]), name == self._keeping_clear), whole)
                if abs(got) > abs(best):
                    best, who, kind = got, name, how
        if (who is None) != (self._keeping_clear is None):
            self.note(snap.t, "keep_clear", f"{who} {kind}: move over {abs(best):.1f} m to "
                                            f"{'port' if best > 0 else 'starboard'}" if who is not None
                      else "the vessel on the line is past: back on the path")
        self._keeping_clear = who
        return best

    def _overtaker_offset(self, t: Traffic, frame, u_now: float, held: bool = False) -> tuple[float, ...]:
        """(m to the left that takes the boat's line out of vessel ``t``'s zone,) when ``t``
        overtakes (:meth:`_keep_clear`), else (); ``frame`` is the path's point at the boat and
        its direction and left normal; ``held``: the boat keeps clear of ``t`` already."""
        here, e, n = frame
        speed, along = math.hypot(*t.velocity), float(np.dot(t.velocity, e))
        closing = along - max(u_now, 0.0)
        if speed < self.config.stopped_speed or along < math.cos(self.GIVE_WAY_CROSSING) * speed or closing <= 0.1:
            return ()  # stopped, crossing, or not gaining on the boat
        a, b = self._vessel_axes(t)
        rel = np.asarray(t.center, float) - here
        x, y = float(rel @ e), float(rel @ n)
        half = self.scenario.vessel.length / 2
        if x - a > half or -x - a - half > closing * self.KEEP_CLEAR_TIME or abs(y) >= b:
            return ()  # its zone is past the bow, far astern, or clear of the boat's line
        return ((-1.0 if y > 0 else 1.0) * (b - abs(y)),)

    def _oncoming_offset(self, t: Traffic, frame, u_now: float, held: bool = False) -> tuple[float, ...]:
        """The two moves (m to the left) that take the boat's line out of the band vessel
        ``t``'s zone sweeps across it while passing the hull, the smaller first (starboard
        unless port is ``HEAD_ON_STARBOARD`` less, as COLREG rule 14 asks), when ``t`` comes
        head-on (:meth:`_keep_clear`), else (): its track within ``GIVE_WAY_CROSSING`` of the
        path's reverse, its zone ahead of the stern, meeting the bow within ``KEEP_CLEAR_TIME``
        s on a straight stretch of the transit (:meth:`_straight_ahead`), and the band across
        the boat's line. The band: the zone's offset from the line where it meets the bow and
        where it leaves the stern, on its track, widened by its half-width. Once ``held``, only
        the vessel passing the stern or clearing the line ends it."""
        here, e, n = frame
        speed, along = math.hypot(*t.velocity), float(np.dot(t.velocity, e))
        closing = max(u_now, 0.0) - along
        if speed < self.config.stopped_speed or -along < math.cos(self.GIVE_WAY_CROSSING) * speed or closing <= 0.1:
            return ()  # stopped, crossing, going the boat's way, or not closing
        a, b = self._vessel_axes(t)
        rel = np.asarray(t.center, float) - here
        x, y = float(rel @ e), float(rel @ n)
        half = self.scenario.vessel.length / 2
        t_in, t_out = max((x - a - half) / closing, 0.0), (x + a + half) / closing
        if t_out < 0.0 or not held and (t_in > self.KEEP_CLEAR_TIME or not self._straight_ahead(x + a)):
            return ()  # its zone is past the stern, far ahead, or beyond a bend of the path
        drift = float(np.dot(t.velocity, n))
        lo, hi = sorted((y + drift * t_in, y + drift * t_out))
        if lo - b >= 0.0 or hi + b <= 0.0:
            return ()  # its zone passes clear of the boat's line
        starboard, port = lo - b, hi + b  # starboard unless port is the smaller move by 1 m
        return (starboard, port) if -starboard <= port + self.HEAD_ON_STARBOARD else (port, starboard)

    def _straight_ahead(self, dist: float) -> bool:
        """Whether the path runs straight (within ``HEAD_ON_BEND`` of its heading here) for
        ``dist`` m ahead, all of it in transit: the lane of :meth:`_oncoming_offset` is a
        straight line, and a vessel beyond a bend, or where the boat turns to its berth, is
        met on another heading, if at all."""
        tr = self.route.tracker
        if dist > self._remaining() - self.approach:
            return False
        h0 = tr.heading_at(self.s)
        return all(abs(wrap(tr.heading_at(min(self.s + d, tr.length)) - h0)) <= self.HEAD_ON_BEND
                   for d in np.arange(0.0, max(dist, 0.0) + 5.0, 5.0))

    def _move_over(self, wants: tuple[float, ...], whole: bool) -> float:
        """The first of ``wants`` (m to the left) that the free water allows in full; else, with
        ``whole``, none (0: a part of the move leaves the line in the vessel's zone, and the MPC
        dodges anyway), without, the allowed part of the one that leaves the least undone."""
        best, short = 0.0, math.inf
        for want in wants:
            got = self._free_offset(want)
            if got == want:
                return got
            if not whole and abs(want - got) < short:
                best, short = got, abs(want - got)
        return best

    def _free_offset(self, want: float, steps: int = 8) -> float:
        """The largest part of ``want`` (m to the left) for which the path window ahead, moved
        over, stays in the planner's free water (bisection); ``want`` when there is no map."""
        if self._free is None:
            return want
        tr, ahead = self.route.tracker, self.lookahead

        def fits(o: float) -> bool:
            pts = tr.window(self.s, 8, ahead / 7, o)
            return bool(self._free.covers(LineString(pts)))

        if fits(want):
            return want
        lo, hi = 0.0, 1.0
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fits(mid * want) else (lo, mid)
        return lo * want

    GIVE_WAY_LOOKAHEAD = 60.0  # m of path ahead checked for crossing traffic
    GIVE_WAY_CROSSING = math.radians(45.0)  # a vessel crosses when its track is this far off the path's

    def _give_way(self, snap: Snapshot) -> float | None:
        """m along the path where the boat stops short of a crossing vessel's zone, or None.

        Every vessel under way whose track crosses the path ahead (at least ``GIVE_WAY_CROSSING``
        off the path's direction where they meet) is swept along its track as the MPC sees it
        (``vessel_axes``: its ellipse inflated by the hull padding and the traffic margin). A
        path point is in conflict when the boat, going on at cruise speed or at its speed now,
        would be there, give or take the time its reference points take to pass and
        ``traffic_lag``, while the vessel covers it. With a conflict ahead the boat is to stop
        with the bow's reference point 1 m short of the first point the vessel will still cover
        (:meth:`targets`: the terminal target no farther, the velocity reference and the surge
        ahead braking to it at half ``stop_decel``; backing and crabbing stay free, so that it
        can still dodge). A yield is not begun when the boat is already too close to stop
        there, and none is made once the boat is inside the vessel's zone: the MPC dodges.
        """
        tr, best, who = self.route.tracker, None, None
        moving = [(i, t) for i, t in enumerate(snap.traffic)
                  if math.hypot(*t.velocity) >= self.config.stopped_speed]
        ss = np.arange(self.s, min(self.s + self.GIVE_WAY_LOOKAHEAD, tr.length), 1.0)
        if moving and len(ss) >= 2:
            pts = tr.point_at(ss)
            speed_now = float(np.hypot(*snap.nu[:2]))
            for i, t in moving:
                name = t.name or f"vessel {i}"
                stop = self._stop_short_of(t, name, ss, pts, speed_now)
                if stop is not None and (best is None or stop < best):
                    best, who = stop, name
        self._note_give_way(snap.t, who)
        return best

    def _stop_short_of(self, t: Traffic, name: str, ss, pts, speed_now: float) -> float | None:
        """m along the path where the boat stops for vessel ``t`` (:meth:`_give_way`), or None;
        ``pts`` are the path's points at arc lengths ``ss`` ahead."""
        cfg, v = self.config, self.scenario.vessel
        t0, t1, covered = geometry.ellipse_crossing_times(pts, t.center, t.velocity,
                                                          self._vessel_axes(t), t.heading)
        ahead = covered & (t1 > 0.0)  # points it covers now or will
        if not np.any(ahead):
            return None
        k0 = int(np.argmax(ahead))
        d = pts[k0 + 1] - pts[k0] if k0 + 1 < len(pts) else pts[k0] - pts[k0 - 1]
        crossing = abs(math.sin(math.atan2(t.velocity[1], t.velocity[0]) - math.atan2(d[1], d[0])))
        if crossing < math.sin(self.GIVE_WAY_CROSSING) or k0 == 0:
            return None  # along the path (overtaking, oncoming), or in its zone already: the MPC dodges
        fast, slow = max(v.cruise_speed, speed_now, 1e-3), max(min(speed_now, v.cruise_speed), 0.1)
        slack = (v.length / 3) / fast + cfg.traffic_lag
        if not np.any(ahead & (t0 <= (ss - self.s) / slow + slack) & (t1 >= (ss - self.s) / fast - slack)):
            return None  # the boat passes ahead of it, or behind
        room = float(ss[k0] - self.s) - (v.length / 3 + 1.0)  # the bow's reference point 1 m short
        if name != self._giving_way and speed_now ** 2 > cfg.stop_decel[0] * max(room, 0.0):
            return None  # too close to stop short of it at half stop_decel: pass on (a yield goes on)
        return self.s + max(room, 0.0)

    def _note_give_way(self, t: float, who: str | None) -> None:
        if who != self._giving_way:
            if who is not None:
                self.note(t, "give_way", f"{who} crosses the path ahead: stop short of it and let it pass")
            else:
                self.note(t, "give_way", "the way ahead is clear")
            self._giving_way = who

    # -- progress ---------------------------------------------------------------------------
    def _progress(self, eta) -> float:
        """m still to go: route left to the berth, plus the heading error at L/2 per radian
        while the boat is lined up for the leg (staging turn, leg)."""
        left = self.route.tracker.remaining(self.s)
        if self.staged or self._remaining() < 3.0:
            left += abs(wrap(eta[2] - self.scenario.goal.pose[2])) * self.scenario.vessel.length / 2
        return left

    def _watch_progress(self, snap: Snapshot) -> None:
        """No progress for ``stuck_time`` s: ask for a re-plan with another approach, or give up."""
        cfg, t = self.config, snap.t
        if self._hold_pose is not None:
            self._best_t = None  # waiting for the way to clear is not being stuck
            if self._hold_since is not None and t - self._hold_since >= cfg.boxed_in_after:
                self._give_up(t, "boxed_in", f"held {t - self._hold_since:.0f} s with no way through")
            return
        if self._yielding:
            self._best_t = None  # waiting for a crossing vessel to pass is not being stuck either
            return
        goal = self.scenario.goal.pose
        if math.hypot(snap.eta[0] - goal[0], snap.eta[1] - goal[1]) < 1.0:
            self._best_t = None  # at the berth: settling is the sim's business, for a while
            self._near_since = t if self._near_since is None else self._near_since
            if t - self._near_since >= 2 * cfg.stuck_time:
                self._give_up(t, "stuck", f"within 1 m of the berth for {t - self._near_since:.0f} s "
                                          "without settling in it")
            return
        self._near_since = None
        progress = self._progress(snap.eta)
        if self._best_t is None or progress < self._best - cfg.stuck_distance:
            self._best, self._best_t = progress, t
        elif t - self._best_t >= cfg.stuck_time:
            self.stuck += 1
            what = self.route.approach.describe() if self.route.approach else "direct"
            self.note(t, "stuck", f"no progress for {t - self._best_t:.0f} s ({progress:.1f} m to go, "
                                  f"{self.mode}, approach {what})")
            if self.stuck > cfg.max_stuck:
                self._give_up(t, "stuck", f"{self.stuck - 1} re-plans made no progress")
                return
            if self.route.approach is not None:
                self._excluded.append(self.route.approach.key)
            self._stuck_pending = True
            self._best_t = t

    def _give_up(self, t: float, verdict: str, why: str) -> None:
        if self.verdict is None:
            self.verdict = verdict
            self.note(t, verdict, why)

    def _hold_targets(self, eta):
        """Stop and keep station where the hold began."""
        hp = self._hold_pose
        assert hp is not None  # only while holding
        return (np.array([hp[0], hp[1], eta[2] + wrap(hp[2] - eta[2])]), np.zeros(3),
                self._weights())

    def _turn_targets(self, eta):
        """Stop where the turn began and turn, aiming 90 degrees ahead of the bow (so that the
        turn ends before it overshoots)."""
        turn = self._turn
        assert turn is not None  # only in a turn back
        psi_f = eta[2] + turn.direction * math.pi / 2
        return np.array([*turn.spot, psi_f]), np.zeros(3), self._weights()

    def _weights(self, **changes: float) -> np.ndarray:
        w = dict(zip(WEIGHT_NAMES, self.base_weights))
        w.update(changes)
        return weights_vector(**w)

    def _path_targets(self, eta):
        """A point one cruise-horizon ahead on the path, becoming the end of the leg; the end
        heading ramps in over the final approach; the surge reference slows to zero."""
        if self.route.staged_leg:
            return self._leg_targets(eta)
        v, goal, tr = self.scenario.vessel, np.asarray(self.scenario.goal.pose, float), self.route.tracker
        if not self.staged:
            err = float(np.hypot(*(eta[:2] - tr.point_at(self.route.s_stage))))
            if err < 2.0 and abs(wrap(eta[2] - goal[2])) < math.radians(20):
                self.staged = True
        backing = self.route.astern and self.staged
        end_xy = goal[:2] if self.staged else tr.point_at(self.route.s_stage)
        remaining = self._remaining()
        reach = min(self.astern_lookahead if backing else self.lookahead, self._reach_now())
        xy = self._visible_ahead(eta, reach) if remaining > reach else end_xy
        psi_f = goal[2] if remaining <= self.approach or backing else tr.heading_at(self.s + self.lookahead)
        alpha = float(np.clip((self.approach - remaining) / (self.approach - self.lookahead + 1e-9), 0.0, 1.0))
        if backing:
            alpha = 1.0
        psi_f = eta[2] + wrap(psi_f - eta[2])  # within pi of the heading: 2(1 - cos) and the solver agree
        transit_w = self.config.transit_psi_weight
        w_psi = transit_w + alpha * (self.base_weights[WEIGHT_NAMES.index("terminal_psi")] - transit_w)
        ref_u = v.cruise_speed * float(np.clip(remaining / self.lookahead, 0.0, 1.0))
        if backing:
            ref_u = -min(ref_u, abs(v.surge[0]))
        return np.array([xy[0], xy[1], psi_f]), np.array([ref_u, 0.0, 0.0]), self._weights(terminal_psi=w_psi)

    def _visible_ahead(self, eta, reach: float, s_end: float | None = None) -> np.ndarray:
        """The terminal target: the point ``reach`` m ahead on the path, or, when the straight
        line to it leaves the planner's free water (the path turns round a pier corner), the
        farthest point ahead that the boat can see. A target behind a corner pulls the plan
        into the corner, against the obstacle terms: the solver's slowest steps."""
        tr = self.route.tracker
        s_end = tr.length if s_end is None else s_end
        s_far = min(self.s + reach, s_end)
        here = np.asarray(eta[:2], float)
        free = self._free
        if free is None or self._sees(here, tr.point_at(s_far)):
            return tr.point_at(s_far)
        lo, hi = self.s, s_far  # lo visible (the path point abeam), hi not
        for _ in range(6):
            mid = 0.5 * (lo + hi)
            if self._sees(here, tr.point_at(mid)):
                lo = mid
            else:
                hi = mid
        return tr.point_at(max(lo, min(self.s + 2.0, s_far)))

    def _reach_now(self) -> float:
        """m the boat can cover over one horizon at 90 % of this step's speed cap: a terminal
        target beyond it pins the plan to its bounds, where PANOC converges slowest."""
        return max(0.9 * self._caps.cap_now * self.horizon_time, 2.0)

    def _sees(self, a, b) -> bool:
        if np.allclose(a, b):
            return True
        return bool(self._free.covers(LineString([a, b])))

    def braking_speed(self, distance: float) -> float:
        """m/s: the speed from which a constant ``MpcConfig.approach_decel`` deceleration stops in
        ``distance`` m, so the reference reaches zero at the point in finite time instead of
        creeping up to it."""
        return math.sqrt(2.0 * self.config.approach_decel * max(distance, 0.0))

    def _leg_targets(self, eta):
        """A planned approach: the path to the staging point, the turn there, then the leg.

        On the path the target runs one cruise-horizon ahead with the path's heading. Within
        ``STAGE_ZONE`` m of the staging point the boat stops there and turns, by at most 90
        degrees of target at a time in the approach's checked direction. Once lined up it
        follows the leg: the berth heading at full weight, the velocity reference along the
        leg's direction of travel, slowing to zero at the berth.
        """
        v, ap, tr = self.scenario.vessel, self.route.approach, self.route.tracker
        assert ap is not None  # only on a route with a planned approach
        goal = np.asarray(self.scenario.goal.pose, float)
        if not self.staged:
            err = float(np.hypot(*(eta[:2] - ap.staging[:2])))
            if err < 1.5 and abs(wrap(eta[2] - goal[2])) < math.radians(15):
                self.staged = True
        if self.staged:
            return self._on_leg(eta)
        remaining = self._remaining()
        # a bow leg that the path already arrives lined up with needs no stop at the staging
        # point; a stern or sideways leg starts from rest
        aligned = ap.kind == "bow" and abs(ap.turn) < math.radians(20)
        if remaining > self.STAGE_ZONE or (aligned and remaining > 0.5):
            # the path to the staging point; no stop when the path arrives lined up
            reach = min(self.lookahead, self._reach_now())
            xy = (self._visible_ahead(eta, reach, self.route.s_stage) if remaining > reach
                  else ap.staging[:2])
            to_go = tr.remaining(self.s) if aligned else remaining
            ref_u = min(v.cruise_speed, self.braking_speed(to_go))
            psi = tr.heading_at(min(self.s + self.lookahead, self.route.s_stage - 1e-6))
            weights = {"terminal_psi": self.config.transit_psi_weight}
            if aligned and remaining <= self.approach and self._lined_up_to_stage(goal[2]):
                psi = goal[2]
                weights = {"terminal_psi": self.base_weights[WEIGHT_NAMES.index("terminal_psi")],
                           "stage_psi": self.config.leg_psi_weight}
            return (np.array([xy[0], xy[1], eta[2] + wrap(psi - eta[2])]), np.array([ref_u, 0.0, 0.0]),
                    self._weights(**weights))
        return self._staging_turn(eta)

    def _lined_up_to_stage(self, psi: float, tolerance: float = math.radians(20), step: float = 1.0) -> bool:
        """Whether the path from here to the staging point runs within ``tolerance`` of ``psi``
        (no corner left on it: the berth heading may take over)."""
        tr, s_stage = self.route.tracker, self.route.s_stage
        samples = np.append(np.arange(self.s, s_stage, step), s_stage - 1e-6)
        return all(abs(wrap(tr.heading_at(float(si)) - psi)) <= tolerance for si in samples)

    def _staging_turn(self, eta):
        """At the staging point: stop there and turn the checked way round, by at most 90
        degrees of target at a time."""
        ap, goal = self.route.approach, self.scenario.goal.pose
        assert ap is not None  # only on a route with a planned approach
        left = wrap(goal[2] - eta[2])
        if ap.turn != 0 and np.sign(left) != np.sign(ap.turn) and abs(left) > math.radians(30):
            left += math.copysign(2 * math.pi, ap.turn)
        if float(np.hypot(*(eta[:2] - ap.staging[:2]))) > self.PIVOT_TOLERANCE:
            left = 0.0  # the footprint was checked at the staging point: get there, then turn
        psi_f = eta[2] + float(np.clip(left, -math.pi / 2, math.pi / 2))
        self._point = ap.staging[:2]
        return (np.array([ap.staging[0], ap.staging[1], psi_f]), np.zeros(3),
                self._weights(terminal_psi=self.base_weights[WEIGHT_NAMES.index("terminal_psi")],
                              cte=self.config.point_weight, stage_psi=self.config.leg_psi_weight))

    def _on_leg(self, eta):
        """Targets on the approach leg (see :meth:`_leg_targets`)."""
        v, ap, tr = self.scenario.vessel, self.route.approach, self.route.tracker
        assert ap is not None  # only on a route with a planned approach
        goal = np.asarray(self.scenario.goal.pose, float)
        remaining = tr.remaining(self.s)
        speed = abs(v.surge[0]) if ap.kind == "stern" else v.cruise_speed
        if ap.kind == "side":
            speed = min(abs(v.sway[0]), abs(v.sway[1]))
        # a target within reach at this step's speed cap (an unreachable one pins the plan to
        # its bounds, and invites turning the boat to use surge instead of sway)
        cap = self._caps.cap_now if ap.kind != "side" else 0.5 * self._caps.cap_now
        speed = min(speed, cap)
        reach = max(0.8 * speed * self.horizon_time, 1.0)
        xy = tr.point_at(self.s + reach) if remaining > reach else goal[:2]
        # along the leg, signed: past the berth the reference turns round
        leg = goal[:2] - ap.staging[:2]
        ahead = float(np.dot(goal[:2] - eta[:2], leg / max(np.linalg.norm(leg), 1e-9)))
        ref = math.copysign(min(speed, self.braking_speed(abs(ahead))), ahead)
        weights = {"terminal_psi": self.base_weights[WEIGHT_NAMES.index("terminal_psi")],
                   "stage_psi": self.config.leg_psi_weight}
        if remaining <= self.POINT_ZONE:
            self._point = goal[:2]
            weights["cte"] = self.config.point_weight
        return (np.array([xy[0], xy[1], eta[2] + wrap(goal[2] - eta[2])]), ap.travel * ref,
                self._weights(**weights))

    def _check_heading(self, eta: np.ndarray, t: float) -> None:
        """Start or end a turn back towards the path (transit only, never while holding)."""
        cfg = self.config
        off = wrap(self.route.tracker.heading_at(self.s) - eta[2])
        if self._turn is not None:
            if abs(off) <= math.radians(cfg.turned_back_deg):
                why = f"heading {math.degrees(abs(off)):.0f}° off the path"
            elif self._hold_pose is not None:
                why = "a hold began"
            elif t - self._turn_since >= cfg.turn_back_timeout:
                why = f"gave up after {t - self._turn_since:.0f} s, {math.degrees(abs(off)):.0f}° off"
            else:
                return
            self._turn = None
            self.note(t, "turned_back", why)
            return
        in_transit = self._remaining() > self.approach and not (
            self.staged and (self.route.astern or self.route.staged_leg))
        retry_ok = t - self._turn_since >= 2 * cfg.turn_back_timeout
        if not (in_transit and retry_ok and self._hold_pose is None and abs(off) > math.radians(cfg.turn_back_deg)):
            self._deferred = None
            return
        turn = self._turn_room(eta, off, t)
        if turn is None:
            return
        self._turn = _Turn(direction=1 if turn >= 0 else -1, spot=np.array(eta[:2], float))
        self.turn_backs += 1
        self._turn_since, self._deferred = t, None
        self.note(t, "turn_back", f"heading {math.degrees(abs(off)):.0f}° off the path: stop and "
                                  f"turn to {'port' if self._turn.direction > 0 else 'starboard'}")

    TURN_ROOM_EVERY = 1.0  # s between the footprint checks of a turn back that has no room yet

    def _turn_room(self, eta: np.ndarray, off: float, t: float) -> float | None:
        """The turn (rad) a turn back makes here, or None while there is no room for it.

        The real hull's footprint through the turn, the short way round or else the long way,
        must keep the clearances of the harbor in force (``approach``'s checks, as for the
        staging turn). A boat that has no room goes on along its path, pointing the wrong way,
        and tries again every ``TURN_ROOM_EVERY`` s: turning on the spot beside a pier only pins
        the hull against it until the turn times out."""
        if self._deferred is not None and t - self._deferred[0] < self.TURN_ROOM_EVERY - 1e-9:
            return None
        turn, why = turn_room(self.scenario, eta, float(eta[2] + off), harbor=self._harbor)
        if why is None:
            return turn
        if self._deferred is None:
            self.note(t, "turn_back_deferred", f"heading {math.degrees(abs(off)):.0f}° off the path, "
                                               f"no room to turn here ({why}): go on along the path")
        self._deferred = (t, why)
        return None

    # -- re-planning ------------------------------------------------------------------------
    def replan_request(self, snap: Snapshot, map_changed: bool) -> ReplanRequest | None:
        """Whether to plan again now: the map changed, a stopped vessel blocks the path ahead,
        the boat drifted off it, or a vessel planned around has left; while holding, a retry
        every ``hold_retry`` s. Rate-limited to one per ``replan_min_interval`` s."""
        self._in_force(snap)
        cfg, t, traffic = self.config, snap.t, snap.traffic
        stopped = tuple(self._stopped(traffic))
        if map_changed:
            return ReplanRequest("the harbor changed", stopped, release=True,
                                 hold_on_failure="no path after the harbor changed")
        if self._hold_pose is not None:
            if t - self._last_replan >= cfg.hold_retry:
                return ReplanRequest("retry while holding", stopped, release=True,
                                 exclude=tuple(self._excluded))
            return None
        if self._stuck_pending:
            self._stuck_pending = False
            return ReplanRequest("no progress", stopped, exclude=tuple(self._excluded))
        if t - self._last_replan < cfg.replan_min_interval:
            return None
        blocking = self._blocking(traffic)
        if blocking:
            self._blocked_since = t if self._blocked_since is None else self._blocked_since
            if t - self._blocked_since < cfg.blocked_persist:
                return None
            names = ", ".join(traffic[i].name or f"vessel {i}" for i in blocking)
            self._blocked_since = None
            return ReplanRequest(f"path blocked by {names}", stopped,
                                 hold_on_failure=f"every way blocked ({names})",
                                 exclude=tuple(self._excluded))
        self._blocked_since = None
        off = self._drift(snap.eta)
        if off > cfg.drift_limit:
            return ReplanRequest(f"drifted {off:.1f} m off the path", stopped,
                                 exclude=tuple(self._excluded))
        if self._avoided and not any(i in stopped for i in self._avoided):
            return ReplanRequest("the way cleared", stopped, exclude=tuple(self._excluded))
        return None

    def _drift(self, eta) -> float:
        """m off the path, not counting the way across to the lane the boat keeps (moving over
        for a vessel, :meth:`_keep_clear`, is not drifting)."""
        tr = self.route.tracker
        rel = np.asarray(eta[:2], float) - tr.point_at(self.s)
        n = tr.normal_at(self.s)
        across = float(rel @ n)
        excess = across - float(np.clip(across, min(0.0, self._lane_offset), max(0.0, self._lane_offset)))
        return float(math.hypot(float(rel @ np.array([n[1], -n[0]])), excess))

    def replanned(self, snap: Snapshot, request: ReplanRequest, route: Route | None,
                  error: str = "") -> None:
        """Take the outcome of a requested re-plan: a new route, or None and why not."""
        t = snap.t
        self._last_replan = t
        if route is None:
            if self._hold_pose is None:  # while holding, retries fail quietly until one succeeds
                self.note(t, "no_path", f"{request.reason}: {error}")
            if request.hold_on_failure:
                self._hold(snap, request.hold_on_failure)
            return
        same = (route.approach is not None and self.route.approach is not None
                and route.approach.key == self.route.approach.key)
        if same and self.staged and self.route.staged_leg:
            self._set_route(route.leg_only(snap.eta), staged=True)  # lined up already: stay on the leg
        else:
            self._set_route(route)
        self._avoided = request.avoid
        self.replans += 1
        self.note(t, "replan", f"{request.reason}; new path {route.tracker.length:.1f} m")
        if request.release and self._hold_pose is not None:
            self._hold_pose = None
            self._hold_since = None
            self.note(t, "resume", "a path exists again")

    def _hold(self, snap: Snapshot, why: str) -> None:
        """Hold where a stop within the deceleration limit ends, so that the MPC's stop is as
        gentle as the controlled stop (u^2 / 2a ahead along the heading)."""
        if self._hold_pose is not None:
            return
        eta, u = snap.eta, float(snap.nu[0])
        d = math.copysign(u * u / (2 * self.config.stop_decel[0]), u)
        self._hold_pose = eta + np.array([d * math.cos(eta[2]), d * math.sin(eta[2]), 0.0])
        self._hold_since = snap.t
        self.note(snap.t, "hold", why)

    def _stopped(self, traffic: Sequence[Traffic]) -> list[int]:
        return [i for i, tr in enumerate(traffic) if float(np.hypot(*tr.velocity)) < self.config.stopped_speed]

    def _blocking(self, traffic: Sequence[Traffic]) -> list[int]:
        """Stopped vessels whose padded true ellipse crosses the path ahead."""
        tr = self.route.tracker
        ahead = tr.point_at(np.linspace(self.s, self.s + self.config.blocked_lookahead, 40))
        if len(np.unique(ahead, axis=0)) <= 1:
            return []
        line = LineString(ahead)
        v = self.scenario.vessel
        padding = geometry.hull_radius(v.length, v.beam) + self.scenario.harbor.safety_margin
        return [i for i in self._stopped(traffic)
                if geometry.ellipse_polygon(traffic[i].center, traffic[i].semi_axes,
                                            traffic[i].heading).buffer(padding - 0.05).intersects(line)]


def _braking(zone, d: float) -> float:
    """m/s: the braking curve ``(d0, v0, a)`` at distance ``d`` m: ``v0`` within ``d0``, then
    as fast as braking at ``a`` allows (a slow zone; the berthing speed with ``d0`` = 0)."""
    return math.sqrt(zone[1] ** 2 + 2 * zone[2] * max(d - zone[0], 0.0))


class _SpeedCaps:
    """The speed bound of each step: the harbor's limit, a slow zone near obstacles and moored
    vessels, and a berthing speed in the last metres.

    Each is a braking curve ``sqrt(v0^2 + 2 a d)``: ``v0`` at distance ``d0``, rising with the
    distance as braking at ``a`` allows, so the bound never drops faster than a boat at the
    bound can slow (the MPC's box shrinks smoothly as the boat closes in). With
    ``MpcConfig.slow_zone_along`` (``closing_only``: in transit and on the legs) the slow zone
    bounds only the speed of closing on each obstacle (the last command's velocity over ground
    towards the obstacle's nearest point; at rest every direction counts as towards it), and
    the ``slow_zone_along`` curve the whole speed. At the staging point (the last stretch to it
    and the turn there) and in a turn back the slow zone bounds the whole speed: a turning hull
    swings its ends towards what is beside it, and a lagging boat whose commands reverse there
    overshoots every way.
    """

    def __init__(self, scenario: Scenario, config):
        self.scenario, self.config = scenario, config
        self._harbor = None
        self._shapes: list = []

    def _obstacles(self, harbor) -> list:
        if harbor is not self._harbor:
            self._harbor = harbor
            self._shapes = [ShapelyPolygon(o) for o in harbor.obstacles]
            shapely.prepare(self._shapes)
        return self._shapes

    cap_now = math.inf  # the last cap computed

    def cap(self, snap: Snapshot, closing_only: bool = True) -> float:
        cfg, sc = self.config, self.scenario
        v = sc.vessel
        harbor = snap.harbor if snap.harbor is not None else sc.harbor
        cap = float(harbor.speed_limit)
        hull = geometry.hull_polygon(snap.eta, v.length, v.beam)
        shapes = list(self._obstacles(harbor))
        shapes += [geometry.traffic_ellipse(tr, 0.0) for tr in snap.traffic
                   if math.hypot(*tr.velocity) < cfg.stopped_speed]
        along = cfg.slow_zone_along if closing_only else None
        if along is None:
            if shapes:
                cap = min(cap, _braking(cfg.slow_zone, min(float(o.distance(hull)) for o in shapes)))
        else:
            # the slow zone bounds the speed of closing on each obstacle (the command's velocity
            # over ground towards its nearest point), the gentler zone the whole speed
            psi, (u, sway) = snap.eta[2], snap.nu[:2]
            w = np.array([math.cos(psi) * u - math.sin(psi) * sway, math.sin(psi) * u + math.cos(psi) * sway])
            speed = float(np.hypot(*w))
            for o in shapes:
                d = float(o.distance(hull))
                closing, bound = _braking(cfg.slow_zone, d), _braking(along, d)
                if closing >= cap and bound >= cap:
                    continue
                toward = 1.0  # at rest, or touching: every direction is towards it
                if speed > 1e-3 and d > 1e-6:
                    p_hull, p_obs = shapely.ops.nearest_points(hull, o)
                    n = np.array([p_obs.x - p_hull.x, p_obs.y - p_hull.y]) / d
                    toward = float(np.dot(w, n)) / speed
                if toward > 0.0:
                    bound = min(bound, closing / toward)
                cap = min(cap, bound)
        goal = sc.goal.pose
        d = math.hypot(snap.eta[0] - goal[0], snap.eta[1] - goal[1])
        cap = min(cap, _braking((0.0, *cfg.berthing), d))
        self.cap_now = cap
        return cap
