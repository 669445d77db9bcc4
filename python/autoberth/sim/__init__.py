"""The closed loop: world (traffic, events) + plant + controller -> a run."""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from .. import colreg, geometry
from ..plants import Setpoint
from ..scenario import Scenario
from .world import Snapshot

if TYPE_CHECKING:
    from ..perception import Perceiver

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
    # What the plant measured (a dynamic plant: the boat's own velocity, not the command).
    nu_actual: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))  # (K, 3) measured u, v, r per row
    plant_stats: dict = field(default_factory=dict)  # the plant's stats() (environment, rig, mismatch)
    # the poses the controller was given (measured: with sensor noise or a bus, not ``eta``)
    eta_measured: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    settle_started_s: float | None = None  # when the boat came to rest in the berth (docked runs)
    # ``autoberth.perception.Perceiver`` of a run with sensors (its log: the tracks per step);
    # None: the controller saw the true traffic
    perception: Perceiver | None = None

    def traffic_at(self, k: int) -> tuple:
        """Traffic snapshots (``center`` = position at row k's time)."""
        if self.traffic_log:
            return self.traffic_log[k]
        t = float(self.t[k])
        centers = [v.center_at(t) for v in self.scenario.traffic]
        return tuple(replace(v, center=(float(c[0]), float(c[1]))) for v, c in zip(self.scenario.traffic, centers))

    def harbor_at(self, k: int):
        return self.harbor_log[k] if self.harbor_log else self.scenario.harbor


SUBSTEPS = 4  # hull poses checked per control step, beyond the rows themselves


def swept_clearance(vessel, eta0, eta1, harbor, traffic, dt: float, substeps: int = SUBSTEPS,
                    traffic_end=None) -> float:
    """The smallest clearance of the real hull over one control step, from pose ``eta0`` to
    ``eta1``: at ``eta1`` and at ``substeps - 1`` poses between (x, y and the wrapped heading
    interpolated linearly; traffic moved at its velocity from the snapshots ``traffic`` taken at
    the step's start, and at ``eta1`` the snapshots ``traffic_end`` when given). A contact
    shorter than a step cannot fall between two rows.

    The poses between are skipped when they cannot matter: no hull point moves farther than
    |dx| + |dpsi| * (half diagonal), so a clearance larger than that at both ends is a
    clearance all the way.
    """
    eta0, eta1 = np.asarray(eta0, float), np.asarray(eta1, float)
    dpsi = (eta1[2] - eta0[2] + np.pi) % (2 * np.pi) - np.pi
    reach = float(np.hypot(*(eta1[:2] - eta0[:2]))) + abs(dpsi) * 0.5 * float(
        np.hypot(vessel.length, vessel.beam))
    reach += dt * max((float(np.hypot(*tr.velocity)) for tr in traffic), default=0.0)

    def at(frac: float, snapshots=traffic) -> float:
        pose = np.array([*(eta0[:2] + frac * (eta1[:2] - eta0[:2])), eta0[2] + frac * dpsi])
        hull = geometry.hull_polygon(pose, vessel.length, vessel.beam)
        ellipses = [geometry.ellipse_polygon(np.asarray(tr.center) + frac * dt * np.asarray(tr.velocity),
                                             tr.semi_axes, tr.heading) for tr in snapshots]
        return geometry.clearance(hull, harbor, ellipses)

    end = at(1.0) if traffic_end is None else _at_end(vessel, eta1, harbor, traffic_end)
    if end <= 0.0 or end > reach:
        return end
    return min([end] + [at(j / substeps) for j in range(1, substeps)])


def _at_end(vessel, eta, harbor, traffic) -> float:
    hull = geometry.hull_polygon(eta, vessel.length, vessel.beam)
    return geometry.clearance(hull, harbor, [geometry.traffic_ellipse(tr, 0.0) for tr in traffic])


def _true_pose(plant, measured) -> np.ndarray:
    """The boat's true pose: the plant's own when it has one (sensor noise, a bus in between),
    else what it measured."""
    true = getattr(plant, "eta_true", None)
    return np.array(measured if true is None else true, float)


def docked(scenario: Scenario, eta, nu, speed: float, yaw_rate: float) -> bool:
    """Within the berth's tolerances and at rest (a run is docked once this has held for
    ``goal.settle_time``)."""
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
        progress=None, on_step=None, perceiver=None) -> RunResult:
    """Dock ``scenario`` in closed loop with the given parts and return the run.

    Parameters
    ----------
    controller : ``autoberth.control.mpc.Controller``, used through its interface only: its
        config (dt, the docked thresholds), ``step``, ``form``, ``map``, ``path``,
        ``predicted_poses`` and the run's record (``verdict``, ``log``, ``replans``,
        ``time_held``, ``failures``, ``fallbacks``).
    plant : a ``autoberth.plants.Plant`` with the controller's dt.
    world : ``autoberth.sim.world.World`` (the true traffic and harbor).
    progress : optional callable(t, time_limit) for progress bars.
    on_step : optional callable(k, eta, StepResult), e.g. the benchmark's paired solves.
    perceiver : optional ``autoberth.perception.Perceiver``: the controller sees its tracks, not
        the true traffic (contacts and metrics stay against the truth).
    """
    config = controller.config
    dt = config.sizes.dt
    if plant.dt != dt:
        raise ValueError(f"the plant steps {plant.dt} s, the controller {dt} s")
    v = scenario.vessel
    meas = plant.reset(np.asarray(scenario.start, float))
    eta, nu_prev = meas.eta, np.zeros(3)
    ts, etas, nus, solve_ms, status, preds, iters, modes = [0.0], [_true_pose(plant, eta)], [], [], [], [], [], []
    seen = [eta]  # the poses the controller was given (measured; with noise, not the truth)
    nu_actual = [meas.nu]  # row 0: what the plant measured at reset
    events = world.advance(0.0)
    traffic_log, harbor_log = [world.traffic(0.0)], [world.harbor]
    reason, is_docked = "time limit", False
    settle_since = None  # when the boat came to rest inside the tolerances
    for k in range(int(np.ceil(scenario.goal.time_limit / dt))):
        t = k * dt
        # what the controller sees: the traffic of this row (already taken), or the tracks of
        # the sensors against it; the harbor in force
        seen_traffic = (traffic_log[-1] if perceiver is None
                        else perceiver.observe(t, etas[-1], traffic_log[-1], world.harbor))
        res = controller.step(Snapshot(t=t, eta=eta, nu=nu_prev, traffic=seen_traffic,
                                       harbor=world.harbor if perceiver is None else perceiver.chart(world.harbor)))
        solve_ms.append(res.outcome.solve_ms)
        status.append(res.outcome.status)
        iters.append(res.outcome.iterations)
        modes.append(str(res.mode))
        if record_predictions:
            preds.append(controller.predicted_poses(eta, res.plan))
        if on_step is not None:
            on_step(k, eta, res)
        meas = plant.step(res.nu, setpoint(controller, eta, res))
        nu_actual.append(meas.nu)
        eta, nu_prev = meas.eta, res.nu
        nus.append(res.nu)
        t_next = t + dt
        ts.append(t_next)
        etas.append(_true_pose(plant, eta))
        seen.append(eta)
        events += world.advance(t_next, own=(etas[-1], (etas[-1][:2] - etas[-2][:2]) / dt))
        traffic_log.append(world.traffic(t_next))
        harbor_log.append(world.harbor)
        if progress is not None:
            progress(t_next, scenario.goal.time_limit)
        if swept_clearance(v, etas[-2], etas[-1], world.harbor, traffic_log[-2], dt,
                           traffic_end=traffic_log[-1]) <= 0.0:
            reason = "contact"
            break
        at_rest = res.mode != "hold" and docked(scenario, etas[-1], meas.nu, config.docked_speed,
                                                config.docked_yaw_rate)
        settle_since = (settle_since if settle_since is not None else t_next) if at_rest else None
        if settle_since is not None and t_next - settle_since >= scenario.goal.settle_time - 1e-9:
            reason, is_docked = "docked", True
            break
        verdict = controller.verdict
        if verdict is not None:
            reason = verdict
            break
        if getattr(plant, "stop_reason", None):  # the plant ended the run (the CAN bus watchdog)
            reason = plant.stop_reason
            break
    nus.append(np.zeros(3))
    events += colreg.timeline(scenario, ts, etas, traffic_log).events  # encounter class changes
    return RunResult(
        scenario=scenario, solver=getattr(controller.solver, "name", "custom"), plant=plant.name,
        dt=dt, t=np.array(ts), eta=np.array(etas), nu=np.array(nus),
        solve_ms=np.array(solve_ms), solver_status=status, solver_failures=controller.failures,
        fallbacks=dict(controller.fallbacks), docked=is_docked, path=controller.path,
        padded_obstacles=list(controller.map.planner_map.obstacles),
        padded_boundary=controller.map.planner_map.boundary,
        predictions=preds, reason=reason, traffic_log=traffic_log, harbor_log=harbor_log,
        events=sorted(events + controller.log + list(getattr(plant, "events", []))
                      + (perceiver.events if perceiver is not None else []), key=lambda e: e["t"]),
        replans=controller.replans,
        time_held_s=controller.time_held, solver_iterations=np.array(iters, dtype=int), modes=modes,
        nu_actual=np.array(nu_actual, float).reshape(-1, 3),
        plant_stats=plant.stats() if callable(getattr(plant, "stats", None)) else {},
        eta_measured=np.array(seen), settle_started_s=settle_since if is_docked else None,
        perception=perceiver)
