"""The closed loop: world (traffic, events) + plant + controller -> a run."""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from . import geometry
from .scenario import Scenario
from .plants import Setpoint
from .world import Snapshot

__all__ = ["RunResult", "docked", "run"]


@dataclass
class RunResult:
    """Everything one docking run produced.

    Arrays have one row per control step; row 0 is the start state at t = 0.
    ``nu[k]`` is the body velocity applied over step k (the last row is zeros).
    """

    scenario: Scenario
    solver: str
    plant: str
    dt: float
    t: np.ndarray  # (K,)
    eta: np.ndarray  # (K, 3) x, y, psi (rad)
    nu: np.ndarray  # (K, 3) u, v, r applied over the next step
    solve_ms: np.ndarray  # (K-1,) solve time of each MPC step
    solver_status: list[str]  # (K-1,) a solvers.Status per step
    solver_failures: int
    fallbacks: dict[str, int]  # e.g. {"shifted_plan": 0, "controlled_stop": 0}
    docked: bool
    path: np.ndarray  # (M, 2) planned path (the last re-plan)
    padded_obstacles: list[np.ndarray]  # padded polygons used by the planner (for plots)
    padded_boundary: np.ndarray
    predictions: list[np.ndarray] = field(default_factory=list)  # (N+1, 3) predicted poses per step
    reason: str = ""  # why the run ended: "docked", "time limit", "contact", ...
    # The true world per row (empty for hand-built runs: then the scenario's constant-velocity
    # traffic and fixed harbor are used).
    traffic_log: list = field(default_factory=list)  # per row: tuple of Traffic snapshots
    harbor_log: list = field(default_factory=list)  # per row: the Harbor in force
    events: list = field(default_factory=list)  # {"t", "event", "detail"}: world events, re-plans, holds
    replans: int = 0
    time_held_s: float = 0.0
    solver_iterations: np.ndarray = field(default_factory=lambda: np.zeros(0, int))  # (K-1,)
    modes: list[str] = field(default_factory=list)  # (K-1,) the supervisor's mode per step

    def traffic_at(self, k: int) -> tuple:
        """Traffic snapshots (``center`` = position at row k's time)."""
        if self.traffic_log:
            return self.traffic_log[k]
        t = float(self.t[k])
        return tuple(replace(v, center=tuple(map(float, v.center_at(t)))) for v in self.scenario.traffic)

    def harbor_at(self, k: int):
        return self.harbor_log[k] if self.harbor_log else self.scenario.harbor


def docked(scenario: Scenario, eta, nu, speed: float, yaw_rate: float) -> bool:
    """Within the berth's tolerances and (nearly) stopped."""
    g = scenario.goal
    err = float(np.hypot(eta[0] - g.pose[0], eta[1] - g.pose[1]))
    dpsi = abs((eta[2] - g.pose[2] + np.pi) % (2 * np.pi) - np.pi)
    return (err <= g.position_tolerance and dpsi <= g.heading_tolerance
            and float(np.hypot(nu[0], nu[1])) <= speed and abs(nu[2]) <= yaw_rate)


def setpoint(controller, eta, res) -> Setpoint:
    """Table 3.1's setpoints for this period: now (measured pose, the command) and next (the
    MPC's predicted pose after one period, the plan's next command)."""
    eta = np.asarray(eta, float)
    eta1 = np.asarray(controller.form.step(eta, res.nu), float).ravel()
    nu1 = res.plan[1] if len(res.plan) > 1 else res.nu
    return Setpoint(eta0=eta, nu0=np.asarray(res.nu, float), eta1=eta1, nu1=np.asarray(nu1, float))


def run(scenario: Scenario, controller, plant, world, *, record_predictions: bool = False,
        progress=None, on_step=None) -> RunResult:
    """Dock ``scenario`` in closed loop with the given parts and return the run.

    Parameters
    ----------
    controller : ``autoberth.mpc.Controller`` (its config gives dt and the docked thresholds).
    plant : a ``autoberth.plants.Plant`` with the controller's dt.
    world : ``autoberth.world.World`` (the true traffic and harbor).
    progress : optional callable(t, time_limit) for progress bars.
    on_step : optional callable(k, eta, StepResult), e.g. the benchmark's paired solves.
    """
    config = controller.config
    dt = config.sizes.dt
    if plant.dt != dt:
        raise ValueError(f"the plant steps {plant.dt} s, the controller {dt} s")
    v = scenario.vessel
    meas = plant.reset(np.asarray(scenario.start, float))
    eta, nu_prev = meas.eta, np.zeros(3)
    ts, etas, nus, solve_ms, status, preds, iters, modes = [0.0], [eta], [], [], [], [], [], []
    events = world.advance(0.0)
    traffic_log, harbor_log = [world.traffic(0.0)], [world.harbor]
    reason, is_docked = "time limit", False
    for k in range(int(np.ceil(scenario.goal.time_limit / dt))):
        t = k * dt
        # what the controller sees: the traffic of this row (already taken), the harbor in force
        res = controller.step(Snapshot(t=t, eta=eta, nu=nu_prev, traffic=traffic_log[-1],
                                       harbor=world.harbor))
        solve_ms.append(res.outcome.solve_ms)
        status.append(res.outcome.status)
        iters.append(res.outcome.iterations)
        modes.append(str(res.mode))
        if record_predictions:
            preds.append(controller.predicted_poses(eta, res.plan))
        if on_step is not None:
            on_step(k, eta, res)
        meas = plant.step(res.nu, setpoint(controller, eta, res))
        eta, nu_prev = meas.eta, res.nu
        nus.append(res.nu)
        t_next = t + dt
        ts.append(t_next)
        etas.append(eta)
        events += world.advance(t_next)
        traffic_log.append(world.traffic(t_next))
        harbor_log.append(world.harbor)
        if progress is not None:
            progress(t_next, scenario.goal.time_limit)
        hull = geometry.hull_polygon(eta, v.length, v.beam)
        ellipses = [geometry.traffic_ellipse(tr, 0.0) for tr in traffic_log[-1]]
        if geometry.clearance(hull, world.harbor, ellipses) <= 0.0:
            reason = "contact"
            break
        if res.mode != "hold" and docked(scenario, eta, res.nu, config.docked_speed, config.docked_yaw_rate):
            reason, is_docked = "docked", True
            break
    nus.append(np.zeros(3))
    sup = controller.supervisor
    return RunResult(
        scenario=scenario, solver=getattr(controller.solver, "name", "custom"), plant=plant.name,
        dt=dt, t=np.array(ts), eta=np.array(etas), nu=np.array(nus),
        solve_ms=np.array(solve_ms), solver_status=status, solver_failures=controller.failures,
        fallbacks=dict(controller.fallbacks), docked=is_docked, path=controller.path,
        padded_obstacles=list(controller.map.planner_map.obstacles),
        padded_boundary=controller.map.planner_map.boundary,
        predictions=preds, reason=reason, traffic_log=traffic_log, harbor_log=harbor_log,
        events=sorted(events + sup.log, key=lambda e: e["t"]), replans=sup.replans,
        time_held_s=sup.time_held, solver_iterations=np.array(iters, dtype=int), modes=modes)
