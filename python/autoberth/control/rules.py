"""The supervisor's rules, one small class each: the speed caps, the progress supervision, the
turn back and the re-plan policy (the traffic rules are in :mod:`autoberth.control.traffic`).

Each rule keeps only its own state and reads the rest as arguments; what it decides is its
return value, and its events go to the ``note(t, event, detail)`` it is given.
"""
from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import shapely.ops
from shapely.geometry import LineString

from .. import geometry
from ..planning.approach import turn_room
from ..scenario import Harbor, Scenario, Traffic
from ..sim.world import Snapshot
from .config import SupervisorConfig

__all__ = ["Progress", "ReplanPolicy", "ReplanRequest", "SpeedCaps", "TurnBack", "braking", "wrap"]

Note = Callable[[float, str, str], None]


def wrap(a: float) -> float:
    """An angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


def braking(zone, d: float) -> float:
    """m/s: the braking curve ``(d0, v0, a)`` at distance ``d`` m: ``v0`` within ``d0``, then
    as fast as braking at ``a`` allows (a slow zone; the berthing speed with ``d0`` = 0)."""
    return math.sqrt(zone[1] ** 2 + 2 * zone[2] * max(d - zone[0], 0.0))


class SpeedCaps:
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

    def cap(self, snap: Snapshot, harbor: Harbor, obstacles: Sequence, stopped: Sequence[int],
            closing_only: bool = True) -> float:
        """m/s: the cap at ``snap`` in ``harbor`` (its prepared ``obstacles``; the ``stopped``
        traffic counts as obstacles too)."""
        cfg, v = self.config, self.scenario.vessel
        cap = float(harbor.speed_limit)
        hull = geometry.hull_polygon(snap.eta, v.length, v.beam)
        shapes = list(obstacles) + [geometry.traffic_ellipse(snap.traffic[i], 0.0) for i in stopped]
        along = cfg.slow_zone_along if closing_only else None
        if along is None:
            if shapes:
                cap = min(cap, braking(cfg.slow_zone, min(float(o.distance(hull)) for o in shapes)))
        else:
            cap = self._closing_cap(snap, hull, shapes, cap, along)
        goal = self.scenario.goal.pose
        d = math.hypot(snap.eta[0] - goal[0], snap.eta[1] - goal[1])
        return min(cap, braking((0.0, *cfg.berthing), d))

    def _closing_cap(self, snap: Snapshot, hull, shapes, cap: float, along) -> float:
        """The slow zone on the speed of closing on each obstacle (the command's velocity over
        ground towards its nearest point), the gentler zone ``along`` on the whole speed."""
        psi, (u, sway) = snap.eta[2], snap.nu[:2]
        w = np.array([math.cos(psi) * u - math.sin(psi) * sway, math.sin(psi) * u + math.cos(psi) * sway])
        speed = float(np.hypot(*w))
        for o in shapes:
            d = float(o.distance(hull))
            closing, bound = braking(self.config.slow_zone, d), braking(along, d)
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
        return cap


class Progress:
    """No progress towards the berth for ``SupervisorConfig.stuck_time`` s (by ``stuck_distance`` m of
    the distance to go) asks for a re-plan with another approach (:attr:`pending`); after
    ``max_stuck`` of them, or a hold longer than ``boxed_in_after``, :attr:`verdict` ends the
    run. Waiting (holding, yielding) is not being stuck, and settling in the berth is the sim's
    business for a while."""

    def __init__(self, scenario: Scenario, cfg: SupervisorConfig, note: Note):
        self.scenario, self.cfg, self.note = scenario, cfg, note
        self.best: float = math.inf  # the least distance to go on this route
        self.best_t: float | None = None  # when it was reached
        self.near_since: float | None = None  # since when the boat is near the berth
        self.stuck = 0  # no-progress re-plans so far
        self.excluded: list[tuple[str, float]] = []  # approaches that got stuck
        self.pending = False  # a re-plan for no progress is due
        self.verdict: str | None = None  # set when the run cannot dock: "stuck", "boxed_in"

    def restart(self) -> None:
        """A new route: progress is measured afresh."""
        self.best, self.best_t = math.inf, None

    def watch(self, t: float, eta, to_go: float, *, hold_since: float | None, holding: bool,
              yielding: bool, mode: str, approach, harbor: Harbor | None = None) -> None:
        """One step: ``to_go`` m still to go (``Supervisor.to_go``) in ``mode`` on ``approach``
        (``planning.approach.Approach``, None: the direct route); ``harbor`` (the one in force)
        names the nearest obstacle when the boat is stuck."""
        cfg = self.cfg
        self._where = (np.asarray(eta, float), harbor)
        if holding:
            self.best_t = None  # waiting for the way to clear is not being stuck
            if hold_since is not None and t - hold_since >= cfg.boxed_in_after:
                self.give_up(t, "boxed_in", f"held {t - hold_since:.0f} s with no way through")
            return
        if yielding:
            self.best_t = None  # waiting for a crossing vessel to pass is not being stuck either
            return
        goal = self.scenario.goal.pose
        if math.hypot(eta[0] - goal[0], eta[1] - goal[1]) < cfg.near_berth:
            self.best_t = None  # at the berth: settling is the sim's business, for a while
            self.near_since = t if self.near_since is None else self.near_since
            if t - self.near_since >= cfg.near_berth_stuck_times * cfg.stuck_time:
                self.give_up(t, "stuck", f"within 1 m of the berth for {t - self.near_since:.0f} s "
                                         "without settling in it")
            return
        self.near_since = None
        if self.best_t is None or to_go < self.best - cfg.stuck_distance:
            self.best, self.best_t = to_go, t
        elif t - self.best_t >= cfg.stuck_time:
            self._stuck(t, to_go, mode, approach)

    def _stuck(self, t: float, to_go: float, mode: str, approach) -> None:
        self.stuck += 1
        assert self.best_t is not None  # only after a best
        what = approach.describe() if approach else "direct"
        near = self.nearest()
        self.note(t, "stuck", f"no progress for {t - self.best_t:.0f} s ({to_go:.1f} m to go, "
                              f"{mode}, approach {what}" + (f"; {near}" if near else "") + ")")
        if self.stuck > self.cfg.max_stuck:
            self.give_up(t, "stuck", f"{self.stuck - 1} re-plans made no progress"
                         + (f"; {near}" if near else ""))
            return
        if approach is not None:
            self.excluded.append(approach.key)
        self.pending = True
        self.best_t = t

    _where: tuple = (None, None)  # the last watched pose and harbor in force

    def nearest(self) -> str:
        """'nearest boat-1, 0.65 m from the hull' at the last watched pose ('' without a harbor):
        the obstacle a boat that cannot get on stopped beside."""
        eta, harbor = self._where
        if harbor is None or eta is None:
            return ""
        v = self.scenario.vessel
        hull = geometry.hull_polygon(eta, v.length, v.beam)
        wall = float(geometry.boundary_clearance(hull, harbor.boundary))
        gaps = geometry.obstacle_clearances(hull, harbor) if harbor.obstacles else np.zeros(0)
        if not len(gaps) or wall < float(np.min(gaps)):
            return f"nearest the boundary, {wall:.2f} m from the hull"
        i = int(np.argmin(gaps))
        names = harbor.obstacle_names
        name = names[i] if names and i < len(names) and names[i] else f"obstacle {i}"
        return f"nearest {name}, {float(gaps[i]):.2f} m from the hull"

    def give_up(self, t: float, verdict: str, why: str) -> None:
        if self.verdict is None:
            self.verdict = verdict
            self.note(t, verdict, why)


@dataclass(frozen=True)
class _Turn:
    direction: int  # +1 to port, -1 to starboard
    spot: np.ndarray  # where the turn began: the boat stops there


class TurnBack:
    """In transit, a boat pointing more than ``SupervisorConfig.turn_back_deg`` away from its path
    stops and turns on the spot until within ``turned_back_deg``, when the real hull has room
    for the turn (:meth:`room`); a turn that cannot finish is given up after
    ``turn_back_timeout`` s and not retried as long."""

    def __init__(self, scenario: Scenario, cfg: SupervisorConfig, note: Note):
        self.scenario, self.cfg, self.note = scenario, cfg, note
        self.turn: _Turn | None = None
        self.since = -np.inf  # when the current (or last) turn back began
        self.deferred: tuple[float, str] | None = None  # (when, why) a turn back last had no room
        self.count = 0

    def check(self, t: float, eta, off: float, *, in_transit: bool, holding: bool, harbor: Harbor) -> None:
        """Start or end a turn back; ``off`` rad from the path's heading to the boat's."""
        cfg = self.cfg
        if self.turn is not None:
            if abs(off) <= math.radians(cfg.turned_back_deg):
                why = f"heading {math.degrees(abs(off)):.0f}° off the path"
            elif holding:
                why = "a hold began"
            elif t - self.since >= cfg.turn_back_timeout:
                why = f"gave up after {t - self.since:.0f} s, {math.degrees(abs(off)):.0f}° off"
            else:
                return
            self.turn = None
            self.note(t, "turned_back", why)
            return
        retry_ok = t - self.since >= cfg.turn_back_retry_timeouts * cfg.turn_back_timeout
        if not (in_transit and retry_ok and not holding and abs(off) > math.radians(cfg.turn_back_deg)):
            self.deferred = None
            return
        turn = self.room(eta, off, t, harbor)
        if turn is None:
            return
        self.turn = _Turn(direction=1 if turn >= 0 else -1, spot=np.array(eta[:2], float))
        self.count += 1
        self.since, self.deferred = t, None
        self.note(t, "turn_back", f"heading {math.degrees(abs(off)):.0f}° off the path: stop and "
                                  f"turn to {'port' if self.turn.direction > 0 else 'starboard'}")

    def room(self, eta, off: float, t: float, harbor: Harbor) -> float | None:
        """The turn (rad) a turn back makes here, or None while there is no room for it.

        The real hull's footprint through the turn, the short way round or else the long way,
        must keep the clearances of ``harbor`` (``approach``'s checks, as for the staging turn).
        A boat that has no room goes on along its path, pointing the wrong way, and tries again
        every ``SupervisorConfig.turn_room_every`` s: turning on the spot beside a pier only
        pins the hull against it until the turn times out."""
        if self.deferred is not None and t - self.deferred[0] < self.cfg.turn_room_every - 1e-9:
            return None
        turn, why = turn_room(self.scenario, eta, float(eta[2] + off), harbor=harbor)
        if why is None:
            return turn
        if self.deferred is None:
            self.note(t, "turn_back_deferred", f"heading {math.degrees(abs(off)):.0f}° off the path, "
                                               f"no room to turn here ({why}): go on along the path")
        self.deferred = (t, why)
        return None


@dataclass(frozen=True)
class ReplanRequest:
    """The supervisor asks for a new path from where the boat is."""

    reason: str
    avoid: tuple[int, ...]  # traffic indices to plan around as obstacles (stopped vessels)
    release: bool = False  # a success ends a hold
    hold_on_failure: str | None = None  # a failure starts a hold, for this reason
    exclude: tuple[tuple[str, float], ...] = ()  # approaches not to plan again (they got stuck)


class ReplanPolicy:
    """When to plan again: the map changed, a stopped vessel blocks the path ahead, the boat
    drifted off it, or a vessel planned around has left; while holding, a retry every
    ``SupervisorConfig.hold_retry`` s; no progress (:class:`Progress`). Rate-limited to one per
    ``replan_min_interval`` s."""

    def __init__(self, scenario: Scenario, cfg: SupervisorConfig):
        self.scenario, self.cfg = scenario, cfg
        self.last = -np.inf  # when the last re-plan was made
        self.blocked_since: float | None = None
        self.avoided: tuple[int, ...] = ()  # traffic the current route plans around

    def request(self, t: float, eta, traffic: Sequence[Traffic], stopped: tuple[int, ...], *,
                map_changed: bool, holding: bool, progress: Progress, tracker, s: float,
                lane: float) -> ReplanRequest | None:
        """The re-plan due now, or None; ``tracker`` and ``s``: the path and the boat on it,
        ``lane``: the lane offset kept (m to the left)."""
        cfg = self.cfg
        excluded = tuple(progress.excluded)
        if map_changed:
            return ReplanRequest("the harbor changed", stopped, release=True,
                                 hold_on_failure="no path after the harbor changed")
        if holding:
            if t - self.last >= cfg.hold_retry:
                return ReplanRequest("retry while holding", stopped, release=True, exclude=excluded)
            return None
        if progress.pending:
            progress.pending = False
            return ReplanRequest("no progress", stopped, exclude=excluded)
        if t - self.last < cfg.replan_min_interval:
            return None
        blocking = self.blocking(traffic, stopped, tracker, s)
        if blocking:
            self.blocked_since = t if self.blocked_since is None else self.blocked_since
            if t - self.blocked_since < cfg.blocked_persist:
                return None
            names = ", ".join(traffic[i].name or f"vessel {i}" for i in blocking)
            self.blocked_since = None
            return ReplanRequest(f"path blocked by {names}", stopped,
                                 hold_on_failure=f"every way blocked ({names})", exclude=excluded)
        self.blocked_since = None
        off = drift(eta, tracker, s, lane)
        if off > cfg.drift_limit:
            return ReplanRequest(f"drifted {off:.1f} m off the path", stopped, exclude=excluded)
        if self.avoided and not any(i in stopped for i in self.avoided):
            return ReplanRequest("the way cleared", stopped, exclude=excluded)
        return None

    def blocking(self, traffic: Sequence[Traffic], stopped: tuple[int, ...], tracker, s: float) -> list[int]:
        """Stopped vessels whose padded true ellipse crosses the path ahead."""
        ahead = tracker.point_at(np.linspace(s, s + self.cfg.blocked_lookahead, self.cfg.blocked_samples))
        if len(np.unique(ahead, axis=0)) <= 1:
            return []
        line = LineString(ahead)
        v = self.scenario.vessel
        padding = geometry.hull_radius(v.length, v.beam) + self.scenario.harbor.safety_margin
        return [i for i in stopped
                if geometry.ellipse_polygon(traffic[i].center, traffic[i].semi_axes, traffic[i].heading)
                .buffer(padding - self.cfg.blocked_slack).intersects(line)]


def drift(eta, tracker, s: float, lane: float) -> float:
    """m off the path at ``s``, not counting the way across to the lane the boat keeps (``lane``
    m to the left; moving over for a vessel is not drifting)."""
    rel = np.asarray(eta[:2], float) - tracker.point_at(s)
    n = tracker.normal_at(s)
    across = float(rel @ n)
    excess = across - float(np.clip(across, min(0.0, lane), max(0.0, lane)))
    return float(math.hypot(float(rel @ np.array([n[1], -n[0]])), excess))
