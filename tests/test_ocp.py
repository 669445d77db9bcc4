"""The one OCP (autoberth.ocp): parameter layout, RK4 model, and each cost term on its own.

Every cost term is evaluated through the CasADi Functions (``state_cost``, ``control_cost``,
``terminal_cost``) with a parameter vector in which only that term's weight is nonzero, and
checked against its closed form from docs/formulation.md.
"""
import math
from pathlib import Path

import casadi as cs
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from autoberth import ocp
from autoberth.ocp import BOUNDARY_ROW, MOVING_SLOT, NU, NX, STATIC_SLOT, WEIGHT_NAMES, Formulation, ParamLayout, Sizes

# CasADi's first calls are slow; a deadline would only make these tests flaky.
ocp_settings = settings(deadline=None, max_examples=60)

SIZES = Sizes()  # the default sizes; the pieces are SX Functions, cheap to build
FORM = Formulation(SIZES)
LAY = FORM.layout
ROOT = Path(__file__).resolve().parents[1]
DT = SIZES.dt

finite = st.floats(-1e3, 1e3, allow_nan=False)


# ----------------------------------------------------------------------------------------------
# Parameter vectors with one term switched on
# ----------------------------------------------------------------------------------------------

def blank_params(**weights):
    """p with every weight zero except those given; slots off (moving ones with a = b = 1)."""
    w = dict.fromkeys(WEIGHT_NAMES, 0.0)
    w.update(weights)
    path = np.c_[np.linspace(0.0, 90.0, SIZES.n_path), np.zeros(SIZES.n_path)]
    return LAY.pack(eta0=(0, 0, 0), nu_prev=(0, 0, 0), eta_f=(0, 0, 0), nu_ref=(0, 0, 0),
                    nu_min=(-1, -0.5, -0.25), nu_max=(2.5, 0.5, 0.25),
                    weights=ocp.weights_vector(**w), ref_offset=0.0,
                    boundary=LAY.empty("boundary"), static=LAY.empty("static"),
                    moving=LAY.empty("moving"), path=path)


def set_block(p, name, value):
    p = p.copy()
    p[LAY[name]] = np.asarray(value, dtype=float).ravel()
    return p


def set_row(p, name, row, width, value):
    p = p.copy()
    start = LAY[name].start + row * width
    p[start:start + width] = value
    return p


def _caps(rows, scale):
    """The capped-hinge fields of a slot of half-space rows (ocp.hinge_normalisation at the
    centre of the live rows' vertices); ``scale`` multiplies the normalisation."""
    rows = np.asarray(rows, dtype=float).reshape(-1, 3)
    live = np.linalg.norm(rows[:, :2], axis=1) > 0
    # the centre: the mean of the rows' intersections that satisfy every row (the vertices)
    pts = []
    for i in range(len(rows)):
        for j in range(i + 1, len(rows)):
            if live[i] and live[j] and abs(np.linalg.det(rows[[i, j], :2])) > 1e-12:
                q = np.linalg.solve(rows[[i, j], :2], rows[[i, j], 2])
                if np.all(rows[:, :2] @ q <= rows[:, 2] + 1e-9):
                    pts.append(q)
    c = np.mean(pts, axis=0)
    norm, depth, inv = ocp.hinge_normalisation(rows[:, 2] - rows[:, :2] @ c)
    return {"scale": scale * norm, "depth": depth, "inv_depth": inv}


NEUTRAL = [0.0, 0.0, ocp.NEUTRAL_OFFSET]


def capped_product(slot, q):
    """numpy reference of a static slot's circle term at q: scale * prod_m g(h_m)^2."""
    rows = slot[ocp.STATIC["halfspaces"]].reshape(ocp.HALFSPACES_PER_OBSTACLE, ocp.HALFSPACE.width)
    h = rows[:, 2] + slot[ocp.STATIC.offset("circle_pad")] - rows[:, :2] @ np.asarray(q, float)
    if np.any(h <= 0):
        return 0.0
    d = slot[ocp.STATIC.offset("depth")]
    hc = np.minimum(h, d)
    g = hc - 0.5 * slot[ocp.STATIC.offset("inv_depth")] * hc * hc
    return float(slot[ocp.STATIC.offset("scale")] * np.prod(g ** 2))


def box_slot(x0, x1, y0, y1, scale=1.0, on=1.0):
    """A static slot for the axis-aligned box [x0, x1] x [y0, y1] (outward normals)."""
    rows = [1, 0, x1, -1, 0, -x0, 0, 1, y1, 0, -1, -y0] + NEUTRAL * (ocp.HALFSPACES_PER_OBSTACLE - 4)
    return ocp.STATIC.encode(halfspaces=rows, on=on, **_caps(rows, scale))


def triangle_slot(vertices, scale=1.0, on=1.0):
    """A static slot for a counter-clockwise triangle: three edges, the first one repeated."""
    v = np.asarray(vertices, dtype=float)
    rows = []
    for i in range(3):
        a, b = v[i], v[(i + 1) % 3]
        normal = np.array([b[1] - a[1], a[0] - b[0]])  # outward for counter-clockwise order
        normal /= np.linalg.norm(normal)
        rows.append((normal[0], normal[1], normal @ a))
    rows.append(rows[0])
    rows += [tuple(NEUTRAL)] * (ocp.HALFSPACES_PER_OBSTACLE - 4)
    return ocp.STATIC.encode(halfspaces=rows, on=on, **_caps(rows, scale))


def state(eta, k, p):
    return float(FORM.state_cost(np.asarray(eta, float), k, p))


def control(nu, nu_prev, p):
    return float(FORM.control_cost(np.asarray(nu, float), np.asarray(nu_prev, float), p))


def terminal(eta, p):
    return float(FORM.terminal_cost(np.asarray(eta, float), p))


# ----------------------------------------------------------------------------------------------
# ParamLayout
# ----------------------------------------------------------------------------------------------

small_sizes = st.builds(Sizes, horizon=st.integers(1, 6), dt=st.floats(0.05, 1.0),
                        n_static=st.integers(1, 4), n_moving=st.integers(1, 3),
                        n_path=st.integers(2, 6), n_boundary=st.integers(1, 5))


def block_shapes(sizes):
    return dict(eta0=(NX,), nu_prev=(NU,), eta_f=(NX,), nu_ref=(NU,), nu_min=(NU,), nu_max=(NU,),
                weights=(len(WEIGHT_NAMES),), hull_half=(2,), boundary=(sizes.n_boundary, BOUNDARY_ROW),
                static=(sizes.n_static, STATIC_SLOT), moving=(sizes.n_moving, MOVING_SLOT),
                path=(sizes.n_path, 2))


def valid_blocks(sizes, rng):
    blocks = {name: rng.uniform(-100, 100, shape) for name, shape in block_shapes(sizes).items()}
    blocks["ref_offset"] = float(rng.uniform(0, 10))
    return blocks


@ocp_settings
@given(sizes=small_sizes, data=st.data())
def test_pack_unpack_round_trip(sizes, data):
    lay = ParamLayout(sizes)
    blocks = {name: np.array(data.draw(st.lists(finite, min_size=int(np.prod(shape)),
                                                max_size=int(np.prod(shape)))), float).reshape(shape)
              for name, shape in block_shapes(sizes).items()}
    blocks["ref_offset"] = data.draw(finite)
    p = lay.pack(**blocks)
    assert p.shape == (lay.size,)
    out = lay.unpack(p)
    assert set(out) == set(blocks)
    for name, value in blocks.items():
        if name == "ref_offset":
            assert isinstance(out[name], float) and out[name] == value
        else:
            assert out[name].shape == value.shape
            np.testing.assert_array_equal(out[name], value)
    # a round trip through unpack and pack gives the same vector
    np.testing.assert_array_equal(lay.pack(**out), p)


@ocp_settings
@given(sizes=small_sizes)
def test_slices_are_disjoint_and_cover_the_vector(sizes):
    lay = ParamLayout(sizes)
    spans = sorted((s.start, s.stop, name) for name, s in lay.slices.items())
    assert spans[0][0] == 0
    assert spans[-1][1] == lay.size
    for (_, stop, _), (start, _, _) in zip(spans, spans[1:]):
        assert stop == start  # neither overlap nor gap
    expected = {name: int(np.prod(shape)) for name, shape in block_shapes(sizes).items()}
    expected["ref_offset"] = 1
    assert {name: s.stop - s.start for name, s in lay.slices.items()} == expected
    assert all(s.step is None for s in lay.slices.values())
    covered = np.zeros(lay.size, int)
    for s in lay.slices.values():
        covered[s] += 1
    assert np.all(covered == 1)


def test_slices_match_the_default_sizes():
    assert LAY.size == 760  # 16 static slots of 7 half-spaces and 4 hinge caps (issue 23), was 552
    assert LAY["weights"] == slice(18, 18 + len(WEIGHT_NAMES))
    assert LAY["path"].stop == LAY.size


@pytest.mark.parametrize("name", [*block_shapes(SIZES), "ref_offset"])
@pytest.mark.parametrize("delta", [-1, 1])
def test_pack_rejects_a_wrong_block_length_naming_it(name, delta):
    blocks = valid_blocks(SIZES, np.random.default_rng(0))
    if name == "ref_offset":
        blocks[name] = [1.0] * (1 + delta) if delta > 0 else []
    else:
        flat = np.ravel(blocks[name])
        blocks[name] = np.r_[flat, 1.0] if delta > 0 else flat[:-1]
    with pytest.raises(ValueError, match=f"'{name}'"):
        LAY.pack(**blocks)


@pytest.mark.parametrize("shape", [(LAY.size - 1,), (LAY.size + 1,), (2, LAY.size)])
def test_unpack_rejects_a_wrong_shape(shape):
    with pytest.raises(ValueError, match=str(LAY.size)):
        LAY.unpack(np.zeros(shape))


def test_weights_vector_order_and_validation():
    w = ocp.weights_vector(**{n: float(i) for i, n in enumerate(WEIGHT_NAMES)})
    np.testing.assert_array_equal(w, np.arange(len(WEIGHT_NAMES)))
    with pytest.raises(ValueError, match="obstacle"):
        ocp.weights_vector(**{n: 1.0 for n in WEIGHT_NAMES if n != "obstacle"})
    with pytest.raises(ValueError, match="bogus"):
        ocp.weights_vector(**dict.fromkeys(WEIGHT_NAMES, 1.0), bogus=1.0)


@pytest.mark.parametrize("field,value", [("horizon", 0), ("n_static", -1), ("n_path", 1),
                                         ("dt", 0.0), ("dt", float("nan")), ("horizon", 2.0)])
def test_sizes_reject_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        Sizes(**{field: value})


# ----------------------------------------------------------------------------------------------
# RK4 against analytic motion
# ----------------------------------------------------------------------------------------------

def step(eta, nu):
    return np.asarray(FORM.step(np.asarray(eta, float), np.asarray(nu, float))).ravel()


poses = st.tuples(st.floats(-100, 100), st.floats(-100, 100), st.floats(-2 * math.pi, 2 * math.pi))
surges = st.floats(-1.0, 2.5).filter(lambda u: abs(u) > 1e-3)
turn_rates = st.tuples(st.floats(0.01, 0.25), st.sampled_from([-1.0, 1.0])).map(lambda t: t[0] * t[1])


@ocp_settings
@given(eta=poses, u=st.floats(-1.0, 2.5), v=st.floats(-0.5, 0.5))
def test_rk4_straight_line_is_exact(eta, u, v):
    x, y, psi = eta
    got = step(eta, (u, v, 0.0))
    expected = [x + DT * (math.cos(psi) * u - math.sin(psi) * v),
                y + DT * (math.sin(psi) * u + math.cos(psi) * v), psi]
    np.testing.assert_allclose(got, expected, rtol=0, atol=1e-12)


def arc(eta0, u, r, t):
    x0, y0, psi0 = eta0
    return np.array([x0 + u / r * (math.sin(psi0 + r * t) - math.sin(psi0)),
                     y0 - u / r * (math.cos(psi0 + r * t) - math.cos(psi0)), psi0 + r * t])


@ocp_settings
@given(eta=poses, u=surges, r=turn_rates)
def test_rk4_constant_turn_one_step(eta, u, r):
    got = step(eta, (u, 0.0, r))
    exact = arc(eta, u, r, DT)
    assert got[2] == pytest.approx(exact[2], abs=1e-12)  # heading integrates exactly
    # Simpson's rule on u cos(psi0 + r t): error <= (r dt)^4 / 2880 of the step length u dt
    err = np.linalg.norm(got[:2] - exact[:2])
    assert err <= 1e-8 * abs(u) * DT
    # and the step really turned: not the straight-line answer
    straight = step(eta, (u, 0.0, 0.0))
    assert np.linalg.norm(straight[:2] - exact[:2]) > 100 * err


@ocp_settings
@given(eta=poses, u=surges, r=turn_rates)
def test_rk4_constant_turn_over_the_horizon(eta, u, r):
    n = SIZES.horizon
    nu = np.tile([u, 0.0, r], n)
    p = set_block(blank_params(), "eta0", eta)
    traj = FORM.rollout(nu, p)
    assert traj.shape == (n + 1, NX)
    np.testing.assert_array_equal(traj[0], eta)
    for k in (1, n // 2, n):
        exact = arc(eta, u, r, k * DT)
        assert traj[k, 2] == pytest.approx(exact[2], abs=1e-11)
        assert np.linalg.norm(traj[k, :2] - exact[:2]) <= 1e-8 * abs(u) * k * DT


@ocp_settings
@given(eta=poses, r=st.floats(-0.25, 0.25))
def test_rk4_pure_rotation(eta, r):
    got = step(eta, (0.0, 0.0, r))
    np.testing.assert_allclose(got, [eta[0], eta[1], eta[2] + r * DT], rtol=0, atol=1e-12)


def test_rk4_matches_kinematics_for_a_general_input():
    """With sway, the step is still the classic RK4 of eta_dot = R(psi) nu (checked by hand)."""
    eta, nu = np.array([1.0, -2.0, 0.7]), np.array([1.3, 0.4, -0.2])

    def f(e):
        c, s = math.cos(e[2]), math.sin(e[2])
        return np.array([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]])

    k1 = f(eta)
    k2 = f(eta + DT / 2 * k1)
    k3 = f(eta + DT / 2 * k2)
    k4 = f(eta + DT * k3)
    np.testing.assert_allclose(step(eta, nu), eta + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4), atol=1e-14)


# ----------------------------------------------------------------------------------------------
# Static polygons
# ----------------------------------------------------------------------------------------------

W = 3.0  # the one nonzero weight in each term test


def with_static(slot, row=0, **extra):
    p = blank_params(obstacle=W, **extra)
    return set_row(p, "static", row, STATIC_SLOT, slot)


def with_offset(p, off):
    return set_block(p, "ref_offset", [off])


def test_static_zero_when_all_points_outside():
    p = with_offset(with_static(box_slot(0, 10, 0, 10)), 2.0)
    for eta in [(20, 5, 0), (-5, 5, 0), (5, 15, math.pi / 2), (13, 13, math.pi / 4),
                (5, -2.5, 0)]:  # the hull is parallel to and outside the bottom edge
        assert state(eta, 1, p) == 0.0


@pytest.mark.parametrize("which,eta", [("bow", (-1.0, 5.0, 0.0)), ("centre", (5.0, 0.5, math.pi / 2 + 0.3)),
                                       ("stern", (11.0, 5.0, 0.0))])
def test_static_any_reference_point_inside_counts(which, eta):
    height = 1.0 if which == "centre" else 10.0  # a thin pier for the centre point alone
    p = with_offset(with_static(box_slot(0, 10, 0, height)), 2.0)
    off = 2.0
    c, s = math.cos(eta[2]), math.sin(eta[2])
    pts = {"bow": (eta[0] + off * c, eta[1] + off * s), "centre": eta[:2],
           "stern": (eta[0] - off * c, eta[1] - off * s)}
    inside = {k: 0 < q[0] < 10 and 0 < q[1] < height for k, q in pts.items()}
    assert inside[which] and sum(inside.values()) == 1
    q = pts[which]
    expected = W * capped_product(box_slot(0, 10, 0, height), q)
    assert expected > 0
    assert state(eta, 1, p) == pytest.approx(expected, rel=1e-12)


def test_static_positive_and_increasing_with_depth():
    scale = 1e-4
    p = with_static(box_slot(0, 10, 0, 20, scale=scale))  # ref_offset 0: three coincident points
    depths = np.linspace(0.0, 5.0, 26)  # from the left face in to the centre line x = 5
    costs = np.array([state((d, 10.0, 0.3), 1, p) for d in depths])
    assert costs[0] == 0.0  # on the face
    assert np.all(np.diff(costs) > 0)
    slot = box_slot(0, 10, 0, 20, scale=scale)
    expected = [3 * W * capped_product(slot, (d, 10.0)) for d in depths]
    np.testing.assert_allclose(costs, expected, rtol=1e-12)
    # the cap is the least depth at the centre (5 m): from the face in, g(d) = d - d^2 / 10
    np.testing.assert_allclose(costs, 3 * W * scale * (depths - depths ** 2 / 10) ** 2, rtol=1e-12)
    assert state((-0.5, 10.0, 0.3), 1, p) == 0.0


def test_static_triangle_with_repeated_edge():
    verts = [(0.0, 0.0), (8.0, 0.0), (0.0, 6.0)]
    slot = triangle_slot(verts)
    p = with_static(slot)
    inside = (2.0, 1.0)
    rows = slot[ocp.STATIC["halfspaces"]].reshape(ocp.HALFSPACES_PER_OBSTACLE, ocp.HALFSPACE.width)
    h = rows[:, ocp.HALFSPACE.offset("offset")] - rows[:, ocp.HALFSPACE["normal"]] @ np.array(inside)
    assert np.all(h > 0)
    assert state((*inside, 0.0), 1, p) == pytest.approx(3 * W * capped_product(slot, inside), rel=1e-12)
    for outside in [(5.0, 5.0), (-1.0, 1.0), (2.0, -0.5)]:
        assert state((*outside, 0.0), 1, p) == 0.0
    depth = [state((x, 1.0, 0.0), 1, p) for x in (0.5, 1.0, 1.5, 2.0)]
    assert np.all(np.diff(depth[:3]) > 0)  # deeper from the edge x = 0 ...
    assert depth[3] == depth[2]  # ... until the cap (the least depth at the centre, 1.6 m) binds


@pytest.mark.parametrize("box", [(0, 10, 0, 10), (0, 40, 0, 6), (0, 3, 0, 2)])
def test_static_penalty_near_an_edge_is_its_depth_squared_whatever_the_rows(box):
    """Issue 23: the product of capped hinges is g(d)^2 ~ d^2 near an edge, away from the
    corners, whatever the polygon's size, and a bevel row or a neutral row never weakens it
    (a plain product of squared hinges carried the far edges' distances and every added row)."""
    x0, x1, y0, y1 = box
    d = 0.2
    q = ((x0 + x1) / 2, y0 + d)  # near the middle of the bottom edge
    depth = min(x1 - x0, y1 - y0) / 2
    expected = 3 * W * (d - d * d / (2 * depth)) ** 2
    assert state((*q, 0.0), 1, with_static(box_slot(*box))) == pytest.approx(expected, rel=1e-12)
    # the same box with its top-right corner bevelled: the same penalty at q
    bevel = np.array([1.0, 1.0]) / math.sqrt(2)
    rows = ([1, 0, x1, -1, 0, -x0, 0, 1, y1, 0, -1, -y0, *bevel, bevel @ (x1, y1) - 0.1 * depth]
            + NEUTRAL * (ocp.HALFSPACES_PER_OBSTACLE - 5))
    caps = _caps(rows, 1.0)
    bevelled = ocp.STATIC.encode(halfspaces=rows, on=1.0, **caps)
    assert caps["depth"] > 2 * d  # (the bevel moves the centre, so the cap differs a little)
    expected = 3 * W * (d - d * d / (2 * caps["depth"])) ** 2
    assert state((*q, 0.0), 1, with_static(bevelled)) == pytest.approx(expected, rel=1e-12)


def test_static_switched_off_slot_contributes_zero():
    p = with_static(box_slot(0, 10, 0, 10, on=0.0))
    assert state((5, 5, 0), 1, p) == 0.0
    # a live slot next to a dead one: only the live one counts
    p = set_row(p, "static", 3, STATIC_SLOT, box_slot(20, 30, 0, 10))
    assert state((5, 5, 0), 1, p) == 0.0
    assert state((25, 5, 0), 1, p) == pytest.approx(3 * W * capped_product(box_slot(20, 30, 0, 10), (25, 5)),
                                                    rel=1e-12)
    assert state((25, 5, 0), 1, p) == pytest.approx(3 * W * 2.5 ** 2, rel=1e-12)  # (D / 2)^2, D = 5


def test_static_slots_add_and_the_on_flag_scales():
    a = with_static(box_slot(0, 10, 0, 10))
    both = set_row(a, "static", 1, STATIC_SLOT, box_slot(4, 6, 4, 6, on=2.0))
    single = state((5, 5, 0), 1, a)
    inner = 3 * W * 2.0 * 0.5 ** 2  # at its centre: (D / 2)^2 with the cap D = 1 m
    assert state((5, 5, 0), 1, both) == pytest.approx(single + inner, rel=1e-12)


def test_static_term_does_not_depend_on_time():
    p = with_static(box_slot(0, 10, 0, 10))
    assert state((3, 4, 0), 1, p) == state((3, 4, 0), 40, p) > 0


# ----------------------------------------------------------------------------------------------
# Boundary
# ----------------------------------------------------------------------------------------------

def square_boundary(p, lo=0.0, hi=100.0):
    rows = [(1, 0, hi, 1, 0, 0), (-1, 0, -lo, 1, 0, 0), (0, 1, hi, 1, 0, 0), (0, -1, -lo, 1, 0, 0)]
    for i, row in enumerate(rows):
        p = set_row(p, "boundary", i, BOUNDARY_ROW, row)
    return p


def test_boundary_zero_inside():
    p = with_offset(square_boundary(blank_params(boundary=W)), 4.0)
    for eta in [(50, 50, 0), (5, 5, math.pi / 4), (95, 50, 0), (50, 4.5, math.pi / 2 + 0.2)]:
        assert state(eta, 1, p) == 0.0


def test_boundary_grows_outside():
    p = square_boundary(blank_params(boundary=W))  # ref offset 0: three coincident points
    depths = np.linspace(0.0, 5.0, 11)
    costs = np.array([state((100 + d, 50, 0.4), 1, p) for d in depths])
    np.testing.assert_allclose(costs, 3 * W * depths**2, rtol=1e-12, atol=0)
    assert np.all(np.diff(costs) > 0)
    # outside two edges at once (a corner): both rows count
    assert state((-2, -3, 0), 1, p) == pytest.approx(3 * W * (4 + 9), rel=1e-12)


def test_boundary_counts_each_reference_point():
    p = with_offset(square_boundary(blank_params(boundary=W)), 4.0)
    # heading +x at x = 98: only the bow (x = 102) is out, by 2
    assert state((98, 50, 0), 1, p) == pytest.approx(W * 4.0, rel=1e-12)


def test_boundary_rows_switched_off_or_unused_contribute_zero():
    p = square_boundary(blank_params(boundary=W))
    off = set_row(p, "boundary", 4, BOUNDARY_ROW, (1, 0, 10, 0, 0, 0))  # would cut x > 10, but is off
    assert state((50, 50, 0), 1, off) == 0.0
    assert state((50, 50, 0), 1, set_row(p, "boundary", 4, BOUNDARY_ROW, (1, 0, 10, 1, 0, 0))) > 0


# ----------------------------------------------------------------------------------------------
# Moving ellipses
# ----------------------------------------------------------------------------------------------

def with_ellipse(cx, cy, vx, vy, a, b, theta, on=1.0, row=0):
    p = blank_params(moving=W)
    return set_row(p, "moving", row, MOVING_SLOT, ocp.MOVING.encode(
        center=(cx, cy), velocity=(vx, vy), semi_axes=(a, b), rotation=theta, on=on))


def test_ellipse_zero_outside_positive_inside():
    p = with_ellipse(10, 5, 0, 0, 6, 3, 0)
    assert state((10, 5, 0), 1, p) == pytest.approx(3 * W, rel=1e-12)  # centre: phi = 1
    assert state((10 + 3, 5, 0), 1, p) == pytest.approx(3 * W * 0.75**2, rel=1e-12)
    for eta in [(17, 5, 0), (10, 8.5, 0), (15, 8, 0), (-10, -10, 0)]:
        assert state(eta, 1, p) == 0.0
    inside = [state((10 + d, 5, 0), 1, p) for d in np.linspace(0, 6, 13)]
    assert np.all(np.diff(inside) < 0) and inside[-1] == 0.0


def test_ellipse_rotation():
    th = 0.6
    p = with_ellipse(0, 0, 0, 0, 8, 2, th)
    major = 7.0 * np.array([math.cos(th), math.sin(th)])
    minor = 7.0 * np.array([-math.sin(th), math.cos(th)])
    assert state((*major, 0), 1, p) == pytest.approx(3 * W * (1 - (7 / 8) ** 2) ** 2, rel=1e-12)
    assert state((*minor, 0), 1, p) == 0.0


def test_ellipse_follows_the_predicted_centre():
    c, v = np.array([10.0, -4.0]), np.array([1.5, 0.8])
    p = with_ellipse(*c, *v, 3, 2, 0.2)
    for k in (1, 7, 20, 40):
        here = c + v * k * DT
        assert state((*here, 1.0), k, p) == pytest.approx(3 * W, rel=1e-12)
        # where the obstacle was at the start is free by then
        if np.linalg.norm(v * k * DT) > 3:
            assert state((*c, 1.0), k, p) == 0.0
    # the term at step k is evaluated at t = k dt, not at step k - 1 or k + 1
    k = 8
    pose = (*(c + v * k * DT), 0.0)
    assert state(pose, k, p) > state(pose, k - 1, p) > 0
    assert state(pose, k, p) > state(pose, k + 1, p) > 0


def test_ellipse_switched_off_contributes_zero():
    p = with_ellipse(0, 0, 0, 0, 5, 5, 0, on=0.0)
    assert state((0, 0, 0), 1, p) == 0.0
    p = set_row(p, "moving", 2, MOVING_SLOT, (20, 0, 0, 0, 5, 5, 0, 1))
    assert state((0, 0, 0), 1, p) == 0.0
    assert state((20, 0, 0), 1, p) == pytest.approx(3 * W, rel=1e-12)


def test_ellipse_counts_each_reference_point():
    p = with_offset(with_ellipse(0, 0, 0, 0, 2, 2, 0), 4.0)
    # centre at (4, 0) heading pi: the bow is at the ellipse centre, the others outside
    assert state((4, 0, math.pi), 1, p) == pytest.approx(W, rel=1e-12)


# ----------------------------------------------------------------------------------------------
# Cross-track error
# ----------------------------------------------------------------------------------------------

def with_path(path, **weights):
    return set_block(blank_params(cte=W, **weights), "path", path)


def polyline_distance_sq(q, path):
    best = math.inf
    for s0, s1 in zip(path[:-1], path[1:]):
        seg = s1 - s0
        den = seg @ seg
        t = 0.0 if den == 0 else float(np.clip((q - s0) @ seg / den, 0, 1))
        d = s0 + t * seg - q
        best = min(best, float(d @ d))
    return best


ZIGZAG = np.array([[0, 0], [10, 0], [15, 5], [25, 5], [25, 15], [30, 20], [40, 20], [45, 10],
                   [50, 10], [60, 12]], float)


@ocp_settings
@given(j=st.integers(0, len(ZIGZAG) - 2), t=st.floats(0, 1), psi=st.floats(-4, 4))
def test_cte_zero_on_the_path(j, t, psi):
    p = with_offset(with_path(ZIGZAG), 3.0)  # only the centre point counts
    q = ZIGZAG[j] + t * (ZIGZAG[j + 1] - ZIGZAG[j])
    assert state((*q, psi), 1, p) <= 1e-12


@ocp_settings
@given(x=st.floats(0.5, 89.5), d=st.floats(-20, 20))
def test_cte_grows_with_distance_squared(x, d):
    straight = np.c_[np.linspace(0.0, 90.0, SIZES.n_path), np.zeros(SIZES.n_path)]
    p = with_path(straight)
    assert state((x, d, 0.0), 1, p) == pytest.approx(W * d * d, rel=1e-9, abs=1e-12)


@ocp_settings
@given(q=st.tuples(st.floats(-20, 80), st.floats(-20, 40)))
def test_cte_is_the_distance_to_the_polyline(q):
    q = np.array(q)
    assert state((*q, 0.0), 1, with_path(ZIGZAG)) == pytest.approx(
        W * polyline_distance_sq(q, ZIGZAG), rel=1e-6, abs=1e-9)


@pytest.mark.parametrize("path", [
    np.r_[ZIGZAG[:3], ZIGZAG[2:3], ZIGZAG[2:3], ZIGZAG[3:8]],  # repeated interior points
    np.r_[ZIGZAG[:7], np.repeat(ZIGZAG[6:7], 3, axis=0)],  # a window padded with its last point
    np.repeat([[5.0, -3.0]], SIZES.n_path, axis=0),  # every point the same
], ids=["interior", "padded-end", "all-equal"])
def test_cte_zero_length_segments_stay_finite(path):
    assert path.shape == (SIZES.n_path, 2)
    p = with_path(path)
    eta = cs.SX.sym("eta", NX)
    grad = cs.Function("g", [eta], [cs.gradient(FORM.state_cost(eta, 1, p), eta)])
    for q in [np.array([12.0, 7.0]), path[2], path[-1], np.array([-4.0, 30.0])]:
        value = state((*q, 0.0), 1, p)
        assert math.isfinite(value)
        assert value == pytest.approx(W * polyline_distance_sq(q, path), rel=1e-6, abs=1e-9)
        assert np.all(np.isfinite(np.asarray(grad(np.r_[q, 0.0]))))


# ----------------------------------------------------------------------------------------------
# Control and terminal terms
# ----------------------------------------------------------------------------------------------

NU_REF = np.array([1.5, 0.1, -0.05])


def control_params(**weights):
    return set_block(blank_params(**weights), "nu_ref", NU_REF)


vectors3 = st.tuples(st.floats(-2, 2), st.floats(-1, 1), st.floats(-0.5, 0.5)).map(np.array)


@pytest.mark.parametrize("name,axis", [("nu_u", 0), ("nu_v", 1), ("nu_r", 2)])
def test_control_reference_term(name, axis):
    p = control_params(**{name: W})
    assert control(NU_REF, NU_REF + 0.3, p) == 0.0  # the previous control does not matter
    for s in (0.1, -0.4, 1.0):
        e = np.zeros(3)
        e[axis] = s
        assert control(NU_REF + e, [0, 0, 0], p) == pytest.approx(W * s * s, rel=1e-12)
        off_axis = np.ones(3) * 0.7
        off_axis[axis] = 0.0
        assert control(NU_REF + off_axis, [0, 0, 0], p) == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize("name,axis", [("acc_u", 0), ("acc_v", 1), ("acc_r", 2)])
def test_acceleration_term(name, axis):
    p = control_params(**{name: W})
    prev = np.array([0.4, -0.2, 0.1])
    assert control(prev, prev, p) == 0.0  # far from the reference, but no acceleration
    for s in (0.1, -0.4, 1.0):
        d = np.zeros(3)
        d[axis] = s
        assert control(prev + d, prev, p) == pytest.approx(W * s * s, rel=1e-12)


def test_sway_acceleration_term():
    p = control_params(sway_acc=W)
    prev = np.array([0.4, -0.2, 0.1])
    assert control(prev, prev, p) == 0.0
    assert control(prev + [1.0, 0, 0.2], prev, p) == 0.0  # only sway counts
    for dv in (0.05, -0.2, 0.5):
        assert control(prev + [0, dv, 0], prev, p) == pytest.approx(W * (dv / DT) ** 2, rel=1e-12)


@ocp_settings
@given(nu=vectors3, prev=vectors3, s=st.floats(-3, 3))
def test_control_cost_is_quadratic(nu, prev, s):
    """With every control weight on, J(ref + s e, prev + s e') = s^2 J(ref + e, prev + e')."""
    p = control_params(nu_u=1, nu_v=5, nu_r=5, acc_u=5, acc_v=5, acc_r=20, sway_acc=0.1)
    p = set_block(p, "nu_ref", [0, 0, 0])
    base = control(nu, prev, p)
    assert control(s * nu, s * prev, p) == pytest.approx(s * s * base, rel=1e-10, abs=1e-12)


def test_terminal_position_term():
    p = set_block(blank_params(terminal_pos=W), "eta_f", (20, 3, 0.2))
    assert terminal((20, 3, 0.2), p) == 0.0
    assert terminal((20, 3, 2.0), p) == 0.0  # heading has its own weight
    assert terminal((23, 7, 0.2), p) == pytest.approx(W * 25, rel=1e-12)
    assert terminal((26, 11, 0.2), p) == pytest.approx(W * 100, rel=1e-12)


@ocp_settings
@given(psi=st.floats(-10, 10), psi_f=st.floats(-4, 4), turns=st.integers(-3, 3))
def test_terminal_heading_is_wrap_safe(psi, psi_f, turns):
    p = set_block(blank_params(terminal_psi=W), "eta_f", (20, 3, psi_f))
    base = terminal((20, 3, psi), p)
    assert terminal((20, 3, psi + 2 * math.pi * turns), p) == pytest.approx(base, rel=1e-9, abs=1e-9)
    assert terminal((0, 0, psi), p) == pytest.approx(base, rel=1e-12, abs=1e-15)  # position ignored
    assert 0 <= base <= 4 * W + 1e-12


def test_terminal_heading_values():
    p = set_block(blank_params(terminal_psi=W), "eta_f", (0, 0, 0.2))
    assert terminal((0, 0, 0.2), p) == 0.0
    assert terminal((0, 0, 0.2 + 2 * math.pi), p) == pytest.approx(0.0, abs=1e-12)
    assert terminal((0, 0, 0.2 + math.pi), p) == pytest.approx(4 * W, rel=1e-12)  # the worst
    small = 1e-3
    assert terminal((0, 0, 0.2 + small), p) == pytest.approx(W * small**2, rel=1e-6)  # ~ dpsi^2
    assert terminal((0, 0, 0.2 + small), p) == pytest.approx(terminal((0, 0, 0.2 - small), p), rel=1e-9)


# ----------------------------------------------------------------------------------------------
# Scaling of the decision vector
# ----------------------------------------------------------------------------------------------

bounds_st = st.tuples(
    st.lists(st.floats(-5, 0), min_size=3, max_size=3),
    st.lists(st.floats(0.01, 5), min_size=3, max_size=3),
).map(lambda b: (np.array(b[0]), np.array(b[0]) + np.array(b[1])))


def bounded_params(lo, hi):
    return set_block(set_block(blank_params(), "nu_min", lo), "nu_max", hi)


@ocp_settings
@given(bounds=bounds_st, seed=st.integers(0, 2**32 - 1))
def test_scale_unscale_are_inverse(bounds, seed):
    lo, hi = bounds
    p = bounded_params(lo, hi)
    rng = np.random.default_rng(seed)
    z = rng.uniform(0, 1, SIZES.n_decision)
    u = np.asarray(FORM.unscale(z, p)).ravel()
    assert u.shape == (SIZES.n_decision,)
    np.testing.assert_allclose(u.reshape(-1, NU), lo + (hi - lo) * z.reshape(-1, NU), rtol=1e-14, atol=1e-14)
    assert np.all(u.reshape(-1, NU) >= lo - 1e-12) and np.all(u.reshape(-1, NU) <= hi + 1e-12)
    np.testing.assert_allclose(FORM.scale(u, p), z, atol=1e-12)
    u2 = rng.uniform(lo, hi, (SIZES.horizon, NU))
    np.testing.assert_allclose(np.asarray(FORM.unscale(FORM.scale(u2, p), p)).ravel(), u2.ravel(),
                               atol=1e-12)


def test_scale_maps_bounds_to_the_unit_box_and_clips():
    lo, hi = np.array([-1, -0.5, -0.25]), np.array([2.5, 0.5, 0.25])
    p = bounded_params(lo, hi)
    n = SIZES.horizon
    np.testing.assert_array_equal(FORM.scale(np.tile(lo, n), p), np.zeros(3 * n))
    np.testing.assert_array_equal(FORM.scale(np.tile(hi, n), p), np.ones(3 * n))
    np.testing.assert_allclose(FORM.scale(np.tile((lo + hi) / 2, n), p), np.full(3 * n, 0.5))
    np.testing.assert_array_equal(FORM.scale(np.tile(hi + 1, n), p), np.ones(3 * n))
    np.testing.assert_array_equal(FORM.scale(np.tile(lo - 1, n), p), np.zeros(3 * n))


def test_unscale_symbolic():
    """unscale works on CasADi symbols too (that is how the generated solver is built)."""
    z = cs.MX.sym("z", SIZES.n_decision)
    p = cs.MX.sym("p", LAY.size)
    f = cs.Function("u", [z, p], [FORM.unscale(z, p)])
    pv = bounded_params(np.array([-1, -0.5, -0.25]), np.array([2.5, 0.5, 0.25]))
    zv = np.linspace(0, 1, SIZES.n_decision)
    np.testing.assert_allclose(np.asarray(f(zv, pv)).ravel(), np.asarray(FORM.unscale(zv, pv)).ravel())


def test_single_shooting_cost_is_the_sum_of_the_pieces():
    rng = np.random.default_rng(3)
    p = with_ellipse(5, 1, 0.5, 0, 4, 2, 0.1)
    p = set_row(p, "static", 0, STATIC_SLOT, box_slot(8, 12, -3, 3, scale=1e-3))
    w = ocp.weights_vector(obstacle=1, boundary=1, moving=2, cte=1, nu_u=1, nu_v=5, nu_r=5, acc_u=5,
                           acc_v=5, acc_r=20, sway_acc=0.1, terminal_pos=10, terminal_psi=20, hull=30, stage_psi=3)
    p = set_block(with_offset(square_boundary(set_block(p, "weights", w), -5, 15), 4.0), "eta_f", (20, 3, 0.2))
    u = np.asarray(FORM.unscale(rng.uniform(0, 1, SIZES.n_decision), p)).ravel()
    traj = FORM.rollout(u, p)
    nus = np.r_[p[LAY["nu_prev"]][None, :], u.reshape(-1, NU)]
    by_hand = sum(control(nus[k + 1], nus[k], p) + state(traj[k + 1], k + 1, p) for k in range(SIZES.horizon))
    by_hand += terminal(traj[-1], p)
    assert float(FORM.cost_function(u, p)) == pytest.approx(by_hand, rel=1e-12)


# ----------------------------------------------------------------------------------------------
# Slot encodings: the one definition of every field offset
# ----------------------------------------------------------------------------------------------

def test_slot_encodings_place_each_field_by_name():
    row = ocp.MOVING.encode(center=(1, 2), velocity=(3, 4), semi_axes=(5, 6), rotation=7)
    assert row.tolist() == [1, 2, 3, 4, 5, 6, 7, 1]  # on defaults to 1
    assert ocp.MOVING.empty(2)[:, ocp.MOVING["semi_axes"]].tolist() == [[1, 1], [1, 1]]
    assert ocp.MOVING.empty(2)[:, ocp.MOVING.offset("on")].tolist() == [0, 0]
    # half-spaces, scale, depth, inv_depth, on; circle_pad, corner_scale, corner_depth,
    # corner_inv_depth, 4 vertices, margin, vertex_scale
    assert ocp.STATIC.width == (ocp.HALFSPACES_PER_OBSTACLE * ocp.HALFSPACE.width + 4 + 4
                                + 2 * ocp.VERTICES_PER_OBSTACLE + 2)
    assert ocp.STATIC.empty(1)[0, ocp.STATIC.offset("corner_scale")] == 0.0  # hull terms off
    with pytest.raises(ValueError, match="missing"):
        ocp.BOUNDARY.encode(normal=(1, 0))
    with pytest.raises(ValueError, match="needs 2 numbers"):
        ocp.BOUNDARY.encode(normal=(1, 0, 0), offset=1)
    with pytest.raises(KeyError, match="no field 'radius'"):
        ocp.MOVING.offset("radius")


def test_the_rust_layout_is_emitted_from_the_encodings():
    from codegen.generate import layout_rs

    text = layout_rs(SIZES)
    for enc in ocp.ENCODINGS:
        assert f"pub const {enc.name.upper()}_WIDTH: usize = {enc.width};" in text
        for field in enc.names:
            assert f"pub const {enc.name.upper()}_{field.upper()}: usize = {enc.offset(field)};" in text
    from autoberth.solvers import Status

    for status in Status:
        assert f'pub const STATUS_{status.name}: &str = "{status.value}";' in text
    native = (ROOT / "rust" / "autoberth-solver" / "src" / "native.rs").read_text()
    import re
    assert not re.search(r"\bs\[\d+\]|row\[\d\]|STATIC_SLOT - 1", native), "a magic slot index in native.rs"


# ----------------------------------------------------------------------------------------------
# The real hull rectangle (Formulation.hull_terms)
# ----------------------------------------------------------------------------------------------

def hull_slot(vertices, margin):
    """A static slot with only the hull terms on: the polygon grown by ``margin``."""
    from autoberth.control.problem import StaticSlots

    return StaticSlots([np.asarray(vertices, float)], circle_pads=[margin], margins=[margin],
                       hull_half=(6.25, 1.95)).encoded[0]


def hull_params(slot, **weights):
    p = blank_params(hull=1.0, **weights)
    p = set_block(p, "hull_half", (6.25, 1.95))
    return set_row(p, "static", 0, STATIC_SLOT, slot)


def test_hull_terms_are_zero_when_the_hull_keeps_the_margin():
    pier = [(0, 10), (40, 10), (40, 18), (0, 18)]
    p = hull_params(hull_slot(pier, 0.5))
    # hull along the pier's south face, its side 0.6 m off (beyond the 0.5 m margin)
    assert state((20, 10 - 1.95 - 0.6, 0), 1, p) == 0.0
    # 0.4 m off: inside the margin, the term is on
    assert state((20, 10 - 1.95 - 0.4, 0), 1, p) > 0.0


def test_a_pier_corner_poking_into_the_hull_side_is_seen():
    # a small square dolphin whose corner reaches 0.2 m into the margin beside the hull's side,
    # midships: no hull corner is near it, and a circle at -L/3, 0, +L/3 would see it only there
    dolphin = [(-1, 2.25), (1, 2.25), (1, 4.25), (-1, 4.25)]
    p = hull_params(hull_slot(dolphin, 0.5))
    near, far = state((2.0, 0, 0), 1, p), state((2.0, -1.0, 0), 1, p)
    assert near > 0.0 and far == 0.0
    # deeper is costlier
    assert state((2.0, 0.2, 0), 1, p) > near


def test_a_hull_corner_inside_an_obstacle_is_seen_and_costs_more_deeper():
    rock = [(6.0, 1.5), (9.0, 1.5), (9.0, 4.0), (6.0, 4.0)]
    p = hull_params(hull_slot(rock, 0.5))
    # bow-port corner at (6.25, 1.95): inside the rock, so the corner test is on
    costs = [state((x, 0, 0), 1, p) for x in (0.0, 0.5, 1.0)]
    assert 0 < costs[0] < costs[1] < costs[2]


def test_boundary_rows_with_hull_on_hold_the_corners_inside():
    row = ocp.BOUNDARY.encode(normal=(1, 0), offset=100.0, corner_pad=0.0, hull_on=1.0)
    p = set_block(blank_params(hull=1.0), "hull_half", (6.25, 1.95))
    p = set_row(p, "boundary", 0, BOUNDARY_ROW, row)
    # the centre and the circles' points are inside x <= 100, the bow corners 0.25 m out
    assert state((94.0, 50, 0), 1, p) == pytest.approx(2 * 0.25 ** 2, rel=1e-12)
    assert state((93.0, 50, 0), 1, p) == 0.0
