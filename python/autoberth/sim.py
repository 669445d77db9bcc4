"""The closed loop: world (traffic) + plant + controller -> a run."""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .scenario import Scenario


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
    solver_status: list[str]  # (K-1,) status per step ("converged", "max_iterations", ...)
    solver_failures: int
    fallbacks: dict[str, int]  # e.g. {"shifted_plan": 0, "controlled_stop": 0}
    docked: bool
    path: np.ndarray  # (M, 2) planned path (the last re-plan)
    padded_obstacles: list[np.ndarray]  # padded polygons used by the planner (for plots)
    padded_boundary: np.ndarray
    predictions: list[np.ndarray] = field(default_factory=list)  # (N+1, 3) predicted poses per step
    reason: str = ""  # why the run ended: "docked", "time limit", "contact", ...
