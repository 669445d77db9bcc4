"""Plants behind one interface: ``step(eta, nu, dt) -> eta_next``.

The kinematic plant is the thesis's one-to-one Python environment: the MPC's own model and RK4,
so the boat goes exactly where the first command says. Dynamic plants and the CAN rig come later
behind the same interface.
"""
from __future__ import annotations

from typing import Protocol

import numpy as np

from .ocp import Formulation, Sizes


class Plant(Protocol):
    name: str

    def step(self, eta: np.ndarray, nu: np.ndarray, dt: float) -> np.ndarray: ...


class KinematicPlant:
    """eta_dot = R(psi) nu, integrated by the formulation's RK4 step."""

    name = "kinematic"

    def __init__(self, dt: float):
        self._step = Formulation(Sizes(dt=dt)).step
        self.dt = dt

    def step(self, eta: np.ndarray, nu: np.ndarray, dt: float) -> np.ndarray:
        if dt != self.dt:
            raise ValueError(f"KinematicPlant was built for dt = {self.dt} s, got {dt}")
        nu = np.asarray(nu, float)
        if nu.shape != (3,) or not np.all(np.isfinite(nu)):
            raise ValueError(f"plant command must be 3 finite numbers, got {nu!r}")
        return np.asarray(self._step(np.asarray(eta, float), nu)).ravel()
