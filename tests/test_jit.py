"""The compiled baselines (``ipopt-ms-jit``, ``fatrop-jit``) against the SX-VM ones.

One size only (the realistic problem's live slots: 2 static, 1 moving, 4 boundary rows), so at
most two libraries are compiled (~30 s each, once per session: conftest points
``AUTOBERTH_JIT_DIR`` at the session's temporary folder, and later builds in the session only
load them).
"""
from __future__ import annotations

import numpy as np
import pytest

from autoberth.ocp import Sizes
from autoberth.solvers import REGISTRY, casadi_nlp
from test_baselines import recorded_steps

SIZES = Sizes()
PAIRS = {"ipopt-ms-jit": "ipopt-ms", "fatrop-jit": "fatrop"}


def _problems():
    """Four recorded steps of one MPC run on the realistic problem, driven by ipopt-ms."""
    return recorded_steps(casadi_nlp.make("ipopt-ms", SIZES), 4)


@pytest.fixture(scope="module")
def problems():
    return _problems()


def test_registered():
    for name in PAIRS:
        assert name in REGISTRY and "compiled" in REGISTRY[name].description


@pytest.mark.parametrize("name", PAIRS)
def test_jit_gives_the_same_solutions(name, problems):
    """Same iterations, same judged cost (1e-9 relative) on every recorded step."""
    jit, vm = casadi_nlp.make(name, SIZES), casadi_nlp.make(PAIRS[name], SIZES)
    assert jit.name == name
    for p, warm in problems:
        a, b = jit.solve(p, warm), vm.solve(p, warm)
        assert a.converged and b.converged, (a, b)
        assert a.cost == pytest.approx(b.cost, rel=1e-9, abs=1e-12)
        assert a.iterations == b.iterations
        np.testing.assert_allclose(a.nu, b.nu, atol=1e-6)
    (tag, info), = jit.jit_s.items()  # one size built, and it says where its library is
    assert tag == jit.compact(problems[0][0])[0].tag()
    assert info["file"].endswith(".so") and info["load_s"] >= 0


@pytest.mark.parametrize("name", PAIRS)
def test_library_is_cached_and_deterministic(name, problems):
    """Built again for the same size: the same file, loaded from the cache, nothing compiled."""
    first = casadi_nlp.make(name, SIZES)
    first.solve(*problems[0])
    again = casadi_nlp.make(name, SIZES)
    again.solve(*problems[0])
    (a,), (b,) = first.jit_s.values(), again.jit_s.values()
    assert a["file"] == b["file"]
    assert b["cached"] and b["compile_s"] == 0.0


def test_compiler_failure_raises(monkeypatch, tmp_path):
    """A missing compiler is an environment problem: the constructor says so."""
    monkeypatch.setenv(casadi_nlp.JIT_DIR_ENV, str(tmp_path))
    monkeypatch.setenv(casadi_nlp.JIT_CC_ENV, "false")  # exits 1, compiles nothing
    with pytest.raises(RuntimeError, match="compiling the fatrop NLP failed"):
        casadi_nlp.FatropMultipleShooting(Sizes(horizon=2, n_static=1, n_moving=1, n_boundary=1,
                                                n_path=2), jit=True)
    assert not list(tmp_path.iterdir())  # no partial library left behind
