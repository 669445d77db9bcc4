"""The acados baselines (``acados-sqp``, ``acados-rti``): the same NLP as the others, honest
statuses, and one-line errors when acados is not set up.

One size only (the realistic problem's live slots: 2 static, 1 moving, 4 boundary rows): the
first run of a checkout generates and compiles the SQP solver for it (~20 s, into
build/acados/gen), later runs load it.
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from autoberth.ocp import Formulation, Sizes
from autoberth.solvers import REGISTRY, Status, acados, make_solver
from test_baselines import recorded_steps

SIZES = Sizes()

needs_acados = pytest.mark.skipif(
    not (acados.acados_dir() / "root" / "lib" / "libacados.so").exists(),
    reason="acados is not set up (./build.sh installs it into build/acados)")


def _problems(n: int = 4):
    """``n`` recorded steps of one MPC run on the realistic problem, driven by PANOC."""
    return recorded_steps(make_solver("panoc", SIZES), n)


@pytest.fixture(scope="module")
def problems():
    return _problems()


@pytest.fixture(scope="module")
def sqp():
    return make_solver("acados-sqp", SIZES)


def test_registered():
    for name in ("acados-sqp", "acados-rti"):
        assert name in REGISTRY and "acados" in REGISTRY[name].description


@needs_acados
def test_sqp_and_panoc_reach_the_same_cost(sqp, problems):
    """acados-sqp, PANOC and IPOPT-MS on the same recorded problems, judged by the one cost.

    acados' SQP stops at 1e-6 on its KKT residuals and IPOPT at 1e-6 on its scaled KKT error:
    both sit on the same local optimum of the same NLP, so their costs agree to far below any
    gap that matters (measured: ~1e-13 relative; asserted 1e-8). PANOC stops on gamma * ||fpr||
    <= its per-solve bound (2e-6 .. 1e-5, then its projected-gradient check and one restart,
    docs/formulation.md), a first-order test on the scaled
    controls: near a minimum the cost's excess is second order in the distance, measured here at
    ~4e-7 relative at most; asserted 1e-4 (the bench's median gap is 5e-7, its p95 2e-5).
    """
    form = Formulation(SIZES)
    panoc, ipopt = make_solver("panoc", SIZES), make_solver("ipopt-ms", SIZES)
    for p, warm in problems:
        a, b, c = sqp.solve(p, warm), panoc.solve(p, warm), ipopt.solve(p, warm)
        # PANOC's plan may end step_bound (its bound met, the projected gradient above eps
        # after its restart): a usable plan, judged like the others
        assert a.status is Status.CONVERGED and c.converged, (a, c)
        assert b.status in (Status.CONVERGED, Status.STEP_BOUND), b
        ja, jb, jc = (float(form.cost_function(o.nu.ravel(), p)) for o in (a, b, c))
        assert a.cost == pytest.approx(ja, rel=1e-9)  # acados' own objective is the judged cost
        assert ja == pytest.approx(jc, rel=1e-8)
        assert jb == pytest.approx(ja, rel=1e-4, abs=1e-6)
        lo, hi = p[form.layout["nu_min"]], p[form.layout["nu_max"]]
        assert np.all(a.nu >= lo) and np.all(a.nu <= hi)
    (tag, info), = sqp.jit_s.items()  # one size built, and it says where its solver is
    assert tag == sqp.compact(problems[0][0])[0].tag()
    assert str(acados.acados_gen_dir()) in info["file"] and info["load_s"] >= 0


@needs_acados
def test_sqp_iteration_cap_is_max_iterations(problems):
    """Stopped by its SQP iteration cap: max_iterations, a usable plan, never 'converged'."""
    s = acados.make("acados-sqp", SIZES, max_iter=1)
    p, warm = problems[0]
    out = s.solve(p, warm)
    assert out.status is Status.MAX_ITERATIONS and not out.status.failed
    assert np.all(np.isfinite(out.nu)) and np.isfinite(out.cost)


def test_not_set_up_is_one_clear_line(monkeypatch, tmp_path):
    """No acados tree: making an acados solver raises one line that names ./build.sh."""
    monkeypatch.setenv(acados.ACADOS_DIR_ENV, str(tmp_path / "nowhere"))
    monkeypatch.setattr(acados, "_TEMPLATE", None)
    with pytest.raises(acados.AcadosUnavailable) as err:
        make_solver("acados-rti", SIZES)
    msg = str(err.value)
    assert "\n" not in msg and "acados is not set up" in msg and "./build.sh" in msg


def test_cli_error_is_one_line(tmp_path):
    """From the command line: one line on stderr, no traceback."""
    env = {"AUTOBERTH_ACADOS_DIR": str(tmp_path / "nowhere"), "PATH": "/usr/bin:/bin"}
    run = subprocess.run([sys.executable, "-m", "autoberth.cli", "dock", "scenarios/small.toml",
                          "--solver", "acados-sqp", "--out", str(tmp_path / "out")],
                         capture_output=True, text=True, env=env, timeout=120)
    assert run.returncode != 0
    lines = [ln for ln in run.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "acados is not set up" in lines[0], run.stderr
    assert "Traceback" not in run.stderr
