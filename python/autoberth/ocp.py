"""The one optimal control problem (docs/formulation.md), in CasADi, and its parameter layout.

Everything that solves the docking problem — the generated PANOC solver, IPOPT in single and
multiple shooting, fatrop — builds its cost from the functions in this module, so a comparison
compares solvers, not formulations.

The cost is split into three pieces that every transcription shares:

- ``control_cost(nu_k, nu_{k-1})``: control reference, acceleration and forward-drive terms;
- ``state_cost(eta_k, k)``: static polygons, boundary, moving ellipses and cross-track error,
  evaluated at the three hull reference points of the pose reached after step k (k = 1..N);
- ``terminal_cost(eta_N)``: terminal pose.

Single shooting (PANOC, IPOPT-SS) rolls the states out of U; multiple shooting (IPOPT-MS,
fatrop) makes them decision variables. Each piece is a ``casadi.Function`` built once from SX and
called N times, so generated code holds each piece once instead of one expanded graph.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import casadi as cs
import numpy as np

NX = 3  # pose eta = (x, y, psi)
NU = 3  # body velocity nu = (u, v, r), the control input
EPS_SEG = 1e-9  # m^2, keeps the segment projection finite for zero-length segments

# Weight names, in parameter order. Defaults are tuned for the 12.5 m boat (see mpc.py).
WEIGHT_NAMES = (
    "obstacle",  # Q_O
    "boundary",  # Q_B
    "moving",  # Q_D
    "cte",  # Q_CTE
    "nu_u", "nu_v", "nu_r",  # Q_nu, diagonal
    "acc_u", "acc_v", "acc_r",  # Q_A, diagonal
    "sway_acc",  # Q_V
    "terminal_pos",  # Q_N
    "terminal_psi",  # Q_psi
    "hull",  # Q_H, on the real hull rectangle against the static polygons and the boundary
    "stage_psi",  # Q_psi,k: every stage's heading towards eta_f's (the pose reference of a leg)
)

# A static slot's half-spaces: a piece's 3 or 4 edges and the bevels of its corners sharper than
# geometry.MITRE_LIMIT allows (at most 3: issue 23), the rest neutral rows (normal 0, offset
# NEUTRAL_OFFSET, deeper than any hinge cap: a constant factor of the product). The vertex test
# takes the piece's own vertices (triangles repeat one).
HALFSPACES_PER_OBSTACLE = 7
NEUTRAL_OFFSET = 1e4  # m
VERTICES_PER_OBSTACLE = 4


@dataclass(frozen=True)
class SlotEncoding:
    """The fields of one row of a parameter block, in order: the one definition of their offsets.

    ``encode`` builds a row from named fields, ``empty`` the rows of switched-off slots (which
    hold ``off`` values where a field must stay harmless, e.g. unit ellipse axes, because the
    CasADi expression divides by them even when the slot is off). codegen emits every offset
    into the Rust layout file, so native.rs reads the same fields by name.
    """

    name: str
    fields: tuple[tuple[str, int], ...]  # (field, width)
    off: tuple[tuple[str, tuple[float, ...]], ...] = ()  # field values of a switched-off row
    defaults: tuple[tuple[str, tuple[float, ...]], ...] = ()  # fields ``encode`` may leave out

    @property
    def width(self) -> int:
        return sum(w for _, w in self.fields)

    def offset(self, field: str) -> int:
        start = 0
        for name, width in self.fields:
            if name == field:
                return start
            start += width
        raise KeyError(f"{self.name} has no field {field!r}; fields: {', '.join(self.names)}")

    def __getitem__(self, field: str) -> slice:
        """The columns of ``field``: ``rows[:, MOVING["semi_axes"]]``."""
        start = self.offset(field)
        return slice(start, start + dict(self.fields)[field])

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.fields)

    def encode(self, **values) -> np.ndarray:
        """One row from every field by name (``on`` defaults to 1)."""
        if "on" in self.names:
            values.setdefault("on", 1.0)
        for name, value in self.defaults:
            values.setdefault(name, value)
        unknown = set(values) - set(self.names)
        missing = [n for n in self.names if n not in values]
        if unknown or missing:
            raise ValueError(f"{self.name} row: missing {missing}, unknown {sorted(unknown)}")
        row = np.empty(self.width)
        for name, width in self.fields:
            v = np.asarray(values[name], dtype=float).ravel()
            if v.size != width:
                raise ValueError(f"{self.name} row: {name} needs {width} numbers, got {v.size}")
            row[self[name]] = v
        return row

    def empty(self, n: int) -> np.ndarray:
        """(n, width) rows of switched-off slots."""
        rows = np.zeros((n, self.width))
        for name, value in self.defaults + self.off:
            rows[:, self[name]] = value
        return rows


#: one half-space a.q <= b of a polygon (inside a static slot)
HALFSPACE = SlotEncoding("halfspace", (("normal", 2), ("offset", 1)))
#: a boundary row: the boat's reference points must satisfy normal . q <= offset, and with
#: ``hull_on`` its hull corners normal . c <= offset + corner_pad
BOUNDARY = SlotEncoding("boundary", (("normal", 2), ("offset", 1), ("on", 1), ("corner_pad", 1),
                                     ("hull_on", 1)),
                        defaults=(("corner_pad", (0.0,)), ("hull_on", (0.0,))))
#: a static obstacle: HALFSPACES_PER_OBSTACLE half-spaces of the polygon grown by the hull
#: margin, the circles' normalisation and hinge cap (:func:`hinge_normalisation`), on; then the
#: real-hull terms (docs/formulation.md): ``circle_pad`` m more for the three circles' reference
#: points, the corner term's normalisation and cap, the polygon's vertices (triangles repeat one),
#: the margin of the vertex test and its normalisation. ``corner_scale`` and ``vertex_scale`` 0
#: switch the hull terms off.
STATIC = SlotEncoding("static", (("halfspaces", HALFSPACE.width * HALFSPACES_PER_OBSTACLE),
                                 ("scale", 1), ("depth", 1), ("inv_depth", 1), ("on", 1),
                                 ("circle_pad", 1), ("corner_scale", 1), ("corner_depth", 1),
                                 ("corner_inv_depth", 1),
                                 ("vertices", 2 * VERTICES_PER_OBSTACLE), ("margin", 1),
                                 ("vertex_scale", 1)),
                      defaults=(("circle_pad", (0.0,)), ("corner_scale", (0.0,)),
                                ("corner_depth", (0.0,)), ("corner_inv_depth", (0.0,)),
                                ("vertices", (0.0,) * 2 * VERTICES_PER_OBSTACLE), ("margin", (0.0,)),
                                ("vertex_scale", (0.0,))))
#: a moving obstacle: centre now, velocity, inflated semi-axes, rotation (rad), on
MOVING = SlotEncoding("moving", (("center", 2), ("velocity", 2), ("semi_axes", 2), ("rotation", 1),
                                 ("on", 1)), off=(("semi_axes", (1.0, 1.0)),))
ENCODINGS = (HALFSPACE, BOUNDARY, STATIC, MOVING)

STATIC_SLOT = STATIC.width
BOUNDARY_ROW = BOUNDARY.width
MOVING_SLOT = MOVING.width


@dataclass(frozen=True)
class Sizes:
    """The sizes fixed at code generation."""

    horizon: int = 40  # N
    dt: float = 0.25  # s
    n_static: int = 16  # N_O static-obstacle slots
    n_moving: int = 4  # N_D moving-obstacle slots
    n_path: int = 10  # P path points
    n_boundary: int = 8  # boundary half-space rows (convex boundary with up to 8 edges)

    def __post_init__(self) -> None:
        for name in ("horizon", "n_static", "n_moving", "n_path", "n_boundary"):
            value = getattr(self, name)
            if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) \
                    or value < 1:
                raise ValueError(f"Sizes.{name} must be a positive integer, got {value!r}")
            object.__setattr__(self, name, int(value))  # numpy integers become plain ints
        if self.n_path < 2:
            raise ValueError(f"Sizes.n_path must be at least 2, got {self.n_path}")
        dt = self.dt
        if isinstance(dt, (bool, np.bool_)) or not isinstance(dt, (int, float, np.integer, np.floating)) \
                or not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"Sizes.dt must be a positive number of seconds, got {dt!r}")
        object.__setattr__(self, "dt", float(dt))

    @property
    def n_decision(self) -> int:
        return NU * self.horizon

    def tag(self) -> str:
        return (f"N{self.horizon}_dt{int(round(self.dt * 1000))}ms_O{self.n_static}"
                f"_D{self.n_moving}_P{self.n_path}_B{self.n_boundary}")


class ParamLayout:
    """Where each quantity sits in the solver's parameter vector p. Defined here only."""

    def __init__(self, sizes: Sizes):
        _require_sizes(sizes, "ParamLayout")
        self.sizes = sizes
        fields = [
            ("eta0", NX),
            ("nu_prev", NU),
            ("eta_f", NX),
            ("nu_ref", NU),
            ("nu_min", NU),  # box bounds, so one solver serves every vessel
            ("nu_max", NU),
            ("weights", len(WEIGHT_NAMES)),
            ("ref_offset", 1),  # m, L/3: distance of the bow and stern points from the centre
            ("hull_half", 2),  # m, L/2 and B/2: the real hull rectangle
            ("boundary", BOUNDARY.width * sizes.n_boundary),
            ("static", STATIC.width * sizes.n_static),
            ("moving", MOVING.width * sizes.n_moving),
            ("path", 2 * sizes.n_path),
        ]
        self.slices: dict[str, slice] = {}
        start = 0
        for name, length in fields:
            self.slices[name] = slice(start, start + length)
            start += length
        self.size = start

    def __getitem__(self, name: str) -> slice:
        return self.slices[name]

    def pack(
        self,
        *,
        eta0,
        nu_prev,
        eta_f,
        nu_ref,
        nu_min,
        nu_max,
        weights,
        ref_offset: float,
        hull_half=(0.0, 0.0),
        boundary,
        static,
        moving,
        path,
    ) -> np.ndarray:
        """Assemble p from its parts.

        ``boundary`` is (n_boundary, 4), ``static`` (n_static, 14), ``moving`` (n_moving, 8) and
        ``path`` (n_path, 2), each also accepted flat (row-major); rows with ``on = 0`` are
        ignored by the cost.

        Raises
        ------
        ValueError
            A block of the wrong length or shape, not numbers, or not finite: the message names
            the block (and the first non-finite entry).
        """
        p = np.zeros(self.size)
        parts = dict(eta0=eta0, nu_prev=nu_prev, eta_f=eta_f, nu_ref=nu_ref, nu_min=nu_min,
                     nu_max=nu_max, weights=weights,
                     ref_offset=[ref_offset], hull_half=hull_half, boundary=boundary, static=static, moving=moving,
                     path=path)
        shapes = self._shapes()
        for name, value in parts.items():
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                raise ValueError(f"parameter block '{name}' must be numbers, got {value!r}") from None
            flat = arr.ravel()
            expected = self.slices[name].stop - self.slices[name].start
            if flat.size != expected:
                raise ValueError(f"parameter block '{name}' needs {expected} numbers, got {flat.size}")
            if name in shapes and arr.ndim > 1 and arr.shape != shapes[name]:
                raise ValueError(f"parameter block '{name}' needs shape {shapes[name]} (or "
                                 f"{expected} numbers, flat), got shape {arr.shape}")
            bad = ~np.isfinite(flat)
            if bad.any():
                i = int(np.argmax(bad))
                raise ValueError(f"parameter block '{name}' is not finite: entry {i} is {flat[i]}")
            p[self.slices[name]] = flat
        return p

    def _shapes(self) -> dict[str, tuple[int, int]]:
        s = self.sizes
        return {"boundary": (s.n_boundary, BOUNDARY.width), "static": (s.n_static, STATIC.width),
                "moving": (s.n_moving, MOVING.width), "path": (s.n_path, 2)}

    def empty(self, block: str) -> np.ndarray:
        """The rows of a slot block ("boundary", "static" or "moving") with every slot off."""
        enc = {"boundary": BOUNDARY, "static": STATIC, "moving": MOVING}[block]
        return enc.empty(self._shapes()[block][0])

    def check(self, p, who: str = "parameter vector") -> np.ndarray:
        """p as a float vector of this layout, all finite, else ValueError naming the blocks."""
        try:
            p = np.asarray(p, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{who}: parameter vector must be numbers") from None
        if p.shape != (self.size,):
            raise ValueError(f"{who}: parameter vector needs shape ({self.size},), got {p.shape}")
        bad = ~np.isfinite(p)
        if bad.any():
            blocks = [name for name, sl in self.slices.items() if bad[sl].any()]
            i = int(np.argmax(bad))
            raise ValueError(f"{who}: parameter vector is not finite in block(s) "
                             f"{', '.join(blocks)} (p[{i}] = {p[i]})")
        return p

    def unpack(self, p) -> dict[str, np.ndarray]:
        p = np.asarray(p, dtype=float)
        if p.shape != (self.size,):
            raise ValueError(f"parameter vector needs shape ({self.size},), got {p.shape}")
        shapes = self._shapes()
        out = {}
        for name, sl in self.slices.items():
            block = p[sl]
            out[name] = block.reshape(shapes[name]) if name in shapes else block.copy()
        out["ref_offset"] = float(out["ref_offset"][0])
        return out


def weights_vector(**weights: float) -> np.ndarray:
    """Weights in parameter order; every name in WEIGHT_NAMES is required."""
    missing = [n for n in WEIGHT_NAMES if n not in weights]
    unknown = [n for n in weights if n not in WEIGHT_NAMES]
    if missing or unknown:
        raise ValueError(f"weights: missing {missing}, unknown {unknown}")
    out = []
    for n in WEIGHT_NAMES:
        w = weights[n]
        try:
            x = float(w)
        except (TypeError, ValueError):
            raise ValueError(f"weight {n!r} must be a number, got {w!r}") from None
        if isinstance(w, (bool, np.bool_)) or not (np.isfinite(x) and x >= 0):
            raise ValueError(f"weight {n!r} must be a finite number >= 0, got {w!r}")
        out.append(x)
    return np.array(out)


def _require_sizes(sizes, who: str) -> None:
    if not isinstance(sizes, Sizes):
        raise TypeError(f"{who} needs an autoberth.ocp.Sizes, got {type(sizes).__name__}")


# ----------------------------------------------------------------------------------------------
# Model
# ----------------------------------------------------------------------------------------------

def rotation(psi):
    """R(psi) of docs/formulation.md, for CasADi or numpy scalars."""
    c, s = cs.cos(psi), cs.sin(psi)
    return cs.vertcat(cs.horzcat(c, -s, 0), cs.horzcat(s, c, 0), cs.horzcat(0, 0, 1))


def kinematics(eta, nu):
    """eta_dot = R(psi) nu."""
    return cs.mtimes(rotation(eta[2]), nu)


def rk4(eta, nu, dt):
    """One RK4 step of the kinematic model with nu held over dt (zero-order hold)."""
    k1 = kinematics(eta, nu)
    k2 = kinematics(eta + dt / 2 * k1, nu)
    k3 = kinematics(eta + dt / 2 * k2, nu)
    k4 = kinematics(eta + dt * k3, nu)
    return eta + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _pos(z):
    return cs.fmax(z, 0)


def capped_hinge(h, depth, inv_depth):
    """g(h): the depth h of a point inside one half-space, saturated smoothly at ``depth`` D:
    min(h, D) - min(h, D)^2 / (2 D) for h > 0 (so g ~ h near the edge, g' = 0 from D on), 0
    outside. ``inv_depth`` is 1 / D, or 0 with D = 0 (a slot that is off: g = 0, never NaN)."""
    hc = cs.fmin(_pos(h), depth)
    return hc - 0.5 * inv_depth * hc * hc


def hinge_normalisation(h_centre) -> tuple[float, float, float]:
    """(scale, depth, inv_depth) of a static slot's product of capped hinges, from the depths
    h_centre of its half-spaces at the polygon's centre (all > 0).

    A polygon's penalty at q is ``scale * prod_m g(h_m)^2`` (:func:`capped_hinge`). The cap D is
    the least depth at the centre, so every row farther than D from q counts the same constant
    D / 2, and ``scale = (D / 2)^(2 - 2M)`` takes those M - 1 constants out: near an edge, away
    from the polygon's corners, the penalty is g(d)^2 ~ d^2, whatever the polygon's size and
    however many rows it has (issue 23: a bevel row, or a neutral row, never weakens it). Within
    D of two edges (a corner) it is their product, as before.
    """
    h = np.asarray(h_centre, dtype=float)
    depth = float(np.min(h))
    if not (math.isfinite(depth) and depth > 0):
        raise ValueError(f"hinge_normalisation: the centre must lie inside every half-space, "
                         f"least depth {depth:g}")
    return float((depth / 2) ** (2 - 2 * len(h))), depth, 1.0 / depth


def angle_distance_sq(a, b):
    """Wrap-safe squared angle distance, 2(1 - cos(a - b)) ~ (a - b)^2 near zero."""
    return 2 * (1 - cs.cos(a - b))


class Formulation:
    """The cost pieces as CasADi Functions for one set of sizes."""

    def __init__(self, sizes: Sizes = Sizes()):
        _require_sizes(sizes, "Formulation")
        self.sizes = sizes
        self.layout = ParamLayout(sizes)

    # -- pieces -------------------------------------------------------------------------------
    @cached_property
    def step(self) -> cs.Function:
        eta = cs.SX.sym("eta", NX)
        nu = cs.SX.sym("nu", NU)
        return cs.Function("step", [eta, nu], [rk4(eta, nu, self.sizes.dt)], ["eta", "nu"], ["eta_next"])

    def _weights(self, p):
        w = p[self.layout["weights"]]
        return {name: w[i] for i, name in enumerate(WEIGHT_NAMES)}

    @cached_property
    def control_cost(self) -> cs.Function:
        nu = cs.SX.sym("nu", NU)
        nu_prev = cs.SX.sym("nu_prev", NU)
        p = cs.SX.sym("p", self.layout.size)
        w = self._weights(p)
        ref = p[self.layout["nu_ref"]]
        e = nu - ref
        d = nu - nu_prev
        cost = (w["nu_u"] * e[0] ** 2 + w["nu_v"] * e[1] ** 2 + w["nu_r"] * e[2] ** 2
                + w["acc_u"] * d[0] ** 2 + w["acc_v"] * d[1] ** 2 + w["acc_r"] * d[2] ** 2
                + w["sway_acc"] * (d[1] / self.sizes.dt) ** 2)
        return cs.Function("control_cost", [nu, nu_prev, p], [cost], ["nu", "nu_prev", "p"], ["cost"])

    def obstacle_terms(self, points, t, p):
        """Static, boundary and moving-obstacle penalties at the reference points (SX)."""
        lay, s = self.layout, self.sizes
        w = self._weights(p)
        bnd = cs.reshape(p[lay["boundary"]], BOUNDARY.width, s.n_boundary).T
        sta = cs.reshape(p[lay["static"]], STATIC.width, s.n_static).T
        mov = cs.reshape(p[lay["moving"]], MOVING.width, s.n_moving).T
        b_n, b_b, b_on = BOUNDARY.offset("normal"), BOUNDARY.offset("offset"), BOUNDARY.offset("on")
        s_h, s_scale, s_on = STATIC.offset("halfspaces"), STATIC.offset("scale"), STATIC.offset("on")
        h_n, h_b, h_w = HALFSPACE.offset("normal"), HALFSPACE.offset("offset"), HALFSPACE.width
        m_c, m_v, m_ax = MOVING.offset("center"), MOVING.offset("velocity"), MOVING.offset("semi_axes")
        m_rot, m_on = MOVING.offset("rotation"), MOVING.offset("on")
        j_o = 0
        j_b = 0
        j_d = 0
        for q in points:
            for m in range(s.n_boundary):
                h = bnd[m, b_b] - bnd[m, b_n] * q[0] - bnd[m, b_n + 1] * q[1]
                j_b += bnd[m, b_on] * _pos(-h) ** 2
            for n in range(s.n_static):
                prod = sta[n, s_scale]  # the normalisation
                pad = sta[n, STATIC.offset("circle_pad")]
                depth, inv = sta[n, STATIC.offset("depth")], sta[n, STATIC.offset("inv_depth")]
                for m in range(HALFSPACES_PER_OBSTACLE):
                    o = s_h + h_w * m
                    a_x, a_y, b = sta[n, o + h_n], sta[n, o + h_n + 1], sta[n, o + h_b]
                    prod = prod * capped_hinge(b + pad - a_x * q[0] - a_y * q[1], depth, inv) ** 2
                j_o += sta[n, s_on] * prod
            for n in range(s.n_moving):
                cx = mov[n, m_c] + t * mov[n, m_v]
                cy = mov[n, m_c + 1] + t * mov[n, m_v + 1]
                a, b, th = mov[n, m_ax], mov[n, m_ax + 1], mov[n, m_rot]
                dx, dy = q[0] - cx, q[1] - cy
                c, sn = cs.cos(th), cs.sin(th)
                along = c * dx + sn * dy
                across = -sn * dx + c * dy
                j_d += mov[n, m_on] * _pos(1 - (along / a) ** 2 - (across / b) ** 2) ** 2
        return w["obstacle"] * j_o + w["boundary"] * j_b + w["moving"] * j_d

    def hull_terms(self, eta, p):
        """The real hull rectangle against the static polygons and the boundary (SX).

        Two tests per polygon: every hull corner against the polygon's half-spaces (grown by the
        margin), a product of capped hinges like the circles' term, and every polygon
        vertex against the hull rectangle grown by the margin, in the body frame. Together they
        catch every overlap of a corner or a vertex; the circles catch the rest (a long, thin
        pier across the hull's middle). Boundary rows with ``hull_on`` hold the corners inside.
        """
        lay, s = self.layout, self.sizes
        bnd = cs.reshape(p[lay["boundary"]], BOUNDARY.width, s.n_boundary).T
        sta = cs.reshape(p[lay["static"]], STATIC.width, s.n_static).T
        half = p[lay["hull_half"]]
        c, sn = cs.cos(eta[2]), cs.sin(eta[2])
        corners = [cs.vertcat(eta[0] + c * fx * half[0] - sn * fy * half[1],
                              eta[1] + sn * fx * half[0] + c * fy * half[1])
                   for fx, fy in ((1, 1), (1, -1), (-1, -1), (-1, 1))]
        s_h, h_n, h_b, h_w = STATIC.offset("halfspaces"), HALFSPACE.offset("normal"), \
            HALFSPACE.offset("offset"), HALFSPACE.width
        j = 0
        for n in range(s.n_static):
            row = sta[n, :]
            on, k_c, k_v = row[STATIC.offset("on")], row[STATIC.offset("corner_scale")], \
                row[STATIC.offset("vertex_scale")]
            depth, inv = row[STATIC.offset("corner_depth")], row[STATIC.offset("corner_inv_depth")]
            for q in corners:
                prod = k_c
                for m in range(HALFSPACES_PER_OBSTACLE):
                    o = s_h + h_w * m
                    h = row[o + h_b] - row[o + h_n] * q[0] - row[o + h_n + 1] * q[1]
                    prod = prod * capped_hinge(h, depth, inv) ** 2
                j += on * prod
            margin = row[STATIC.offset("margin")]
            for i in range(VERTICES_PER_OBSTACLE):
                vx = row[STATIC.offset("vertices") + 2 * i] - eta[0]
                vy = row[STATIC.offset("vertices") + 2 * i + 1] - eta[1]
                dx, dy = c * vx + sn * vy, -sn * vx + c * vy  # the vertex in the body frame
                lx, ly = half[0] + margin, half[1] + margin
                j += on * k_v * (_pos(lx - dx) * _pos(lx + dx) * _pos(ly - dy) * _pos(ly + dy)) ** 2
        for m in range(s.n_boundary):
            row = bnd[m, :]
            for q in corners:
                h = (row[BOUNDARY.offset("offset")] + row[BOUNDARY.offset("corner_pad")]
                     - row[BOUNDARY.offset("normal")] * q[0] - row[BOUNDARY.offset("normal") + 1] * q[1])
                j += row[BOUNDARY.offset("hull_on")] * _pos(-h) ** 2
        return self._weights(p)["hull"] * j

    def cross_track(self, q, p):
        """Squared distance from q to the path window (polyline of n_path points)."""
        path = cs.reshape(p[self.layout["path"]], 2, self.sizes.n_path).T
        best = None
        for j in range(self.sizes.n_path - 1):
            s0 = path[j, :].T
            seg = path[j + 1, :].T - s0
            tt = cs.fmin(cs.fmax(cs.dot(q - s0, seg) / (cs.dot(seg, seg) + EPS_SEG), 0), 1)
            d = s0 + tt * seg - q
            dist = cs.dot(d, d)
            best = dist if best is None else cs.fmin(best, dist)
        return best

    @cached_property
    def state_cost(self) -> cs.Function:
        eta = cs.SX.sym("eta", NX)
        k = cs.SX.sym("k")  # step index along the horizon (time k * dt from now)
        p = cs.SX.sym("p", self.layout.size)
        w = self._weights(p)
        off = p[self.layout["ref_offset"]][0]
        centre = eta[0:2]
        heading = cs.vertcat(cs.cos(eta[2]), cs.sin(eta[2]))
        points = [centre + off * heading, centre, centre - off * heading]
        psi_ref = p[self.layout["eta_f"]][2]
        cost = (self.obstacle_terms(points, k * self.sizes.dt, p) + self.hull_terms(eta, p)
                + w["cte"] * self.cross_track(centre, p)
                + w["stage_psi"] * angle_distance_sq(eta[2], psi_ref))
        return cs.Function("state_cost", [eta, k, p], [cost], ["eta", "k", "p"], ["cost"])

    @cached_property
    def terminal_cost(self) -> cs.Function:
        eta = cs.SX.sym("eta", NX)
        p = cs.SX.sym("p", self.layout.size)
        w = self._weights(p)
        f = p[self.layout["eta_f"]]
        cost = (w["terminal_pos"] * ((eta[0] - f[0]) ** 2 + (eta[1] - f[1]) ** 2)
                + w["terminal_psi"] * angle_distance_sq(eta[2], f[2]))
        return cs.Function("terminal_cost", [eta, p], [cost], ["eta", "p"], ["cost"])

    # -- transcriptions -----------------------------------------------------------------------
    def single_shooting_cost(self, u, p):
        """J(U, p) with the states rolled out of U from eta0 (u: 3N vector, MX or SX)."""
        lay, n = self.layout, self.sizes.horizon
        eta = p[lay["eta0"]]
        nu_prev = p[lay["nu_prev"]]
        cost = 0
        for k in range(n):
            nu = u[NU * k:NU * (k + 1)]
            cost += self.control_cost(nu, nu_prev, p)
            eta = self.step(eta, nu)
            cost += self.state_cost(eta, k + 1, p)
            nu_prev = nu
        return cost + self.terminal_cost(eta, p)

    def unscale(self, z, p):
        """nu = nu_min + (nu_max - nu_min) * z, per step: PANOC works on z in [0, 1]^(3N).

        The unit box does not change with the vessel, and it puts surge, sway and yaw rate on one
        scale, which conditions PANOC's L-BFGS better than raw m/s against rad/s.
        """
        lo = p[self.layout["nu_min"]]
        span = p[self.layout["nu_max"]] - lo
        return cs.vertcat(*[lo + span * z[NU * k:NU * (k + 1)] for k in range(self.sizes.horizon)])

    def scale(self, u, p) -> np.ndarray:
        """Inverse of unscale, numpy; z is clipped into [0, 1].

        Raises ValueError unless nu_min < nu_max (finite) in every component and u is 3N
        finite numbers: a zero-width box has no scaled form.
        """
        lay = self.layout
        p = np.asarray(p, dtype=float).reshape(-1)
        if p.size != lay.size:
            raise ValueError(f"scale: parameter vector needs {lay.size} numbers, got {p.size}")
        lo1, hi1 = p[lay["nu_min"]], p[lay["nu_max"]]
        if not (np.all(np.isfinite(lo1)) and np.all(np.isfinite(hi1)) and np.all(lo1 < hi1)):
            raise ValueError(f"scale: nu_max must exceed nu_min in every component, got nu_min "
                             f"{lo1.tolist()}, nu_max {hi1.tolist()}")
        return self.scale_checked(check_plan(u, self.sizes.horizon, "scale"), p)

    def scale_checked(self, u: np.ndarray, p: np.ndarray) -> np.ndarray:
        """``scale`` for a caller that has already checked u ((N, 3), finite) and p (the
        layout, finite, nu_min < nu_max): no second validation on the solver's hot path."""
        lay = self.layout
        lo = p[lay["nu_min"]]
        z = (np.reshape(u, (-1, NU)) - lo) / (p[lay["nu_max"]] - lo)
        return np.clip(z, 0.0, 1.0, out=z).ravel()

    def rollout(self, u, p):
        """Poses (N+1, 3) reached by U from eta0 (numpy in, numpy out)."""
        u = check_plan(u, self.sizes.horizon, "rollout")
        p = np.asarray(p, dtype=float).reshape(-1)
        if p.size != self.layout.size:
            raise ValueError(f"rollout: parameter vector needs {self.layout.size} numbers, "
                             f"got {p.size}")
        eta0 = np.asarray(p[self.layout["eta0"]], dtype=float)
        etas = np.asarray(self._rollout_function(eta0, u.T))  # (3, N): eta_1 .. eta_N
        return np.vstack([eta0, etas.T])

    @cached_property
    def _rollout_function(self) -> cs.Function:
        """``step`` accumulated over the horizon: one call for the N poses of a plan."""
        return self.step.mapaccum("rollout", self.sizes.horizon)

    @cached_property
    def cost_function(self) -> cs.Function:
        """The common judge: J(U, p) as one CasADi Function (MX graph of the pieces)."""
        u = cs.MX.sym("u", self.sizes.n_decision)
        p = cs.MX.sym("p", self.layout.size)
        return cs.Function("cost", [u, p], [self.single_shooting_cost(u, p)], ["u", "p"], ["cost"])

    @cached_property
    def gradient_function(self) -> cs.Function:
        u = cs.MX.sym("u", self.sizes.n_decision)
        p = cs.MX.sym("p", self.layout.size)
        j = self.single_shooting_cost(u, p)
        return cs.Function("grad", [u, p], [cs.gradient(j, u)], ["u", "p"], ["grad"])

    def bounds(self, nu_min, nu_max) -> tuple[np.ndarray, np.ndarray]:
        """Box bounds on U from per-step (u, v, r) bounds (3 finite numbers each, min <= max)."""
        n = self.sizes.horizon
        lo = np.asarray(nu_min, float).reshape(-1)
        hi = np.asarray(nu_max, float).reshape(-1)
        if lo.shape != (NU,) or hi.shape != (NU,):
            raise ValueError(f"bounds: nu_min and nu_max need {NU} numbers each, got {lo.size} "
                             f"and {hi.size}")
        if not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(lo <= hi)):
            raise ValueError(f"bounds: need finite nu_min <= nu_max, got nu_min {lo.tolist()}, "
                             f"nu_max {hi.tolist()}")
        return np.tile(lo, n), np.tile(hi, n)


def check_plan(u, horizon: int, who: str, what: str = "the plan") -> np.ndarray:
    """u as an (N, 3) float array of finite numbers, from (N, 3) or flat 3N; else ValueError."""
    try:
        a = np.asarray(u, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{who}: {what} must be numbers") from None
    if a.shape not in ((horizon, NU), (horizon * NU,)):
        raise ValueError(f"{who}: {what} needs shape ({horizon}, {NU}) or ({horizon * NU},), "
                         f"got {a.shape}")
    a = a.reshape(horizon, NU)
    if not np.all(np.isfinite(a)):
        k = int(np.argmax(~np.all(np.isfinite(a), axis=1)))
        raise ValueError(f"{who}: {what} is not finite: step {k} is {a[k].tolist()}")
    return a
