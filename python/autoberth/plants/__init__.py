"""Plants behind one interface (:class:`Plant`): the boat the controller drives.

A plant owns its state. ``reset`` puts it at a pose; ``step`` applies a command (body velocity
setpoint) for one control period ``dt`` and returns what is measured afterwards. The
kinematic plant is the thesis's one-to-one Python environment: the MPC's own model and RK4, so
the boat goes exactly where the first command says and the measured velocity is the command.

The dynamic plant (:class:`DynamicPlant`, ``"dynamic"``) is a boat in the water behind the EVC
rig: the rig (``autoberth.plants.rig``) turns each period's Table 3.1 setpoints into demanded forces at
50 Hz, the allocation and drives (``autoberth.plants.dynamics``) produce them, and the hull moves under
them and under the scenario's wind and current; the measurement goes through the scenario's
sensors (``autoberth.plants.sensors``). Its vessel is a file (``autoberth.plants.vessel_model``, default
``vessels/cranchi-e41.toml``).

Driving a DynamicPlant from a bus (a CAN rig thread): call ``reset(eta)`` once, then
``substep(setpoint)`` every 1 / ``tick_rate`` s of simulated time with the latest Setpoint
received (None keeps the last one; a new object restarts the rig's period), and publish
``measure()`` (the sensors' view now) or read ``eta_true`` / ``nu_true``. ``step(nu, setpoint)``
is the same loop run for one control period: a setpoint, then ticks until ``dt`` has passed.
``stats()`` reports the environment, the rig's tracking and saturation, and the command /
actual velocity mismatch (per ``step``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..ocp import Formulation, Sizes
from .dynamics import Boat
from .rig import Rig
from .sensors import SensorModel
from .vessel_model import VesselModel, load_vessel

__all__ = ["DynamicPlant", "KinematicPlant", "Measurement", "PLANTS", "Plant", "Setpoint",
           "check_environment", "make_plant"]


@dataclass(frozen=True)
class Measurement:
    """What the plant reports after a step."""

    eta: np.ndarray  # (3,) x, y (m), psi (rad)
    nu: np.ndarray  # (3,) u, v, r body velocity


@dataclass(frozen=True)
class Setpoint:
    """The MPC's setpoints for one control period, as the thesis's Table 3.1 sends them to the
    EVC rig: pose and body velocity "current" (0, now) and "next" (1, one period ahead, from the
    MPC's own prediction). ``nu0`` is the command applied over this period."""

    eta0: np.ndarray  # (3,) x, y (m), psi (rad) where the boat is measured to be now
    nu0: np.ndarray  # (3,) u, v, r commanded over this period
    eta1: np.ndarray  # (3,) the predicted pose one period ahead
    nu1: np.ndarray  # (3,) the plan's command for the next period

    @classmethod
    def hold(cls, eta, nu=(0.0, 0.0, 0.0)) -> Setpoint:
        """Stay at ``eta`` (no prediction available)."""
        eta, nu = np.asarray(eta, float), np.asarray(nu, float)
        return cls(eta0=eta, nu0=nu, eta1=eta, nu1=nu)


@runtime_checkable
class Plant(Protocol):
    """The boat: ``reset(eta)`` once, then ``step(nu_cmd, setpoint)`` every ``dt`` seconds.

    ``nu_cmd`` is the command (body velocity) for the period. ``setpoint`` carries the full
    Table 3.1 setpoints for plants that track a pose (a dynamic plant behind an EVC rig); the
    kinematic plant ignores it.
    """

    name: str
    dt: float  # s, the control period the plant advances per step
    uses_environment: bool  # whether wind and current act on it

    def reset(self, eta: np.ndarray) -> Measurement: ...

    def step(self, nu_cmd: np.ndarray, setpoint: Setpoint | None = None) -> Measurement: ...


class KinematicPlant:
    """eta_dot = R(psi) nu, integrated by the formulation's RK4 step; nu is the command."""

    name = "kinematic"
    uses_environment = False  # the MPC's own model: no forces, so no wind or current

    def __init__(self, dt: float):
        self.dt = float(dt)
        self._step = Formulation(Sizes(dt=self.dt)).step
        self._eta = np.zeros(3)

    def reset(self, eta) -> Measurement:
        eta = np.asarray(eta, float).reshape(-1)
        if eta.shape != (3,) or not np.all(np.isfinite(eta)):
            raise ValueError(f"plant pose must be 3 finite numbers, got {eta!r}")
        self._eta = eta.copy()
        return Measurement(eta=self._eta.copy(), nu=np.zeros(3))

    def step(self, nu_cmd, setpoint: Setpoint | None = None) -> Measurement:
        nu = np.asarray(nu_cmd, float)
        if nu.shape != (3,) or not np.all(np.isfinite(nu)):
            raise ValueError(f"plant command must be 3 finite numbers, got {nu!r}")
        self._eta = np.asarray(self._step(self._eta, nu)).ravel()
        return Measurement(eta=self._eta.copy(), nu=nu.copy())


class DynamicPlant:
    """A 3-DOF boat in wind and current behind the EVC rig (see the module docstring).

    Parameters
    ----------
    dt : the control period (s) one ``step`` advances.
    vessel : a :class:`autoberth.plants.vessel_model.VesselModel`, a vessel file, or None for
        ``vessels/cranchi-e41.toml``.
    environment : a scenario's ``Environment`` (wind, current, gusts, seed), or None for calm.
    sensors : a scenario's ``Sensors`` (noise, latency, seed), or None for ideal sensors.
    """

    name = "dynamic"
    uses_environment = True
    _setpoint: Setpoint | None  # the rig's current setpoint (set by reset)
    _period_cmd: np.ndarray | None  # the command of the period under way

    def __init__(self, dt: float, *, vessel=None, environment=None, sensors=None):
        self.dt = float(dt)
        self.vessel = vessel if isinstance(vessel, VesselModel) else load_vessel(vessel)
        self.environment, self.sensor_spec = environment, sensors
        self.tick_rate = self.vessel.rig.rate  # Hz
        self.boat = Boat(self.vessel, environment)
        self.rig = Rig(self.vessel, self.dt)
        self.sensors = SensorModel(sensors)
        self.reset(np.zeros(3))

    @classmethod
    def for_scenario(cls, dt: float, scenario, vessel=None) -> DynamicPlant:
        """The plant of ``scenario``: its environment and sensors, and ``vessel``."""
        return cls(dt, vessel=vessel, environment=scenario.environment, sensors=scenario.sensors)

    # -- the Plant interface ----------------------------------------------------------------
    def reset(self, eta) -> Measurement:
        eta = np.asarray(eta, float).reshape(-1)
        if eta.shape != (3,) or not np.all(np.isfinite(eta)):
            raise ValueError(f"plant pose must be 3 finite numbers, got {eta!r}")
        self.boat.reset(eta)
        self.rig = Rig(self.vessel, self.dt)
        self.rig.reset(self.boat.eta)
        self.sensors.reset()
        self.sensors.record(0.0, self.boat.eta, self.boat.nu)
        self._setpoint, self._next_tick, self._steps = None, 0.0, 0
        self._period_sum, self._period_time, self._period_cmd = [0.0, 0.0, 0.0], 0.0, None
        self._mismatch_sq, self._mismatch_max, self._mismatch_n = [0.0] * 3, [0.0] * 3, 0
        self._wind_range = [self.boat.wind_now()] * 2
        return self.measure()

    def step(self, nu_cmd, setpoint: Setpoint | None = None) -> Measurement:
        nu = np.asarray(nu_cmd, float)
        if nu.shape != (3,) or not np.all(np.isfinite(nu)):
            raise ValueError(f"plant command must be 3 finite numbers, got {nu!r}")
        if setpoint is None:  # no prediction: hold the command from where the boat is
            eta0 = np.asarray(self.boat.eta, float)
            c, s = np.cos(eta0[2]), np.sin(eta0[2])
            eta1 = eta0 + self.dt * np.array([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]])
            setpoint = Setpoint(eta0=eta0, nu0=nu, eta1=eta1, nu1=nu)
        self._new_setpoint(setpoint)
        self._steps += 1
        self._period_sum, self._period_time = [0.0, 0.0, 0.0], 0.0
        self.advance(self._steps * self.dt)
        self._period_cmd = nu
        self._close_period()
        return self.measure()

    def _close_period(self) -> None:
        """Count the mismatch of the period that ends now: its command against the boat's mean
        velocity over it."""
        cmd, self._period_cmd = self._period_cmd, None
        if cmd is None or self._period_time <= 0.0:
            return
        mean = [x / max(self._period_time, 1e-12) for x in self._period_sum]
        for i in range(3):
            e = abs(mean[i] - float(cmd[i]))
            self._mismatch_sq[i] += e * e
            self._mismatch_max[i] = max(self._mismatch_max[i], e)
        self._mismatch_n += 1

    # -- the bus hook --------------------------------------------------------------------------
    def substep(self, setpoint: Setpoint | None = None) -> None:
        """One rig tick and 1 / ``tick_rate`` s of motion; a new ``setpoint`` object first
        restarts the rig's period (None: keep tracking the last one)."""
        if setpoint is not None and setpoint is not self._setpoint:
            self._close_period()  # driven from a bus: a period ends where the next setpoint arrives
            self._new_setpoint(setpoint)
            self._period_cmd = setpoint.nu0
            self._period_sum, self._period_time = [0.0, 0.0, 0.0], 0.0
        self._tick()
        self._integrate(self._next_tick - self.boat.t)

    def advance(self, t_end: float) -> None:
        """Run the rig's ticks and the boat until time ``t_end`` (s)."""
        while self.boat.t < t_end - 1e-9:
            if self.boat.t >= self._next_tick - 1e-9:
                self._tick()
            self._integrate(min(self._next_tick, t_end) - self.boat.t)

    def measure(self) -> Measurement:
        """What the sensors report now."""
        eta, nu = self.sensors.measure(self.boat.t)
        return Measurement(eta=eta, nu=nu)

    @property
    def eta_true(self) -> np.ndarray:
        return np.array(self.boat.eta)

    @property
    def nu_true(self) -> np.ndarray:
        return np.array(self.boat.nu)

    @property
    def t(self) -> float:
        return self.boat.t

    def _new_setpoint(self, setpoint: Setpoint) -> None:
        self._setpoint = setpoint
        self.rig.setpoint(setpoint, self.boat.eta)

    def _tick(self) -> None:
        tau = self.rig.tick(self.boat.eta, self.boat.nu, 1.0 / self.tick_rate)
        achievable = self.boat.demand(tau)
        self.rig.saturated(achievable, self.boat.actuator_force())
        self._next_tick += 1.0 / self.tick_rate

    def _integrate(self, h: float) -> None:
        if h <= 0:
            return
        self.boat.advance(h)
        nu = self.boat.nu
        for i in range(3):
            self._period_sum[i] += nu[i] * h
        self._period_time += h
        self.sensors.record(self.boat.t, self.boat.eta, nu)
        w = self.boat.wind_now()
        self._wind_range = [min(self._wind_range[0], w), max(self._wind_range[1], w)]

    def stats(self) -> dict:
        """The run's environment, the rig's tracking errors and saturation counts, and the
        mismatch between each step's command and the mean actual velocity over the step."""
        env, b = self.environment, self.boat
        n = max(self._mismatch_n, 1)
        rig = self.rig.stats.summary()
        rig.update(rate_hz=self.tick_rate, shifts=[d.shifts for d in b.drives],
                   final_speed_mps=float(np.hypot(*b.nu[:2])), final_yaw_rate_radps=float(b.nu[2]))
        return {
            "vessel": self.vessel.name,
            "vessel_file": self.vessel.source,
            "environment": {
                "wind_speed_mps": b.wind_speed, "wind_from_deg": float(np.degrees(b.wind_from)) % 360.0,
                "current_mps": list(b.current), "gusts": b.gusts is not None,
                "gust_std_mps": float(np.sqrt(b.gusts.variance)) if b.gusts is not None else 0.0,
                "wind_speed_range_mps": list(self._wind_range),
                "seed": int(getattr(env, "seed", 0)),
            },
            "rig": rig,
            "velocity_mismatch": {
                "steps": self._mismatch_n,
                "rms": [float(np.sqrt(x / n)) for x in self._mismatch_sq],
                "max": list(self._mismatch_max),
            },
        }


#: plant name -> the plant's class (``make_plant`` builds it)
PLANTS = {KinematicPlant.name: KinematicPlant, DynamicPlant.name: DynamicPlant}


def make_plant(name: str, dt: float, *, scenario=None, vessel=None) -> Plant:
    """A plant by name (see ``PLANTS``).

    Parameters
    ----------
    name : a key of ``PLANTS``.
    dt : the control period (s).
    scenario : the scenario whose environment and sensors a plant that models them uses (a
        class with ``for_scenario``); None for calm water and ideal sensors.
    vessel : a vessel file or ``VesselModel`` for such a plant (default vessels/cranchi-e41.toml).

    Raises
    ------
    ValueError
        An unknown name, or a vessel for a plant that has none.
    autoberth.plants.vessel_model.VesselError
        A bad vessel file (one line).
    """
    try:
        cls = PLANTS[name]
    except KeyError:
        raise ValueError(f"unknown plant {name!r}; choose one of {', '.join(PLANTS)}") from None
    build = getattr(cls, "for_scenario", None)
    if build is None:
        if vessel is not None:
            raise ValueError(f"the {name} plant takes no vessel file (it is the MPC's own model)")
        return cls(dt)
    if scenario is None:
        return cls(dt, vessel=vessel)
    return build(dt, scenario, vessel=vessel)


def check_environment(scenario, plant) -> None:
    """A scenario with wind or current on a plant that ignores them is refused, not run as if
    the water were calm. ``plant`` is a Plant or a name in ``PLANTS``.

    Raises
    ------
    autoberth.ScenarioError
        One line naming the file, the environment and the plant.
    """
    from ..scenario import ScenarioError

    env = scenario.environment
    cls = PLANTS.get(plant) if isinstance(plant, str) else plant
    if env is None or env.calm or cls is None or getattr(cls, "uses_environment", False):
        return
    speed, direction = env.wind
    name = plant if isinstance(plant, str) else plant.name
    raise ScenarioError(
        f"{scenario.source}: environment: wind {speed:g} m/s from {np.degrees(direction):g} deg and "
        f"current ({env.current[0]:g}, {env.current[1]:g}) m/s would be ignored: the {name} "
        f"plant has no wind or current (remove [environment], or choose a plant that models them)")
