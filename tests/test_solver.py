"""The compiled PANOC extension autoberth._solver against the CasADi formulation it came from.

Both backends ("casadi": the C that opengen generated, "native": the hand-written cost and
adjoint in native.rs) must equal ``Formulation.single_shooting_cost(Formulation.unscale(z, p), p)``
and its CasADi gradient, at random points and at points built so that every term is live.
"""
import ast
import math
import pathlib
from concurrent.futures import ThreadPoolExecutor

import casadi as cs
import numpy as np
import pytest

import autoberth
from autoberth import _solver as ext
from autoberth import ocp
from autoberth.ocp import BOUNDARY_ROW, MOVING_SLOT, NU, STATIC_SLOT, WEIGHT_NAMES, Formulation, Sizes
from autoberth.solvers.panoc import PanocSettings, PanocSolver, compiled_sizes, compiled_solver

SIZES = Sizes(**ext.SIZES)
FORM = Formulation(SIZES)
LAY = FORM.layout
N = SIZES.horizon
NZ = SIZES.n_decision
DT = SIZES.dt
BACKENDS = ("native", "casadi")

NU_MIN = np.array([-1.0, -0.5, -0.25])
NU_MAX = np.array([2.5, 0.5, 0.25])
WEIGHTS = dict(obstacle=10, boundary=10, moving=50, cte=1, nu_u=1, nu_v=5, nu_r=5, acc_u=5, acc_v=5,
               acc_r=20, sway_acc=0.1, terminal_pos=10, terminal_psi=20, hull=30, stage_psi=3)
TERMS = ("obstacle", "boundary", "moving", "cte", "hull")  # the state terms that need geometry to be live


# ----------------------------------------------------------------------------------------------
# Parameter vectors
# ----------------------------------------------------------------------------------------------

def halfspaces(vertices):
    """(a_x, a_y, b) rows of a counter-clockwise convex polygon: h = b - a.p > 0 inside."""
    v = np.asarray(vertices, dtype=float)
    rows = []
    for i in range(len(v)):
        p0, p1 = v[i], v[(i + 1) % len(v)]
        normal = np.array([p1[1] - p0[1], p0[0] - p1[0]])
        normal /= np.linalg.norm(normal)
        rows.append((normal[0], normal[1], normal @ p0))
    return np.array(rows)


def static_slot(vertices, on=1.0, circle_pad=0.0, margin=None):
    """A static slot: 3 or 4 half-spaces (triangles repeat an edge), size scale, on flag; with
    ``margin``, the hull terms on (the half-spaces are then the polygon grown by the margin)."""
    vertices = np.asarray(vertices, dtype=float)
    rows = halfspaces(vertices)
    assert len(rows) in (3, 4)
    verts = vertices
    if len(rows) == 3:
        rows = np.r_[rows, rows[:1]]
        verts = np.r_[vertices, vertices[:1]]
    spare = ocp.HALFSPACES_PER_OBSTACLE - 4  # neutral rows: normal 0, offset deeper than any cap
    if margin is not None:
        rows = rows + np.c_[np.zeros((4, 2)), np.full(4, margin)]
    rows = np.r_[rows, np.tile([0.0, 0.0, ocp.NEUTRAL_OFFSET], (spare, 1))]
    c = np.mean(vertices, axis=0)
    h = rows[:, 2] - rows[:, :2] @ c
    caps = ocp.hinge_normalisation(h + circle_pad)
    fields = dict(scale=caps[0], depth=caps[1], inv_depth=caps[2])
    if margin is None:
        return ocp.STATIC.encode(halfspaces=rows, on=on, circle_pad=circle_pad, **fields)
    corner = ocp.hinge_normalisation(h)
    return ocp.STATIC.encode(halfspaces=rows, on=on, circle_pad=circle_pad, **fields,
                             corner_scale=corner[0], corner_depth=corner[1], corner_inv_depth=corner[2],
                             vertices=verts, margin=margin, vertex_scale=1e-4)


def ellipse_points(rng, centre, a, b, n, jitter=0.25):
    """n counter-clockwise points on a rotated ellipse: a strictly convex polygon."""
    angles = (np.arange(n) + rng.uniform(-jitter, jitter, n)) * 2 * np.pi / n + rng.uniform(0, 2 * np.pi)
    th = rng.uniform(-np.pi, np.pi)
    local = np.c_[a * np.cos(angles), b * np.sin(angles)]
    rot = np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]])
    return local @ rot.T + centre


def rectangle(centre, length, width, theta):
    c, s = math.cos(theta), math.sin(theta)
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * [length / 2, width / 2]
    return local @ np.array([[c, -s], [s, c]]).T + centre


def pack(*, static=(), moving=(), boundary=(), path=None, eta0=(0, 0, 0), nu_prev=(1, 0, 0),
         eta_f=(20, 3, 0.2), nu_ref=(1.5, 0, 0), weights=None, static_rows=None, moving_rows=None,
         boundary_rows=None):
    """ParamLayout.pack with slots filled in order and the rest switched off."""
    bnd = LAY.empty("boundary") if boundary_rows is None else boundary_rows.copy()
    for i, row in enumerate(boundary):
        bnd[i] = row
    sta = LAY.empty("static") if static_rows is None else static_rows.copy()
    for i, slot in enumerate(static):
        sta[i] = slot
    mov = LAY.empty("moving") if moving_rows is None else moving_rows.copy()
    for i, slot in enumerate(moving):
        mov[i] = slot
    if path is None:
        path = np.c_[np.linspace(0, 20, SIZES.n_path), np.linspace(0, 3, SIZES.n_path)]
    return LAY.pack(eta0=eta0, nu_prev=nu_prev, eta_f=eta_f, nu_ref=nu_ref, nu_min=NU_MIN,
                    nu_max=NU_MAX, weights=ocp.weights_vector(**(weights or WEIGHTS)),
                    ref_offset=12.5 / 3, hull_half=(6.25, 1.95), boundary=bnd, static=sta,
                    moving=mov, path=path)


def boundary_rows_of(vertices, corner_pad=None):
    """Boundary rows; with ``corner_pad``, the hull corners held inside too."""
    extra = {} if corner_pad is None else {"corner_pad": corner_pad, "hull_on": 1.0}
    return np.array([ocp.BOUNDARY.encode(normal=(ax, ay), offset=b, **extra)
                     for ax, ay, b in halfspaces(vertices)])


def realistic_params():
    """The docking run of the brief: a harbor box, a pier, a buoy and a crossing boat."""
    harbor = [(-20, -30), (60, -30), (60, 30), (-20, 30)]
    pier = rectangle((10, -5), 4, 6, 0.0)
    buoy = [(5, 6), (9, 6), (7, 10)]
    crossing = (30, 10, -1, -0.5, 6, 3, 0.3, 1)
    return pack(static=[static_slot(pier), static_slot(buoy)], moving=[crossing],
                boundary=boundary_rows_of(harbor))


def random_params(rng):
    """Realistic random parameters: several live static slots, a live ellipse, junk in dead slots."""
    eta0 = (rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-np.pi, np.pi))
    eta_f = (rng.uniform(15, 25), rng.uniform(-5, 5), rng.uniform(-np.pi, np.pi))
    nu_prev = rng.uniform(NU_MIN, NU_MAX)
    # boundary: a convex polygon of 4..8 edges around the area, the unused rows zero
    n_edges = int(rng.integers(4, SIZES.n_boundary + 1))
    bnd = LAY.empty("boundary")
    bnd[:n_edges] = boundary_rows_of(ellipse_points(rng, (10, 0), rng.uniform(25, 40),
                                                    rng.uniform(18, 30), n_edges, jitter=0.1),
                                     corner_pad=rng.uniform(-1, 3) if rng.uniform() < 0.7 else None)
    if n_edges < SIZES.n_boundary and rng.uniform() < 0.5:
        bnd[n_edges] = ocp.BOUNDARY.encode(normal=rng.uniform(-1, 1, 2), offset=rng.uniform(-1, 1),
                                           on=0.0)  # a dead row with junk in it
    # static: 3..8 live slots at random indices, the others off (some with junk)
    sta = LAY.empty("static")
    live = rng.choice(SIZES.n_static, size=int(rng.integers(3, 9)), replace=False)
    for n in range(SIZES.n_static):
        if n in live:
            centre = rng.uniform([-5, -12], [25, 12])
            verts = ellipse_points(rng, centre, rng.uniform(1.5, 8), rng.uniform(1.5, 8),
                                   int(rng.choice([3, 4])))
            hull = rng.uniform() < 0.7
            sta[n] = static_slot(verts, circle_pad=rng.uniform(-0.5, 2.5),
                                 margin=rng.uniform(0.0, 0.8) if hull else None)
        elif rng.uniform() < 0.3:
            junk = rng.uniform(-10, 10, ocp.STATIC.width)
            junk[ocp.STATIC.offset("on")] = 0.0  # junk in every field, the slot off
            sta[n] = junk
    # moving: 1..2 live ellipses; dead slots keep a = b = 1 and junk elsewhere
    mov = LAY.empty("moving")
    live = rng.choice(SIZES.n_moving, size=int(rng.integers(1, 3)), replace=False)
    for n in range(SIZES.n_moving):
        if n in live:
            a = rng.uniform(3, 10)
            mov[n] = ocp.MOVING.encode(center=rng.uniform([-10, -15], [30, 15]),
                                       velocity=rng.uniform(-2, 2, 2),
                                       semi_axes=(a, rng.uniform(1.5, a)),
                                       rotation=rng.uniform(-np.pi, np.pi))
        else:
            junk = rng.uniform(-20, 20, 4)
            mov[n] = ocp.MOVING.encode(center=junk[:2], velocity=junk[2:], semi_axes=(1.0, 1.0),
                                       rotation=rng.uniform(-3, 3), on=0.0)
    # path window: a noisy line towards the target, sometimes with repeated points
    t = np.linspace(0, 1, SIZES.n_path)[:, None]
    path = (1 - t) * np.array(eta0[:2]) + t * np.array(eta_f[:2]) + rng.normal(0, 1.5, (SIZES.n_path, 2))
    if rng.uniform() < 0.3:
        j = int(rng.integers(1, SIZES.n_path - 1))
        path[j] = path[j - 1]
    return pack(eta0=eta0, nu_prev=nu_prev, eta_f=eta_f, path=path, boundary_rows=bnd,
                static_rows=sta, moving_rows=mov)


def reference_points(eta):
    off = 12.5 / 3
    h = off * np.array([math.cos(eta[2]), math.sin(eta[2])])
    return eta[:2] + h, eta[:2].copy(), eta[:2] - h


def active_params(rng, z):
    """Parameters built around the rollout of z so that every state term is live somewhere."""
    p = random_params(rng)
    traj = FORM.rollout(np.asarray(FORM.unscale(z, p)).ravel(), p)
    lay = LAY
    # a static rectangle around one reference point of one stage
    k = int(rng.integers(3, N))
    q = reference_points(traj[k])[int(rng.integers(0, 3))]
    slot = static_slot(rectangle(q + rng.uniform(-0.5, 0.5, 2), rng.uniform(3, 6), rng.uniform(2, 4),
                                 rng.uniform(-np.pi, np.pi)))
    slot_a, slot_b = (int(i) for i in rng.choice(SIZES.n_static, size=2, replace=False))
    start = lay["static"].start + slot_a * STATIC_SLOT
    p[start:start + STATIC_SLOT] = slot
    # a small buoy on the hull's side at another stage, hull terms on: its vertices fall inside
    # the hull rectangle and a corner inside its grown shape
    k = int(rng.integers(3, N))
    c, s_ = math.cos(traj[k, 2]), math.sin(traj[k, 2])
    side = traj[k, :2] + rng.uniform(-5, 5) * np.array([c, s_]) + 2.2 * np.array([-s_, c])
    slot = static_slot(rectangle(side, rng.uniform(0.6, 1.5), rng.uniform(0.6, 1.5), rng.uniform(-np.pi, np.pi)),
                       margin=rng.uniform(0.2, 0.8), circle_pad=rng.uniform(0, 2))
    start = lay["static"].start + slot_b * STATIC_SLOT
    p[start:start + STATIC_SLOT] = slot
    # an ellipse whose predicted centre passes near the boat at step k
    k = int(rng.integers(1, N + 1))
    v = rng.uniform(-2, 2, 2)
    a = rng.uniform(3, 8)
    centre = traj[k, :2] + rng.uniform(-1, 1, 2) - v * k * DT
    start = lay["moving"].start + int(rng.integers(0, SIZES.n_moving)) * MOVING_SLOT
    p[start:start + MOVING_SLOT] = ocp.MOVING.encode(center=centre, velocity=v, semi_axes=(a, rng.uniform(2, a)),
                                                     rotation=rng.uniform(-np.pi, np.pi))
    # a boundary edge that the end of the trajectory crosses
    d = traj[-1, :2] - traj[0, :2]
    if np.linalg.norm(d) < 1e-6:
        d = np.array([1.0, 0.0])
    d /= np.linalg.norm(d)
    b = float(d @ traj[-1, :2]) - 1.0
    start = lay["boundary"].start + int(rng.integers(0, SIZES.n_boundary)) * BOUNDARY_ROW
    p[start:start + BOUNDARY_ROW] = ocp.BOUNDARY.encode(normal=d, offset=b, corner_pad=rng.uniform(0, 2),
                                                        hull_on=1.0)
    return p


def only(p, *names):
    """p with every weight zero except those named."""
    q = p.copy()
    w = q[LAY["weights"]]
    for i, name in enumerate(WEIGHT_NAMES):
        if name not in names:
            w[i] = 0.0
    q[LAY["weights"]] = w
    return q


@pytest.fixture(scope="module")
def reference():
    """CasADi J(z, p) = single_shooting_cost(unscale(z, p), p) and its gradient."""
    z = cs.MX.sym("z", NZ)
    p = cs.MX.sym("p", LAY.size)
    j = FORM.single_shooting_cost(FORM.unscale(z, p), p)
    cost = cs.Function("J", [z, p], [j])
    grad = cs.Function("dJ", [z, p], [cs.gradient(j, z)])
    return (lambda zv, pv: float(cost(zv, pv))), (lambda zv, pv: np.asarray(grad(zv, pv)).ravel())


@pytest.fixture(scope="module", params=BACKENDS)
def solver(request):
    return compiled_solver(backend=request.param)


def assert_cost_equal(got, expected, rel=1e-9):
    assert math.isfinite(got)
    assert abs(got - expected) <= rel * abs(expected), (got, expected)


def assert_grad_equal(got, expected, rel=1e-9):
    assert got.shape == expected.shape == (NZ,)
    assert np.all(np.isfinite(got))
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(got, expected, rtol=rel, atol=rel * scale)


RANDOM_SEEDS = range(50)
ACTIVE_SEEDS = range(1000, 1025)


# ----------------------------------------------------------------------------------------------
# The build
# ----------------------------------------------------------------------------------------------

def test_release_build():
    assert ext.build_profile() == "release"


def test_built_for_this_cpu_unless_rustflags_say_otherwise():
    """build.sh compiles the extension with -C target-cpu=native (a RUSTFLAGS of one's own
    replaces it), and the extension reports the flags it was built with."""
    import os

    if "RUSTFLAGS" in os.environ:
        assert ext.RUSTFLAGS == " ".join(os.environ["RUSTFLAGS"].split())
    else:
        assert ext.RUSTFLAGS == "-C target-cpu=native"


def test_sizes_match_the_formulation():
    assert ext.N_DECISION == FORM.sizes.n_decision == NU * SIZES.horizon
    assert ext.N_PARAMETERS == LAY.size
    assert set(ext.SIZES) == {"horizon", "dt", "n_static", "n_moving", "n_path", "n_boundary"}
    assert compiled_sizes() == SIZES
    s = compiled_solver()
    assert (s.n_decision, s.n_parameters) == (ext.N_DECISION, ext.N_PARAMETERS)


# ----------------------------------------------------------------------------------------------
# Both backends equal the CasADi formulation
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("seed", RANDOM_SEEDS)
def test_backends_equal_casadi_at_random_points(seed, reference, solver):
    cost, grad = reference
    rng = np.random.default_rng(seed)
    p = random_params(rng)
    z = rng.uniform(0, 1, NZ)
    assert_cost_equal(solver.cost(z, p), cost(z, p))
    assert_grad_equal(solver.gradient(z, p), grad(z, p))


@pytest.mark.parametrize("seed", ACTIVE_SEEDS)
def test_backends_equal_casadi_with_every_term_live(seed, reference, solver):
    cost, grad = reference
    rng = np.random.default_rng(seed)
    z = rng.uniform(0, 1, NZ)
    p = active_params(rng, z)
    for term in TERMS:  # the point really exercises every term
        assert cost(z, only(p, term)) > 0, term
        assert_cost_equal(solver.cost(z, only(p, term)), cost(z, only(p, term)))
        assert_grad_equal(solver.gradient(z, only(p, term)), grad(z, only(p, term)))
    assert_cost_equal(solver.cost(z, p), cost(z, p))
    assert_grad_equal(solver.gradient(z, p), grad(z, p))


@pytest.mark.parametrize("name", WEIGHT_NAMES)
def test_backends_equal_casadi_term_by_term(name, reference, solver):
    """Each weight alone, at a point where its term is live: a wrong weight index shows here."""
    cost, grad = reference
    rng = np.random.default_rng(7)
    z = rng.uniform(0, 1, NZ)
    p = only(active_params(rng, z), name)
    expected = cost(z, p)
    assert expected > 0
    assert_cost_equal(solver.cost(z, p), expected)
    assert_grad_equal(solver.gradient(z, p), grad(z, p))


@pytest.mark.parametrize("z_value", [0.0, 1.0])
def test_backends_equal_casadi_on_the_box_faces(z_value, reference, solver):
    cost, grad = reference
    p = realistic_params()
    z = np.full(NZ, z_value)
    assert_cost_equal(solver.cost(z, p), cost(z, p))
    assert_grad_equal(solver.gradient(z, p), grad(z, p))


def test_switched_off_slots_are_ignored(solver):
    """Junk in slots with on = 0 changes nothing (native skips them, CasADi multiplies by 0)."""
    rng = np.random.default_rng(11)
    p = realistic_params()
    z = rng.uniform(0, 1, NZ)
    junk = p.copy()
    for n in range(2, SIZES.n_static):
        start = LAY["static"].start + n * STATIC_SLOT
        on = start + ocp.STATIC.offset("on")
        junk[start:on] = rng.uniform(-5, 5, on - start)  # every field before the on flag
    for n in range(1, SIZES.n_moving):
        start = LAY["moving"].start + n * MOVING_SLOT
        junk[start + ocp.MOVING.offset("center"):start + ocp.MOVING.offset("semi_axes")] = rng.uniform(-5, 5, 4)
        junk[start + ocp.MOVING.offset("rotation")] = rng.uniform(-3, 3)
    for m in range(4, SIZES.n_boundary):
        start = LAY["boundary"].start + m * BOUNDARY_ROW
        junk[start:start + ocp.BOUNDARY.offset("on")] = rng.uniform(-5, 5, 3)
    assert solver.cost(z, junk) == pytest.approx(solver.cost(z, p), rel=1e-13)
    np.testing.assert_allclose(solver.gradient(z, junk), solver.gradient(z, p), rtol=1e-12, atol=1e-12)


def test_native_scales_a_boundary_row_by_its_on_flag(reference):
    cost, grad = reference
    rng = np.random.default_rng(5)
    z = rng.uniform(0, 1, NZ)
    p = only(active_params(rng, z), "boundary")
    rows = p[LAY["boundary"]].reshape(SIZES.n_boundary, BOUNDARY_ROW)
    on = ocp.BOUNDARY.offset("on")
    rows[rows[:, on] != 0, on] = 2.0
    p[LAY["boundary"]] = rows.ravel()
    native = compiled_solver(backend="native")
    assert_cost_equal(native.cost(z, p), cost(z, p))
    assert_grad_equal(native.gradient(z, p), grad(z, p))


# ----------------------------------------------------------------------------------------------
# Finite differences of the native gradient
# ----------------------------------------------------------------------------------------------

def finite_difference(f, z, h=1e-6):
    g = np.empty_like(z)
    for i in range(z.size):
        e = np.zeros_like(z)
        e[i] = h
        g[i] = (f(z + e) - f(z - e)) / (2 * h)
    return g


@pytest.mark.parametrize("seed", [0, 1, 2, 1000, 1001, 1002])
def test_native_gradient_matches_finite_differences(seed):
    s = compiled_solver(backend="native")
    rng = np.random.default_rng(seed)
    z = rng.uniform(0.05, 0.95, NZ)
    p = active_params(rng, z) if seed >= 1000 else random_params(rng)
    g = s.gradient(z, p)
    fd = finite_difference(lambda x: s.cost(x, p), z)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-6 * np.max(np.abs(fd)))
    assert np.max(np.abs(g)) > 0


# ----------------------------------------------------------------------------------------------
# Input validation: errors, never crashes
# ----------------------------------------------------------------------------------------------

P0 = realistic_params()
Z0 = np.full(NZ, 0.5)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("size_delta", [-1, 1, -NZ])
def test_wrong_lengths_raise_value_error_naming_the_argument(backend, size_delta):
    s = compiled_solver(backend=backend)
    bad_p = np.zeros(max(LAY.size + size_delta, 0))
    bad_z = np.zeros(NZ + size_delta)
    with pytest.raises(ValueError, match=rf"^params must have length {LAY.size}, got {bad_p.size}"):
        s.solve(bad_p, Z0)
    with pytest.raises(ValueError, match=rf"^z0 must have length {NZ}, got {bad_z.size}"):
        s.solve(P0, bad_z)
    for method in (s.cost, s.gradient, s.time_evaluations):
        with pytest.raises(ValueError, match=rf"^z must have length {NZ}, got {bad_z.size}"):
            method(bad_z, P0)
        with pytest.raises(ValueError, match=rf"^params must have length {LAY.size}"):
            method(Z0, bad_p)


@pytest.mark.parametrize("backend", BACKENDS)
@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_inputs_raise_value_error_naming_the_index(backend, bad):
    s = compiled_solver(backend=backend)
    for i in (0, 17, LAY.size - 1):
        p = P0.copy()
        p[i] = bad
        with pytest.raises(ValueError, match=rf"^params\[{i}\] is"):
            s.solve(p, Z0)
        with pytest.raises(ValueError, match=rf"^params\[{i}\] is"):
            s.cost(Z0, p)
        with pytest.raises(ValueError, match=rf"^params\[{i}\] is"):
            s.gradient(Z0, p)
    for i in (0, 41, NZ - 1):
        z = Z0.copy()
        z[i] = bad
        with pytest.raises(ValueError, match=rf"^z0\[{i}\] is"):
            s.solve(P0, z)
        with pytest.raises(ValueError, match=rf"^z\[{i}\] is"):
            s.cost(z, P0)
        with pytest.raises(ValueError, match=rf"^z\[{i}\] is"):
            s.gradient(z, P0)


@pytest.mark.parametrize("kwargs,match", [
    (dict(tolerance=0.0), "tolerance"),
    (dict(tolerance=-1e-5), "tolerance"),
    (dict(tolerance=float("nan")), "tolerance"),
    (dict(tolerance=float("inf")), "tolerance"),
    (dict(lbfgs_memory=0), "lbfgs_memory"),
    (dict(lbfgs_memory=501), "lbfgs_memory"),
    (dict(max_iterations=0), "max_iterations"),
    (dict(max_duration_ms=-1.0), "max_duration_ms"),
    (dict(max_duration_ms=0.0), "max_duration_ms"),
    (dict(max_duration_ms=float("nan")), "max_duration_ms"),
    (dict(gradient_tolerance=0.0), "gradient_tolerance"),
    (dict(gradient_tolerance=-1e-3), "gradient_tolerance"),
    (dict(gradient_tolerance=float("nan")), "gradient_tolerance"),
    (dict(max_tolerance=0.0), "max_tolerance"),
    (dict(max_tolerance=float("inf")), "max_tolerance"),
    (dict(backend="ipopt"), "backend"),
    (dict(backend="Native"), "backend"),
])
def test_bad_constructor_arguments_raise_value_error(kwargs, match):
    with pytest.raises(ValueError, match=match):
        compiled_solver(**kwargs)


@pytest.mark.parametrize("kwargs", [dict(lbfgs_memory=-1), dict(max_iterations=-5),
                                    dict(tolerance="small"), dict(backend=3)])
def test_wrongly_typed_constructor_arguments_raise(kwargs):
    with pytest.raises((TypeError, ValueError, OverflowError)):
        compiled_solver(**kwargs)


BAD_ARRAYS = {
    "int64": lambda a: a.astype(np.int64),
    "float32": lambda a: a.astype(np.float32),
    "2-D": lambda a: a.reshape(1, -1),
    "column": lambda a: a.reshape(-1, 1),
    "list": lambda a: a.tolist(),
    "strided": lambda a: np.repeat(a, 2)[::2],
    "0-D": lambda a: np.float64(a[0]),
}


@pytest.mark.parametrize("kind", BAD_ARRAYS)
@pytest.mark.parametrize("backend", BACKENDS)
def test_bad_arrays_raise_type_or_value_error(kind, backend):
    s = compiled_solver(backend=backend)
    bad_p, bad_z = BAD_ARRAYS[kind](P0), BAD_ARRAYS[kind](Z0)
    calls = [lambda: s.solve(bad_p, Z0), lambda: s.solve(P0, bad_z), lambda: s.cost(bad_z, P0),
             lambda: s.cost(Z0, bad_p), lambda: s.gradient(bad_z, P0), lambda: s.gradient(Z0, bad_p),
             lambda: s.time_evaluations(bad_z, P0, 1)]
    for call in calls:
        with pytest.raises((TypeError, ValueError)):
            call()
    # and the solver still works afterwards
    assert s.cost(Z0, P0) == pytest.approx(compiled_solver(backend=backend).cost(Z0, P0), rel=0)


@pytest.mark.parametrize("backend", BACKENDS)
def test_overflowing_cost_is_reported_not_raised(backend):
    """A non-finite cost is a status, with the warm start handed back, not a crash."""
    s = compiled_solver(backend=backend)
    p = P0.copy()
    p[LAY["eta_f"].start] = 1e300  # (x_N - x_f)^2 overflows
    z0 = np.linspace(-0.5, 1.5, NZ)  # outside the box: clipped before solving
    r = s.solve(p, z0)
    assert r.status == "not_finite"
    assert math.isnan(r.cost) and math.isnan(r.norm_fpr)
    assert r.iterations == 0
    np.testing.assert_array_equal(r.z, np.clip(z0, 0, 1))
    assert math.isnan(s.cost(Z0, p))


# ----------------------------------------------------------------------------------------------
# The solver object
# ----------------------------------------------------------------------------------------------

def test_defaults_and_getters():
    with pytest.raises(TypeError):
        ext.Solver()  # no defaults in Rust: they are defined once, in PanocSettings
    d = PanocSettings()
    s = compiled_solver()
    assert (s.backend, s.tolerance, s.gradient_tolerance, s.max_tolerance, s.lbfgs_memory,
            s.max_iterations, s.max_duration_ms) == (
        "native", d.tolerance, d.gradient_tolerance, d.max_tolerance, d.lbfgs_memory, d.max_iterations, None)
    s = compiled_solver("casadi", tolerance=1e-7, lbfgs_memory=25, max_iterations=77, max_duration_ms=12.5)
    assert (s.backend, s.tolerance, s.lbfgs_memory, s.max_iterations) == ("casadi", 1e-7, 25, 77)
    assert s.max_duration_ms == pytest.approx(12.5, rel=1e-9)
    assert PanocSettings.realtime().max_duration_ms == PanocSettings.REALTIME_CAP_MS
    with pytest.raises(AttributeError):
        s.tolerance = 1.0  # type: ignore[misc]  # read-only, as the stub says


def test_time_evaluations_returns_two_durations(solver):
    tc, tg = solver.time_evaluations(Z0, P0, 3)
    assert all(isinstance(t, float) and math.isfinite(t) and t >= 0 for t in (tc, tg))


# ----------------------------------------------------------------------------------------------
# Solving
# ----------------------------------------------------------------------------------------------

def warm_start(p):
    """z of the plan that holds the last applied control."""
    return FORM.scale(np.tile(p[LAY["nu_prev"]], N), p)


@pytest.fixture(scope="module")
def solved():
    """One solve per backend of the realistic problem, and a second one from its solution."""
    p = realistic_params()
    z0 = warm_start(p)
    out = {}
    for backend in BACKENDS:
        s = compiled_solver(tolerance=1e-5, gradient_tolerance=None, lbfgs_memory=10, max_iterations=2000,
                            backend=backend)
        first = s.solve(p, z0)
        again = s.solve(p, np.array(first.z))
        out[backend] = (s, first, again)
    return p, z0, out


@pytest.mark.parametrize("backend", BACKENDS)
def test_solve_converges_to_a_better_plan(solved, backend, reference):
    p, z0, out = solved
    s, r, _ = out[backend]
    assert r.status == "converged"
    assert s.tolerance <= r.tolerance <= max(s.tolerance, s.max_tolerance)
    assert 0 < r.norm_fpr < r.tolerance
    assert 1 <= r.iterations < s.max_iterations
    assert r.solve_time_ms >= 0
    z = r.z
    assert isinstance(z, np.ndarray) and z.dtype == np.float64 and z.shape == (NZ,)
    assert np.all(np.isfinite(z)) and np.all(z >= 0) and np.all(z <= 1)
    assert_cost_equal(s.cost(z, p), r.cost)
    assert_cost_equal(reference[0](z, p), r.cost)
    assert r.cost <= s.cost(z0, p)
    assert r.cost < 0.1 * s.cost(z0, p)  # the warm start is far from optimal here
    assert backend in repr(s.backend) and "converged" in repr(r)
    with pytest.raises(AttributeError):
        r.cost = 0.0  # type: ignore[misc]


@pytest.mark.parametrize("backend", BACKENDS)
def test_solving_again_from_the_solution(solved, backend):
    p, _, out = solved
    s, first, again = out[backend]
    assert again.status == "converged"
    assert again.iterations <= first.iterations
    assert again.cost <= first.cost
    assert_cost_equal(s.cost(again.z, p), again.cost)


def test_backends_reach_the_same_cost(solved):
    """At a bound tight enough that the two paths (the backends' gradients differ in the last
    bits) end at the same optimum: at 1e-6 the costs agree to 1e-7, at 1e-5 to 1e-5."""
    p, z0, _ = solved
    native, casadi = (compiled_solver(tolerance=1e-6, gradient_tolerance=None, lbfgs_memory=10,
                                      max_iterations=2000, backend=b).solve(p, z0) for b in BACKENDS)
    assert native.status == casadi.status == "converged"
    assert abs(native.cost - casadi.cost) <= 1e-6 * abs(casadi.cost)


def initial_lipschitz(s, p, z):
    """OpEn's first Lipschitz estimate at z: ||grad(z + h) - grad(z)|| / ||h||, h = max(1e-6 z, 1e-12)."""
    h = np.where(1e-6 * z > 1e-12, 1e-6 * z, 1e-12)
    return np.linalg.norm(s.gradient(z + h, p) - s.gradient(z, p)) / np.linalg.norm(h)


@pytest.mark.parametrize("backend", BACKENDS)
def test_gradient_tolerance_sets_each_solves_bound(backend):
    """With a gradient tolerance eps, a solve stops on gamma ||fpr|| < eps 0.95 / L_0, clamped to
    [tolerance, max_tolerance]; without one, on the fixed tolerance. (No restarts here: each
    would set its own bound.)"""
    rng = np.random.default_rng(7)
    plain = compiled_solver(gradient_tolerance=None, backend=backend)
    problems = [(realistic_params(), warm_start(realistic_params()))]
    problems += [(random_params(rng), rng.uniform(0, 1, NZ)) for _ in range(2)]
    at_floor = []
    for p, z in problems:
        l0 = initial_lipschitz(plain, p, z)
        eps = 1e-5 * l0 / 0.95  # the unclamped bound is then 1e-5
        bounds, statuses = [], []
        for lo, hi in [(1e-7, 1e-4), (2e-5, 1e-4), (1e-7, 1e-6)]:  # unclamped, the floor, the ceiling
            s = compiled_solver(tolerance=lo, gradient_tolerance=eps, max_tolerance=hi, max_restarts=0,
                                backend=backend)
            r = s.solve(p, z)
            assert r.tolerance == pytest.approx(min(max(1e-5, lo), hi), rel=1e-9), (lo, hi)
            pg = np.linalg.norm(r.z - np.clip(r.z - s.gradient(r.z, p), 0.0, 1.0))
            assert r.projected_gradient == pytest.approx(pg, rel=1e-9, abs=1e-15)
            if r.status in ("converged", "step_bound"):
                assert r.norm_fpr < r.tolerance
                # the status tells whether the projected gradient met eps, not only the bound
                assert r.status == ("converged" if pg <= eps else "step_bound"), (lo, hi, pg, eps)
            bounds.append(r.tolerance)
            statuses.append(r.status)
        assert bounds[0] > bounds[2] and bounds[1] > bounds[0]
        at_floor.append(statuses[1])
        fixed = plain.solve(p, z)
        assert fixed.tolerance == plain.tolerance and fixed.status != "step_bound"
    # a floor above eps gamma_0 lets a solve stop with its projected gradient above eps
    assert "step_bound" in at_floor


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_solve_that_stops_above_eps_goes_on_from_its_plan(backend):
    """A solve that meets its bound with the projected gradient above eps restarts from its plan
    (a fresh bound there), up to max_restarts times: the first solve of the restarted one is the
    unrestarted solve, bit for bit, and what follows only lowers the cost and the gradient."""
    rng = np.random.default_rng(11)
    problems = [(realistic_params(), warm_start(realistic_params()))]
    problems += [(random_params(rng), rng.uniform(0, 1, NZ)) for _ in range(4)]
    once = compiled_solver(max_restarts=0, backend=backend)
    eps = once.gradient_tolerance
    restarted = 0
    for p, z in problems:
        a = once.solve(p, z)
        if a.status != "step_bound":
            continue
        restarted += 1
        by_hand = once.solve(p, np.array(a.z))  # one restart, as the solver does it
        b = compiled_solver(max_restarts=1, backend=backend).solve(p, z)
        assert b.iterations == a.iterations + by_hand.iterations
        assert (b.status, b.cost, b.projected_gradient) == (by_hand.status, by_hand.cost, by_hand.projected_gradient)
        np.testing.assert_array_equal(b.z, by_hand.z)
        c = compiled_solver(max_restarts=20, backend=backend).solve(p, z)
        assert c.cost <= a.cost and c.projected_gradient < a.projected_gradient
        assert c.status in ("converged", "step_bound", "max_iterations")
        assert (c.status == "converged") == (c.projected_gradient <= eps)
    assert restarted >= 1  # the problems include solves that stop above eps


@pytest.mark.parametrize("backend", BACKENDS)
def test_the_gradient_rule_changes_only_the_bound(backend):
    """Its two gradients are evaluated before the solve and kept for OpEn's own estimate: with
    the bound clamped to the fixed tolerance, the iterates are those of the fixed rule, bit for
    bit."""
    p = realistic_params()
    z0 = warm_start(p)
    fixed = compiled_solver(tolerance=3e-6, gradient_tolerance=None, backend=backend).solve(p, z0)
    ruled = compiled_solver(tolerance=3e-6, gradient_tolerance=1e-3, max_tolerance=3e-6, max_restarts=0,
                            backend=backend).solve(p, z0)
    assert ruled.tolerance == fixed.tolerance == 3e-6
    assert (ruled.iterations, ruled.cost) == (fixed.iterations, fixed.cost)
    np.testing.assert_array_equal(ruled.z, fixed.z)
    # only the status may differ: the fixed rule does not ask for eps on the gradient
    assert fixed.status == "converged" and ruled.projected_gradient == fixed.projected_gradient
    assert ruled.status == ("converged" if ruled.projected_gradient <= 1e-3 else "step_bound")


@pytest.mark.parametrize("backend", BACKENDS)
def test_solve_is_repeatable(backend):
    """The PANOC cache is reset between solves: the same input gives the same answer."""
    p = realistic_params()
    z0 = warm_start(p)
    s = compiled_solver(backend=backend)
    a = s.solve(p, z0)
    s.solve(random_params(np.random.default_rng(1)), np.full(NZ, 0.3))  # something else between
    b = s.solve(p, z0)
    assert (a.status, a.iterations, a.cost) == (b.status, b.iterations, b.cost)
    np.testing.assert_array_equal(a.z, b.z)


@pytest.mark.parametrize("backend", BACKENDS)
def test_max_duration_caps_a_cold_start(backend):
    p = realistic_params()
    s = compiled_solver(tolerance=1e-5, max_iterations=10_000, max_duration_ms=0.05, backend=backend)
    r = s.solve(p, np.full(NZ, 0.5))
    assert r.status in ("max_duration", "converged", "step_bound")
    assert np.all(np.isfinite(r.z)) and np.all(r.z >= 0) and np.all(r.z <= 1)
    assert math.isfinite(r.cost)
    assert_cost_equal(s.cost(r.z, p), r.cost)
    if r.status == "max_duration":
        assert r.iterations < s.max_iterations


@pytest.mark.parametrize("backend", BACKENDS)
def test_a_generous_duration_cap_changes_nothing(backend):
    p = realistic_params()
    z0 = warm_start(p)
    free = compiled_solver(backend=backend).solve(p, z0)
    capped = compiled_solver(max_duration_ms=1e7, backend=backend).solve(p, z0)
    assert capped.status == free.status and free.status in ("converged", "step_bound")
    assert capped.iterations == free.iterations
    np.testing.assert_array_equal(capped.z, free.z)


@pytest.mark.parametrize("backend", BACKENDS)
def test_max_iterations_caps(backend):
    p = realistic_params()
    s = compiled_solver(max_iterations=3, backend=backend)
    r = s.solve(p, warm_start(p))
    assert r.status == "max_iterations"
    assert r.iterations == 3
    assert_cost_equal(s.cost(r.z, p), r.cost)
    assert np.all(r.z >= 0) and np.all(r.z <= 1)


@pytest.mark.parametrize("backend", BACKENDS)
def test_concurrent_solves_match_sequential_ones(backend):
    """The GIL is released while solving; the generated C is behind a lock. Same answers."""
    problems = [(random_params(np.random.default_rng(s)), np.full(NZ, 0.5)) for s in range(4)]
    sequential = [compiled_solver(backend=backend).solve(p, z) for p, z in problems]
    with ThreadPoolExecutor(max_workers=4) as pool:
        parallel = list(pool.map(lambda pz: compiled_solver(backend=backend).solve(*pz), problems))
    for a, b in zip(sequential, parallel):
        assert (a.status, a.iterations, a.cost) == (b.status, b.iterations, b.cost)
        np.testing.assert_array_equal(a.z, b.z)


# ----------------------------------------------------------------------------------------------
# The Python wrapper
# ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize("backend", BACKENDS)
def test_panoc_solver_round_trip(backend):
    p = realistic_params()
    # no time cap: this checks the round trip, not the real-time setting
    solver = PanocSolver(SIZES, backend=backend, max_duration_ms=None)
    assert solver.name == ("panoc" if backend == "native" else "panoc-casadi")
    nu_warm = np.tile(p[LAY["nu_prev"]], (N, 1))
    out = solver.solve(p, nu_warm)
    assert out.finite and out.status in ("converged", "step_bound")
    eps = solver.settings.gradient_tolerance
    assert out.converged == (out.projected_gradient <= eps)  # the status says whether eps held
    assert solver.settings.tolerance <= out.tolerance <= solver.settings.max_tolerance
    assert out.nu.shape == (N, NU)
    assert np.all(out.nu >= NU_MIN - 1e-12) and np.all(out.nu <= NU_MAX + 1e-12)
    assert out.cost == pytest.approx(solver.cost(p, out.nu), rel=1e-9)
    assert out.cost == pytest.approx(float(FORM.cost_function(out.nu.ravel(), p)), rel=1e-9)
    assert out.cost <= solver.cost(p, nu_warm)
    assert out.iterations >= 1 and out.cpu_ms is not None
    # the plan uses the bounds: it is not stuck at the warm start
    assert np.max(np.abs(out.nu - nu_warm)) > 0.1


def test_panoc_solver_rejects_other_sizes():
    with pytest.raises(RuntimeError, match="build.sh"):
        PanocSolver(Sizes(horizon=SIZES.horizon + 1))


# ----------------------------------------------------------------------------------------------
# The typed stub
# ----------------------------------------------------------------------------------------------

def _stub():
    path = pathlib.Path(autoberth.__file__).with_name("_solver.pyi")
    assert path.with_name("py.typed").exists()
    return ast.parse(path.read_text())


def _public(names):
    return {n for n in names if not n.startswith("_")}


def test_stub_declares_everything_the_extension_exports():
    tree = _stub()
    top = set()
    classes = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef):
            top.add(node.name)
            classes[node.name] = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
        elif isinstance(node, ast.FunctionDef):
            top.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top.add(node.target.id)
    assert _public(top) == _public(dir(ext))
    assert set(ext.__all__) <= top
    for cls in (ext.Solver, ext.SolveResult):
        assert _public(classes[cls.__name__]) == _public(dir(cls)), cls.__name__
