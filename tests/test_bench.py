"""The benchmark: output structure, and ratios computed from paired records (no timing asserted)."""
import json
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from autoberth.bench import run_bench, summarize
from autoberth.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]


def _rec(step, panoc_ms, other_ms, panoc_cost, other_cost, status="converged"):
    return {"scenario": "s", "step": step, "t": step * 0.25, "solvers": {
        "panoc": {"wall_ms": panoc_ms, "internal_ms": panoc_ms, "cpu_ms": panoc_ms, "iterations": 5,
                  "status": "converged", "cost": panoc_cost, "bound_violation": 0.0},
        "other": {"wall_ms": other_ms, "internal_ms": other_ms / 2, "cpu_ms": other_ms, "iterations": 3,
                  "status": status, "cost": other_cost, "bound_violation": 0.0}}}


def test_ratios_are_medians_of_per_step_pairs_not_ratios_of_medians():
    # per-step ratios 10, 1, 1: their median is 1; the ratio of medians would be 2/1 = 2
    recs = [_rec(0, 1.0, 10.0, 1.0, 1.0), _rec(1, 2.0, 2.0, 1.0, 1.0), _rec(2, 4.0, 4.0, 1.0, 1.0)]
    s = summarize(recs, ["panoc", "other"])
    assert s["other"]["median_ratio_to_panoc"] == pytest.approx(1.0)
    assert s["other"]["median_ms"] == pytest.approx(4.0)
    assert s["panoc"]["median_ratio_to_panoc"] == pytest.approx(1.0)


def test_cost_tests_relative_and_with_absolute_slack():
    recs = [_rec(0, 1, 1, 1.005, 1.0),  # within 1 %
            _rec(1, 1, 1, 1.02, 1.0),  # 2 % worse
            _rec(2, 1, 1, 0.5, 1.0),  # better
            _rec(3, 1, 1, 2e-4, 1e-5)]  # tiny costs: fails 1 %, passes the 1e-3 slack
    s = summarize(recs, ["panoc", "other"])["other"]
    assert s["cost_within_1pct"] == pytest.approx(2 / 4)
    assert s["cost_within_1pct_or_1e-3"] == pytest.approx(3 / 4)
    assert s["cost_within_1pct_or_1e-6"] == pytest.approx(2 / 4)  # 1.9e-4 above: not within 1e-6
    assert s["cost_within_1pct_where_cost_ge_1e-3"] == pytest.approx(2 / 3)
    assert s["steps_cost_ge_1e-3"] == 3


def test_failures_and_capped_solves_are_told_apart():
    recs = [_rec(0, 1, 1, 1, 1, status="max_iterations"), _rec(1, 1, 1, 1, None, status="error")]
    s = summarize(recs, ["panoc", "other"])["other"]
    assert s["capped"] == 1 and s["failures"] == 1 and s["iteration_capped"] == 1


def test_bench_smoke_writes_paired_records_and_summary(tmp_path):
    sc = load_scenario(ROOT / "scenarios" / "small.toml")
    sc = replace(sc, goal=replace(sc.goal, time_limit=4.0))  # 16 MPC steps
    assert run_bench([sc], ["panoc", "ipopt-ms", "ipopt-ms-full"], out=tmp_path, closed_loop=False) == 0
    doc = json.loads((tmp_path / "bench.json").read_text())
    assert doc["provenance"]["build_profile"] == "release"
    assert doc["provenance"]["OPENBLAS_NUM_THREADS"] == "1"
    assert doc["provenance"]["optimization_engine"] == "0.12.0"
    assert doc["provenance"]["panoc_settings"]["max_duration_ms"] is None  # no clock in the figures
    steps = doc["steps"]
    rows = {"panoc", "ipopt-ms", "ipopt-ms-full", "panoc-rt4.5", "panoc-rt10"}
    assert len(steps) == 16 and all(set(r["solvers"]) == rows for r in steps)
    for key in ("median_ms", "p95_ms", "p99_ms", "max_ms", "failures", "capped", "median_ratio_to_panoc",
                "cost_within_1pct", "cost_within_1pct_where_cost_ge_1e-3", "internal_median_ms"):
        assert key in doc["summary"]["ipopt-ms"]
    # the sized and the full-layout IPOPT solve the same problems to the same cost
    for r in steps:
        a, b = r["solvers"]["ipopt-ms"]["cost"], r["solvers"]["ipopt-ms-full"]["cost"]
        assert a == pytest.approx(b, rel=1e-6, abs=1e-9)
    assert all(r["solvers"]["panoc"]["wall_ms"] >= r["solvers"]["panoc"]["internal_ms"] for r in steps)
    ratios = [r["solvers"]["ipopt-ms"]["wall_ms"] / r["solvers"]["panoc"]["wall_ms"] for r in steps]
    assert doc["summary"]["ipopt-ms"]["median_ratio_to_panoc"] == pytest.approx(float(np.median(ratios)))
    for png in ("solve_time_cdf.png", "solve_time_along_run.png", "cost_gaps.png"):
        assert (tmp_path / png).read_bytes()[:4] == b"\x89PNG"
    md = (tmp_path / "bench.md").read_text()
    assert "| ipopt-ms | 16 |" in md


def test_each_solver_runs_in_its_own_pass_on_the_problems_panoc_was_given():
    from autoberth.bench import paired_run
    from autoberth.ocp import Formulation
    from autoberth.solvers import make_solver

    calls = []

    class Logged:
        def __init__(self, name):
            self.inner, self.name = make_solver("panoc"), name

        def solve(self, p, nu_warm):
            calls.append((self.name, np.array(p), np.array(nu_warm)))
            return self.inner.solve(p, nu_warm)

        def __getattr__(self, attr):
            return getattr(self.inner, attr)

    sc = load_scenario(ROOT / "scenarios" / "small.toml")
    sc = replace(sc, goal=replace(sc.goal, time_limit=2.0))  # 8 MPC steps
    records, _ = paired_run(sc, {n: Logged(n) for n in ("panoc", "a", "b")}, Formulation())
    order = [c[0] for c in calls]
    assert order == ["panoc"] * 8 + ["a"] * 8 + ["b"] * 8  # no solver between another's calls
    for k in range(8):  # every solver got exactly PANOC's problem of that step
        for other in (8 + k, 16 + k):
            assert np.array_equal(calls[k][1], calls[other][1])
            assert np.array_equal(calls[k][2], calls[other][2])
    assert [r["step"] for r in records] == list(range(8))
    assert all(set(r["solvers"]) == {"panoc", "a", "b"} for r in records)
    # the same solver on the same problem: the same plan, so the same judged cost
    assert all(r["solvers"]["a"]["cost"] == r["solvers"]["panoc"]["cost"] for r in records)
