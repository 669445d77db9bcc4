import os
import shutil
import sys
import tempfile
from pathlib import Path

# the checkout's code generator (codegen/generate.py) is importable as ``codegen.generate``
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import autoberth  # noqa: F401,E402,I001  (first: it sets OPENBLAS_NUM_THREADS before numpy loads)
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

_CACHES = None  # this session's folder of caches (pytest_configure)


def pytest_configure(config):
    """The caches the tests fill live in one temporary folder of this session (removed at its
    end), never in the source tree nor in the user's cache: the CasADi JIT libraries
    (``AUTOBERTH_JIT_DIR``, inherited by the CLI subprocesses) and hypothesis's storage (its
    example database and the constants and unicode caches it fills while collecting, which
    default to ./.hypothesis) and the generated acados solvers (``AUTOBERTH_ACADOS_GEN_DIR``)."""
    global _CACHES
    from hypothesis.configuration import set_hypothesis_home_dir

    from autoberth.solvers import acados, casadi_nlp

    _CACHES = Path(tempfile.mkdtemp(prefix="autoberth-tests-"))
    os.environ[casadi_nlp.JIT_DIR_ENV] = str(_CACHES / "jit")
    os.environ[acados.ACADOS_GEN_ENV] = str(_CACHES / "acados")  # generated acados solvers
    set_hypothesis_home_dir(_CACHES / "hypothesis")


def pytest_unconfigure(config):
    if _CACHES is not None:
        shutil.rmtree(_CACHES, ignore_errors=True)


@pytest.fixture(autouse=True)
def _close_figures():
    """Never leak matplotlib state between tests."""
    yield
    plt.close("all")
