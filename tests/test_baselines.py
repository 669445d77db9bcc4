"""The CasADi baselines (IPOPT single / multiple shooting, fatrop) on one realistic problem."""
from __future__ import annotations

import numpy as np
import pytest

from autoberth import ocp
from autoberth.control.problem import StaticSlots
from autoberth.ocp import NU, Formulation, ParamLayout, Sizes
from autoberth.solvers import casadi_nlp

SIZES = Sizes()
NAMES = ("ipopt-ss", "ipopt-ms", "fatrop")


def _box(x0, x1, y0, y1):
    """Half-spaces (a_x, a_y, b) of an axis-aligned box, h = b - a.p > 0 inside."""
    return [(1, 0, x1), (-1, 0, -x0), (0, 1, y1), (0, -1, -y0)]


def realistic_p(sizes: Sizes = SIZES, *, eta0=(0.0, 0.0, 0.0), nu_prev=(1.0, 0.0, 0.0)):
    """A docking-like step: a harbour box, two piers, one moving boat, a straight path."""
    lay = ParamLayout(sizes)
    weights = ocp.weights_vector(obstacle=10, boundary=10, moving=50, cte=1, nu_u=1, nu_v=5,
                                 nu_r=5, acc_u=5, acc_v=5, acc_r=20, sway_acc=0.1,
                                 terminal_pos=10, terminal_psi=20, hull=30, stage_psi=3)
    boundary = lay.empty("boundary")
    for i, (a_x, a_y, b) in enumerate(_box(-15, 60, -15, 20)):
        boundary[i] = ocp.BOUNDARY.encode(normal=(a_x, a_y), offset=b)
    static = lay.empty("static")
    piers = [np.array([(x0, y0), (x1, y0), (x1, y1), (x0, y1)], float)
             for x0, x1, y0, y1 in ((8, 13, -4, 1.8), (14, 18, 6, 10))]
    static[:2] = StaticSlots(piers).encoded  # the controller's slots (capped hinges, normalised)
    moving = lay.empty("moving")  # off slots still get evaluated: unit semi-axes, not 0 (NaN)
    moving[0] = ocp.MOVING.encode(center=(24, -9), velocity=(0, 0.8), semi_axes=(6, 3), rotation=np.pi / 2)
    path = np.column_stack([np.linspace(0, 20, sizes.n_path), np.linspace(0, 3, sizes.n_path)])
    return lay.pack(eta0=eta0, nu_prev=nu_prev, eta_f=(20, 3, 0.2), nu_ref=(1.5, 0, 0),
                    nu_min=(-1, -0.5, -0.25), nu_max=(2.5, 0.5, 0.25), weights=weights,
                    ref_offset=12.5 / 3, boundary=boundary, static=static, moving=moving,
                    path=path)


def cruise(sizes: Sizes = SIZES) -> np.ndarray:
    """The naive warm start: hold the last control (1 m/s ahead) over the horizon."""
    return np.tile([1.0, 0.0, 0.0], (sizes.horizon, 1))


def recorded_steps(driver, n: int = 4, sizes: Sizes = SIZES) -> list[tuple[np.ndarray, np.ndarray]]:
    """``n`` recorded steps (p, warm start) of one MPC run on the realistic problem, driven by
    the solver ``driver``: cold from the cruise plan, then each warm-started from the shifted plan."""
    form = Formulation(sizes)
    eta0, nu_prev, warm = np.zeros(3), np.array([1.0, 0.0, 0.0]), cruise(sizes)
    out = []
    for _ in range(n):
        p = realistic_p(sizes, eta0=eta0, nu_prev=nu_prev)
        out.append((p, warm))
        plan = driver.solve(p, warm).nu
        eta0 = np.asarray(form.step(eta0, plan[0])).ravel()
        nu_prev = plan[0].copy()
        warm = np.vstack([plan[1:], plan[-1:]])
    return out


@pytest.fixture(scope="module")
def form():
    return Formulation(SIZES)


@pytest.fixture(scope="module")
def p():
    return realistic_p()


@pytest.fixture(scope="module")
def solvers():
    """Each baseline built once (ipopt-ss takes ~20 s: its expanded dense Hessian)."""
    return {name: casadi_nlp.make(name, SIZES) for name in NAMES}


@pytest.fixture(scope="module")
def cold(solvers, p):
    """The first solve of each baseline on the realistic problem, from the cruise warm start."""
    out = {}
    for name, s in solvers.items():
        if hasattr(s, "reset"):
            s.reset()
        out[name] = s.solve(p, cruise())
    return out


# ------------------------------------------------------------------------------------------

def test_fixture_is_realistic(form, p):
    """The fixture's terms are live: a pier and the path pull on the cruise plan, nothing NaN."""
    lay = ParamLayout(SIZES)
    parts = lay.unpack(p)
    assert parts["moving"][1:, ocp.MOVING["semi_axes"]].min() == 1.0  # off slots: unit, not zero
    assert parts["static"][:2, ocp.STATIC.offset("on")].tolist() == [1.0, 1.0]
    j = float(form.cost_function(cruise().ravel(), p))
    assert np.isfinite(j)
    p_free = p.copy()
    p_free[lay["static"]] = 0.0
    assert float(form.cost_function(cruise().ravel(), p_free)) < j  # the pier is in the way


@pytest.mark.parametrize("name", NAMES)
def test_converges_within_bounds(name, solvers, cold, p):
    out = cold[name]
    assert solvers[name].name == name
    assert out.status == "converged", out
    assert out.converged and out.finite
    assert out.nu.shape == (SIZES.horizon, NU)
    lay = ParamLayout(SIZES)
    assert np.all(out.nu >= p[lay["nu_min"]] - 1e-9)
    assert np.all(out.nu <= p[lay["nu_max"]] + 1e-9)
    assert out.iterations > 0
    assert out.solve_ms > 0 and out.cpu_ms is not None and out.cpu_ms >= 0


@pytest.mark.parametrize("name", NAMES)
def test_cost_is_the_common_judge(name, cold, form, p):
    out = cold[name]
    # multiple shooting reports its NLP's objective, at states that satisfy the dynamics to the
    # solver's tolerance: the rolled-out cost of its plan agrees to about 1e-10 with the
    # controller's obstacle slots in the way (1e-12 when the fixture's piers were near-flat)
    assert out.cost == pytest.approx(float(form.cost_function(out.nu.ravel(), p)), rel=1e-9)
    assert out.cost < float(form.cost_function(cruise().ravel(), p))


def test_baselines_reach_the_same_cost(cold):
    costs = {name: out.cost for name, out in cold.items()}
    ref = costs["ipopt-ms"]
    for c in costs.values():
        assert abs(c - ref) <= 1e-4 * abs(ref), costs


def test_multiple_shooting_cost_equals_single_shooting(form, p, cold):
    """The MS objective at a plan and its rolled-out states is exactly J(U, p)."""
    import casadi as cs

    tx = casadi_nlp._Stagewise(form)
    nlp = tx.nlp()
    f_ms = cs.Function("f_ms", [nlp["x"], nlp["p"]], [nlp["f"]])
    g_ms = cs.Function("g_ms", [nlp["x"], nlp["p"]], [nlp["g"]])
    lay = ParamLayout(SIZES)
    rng = np.random.default_rng(3)
    plans = [cruise(), cold["ipopt-ss"].nu,
             rng.uniform(p[lay["nu_min"]], p[lay["nu_max"]], (SIZES.horizon, NU))]
    for nu in plans:
        w = tx.primal(p, nu)
        np.testing.assert_allclose(np.asarray(g_ms(w, p)).ravel(), 0.0, atol=1e-12)
        assert np.allclose(tx.plan(w), nu)
        j_ss = float(form.cost_function(nu.ravel(), p))
        assert float(f_ms(w, p)) == pytest.approx(j_ss, rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("name", NAMES)
def test_warm_start_from_solution_needs_fewer_iterations(name, solvers, p):
    s = solvers[name]
    if hasattr(s, "reset"):
        s.reset()
    first = s.solve(p, cruise())
    second = s.solve(p, first.nu)  # IPOPT also keeps the multipliers of the first call
    assert first.converged and second.converged
    assert second.iterations <= first.iterations
    assert second.iterations < first.iterations or first.iterations <= 1
    assert second.cost == pytest.approx(first.cost, rel=1e-6)


@pytest.mark.parametrize("name", NAMES)
def test_shifted_mpc_steps_stay_converged(name, solvers, form):
    """Three closed-loop steps, each warm-started from the shifted previous plan."""
    s = solvers[name]
    if hasattr(s, "reset"):
        s.reset()
    eta0, nu_prev, warm = np.zeros(3), np.array([1.0, 0.0, 0.0]), cruise()
    iters = []
    for _ in range(4):
        out = s.solve(realistic_p(eta0=eta0, nu_prev=nu_prev), warm)
        assert out.converged and out.finite, out
        iters.append(out.iterations)
        eta0 = np.asarray(form.step(eta0, out.nu[0])).ravel()
        nu_prev = out.nu[0].copy()
        warm = np.vstack([out.nu[1:], out.nu[-1:]])
    assert max(iters[1:]) < iters[0]


@pytest.mark.parametrize("name", NAMES)
def test_bad_input_raises_value_error(name, solvers, p):
    s = solvers[name]
    bad = p.copy()
    bad[ParamLayout(SIZES)["eta_f"].start] = np.nan
    with pytest.raises(ValueError, match="not finite.*eta_f"):
        s.solve(bad, cruise())
    with pytest.raises(ValueError, match="warm start is not finite"):
        s.solve(p, np.full((SIZES.horizon, NU), np.inf))
    with pytest.raises(ValueError, match="shape"):
        s.solve(p[:-1], cruise())
    with pytest.raises(ValueError, match="warm start needs"):
        s.solve(p, cruise()[:-1])


@pytest.mark.parametrize("name", NAMES)
def test_failed_solve_returns_error_not_raise(name, solvers, p, form, monkeypatch):
    """An exception inside the nlpsol call becomes status "error" with the warm start."""
    s = solvers[name]
    # a slot-sized baseline solves with the baseline built for this step's live slots
    inner = s.for_size(s.compact(p)[0]) if isinstance(s, casadi_nlp.SlotSized) else s

    def boom(**_):
        raise RuntimeError("Error in Function::call for 'solver' [IpoptInterface] ...")

    for attr in ("_cold", "_warm", "_solver"):
        if getattr(inner, attr, None) is not None:
            monkeypatch.setattr(inner, attr, boom)
    warm = cruise()
    out = s.solve(p, warm)
    assert out.status == "error" and not out.converged
    np.testing.assert_array_equal(out.nu, warm)
    assert out.cost == pytest.approx(float(form.cost_function(warm.ravel(), p)))


@pytest.mark.parametrize("name", ["ipopt-ms", "fatrop"])
def test_iteration_cap_maps_to_max_iterations(name, p):
    s = casadi_nlp.make(name, SIZES, max_iter=2)
    out = s.solve(p, cruise())
    assert out.status == "max_iterations"
    assert out.finite


def test_make_by_name():
    from autoberth.solvers import make_solver

    assert make_solver("fatrop", SIZES).name == "fatrop"
    with pytest.raises(ValueError, match="unknown CasADi baseline"):
        casadi_nlp.make("snopt", SIZES)
