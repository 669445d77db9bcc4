"""The long soak (slow marker, deselected by default): 10^5 fuzzed solver calls, then 10^5 solves
and 100 full dockings in one process without peak RSS growth after warm-up.

Command (several minutes on a 2-core machine)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python -m pytest -m slow tests/test_soak.py -s

The same run as a script, printing the figures: ``.venv/bin/python tools/soak.py``.
``AUTOBERTH_SOAK_SCALE=0.01`` scales every count down (a quick check of the machinery).
"""
from __future__ import annotations

import importlib.util
import os
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCALE = float(os.environ.get("AUTOBERTH_SOAK_SCALE", "1"))


def _tool():
    spec = importlib.util.spec_from_file_location("autoberth_soak_tool", ROOT / "tools" / "soak.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.slow
def test_soak_fuzz_and_memory():
    tool = _tool()
    calls = max(int(100_000 * SCALE), 110)
    stats = tool.fuzz_solver(calls, seed=0)
    print("\nsolver fuzz:", stats.summary())
    assert stats.total == calls
    assert stats.crashes == [], stats.crashes[:10]
    assert stats.over_cap == 0, stats.summary()

    result = tool.soak(solves=max(int(100_000 * SCALE), 100), dockings=max(int(100 * SCALE), 5))
    print("soak:", {k: v for k, v in result.items() if k != "windows"})
    assert result["bad_solves"] == 0
    assert result["not_docked"] == [], result["not_docked"]
    assert result["peak_reset_supported"]
    assert result["rss_ok"], (result["first_window_peak_kb"], result["last_window_peak_kb"])
