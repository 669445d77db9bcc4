"""The supervisor: the controller's mode, and the targets each MPC step is given.

It turns a world snapshot into immutable :class:`Targets` (terminal pose, velocity reference,
weights, the path position) and decides when the path must be planned again; it never plans
and never touches the parameter vector. Every mode change and every decision is an event
(``{"t", "event", "detail"}``) in :attr:`Supervisor.log`.

:class:`Supervisor` is the mode machine only. Each step it takes one frozen
:class:`~autoberth.control.situation.Situation` from the owner of the harbor in force
(:class:`~autoberth.control.situation.Waters`); the rules are small classes
(:mod:`autoberth.control.rules`: speed caps, progress, turn back, re-plan policy;
:mod:`autoberth.control.traffic`: give way, keep clear); the per-mode targets are pure functions
(:mod:`autoberth.control.targets`); every threshold of theirs is a field of
:class:`~autoberth.control.config.SupervisorConfig`.

Modes (:class:`Mode`):

- ``transit``: follow the path, the terminal target one cruise-horizon ahead on it;
- ``staging``: near the approach's staging point (:mod:`autoberth.planning.approach`): slow down, stop
  there and turn to the berth heading, in the direction whose footprint was checked clear;
- ``approach``: the leg into the berth bow first (or, on the direct fallback route, the final
  approach where the berth heading ramps in and the surge reference slows to zero);
- ``astern``: the leg into the berth stern first; or, on a route that turns round before its
  staging point (``Route.s_astern``: no room to turn there), the path astern to it, after a stop
  and a turn on the spot at the turn point (``staging``);
- ``sideways``: the leg into the berth crabbing sideways;
- ``turn``: pointing back along the path after a hard dodge: stop and turn on the spot;
- ``hold``: no path (boxed in): stop within the deceleration limit and keep station.

Progress is supervised: no progress towards the berth for ``SupervisorConfig.stuck_time`` s (by
``stuck_distance`` metres of route, a heading error counting L/2 metres per radian) asks for a
re-plan from where the boat is with another approach; after ``max_stuck`` of them, or a hold
longer than ``boxed_in_after``, :attr:`Supervisor.verdict` ends the run (``stuck``,
``boxed_in``). Each step's speed caps (:class:`~autoberth.control.rules.SpeedCaps`) keep the boat under the
harbor's speed limit, slow near obstacles and at berthing speed in the last metres. With
``MpcConfig.give_way`` (a dynamic boat) it stops short of a vessel crossing the path ahead that
will be there when the boat gets there, and waits for it to pass (:class:`~autoberth.control.traffic.GiveWay`).
"""
from __future__ import annotations

import math

import numpy as np

from ..scenario import Scenario
from ..sim.world import Snapshot
from .config import SupervisorConfig
from .route import Mode, Route
from .rules import Progress, ReplanPolicy, ReplanRequest, SpeedCaps, TurnBack, wrap
from .situation import Situation, Waters, stopped_vessels
from .targets import Aim, Reach, Targets, astern_phase, hold_aim, path_aim, remaining, turn_aim
from .traffic import GiveWay, KeepClear, stop_short

__all__ = ["Mode", "ReplanRequest", "Route", "Supervisor", "SupervisorConfig", "Targets"]

_LEG_MODE = {"bow": "approach", "stern": "astern", "side": "sideways"}
# the modes in which the boat turns near what is beside it (staging: the last stretch to the
# staging point and the turn there; a turn back): there a lagging boat's slow zone bounds its
# whole speed (rules.SpeedCaps)
_TURNING = (Mode.STAGING, Mode.TURN)


class Supervisor:
    """The mode machine of one docking run (see the module docstring).

    Parameters
    ----------
    scenario : the run's scenario (vessel, berth).
    config : ``autoberth.control.mpc.MpcConfig``.
    route : the first planned route.
    vessel_axes : callable, a ``Traffic`` -> the semi-axes of its ellipse as the MPC sees it
        (``problem.ProblemSpec.mpc_axes``); needed for ``config.give_way``.
    waters : the owner of the harbor in force (:class:`~autoberth.control.situation.Waters`),
        shared with the controller; default: the supervisor's own.
    thresholds : the rules' thresholds (default ``config.supervisor``).
    """

    def __init__(self, scenario: Scenario, config, route: Route, vessel_axes=None,
                 waters: Waters | None = None, thresholds: SupervisorConfig | None = None):
        if config.give_way and vessel_axes is None:
            raise ValueError("MpcConfig.give_way needs vessel_axes (ProblemSpec.mpc_axes)")
        self.scenario, self.config = scenario, config
        self.cfg = cfg = thresholds if thresholds is not None else config.supervisor
        self.dt = config.sizes.dt
        self.reach = Reach.of(scenario, config, cfg)
        self.log: list[dict] = []
        self.waters = waters if waters is not None else Waters(scenario, config.stopped_speed)
        self.caps = SpeedCaps(scenario, config)
        self.progress = Progress(scenario, cfg, self.note)
        self.turn_back = TurnBack(scenario, cfg, self.note)
        self.replan = ReplanPolicy(scenario, cfg)
        self.crossing = GiveWay(scenario, config, cfg, vessel_axes, self.note)
        self.keep_clear = KeepClear(scenario, config, cfg, vessel_axes, self.note, self.reach.lookahead)
        self.replans, self.time_held = 0, 0.0
        self._hold_pose: np.ndarray | None = None
        self._hold_since: float | None = None
        self._reported: Mode | None = None
        self.lane_offset = 0.0  # m: the lane this step keeps (traffic.KeepClear)
        self._set_route(route)

    # -- state ------------------------------------------------------------------------------
    @property
    def mode(self) -> Mode:
        if self._hold_pose is not None:
            return Mode.HOLD
        if self.turn_back.turn is not None:
            return Mode.TURN
        route, near = self.route, self._remaining() <= self.reach.approach
        if route.staged_leg:
            if self.staged:
                return Mode(_LEG_MODE[route.kind])
            if self._phase == "backing" and not near:
                return Mode.ASTERN  # turned round on the path: backing to the staging point
            return Mode.STAGING if near or self._phase == "turning" else Mode.TRANSIT
        if route.astern:
            return Mode.ASTERN if self.staged else Mode.STAGING
        return Mode.APPROACH if near else Mode.TRANSIT

    @property
    def verdict(self) -> str | None:
        """Set when the run cannot dock: "stuck", "boxed_in"."""
        return self.progress.verdict

    @property
    def turn_backs(self) -> int:
        return self.turn_back.count

    @property
    def turn_direction(self) -> int:
        """+1 turning to port, -1 to starboard, 0 not turning."""
        turn = self.turn_back.turn
        return 0 if turn is None else turn.direction

    def _set_route(self, route: Route, staged: bool | None = None) -> None:
        self.route, self.s = route, 0.0
        self._phase = ""  # targets.astern_phase on a route that turns round before its staging point
        self.staged = (not route.astern and not route.staged_leg) if staged is None else staged
        self.progress.restart()

    def _remaining(self) -> float:
        return remaining(self.route, self.s, self.staged)

    def note(self, t: float, event: str, detail: str) -> None:
        self.log.append({"t": float(t), "event": event, "detail": detail})

    def situation(self, snap: Snapshot) -> Situation:
        """This step's :class:`Situation` (its speed cap for the mode the step begins in)."""
        return self.waters.situation(snap, self.caps, closing_only=self.mode not in _TURNING,
                                     padding=self.route.padding)

    def speed_cap(self, snap: Snapshot) -> float:
        """m/s: the bound on |u|, |v| and their norm at ``snap`` (:class:`rules.SpeedCaps`)."""
        return self.situation(snap).speed_cap

    # -- targets ----------------------------------------------------------------------------
    def targets(self, snap: Snapshot) -> Targets:
        """Advance along the path, start or end a turn back, and give this step's targets."""
        if self._hold_pose is not None:
            self.time_held += self.dt
        sit = self.situation(snap)  # before the targets: a leg's target stays within its reach
        tr = self.route.tracker
        self.s = tr.project(snap.eta[:2], s_hint=self.s)
        self._phase = "" if self.staged else astern_phase(self.route, self.s, snap.eta, self.cfg, self._phase)
        s_stop = self.crossing.stop_at(sit, tr, self.s) if self.config.give_way else None
        self._check_heading(sit)
        aim = self._aim(sit)
        mode = self.mode
        eta_f, nu_ref, surge_max = aim.eta_f, aim.nu_ref, math.inf
        if s_stop is not None and mode in (Mode.TRANSIT, Mode.STAGING):
            decel = self.cfg.give_way_decel_share * self.config.stop_decel[0]
            eta_f, nu_ref, surge_max = stop_short(tr, self.s, eta_f, nu_ref, s_stop, decel)
        lane, eta_f = self._lane(sit, mode, eta_f)
        yielding = surge_max < self.scenario.vessel.cruise_speed  # waiting is not being stuck
        if mode != self._reported:
            if self._reported is not None:
                self.note(snap.t, "mode", f"{self._reported} -> {mode}")
            self._reported = mode
        self.progress.watch(sit.t, sit.eta, self.to_go(sit.eta), hold_since=self._hold_since,
                            holding=self._hold_pose is not None, yielding=yielding, mode=mode,
                            approach=self.route.approach, harbor=sit.harbor)
        cap = sit.speed_cap if mode is not Mode.HOLD else math.inf
        if mode is not Mode.HOLD:
            nu_ref = np.array([float(np.clip(nu_ref[0], -cap, cap)), float(np.clip(nu_ref[1], -cap, cap)),
                               nu_ref[2]])
        return Targets(mode=mode, eta_f=eta_f, nu_ref=nu_ref, weights=aim.weights, route=self.route,
                       s=self.s, speed_cap=cap, point=aim.point, surge_max=surge_max, lane_offset=lane)

    def _aim(self, sit: Situation) -> Aim:
        """The mode's aim (``targets``); on the route, the boat may line up for its leg."""
        if self._hold_pose is not None:
            return hold_aim(self.reach, sit.eta, self._hold_pose)
        turn = self.turn_back.turn
        if turn is not None:
            return turn_aim(self.reach, sit.eta, turn.spot, turn.direction)
        aim = path_aim(self.reach, self.route, self.s, self.staged, sit.eta, sit.speed_cap, sit.free, self._phase)
        self.staged = aim.staged
        return aim

    def _check_heading(self, sit: Situation) -> None:
        """Start or end a turn back towards the path (transit only, never while holding)."""
        off = wrap(self.route.tracker.heading_at(self.s) - sit.eta[2])
        in_transit = self._remaining() > self.reach.approach and not self._phase and not (
            self.staged and (self.route.astern or self.route.staged_leg))
        self.turn_back.check(sit.t, sit.eta, off, in_transit=in_transit, holding=self._hold_pose is not None,
                             harbor=sit.harbor)

    def _lane(self, sit: Situation, mode: Mode, eta_f: np.ndarray) -> tuple[float, np.ndarray]:
        """This step's lane offset (:class:`traffic.KeepClear`; transit with ``give_way`` only)
        and the terminal target moved over by it."""
        tr = self.route.tracker
        lane = 0.0
        if self.config.give_way and mode is Mode.TRANSIT:
            lane = self.keep_clear.offset(sit, tr, self.s, self._remaining() - self.reach.approach)
        self.lane_offset = lane
        if lane:
            eta_f = np.array([*(eta_f[:2] + lane * tr.normal_at(tr.project(eta_f[:2], s_hint=self.s))), eta_f[2]])
        return lane, eta_f

    def to_go(self, eta) -> float:
        """m still to go: route left to the berth, plus the heading error at L/2 per radian
        while the boat is lined up for the leg (staging turn, leg)."""
        left = self.route.tracker.remaining(self.s)
        if self._phase == "turning":  # turning round on the path: the turn is progress
            left += abs(wrap(eta[2] - self.route.astern_heading(self.s))) * self.scenario.vessel.length / 2
        elif self.staged or self._remaining() < self.cfg.heading_counts_within:
            left += abs(wrap(eta[2] - self.scenario.goal.pose[2])) * self.scenario.vessel.length / 2
        return left

    # -- re-planning ------------------------------------------------------------------------
    def replan_request(self, snap: Snapshot, map_changed: bool) -> ReplanRequest | None:
        """Whether to plan again now (:class:`rules.ReplanPolicy`)."""
        self.waters.take(snap)
        return self.replan.request(snap.t, snap.eta, snap.traffic,
                                   stopped_vessels(snap.traffic, self.config.stopped_speed),
                                   map_changed=map_changed, holding=self._hold_pose is not None,
                                   progress=self.progress, tracker=self.route.tracker, s=self.s,
                                   lane=self.lane_offset)

    def replanned(self, snap: Snapshot, request: ReplanRequest, route: Route | None,
                  error: str = "") -> None:
        """Take the outcome of a requested re-plan: a new route, or None and why not."""
        t = snap.t
        self.replan.last = t
        if route is None:
            if self._hold_pose is None:  # while holding, retries fail quietly until one succeeds
                self.note(t, "no_path", f"{request.reason}: {error}")
            if request.hold_on_failure:
                self.hold(snap, request.hold_on_failure)
            return
        same = (route.approach is not None and self.route.approach is not None
                and route.approach.key == self.route.approach.key)
        if same and self.staged and self.route.staged_leg:
            self._set_route(route.leg_only(snap.eta), staged=True)  # lined up already: stay on the leg
        else:
            self._set_route(route)
        self.replan.avoided = request.avoid
        self.replans += 1
        self.note(t, "replan", f"{request.reason}; new path {route.tracker.length:.1f} m")
        if request.release and self._hold_pose is not None:
            self._hold_pose = None
            self._hold_since = None
            self.note(t, "resume", "a path exists again")

    def hold(self, snap: Snapshot, why: str) -> None:
        """Hold where a stop within the deceleration limit ends, so that the MPC's stop is as
        gentle as the controlled stop (u^2 / 2a ahead along the heading)."""
        if self._hold_pose is not None:
            return
        eta, u = snap.eta, float(snap.nu[0])
        d = math.copysign(u * u / (2 * self.config.stop_decel[0]), u)
        self._hold_pose = eta + np.array([d * math.cos(eta[2]), d * math.sin(eta[2]), 0.0])
        self._hold_since = snap.t
        self.note(snap.t, "hold", why)
