"""The public Python API: load a scenario, plan it, dock it, look at the run.

>>> import autoberth
>>> run = autoberth.dock(autoberth.load_scenario("scenarios/small.toml"))
>>> run.metrics()["docked"]
True
"""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from functools import cached_property
from pathlib import Path

import numpy as np

from . import sim
from .bus.plant import CanPlant
from .bus.rig import BusFaults
from .control.mpc import Controller, MpcConfig, mpc_scenario, plan_route
from .control.supervisor import Route
from .perception import Perceiver, check_mode
from .plants import Plant, check_environment, make_plant
from .scenario import Scenario, load_scenario
from .sim.world import World
from .solvers import Solver, make_solver

__all__ = ["Run", "dock", "plan", "route", "simulate"]


def _scenario(scenario: Scenario | str | Path) -> Scenario:
    return scenario if isinstance(scenario, Scenario) else load_scenario(scenario)


def route(scenario: Scenario | str | Path, *, plant: str | Plant = "kinematic", vessel=None,
          config: MpcConfig | None = None) -> Route:
    """The route a docking starts with: the planning that :func:`simulate` (and so ``dock``)
    does before its first step, with the same limits and the same refusals.

    That is :func:`autoberth.control.mpc.plan_route` from the start, for the MPC's vessel
    (``config.vessel_for``) with ``config.approach_buffer``, as the ``Controller`` plans it;
    ``config`` None: ``MpcConfig.for_plant(plant, vessel)``, as ``simulate`` picks it.

    Returns
    -------
    autoberth.control.supervisor.Route
        ``path`` (M, 2) x, y (m): the visibility-graph path over the padded harbor to the
        approach's staging point, then the berth; ``kind`` "bow", "stern", "side" or "direct"
        (the fallback: the path straight into the berth); ``approach`` the staging pose and
        leg (None for "direct"); ``tracker.length`` m; ``s_stage`` m along the path of the
        staging point.

    Raises
    ------
    autoberth.ScenarioError
        A bad scenario file, or wind and current on a plant that ignores them.
    autoberth.PlanningError
        No route: one line saying whether the start or the berth is the problem, and naming the
        obstacle (``about`` is "start", "berth" or None).
    """
    sc = _scenario(scenario)
    check_environment(sc, plant)
    if config is None:
        config = MpcConfig.for_plant(plant, vessel)
    sc = mpc_scenario(sc, config)  # the MPC's vessel, as the Controller takes it
    return plan_route(sc, sc.harbor, sc.start, buffer=config.approach_buffer)


def plan(scenario: Scenario | str | Path, *, plant: str | Plant = "kinematic", vessel=None,
         config: MpcConfig | None = None) -> np.ndarray:
    """The planned path of a scenario, start to berth: ``route(...).path``.

    Parameters
    ----------
    scenario : a :class:`Scenario`, or the path of a scenario file.
    plant, vessel, config : as for :func:`dock`; they set the MPC's vessel and the approach's
        buffer, as they do for a docking.

    Returns
    -------
    (M, 2) array of x, y (m): the route a docking starts with (:func:`route`): the
    visibility-graph path over the padded harbor to the approach's staging point, then the
    berth (``autoberth.planning.approach``).

    Raises
    ------
    autoberth.ScenarioError
        A bad scenario, or wind and current on a plant that ignores them.
    autoberth.PlanningError
        No path, or no approach of the kind ``goal.approach`` asks for: the message and
        exception are the ones ``dock`` gives for the same file.
    """
    return route(scenario, plant=plant, vessel=vessel, config=config).path


def simulate(scenario: Scenario | str | Path, *, solver: str | Solver = "panoc",
             plant: str | Plant = "kinematic", config: MpcConfig | None = None,
             realtime: bool = False, record_predictions: bool = False,
             progress: Callable[[float, float], None] | None = None,
             on_step: Callable | None = None, vessel=None, bus: BusFaults | None = None,
             geodesy: str = "wgs84", perception: str | None = None) -> sim.RunResult:
    """Dock in closed loop and return the raw :class:`autoberth.sim.RunResult`.

    ``solver`` and ``plant`` are names (``SOLVER_NAMES``, ``PLANTS``) or objects; ``realtime``
    gives PANOC its wall-clock cap (off by default: a run then depends only on its inputs).
    ``vessel`` (a vessel file or ``VesselModel``) is the boat of a plant built by name that
    models one (``"dynamic"``; default ``vessels/cranchi-e41.toml``). ``config`` None:
    ``MpcConfig.for_plant(plant, vessel)``, the default settings for the kinematic plant and
    settings derived from the vessel model's capability for ``"dynamic"`` and ``"can"``. ``bus`` (faults) and
    ``geodesy`` (``"wgs84"`` or ``"equirectangular"``) are the settings of ``plant="can"``.
    ``perception`` (``"truth"``, ``"ais"``, ``"radar"`` or ``"fused"``; None: the scenario's
    ``[perception] traffic``, ``"truth"`` by default): what the controller knows of the traffic
    (``autoberth.perception``).
    """
    sc = _scenario(scenario)
    perception = check_mode(sc.perception.traffic if perception is None else perception)
    check_environment(sc, plant)
    if config is None:  # the MPC's velocity and acceleration settings for the boat it drives
        config = MpcConfig.for_plant(plant, vessel)
    if isinstance(solver, str):
        solver = make_solver(solver, config.sizes, realtime=realtime)
    if plant == "can":  # the boat behind a CAN bus (docs/can.md), with the bus settings
        plant = CanPlant.for_scenario(config.sizes.dt, sc, vessel=vessel, faults=bus, geodesy=geodesy,
                                      stop_decel=config.stop_decel)
    elif bus is not None or geodesy != "wgs84":
        raise ValueError("bus faults and geodesy are settings of plant='can'")
    if isinstance(plant, str):
        plant = make_plant(plant, config.sizes.dt, scenario=sc, vessel=vessel)
    perceiver = None if perception == "truth" else Perceiver(sc, perception)
    # the controller plans on the chart: without the obstacles the sensors must find
    chart = sc.harbor if perceiver is None else perceiver.chart(sc.harbor)
    controller = Controller(sc if chart is sc.harbor else replace(sc, harbor=chart), solver, config)
    return sim.run(sc, controller, plant, World(sc), record_predictions=record_predictions,
                   progress=progress, on_step=on_step, perceiver=perceiver)


def dock(scenario: Scenario | str | Path, *, solver: str | Solver = "panoc",
         plant: str | Plant = "kinematic", config: MpcConfig | None = None,
         realtime: bool = False, record_predictions: bool = False,
         progress: Callable[[float, float], None] | None = None, vessel=None,
         bus: BusFaults | None = None, geodesy: str = "wgs84", perception: str | None = None) -> Run:
    """Dock a scenario in closed loop.

    Parameters
    ----------
    scenario : a :class:`Scenario`, or the path of a scenario file.
    solver : a name from ``SOLVER_NAMES`` (default ``"panoc"``) or a solver object.
    plant : a name from ``autoberth.plants.PLANTS`` (default ``"kinematic"``; ``"dynamic"``: the
        boat in the scenario's wind and current behind the EVC rig) or a plant.
    config : controller settings (``MpcConfig``); when None, ``MpcConfig.for_plant(plant,
        vessel)``: the defaults on the kinematic plant, and on ``"dynamic"`` / ``"can"`` the
        acceleration weights, stop deceleration and sway / yaw-rate bounds derived from the
        vessel model's capability.
    realtime : give PANOC its wall-clock cap (``PanocSettings.REALTIME_CAP_MS``).
    record_predictions : keep each step's predicted horizon (for ``Run.save(animate=True)``).
    progress : called as ``progress(t, time_limit)`` after every step.
    vessel : the vessel file (or ``VesselModel``) of the dynamic plant; default
        ``vessels/cranchi-e41.toml``.
    bus : ``plant="can"``: the bus faults (``autoberth.bus.rig.BusFaults``: drop, delay, garbage,
        silent_after, seed); None for a perfect bus.
    geodesy : ``plant="can"``: ``"wgs84"`` (pymap3d, exact) or ``"equirectangular"`` (the
        thesis's eqs. 3.30-3.33) between the local frame and latitude/longitude.
    perception : None (default: the scenario's ``[perception] traffic``, itself ``"truth"``
        by default: the controller knows every vessel exactly), ``"truth"``, ``"ais"``,
        ``"radar"`` or ``"fused"`` (AIS, radar and lidar): the controller sees the tracks of
        those sensors (the scenario's ``[perception]`` table), each vessel an ellipse grown
        with its track's uncertainty; contacts and metrics stay against the true vessels. The
        outputs then gain ``tracks.csv``.

    Returns
    -------
    Run

    Raises
    ------
    autoberth.ScenarioError
        A bad scenario or vessel file, or wind and current on a plant that ignores them.
    autoberth.PlanningError
        No path from the start.
    """
    return Run(simulate(scenario, solver=solver, plant=plant, config=config, realtime=realtime,
                        record_predictions=record_predictions, progress=progress, vessel=vessel,
                        bus=bus, geodesy=geodesy, perception=perception))


@dataclass(frozen=True, eq=False)
class Run:
    """One docking run: its arrays, its metrics and its outputs.

    Attributes
    ----------
    result : the :class:`autoberth.sim.RunResult` (every array of the run).
    """

    result: sim.RunResult

    @property
    def scenario(self) -> Scenario:
        return self.result.scenario

    @property
    def docked(self) -> bool:
        return bool(self.result.docked)

    @property
    def reason(self) -> str:
        """Why the run ended: "docked", "contact", "time limit"."""
        return self.result.reason

    @property
    def trajectory(self) -> np.ndarray:
        """(K, 7) rows t, x, y, psi, u, v, r: the columns of ``trajectory.csv``."""
        r = self.result
        return np.column_stack([r.t, r.eta, r.nu])

    @cached_property
    def _metrics(self) -> dict:
        from .outputs.metrics import compute_metrics

        return compute_metrics(self.result)

    def metrics(self) -> dict:
        """The ``metrics.json`` dictionary (docs/scenario-format.md): plain JSON values."""
        return dict(self._metrics)

    def save(self, out_dir: str | Path, *, animate: bool = False) -> Path:
        """Write the run outputs into ``out_dir``: trajectory.csv, metrics.json, events.csv,
        run.png and, with ``animate``, run.gif. Returns the folder."""
        from .outputs import write_outputs

        write_outputs(self.result, out_dir, animate=animate)
        return Path(out_dir)

    def __repr__(self) -> str:
        m = self._metrics
        return (f"Run({self.scenario.name!r}, {m['reason']}, solver={m['solver']!r}, "
                f"final error {m['final_position_error_m']:.3f} m / {m['final_heading_error_deg']:.2f} deg)")
