"""Plants behind one interface (:class:`Plant`): the boat the controller drives.

A plant owns its state. ``reset`` puts it at a pose; ``step`` applies a command (body velocity
setpoint) for one control period ``dt`` and returns what is measured afterwards. The
kinematic plant is the thesis's one-to-one Python environment: the MPC's own model and RK4, so
the boat goes exactly where the first command says and the measured velocity is the command.
A dynamic plant and the CAN rig slot in behind the same interface.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .ocp import Formulation, Sizes

__all__ = ["KinematicPlant", "Measurement", "PLANTS", "Plant", "Setpoint", "check_environment",
           "make_plant"]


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
    def hold(cls, eta, nu=(0.0, 0.0, 0.0)) -> "Setpoint":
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


#: plant name -> factory(dt)
PLANTS = {KinematicPlant.name: KinematicPlant}


def make_plant(name: str, dt: float) -> Plant:
    """A plant by name (see ``PLANTS``)."""
    try:
        return PLANTS[name](dt)
    except KeyError:
        raise ValueError(f"unknown plant {name!r}; choose one of {', '.join(PLANTS)}") from None


def check_environment(scenario, plant) -> None:
    """A scenario with wind or current on a plant that ignores them is refused, not run as if
    the water were calm. ``plant`` is a Plant or a name in ``PLANTS``.

    Raises
    ------
    autoberth.ScenarioError
        One line naming the file, the environment and the plant.
    """
    from .scenario import ScenarioError

    env = scenario.environment
    cls = PLANTS.get(plant) if isinstance(plant, str) else plant
    if env is None or env.calm or cls is None or getattr(cls, "uses_environment", False):
        return
    speed, direction = env.wind
    raise ScenarioError(
        f"{scenario.source}: environment: wind {speed:g} m/s from {np.degrees(direction):g} deg and "
        f"current ({env.current[0]:g}, {env.current[1]:g}) m/s would be ignored: the {cls.name} "
        f"plant has no wind or current (remove [environment], or choose a plant that models them)")
