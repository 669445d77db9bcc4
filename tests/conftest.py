import sys
from pathlib import Path

# the checkout's code generator (codegen/generate.py) is importable as ``codegen.generate``
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import autoberth  # noqa: F401,E402  (first: it sets OPENBLAS_NUM_THREADS before numpy loads)
import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402


@pytest.fixture(autouse=True)
def _close_figures():
    """Never leak matplotlib state between tests."""
    yield
    plt.close("all")
