"""The true world of a run: traffic that moves (and stops or turns on events), obstacles that
appear or go. The controller sees snapshots of it at the current time and nothing ahead.

A vessel with ``behaviour = "colreg"`` also watches our boat (``advance(t, own=...)``): when it
is the give-way vessel of the encounter (``colreg``: head-on, crossing with us on its starboard
side, or overtaking us), once the CPA is ``COLREG_ACT_TCPA`` s away or less, it alters course,
the least of 5°, 10°, ... 90° that gives a CPA of
``traffic_margin + COLREG_EXTRA`` hull to hull (to starboard; an overtaker either way, starboard
first), or, when no alteration does, slows to half, a quarter, then stops (Rule 8(e)); it
stands on otherwise. A larger alteration is chosen when the one in force no longer suffices;
when the encounter is over it resumes its scripted velocity. Its timed events still apply.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from .. import colreg
from ..scenario import Event, Harbor, Scenario, Traffic

COLREG_EXTRA = 2.0  # m beyond the traffic margin that a give-way vessel aims its CPA at
COLREG_ACT_TCPA = 60.0  # s: a give-way vessel acts once the CPA is this close in time
_ALTERATIONS = tuple(range(5, 91, 5))  # degrees a give-way vessel tries, least first
_SLOWER = (0.5, 0.25, 0.0)  # its speed factors when no alteration gives the CPA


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
        # colreg vessels: the scripted vessel (velocity, heading) it resumes, its manoeuvre
        # (alteration in degrees, + to port, and speed factor) or None, and its classifier
        self._script: dict[int, Traffic] = {i: v for i, v in enumerate(scenario.traffic)
                                            if v.behaviour == "colreg"}
        self._manoeuvre: dict[int, tuple[int, float] | None] = dict.fromkeys(self._script)
        self._trackers = {i: colreg.EncounterTracker(h.traffic_margin) for i in self._script}

    def advance(self, t: float, own=None) -> list[dict]:
        """Apply every event due by time t; return a log entry for each. ``own``: our boat's
        true pose and velocity over ground ``(eta, (vx, vy))`` at t, which the colreg vessels
        react to (None: they keep their script)."""
        fired = []
        while self._pending and self._pending[0].at <= t + 1e-9:
            ev = self._pending.pop(0)
            fired.append({"t": float(ev.at), "event": ev.kind, "detail": self._apply(ev)})
        if own is not None and self._script:
            fired += self._seamanship(t, own)
        return fired

    def _set(self, i: int, t: float, new: Traffic) -> None:
        t0, p0, v = self._vessels[i]
        self._vessels[i] = (t, p0 + (t - t0) * np.asarray(v.velocity, float), new)

    def _seamanship(self, t: float, own) -> list[dict]:
        """The colreg vessels' decisions at time t (module docstring)."""
        eta, vel = own
        us = colreg.Ship.own(eta, vel, self.scenario.vessel.length, self.scenario.vessel.beam)
        need = self._harbor.traffic_margin + COLREG_EXTRA
        log = []
        now = self.traffic(t)
        for i, script in self._script.items():
            tr = now[i]
            label = tr.name or f"vessel {i}"
            tracker = self._trackers[i]
            # classified as it would sail on its script: the encounter lasts until resuming is safe
            tracker.update(t, colreg.Ship.traffic(replace(tr, velocity=script.velocity,
                                                          heading=script.heading)), [us])
            cls = tracker.classes[0]
            current = self._manoeuvre[i]
            if cls not in colreg.GIVE_WAY_CLASSES:
                if current is not None:  # the encounter is over: back to the script
                    self._manoeuvre[i] = None
                    self._set(i, t, replace(tr, velocity=script.velocity, heading=script.heading))
                    log.append({"t": t, "event": "traffic", "detail": f"{label} resumes its course"})
                continue
            if current is not None and self._cpa(tr, current, script, us) >= need:
                continue
            pair = tracker.states[0].pair
            if current is None and pair is not None and pair.tcpa > COLREG_ACT_TCPA:
                continue  # not yet: it acts when the CPA is a minute away
            choice = self._choose(tr, script, us, need, cls, current)
            if choice == current:
                continue
            self._manoeuvre[i] = choice
            velocity, heading = self._apply_manoeuvre(script, choice)
            self._set(i, t, replace(tr, velocity=velocity, heading=heading))
            turn, factor = choice
            what = (f"{abs(turn)}° to {'port' if turn > 0 else 'starboard'}" if turn
                    else "stops" if factor == 0 else f"slows to {factor * 100:.0f} %")
            log.append({"t": t, "event": "traffic", "detail": f"{label} gives way ({cls}): {what}"})
        return log

    @staticmethod
    def _apply_manoeuvre(script: Traffic, m: tuple[int, float]) -> tuple[tuple[float, float], float]:
        turn, factor = math.radians(m[0]), m[1]
        c, s = math.cos(turn), math.sin(turn)
        vx, vy = script.velocity
        velocity = (factor * (c * vx - s * vy), factor * (s * vx + c * vy))
        return velocity, script.heading + turn

    def _cpa(self, tr: Traffic, m: tuple[int, float], script: Traffic, us) -> float:
        velocity, heading = self._apply_manoeuvre(script, m)
        g = colreg.measure(colreg.Ship.traffic(replace(tr, velocity=velocity, heading=heading)), us)
        return math.inf if not math.isfinite(g.tcpa) or g.tcpa <= 0 else g.dcpa

    def _choose(self, tr: Traffic, script: Traffic, us, need: float, cls: str,
                current: tuple[int, float] | None) -> tuple[int, float]:
        """The least manoeuvre (no smaller than the one in force) that gives the CPA ``need``."""
        least = abs(current[0]) if current is not None and current[1] == 1.0 else 0
        if current is None or current[1] == 1.0:
            for a in _ALTERATIONS:
                if a <= least:
                    continue
                for turn in ((-a, a) if cls == "overtaking" else (-a,)):
                    if self._cpa(tr, (turn, 1.0), script, us) >= need:
                        return (turn, 1.0)
        for factor in _SLOWER:
            if current is not None and current[1] != 1.0 and factor >= current[1]:
                continue
            if factor == 0.0 or self._cpa(tr, (0, factor), script, us) >= need:
                return (0, factor)
        return current if current is not None else (0, 0.0)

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
        base = self._script.get(ev.vessel, v)  # a colreg vessel: the event changes its script
        new = replace(v, velocity=(ev.velocity[0], ev.velocity[1]) if ev.velocity is not None else base.velocity,
                      heading=ev.heading if ev.heading is not None else base.heading)
        if ev.vessel in self._script:
            self._script[ev.vessel] = replace(base, velocity=new.velocity, heading=new.heading)
            self._manoeuvre[ev.vessel] = None  # decided again at the next step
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
