"""Seeded COLREG encounters in the shipped fairway and channel harbor (docs/encounters.md).

The harbor is the one of ``scenarios/traffic/`` (a fairway, a 40 m channel between two moles,
a berth pier east of it; :data:`HARBOR`), our boat sails from the fairway's west end through
the channel to the berth, and one vessel meets it on the way, of one of :data:`KINDS`:

- ``head-on``: westbound on our line, meeting us in the fairway or the channel;
- ``crossing-starboard``: crossing the fairway from our starboard side (south), so that we are
  the give-way vessel (Rule 15);
- ``crossing-port``: crossing it from our port side (north): we stand on;
- ``overtaking``: a slower vessel ahead on our line, which we overtake;
- ``overtaken``: a faster vessel from astern, which overtakes us.

Encounter ``i`` of seed ``S`` draws from ``numpy.random.default_rng([S, i])``: the kind is
``KINDS[i % 5]`` (so 200 encounters give 40 of each), the vessel's speed (0.5–4 m/s: 0.5–1 m/s
when we overtake it, 2–4 m/s when it overtakes us), its size (semi-axes 5–15 m along, 25–40 %
of that across), where the meeting happens and how far off our line it passes (±4 m). Its start
is placed so that, sailing at constant velocity, it would meet our boat there, our boat taken
as sailing the route at :data:`OWN_SPEED` (the speed the kinematic plant makes good along this
route). A vessel that would sail on into the berth basin turns north at the channel's east end
(a timed event). ``behaviour`` is the vessel's ``traffic.behaviour``: ``"colreg"`` (default:
it gives way when it is the give-way vessel) or ``"script"``.

Same (seed, count, behaviour), same files, byte for byte.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = ["BOUNDARY", "GOAL", "KINDS", "OBSTACLES", "OWN_SPEED", "SAFETY_MARGIN", "START", "Encounter", "draw",
           "toml_text", "write"]

KINDS = ("head-on", "crossing-starboard", "crossing-port", "overtaking", "overtaken")

#: the fairway and channel harbor of scenarios/traffic/: its boundary, named obstacles, margin
BOUNDARY = ((0, 0), (260, 0), (260, 110), (0, 110))
OBSTACLES = (("north-mole", ((100, 75), (170, 75), (170, 109), (100, 109))),
             ("south-mole", ((100, 1), (170, 1), (170, 35), (100, 35))),
             ("berth-pier", ((210, 45), (245, 45), (245, 53), (210, 53))))
SAFETY_MARGIN = 0.5
START = (15.0, 55.0, 0.0)  # x, y, heading (deg)
GOAL = (228.0, 55.95, 0.0)  # hull side 1.0 m off the berth pier's north face, bow east
TIME_LIMIT = 400.0  # s
OWN_SPEED = 1.39  # m/s our boat makes good along the fairway (kinematic plant)
OWN_DELAY = 0.7  # s it takes to get going: x(t) = START.x + OWN_SPEED * (t - OWN_DELAY)
LINE_Y = 55.0  # m: our line through the fairway and the channel
TURN_X = 180.0  # m: an eastbound vessel turns north here, clear of the berth basin
_OWN_CLEAR = 6.25 + 5.0  # m: a vessel starts at least this far (its ellipse) from our hull's centre


@dataclass(frozen=True)
class Encounter:
    """One drawn encounter: the vessel at t = 0 and what it does."""

    index: int
    kind: str
    center: tuple[float, float]  # m at t = 0
    velocity: tuple[float, float]  # m/s
    heading_deg: float
    semi_axes: tuple[float, float]  # m
    meet_x: float  # m: where on our line it was placed to meet us
    offset: float  # m off our line (left of its course +)
    turn_at: float | None  # s: when it turns north (eastbound vessels), if it does

    @property
    def speed(self) -> float:
        return math.hypot(*self.velocity)


def _own_time(x: float) -> float:
    return (x - START[0]) / OWN_SPEED + OWN_DELAY


def draw(seed: int, index: int) -> Encounter:
    """Encounter ``index`` of ``seed`` (module docstring)."""
    rng = np.random.default_rng([seed, index])
    kind = KINDS[index % len(KINDS)]
    a = float(rng.uniform(5.0, 15.0))
    b = a * float(rng.uniform(0.25, 0.40))
    offset = float(rng.uniform(-4.0, 4.0))
    for _ in range(1000):
        if kind == "head-on":
            v = float(rng.uniform(0.5, 4.0))
            xm = float(rng.uniform(40.0, 150.0))
            t = _own_time(xm)
            x0 = xm + v * t
            if x0 + a > 205.0:  # it would start in the berth basin: meet us farther west
                continue
            return Encounter(index, kind, (x0, LINE_Y + offset), (-v, 0.0), 180.0, (a, b), xm, offset, None)
        if kind in ("crossing-starboard", "crossing-port"):
            v = float(rng.uniform(0.5, 4.0))
            xm = float(rng.uniform(35.0, 90.0))
            course = math.radians(float(rng.uniform(60.0, 120.0)))  # towards north, from the south
            if kind == "crossing-port":
                course += math.pi  # towards south, from the north
            t = _own_time(xm)
            u = np.array([math.cos(course), math.sin(course)])
            meet = np.array([xm, LINE_Y]) + offset * np.array([-u[1], u[0]])
            c0 = meet - v * t * u
            heading = math.degrees(course) % 360.0
            return Encounter(index, kind, (float(c0[0]), float(c0[1])), (float(v * u[0]), float(v * u[1])),
                             heading, (a, b), xm, offset, None)
        # eastbound on our line: we overtake it, or it overtakes us
        v = float(rng.uniform(0.5, 1.0)) if kind == "overtaking" else float(rng.uniform(2.0, 4.0))
        xm = float(rng.uniform(60.0, 150.0) if kind == "overtaking" else rng.uniform(50.0, 150.0))
        x0 = xm - v * _own_time(xm)
        if kind == "overtaking" and x0 - a < START[0] + _OWN_CLEAR:
            continue
        if kind == "overtaken" and x0 + a > START[0] - _OWN_CLEAR:
            continue
        turn = (TURN_X - x0) / v
        return Encounter(index, kind, (x0, LINE_Y + offset), (v, 0.0), 0.0, (a, b), xm, offset,
                         turn if turn <= TIME_LIMIT else None)
    raise RuntimeError(f"no {kind} encounter fits for seed {seed}, index {index}")  # pragma: no cover


def _num(x: float) -> str:
    return f"{x:.3f}".rstrip("0").rstrip(".") if x != int(x) else f"{x:.1f}"


def _poly(points) -> str:
    return "[" + ", ".join(f"[{_num(float(x))}, {_num(float(y))}]" for x, y in points) + "]"


def toml_text(e: Encounter, seed: int, behaviour: str = "colreg") -> str:
    """The scenario file of encounter ``e``."""
    name = f"encounter-s{seed}-{e.index:03d}-{e.kind}"
    desc = (f"Generated (autoberth.suite.encounters, seed {seed}, index {e.index}): {e.kind}, "
            f"{e.speed:.2f} m/s, semi-axes {e.semi_axes[0]:.1f} x {e.semi_axes[1]:.1f} m, placed to meet "
            f"us at x = {e.meet_x:.1f} m, {e.offset:+.1f} m off our line; behaviour {behaviour}.")
    lines = [f'name = "{name}"', f'description = "{desc}"', "", "[harbor]",
             "# The fairway and channel harbor of scenarios/traffic/.",
             f"boundary = {_poly(BOUNDARY)}", "obstacles = ["]
    for obs_name, verts in OBSTACLES:
        lines.append(f'  {{ name = "{obs_name}", vertices = {_poly(verts)} }},')
    lines += ["]", f"safety_margin = {_num(SAFETY_MARGIN)}", "", "[start]",
              f"pose = [{_num(START[0])}, {_num(START[1])}, {_num(START[2])}]", "", "[goal]",
              f"pose = [{_num(GOAL[0])}, {_num(GOAL[1])}, {_num(GOAL[2])}]",
              f"time_limit = {_num(TIME_LIMIT)}", "", "[[traffic]]", 'name = "target"',
              f"center = [{e.center[0]:.3f}, {e.center[1]:.3f}]",
              f"velocity = [{e.velocity[0]:.4f}, {e.velocity[1]:.4f}]",
              f"semi_axes = [{e.semi_axes[0]:.3f}, {e.semi_axes[1]:.3f}]",
              f"heading = {e.heading_deg:.3f}", f'behaviour = "{behaviour}"']
    if e.turn_at is not None:
        lines += ["", "[[events]]", f"at = {e.turn_at:.2f}", 'vessel = "target"',
                  f"velocity = [0.0, {e.speed:.4f}]", "heading = 90.0"]
    return "\n".join(lines) + "\n"


def write(out: str | Path, count: int, seed: int = 0, behaviour: str = "colreg") -> list[Path]:
    """Write encounters ``0 .. count-1`` of ``seed`` into folder ``out`` (created); return the
    paths, in index order."""
    if behaviour not in ("script", "colreg"):
        raise ValueError(f"behaviour must be 'script' or 'colreg', got {behaviour!r}")
    if count < 1:
        raise ValueError(f"count must be at least 1, got {count}")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for i in range(count):
        e = draw(seed, i)
        p = out / f"encounter-s{seed}-{i:03d}-{e.kind}.toml"
        p.write_text(toml_text(e, seed, behaviour), encoding="utf-8")
        paths.append(p)
    return paths
