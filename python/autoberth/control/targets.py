"""What each MPC step aims at: :class:`Targets`, and the pure per-mode target functions.

Each function takes the route, the boat's place on it and the step's :class:`Situation` and
returns an :class:`Aim` (terminal pose, velocity reference, weights, the point the window is
pulled towards, and whether the boat is now lined up for its leg); none keeps state.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from shapely.geometry import LineString

from ..ocp import WEIGHT_NAMES, weights_vector
from ..scenario import Scenario, Vessel
from .config import SupervisorConfig
from .route import Mode, Route
from .rules import wrap

__all__ = ["Aim", "Reach", "Targets", "astern_phase", "hold_aim", "path_aim", "remaining", "turn_aim"]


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
    # (keeping clear of an overtaking vessel: traffic.KeepClear)


@dataclass(frozen=True, eq=False)
class Aim:
    """One step's aim, before the traffic rules and the speed cap."""

    eta_f: np.ndarray
    nu_ref: np.ndarray
    weights: np.ndarray
    point: np.ndarray | None = None  # Targets.point
    staged: bool = False  # lined up for the leg into the berth (the staging point reached)


@dataclass(frozen=True, eq=False)
class Reach:
    """The per-run constants the targets are shaped by."""

    vessel: Vessel
    goal: np.ndarray  # (3,) the berth pose
    lookahead: float  # m: one cruise-horizon ahead
    astern_lookahead: float  # m: one horizon astern (slower: a target out of reach pins the plan)
    approach: float  # m: the final approach, where the berth heading rules
    horizon_time: float  # s
    base_weights: np.ndarray
    transit_psi_weight: float  # Q_psi in transit (MpcConfig's)
    point_weight: float  # Q_CTE when the window is one point (MpcConfig's)
    leg_psi_weight: float  # Q_psi,k on a leg and in the staging turn (MpcConfig's)
    cfg: SupervisorConfig

    @classmethod
    def of(cls, scenario: Scenario, config, cfg: SupervisorConfig) -> Reach:
        v, sizes = scenario.vessel, config.sizes
        lookahead = max(v.cruise_speed * sizes.horizon * sizes.dt, cfg.min_lookahead)
        astern = max(min(v.cruise_speed, abs(v.surge[0])) * sizes.horizon * sizes.dt, cfg.min_lookahead)
        return cls(vessel=v, goal=np.asarray(scenario.goal.pose, float), lookahead=lookahead,
                   astern_lookahead=astern, approach=cfg.final_approach * lookahead,
                   horizon_time=sizes.horizon * sizes.dt,
                   base_weights=weights_vector(**config.full_weights()),
                   transit_psi_weight=config.transit_psi_weight, point_weight=config.point_weight,
                   leg_psi_weight=config.leg_psi_weight, cfg=cfg)

    def weights(self, **changes: float) -> np.ndarray:
        w = dict(zip(WEIGHT_NAMES, self.base_weights))
        w.update(changes)
        return weights_vector(**w)

    @property
    def berth_psi_weight(self) -> float:
        return float(self.base_weights[WEIGHT_NAMES.index("terminal_psi")])

    def braking_speed(self, distance: float) -> float:
        """m/s: the speed from which a constant ``SupervisorConfig.approach_decel`` deceleration stops
        in ``distance`` m, so the reference reaches zero at the point in finite time instead of
        creeping up to it."""
        return math.sqrt(2.0 * self.cfg.approach_decel * max(distance, 0.0))

    def reach_now(self, cap: float) -> float:
        """m the boat can cover over one horizon at ``reach_share`` of this step's speed cap: a
        terminal target beyond it pins the plan to its bounds, where PANOC converges slowest."""
        return max(self.cfg.reach_share * cap * self.horizon_time, self.cfg.min_lookahead)


def remaining(route, s: float, staged: bool) -> float:
    """m of path left to the end of the current leg (the staging point or the berth)."""
    s_end = route.tracker.length if staged else route.s_stage
    return max(s_end - s, 0.0)


def hold_aim(r: Reach, eta, hold_pose) -> Aim:
    """Stop and keep station where the hold began."""
    return Aim(np.array([hold_pose[0], hold_pose[1], eta[2] + wrap(hold_pose[2] - eta[2])]), np.zeros(3),
               r.weights())


def turn_aim(r: Reach, eta, spot, direction: int) -> Aim:
    """Stop where the turn began and turn, aiming ``turn_step`` ahead of the bow (so that the
    turn ends before it overshoots)."""
    psi_f = eta[2] + direction * r.cfg.turn_step
    return Aim(np.array([*spot, psi_f]), np.zeros(3), r.weights())


def path_aim(r: Reach, route, s: float, staged: bool, eta, cap: float, free, phase: str = "") -> Aim:
    """Along the route: a planned approach (:func:`_leg_aim`), or the direct route: a point one
    cruise-horizon ahead on the path, becoming the end of the leg; the end heading ramps in over
    the final approach; the surge reference slows to zero. ``cap``: the step's speed cap;
    ``free``: the free water the target must be visible in (None: no map); ``phase``: the
    :func:`astern_phase` on a route that turns round before its staging point."""
    if route.staged_leg:
        return _leg_aim(r, route, s, staged, eta, cap, free, phase)
    v, goal, tr = r.vessel, r.goal, route.tracker
    if not staged:
        err = float(np.hypot(*(eta[:2] - tr.point_at(route.s_stage))))
        staged = err < r.cfg.direct_staged_distance and abs(wrap(eta[2] - goal[2])) < r.cfg.direct_staged_heading
    backing = route.astern and staged
    end_xy = goal[:2] if staged else tr.point_at(route.s_stage)
    left = remaining(route, s, staged)
    reach = min(r.astern_lookahead if backing else r.lookahead, r.reach_now(cap))
    xy = _visible_ahead(tr, s, eta, reach, free, r.cfg) if left > reach else end_xy
    psi_f = goal[2] if left <= r.approach or backing else tr.heading_at(s + r.lookahead)
    alpha = float(np.clip((r.approach - left) / (r.approach - r.lookahead + 1e-9), 0.0, 1.0))
    if backing:
        alpha = 1.0
    psi_f = eta[2] + wrap(psi_f - eta[2])  # within pi of the heading: 2(1 - cos) and the solver agree
    transit_w = r.transit_psi_weight
    w_psi = transit_w + alpha * (r.berth_psi_weight - transit_w)
    ref_u = v.cruise_speed * float(np.clip(left / r.lookahead, 0.0, 1.0))
    if backing:
        ref_u = -min(ref_u, abs(v.surge[0]))
    return Aim(np.array([xy[0], xy[1], psi_f]), np.array([ref_u, 0.0, 0.0]), r.weights(terminal_psi=w_psi),
               staged=staged)


def _leg_aim(r: Reach, route, s: float, staged: bool, eta, cap: float, free, phase: str) -> Aim:
    """A planned approach: the path to the staging point, the turn there, then the leg.

    On the path the target runs one cruise-horizon ahead with the path's heading. Within
    ``stage_zone`` m of the staging point the boat stops there and turns, by at most
    ``turn_step`` of target at a time in the approach's checked direction. On a route that turns
    round before the staging point (``phase``, :func:`astern_phase`), it stops at the turn point
    and turns there the same way, then backs along the path to the staging point. Once lined up
    it follows the leg: the berth heading at full weight, the velocity reference along the
    leg's direction of travel, slowing to zero at the berth.
    """
    ap, tr, goal, cfg = route.approach, route.tracker, r.goal, r.cfg
    if not staged:
        err = float(np.hypot(*(eta[:2] - ap.staging[:2])))
        staged = err < cfg.leg_staged_distance and abs(wrap(eta[2] - goal[2])) < cfg.leg_staged_heading
    if staged:
        return _on_leg(r, route, s, eta, cap)
    left = remaining(route, s, staged)
    # a bow leg that the path already arrives lined up with needs no stop at the staging
    # point; a stern or sideways leg starts from rest
    aligned = ap.kind == "bow" and abs(ap.turn) < cfg.aligned_turn and not route.turns_round
    if phase == "turning" and left > cfg.stage_zone:
        spot = tr.point_at(route.s_astern)
        return _turn_on_spot(r, eta, spot, route.astern_heading(route.s_astern), route.astern_turn)
    if not (left > cfg.stage_zone or (aligned and left > cfg.aligned_through)):
        return _staging_turn(r, route, eta)
    if phase == "backing":
        return _backing(r, route, s, eta, cap, free, left)
    return _to_stage(r, route, s, eta, cap, free, aligned, left)


def _to_stage(r: Reach, route, s: float, eta, cap: float, free, aligned: bool, left: float) -> Aim:
    """The path to the staging point (or to the point where the boat turns round), ``left`` m
    from it; no stop when the path arrives lined up with a bow leg (``aligned``)."""
    v, ap, tr, goal, cfg = r.vessel, route.approach, route.tracker, r.goal, r.cfg
    s_end = min(route.s_stage, route.s_astern)
    left_end = max(s_end - s, 0.0)
    reach = min(r.lookahead, r.reach_now(cap))
    end_xy = ap.staging[:2] if s_end >= route.s_stage else tr.point_at(s_end)
    xy = _visible_ahead(tr, s, eta, reach, free, cfg, s_end) if left_end > reach else end_xy
    to_go = tr.remaining(s) if aligned else left_end
    ref_u = min(v.cruise_speed, r.braking_speed(to_go))
    psi = tr.heading_at(min(s + r.lookahead, s_end - 1e-6))
    weights = {"terminal_psi": r.transit_psi_weight}
    if aligned and left <= r.approach and _lined_up_to_stage(route, s, goal[2], cfg):
        psi = goal[2]
        weights = {"terminal_psi": r.berth_psi_weight, "stage_psi": r.leg_psi_weight}
    return Aim(np.array([xy[0], xy[1], eta[2] + wrap(psi - eta[2])]), np.array([ref_u, 0.0, 0.0]),
               r.weights(**weights))


def _lined_up_to_stage(route, s: float, psi: float, cfg: SupervisorConfig) -> bool:
    """Whether the path from ``s`` to the staging point runs within ``lined_up_heading`` of
    ``psi`` (no corner left on it: the berth heading may take over)."""
    tr, s_stage = route.tracker, route.s_stage
    samples = np.append(np.arange(s, s_stage, cfg.lined_up_step), s_stage - 1e-6)
    return all(abs(wrap(tr.heading_at(float(si)) - psi)) <= cfg.lined_up_heading for si in samples)


def _staging_turn(r: Reach, route, eta) -> Aim:
    """At the staging point: stop there and turn to the berth heading."""
    ap = route.approach
    return _turn_on_spot(r, eta, ap.staging[:2], r.goal[2], ap.turn)


def _turn_on_spot(r: Reach, eta, spot, psi, way: float) -> Aim:
    """Stop at ``spot`` and turn to heading ``psi`` the checked way round (the sign of ``way``,
    once more than ``turn_way`` from it the short way), by at most ``turn_step`` of target at
    a time."""
    cfg = r.cfg
    left = wrap(psi - eta[2])
    if way != 0 and np.sign(left) != np.sign(way) and abs(left) > cfg.turn_way:
        left += math.copysign(2 * math.pi, way)
    if float(np.hypot(*(eta[:2] - spot))) > cfg.pivot_tolerance:
        left = 0.0  # the footprint was checked at the spot: get there, then turn
    psi_f = eta[2] + float(np.clip(left, -cfg.turn_step, cfg.turn_step))
    return Aim(np.array([spot[0], spot[1], psi_f]), np.zeros(3),
               r.weights(terminal_psi=r.berth_psi_weight, cte=r.point_weight,
                         stage_psi=r.leg_psi_weight), point=np.asarray(spot, float)[:2])


def astern_phase(route, s: float, eta, cfg: SupervisorConfig, was: str = "") -> str:
    """Where the boat is on a route that turns round before its staging point
    (``Route.s_astern``): "" before the turn point (and on every other route), "turning" at it
    until the heading is within ``round_heading`` of the path's heading reversed, then
    "backing": sailing the path astern to the staging point (also once ``round_committed`` m past
    the turn point, whatever the heading). ``was``: the phase of the step before; backing is
    kept (the heading target follows the path's bends, which the heading may lag)."""
    if not route.turns_round or (s < route.s_astern - cfg.stage_zone and was != "backing"):
        return ""
    if was == "backing" or s > route.s_astern + cfg.round_committed:
        return "backing"
    off = abs(wrap(eta[2] - route.astern_heading(s)))
    return "backing" if off < cfg.round_heading else "turning"


def _backing(r: Reach, route, s: float, eta, cap: float, free, left: float) -> Aim:
    """Sailing the path astern to the staging point, after turning round on it: the target one
    astern horizon back along the path with the path's heading reversed, held at the berth's
    heading weight (the boat must not turn to sail it ahead), braking to a stop at the point."""
    v, tr, cfg = r.vessel, route.tracker, r.cfg
    reach = min(r.astern_lookahead, r.reach_now(cap))
    xy = _visible_ahead(tr, s, eta, reach, free, cfg, route.s_stage) if left > reach else tr.point_at(route.s_stage)
    psi = route.astern_heading(min(s + reach, route.s_stage - 1e-6))
    ref_u = -min(abs(v.surge[0]), v.cruise_speed, r.braking_speed(left))
    return Aim(np.array([xy[0], xy[1], eta[2] + wrap(psi - eta[2])]), np.array([ref_u, 0.0, 0.0]),
               r.weights(terminal_psi=r.berth_psi_weight, stage_psi=r.leg_psi_weight))


def _on_leg(r: Reach, route, s: float, eta, cap: float) -> Aim:
    """Targets on the approach leg (see :func:`_leg_aim`)."""
    v, ap, tr, goal, cfg = r.vessel, route.approach, route.tracker, r.goal, r.cfg
    to_go = tr.remaining(s)
    speed = abs(v.surge[0]) if ap.kind == "stern" else v.cruise_speed
    if ap.kind == "side":
        speed = min(abs(v.sway[0]), abs(v.sway[1]))
    # a target within reach at this step's speed cap (an unreachable one pins the plan to
    # its bounds, and invites turning the boat to use surge instead of sway)
    speed = min(speed, cap if ap.kind != "side" else cfg.side_cap_share * cap)
    reach = max(cfg.leg_reach_share * speed * r.horizon_time, cfg.leg_min_reach)
    xy = tr.point_at(s + reach) if to_go > reach else goal[:2]
    # along the leg, signed: past the berth the reference turns round
    leg = goal[:2] - ap.staging[:2]
    ahead = float(np.dot(goal[:2] - eta[:2], leg / max(np.linalg.norm(leg), 1e-9)))
    ref = math.copysign(min(speed, r.braking_speed(abs(ahead))), ahead)
    weights = {"terminal_psi": r.berth_psi_weight, "stage_psi": r.leg_psi_weight}
    point = None
    if to_go <= cfg.point_zone:
        point = goal[:2]
        weights["cte"] = r.point_weight
    return Aim(np.array([xy[0], xy[1], eta[2] + wrap(goal[2] - eta[2])]), ap.travel * ref,
               r.weights(**weights), point=point, staged=True)


def _visible_ahead(tr, s: float, eta, reach: float, free, cfg: SupervisorConfig,
                   s_end: float | None = None) -> np.ndarray:
    """The terminal target: the point ``reach`` m ahead on the path, or, when the straight
    line to it leaves the ``free`` water (the path turns round a pier corner), the farthest
    point ahead that the boat can see. A target behind a corner pulls the plan into the corner,
    against the obstacle terms: the solver's slowest steps."""
    s_end = tr.length if s_end is None else s_end
    s_far = min(s + reach, s_end)
    here = np.asarray(eta[:2], float)
    if free is None or _sees(free, here, tr.point_at(s_far)):
        return tr.point_at(s_far)
    lo, hi = s, s_far  # lo visible (the path point abeam), hi not
    for _ in range(cfg.sight_bisections):
        mid = 0.5 * (lo + hi)
        if _sees(free, here, tr.point_at(mid)):
            lo = mid
        else:
            hi = mid
    return tr.point_at(max(lo, min(s + cfg.sight_min_ahead, s_far)))


def _sees(free, a, b) -> bool:
    if np.allclose(a, b):
        return True
    return bool(free.covers(LineString([a, b])))
