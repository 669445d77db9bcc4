"""PANOC's plans against a tight optimum on a fixed set of recorded problems.

tests/data/problems/recorded.npz holds solver problems of PANOC-driven closed loops (parameters
and warm start; the command that wrote it is in tools/record_problems.py). Every problem is
solved again by PANOC at its default settings and by IPOPT-MS at tol 1e-8 from the same warm
start, and both plans are judged by the one cost function. PANOC's plan must be within 1 % of
IPOPT's on at least 99.5 % of the problems whose reference cost is at least 1e-3 (below that both
sit at their own tolerances), and the problems outside 1 % must be among ``EXCEPTIONS``: a new
one is a regression in the stopping rule or the solver, even while the share still holds.
"""
from pathlib import Path

import numpy as np
import pytest

from autoberth.bench.work_precision import MIN_COST
from autoberth.ocp import Formulation
from autoberth.solvers import Status, casadi_nlp
from autoberth.solvers.panoc import PanocSettings, PanocSolver, compiled_sizes

DATA = Path(__file__).resolve().parent / "data" / "problems" / "recorded.npz"
WITHIN = 0.01  # relative cost gap
SHARE = 0.995  # of the judged problems within WITHIN

#: indices into recorded.npz where PANOC's default plan is more than 1 % above IPOPT's (all
#: three stop on the step bound, status ``step_bound``; one restart brings each within 1 %)
EXCEPTIONS = frozenset({
    814,  # sharp-turn step 836: 9 iterations, gap 0.53
    1126,  # canal-facing-out step 492: 55 iterations, gap 0.017
    1127,  # canal-facing-out step 494: 27 iterations, gap 0.011
})


def _solve_all():
    sizes = compiled_sizes()
    form = Formulation(sizes)
    data = np.load(DATA)
    params, warm = data["params"], data["warm"]
    if params.shape[1] != form.layout.size or warm.shape[1:] != (sizes.horizon, 3):
        pytest.fail(f"{DATA.name} was recorded for other sizes ({params.shape[1]} parameters, warm "
                    f"{warm.shape[1:]}): record it again with tools/record_problems.py")
    judge = form.cost_function
    panoc = PanocSolver(sizes)
    ipopt = casadi_nlp.make("ipopt-ms", sizes, tol=1e-8)
    outcomes, j, jref = [], [], []
    for p, w in zip(params, warm):
        out = panoc.solve(p, w)
        ref = ipopt.solve(p, w)
        outcomes.append(out)
        j.append(float(judge(out.nu.ravel(), p)))
        jref.append(float(judge(np.asarray(ref.nu, float).ravel(), p)) if ref.converged else np.nan)
    return {"data": data, "outcomes": outcomes, "j": np.array(j), "jref": np.array(jref)}


@pytest.fixture(scope="module")
def solved():
    return _solve_all()


def _where(data, i) -> str:
    return f"{i} ({data['source'][i]} step {data['step'][i]})"


def test_the_recorded_set_is_large_and_judged(solved):
    jref = solved["jref"]
    assert len(jref) >= 500
    assert np.isfinite(jref).all(), "IPOPT at 1e-8 did not converge on every recorded problem"
    assert (jref >= MIN_COST).sum() >= 0.9 * len(jref)
    assert len(set(solved["data"]["source"].tolist())) >= 3


def test_panoc_within_one_percent_of_ipopt_at_1e_8(solved):
    j, jref, data = solved["j"], solved["jref"], solved["data"]
    big = np.flatnonzero(jref >= MIN_COST)
    gap = (j[big] - jref[big]) / np.abs(jref[big])
    outside = {int(i): float(g) for i, g in zip(big, gap) if not g <= WITHIN}
    share = 1.0 - len(outside) / len(big)
    new = sorted(set(outside) - EXCEPTIONS)
    assert share >= SHARE, f"PANOC within 1 % on {share:.2%} of {len(big)} problems"
    assert not new, "outside 1 % and not a known exception: " + ", ".join(
        f"{_where(data, i)} gap {outside[i]:.3g}" for i in new)


def test_every_solve_reports_its_bound_and_an_honest_status(solved):
    s = PanocSettings()
    lo, hi = s.tolerance, max(s.tolerance, s.max_tolerance)
    for out in solved["outcomes"]:
        assert lo <= out.tolerance <= hi
        assert np.isfinite(out.projected_gradient) and out.projected_gradient >= 0.0
        if out.status is Status.CONVERGED:
            assert out.projected_gradient <= s.gradient_tolerance
        elif out.status is Status.STEP_BOUND:
            assert out.projected_gradient > s.gradient_tolerance
        else:
            assert out.status.capped, out


def test_a_restart_turns_early_stops_into_converged_solves(solved):
    """At the defaults (no restart) many of these solves meet their bound with the projected
    gradient above eps (the step size shrinks during the solve, so the bound set from gamma_0
    is loose). One restart from the plan leaves few, and brings every plan within 1 %,
    the exceptions included."""
    data, jref = solved["data"], solved["jref"]
    judge = Formulation(compiled_sizes()).cost_function
    again = PanocSolver(compiled_sizes(), max_restarts=1)
    outs = [again.solve(p, w) for p, w in zip(data["params"], data["warm"])]
    early = sum(o.status is Status.STEP_BOUND for o in solved["outcomes"])
    left = sum(o.status is Status.STEP_BOUND for o in outs)
    n = len(outs)
    assert early >= 0.25 * n and left <= 0.25 * early, (early, left, n)
    j = np.array([float(judge(o.nu.ravel(), p)) for o, p in zip(outs, data["params"])])
    big = jref >= MIN_COST
    worst = np.max((j[big] - jref[big]) / jref[big])
    worst_default = np.max((solved["j"][big] - jref[big]) / jref[big])
    assert worst < WITHIN < worst_default, (worst, worst_default)
