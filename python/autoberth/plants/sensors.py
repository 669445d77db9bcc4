"""What the controller sees of the true state: a scenario's ``[sensors]`` (noise and latency).

:class:`SensorModel` keeps the recent true states; :meth:`SensorModel.measure` returns the state
``latency`` seconds ago (the latest record at or before then) with seeded Gaussian noise on x, y
(``position_noise`` m) and the heading (``heading_noise`` rad). The velocity is reported delayed
but without noise. The same seed gives the same noise, so a run stays reproducible.
"""
from __future__ import annotations

from collections import deque

import numpy as np

__all__ = ["SensorModel"]


class SensorModel:
    def __init__(self, sensors=None):
        self.position_noise = float(getattr(sensors, "position_noise", 0.0))
        self.heading_noise = float(getattr(sensors, "heading_noise", 0.0))
        self.latency = float(getattr(sensors, "latency", 0.0))
        self.seed = int(getattr(sensors, "seed", 0))
        self.reset()

    def reset(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.history: deque = deque()

    def record(self, t: float, eta, nu) -> None:
        """Keep the true state at time ``t`` (called at every integration point)."""
        self.history.append((t, eta, nu))
        horizon = t - self.latency - 1.0  # keep a second beyond the latency
        while len(self.history) > 2 and self.history[1][0] <= horizon:
            self.history.popleft()

    def measure(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(eta, nu) as measured at time ``t``."""
        when = t - self.latency
        eta, nu = self.history[0][1], self.history[0][2]
        for rec in reversed(self.history):
            if rec[0] <= when + 1e-9:
                eta, nu = rec[1], rec[2]
                break
        eta = np.array(eta, float)
        if self.position_noise > 0:
            eta[:2] += self.rng.normal(0.0, self.position_noise, 2)
        if self.heading_noise > 0:
            eta[2] += self.rng.normal(0.0, self.heading_noise)
        return eta, np.array(nu, float)
