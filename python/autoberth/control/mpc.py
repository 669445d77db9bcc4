"""The receding-horizon controller: supervisor -> problem builder -> solve with fallbacks.

``Controller.step`` is those three calls (plus a re-plan when the supervisor asks for one):

- :mod:`autoberth.control.supervisor` turns the snapshot into immutable targets and owns the mode;
- :mod:`autoberth.control.problem` turns (snapshot, targets, map) into the parameter vector;
- :class:`PlanKeeper` solves warm-started from the shifted previous plan and falls back to it,
  or to a controlled stop, when a solve is unusable.
"""
from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from types import MappingProxyType

import numpy as np

from .. import geometry
from ..ocp import NU, WEIGHT_NAMES, Formulation, Sizes
from ..planning import planner
from ..planning.approach import HULL_BUFFER, plan_approach, route_maps
from ..scenario import Harbor, Scenario, Traffic, Vessel
from ..sim.world import Snapshot
from ..solvers.base import SolveOutcome, Solver, Status
from .config import SupervisorConfig
from .problem import MpcMap, ProblemSpec, build_map, build_parameters, capped_bounds
from .situation import Waters
from .supervisor import Mode, ReplanRequest, Route, Supervisor, Targets

# Tuned on the shipped scenarios (kinematic plant, default sizes).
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
    "hull": 3000.0,  # Q_H, the real hull rectangle's terms (~ depth^2)
    "stage_psi": 0.0,  # Q_psi,k: off in transit; the supervisor sets it on a leg and in turns
})


@dataclass(frozen=True)
class MpcConfig:
    """Controller settings (the solver's own settings live with the solver)."""

    sizes: Sizes = field(default_factory=Sizes)
    weights: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_WEIGHTS))
    transit_psi_weight: float = 5.0  # Q_psi while transiting, towards the path direction
    docked_speed: float = 0.05  # m/s: at rest in the berth (then held for goal.settle_time)
    docked_yaw_rate: float = 0.01  # rad/s
    reach_margin: float = 10.0  # m beyond the horizon's reach that obstacles stay in their slots
    stop_decel: tuple[float, float, float] = (0.4, 0.25, 0.15)  # m/s^2, m/s^2, rad/s^2
    stopped_speed: float = 0.2  # m/s: a vessel slower than this counts as stopped
    # Speed caps (control.rules.SpeedCaps): a slow zone (clearance d0 m, v0 m/s there, braking at
    # a m/s^2 beyond) and a berthing speed (v0 m/s at the berth, braking at a m/s^2).
    slow_zone: tuple[float, float, float] = (1.5, 0.5, 0.1)
    # In transit and on the legs ``slow_zone`` bounds only the speed of closing on the obstacle
    # (the component of the motion towards it) and this one, a gentler zone of the same form,
    # the whole speed: passing a moored boat 1.5 m off at 1 m/s (2 kn) is seamanlike, closing
    # on it so is not, and the harbor's limit is reached 6 m off (issue 23: the transit's speed
    # on legs with 3 m of room). Turning (the staging turn, a turn back) the slow zone bounds
    # the whole speed still. None: the slow zone bounds the whole speed everywhere.
    slow_zone_along: tuple[float, float, float] | None = (1.5, 1.0, 0.15)
    berthing: tuple[float, float] = (0.15, 0.05)
    # m beyond safety_margin the real hull keeps in the approach's checks (staging pose, leg,
    # turn), when some candidate allows it (autoberth.planning.approach): HULL_BUFFER for the kinematic
    # plant, more for a boat that drifts off its plan
    approach_buffer: float = HULL_BUFFER
    # m added to the padding a moving vessel's ellipse is inflated by in the MPC's terms, at
    # least traffic_lag s of the vessel's travel: a boat that lags its commands (the dynamic
    # plant) dodges later than it plans. Stopped and moored vessels get none.
    traffic_buffer: float = 0.0
    traffic_lag: float = 0.0
    # Give way to crossing traffic (control.traffic.GiveWay): when a vessel crossing the path ahead
    # will be on it as the boat gets there, the target and the surge ahead brake to a stop short
    # of it (at half stop_decel; backing and crabbing stay free) and the boat waits until it has
    # passed, rather than racing it across. Off for the kinematic plant, which dodges as it
    # plans; MpcConfig.for_plant switches it on.
    give_way: bool = False
    point_weight: float = 2.0  # Q_CTE per m^2 when the path window is one point (Targets.point)
    leg_psi_weight: float = 20.0  # Q_psi,k on an approach leg and in the turn at the staging point
    # The MPC's own bounds on |v| and |r| on top of the scenario's Vessel (a derived Vessel:
    # the narrower of the two). inf: the Vessel's (the kinematic plant). MpcConfig.for_plant
    # sets them from what the plant's boat can reach and stop again within one horizon.
    sway_max: float = math.inf
    yaw_rate_max: float = math.inf
    plant: str = "kinematic"  # the plant these settings were derived for (MpcConfig.for_plant)
    # every threshold of the supervisor's rules and targets (progress, turn back, re-planning,
    # traffic, targets), each with its unit and reason; the tunables above are the ones a plant
    # changes, or the problem builder shares
    supervisor: SupervisorConfig = field(default_factory=SupervisorConfig)

    def __post_init__(self) -> None:
        for name in ("transit_psi_weight", "docked_speed", "docked_yaw_rate", "reach_margin",
                     "stopped_speed", "point_weight", "leg_psi_weight", "approach_buffer",
                     "traffic_buffer", "traffic_lag"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"MpcConfig.{name} must be a finite number >= 0, got {value!r}")
        for name, n in (("slow_zone", 3), ("berthing", 2), ("slow_zone_along", 3)):
            value = getattr(self, name)
            if value is None and name == "slow_zone_along":
                continue
            if len(value) != n or not all(math.isfinite(a) and a > 0 for a in value):
                raise ValueError(f"MpcConfig.{name} must be {n} finite numbers > 0, got {value!r}")
        for name in ("sway_max", "yaw_rate_max"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and value > 0 and not math.isnan(value)):
                raise ValueError(f"MpcConfig.{name} must be a number > 0 (inf: the Vessel's), got {value!r}")
        if len(self.stop_decel) != 3 or not all(math.isfinite(a) and a > 0 for a in self.stop_decel):
            raise ValueError(f"MpcConfig.stop_decel must be 3 finite numbers > 0, got {self.stop_decel!r}")
        if not isinstance(self.supervisor, SupervisorConfig):
            raise ValueError(f"MpcConfig.supervisor must be a SupervisorConfig, got {type(self.supervisor).__name__}")
        unknown = set(self.weights) - set(WEIGHT_NAMES)
        if unknown:
            raise ValueError(f"unknown MPC weights: {sorted(unknown)}")
        for name, value in self.weights.items():
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"MPC weight {name!r} must be a finite number >= 0, got {value!r}")

    def full_weights(self) -> dict[str, float]:
        """Every weight: the defaults with ``weights`` on top."""
        return {**DEFAULT_WEIGHTS, **self.weights}

    def vessel_for(self, vessel: Vessel) -> Vessel:
        """The MPC's Vessel: ``vessel`` with |v| and |r| narrowed to ``sway_max`` and
        ``yaw_rate_max`` (the same object when they do not narrow it)."""
        sway = (max(vessel.sway[0], -self.sway_max), min(vessel.sway[1], self.sway_max))
        yaw = min(vessel.yaw_rate, self.yaw_rate_max)
        if sway == tuple(vessel.sway) and yaw == vessel.yaw_rate:
            return vessel
        return replace(vessel, sway=sway, yaw_rate=yaw)

    @classmethod
    def for_plant(cls, plant="kinematic", vessel=None, base: MpcConfig | None = None) -> MpcConfig:
        """The settings for the MPC driving ``plant`` (a name in ``autoberth.plants.PLANTS``
        or a plant object), derived from the vessel model's measured capability
        (:func:`plant_settings`). The kinematic plant (the MPC's own model, or a CAN rig
        driving it) gets ``base`` unchanged (default ``MpcConfig()``)."""
        base = base if base is not None else cls()
        name, vessel = _plant_name_and_vessel(plant, vessel)
        if name == "kinematic":
            return base
        d = plant_settings(vessel, base)
        # a real boat lags its commands (the rig's tracking, a shift through neutral): near
        # obstacles it closes on them at half the slow zone's speed and braking rate, from 0.5 m
        # farther out (along them, but for turns, it keeps the tighter of the kinematic slow
        # zone and its gentler zone along them: it drifts off its line as it passes), and gets
        # half the berthing speed and its braking rate (it overshoots the berth otherwise); its
        # approach keeps PLANT_APPROACH_BUFFER where the harbor leaves room
        d0, v0, a0 = base.slow_zone
        b0, b1 = base.berthing
        return replace(base, weights={**base.weights, **d["weights"]}, stop_decel=d["stop_decel"],
                       sway_max=d["sway_max"], yaw_rate_max=d["yaw_rate_max"], plant=name,
                       slow_zone=(d0 + 0.5, v0 / 2, a0 / 2), berthing=(b0 / 2, b1 / 2),
                       slow_zone_along=_tighter(base.slow_zone_along, base.slow_zone), give_way=True,
                       approach_buffer=max(base.approach_buffer, PLANT_APPROACH_BUFFER),
                       traffic_buffer=max(base.traffic_buffer, PLANT_TRAFFIC_BUFFER),
                       traffic_lag=max(base.traffic_lag, PLANT_TRAFFIC_LAG))


#: m beyond the margin the approach keeps on a dynamic boat where it can: its tracking error over
#: a lossy bus in 8 m/s of wind reaches about 0.45 m at a staging turn
PLANT_APPROACH_BUFFER = 0.6
#: m more the MPC keeps from moving vessels on a dynamic boat (MpcConfig.traffic_buffer)
PLANT_TRAFFIC_BUFFER = 2.0
PLANT_TRAFFIC_LAG = 1.5  # s: the dynamic boat's response (a shift through neutral, the thrust lag)

#: the share of the boat's measured acceleration (capability) the MPC plans with; the rest is
#: the rig's, for wind, gusts, current and the pose correction
PLANT_ACCEL_SHARE = 0.5


def _tighter(zone, other):
    """The tighter of two slow zones (d0, v0, a) at every distance: the larger d0, the smaller
    v0 and a; ``zone`` None: ``other``."""
    if zone is None:
        return tuple(other)
    return (max(zone[0], other[0]), min(zone[1], other[1]), min(zone[2], other[2]))


def _plant_name_and_vessel(plant, vessel):
    """(the name of the boat the MPC drives: "kinematic" or "dynamic", its vessel model)."""
    if isinstance(plant, str):
        name = plant
    else:
        name = getattr(plant, "name", "kinematic")
        vessel = vessel if vessel is not None else getattr(plant, "vessel", None)
        if name == "can":
            name = getattr(plant, "underlying", "dynamic")
    if name == "can":
        name = "dynamic"  # the CAN plant's rig drives the dynamic plant by default
    if name not in ("kinematic", "dynamic"):
        raise ValueError(f"no MPC settings for plant {name!r}: choose kinematic, dynamic or can")
    return name, vessel


def plant_settings(vessel=None, base: MpcConfig | None = None) -> dict:
    """The MPC's settings for the dynamic plant of ``vessel`` (a VesselModel, a vessel file,
    None for the default), derived from :func:`autoberth.plants.report.capability`:

    - ``stop_decel``: per axis the smaller of the base's and ``PLANT_ACCEL_SHARE`` of the boat's
      acceleration (surge deceleration, sway and yaw acceleration from rest);
    - ``weights`` acc_u, acc_v, acc_r and sway_acc: the base weights times (base limit / plant
      limit)^2 (never less than the base's), so that a change at the plant's limit costs what a
      change at the kinematic limit did;
    - ``sway_max``, ``yaw_rate_max``: the speed the MPC can reach and stop again within one
      horizon at that acceleration (a T / 2), and within 90 % of what the boat holds (top
      sideways speed; the steady yaw rate at cruise without sideslip).

    Also returns the ``capability`` it came from and the ``share`` used.
    """
    from ..plants.report import capability

    base = base if base is not None else MpcConfig()
    cap = capability(vessel)
    share = PLANT_ACCEL_SHARE
    plant_acc = (share * cap.accel_ahead, share * cap.accel_sideways, share * cap.accel_yaw)
    stop = tuple(min(b, p) for b, p in zip(base.stop_decel, plant_acc))
    w = base.full_weights()
    ratio = [max(1.0, b / s) ** 2 for b, s in zip(base.stop_decel, stop)]
    weights = {"acc_u": w["acc_u"] * ratio[0], "acc_v": w["acc_v"] * ratio[1], "acc_r": w["acc_r"] * ratio[2],
               "sway_acc": w["sway_acc"] * ratio[1]}
    horizon = base.sizes.horizon * base.sizes.dt
    sway_max = min(stop[1] * horizon / 2, 0.9 * cap.top_sideways)
    yaw_max = min(stop[2] * horizon / 2, 0.9 * cap.yaw_rate_at_cruise, 0.9 * cap.top_yaw_rate)
    return {"capability": cap, "share": share, "stop_decel": stop, "weights": weights,
            "sway_max": sway_max, "yaw_rate_max": yaw_max}


@dataclass(frozen=True)
class StepResult:
    nu: np.ndarray  # (3,) command applied over the next step
    plan: np.ndarray  # (N, 3) the plan the command came from
    outcome: SolveOutcome
    fallback: str | None  # None, "kept_warm_start", "shifted_plan" or "controlled_stop"
    params: np.ndarray  # the parameter vector of this step (for benchmarks and replay)
    warm: np.ndarray  # (N, 3) the warm start handed to the solver
    mode: Mode = Mode.TRANSIT  # the supervisor's mode this step


class PlanKeeper:
    """The solve and its fallbacks: warm start from the shifted previous plan; keep the warm
    start when a capped solve ends worse; on an unusable solve (non-finite, out of bounds, an
    error) the shifted previous plan, then a controlled stop. Never a non-finite command."""

    FALLBACKS = ("kept_warm_start", "shifted_plan", "controlled_stop")

    def __init__(self, solver: Solver, form: Formulation, nu_min, nu_max, stop_decel):
        self.solver, self.form = solver, form
        self.horizon, self.dt = form.sizes.horizon, form.sizes.dt
        self.nu_min, self.nu_max = np.asarray(nu_min, float), np.asarray(nu_max, float)
        self.stop_decel = np.asarray(stop_decel, float)
        self.plan: np.ndarray | None = None
        self.plan_age = 0
        self.fallbacks = dict.fromkeys(self.FALLBACKS, 0)
        self.failures = 0

    def solve(self, p: np.ndarray, nu_prev: np.ndarray, gentle: bool, bounds=None,
              speed_cap: float = math.inf) -> StepResult:
        """One step: solve, choose the plan, and the command. ``gentle``: change the command
        by at most the stop deceleration (a hold is a controlled stop). ``bounds``: this step's
        (nu_min, nu_max) when tighter than the vessel's; ``speed_cap``: the command's speed over
        ground, sqrt(u^2 + v^2), never exceeds it."""
        if bounds is not None:
            self.nu_min, self.nu_max = (np.asarray(b, float) for b in bounds)
        shifted = self._shifted()
        if shifted is not None:
            shifted = np.clip(shifted, self.nu_min, self.nu_max)
        warm = shifted if shifted is not None else np.tile(np.clip(nu_prev, self.nu_min, self.nu_max),
                                                            (self.horizon, 1))
        try:
            outcome = self.solver.solve(p, warm)
        except Exception as exc:  # noqa: BLE001 - a backend error is a failed step, never a crash of the loop
            outcome = SolveOutcome(nu=warm, cost=float("nan"), status=Status.ERROR,
                                   iterations=0, solve_ms=float("nan"), detail=str(exc))
        fallback = self._choose(p, outcome, shifted, nu_prev)
        if fallback:
            self.fallbacks[fallback] += 1
        plan = self.plan
        assert plan is not None  # _choose always sets one
        nu = np.clip(plan[0], self.nu_min, self.nu_max)
        speed = math.hypot(nu[0], nu[1])
        if speed > speed_cap:
            nu = np.array([nu[0] * speed_cap / speed, nu[1] * speed_cap / speed, nu[2]])
        if gentle:
            dv = self.stop_decel * self.dt
            nu = nu_prev + np.clip(nu - nu_prev, -dv, dv)
        if not np.all(np.isfinite(nu)):  # never send a non-finite command
            nu = self.controlled_stop(np.nan_to_num(nu_prev))
        return StepResult(nu=nu, plan=plan, outcome=outcome, fallback=fallback, params=p, warm=warm)

    def _choose(self, p, outcome: SolveOutcome, shifted, nu_prev) -> str | None:
        """Set the plan from the outcome; return the fallback taken, if any."""
        usable = self._usable(outcome.nu) and np.isfinite(outcome.cost)
        if usable:
            plan, fallback = np.clip(outcome.nu, self.nu_min, self.nu_max), None
            if shifted is not None and not outcome.converged:
                # a capped or unlucky solve can end far above its warm start: keep the better
                try:
                    worse = self._judge(p, shifted) < self._judge(p, plan)
                except Exception:  # noqa: BLE001 - the cost cannot be evaluated: the step has failed
                    worse, usable = False, False
                if worse:
                    plan, fallback = shifted, "kept_warm_start"
            if usable:
                self.plan, self.plan_age = plan, 0
                return fallback
        self.failures += 1
        if shifted is not None:
            self.plan, self.plan_age = shifted, self.plan_age + 1
            return "shifted_plan"
        self.plan, self.plan_age = self.stop_plan(nu_prev), 0
        return "controlled_stop"

    def _shifted(self) -> np.ndarray | None:
        if self.plan is None or self.plan_age >= self.horizon - 1:
            return None
        return np.vstack([self.plan[1:], self.plan[-1:]])

    def _usable(self, nu: np.ndarray) -> bool:
        return (nu.shape == (self.horizon, NU) and bool(np.all(np.isfinite(nu)))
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
        for _ in range(self.horizon):
            nu = self.controlled_stop(nu)
            plan.append(nu)
        return np.array(plan)

    def controlled_stop(self, nu_prev: np.ndarray) -> np.ndarray:
        """Slow towards zero within the deceleration limits, one step."""
        dv = self.stop_decel * self.dt
        return np.clip(np.sign(nu_prev) * np.maximum(np.abs(nu_prev) - dv, 0.0), self.nu_min, self.nu_max)


def mpc_scenario(scenario: Scenario, config: MpcConfig) -> Scenario:
    """The scenario as the MPC plans and controls it: its vessel's bounds narrowed for the plant
    (``config.vessel_for``); the scenario itself when nothing narrows."""
    mpc_vessel = config.vessel_for(scenario.vessel)
    return scenario if mpc_vessel is scenario.vessel else replace(scenario, vessel=mpc_vessel)


def plan_route(scenario: Scenario, harbor: Harbor, start_eta, traffic: Sequence[Traffic] = (),
               avoid: Sequence[int] = (), exclude: Sequence[tuple[str, float]] = (),
               buffer: float = HULL_BUFFER) -> Route:
    """Plan a route from ``start_eta`` (x, y and, when given, the heading) to the berth: the
    cheapest feasible approach (:mod:`autoberth.planning.approach`) not in ``exclude``, the vessels in
    ``avoid`` as obstacles (the rest of ``harbor``, its speed limit and origin, as it is),
    checked with ``buffer`` where some candidate allows it.

    Raises ``planner.PlanningError`` (or ValueError) when there is no path.
    """
    if avoid:
        names = harbor.obstacle_names or (None,) * len(harbor.obstacles)
        harbor = replace(harbor,
                         obstacles=tuple(harbor.obstacles) + tuple(
                             tuple(map(tuple, geometry.vessel_box(traffic[i]))) for i in avoid),
                         obstacle_names=tuple(names) + tuple(traffic[i].name or f"vessel {i}" for i in avoid))
    start = np.asarray(start_eta, float).ravel()
    if start.size == 2:
        start = np.array([*start, scenario.start[2]])
    return Route.from_plan(plan_approach(scenario, harbor, route_maps(harbor, scenario.vessel), start[:3],
                                         exclude=exclude, buffer=buffer), scenario)


class Controller:
    """NMPC docking controller for one scenario.

    Each :meth:`step` asks the supervisor for targets (re-planning first when it says so),
    builds the parameter vector and solves it with fallbacks.
    """

    def __init__(self, scenario: Scenario, solver: Solver, config: MpcConfig | None = None,
                 path: np.ndarray | None = None):
        self.config = config or MpcConfig()
        scenario = mpc_scenario(scenario, self.config)
        self.scenario, self.solver = scenario, solver
        self.form = Formulation(self.config.sizes)
        self.layout = self.form.layout
        self.spec = ProblemSpec.of(scenario, self.config)
        # the one owner of the harbor in force: its MPC map, free water and obstacle outlines
        self.waters = Waters(scenario, self.config.stopped_speed, build_map)
        route = (Route.from_path(path, scenario) if path is not None  # the one planning call, as `plan`'s
                 else plan_route(scenario, scenario.harbor, scenario.start, buffer=self.config.approach_buffer))
        self.supervisor = Supervisor(scenario, self.config, route, vessel_axes=self.spec.mpc_axes,
                                     waters=self.waters, thresholds=self.config.supervisor)
        v = scenario.vessel
        self.keeper = PlanKeeper(solver, self.form, v.nu_min, v.nu_max, self.config.stop_decel)

    def step(self, snap: Snapshot) -> StepResult:
        """One MPC step from what the boat sees now."""
        self._replan_if_asked(snap)
        targets = self.supervisor.targets(snap)
        p = build_parameters(snap, targets, self.map, self.spec)
        res = self.keeper.solve(p, snap.nu, gentle=targets.mode is Mode.HOLD,
                                bounds=capped_bounds(self.spec, targets.speed_cap, targets.surge_max),
                                speed_cap=targets.speed_cap)
        return replace(res, mode=targets.mode)

    def targets(self, snap: Snapshot) -> Targets:
        """The supervisor's targets for ``snap`` (advances its state, as a step does)."""
        return self.supervisor.targets(snap)

    def _replan_if_asked(self, snap: Snapshot) -> None:
        """Take the snapshot's harbor (a new map when it changed); a new route when the
        supervisor asks for one."""
        changed = self.waters.take(snap)
        request: ReplanRequest | None = self.supervisor.replan_request(snap, changed)
        if request is None:
            return
        try:
            route = plan_route(self.scenario, self.waters.harbor, snap.eta, snap.traffic, request.avoid,
                               request.exclude, buffer=self.config.approach_buffer)
            error = ""
        except (planner.PlanningError, ValueError) as exc:
            route, error = None, str(exc)
        self.supervisor.replanned(snap, request, route, error)

    # -- read-only views --------------------------------------------------------------------
    @property
    def map(self) -> MpcMap:
        """The MPC's map of the harbor in force."""
        return self.waters.map

    @property
    def path(self) -> np.ndarray:
        return self.supervisor.route.path

    @property
    def log(self) -> list[dict]:
        """The controller's events (``{"t", "event", "detail"}``): modes, re-plans, holds."""
        return self.supervisor.log

    @property
    def verdict(self) -> str | None:
        """Why the run cannot dock ("stuck", "boxed_in"), or None while it can."""
        return self.supervisor.verdict

    @property
    def replans(self) -> int:
        return self.supervisor.replans

    @property
    def time_held(self) -> float:
        """s spent holding station (no path)."""
        return self.supervisor.time_held

    @property
    def failures(self) -> int:
        return self.keeper.failures

    @property
    def fallbacks(self) -> dict[str, int]:
        return self.keeper.fallbacks

    def predicted_poses(self, eta, plan: np.ndarray) -> np.ndarray:
        """(N+1, 3) poses of a plan from eta (for plots)."""
        rollout = getattr(self, "_rollout", None)
        if rollout is None:
            rollout = self._rollout = self.form.step.mapaccum("rollout", self.config.sizes.horizon)
        out = np.asarray(rollout(np.asarray(eta, float), plan.T))
        return np.vstack([np.asarray(eta, float), out.T])
