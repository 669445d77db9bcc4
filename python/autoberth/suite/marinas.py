"""Seeded marinas drawn the way real ones look, as scenario files (docs/marinas.md).

``marina(seed, kind)`` builds one harbor with its berth and start and returns a :class:`Marina`:
the validated :class:`~autoberth.scenario.Scenario`, the TOML text of the scenario file
(docs/scenario-format.md) and ``facts``, the generator's own record of what it drew (slip width,
fairway width, ...; the tests check them). ``generate(seed, kind)`` returns the scenario only;
``write_marinas(folder, seeds)`` writes one file per seed, so ``autoberth suite FOLDER`` runs
them (``tools/marina_sweep.py`` does both).

Kinds (:data:`KINDS`; ``kind=None`` takes ``KINDS[seed % len(KINDS)]``, so any six consecutive
seeds hold every kind):

- ``slips``: two rows of finger slips off main pontoons across a fairway of 1.4-2.0 L (clear
  water between the rows' moored boats, L the docking hull's length); some slips double-loaded
  (two boats between two fingers). The berth is a free slip of beam + 2.0 to beam + 4.0 m
  (between the obstacles beside it: fingers or boats), bow-in or stern-in.
- ``gate``: the same marina behind a breakwater, entered between two marks (pile heads, small
  obstacles) 1.3-1.6 L apart.
- ``med``: Mediterranean mooring at the end of a dead-end fairway 1.6-2.5 L wide and 2.5-5 L long,
  lined with Med-moored boats; the berth is a gap of beam + 2.0 to beam + 3.0 m in the dense row
  at the end quay (facing the clear fairway, not a side row), stern-to or bow-to.
- ``alongside``: a quay with boats lying bow to stern; the berth is a gap of 1.3-2.0 L between two
  of them, the hull 0.8-1.0 m off the quay, either heading; a row of slips across a fairway of
  1.4-2.0 L.
- ``canal``: a canal 3-4 beams wide, wall to wall, with one or two bends of 30-90 degrees, boats
  moored alongside one wall; the berth is a gap of 1.3-2.0 L on that wall in the last arm.
- ``undock``: one of ``slips``, ``med`` or ``alongside``, started in its berth (1.0-2.0 m to the
  boats each side), going to a pose in open water or to a second free berth of the same marina.

Moored boats are convex hull-shaped polygons of 5-7 vertices: a transom (two corners, or three
with a slightly rounded transom), straight sides and a pointed bow of 60-85 degrees; length
7-18 m, ±30 % around the row's typical length, beam 0.28-0.36 of the length. Boats lie 0.2-1.0 m
apart (fenders) and 0.3-1.0 m off their pontoon, finger or quay. Every start in open water keeps
3 m of clearance. The whole marina is turned by a random angle. The berth's hull keeps at least
0.8 m from every obstacle (the file's ``safety_margin`` is 0.5 m) and the file loads through
``autoberth.scenario.parse_scenario``; a draw that does not is drawn again from the same
generator. Same seed, same bytes: ``numpy.random.Generator(PCG64(seed))`` and fixed formatting.
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.random import PCG64, Generator
from shapely.geometry import LineString, box
from shapely.geometry import Polygon as ShapelyPolygon

from .. import geometry
from ..scenario import Scenario, Vessel, parse_scenario

__all__ = ["KINDS", "Marina", "boat_outline", "generate", "marina", "write_marinas"]

KINDS = ("slips", "gate", "med", "alongside", "canal", "undock")

# Ranges (m, or multiples of the docking hull's length L and beam B); docs/marinas.md says why.
SLIP_EXTRA = (2.0, 4.0)  # slip width - B
MED_EXTRA = (2.0, 3.0)  # Med gap - B
FAIRWAY_L = (1.4, 2.0)  # fairway between rows of slips / alongside boats, x L
DEAD_END_L = (1.6, 2.5)  # dead-end fairway width, x L
DEAD_END_LENGTH_L = (2.5, 5.0)
ALONGSIDE_GAP_L = (1.3, 2.0)  # gap between two boats alongside, x L
CANAL_B = (3.0, 4.0)  # canal width wall to wall, x B
CANAL_BEND_DEG = (30.0, 90.0)
GATE_L = (1.3, 1.6)  # between the marks, x L
BOAT_LENGTH = (7.0, 18.0)
ROW_LENGTH = (9.0, 14.0)  # a row's typical boat length
BOAT_BEAM_RATIO = (0.28, 0.36)
BOW_ANGLE_DEG = (60.0, 85.0)
BERTH_END_GAP = 1.0  # the berth's inner end to the pontoon or quay face
ALONGSIDE_OFF = (0.8, 1.0)  # the berth's side to the quay or canal wall
START_CLEARANCE = 3.0
SAFETY_MARGIN = 0.5
TOLERANCE_M, TOLERANCE_DEG = 0.10, 1.0


@dataclass(frozen=True)
class Marina:
    seed: int
    kind: str
    scenario: Scenario
    text: str  # the TOML scenario file
    facts: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.scenario.name


def generate(seed: int, kind: str | None = None) -> Scenario:
    """The scenario of ``marina(seed, kind)``."""
    return marina(seed, kind).scenario


def write_marinas(folder: str | Path, seeds, kind: str | None = None) -> list[Path]:
    """Write ``<name>.toml`` for every seed into ``folder`` (created); return the paths."""
    out = Path(folder)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    for s in seeds:
        m = marina(int(s), kind)
        p = out / f"{m.name}.toml"
        p.write_text(m.text, encoding="utf-8")
        paths.append(p)
    return paths


def marina(seed: int, kind: str | None = None, vessel: Vessel | None = None) -> Marina:
    """One seeded marina of ``kind`` (default ``KINDS[seed % 6]``), validated."""
    seed = int(seed)
    if seed < 0:
        raise ValueError(f"seed must be >= 0, got {seed}")
    kind = KINDS[seed % len(KINDS)] if kind is None else kind
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}")
    vessel = vessel or Vessel()
    rng = Generator(PCG64(seed))
    last: Exception | None = None
    for _ in range(50):
        try:
            layout = _BUILDERS[kind](rng, vessel)
            return _finish(seed, kind, layout, rng, vessel)
        except _Redraw as exc:
            last = exc
    raise RuntimeError(f"marina {seed} ({kind}): no valid draw in 50 tries: {last}")


# ---------------------------------------------------------------------------------------------
# Boats


def boat_outline(length: float, beam: float, n: int, rng: Generator) -> np.ndarray:
    """A convex hull-shaped outline of ``n`` (5, 6 or 7) vertices, counter-clockwise, centred
    on the origin, bow towards +x: transom at x = -length/2, pointed bow at x = +length/2."""
    hb, tip = beam / 2, length / 2
    half = math.radians(rng.uniform(*BOW_ANGLE_DEG) / 2)
    t = math.tan(half)
    if n == 7:
        ds = rng.uniform(0.35, 0.6) * hb / t  # the shoulder, behind the tip
        xs, ws = tip - ds, ds * t
        xb = xs - (hb - ws) / (t * rng.uniform(0.45, 0.7))
        side = [(xb, hb), (xs, ws)]
    else:
        xb = tip - hb / t
        side = [(xb, hb)]
    aft = -tip
    pts = [(aft, -hb)] + [(x, -y) for x, y in side] + [(tip, 0.0)] + [(x, y) for x, y in reversed(side)]
    pts += [(aft, hb)]
    if n == 6:  # a slightly rounded transom: corners forward of the transom's centre
        d = rng.uniform(0.15, 0.35)
        pts = [(aft + d, -hb)] + pts[1:-1] + [(aft + d, hb), (aft, 0.0)]
    if not (5 <= n <= 7) or len(pts) != n or xb <= aft + 0.5:
        raise ValueError(f"boat_outline: cannot draw {n} vertices for {length:g} x {beam:g} m")
    return np.array(pts, float)


def _boat(rng: Generator, row_length: float, max_beam: float = 99.0, max_length: float = 99.0
          ) -> tuple[float, float, int]:
    length = float(np.clip(row_length * rng.uniform(0.7, 1.3), BOAT_LENGTH[0],
                           min(BOAT_LENGTH[1], max_length)))
    beam = min(length * rng.uniform(*BOAT_BEAM_RATIO), max_beam)
    return length, beam, int(rng.integers(5, 8))


def _place(outline: np.ndarray, x: float, y: float, psi: float) -> np.ndarray:
    c, s = math.cos(psi), math.sin(psi)
    return outline @ np.array([[c, s], [-s, c]]) + np.array([x, y])


class _Redraw(Exception):
    """This draw does not fit: draw again from the same generator."""


@dataclass
class _Layout:
    boundary: np.ndarray
    obstacles: list[tuple[str, np.ndarray]]
    berths: list[dict]  # {"pose": (x, y, psi), "approach": str, "what": str, facts...}
    start_region: tuple[float, float, float, float]  # x0, y0, x1, y1 of open water
    facts: dict
    start_berth: bool = False  # undocking: the start is berths[0], the goal berths[1] or open water


# ---------------------------------------------------------------------------------------------
# Rows of slips


def _slip_row(rng: Generator, v: Vessel, x0: float, face: float, direction: int, n_slots: int,
              free: list[int], extra: tuple[float, float] = SLIP_EXTRA, fingers: bool = True,
              med: bool = False) -> tuple[list[tuple[str, np.ndarray]], list[dict], float, float]:
    """Boats side by side along x from ``x0``, moored to a face at y = ``face``, extending in
    ``direction`` (+1 north, -1 south). ``free``: slot indices left free as berths (width
    B + ``extra``). Returns (obstacles, berths, largest extent from the face, x at the end)."""
    row_length = rng.uniform(*ROW_LENGTH)
    obstacles: list[tuple[str, np.ndarray]] = []
    berths: list[dict] = []
    finger_w, finger_l = rng.uniform(0.6, 1.2), rng.uniform(0.5, 0.8) * row_length
    extent, x = 0.0, x0
    out_psi = math.pi / 2 if direction > 0 else -math.pi / 2  # pointing away from the face

    def finger() -> None:
        nonlocal x, extent
        y0, y1 = sorted((face, face + direction * finger_l))
        obstacles.append((f"finger-{len(obstacles)}", _rect(x, y0, x + finger_w, y1)))
        x += finger_w
        extent = max(extent, finger_l)

    def boat(tag: str) -> None:
        nonlocal x, extent
        length, beam, n = _boat(rng, row_length)
        off = rng.uniform(0.3, 1.0)
        psi = out_psi if rng.random() < 0.5 else out_psi + math.pi  # bow out or bow in
        cy = face + direction * (off + length / 2)
        obstacles.append((f"boat-{tag}-{len(obstacles)}", _place(boat_outline(length, beam, n, rng),
                                                                 x + beam / 2, cy, psi)))
        x += beam
        extent = max(extent, off + length)

    prev = "finger" if fingers else "free"
    if fingers:
        finger()
    for k in range(n_slots):
        double = not med and fingers and rng.random() < 0.35
        if k in free:
            width = v.beam + rng.uniform(*extra)
            if double:  # a free half of a double slip: the finger one side, a boat the other
                if rng.random() < 0.5:
                    berth_x, x = x + width / 2, x + width
                    boat("s")
                    x += rng.uniform(0.4, 1.0)
                else:
                    x += rng.uniform(0.4, 1.0)
                    boat("s")
                    berth_x, x = x + width / 2, x + width
            else:
                berth_x, x = x + width / 2, x + width
            bow_in = rng.random() < 0.5
            psi = out_psi + math.pi if bow_in else out_psi
            y = face + direction * (BERTH_END_GAP + v.length / 2)
            berths.append({"pose": (berth_x, y, psi), "approach": "bow" if bow_in else "stern",
                           "what": ("bow-in" if bow_in else "stern-in") + (" med" if med else " slip"),
                           "slip_width": width, "axis": (0.0, float(direction))})
            prev = "free"
        elif k - 1 not in free and k + 1 not in free and rng.random() < 0.08:
            # another free slip (not a berth of this scenario), never beside a berth
            x += v.beam + rng.uniform(0.5, 3.0)
            prev = "free"
        else:
            for i in range(2 if double else 1):
                if fingers:
                    x += rng.uniform(0.4, 1.0) if i == 0 else rng.uniform(0.2, 0.8)
                elif prev == "boat":
                    x += rng.uniform(0.2, 0.8)  # fenders between Med-moored boats
                boat("s")
                prev = "boat"
            if fingers:
                x += rng.uniform(0.4, 1.0)
        if fingers:
            finger()
    return obstacles, berths, extent, x


def _pick_free(rng: Generator, slots: int, n_free: int) -> list[int]:
    """``n_free`` slot indices in 1 .. slots - 2, no two side by side (each berth has a
    neighbour on both sides)."""
    for _ in range(100):
        free = sorted(int(i) for i in rng.choice(np.arange(1, slots - 1), size=n_free, replace=False))
        if all(b - a > 1 for a, b in zip(free, free[1:])):
            return free
    raise _Redraw(f"no {n_free} free slots apart among {slots}")


def _rect(x0: float, y0: float, x1: float, y1: float) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], float)


def _two_rows(rng: Generator, v: Vessel, n_free: int, alongside: bool = False) -> _Layout:
    """A fairway along x between a north row (slips, or a quay with boats alongside) and a south
    row of slips; open water to the west."""
    x0 = rng.uniform(45.0, 70.0)
    n_slots = int(rng.integers(6, 11))
    fairway = rng.uniform(*FAIRWAY_L) * v.length
    if alongside:
        obs_n, berths, ext_n, x_end, face_n = _quay_row(rng, v, x0, n_free)
        quay_back = face_n + 3.0
    else:
        free = _pick_free(rng, n_slots, n_free)
        face_n = 0.0
        obs_n, berths, ext_n, x_end = _slip_row(rng, v, x0, face_n, -1, n_slots, free)
        quay_back = face_n + rng.uniform(2.0, 3.0)
    obs_s, _, ext_s, x_end_s = _slip_row(rng, v, x0, 0.0, +1, n_slots, [])
    face_s = face_n - ext_n - fairway - ext_s
    obs_s = [(name, p + np.array([0.0, face_s])) for name, p in obs_s]
    x_end = max(x_end, x_end_s)
    pont_s = _rect(x0 - 1.0, face_s - rng.uniform(2.0, 3.0), x_end_s + 1.0, face_s)
    obstacles = [*obs_n, *obs_s, ("pontoon-south", pont_s)]
    if not alongside:
        obstacles.append(("pontoon-north", _rect(x0 - 1.0, face_n, x_end + 1.0, quay_back)))
    y_top = quay_back + rng.uniform(4.0, 12.0)
    y_bot = face_s - 3.0 - rng.uniform(4.0, 12.0)
    x_max = x_end + rng.uniform(6.0, 20.0)
    if alongside:
        obstacles.append(("quay", _rect(x0 - 1.0, face_n, x_max + 5.0, y_top + 5.0)))
    boundary = _rect(0.0, y_bot, x_max, y_top)
    facts = {"fairway_width": fairway, "rows": 2}
    return _Layout(boundary, obstacles, berths, (0.0, y_bot, x0 - 20.0, y_top), facts)


def _quay_row(rng: Generator, v: Vessel, x0: float, n_free: int):
    """Boats alongside a quay face at y = 0 (the quay to the north), bow to stern along x."""
    row_length = rng.uniform(*ROW_LENGTH)
    n_boats = int(rng.integers(4, 8))
    slots = n_boats + n_free
    free = _pick_free(rng, slots, n_free)
    obstacles: list[tuple[str, np.ndarray]] = []
    berths: list[dict] = []
    x, extent = x0, 0.0
    for k in range(slots):
        if k in free:
            gap = rng.uniform(*ALONGSIDE_GAP_L) * v.length
            off = rng.uniform(*ALONGSIDE_OFF)
            psi = 0.0 if rng.random() < 0.5 else math.pi
            berths.append({"pose": (x + gap / 2, -(off + v.beam / 2), psi), "approach": "auto",
                           "what": "alongside", "gap_length": gap, "axis": (1.0, 0.0)})
            x += gap
            continue
        length, beam, n = _boat(rng, row_length)
        off = rng.uniform(0.3, 1.0)
        psi = 0.0 if rng.random() < 0.5 else math.pi
        if k - 1 not in free:
            x += rng.uniform(0.6, 3.0)
        obstacles.append((f"boat-q-{len(obstacles)}",
                          _place(boat_outline(length, beam, n, rng), x + length / 2,
                                 -(off + beam / 2), psi)))
        x += length
        extent = max(extent, off + beam)
        if k + 1 not in free:
            x += rng.uniform(0.6, 3.0)
    return obstacles, berths, max(extent, ALONGSIDE_OFF[1] + v.beam), x, 0.0


def _slips(rng: Generator, v: Vessel, n_free: int = 1) -> _Layout:
    return _two_rows(rng, v, n_free)


def _alongside(rng: Generator, v: Vessel, n_free: int = 1) -> _Layout:
    return _two_rows(rng, v, n_free, alongside=True)


def _gate(rng: Generator, v: Vessel) -> _Layout:
    """The slips behind a breakwater (north-south, west of the rows) with a gate between marks."""
    lay = _two_rows(rng, v, 1)
    bx0, by0, bx1, by1 = (float(c) for c in (*lay.boundary.min(axis=0), *lay.boundary.max(axis=0)))
    x_rows = min(float(p[:, 0].min()) for _, p in lay.obstacles)
    xb = x_rows - rng.uniform(15.0, 30.0)
    thick = rng.uniform(3.0, 6.0)
    gate = rng.uniform(*GATE_L) * v.length
    mark = rng.uniform(0.8, 1.6)
    slack = rng.uniform(0.3, 0.8)  # mark to breakwater head: too narrow to pass
    centre = rng.uniform(by0 + gate / 2 + 12.0, by1 - gate / 2 - 12.0) if by1 - by0 > gate + 24 \
        else (by0 + by1) / 2
    half_open = gate / 2 + mark + slack
    xm = xb + thick / 2
    lay.obstacles += [
        ("breakwater-south", _rect(xb, by0 - 5.0, xb + thick, centre - half_open)),
        ("breakwater-north", _rect(xb, centre + half_open, xb + thick, by1 + 5.0)),
        ("mark-south", _rect(xm - mark / 2, centre - gate / 2 - mark, xm + mark / 2, centre - gate / 2)),
        ("mark-north", _rect(xm - mark / 2, centre + gate / 2, xm + mark / 2, centre + gate / 2 + mark)),
    ]
    west = xb - rng.uniform(40.0, 60.0)
    lay.boundary = _rect(west, by0, bx1, by1)
    lay.start_region = (west, by0, xb - 15.0, by1)
    lay.facts["gate_width"] = gate
    return lay


def _med(rng: Generator, v: Vessel, n_free: int = 1) -> _Layout:
    """A dead-end fairway running north from open water, Med-moored boats along both sides and a
    dense row stern-to the end quay with the berth(s) in it."""
    width = rng.uniform(*DEAD_END_L) * v.length
    length = rng.uniform(*DEAD_END_LENGTH_L) * v.length
    y_entry = rng.uniform(40.0, 65.0)
    x_w = rng.uniform(15.0, 40.0)  # the west side quay's face
    # side rows: boats Med-moored to the side quays, along y (built along x, then turned)
    side_rows, extents = [], []
    for _ in range(2):
        obs, _, ext, x_len = _slip_row(rng, v, 0.0, 0.0, +1, int(rng.integers(3, 9)), [],
                                       fingers=False, med=True)
        side_rows.append((obs, x_len))
        extents.append(ext)
    ext_w, ext_e = extents
    x_e = x_w + ext_w + width + ext_e
    # the end row, stern-to the end quay at y = y_end (built along x from x_w + 0.5)
    n_end = int(rng.integers(5, 12))
    free = _pick_free(rng, n_end, n_free)
    obs_end, berths, ext_n, x_stop = _slip_row(rng, v, x_w + 0.5, 0.0, -1, n_end, free,
                                               extra=MED_EXTRA, fingers=False, med=True)
    if x_stop > x_e - 0.5:
        raise _Redraw("the end row is wider than the fairway")
    # the berths face the clear fairway, not a side row's boats across their way out
    lo = max(x_w + ext_w + v.beam / 2 + 0.5 - b["pose"][0] for b in berths)
    hi = min(x_e - ext_e - v.beam / 2 - 0.5 - b["pose"][0] for b in berths)
    lo, hi = max(lo, 0.0), min(hi, x_e - 0.5 - x_stop)
    if lo > hi:
        raise _Redraw("the berth cannot face the fairway")
    shift = rng.uniform(lo, hi)
    y_end = y_entry + length + ext_n
    obstacles = [(n, p + np.array([shift, y_end])) for n, p in obs_end]
    berths = [{**b, "pose": (b["pose"][0] + shift, b["pose"][1] + y_end, b["pose"][2])} for b in berths]
    y_side_top = y_end - ext_n - rng.uniform(1.0, 4.0)
    for (obs, x_len), face, sign in ((side_rows[0], x_w, +1), (side_rows[1], x_e, -1)):
        y0 = y_side_top - x_len  # the row, built along +x, runs from y0 to y_side_top
        if y0 < y_entry + 2.0:
            raise _Redraw("the side row is longer than the fairway")
        for n, p in obs:  # built along x, extending +y: turn so it extends +x (west) or -x (east)
            q = np.column_stack([face + sign * p[:, 1], y0 + p[:, 0]])
            obstacles.append((n.replace("-s-", "-w-" if sign > 0 else "-e-"), q[::-1] if sign > 0 else q))
    x_max = x_e + rng.uniform(15.0, 40.0)
    y_top = y_end + rng.uniform(3.0, 8.0)
    land = np.array([[-5.0, y_entry], [x_w, y_entry], [x_w, y_end], [x_e, y_end], [x_e, y_entry],
                     [x_max + 5.0, y_entry], [x_max + 5.0, y_top + 5.0], [-5.0, y_top + 5.0]])
    obstacles.append(("quay", land))
    boundary = _rect(0.0, 0.0, x_max, y_top)
    facts = {"fairway_width": width, "dead_end_length": length}
    return _Layout(boundary, obstacles, berths, (0.0, 0.0, x_max, y_entry - 3.0), facts)


def _canal(rng: Generator, v: Vessel) -> _Layout:
    """Open water to the south, a canal north from it with one or two bends, boats moored
    alongside one wall, the berth a gap on that wall in the last arm; the canal is the
    boundary (a non-convex polygon)."""
    width = rng.uniform(*CANAL_B) * v.beam
    basin_w, basin_h = rng.uniform(90.0, 140.0), rng.uniform(45.0, 70.0)
    xc = rng.uniform(0.3, 0.7) * basin_w
    heading = math.pi / 2
    pts = [np.array([xc, basin_h - 1.0])]
    n_bends = int(rng.integers(1, 3))
    bends = []
    for i in range(n_bends + 1):
        arm = rng.uniform(2.0, 3.5) * v.length if i < n_bends else rng.uniform(3.0, 4.5) * v.length
        pts.append(pts[-1] + arm * np.array([math.cos(heading), math.sin(heading)]))
        if i < n_bends:
            turn = math.radians(rng.uniform(*CANAL_BEND_DEG)) * (1 if rng.random() < 0.5 else -1)
            if not (0.0 <= heading + turn <= math.pi):
                turn = -turn
            heading += turn
            bends.append(math.degrees(abs(turn)))
    line = LineString(pts)
    canal = line.buffer(width / 2, cap_style="flat", join_style="mitre", mitre_limit=10.0)
    water = canal.union(box(0.0, 0.0, basin_w, basin_h)).simplify(0.01)
    if not isinstance(water, ShapelyPolygon) or water.interiors:
        raise _Redraw("the canal crosses itself or the basin")
    if LineString(pts[1:]).buffer(width / 2).intersects(box(0.0, 0.0, basin_w, basin_h - 2.0)):
        raise _Redraw("the canal comes back to the basin")
    side = 1.0 if rng.random() < 0.5 else -1.0  # +1: boats on the right-hand wall going in
    obstacles: list[tuple[str, np.ndarray]] = []
    berths: list[dict] = []
    row_length = rng.uniform(8.0, 13.0)
    max_beam = width - 0.5 - v.beam - 2.2
    arms = list(zip(pts[:-1], pts[1:]))
    for i, (a, b) in enumerate(arms):
        t = (b - a) / np.linalg.norm(b - a)
        n_right = np.array([t[1], -t[0]]) * side
        wall = width / 2
        s0 = 1.0 + (wall * math.tan(math.radians(bends[i - 1]) / 2) + 2.0 if i > 0 else 2.0)
        s1 = float(np.linalg.norm(b - a)) - (wall * math.tan(math.radians(bends[i]) / 2) + 3.0
                                            if i < len(bends) else 3.0)
        pending = i == len(arms) - 1
        if pending:
            gap = rng.uniform(*ALONGSIDE_GAP_L) * v.length
            if s1 - s0 < gap + 20.0:
                raise _Redraw("the last arm is too short for the berth")
            target_at = rng.uniform(s0 + 8.0, s1 - gap)
        s, last_end = s0, None

        while True:
            length, beam, n = _boat(rng, row_length, max_beam=max_beam)
            if pending and s + length > target_at:  # the berth's gap comes first
                at = last_end if last_end is not None else s
                if at + gap > s1:
                    raise _Redraw("the berth does not fit in the last arm")
                berths.append(_canal_berth(rng, v, a, t, n_right * (wall - v.beam / 2), at, gap))
                pending, s = False, at + gap
            if s + length > s1:
                break
            off = rng.uniform(0.3, 1.0)
            c = a + t * (s + length / 2) + n_right * (wall - off - beam / 2)
            psi = math.atan2(t[1], t[0]) + (0.0 if rng.random() < 0.5 else math.pi)
            obstacles.append((f"boat-c-{len(obstacles)}", _place(boat_outline(length, beam, n, rng),
                                                                 float(c[0]), float(c[1]), psi)))
            last_end = s + length
            s = last_end + rng.uniform(1.0, 6.0)
        if pending:
            at = last_end if last_end is not None else s0
            if at + gap > s1:
                raise _Redraw("the berth does not fit in the last arm")
            berths.append(_canal_berth(rng, v, a, t, n_right * (wall - v.beam / 2), at, gap))
    if not berths:
        raise _Redraw("no berth in the canal")
    boundary = np.asarray(water.exterior.coords)[:-1]
    facts = {"canal_width": width, "bends_deg": bends}
    return _Layout(boundary, obstacles, berths, (0.0, 0.0, basin_w, basin_h - 3.0), facts)


def _canal_berth(rng: Generator, v: Vessel, a: np.ndarray, t: np.ndarray, to_wall: np.ndarray,
                 at: float, gap: float) -> dict:
    """The berth in a gap of ``gap`` m from ``at`` m along the arm from ``a`` (direction ``t``),
    its side 0.8-1.0 m off the wall (``to_wall``: from the arm's axis to the hull's axis when it
    touches the wall)."""
    off = rng.uniform(*ALONGSIDE_OFF)
    c = a + t * (at + gap / 2) + to_wall * (1.0 - off / float(np.linalg.norm(to_wall)))
    psi = math.atan2(t[1], t[0]) + (0.0 if rng.random() < 0.5 else math.pi)
    return {"pose": (float(c[0]), float(c[1]), psi), "approach": "auto", "what": "alongside canal",
            "gap_length": gap, "axis": (float(t[0]), float(t[1]))}


def _undock(rng: Generator, v: Vessel) -> _Layout:
    base = ("slips", "med", "alongside")[int(rng.integers(0, 3))]
    to_berth = rng.random() < 0.5
    builder = {"slips": _slips, "med": _med, "alongside": _alongside}[base]
    lay = builder(rng, v, n_free=2 if to_berth else 1)
    order = ([0, 1] if rng.random() < 0.5 else [1, 0]) if to_berth else [0]
    lay.berths = [lay.berths[i] for i in order]
    lay.start_berth = True
    lay.facts["undock_from"] = base
    lay.facts["undock_to"] = "berth" if to_berth else "open water"
    return lay


_BUILDERS = {"slips": _slips, "gate": _gate, "med": _med, "alongside": _alongside,
             "canal": _canal, "undock": _undock}


# ---------------------------------------------------------------------------------------------
# The scenario file


def _turn(points: np.ndarray, angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.asarray(points, float) @ np.array([[c, s], [-s, c]])


def _free_pose(rng: Generator, shape, region, v: Vessel, angle: float, shift: np.ndarray
               ) -> tuple[float, float, float]:
    """A pose in ``region`` (the layout's frame) with the hull ``START_CLEARANCE`` m from
    everything, a random heading; in the file's frame (turned by ``angle``, then shifted)."""
    x0, y0, x1, y1 = region
    for _ in range(4000):
        p = _turn(np.array([[rng.uniform(x0, x1), rng.uniform(y0, y1)]]), angle)[0] + shift
        pose = _file_pose((float(p[0]), float(p[1]), float(rng.uniform(-math.pi, math.pi))))
        hull = geometry.hull_polygon(pose, v.length, v.beam)
        if geometry.clearance(hull, shape) >= START_CLEARANCE:
            return pose
    raise _Redraw("no free start in the open water")


def _file_pose(pose) -> tuple[float, float, float]:
    """The pose as the file holds it: mm, and a hundredth of a degree."""
    deg = round(math.degrees(math.remainder(pose[2], 2 * math.pi)), 2)
    return (round(float(pose[0]), 3) + 0.0, round(float(pose[1]), 3) + 0.0, math.radians(deg))


def _finish(seed: int, kind: str, lay: _Layout, rng: Generator, v: Vessel) -> Marina:
    angle = float(rng.uniform(0.0, 2 * math.pi))
    turned = _turn(lay.boundary, angle)
    shift = -np.floor(turned.min(axis=0)) + 0.0
    boundary = _round(turned + shift)
    obstacles = [(_name(name, i), _round(_turn(p, angle) + shift))
                 for i, (name, p) in enumerate(lay.obstacles)]
    shape = _Shape(_pts(boundary), tuple(_pts(p) for _, p in obstacles))

    def pose_of(b: dict) -> tuple[float, float, float]:
        p = _turn(np.array([b["pose"][:2]]), angle)[0] + shift
        return _file_pose((p[0], p[1], b["pose"][2] + angle))

    berths = [pose_of(b) for b in lay.berths]
    for pose in berths:  # every berth keeps 0.8 m from every obstacle (the margin is 0.5 m)
        gaps = geometry.obstacle_clearances(geometry.hull_polygon(pose, v.length, v.beam), shape)
        if gaps.size and gaps.min() < 0.8 - 1e-6:
            raise _Redraw(f"a berth is {gaps.min():.2f} m from an obstacle")
    berth = lay.berths[0]
    if lay.start_berth:
        start = berths[0]
        if len(berths) > 1:
            berth, goal, approach = lay.berths[1], berths[1], lay.berths[1]["approach"]
        else:
            goal = _free_pose(rng, shape, lay.start_region, v, angle, shift)
            berth, approach = {"what": "open water"}, "auto"
    else:
        goal, approach = berths[0], berth["approach"]
        start = _free_pose(rng, shape, lay.start_region, v, angle, shift)
    distance = math.hypot(goal[0] - start[0], goal[1] - start[1])
    time_limit = float(np.clip(round(300.0 + 4.0 * distance, -1), 600.0, 1200.0))
    facts = dict(lay.facts)
    facts.update(kind=kind, seed=seed, berth=berth.get("what", "?"), approach=approach,
                 rotation_deg=math.degrees(angle),
                 boats=sum(1 for n, _ in obstacles if n.startswith("boat-")),
                 obstacles=len(obstacles))
    if lay.start_berth:
        facts["start_berth"] = lay.berths[0].get("what", "?")
    for key in ("slip_width", "gap_length"):
        src = lay.berths[0] if lay.start_berth else berth
        if key in src:
            facts[key] = src[key]
    name = f"marina-{seed:05d}-{kind}"
    text = _toml(name, _describe(facts), boundary, obstacles, start, goal, approach, time_limit)
    scenario = parse_scenario(tomllib.loads(text), source=f"{name}.toml")
    return Marina(seed=seed, kind=kind, scenario=scenario, text=text, facts=facts)


@dataclass
class _Shape:  # what geometry.clearance needs of a harbor (geometry.HarborShape)
    boundary: tuple[tuple[float, float], ...]
    obstacles: tuple[tuple[tuple[float, float], ...], ...]


def _pts(p: np.ndarray) -> tuple[tuple[float, float], ...]:
    return tuple((float(x), float(y)) for x, y in p)


def _name(name: str, i: int) -> str:
    """Boats and fingers numbered by their index in ``harbor.obstacles``."""
    base = name.split("-")[0]
    return f"{base}-{i}" if base in ("boat", "finger") else name


def _round(p: np.ndarray) -> np.ndarray:
    return np.round(np.asarray(p, float), 3) + 0.0


def _describe(f: dict) -> str:
    parts = [f"generated marina ({f['kind']}, seed {f['seed']}): berth {f['berth']}"]
    for key, label in (("slip_width", "slip"), ("gap_length", "gap"), ("fairway_width", "fairway"),
                       ("canal_width", "canal"), ("gate_width", "gate between marks"),
                       ("dead_end_length", "dead end")):
        if key in f:
            parts.append(f"{label} {f[key]:.2f} m")
    if "bends_deg" in f:
        parts.append("bends " + ", ".join(f"{b:.0f}" for b in f["bends_deg"]) + " deg")
    if "undock_from" in f:
        parts.append(f"undocking from a {f['undock_from']} berth to {f['undock_to']}")
    parts.append(f"{f['boats']} moored boats, {f['obstacles']} obstacles")
    return "; ".join(parts)


def _num(x: float) -> str:
    s = f"{round(float(x), 3) + 0.0:.3f}".rstrip("0").rstrip(".")
    return "0" if s in ("-0", "") else s


def _points(p: np.ndarray) -> str:
    return "[" + ", ".join(f"[{_num(x)}, {_num(y)}]" for x, y in p) + "]"


def _toml(name: str, description: str, boundary, obstacles, start, goal, approach: str,
          time_limit: float) -> str:
    lines = [f'name = "{name}"', f'description = "{description}"', "", "[harbor]",
             f"boundary = {_points(boundary)}", "obstacles = ["]
    lines += [f'  {{ name = "{n}", vertices = {_points(p)} }},' for n, p in obstacles]
    lines += ["]", f"safety_margin = {_num(SAFETY_MARGIN)}", "speed_limit = 1.54", "", "[start]",
              f"pose = [{_num(start[0])}, {_num(start[1])}, {_num(round(math.degrees(start[2]), 2))}]",
              "", "[goal]",
              f"pose = [{_num(goal[0])}, {_num(goal[1])}, {_num(round(math.degrees(goal[2]), 2))}]",
              f'approach = "{approach}"', f"position_tolerance = {_num(TOLERANCE_M)}",
              f"heading_tolerance = {_num(TOLERANCE_DEG)}", f"time_limit = {_num(time_limit)}", ""]
    return "\n".join(lines)
