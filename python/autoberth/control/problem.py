"""The problem builder: (snapshot, targets, map) -> the solver's parameter vector.

Everything here is a pure function of its inputs: it culls the static obstacles to the nearest
slots, pads the obstacles for the MPC, ranks and inflates the traffic ellipses, takes the path
window ahead of the boat and packs it all with ``ocp.ParamLayout``, through the slot encodings
of ``ocp`` (no field index is written here).
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon

from .. import geometry
from ..ocp import (
    BOUNDARY,
    HALFSPACE,
    HALFSPACES_PER_OBSTACLE,
    MOVING,
    NEUTRAL_OFFSET,
    STATIC,
    VERTICES_PER_OBSTACLE,
    ParamLayout,
    hinge_normalisation,
)
from ..planning import planner
from ..scenario import Harbor, Scenario, Traffic
from ..sim.world import Snapshot
from .supervisor import Targets

__all__ = ["MpcMap", "ProblemSpec", "StaticSlots", "build_map", "build_parameters", "capped_bounds"]


class StaticSlots:
    """Static obstacles in solver-slot form, built once per map.

    Each slot holds the polygon grown by its hull margin (the corner test's half-spaces), how
    much farther the three circles are padded, the polygon's own vertices and the margin of the
    vertex test, each term normalised so that it is ~depth^2 near an edge (docs/formulation.md:
    capped hinges; raw products of squared hinges carried the far edges' distances).

    Parameters
    ----------
    polygons : the obstacles, convex, 3 or 4 vertices.
    circle_pads : m, per obstacle, the padding of the three reference circles (default 0).
    margins : m, per obstacle, the real hull's margin (None: the hull terms are off).
    hull_half : m, (L/2, B/2): for the vertex term's normalisation.
    """

    def __init__(self, polygons: Sequence[np.ndarray], circle_pads: Sequence[float] | None = None,
                 margins: Sequence[float] | None = None, hull_half=(0.0, 0.0)):
        n = len(polygons)
        circle_pads = [0.0] * n if circle_pads is None else list(circle_pads)
        hull = margins is not None
        margins = [0.0] * n if margins is None else list(margins)
        rows, scales = [], []
        for poly, pad, margin in zip(polygons, circle_pads, margins):
            row = _static_row(geometry.orient_ccw(np.asarray(poly, float)), pad, margin, hull, hull_half)
            rows.append(row)
            scales.append(row[STATIC.offset("scale")])
        self.encoded = np.array(rows).reshape(-1, STATIC.width)
        self.rows = self.encoded[:, STATIC["halfspaces"]].reshape(-1, HALFSPACES_PER_OBSTACLE,
                                                                  HALFSPACE.width)
        self.scales = np.array(scales)
        self.polygons = [np.asarray(p, float) for p in polygons]

    def distance_bound(self, q) -> np.ndarray:
        """A lower bound on the distance from q to each polygon (<= 0 inside)."""
        if len(self.rows) == 0:
            return np.zeros(0)
        a, b = self.rows[..., HALFSPACE["normal"]], self.rows[..., HALFSPACE.offset("offset")]
        return np.max(np.einsum("nmk,k->nm", a, np.asarray(q, float)) - b, axis=1)

    def slots(self, idx: Sequence[int], n_slots: int) -> np.ndarray:
        out = STATIC.empty(n_slots)
        idx = list(idx[:n_slots])
        out[: len(idx)] = self.encoded[idx]
        return out


def _static_row(poly: np.ndarray, pad: float, margin: float, hull: bool, hull_half) -> np.ndarray:
    """One static slot (``ocp.STATIC``) for the convex CCW polygon ``poly`` (3 or 4 vertices)."""
    if len(poly) not in (3, 4):
        raise ValueError(f"MPC obstacle slots take 3 or 4 edges, got {len(poly)}")
    # the edges and the bevels of the sharp corners, moved out by the hull margin (the circles'
    # rows are the same moved out by circle_pad more): no mitre spike, issue 23
    a, b = geometry.padded_halfspaces(poly, max(margin, 0.0))
    if len(b) > HALFSPACES_PER_OBSTACLE:
        raise ValueError(f"MPC obstacle slots take {HALFSPACES_PER_OBSTACLE} half-spaces, got {len(b)}")
    # neutral rows: normal 0 and an offset deeper than any cap, so that their capped hinges are
    # the constant the normalisation takes out (ocp.hinge_normalisation)
    spare = HALFSPACES_PER_OBSTACLE - len(b)
    a = np.vstack([a, np.zeros((spare, 2))])
    b = np.concatenate([b, np.full(spare, NEUTRAL_OFFSET)])
    verts = poly if len(poly) == VERTICES_PER_OBSTACLE else np.vstack([poly, poly[:1]])
    c = np.mean(poly, axis=0)
    scale, depth, inv_depth = hinge_normalisation(b + (pad - margin) - a @ c)
    corner = hinge_normalisation(b - a @ c) if hull else (0.0, 0.0, 0.0)
    half = np.empty((HALFSPACES_PER_OBSTACLE, HALFSPACE.width))
    half[:, HALFSPACE["normal"]] = a
    half[:, HALFSPACE["offset"]] = b[:, None]
    lx, ly = float(hull_half[0]) + margin, float(hull_half[1]) + margin
    return STATIC.encode(
        halfspaces=half, scale=scale, depth=depth, inv_depth=inv_depth, circle_pad=pad - margin,
        corner_scale=corner[0], corner_depth=corner[1], corner_inv_depth=corner[2],
        vertices=verts, margin=margin,
        vertex_scale=float(min(lx, ly) ** 2 / (lx * ly) ** 4) if hull else 0.0)


@dataclass(frozen=True, eq=False)
class MpcMap:
    """One harbor as the MPC and the planner see it (rebuilt only when the harbor changes)."""

    harbor: Harbor
    planner_map: planner.PaddedMap  # padded by R + margin, for planning and plots
    obstacles: tuple[np.ndarray, ...]  # convex pieces padded for the MPC's three circles
    static: StaticSlots
    boundary_rows: np.ndarray  # (n, BOUNDARY.width), every row on


from ..planning.approach import HULL_BUFFER  # noqa: E402  (m the hull terms keep beyond the margin)

BERTH_GAP = 0.3  # m the circles stay short of the berth pose's reference points


def circle_pads(pieces: Sequence[np.ndarray], scenario: Scenario, padding: float) -> list[float]:
    """m, per convex piece: the padding of the MPC's three circles.

    The berth lies inside the full padding (the hull is about 1 m from the pier, the circles
    reach R > B/2 sideways), so a piece near the goal is padded for the circles only as far as
    the goal's reference points allow: ``BERTH_GAP`` short of them, by the distance and by the
    half-spaces (a mitred corner of a sharp piece reaches farther than its padding). There the
    hull terms hold the real margin.
    """
    goal_pts = geometry.reference_points(scenario.goal.pose, scenario.vessel.length)
    out = []
    for piece in pieces:
        shape = ShapelyPolygon(piece)
        d = min(shape.distance(Point(*q)) for q in goal_pts)
        a, b = geometry.halfspaces(piece)
        d = min(d, float(np.min(np.max(goal_pts @ a.T - b, axis=1))))
        out.append(min(padding, max(d - BERTH_GAP, 0.0)))
    return out


def hull_margins(pieces: Sequence[np.ndarray], harbor: Harbor, scenario: Scenario,
                 boundary) -> tuple[list[float], float]:
    """m, per convex piece and for the (convex) boundary: the margin the MPC's hull terms keep.

    ``safety_margin`` plus ``HULL_BUFFER``, except where the berth pose itself leaves less
    (its own pier, the boats beside a slip): there, what the berth leaves, less 2 cm.
    """
    v, m = scenario.vessel, harbor.safety_margin + HULL_BUFFER
    hull = geometry.hull_polygon(scenario.goal.pose, v.length, v.beam)
    own = [geometry.signed_distance(hull, ShapelyPolygon(p)) for p in pieces]
    inside = geometry.boundary_clearance(hull, boundary)
    return [float(min(m, max(c - 0.02, 0.0))) for c in own], float(min(m, max(inside - 0.02, 0.0)))


def boundary_pads(a: np.ndarray, b: np.ndarray, scenario: Scenario, padding: float
                  ) -> tuple[np.ndarray, np.ndarray]:
    """m, per boundary edge (a.q <= b): the circles' padding and the hull terms' margin, as for
    obstacles: ``padding`` and ``safety_margin + HULL_BUFFER``, less where the berth pose is
    closer to that edge (a berth whose bow is close to the shore)."""
    v, m = scenario.vessel, scenario.harbor.safety_margin + HULL_BUFFER
    goal_pts = geometry.reference_points(scenario.goal.pose, v.length)
    corners = np.asarray(geometry.hull_polygon(scenario.goal.pose, v.length, v.beam).exterior.coords)[:-1]
    d_pts = np.min(b[None, :] - goal_pts @ a.T, axis=0)
    d_hull = np.min(b[None, :] - corners @ a.T, axis=0)
    pads = np.minimum(padding, np.maximum(d_pts - BERTH_GAP, 0.0))
    margins = np.minimum(m, np.maximum(d_hull - 0.02, 0.0))
    return pads, margins


def mpc_obstacles(harbor: Harbor, scenario: Scenario, padding: float) -> list[np.ndarray]:
    """The harbor's convex pieces (``geometry.convex_pieces``: every obstacle's, then the
    notches of a non-convex boundary), padded for the MPC's three circles (:func:`circle_pads`)."""
    pieces = geometry.convex_pieces(harbor).pieces
    return [geometry.pad_bevelled(piece, pad) if pad > 0 else geometry.orient_ccw(piece)
            for piece, pad in zip(pieces, circle_pads(pieces, scenario, padding))]


def build_map(harbor: Harbor, scenario: Scenario) -> MpcMap:
    """The planner's padded map and the MPC's slots for ``harbor``: one static slot candidate
    per convex piece, and the boundary rows of its convex hull (``pmap.boundary``; the notches
    of a non-convex boundary are pieces)."""
    spec_padding = circle_padding(scenario)
    pmap = planner.padded_map(harbor, scenario.vessel)
    hp = geometry.convex_pieces(harbor)
    pads = circle_pads(hp.pieces, scenario, spec_padding)
    margins, _ = hull_margins(hp.pieces, harbor, scenario, hp.hull)
    v = scenario.vessel
    a, b = geometry.halfspaces(pmap.boundary)
    b_real = b + pmap.padding  # the real (convex hull of the) boundary: pmap's is moved in by R + margin
    row_pads, row_margins = boundary_pads(a, b_real, scenario, spec_padding)
    rows = BOUNDARY.empty(len(b))
    rows[:, BOUNDARY["normal"]] = a
    # the circles' rows: the real boundary moved in by the circle padding (less near the berth)
    rows[:, BOUNDARY["offset"]] = (b_real - row_pads)[:, None]
    rows[:, BOUNDARY["on"]] = 1.0
    rows[:, BOUNDARY["corner_pad"]] = (row_pads - row_margins)[:, None]
    rows[:, BOUNDARY["hull_on"]] = 1.0
    static = StaticSlots(hp.pieces, pads, margins, (v.length / 2, v.beam / 2))
    return MpcMap(harbor=harbor, planner_map=pmap,
                  obstacles=tuple(mpc_obstacles(harbor, scenario, spec_padding)),
                  static=static, boundary_rows=rows)


def circle_padding(scenario: Scenario) -> float:
    """m: how far the MPC pads obstacles for its three circles, B/2 plus the safety margin.

    The hull terms hold the real hull's margin; the circles are the guard for what they cannot
    see (a long, thin pier across the hull's middle, between its corners). Circles of radius
    B/2 + margin at -L/3, 0 and +L/3 cover the centreline (2 (B/2 + margin) > L/3), and they
    switch on only inside the margin, after the hull terms: two walls at once are what PANOC
    crawls along.
    """
    return scenario.vessel.beam / 2 + scenario.harbor.safety_margin


def padding_of(scenario: Scenario) -> float:
    """m: the hull-circle radius R plus the safety margin."""
    v = scenario.vessel
    return geometry.hull_radius(v.length, v.beam) + scenario.harbor.safety_margin


@dataclass(frozen=True)
class ProblemSpec:
    """What the builder needs besides the step's data, fixed for a run."""

    layout: ParamLayout
    nu_min: np.ndarray
    nu_max: np.ndarray
    ref_offset: float  # m, L/3
    hull_half: tuple[float, float]  # m, L/2 and B/2
    padding: float  # m, R + margin: ellipses are inflated by it
    # a moving vessel (speed >= stopped_speed) is inflated by padding + max(traffic_buffer,
    # traffic_lag * its speed, vessel_margin) (MpcConfig's two, zero on the kinematic plant;
    # vessel_margin: what harbor.traffic_margin asks beyond the safety margin)
    traffic_buffer: float
    traffic_lag: float
    stopped_speed: float
    reach: float  # m the boat can travel over one horizon, plus half a hull length
    reach_margin: float  # m beyond the reach that obstacles stay in their slots
    path_spacing: float  # m between the points of the path window
    vessel_margin: float = 0.0  # m: harbor.traffic_margin - safety_margin, at least 0

    def traffic_margin(self, tr: Traffic) -> float:
        """m beyond ``padding`` that the ellipse of vessel ``tr`` is inflated by: for a moving
        vessel, enough that the hull keeps ``harbor.traffic_margin`` from it (and the plant's
        buffer, when larger); a stopped one keeps ``safety_margin``, like an obstacle."""
        speed = math.hypot(*tr.velocity)
        if speed < self.stopped_speed:
            return 0.0
        return max(self.traffic_buffer, self.traffic_lag * speed, self.vessel_margin)

    def mpc_axes(self, tr: Traffic) -> tuple[float, float]:
        """The semi-axes of vessel ``tr``'s ellipse as the MPC sees it: inflated to contain the
        hull padding and the traffic margin all round."""
        return inflated_axes(tuple(tr.semi_axes), self.padding + self.traffic_margin(tr))

    @classmethod
    def of(cls, scenario: Scenario, config) -> ProblemSpec:
        v, s = scenario.vessel, config.sizes
        horizon_time = s.horizon * s.dt
        lookahead = max(v.cruise_speed * horizon_time, 2.0)
        return cls(layout=ParamLayout(s), nu_min=v.nu_min, nu_max=v.nu_max,
                   ref_offset=v.length / 3, hull_half=(v.length / 2, v.beam / 2),
                   padding=padding_of(scenario),
                   traffic_buffer=config.traffic_buffer, traffic_lag=config.traffic_lag,
                   stopped_speed=config.stopped_speed,
                   reach=max(abs(v.surge[0]), abs(v.surge[1])) * horizon_time + v.length / 2,
                   reach_margin=config.reach_margin,
                   path_spacing=max(lookahead * 1.5 / (s.n_path - 1), 0.5),
                   vessel_margin=max(scenario.harbor.traffic_margin - scenario.harbor.safety_margin, 0.0))


def build_parameters(snap: Snapshot, targets: Targets, mpc_map: MpcMap, spec: ProblemSpec) -> np.ndarray:
    """The parameter vector of one MPC step."""
    sizes = spec.layout.sizes
    eta = snap.eta
    near = mpc_map.static.distance_bound(eta[:2])
    order = [i for i in np.argsort(near) if near[i] <= spec.reach + spec.reach_margin]
    nu_min, nu_max = capped_bounds(spec, targets.speed_cap, targets.surge_max)
    return spec.layout.pack(
        eta0=eta, nu_prev=snap.nu, eta_f=targets.eta_f, nu_ref=targets.nu_ref, nu_min=nu_min,
        nu_max=nu_max, weights=targets.weights, ref_offset=spec.ref_offset, hull_half=spec.hull_half,
        boundary=boundary_slots(mpc_map.boundary_rows, eta[:2], sizes.n_boundary),
        static=mpc_map.static.slots(order, sizes.n_static),
        moving=moving_slots(snap, spec, sizes),
        path=(np.tile(targets.point, (sizes.n_path, 1)) if targets.point is not None
              else targets.route.tracker.window(targets.s, sizes.n_path, spec.path_spacing,
                                                targets.lane_offset)))


def capped_bounds(spec: ProblemSpec, speed_cap: float, surge_max: float = math.inf
                  ) -> tuple[np.ndarray, np.ndarray]:
    """The vessel's velocity box with |u| capped at ``speed_cap`` and |v| at half of it (r
    unchanged): the box's corners then exceed the cap by at most 12 %, which the command's
    norm scaling (``PlanKeeper.solve``) takes off without turning the plan much. ``surge_max``
    bounds the surge ahead only (``Targets.surge_max``: giving way, the boat may still back
    and crab)."""
    cap = np.array([speed_cap, 0.5 * speed_cap, np.inf])
    lo, hi = np.maximum(spec.nu_min, -cap), np.minimum(spec.nu_max, cap)
    if surge_max < hi[0]:
        hi[0] = max(surge_max, 0.0, lo[0])
    return lo, hi


def boundary_slots(rows: np.ndarray, q: np.ndarray, n: int) -> np.ndarray:
    """The boundary rows, the ``n`` nearest to q when there are more."""
    if len(rows) > n:
        h = rows[:, BOUNDARY.offset("offset")] - rows[:, BOUNDARY["normal"]] @ q
        rows = rows[np.argsort(h)[:n]]
    out = BOUNDARY.empty(n)
    out[: len(rows)] = rows
    return out


@lru_cache(maxsize=256)
def inflated_axes(semi_axes: tuple[float, float], padding: float) -> tuple[float, float]:
    """geometry.inflate_ellipse_axes is a search; a vessel's axes and the padding do not change."""
    return geometry.inflate_ellipse_axes(semi_axes, padding)


def moving_slots(snap: Snapshot, spec: ProblemSpec, sizes) -> np.ndarray:
    """The vessels that come closest over the horizon (both at constant velocity), each as its
    true ellipse inflated to contain the hull padding, in the moving slots."""
    out = MOVING.empty(sizes.n_moving)
    traffic: Sequence[Traffic] = snap.traffic
    if not traffic:
        return out
    eta, nu = snap.eta, snap.nu
    ks = np.arange(sizes.horizon + 1) * sizes.dt
    c, sn = math.cos(eta[2]), math.sin(eta[2])
    vel = np.array([c * nu[0] - sn * nu[1], sn * nu[0] + c * nu[1]])
    boat = eta[:2] + ks[:, None] * vel
    ranked = []
    for i, tr in enumerate(traffic):
        a, b = spec.mpc_axes(tr)
        centre = np.asarray(tr.center, float)  # a snapshot: the position now
        track = centre + ks[:, None] * np.asarray(tr.velocity)
        approach = float(np.min(np.linalg.norm(boat - track, axis=1))) - max(a, b)
        if approach < spec.reach:
            ranked.append((approach, i, centre, a, b))
    ranked.sort(key=lambda r: r[0])
    for j, (_, i, centre, a, b) in enumerate(ranked[: sizes.n_moving]):
        tr = traffic[i]
        out[j] = MOVING.encode(center=centre, velocity=tr.velocity, semi_axes=(a, b), rotation=tr.heading)
    return out
