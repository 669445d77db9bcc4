"""The true world of a run: traffic that moves (and stops or turns on events), obstacles that
appear or go. The controller sees snapshots of it at the current time and nothing ahead."""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..scenario import Event, Harbor, Scenario, Traffic


def _vector(name: str, x, labels: str) -> np.ndarray:
    """3 finite numbers, or ValueError naming them, e.g. "eta must be 3 finite numbers (x, y, psi)"."""
    try:
        v = np.asarray(x, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be 3 finite numbers ({labels}), got {x!r}") from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be 3 finite numbers ({labels}), got {v.tolist()}")
    return v


@dataclass(frozen=True, eq=False)
class Snapshot:
    """The world as the controller sees it at time ``t``: the measured pose and velocity, the
    traffic as it is now and the harbor in force. Validated when built."""

    t: float  # s
    eta: np.ndarray  # (3,) x, y (m), psi (rad)
    nu: np.ndarray  # (3,) u, v, r: the body velocity over the last step
    traffic: tuple[Traffic, ...] = ()
    harbor: Harbor | None = None  # None: the scenario's

    def __post_init__(self) -> None:
        object.__setattr__(self, "eta", _vector("eta", self.eta, "x, y, psi"))
        object.__setattr__(self, "nu", _vector("nu_prev", self.nu, "u, v, r"))
        t = self.t
        if isinstance(t, bool) or not isinstance(t, (int, float, np.integer, np.floating)) \
                or not math.isfinite(t) or t < 0:
            raise ValueError(f"t must be a finite time >= 0 s, got {t!r}")
        object.__setattr__(self, "t", float(t))
        object.__setattr__(self, "traffic", tuple(self.traffic))


class World:
    """Piecewise constant-velocity traffic and a harbor that changes on timed events."""

    def __init__(self, scenario: Scenario):
        self.scenario = scenario
        h = scenario.harbor
        names = h.obstacle_names or (None,) * len(h.obstacles)
        self._obstacles: list[tuple[str | None, tuple]] = list(zip(names, h.obstacles))
        # per vessel: (time of the last change, position then, current Traffic with that velocity)
        self._vessels = [(0.0, np.asarray(v.center, float), v) for v in scenario.traffic]
        self._pending: list[Event] = sorted(scenario.events, key=lambda e: e.at)
        self.version = 0  # bumps whenever the harbor changes
        self._harbor = h

    def advance(self, t: float) -> list[dict]:
        """Apply every event due by time t; return a log entry for each."""
        fired = []
        while self._pending and self._pending[0].at <= t + 1e-9:
            ev = self._pending.pop(0)
            fired.append({"t": float(ev.at), "event": ev.kind, "detail": self._apply(ev)})
        return fired

    def _apply(self, ev: Event) -> str:
        if ev.kind == "add_obstacle":
            assert ev.polygon is not None  # Event checks it for add_obstacle
            self._obstacles.append((ev.name, ev.polygon))
            self._bump()
            return f"obstacle {ev.name or len(self._obstacles) - 1!s} appears"
        if ev.kind == "remove_obstacle":
            before = len(self._obstacles)
            self._obstacles = [(n, p) for n, p in self._obstacles if n != ev.name]
            self._bump()
            return f"obstacle {ev.name} removed" if len(self._obstacles) < before else f"{ev.name} was not there"
        assert ev.vessel is not None  # the rest are traffic events, on a vessel
        t0, p0, v = self._vessels[ev.vessel]
        pos = p0 + (ev.at - t0) * np.asarray(v.velocity, float)
        new = replace(v, velocity=(ev.velocity[0], ev.velocity[1]) if ev.velocity is not None else v.velocity,
                      heading=ev.heading if ev.heading is not None else v.heading)
        self._vessels[ev.vessel] = (ev.at, pos, new)
        label = v.name or f"vessel {ev.vessel}"
        speed = float(np.hypot(*new.velocity))
        return f"{label} {'stops' if speed < 1e-9 else 'changes course'} (speed {speed:.2f} m/s)"

    def _bump(self) -> None:
        """The harbor in force with the obstacles now; everything else about it (boundary,
        margin, speed limit, origin) stays as it was."""
        self.version += 1
        self._harbor = replace(self._harbor, obstacles=tuple(p for _, p in self._obstacles),
                               obstacle_names=tuple(n for n, _ in self._obstacles))

    @property
    def harbor(self) -> Harbor:
        return self._harbor

    def snapshot(self, t: float, eta, nu) -> Snapshot:
        """What the controller sees at t: the boat's state and the world now."""
        return Snapshot(t=t, eta=eta, nu=nu, traffic=self.traffic(t), harbor=self.harbor)

    def traffic(self, t: float) -> tuple[Traffic, ...]:
        """Snapshots at time t: ``center`` is the position at t, ``velocity`` the current one."""
        out = []
        for t0, p0, v in self._vessels:
            pos = p0 + (t - t0) * np.asarray(v.velocity, float)
            out.append(replace(v, center=(float(pos[0]), float(pos[1]))))
        return tuple(out)
