"""The supervisor: the controller's mode, and the targets each MPC step is given.

It turns a world snapshot into immutable :class:`Targets` (terminal pose, velocity reference,
weights, the path position) and decides when the path must be planned again; it never plans
and never touches the parameter vector. Every mode change and every decision is an event
(``{"t", "event", "detail"}``) in :attr:`Supervisor.log`.

Modes (:class:`Mode`):

- ``transit``: follow the path, the terminal target one cruise-horizon ahead on it;
- ``approach``: the final approach, where the berth heading ramps in and the surge reference
  slows to zero;
- ``staging``: a stern-first berth: go to the staging pose on the path (one hull length before
  the last leg), turned to the berth heading;
- ``astern``: from the staging pose, back into the berth;
- ``turn``: pointing back along the path after a hard dodge: stop and turn on the spot;
- ``hold``: no path (boxed in): stop within the deceleration limit and keep station.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum
from typing import Sequence

import numpy as np
from shapely.geometry import LineString

from . import geometry
from .ocp import WEIGHT_NAMES, weights_vector
from .planner import PathTracker
from .scenario import Scenario, Traffic
from .world import Snapshot

__all__ = ["Mode", "ReplanRequest", "Route", "Supervisor", "Targets"]


class Mode(StrEnum):
    TRANSIT = "transit"
    APPROACH = "approach"
    STAGING = "staging"
    ASTERN = "astern"
    TURN = "turn"
    HOLD = "hold"


def wrap(a: float) -> float:
    """An angle wrapped to [-pi, pi)."""
    return (a + math.pi) % (2 * math.pi) - math.pi


@dataclass(frozen=True, eq=False)
class Route:
    """A planned path and how it ends: bow first, or stern first from a staging point."""

    path: np.ndarray  # (M, 2)
    tracker: PathTracker
    astern: bool  # the berth heading opposes the arrival: stop at the staging point, back in
    s_stage: float  # m along the path: the staging point (the path's end when not astern)

    @classmethod
    def from_path(cls, path, scenario: Scenario) -> "Route":
        v = scenario.vessel
        path = np.asarray(path, float)
        tracker = PathTracker(path)
        # A berth entered stern first: the goal heading opposes the path's last leg. A slip has
        # no room to turn in, so the boat first stops at a staging pose on the path, one hull
        # length before the last leg, already turned to the berth heading; then it backs in.
        # (approach direction over the last hull length: the snap leg into the berth is short)
        d = path[-1] - tracker.point_at(max(tracker.length - v.length, 0.0))
        astern = math.cos(scenario.goal.pose[2] - math.atan2(d[1], d[0])) < -0.5
        s_stage = tracker.length
        if astern:
            legs = np.linalg.norm(np.diff(path, axis=0), axis=1)
            s_stage = max(tracker.length - float(np.sum(legs[-2:])) - v.length, 0.0)
        return cls(path=path, tracker=tracker, astern=astern, s_stage=s_stage)


@dataclass(frozen=True, eq=False)
class Targets:
    """What one MPC step aims at: the supervisor's output, the problem builder's input."""

    mode: Mode
    eta_f: np.ndarray  # (3,) terminal pose
    nu_ref: np.ndarray  # (3,) velocity reference
    weights: np.ndarray  # in ocp.WEIGHT_NAMES order
    route: Route
    s: float  # m: the boat's position along the route's path


@dataclass(frozen=True)
class ReplanRequest:
    """The supervisor asks for a new path from where the boat is."""

    reason: str
    avoid: tuple[int, ...]  # traffic indices to plan around as obstacles (stopped vessels)
    release: bool = False  # a success ends a hold
    hold_on_failure: str | None = None  # a failure starts a hold, for this reason


@dataclass(frozen=True)
class _Turn:
    direction: int  # +1 to port, -1 to starboard
    spot: np.ndarray  # where the turn began: the boat stops there


class Supervisor:
    """The mode machine of one docking run (see the module docstring).

    Parameters
    ----------
    scenario : the run's scenario (vessel, berth).
    config : ``autoberth.mpc.MpcConfig``.
    route : the first planned route.
    """

    def __init__(self, scenario: Scenario, config, route: Route):
        self.scenario, self.config = scenario, config
        v, sizes = scenario.vessel, config.sizes
        self.dt = sizes.dt
        self.lookahead = max(v.cruise_speed * sizes.horizon * sizes.dt, 2.0)
        # astern the boat is slower: a target one cruise-horizon back would be out of reach, and
        # an unreachable target pins the plan to its bounds (PANOC's slowest steps)
        self.astern_lookahead = max(min(v.cruise_speed, abs(v.surge[0])) * sizes.horizon * sizes.dt, 2.0)
        self.approach = config.final_approach * self.lookahead
        self.base_weights = weights_vector(**config.full_weights())
        self.log: list[dict] = []
        self.replans = 0
        self.turn_backs = 0
        self.time_held = 0.0
        self._hold_pose: np.ndarray | None = None
        self._turn: _Turn | None = None
        self._turn_since = -np.inf  # when the current (or last) turn back began
        self._last_replan = -np.inf
        self._blocked_since: float | None = None
        self._avoided: tuple[int, ...] = ()  # traffic the current route plans around
        self._reported: Mode | None = None
        self._set_route(route)

    # -- state ------------------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        if self._hold_pose is not None:
            return Mode.HOLD
        if self._turn is not None:
            return Mode.TURN
        if self.route.astern:
            return Mode.ASTERN if self.staged else Mode.STAGING
        return Mode.APPROACH if self._remaining() <= self.approach else Mode.TRANSIT

    @property
    def turn_direction(self) -> int:
        """+1 turning to port, -1 to starboard, 0 not turning."""
        return 0 if self._turn is None else self._turn.direction

    def _set_route(self, route: Route) -> None:
        self.route, self.s, self.staged = route, 0.0, not route.astern

    def _remaining(self) -> float:
        """m of path left to the end of the current leg (the staging point or the berth)."""
        s_end = self.route.tracker.length if self.staged else self.route.s_stage
        return max(s_end - self.s, 0.0)

    def note(self, t: float, event: str, detail: str) -> None:
        self.log.append({"t": float(t), "event": event, "detail": detail})

    # -- targets ----------------------------------------------------------------------------
    def targets(self, snap: Snapshot) -> Targets:
        """Advance along the path, start or end a turn back, and give this step's targets."""
        if self._hold_pose is not None:
            self.time_held += self.dt
        self.s = self.route.tracker.project(snap.eta[:2], s_hint=self.s)
        self._check_heading(snap.eta, snap.t)
        if self._hold_pose is not None:
            eta_f, nu_ref, weights = self._hold_targets(snap.eta)
        elif self._turn is not None:
            eta_f, nu_ref, weights = self._turn_targets(snap.eta)
        else:
            eta_f, nu_ref, weights = self._path_targets(snap.eta)
        mode = self.mode
        if mode != self._reported:
            if self._reported is not None:
                self.note(snap.t, "mode", f"{self._reported} -> {mode}")
            self._reported = mode
        return Targets(mode=mode, eta_f=eta_f, nu_ref=nu_ref, weights=weights, route=self.route,
                       s=self.s)

    def _hold_targets(self, eta):
        """Stop and keep station where the hold began."""
        hp = self._hold_pose
        return (np.array([hp[0], hp[1], eta[2] + wrap(hp[2] - eta[2])]), np.zeros(3),
                self._weights())

    def _turn_targets(self, eta):
        """Stop where the turn began and turn, aiming 90 degrees ahead of the bow (so that the
        turn ends before it overshoots)."""
        psi_f = eta[2] + self._turn.direction * math.pi / 2
        return np.array([*self._turn.spot, psi_f]), np.zeros(3), self._weights()

    def _weights(self, **changes: float) -> np.ndarray:
        w = dict(zip(WEIGHT_NAMES, self.base_weights))
        w.update(changes)
        return weights_vector(**w)

    def _path_targets(self, eta):
        """A point one cruise-horizon ahead on the path, becoming the end of the leg; the end
        heading ramps in over the final approach; the surge reference slows to zero."""
        v, goal, tr = self.scenario.vessel, np.asarray(self.scenario.goal.pose, float), self.route.tracker
        if not self.staged:
            err = float(np.hypot(*(eta[:2] - tr.point_at(self.route.s_stage))))
            if err < 2.0 and abs(wrap(eta[2] - goal[2])) < math.radians(20):
                self.staged = True
        backing = self.route.astern and self.staged
        end_xy = goal[:2] if self.staged else tr.point_at(self.route.s_stage)
        remaining = self._remaining()
        reach = self.astern_lookahead if backing else self.lookahead
        xy = tr.point_at(self.s + reach) if remaining > reach else end_xy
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
        in_transit = self._remaining() > self.approach and not (self.route.astern and self.staged)
        retry_ok = t - self._turn_since >= 2 * cfg.turn_back_timeout
        if in_transit and retry_ok and self._hold_pose is None and abs(off) > math.radians(cfg.turn_back_deg):
            self._turn = _Turn(direction=1 if off >= 0 else -1, spot=np.array(eta[:2], float))
            self.turn_backs += 1
            self._turn_since = t
            self.note(t, "turn_back", f"heading {math.degrees(abs(off)):.0f}° off the path: stop and "
                                      f"turn to {'port' if self._turn.direction > 0 else 'starboard'}")

    # -- re-planning ------------------------------------------------------------------------
    def replan_request(self, snap: Snapshot, map_changed: bool) -> ReplanRequest | None:
        """Whether to plan again now: the map changed, a stopped vessel blocks the path ahead,
        the boat drifted off it, or a vessel planned around has left; while holding, a retry
        every ``hold_retry`` s. Rate-limited to one per ``replan_min_interval`` s."""
        cfg, t, traffic = self.config, snap.t, snap.traffic
        stopped = tuple(self._stopped(traffic))
        if map_changed:
            return ReplanRequest("the harbor changed", stopped, release=True,
                                 hold_on_failure="no path after the harbor changed")
        if self._hold_pose is not None:
            if t - self._last_replan >= cfg.hold_retry:
                return ReplanRequest("retry while holding", stopped, release=True)
            return None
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
                                 hold_on_failure=f"every way blocked ({names})")
        self._blocked_since = None
        off = float(np.hypot(*(snap.eta[:2] - self.route.tracker.point_at(self.s))))
        if off > cfg.drift_limit:
            return ReplanRequest(f"drifted {off:.1f} m off the path", stopped)
        if self._avoided and not any(i in stopped for i in self._avoided):
            return ReplanRequest("the way cleared", stopped)
        return None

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
        self._set_route(route)
        self._avoided = request.avoid
        self.replans += 1
        self.note(t, "replan", f"{request.reason}; new path {route.tracker.length:.1f} m")
        if request.release and self._hold_pose is not None:
            self._hold_pose = None
            self.note(t, "resume", "a path exists again")

    def _hold(self, snap: Snapshot, why: str) -> None:
        """Hold where a stop within the deceleration limit ends, so that the MPC's stop is as
        gentle as the controlled stop (u^2 / 2a ahead along the heading)."""
        if self._hold_pose is not None:
            return
        eta, u = snap.eta, float(snap.nu[0])
        d = math.copysign(u * u / (2 * self.config.stop_decel[0]), u)
        self._hold_pose = eta + np.array([d * math.cos(eta[2]), d * math.sin(eta[2]), 0.0])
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
