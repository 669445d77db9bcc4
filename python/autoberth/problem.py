"""The problem builder: (snapshot, targets, map) -> the solver's parameter vector.

Everything here is a pure function of its inputs: it culls the static obstacles to the nearest
slots, pads the obstacles for the MPC, ranks and inflates the traffic ellipses, takes the path
window ahead of the boat and packs it all with ``ocp.ParamLayout``, through the slot encodings
of ``ocp`` (no field index is written here).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Sequence

import numpy as np
from shapely.geometry import Point
from shapely.geometry import Polygon as ShapelyPolygon

from . import geometry, planner
from .ocp import BOUNDARY, HALFSPACE, HALFSPACES_PER_OBSTACLE, MOVING, STATIC, ParamLayout
from .scenario import Harbor, Scenario, Traffic
from .supervisor import Targets
from .world import Snapshot

__all__ = ["MpcMap", "ProblemSpec", "StaticSlots", "build_map", "build_parameters"]


class StaticSlots:
    """Padded static obstacles in solver-slot form, built once per map."""

    def __init__(self, polygons: Sequence[np.ndarray]):
        rows, scales = [], []
        for poly in polygons:
            a, b = geometry.halfspaces(poly)
            if len(b) == HALFSPACES_PER_OBSTACLE - 1:  # triangles repeat one edge
                a, b = np.vstack([a, a[:1]]), np.concatenate([b, b[:1]])
            if len(b) != HALFSPACES_PER_OBSTACLE:
                raise ValueError(f"MPC obstacle slots take 3 or 4 edges, got {len(b)}")
            c = np.mean(np.asarray(poly, float), axis=0)
            h = b - a @ c
            # Normalise so the term is depth^2 at the centroid (docs/formulation.md: raw products
            # of squared hinges carry the far edges' distances, ~3e8 x depth^2 for a long pier).
            scales.append(float(np.min(h) ** 2 / np.prod(h ** 2)))
            half = np.empty((HALFSPACES_PER_OBSTACLE, HALFSPACE.width))
            half[:, HALFSPACE["normal"]] = a
            half[:, HALFSPACE["offset"]] = b[:, None]
            rows.append(half)
        self.rows = np.array(rows).reshape(-1, HALFSPACES_PER_OBSTACLE, HALFSPACE.width)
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
        for j, i in enumerate(idx[:n_slots]):
            out[j] = STATIC.encode(halfspaces=self.rows[i], scale=self.scales[i])
        return out


@dataclass(frozen=True, eq=False)
class MpcMap:
    """One harbor as the MPC and the planner see it (rebuilt only when the harbor changes)."""

    harbor: Harbor
    planner_map: planner.PaddedMap  # padded by R + margin, for planning and plots
    obstacles: tuple[np.ndarray, ...]  # padded for the MPC's three circles
    static: StaticSlots
    boundary_rows: np.ndarray  # (n, BOUNDARY.width), every row on


def mpc_obstacles(harbor: Harbor, scenario: Scenario, padding: float) -> list[np.ndarray]:
    """Obstacles padded for the MPC's three circles.

    The berth lies inside the full padding (the hull is about 1 m from the pier, the circles
    reach R > B/2 sideways), so an obstacle near the goal is padded only as far as the goal's
    reference points allow; the real-hull clearance is what metrics check.
    """
    goal_pts = geometry.reference_points(scenario.goal.pose, scenario.vessel.length)
    out = []
    for obs in harbor.obstacles:
        poly = np.asarray(obs, float)
        shape = ShapelyPolygon(poly)
        d = min(shape.distance(Point(*q)) for q in goal_pts)
        pad = min(padding, max(d - 0.05, 0.0))
        out.append(geometry.pad_convex(poly, pad) if pad > 0 else geometry.orient_ccw(poly))
    return out


def build_map(harbor: Harbor, scenario: Scenario) -> MpcMap:
    """The planner's padded map and the MPC's slots for ``harbor``."""
    spec_padding = padding_of(scenario)
    pmap = planner.padded_map(harbor, scenario.vessel)
    obstacles = mpc_obstacles(harbor, scenario, spec_padding)
    a, b = geometry.halfspaces(pmap.boundary)
    rows = BOUNDARY.empty(len(b))
    rows[:, BOUNDARY["normal"]] = a
    rows[:, BOUNDARY["offset"]] = b[:, None]
    rows[:, BOUNDARY["on"]] = 1.0
    return MpcMap(harbor=harbor, planner_map=pmap, obstacles=tuple(obstacles),
                  static=StaticSlots(obstacles), boundary_rows=rows)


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
    padding: float  # m, R + margin: ellipses are inflated by it
    reach: float  # m the boat can travel over one horizon, plus half a hull length
    reach_margin: float  # m beyond the reach that obstacles stay in their slots
    path_spacing: float  # m between the points of the path window

    @classmethod
    def of(cls, scenario: Scenario, config) -> "ProblemSpec":
        v, s = scenario.vessel, config.sizes
        horizon_time = s.horizon * s.dt
        lookahead = max(v.cruise_speed * horizon_time, 2.0)
        return cls(layout=ParamLayout(s), nu_min=v.nu_min, nu_max=v.nu_max,
                   ref_offset=v.length / 3, padding=padding_of(scenario),
                   reach=max(abs(v.surge[0]), abs(v.surge[1])) * horizon_time + v.length / 2,
                   reach_margin=config.reach_margin,
                   path_spacing=max(lookahead * 1.5 / (s.n_path - 1), 0.5))


def build_parameters(snap: Snapshot, targets: Targets, mpc_map: MpcMap, spec: ProblemSpec) -> np.ndarray:
    """The parameter vector of one MPC step."""
    sizes = spec.layout.sizes
    eta = snap.eta
    near = mpc_map.static.distance_bound(eta[:2])
    order = [i for i in np.argsort(near) if near[i] <= spec.reach + spec.reach_margin]
    return spec.layout.pack(
        eta0=eta, nu_prev=snap.nu, eta_f=targets.eta_f, nu_ref=targets.nu_ref, nu_min=spec.nu_min,
        nu_max=spec.nu_max, weights=targets.weights, ref_offset=spec.ref_offset,
        boundary=boundary_slots(mpc_map.boundary_rows, eta[:2], sizes.n_boundary),
        static=mpc_map.static.slots(order, sizes.n_static),
        moving=moving_slots(snap, spec, sizes),
        path=targets.route.tracker.window(targets.s, sizes.n_path, spec.path_spacing))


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
        a, b = inflated_axes(tuple(tr.semi_axes), spec.padding)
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
