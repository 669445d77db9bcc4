"""The receding-horizon controller: culling, path window, parameters, warm start, fallbacks."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import lru_cache
from types import MappingProxyType
from typing import Mapping, Sequence

import numpy as np

from . import geometry, planner
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon

from .ocp import (BOUNDARY_ROW, HALFSPACES_PER_OBSTACLE, MOVING_SLOT, NU, STATIC_SLOT, WEIGHT_NAMES,
                  Formulation, Sizes, weights_vector)
from .scenario import Scenario, Traffic
from .solvers.base import SolveOutcome, Solver

# Tuned on the shipped scenarios (kinematic plant, default sizes); see README "Tuning".
DEFAULT_WEIGHTS = MappingProxyType({
    "obstacle": 300.0,  # Q_O, on the size-normalised polygon term (~ depth^2)
    "boundary": 300.0,  # Q_B, per m^2 outside the padded boundary
    "moving": 1000.0,  # Q_D, the ellipse term is 1 at the centre
    "cte": 0.5,  # Q_CTE, per m^2 off the path
    "nu_u": 0.5, "nu_v": 4.0, "nu_r": 4.0,  # Q_nu, pull towards the cruise reference
    "acc_u": 4.0, "acc_v": 4.0, "acc_r": 40.0,  # Q_A, per (step change)^2
    "sway_acc": 0.05,  # Q_V, per (m/s^2)^2 of sway acceleration
    "terminal_pos": 20.0,  # Q_N, per m^2
    "terminal_psi": 200.0,  # Q_psi, on 2(1 - cos dpsi), at the berth
})


@dataclass(frozen=True)
class MpcConfig:
    """Controller settings (the solver's own settings live with the solver)."""

    sizes: Sizes = field(default_factory=Sizes)
    weights: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))
    transit_psi_weight: float = 5.0  # Q_psi while transiting, towards the path direction
    final_approach: float = 2.0  # horizons' worth of cruise distance in which the berth heading rules
    docked_speed: float = 0.2  # m/s: docked only when also slower than this
    docked_yaw_rate: float = 0.05  # rad/s
    reach_margin: float = 10.0  # m beyond the horizon's reach that obstacles stay in their slots
    stop_decel: tuple[float, float, float] = (0.4, 0.25, 0.15)  # m/s^2, m/s^2, rad/s^2
    replan_min_interval: float = 5.0  # s between re-plans (rate limit), map changes excepted
    blocked_persist: float = 2.0  # s a stopped vessel must block the path before a re-plan
    blocked_lookahead: float = 60.0  # m of path ahead checked for blocking vessels
    stopped_speed: float = 0.2  # m/s: a vessel slower than this counts as stopped
    drift_limit: float = 8.0  # m off the path before a re-plan
    hold_retry: float = 3.0  # s between re-plan attempts while holding
    # In transit, a boat pointing more than turn_back_deg away from its path (after a hard dodge,
    # say) stops and turns on the spot until within turned_back_deg: left to itself it may run
    # the rest of the way astern and reach the berth the wrong way round.
    turn_back_deg: float = 120.0
    turned_back_deg: float = 30.0
    turn_back_timeout: float = 60.0  # s: a turn that cannot finish is given up, and not retried as long

    def __post_init__(self) -> None:
        for name in ("transit_psi_weight", "final_approach", "docked_speed", "docked_yaw_rate",
                     "reach_margin", "replan_min_interval", "blocked_persist", "blocked_lookahead",
                     "stopped_speed", "drift_limit", "hold_retry", "turn_back_deg", "turned_back_deg",
                     "turn_back_timeout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"MpcConfig.{name} must be a finite number >= 0, got {value!r}")
        if len(self.stop_decel) != 3 or not all(math.isfinite(a) and a > 0 for a in self.stop_decel):
            raise ValueError(f"MpcConfig.stop_decel must be 3 finite numbers > 0, got {self.stop_decel!r}")
        unknown = set(self.weights) - set(WEIGHT_NAMES)
        if unknown:
            raise ValueError(f"unknown MPC weights: {sorted(unknown)}")
        for name, value in self.weights.items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"MPC weight {name!r} must be a finite number >= 0, got {value!r}")


@dataclass(frozen=True)
class StepResult:
    nu: np.ndarray  # (3,) command applied over the next step
    plan: np.ndarray  # (N, 3) the plan the command came from
    outcome: SolveOutcome
    fallback: str | None  # None, "kept_warm_start", "shifted_plan" or "controlled_stop"
    params: np.ndarray  # the parameter vector of this step (for benchmarks and replay)
    warm: np.ndarray  # (N, 3) the warm start handed to the solver


def _vector(name: str, x, labels: str) -> np.ndarray:
    """3 finite numbers, or ValueError naming them, e.g. "eta must be 3 finite numbers (x, y, psi)"."""
    try:
        v = np.asarray(x, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 finite numbers ({labels}), got {x!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be 3 finite numbers ({labels}), got {v.tolist()}")
    return v


@lru_cache(maxsize=256)
def _inflated(semi_axes: tuple[float, float], padding: float) -> tuple[float, float]:
    """inflate_ellipse_axes is a grid search; a vessel's axes and the padding do not change."""
    return geometry.inflate_ellipse_axes(semi_axes, padding)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class StaticSlots:
    """Padded static obstacles in solver-slot form, built once per map."""

    def __init__(self, polygons: Sequence[np.ndarray]):
        rows, scales, centres = [], [], []
        for poly in polygons:
            a, b = geometry.halfspaces(poly)
            if len(b) == HALFSPACES_PER_OBSTACLE - 1:  # triangles repeat one edge
                a, b = np.vstack([a, a[:1]]), np.concatenate([b, b[:1]])
            if len(b) != HALFSPACES_PER_OBSTACLE:
                raise ValueError(f"MPC obstacle slots take 3 or 4 edges, got {len(b)}")
            c = np.mean(np.asarray(poly, float), axis=0)
            h = b - a @ c
            # Normalise so the term is depth^2 at the centroid (formulation.md: raw products of
            # squared hinges carry the far edges' distances, ~3e8 x depth^2 for a long pier).
            scales.append(float(np.min(h) ** 2 / np.prod(h ** 2)))
            rows.append(np.column_stack([a, b]))
            centres.append(c)
        self.rows = np.array(rows).reshape(-1, HALFSPACES_PER_OBSTACLE, 3)  # (n, 4, [a_x, a_y, b])
        self.scales = np.array(scales)
        self.polygons = [np.asarray(p, float) for p in polygons]

    def distance_bound(self, q) -> np.ndarray:
        """A lower bound on the distance from q to each polygon (<= 0 inside)."""
        if len(self.rows) == 0:
            return np.zeros(0)
        a, b = self.rows[..., :2], self.rows[..., 2]
        return np.max(np.einsum("nmk,k->nm", a, np.asarray(q, float)) - b, axis=1)

    def slots(self, idx: Sequence[int], n_slots: int) -> np.ndarray:
        out = np.zeros((n_slots, STATIC_SLOT))
        for j, i in enumerate(idx[:n_slots]):
            out[j, : 3 * HALFSPACES_PER_OBSTACLE] = self.rows[i].ravel()
            out[j, 3 * HALFSPACES_PER_OBSTACLE] = self.scales[i]
            out[j, STATIC_SLOT - 1] = 1.0
        return out


class Controller:
    """NMPC docking controller for one scenario.

    Each call to :meth:`step` culls obstacles to the nearest slots, takes the path window ahead,
    fills the parameters, solves warm-started from the shifted previous plan and returns the
    first command, falling back to the shifted plan or a controlled stop if the solve is unusable.
    """

    def __init__(self, scenario: Scenario, solver: Solver, config: MpcConfig | None = None,
                 path: np.ndarray | None = None):
        self.scenario = scenario
        self.solver = solver
        self.config = config or MpcConfig()
        self.form = Formulation(self.config.sizes)
        self.layout = self.form.layout
        v = scenario.vessel
        self.nu_min, self.nu_max = v.nu_min, v.nu_max
        self.radius = geometry.hull_radius(v.length, v.beam)
        self.padding = self.radius + scenario.harbor.safety_margin
        s = self.config.sizes
        self.horizon_time = s.horizon * s.dt
        self.lookahead = max(v.cruise_speed * self.horizon_time, 2.0)
        self.reach = max(abs(v.surge[0]), abs(v.surge[1])) * self.horizon_time + v.length / 2
        self.weights = weights_vector(**{**DEFAULT_WEIGHTS, **self.config.weights})
        self._set_map(scenario.harbor)
        if path is None:
            path = planner.plan_path(self.pmap, scenario.start[:2], scenario.goal.pose[:2])
        self._set_path(path)
        self.log: list[dict] = []  # re-plans and holds: {"t", "event", "detail"}
        self.replans = 0
        self.holding = False
        self.hold_pose: np.ndarray | None = None
        self.time_held = 0.0
        self.turning: int = 0  # while turning back: +1 to port, -1 to starboard
        self.turn_spot: np.ndarray | None = None
        self.turn_backs = 0
        self._turn_since = -np.inf  # when the current (or last) turn back began
        self._last_replan = -np.inf
        self._blocked_since: float | None = None
        self._vessel_obstacles: list[int] = []  # traffic indices the current path avoids as obstacles
        self.plan: np.ndarray | None = None
        self.plan_age = 0
        self.fallbacks = {"kept_warm_start": 0, "shifted_plan": 0, "controlled_stop": 0}
        self.failures = 0

    # -- map and path -------------------------------------------------------------------------
    def _set_map(self, harbor) -> None:
        self.harbor = harbor
        self.pmap = planner.padded_map(harbor, self.scenario.vessel)
        self.mpc_obstacles = self._mpc_obstacles()
        self.static = StaticSlots(self.mpc_obstacles)
        self.boundary_rows = self._boundary_rows()

    def _set_path(self, path) -> None:
        v = self.scenario.vessel
        self.path = np.asarray(path, float)
        self.tracker = planner.PathTracker(self.path)
        self.s = 0.0
        self.approach = self.config.final_approach * self.lookahead
        # A berth entered stern first: the goal heading opposes the path's last leg. A slip has
        # no room to turn in, so the boat first stops at a staging pose on the path, one hull
        # length before the last leg, already turned to the berth heading; then it backs in.
        # approach direction over the last hull length (the snap leg into the berth is short)
        d = self.path[-1] - self.tracker.point_at(max(self.tracker.length - v.length, 0.0))
        end_heading = math.atan2(d[1], d[0])
        self.astern = math.cos(self.scenario.goal.pose[2] - end_heading) < -0.5
        self.staged = not self.astern
        self.s_stage = self.tracker.length
        if self.astern:
            legs = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
            tail = float(np.sum(legs[-2:]))
            self.s_stage = max(self.tracker.length - tail - v.length, 0.0)

    def _mpc_obstacles(self) -> list[np.ndarray]:
        """Obstacles padded for the MPC's three circles.

        The berth lies inside the full padding (the hull is about 1 m from the pier, the circles
        reach R > B/2 sideways), so an obstacle near the goal is padded only as far as the goal's
        reference points allow; the real-hull clearance is what metrics check.
        """
        goal_pts = geometry.reference_points(self.scenario.goal.pose, self.scenario.vessel.length)
        out = []
        for obs in self.harbor.obstacles:
            poly = np.asarray(obs, float)
            shape = ShapelyPolygon(poly)
            d = min(shape.distance(Point(*q)) for q in goal_pts)
            pad = min(self.padding, max(d - 0.05, 0.0))
            out.append(geometry.pad_convex(poly, pad) if pad > 0 else geometry.orient_ccw(poly))
        return out

    def _boundary_rows(self) -> np.ndarray:
        a, b = geometry.halfspaces(self.pmap.boundary)
        return np.column_stack([a, b, np.ones(len(b))])

    # -- parameters ---------------------------------------------------------------------------
    def _targets(self, eta: np.ndarray):
        v = self.scenario.vessel
        goal = np.asarray(self.scenario.goal.pose, float)
        if self.holding:  # boxed in: stop and keep station where the hold began
            w = dict(zip(WEIGHT_NAMES, self.weights))
            hp = self.hold_pose
            return (np.array([hp[0], hp[1], eta[2] + _wrap(hp[2] - eta[2])]), np.zeros(3),
                    weights_vector(**w))
        if self.turning:  # stop where the turn began and turn, aiming 90 degrees ahead of the bow
            psi_f = eta[2] + self.turning * math.pi / 2  # (the turn ends before it overshoots)
            return (np.array([*self.turn_spot, psi_f]), np.zeros(3),
                    weights_vector(**dict(zip(WEIGHT_NAMES, self.weights))))
        if not self.staged:
            stage_xy = self.tracker.point_at(self.s_stage)
            err = float(np.hypot(*(eta[:2] - stage_xy)))
            if err < 2.0 and abs(_wrap(eta[2] - goal[2])) < math.radians(20):
                self.staged = True
        s_end = self.tracker.length if self.staged else self.s_stage
        end_xy = goal[:2] if self.staged else self.tracker.point_at(self.s_stage)
        remaining = max(s_end - self.s, 0.0)
        w = dict(zip(WEIGHT_NAMES, self.weights))
        xy = self.tracker.point_at(self.s + self.lookahead) if remaining > self.lookahead else end_xy
        if remaining <= self.approach or (self.astern and self.staged):
            psi_f = goal[2]  # the berth heading ramps in over the final approach
        else:
            psi_f = self.tracker.heading_at(self.s + self.lookahead)
        alpha = float(np.clip((self.approach - remaining) / (self.approach - self.lookahead + 1e-9), 0.0, 1.0))
        if self.astern and self.staged:
            alpha = 1.0
        # keep psi_f within pi of the current heading so 2(1 - cos) and the solver agree
        psi_f = eta[2] + _wrap(psi_f - eta[2])
        w["terminal_psi"] = self.config.transit_psi_weight + alpha * (
            w["terminal_psi"] - self.config.transit_psi_weight)
        ref_u = v.cruise_speed * float(np.clip(remaining / self.lookahead, 0.0, 1.0))
        if self.astern and self.staged:
            ref_u = -min(ref_u, abs(v.surge[0]))
        return np.array([xy[0], xy[1], psi_f]), np.array([ref_u, 0.0, 0.0]), weights_vector(**w)

    def _boundary(self, q: np.ndarray) -> np.ndarray:
        n = self.config.sizes.n_boundary
        rows = self.boundary_rows
        if len(rows) > n:  # keep the edges nearest the boat
            h = rows[:, 2] - rows[:, :2] @ q
            rows = rows[np.argsort(h)[:n]]
        out = np.zeros((n, BOUNDARY_ROW))
        out[: len(rows)] = rows
        return out

    def _moving(self, eta: np.ndarray, nu: np.ndarray, traffic: Sequence[Traffic]):
        s = self.config.sizes
        out = np.zeros((s.n_moving, MOVING_SLOT))
        out[:, 4:6] = 1.0  # off slots: unit axes keep the CasADi expression finite
        if not traffic:
            return out
        ks = np.arange(s.horizon + 1) * s.dt
        c, sn = math.cos(eta[2]), math.sin(eta[2])
        vel = np.array([c * nu[0] - sn * nu[1], sn * nu[0] + c * nu[1]])
        boat = eta[:2] + ks[:, None] * vel
        ranked = []
        for i, tr in enumerate(traffic):
            a, b = _inflated(tuple(tr.semi_axes), self.padding)
            centre = np.asarray(tr.center, float)  # a snapshot: the position now
            track = centre + ks[:, None] * np.asarray(tr.velocity)
            approach = float(np.min(np.linalg.norm(boat - track, axis=1))) - max(a, b)
            if approach < self.reach:
                ranked.append((approach, i, centre, a, b))
        ranked.sort(key=lambda r: r[0])
        for j, (_, i, centre, a, b) in enumerate(ranked[: s.n_moving]):
            tr = traffic[i]
            out[j] = [centre[0], centre[1], tr.velocity[0], tr.velocity[1], a, b, tr.heading, 1.0]
        return out

    def parameters(self, eta, nu_prev, t: float, traffic: Sequence[Traffic] = ()) -> np.ndarray:
        eta = np.asarray(eta, float)
        s = self.config.sizes
        self.s = self.tracker.project(eta[:2], s_hint=self.s)
        self._check_heading(eta, t)
        eta_f, nu_ref, weights = self._targets(eta)
        near = self.static.distance_bound(eta[:2])
        order = [i for i in np.argsort(near) if near[i] <= self.reach + self.config.reach_margin]
        spacing = max(self.lookahead * 1.5 / (s.n_path - 1), 0.5)
        return self.layout.pack(
            eta0=eta, nu_prev=nu_prev, eta_f=eta_f, nu_ref=nu_ref, nu_min=self.nu_min,
            nu_max=self.nu_max, weights=weights, ref_offset=self.scenario.vessel.length / 3,
            boundary=self._boundary(eta[:2]), static=self.static.slots(order, s.n_static),
            moving=self._moving(eta, nu_prev, traffic),
            path=self.tracker.window(self.s, s.n_path, spacing))

    def _check_heading(self, eta: np.ndarray, t: float) -> None:
        """Start or end a turn back towards the path (transit only, never while holding)."""
        cfg = self.config
        off = _wrap(self.tracker.heading_at(self.s) - eta[2])
        if self.turning:
            if abs(off) <= math.radians(cfg.turned_back_deg):
                why = f"heading {math.degrees(abs(off)):.0f}° off the path"
            elif self.holding:
                why = "a hold began"
            elif t - self._turn_since >= cfg.turn_back_timeout:
                why = f"gave up after {t - self._turn_since:.0f} s, {math.degrees(abs(off)):.0f}° off"
            else:
                return
            self.turning, self.turn_spot = 0, None
            self._note(t, "turned_back", why)
            return
        s_end = self.tracker.length if self.staged else self.s_stage
        in_transit = s_end - self.s > self.approach and not (self.astern and self.staged)
        retry_ok = t - self._turn_since >= 2 * cfg.turn_back_timeout
        if in_transit and retry_ok and not self.holding and abs(off) > math.radians(cfg.turn_back_deg):
            self.turning = 1 if off >= 0 else -1
            self.turn_spot = np.array(eta[:2], float)
            self.turn_backs += 1
            self._turn_since = t
            self._note(t, "turn_back", f"heading {math.degrees(abs(off)):.0f}° off the path: stop and "
                                       f"turn to {'port' if self.turning > 0 else 'starboard'}")

    # -- one step -----------------------------------------------------------------------------
    def _shifted(self) -> np.ndarray | None:
        if self.plan is None or self.plan_age >= self.config.sizes.horizon - 1:
            return None
        shifted = np.vstack([self.plan[1:], self.plan[-1:]])
        return shifted

    def _usable(self, nu: np.ndarray) -> bool:
        return (nu.shape == (self.config.sizes.horizon, NU) and bool(np.all(np.isfinite(nu)))
                and bool(np.all(nu >= self.nu_min - 1e-6)) and bool(np.all(nu <= self.nu_max + 1e-6)))

    def _judge(self, p: np.ndarray, nu: np.ndarray) -> float:
        cost = getattr(self.solver, "cost", None)
        if cost is not None:
            return float(cost(p, nu))
        return float(self.form.cost_function(nu.ravel(), p))

    def stop_plan(self, nu_prev: np.ndarray) -> np.ndarray:
        """(N, 3): keep slowing by the deceleration limit every step until at rest, so that a
        shifted stop plan goes on stopping (a repeated single command would not)."""
        plan, nu = [], np.asarray(nu_prev, float)
        for _ in range(self.config.sizes.horizon):
            nu = self.controlled_stop(nu)
            plan.append(nu)
        return np.array(plan)

    def controlled_stop(self, nu_prev: np.ndarray) -> np.ndarray:
        """Slow towards zero within the deceleration limits, one step."""
        dv = np.asarray(self.config.stop_decel) * self.config.sizes.dt
        return np.clip(np.sign(nu_prev) * np.maximum(np.abs(nu_prev) - dv, 0.0), self.nu_min, self.nu_max)

    # -- re-planning --------------------------------------------------------------------------
    def _note(self, t: float, event: str, detail: str) -> None:
        self.log.append({"t": float(t), "event": event, "detail": detail})

    def _blocking(self, traffic: Sequence[Traffic]) -> list[int]:
        """Stopped vessels whose padded true ellipse crosses the path ahead."""
        from shapely.geometry import LineString

        ahead = self.tracker.point_at(np.linspace(self.s, self.s + self.config.blocked_lookahead, 40))
        line = LineString(ahead) if len(np.unique(ahead, axis=0)) > 1 else None
        if line is None:
            return []
        out = []
        for i, tr in enumerate(traffic):
            if float(np.hypot(*tr.velocity)) >= self.config.stopped_speed:
                continue
            shape = geometry.ellipse_polygon(tr.center, tr.semi_axes, tr.heading).buffer(self.padding - 0.05)
            if shape.intersects(line):
                out.append(i)
        return out

    def _vessel_box(self, tr: Traffic) -> np.ndarray:
        """The rectangle around a vessel's true ellipse: a 4-vertex convex obstacle for planning."""
        a, b = tr.semi_axes
        c, s_ = math.cos(tr.heading), math.sin(tr.heading)
        local = np.array([[a, b], [-a, b], [-a, -b], [a, -b]])
        return local @ np.array([[c, s_], [-s_, c]]) + np.asarray(tr.center, float)

    def replan(self, eta, t: float, traffic: Sequence[Traffic], reason: str, avoid: Sequence[int] = ()) -> bool:
        """Plan again from eta, treating the vessels in ``avoid`` as obstacles. False: no path."""
        from .scenario import Harbor

        h = self.harbor
        boxes = tuple(tuple(map(tuple, self._vessel_box(traffic[i]))) for i in avoid)
        plan_harbor = Harbor(boundary=h.boundary, obstacles=tuple(h.obstacles) + boxes,
                             safety_margin=h.safety_margin,
                             obstacle_names=tuple(h.obstacle_names or (None,) * len(h.obstacles))
                             + tuple(traffic[i].name or f"vessel {i}" for i in avoid))
        self._last_replan = t
        try:
            pmap = planner.padded_map(plan_harbor, self.scenario.vessel)
            path = planner.plan_path(pmap, np.asarray(eta, float)[:2], self.scenario.goal.pose[:2])
        except (planner.PlanningError, ValueError) as exc:
            if not self.holding:  # while holding, retries fail quietly until one succeeds
                self._note(t, "no_path", f"{reason}: {exc}")
            return False
        self._set_path(path)
        self._vessel_obstacles = list(avoid)
        self.replans += 1
        self._note(t, "replan", f"{reason}; new path {self.tracker.length:.1f} m")
        return True

    def _hold(self, eta, t: float, why: str, nu=None) -> None:
        if not self.holding:
            # station where a stop within the deceleration limit ends, so the MPC's stop is as
            # gentle as the controlled stop (u^2 / 2a ahead along the heading)
            eta = np.asarray(eta, float)
            u = 0.0 if nu is None else float(nu[0])
            d = math.copysign(u * u / (2 * self.config.stop_decel[0]), u)
            self.hold_pose = eta + np.array([d * math.cos(eta[2]), d * math.sin(eta[2]), 0.0])
            self.holding = True
            self._note(t, "hold", why)

    def _release(self, t: float) -> None:
        if self.holding:
            self.holding = False
            self._note(t, "resume", "a path exists again")

    def update(self, eta, t: float, traffic: Sequence[Traffic] = (), harbor=None, nu=None) -> None:
        """Re-plan when the map changed, a stopped vessel blocks the path, or the boat drifted."""
        cfg = self.config
        if harbor is not None and harbor is not self.harbor:
            self._set_map(harbor)
            if self.replan(eta, t, traffic, "the harbor changed", self._stopped(traffic)):
                self._release(t)
            else:
                self._hold(eta, t, "no path after the harbor changed", nu)
            return
        if self.holding:
            if t - self._last_replan >= cfg.hold_retry:
                if self.replan(eta, t, traffic, "retry while holding", self._stopped(traffic)):
                    self._release(t)
            return
        if t - self._last_replan < cfg.replan_min_interval:
            return
        blocking = self._blocking(traffic)
        if blocking:
            self._blocked_since = t if self._blocked_since is None else self._blocked_since
            if t - self._blocked_since >= cfg.blocked_persist:
                names = ", ".join(traffic[i].name or f"vessel {i}" for i in blocking)
                self._blocked_since = None
                if not self.replan(eta, t, traffic, f"path blocked by {names}", self._stopped(traffic)):
                    self._hold(eta, t, f"every way blocked ({names})", nu)
            return
        self._blocked_since = None
        off = float(np.hypot(*(np.asarray(eta, float)[:2] - self.tracker.point_at(self.s))))
        if off > cfg.drift_limit:
            self.replan(eta, t, traffic, f"drifted {off:.1f} m off the path", self._stopped(traffic))
            return
        if self._vessel_obstacles and not any(i in self._stopped(traffic) for i in self._vessel_obstacles):
            self.replan(eta, t, traffic, "the way cleared", self._stopped(traffic))

    def _stopped(self, traffic: Sequence[Traffic]) -> list[int]:
        return [i for i, tr in enumerate(traffic) if float(np.hypot(*tr.velocity)) < self.config.stopped_speed]

    def step(self, eta, nu_prev, t: float, traffic: Sequence[Traffic] = ()) -> StepResult:
        eta = _vector("eta", eta, "x, y, psi")
        nu_prev = _vector("nu_prev", nu_prev, "u, v, r")
        if not math.isfinite(t) or t < 0:
            raise ValueError(f"t must be a finite time >= 0 s, got {t!r}")
        if self.holding:
            self.time_held += self.config.sizes.dt
        p = self.parameters(eta, nu_prev, t, traffic)
        shifted = self._shifted()
        warm = shifted if shifted is not None else np.tile(np.clip(nu_prev, self.nu_min, self.nu_max),
                                                            (self.config.sizes.horizon, 1))
        try:
            outcome = self.solver.solve(p, warm)
        except Exception as exc:  # a backend error is a failed step, never a crash of the loop
            outcome = SolveOutcome(nu=warm, cost=float("nan"), status=f"error: {exc}",
                                   iterations=0, solve_ms=float("nan"))
        fallback = None
        if self._usable(outcome.nu) and np.isfinite(outcome.cost):
            plan = np.clip(outcome.nu, self.nu_min, self.nu_max)
            if shifted is not None and not outcome.converged:
                # a capped or unlucky solve can end far above its warm start: keep the better
                try:
                    worse = self._judge(p, shifted) < self._judge(p, plan)
                except Exception:  # cannot judge: trust neither more than the solve
                    worse = False
                if worse:
                    plan, fallback = shifted, "kept_warm_start"
            self.plan, self.plan_age = plan, 0
        else:
            self.failures += 1
            if shifted is not None:
                self.plan, self.plan_age, fallback = shifted, self.plan_age + 1, "shifted_plan"
            else:
                self.plan, self.plan_age = self.stop_plan(nu_prev), 0
                fallback = "controlled_stop"
        if fallback:
            self.fallbacks[fallback] += 1
        nu = np.clip(self.plan[0], self.nu_min, self.nu_max)
        if self.holding:  # a controlled stop: change the command by at most the stop deceleration
            dv = np.asarray(self.config.stop_decel) * self.config.sizes.dt
            nu = nu_prev + np.clip(nu - nu_prev, -dv, dv)
        if not np.all(np.isfinite(nu)):  # never send a non-finite command
            nu = self.controlled_stop(np.nan_to_num(nu_prev))
        return StepResult(nu=nu, plan=self.plan, outcome=outcome, fallback=fallback, params=p, warm=warm)

    def predicted_poses(self, eta, plan: np.ndarray) -> np.ndarray:
        """(N+1, 3) poses of a plan from eta (for plots)."""
        out = np.asarray(self._rollout(np.asarray(eta, float), plan.T))
        return np.vstack([np.asarray(eta, float), out.T])

    @property
    def _rollout(self):
        f = getattr(self, "_rollout_fn", None)
        if f is None:
            f = self._rollout_fn = self.form.step.mapaccum("rollout", self.config.sizes.horizon)
        return f
