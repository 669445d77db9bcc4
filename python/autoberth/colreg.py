"""COLREG encounter classes: how one vessel meets another, from the first one's point of view.

``measure`` gives the geometry of a pair at one instant: the relative bearing, the relative
course, the closest point of approach (CPA: ``dcpa`` hull to hull, ``tcpa``) of both at constant
velocity. ``candidate`` turns it into one of :data:`CLASSES` (Rules 13, 14 and 15):

- ``overtaking``: we come up on the other from more than 22.5° abaft its beam (Rule 13);
- ``being overtaken``: it comes up on us so;
- ``head-on``: it is within 22.5° of our bow on a reciprocal course, within 22.5° (Rule 14);
- ``crossing give-way``: otherwise, it is on our starboard side (Rule 15: we keep out of its way);
- ``crossing stand-on``: otherwise, on our port side;
- ``safe``: no risk of collision: it is stopped, or the CPA is past, farther than
  :data:`RISK_TIME` ahead, or farther than the risk distance hull to hull
  (``traffic_margin + RISK_EXTRA``).

:class:`EncounterTracker` adds the hysteresis: a class must be the candidate for
:data:`ENTER_HOLD` s before it is taken, and once taken it is kept for the whole encounter
(Rule 13(d): an overtaking stays one "until finally past and clear"), until the pair is clear
(the CPA is past, or more than :data:`EXIT_FACTOR` times the risk distance, or beyond
``EXIT_FACTOR * RISK_TIME``) for :data:`EXIT_HOLD` s; a new encounter with the same vessel can
begin :data:`REENTRY_HOLD` s later at the earliest (at once on a collision course, a CPA of
zero or less). A class therefore does not flicker.

Angles are radians in the scenario frame (counter-clockwise from x): a positive relative
bearing is to port, a negative one to starboard.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

__all__ = [
    "CLASSES",
    "ENTER_HOLD",
    "EXIT_FACTOR",
    "EXIT_HOLD",
    "GIVE_WAY_CLASSES",
    "MOVING_SPEED",
    "RISK_EXTRA",
    "REENTRY_HOLD",
    "RISK_TIME",
    "EncounterTracker",
    "Pair",
    "Ship",
    "Timeline",
    "candidate",
    "describe",
    "give_way_party",
    "measure",
    "own_velocities",
    "timeline",
]

CLASSES = ("safe", "head-on", "crossing give-way", "crossing stand-on", "overtaking",
           "being overtaken")
#: classes in which the first vessel keeps out of the other's way (head-on: both alter)
GIVE_WAY_CLASSES = frozenset({"head-on", "crossing give-way", "overtaking"})

MOVING_SPEED = 0.2  # m/s: a slower vessel is stopped (no encounter with it), as MpcConfig.stopped_speed
RISK_TIME = 120.0  # s: a CPA farther ahead than this is no risk yet
RISK_EXTRA = 5.0  # m beyond the traffic margin, hull to hull, within which a CPA is a risk
ENTER_HOLD = 1.0  # s a class must be the candidate before it is taken
EXIT_HOLD = 2.0  # s the pair must be clear before the class returns to safe
EXIT_FACTOR = 2.0  # the risk distance and time, times this, that count as clear
REENTRY_HOLD = 10.0  # s after an encounter ends before the pair can begin another (unless on collision)
ABAFT = math.radians(112.5)  # 22.5° abaft the beam
BOW_SECTOR = math.radians(22.5)  # head-on: within this of the bow ...
RECIPROCAL = math.radians(22.5)  # ... on a course within this of the reciprocal


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@dataclass(frozen=True)
class Ship:
    """A vessel as the classifier sees it: where it is, its velocity over ground, its heading
    and its shape (``"rect"``: half length and half beam; ``"ellipse"``: its semi-axes)."""

    position: tuple[float, float]
    velocity: tuple[float, float]
    heading: float  # rad
    shape: str  # "rect" | "ellipse"
    half: tuple[float, float]  # m along and across its heading

    @property
    def speed(self) -> float:
        return math.hypot(*self.velocity)

    @property
    def course(self) -> float:
        """rad: the direction it moves in, or its heading when it is (nearly) stopped."""
        return math.atan2(self.velocity[1], self.velocity[0]) if self.speed >= MOVING_SPEED \
            else self.heading

    def support(self, n: np.ndarray) -> float:
        """m: how far the shape reaches from its centre along the unit vector ``n``."""
        c, s = math.cos(self.heading), math.sin(self.heading)
        along, across = c * n[0] + s * n[1], -s * n[0] + c * n[1]
        if self.shape == "rect":
            return abs(self.half[0] * along) + abs(self.half[1] * across)
        return math.hypot(self.half[0] * along, self.half[1] * across)

    @classmethod
    def own(cls, eta, velocity, length: float, beam: float) -> Ship:
        return cls((float(eta[0]), float(eta[1])), (float(velocity[0]), float(velocity[1])),
                   float(eta[2]), "rect", (length / 2, beam / 2))

    @classmethod
    def traffic(cls, tr) -> Ship:
        """A ``scenario.Traffic`` snapshot (``center`` is its position now)."""
        return cls((float(tr.center[0]), float(tr.center[1])),
                   (float(tr.velocity[0]), float(tr.velocity[1])), float(tr.heading), "ellipse",
                   (float(tr.semi_axes[0]), float(tr.semi_axes[1])))


@dataclass(frozen=True)
class Pair:
    """The geometry of ``other`` seen from ``own`` at one instant."""

    bearing: float  # rad: other's direction relative to own's course (+ port, - starboard)
    bearing_back: float  # rad: own's direction relative to other's course
    relative_course: float  # rad: other's course minus own's, wrapped
    distance: float  # m between the centres
    dcpa: float  # m hull to hull at the CPA (the shapes' reach along the CPA's line taken off)
    tcpa: float  # s to the CPA (< 0: past; inf: no relative motion)
    other_moving: bool


def measure(own: Ship, other: Ship) -> Pair:
    """The bearing, relative course and CPA of ``other`` from ``own``, both at constant velocity."""
    p = np.subtract(other.position, own.position)
    w = np.subtract(other.velocity, own.velocity)
    w2 = float(w @ w)
    tcpa = -float(p @ w) / w2 if w2 > 1e-9 else math.inf
    at = p + w * tcpa if math.isfinite(tcpa) else p
    d = float(np.hypot(*at))
    if d > 1e-9:
        n = at / d
    elif w2 > 1e-9:
        n = np.array([-w[1], w[0]]) / math.sqrt(w2)
    else:
        n = np.array([1.0, 0.0])
    dcpa = d - own.support(n) - other.support(n)
    return Pair(bearing=_wrap(math.atan2(p[1], p[0]) - own.course),
                bearing_back=_wrap(math.atan2(-p[1], -p[0]) - other.course),
                relative_course=_wrap(other.course - own.course),
                distance=float(np.hypot(*p)), dcpa=dcpa, tcpa=tcpa,
                other_moving=other.speed >= MOVING_SPEED)


def _at_risk(g: Pair, risk_distance: float, factor: float = 1.0) -> bool:
    return (g.other_moving and math.isfinite(g.tcpa) and 0.0 < g.tcpa <= factor * RISK_TIME
            and g.dcpa <= factor * risk_distance)


def candidate(g: Pair, risk_distance: float) -> str:
    """The class this instant's geometry alone gives (no hysteresis)."""
    if not _at_risk(g, risk_distance):
        return "safe"
    if abs(g.bearing_back) > ABAFT:
        return "overtaking"
    if abs(g.bearing) > ABAFT:
        return "being overtaken"
    if abs(g.bearing) <= BOW_SECTOR and abs(_wrap(g.relative_course - math.pi)) <= RECIPROCAL:
        return "head-on"
    return "crossing give-way" if g.bearing < 0 else "crossing stand-on"


def give_way_party(cls: str) -> str:
    """Who keeps out of the way in class ``cls`` (ours): ``"us"``, ``"them"``, ``"both"``
    (head-on) or ``"none"``."""
    return {"head-on": "both", "crossing give-way": "us", "overtaking": "us",
            "crossing stand-on": "them", "being overtaken": "them"}.get(cls, "none")


@dataclass
class _State:
    cls: str = "safe"
    pending: str = "safe"
    since: float = 0.0
    clear_since: float | None = None
    left: float = -math.inf  # when the last encounter ended
    pair: Pair | None = None


@dataclass
class EncounterTracker:
    """Classes with hysteresis for one vessel against several, updated at increasing times.

    ``update(t, own, others)`` returns the changes ``(index, old, new, pair)``; ``classes`` are
    the classes now.
    """

    traffic_margin: float
    states: list[_State] = field(default_factory=list)

    @property
    def risk_distance(self) -> float:
        return self.traffic_margin + RISK_EXTRA

    @property
    def classes(self) -> list[str]:
        return [s.cls for s in self.states]

    def update(self, t: float, own: Ship, others) -> list[tuple[int, str, str, Pair]]:
        others = list(others)
        while len(self.states) < len(others):
            self.states.append(_State(since=t))
        changes = []
        for i, other in enumerate(others):
            st, g = self.states[i], measure(own, other)
            st.pair = g
            if st.cls == "safe":
                c = candidate(g, self.risk_distance)
                if c != st.pending:
                    st.pending, st.since = c, t
                settled = t - st.left >= REENTRY_HOLD - 1e-9 or g.dcpa <= 0.0
                if c != "safe" and settled and t - st.since >= ENTER_HOLD - 1e-9:
                    changes.append((i, st.cls, c, g))
                    st.cls, st.clear_since = c, None
            else:
                clear = not _at_risk(g, self.risk_distance, EXIT_FACTOR)
                if not clear:
                    st.clear_since = None
                elif st.clear_since is None:
                    st.clear_since = t
                if st.clear_since is not None and t - st.clear_since >= EXIT_HOLD - 1e-9:
                    changes.append((i, st.cls, "safe", g))
                    st.cls, st.pending, st.since, st.left = "safe", "safe", t, t
        return changes


def describe(name: str, old: str, new: str, g: Pair) -> str:
    """The ``events.csv`` detail of a class change."""
    side = "port" if g.bearing > 0 else "starboard"
    tcpa = f"{g.tcpa:.0f} s" if math.isfinite(g.tcpa) else "none"
    return (f"{name}: {old} -> {new} (bearing {abs(math.degrees(g.bearing)):.0f}° {side}, "
            f"DCPA {g.dcpa:.1f} m, TCPA {tcpa})")


@dataclass(frozen=True)
class Timeline:
    """The encounter classes of a run, per row and vessel, and the class changes as events."""

    classes: list[list[str]]  # [row][vessel]
    pairs: list[list[Pair]]  # [row][vessel]: the geometry at that row
    events: list[dict]  # {"t", "event": "encounter", "detail"}


def own_velocities(t, eta) -> np.ndarray:
    """(K, 2) our velocity over ground per row: the last step's displacement over its time
    (row 0: at rest, as every run starts)."""
    t, eta = np.asarray(t, float), np.asarray(eta, float).reshape(-1, 3)
    vel = np.zeros((len(eta), 2))
    if len(eta) > 1:
        dt = np.maximum(np.diff(t), 1e-9)
        vel[1:] = np.diff(eta[:, :2], axis=0) / dt[:, None]
    return vel


def timeline(scenario, t, eta, traffic_rows) -> Timeline:
    """Classify every vessel against our boat at every row (``traffic_rows[k]``: the traffic
    snapshots of row k), with the hysteresis of :class:`EncounterTracker`."""
    v = scenario.vessel
    tracker = EncounterTracker(scenario.harbor.traffic_margin)
    names = [tr.name or f"vessel {i}" for i, tr in enumerate(scenario.traffic)]
    vel = own_velocities(t, eta)
    eta = np.asarray(eta, float).reshape(-1, 3)
    classes, pairs, events = [], [], []
    for k in range(len(eta)):
        tk = float(t[k])
        changes = tracker.update(tk, Ship.own(eta[k], vel[k], v.length, v.beam),
                                 [Ship.traffic(tr) for tr in traffic_rows[k]])
        for i, old, new, g in changes:
            events.append({"t": tk, "event": "encounter", "detail": describe(names[i], old, new, g)})
        classes.append(tracker.classes)
        pairs.append([s.pair for s in tracker.states if s.pair is not None])  # all set by update
    return Timeline(classes=classes, pairs=pairs, events=events)
