"""Golden runs, in two parts.

- **Reproducibility:** the same scenario twice in one process gives the same trajectory, bit for
  bit (PANOC stops on its tolerance or iteration cap, never on the clock; traffic, weather and
  bus faults are seeded).
- **Behaviour:** every shipped scenario docks as its golden record (tests/data/golden/) did: the
  same reason, the time to dock within two control steps or 0.5 % of it, the final errors within 1 mm and
  0.05°, the least clearance within 1 cm, and the same sequence of modes and events. The last
  bits of a trajectory move with the CPU (numpy's AVX-512 transcendentals, OpenBLAS's kernels),
  so the records are not compared bit for bit.

After an intended behaviour change, record them again with ``tools/golden.py --update`` and say
why in the commit.
"""
from pathlib import Path

import numpy as np
import pytest

from autoberth.api import simulate
from autoberth.suite import golden

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"
GOLDENS = ROOT / "tests" / "data" / "golden"
SHIPPED = golden.shipped_scenarios(SCENARIOS)


def _golden(path: Path) -> dict:
    return golden.load(golden.golden_path(path, SCENARIOS, GOLDENS))


def test_every_shipped_scenario_has_a_golden_run_that_docked():
    assert len(SHIPPED) >= 28
    missing = [p.name for p in SHIPPED if not golden.golden_path(p, SCENARIOS, GOLDENS).exists()]
    assert not missing, f"no golden run for {missing}: tools/golden.py --update"
    undocked = [p.name for p in SHIPPED if not _golden(p)["behaviour"]["docked"]]
    assert not undocked, f"golden runs that did not dock: {undocked}"


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(SCENARIOS)))
def test_shipped_scenario_behaves_as_its_golden_run(path):
    new = golden.record(path)
    assert new["docked"], f"{path.name}: {new['reason']}"
    problem = golden.compare(new, _golden(path))
    assert problem is None, f"{path.name}: {problem}"


@pytest.mark.parametrize("plant", ["kinematic", "dynamic"])
def test_the_same_run_twice_is_the_same_bit_for_bit(plant):
    from dataclasses import replace

    from autoberth.scenario import Environment, load_scenario

    # overtaking has the slowest PANOC steps; on the dynamic plant wind, gusts and current
    sc = load_scenario(SCENARIOS / "traffic" / "overtaking.toml")
    if plant == "dynamic":
        sc = replace(load_scenario(SCENARIOS / "small.toml"),
                     environment=Environment(current=(0.15, -0.1), wind=(6.0, 0.8)))
    rows = []
    for _ in range(2):
        r = simulate(sc, plant=plant)
        rows.append(np.column_stack([r.t, r.eta, r.nu]))
    assert len(rows[0]) > 100
    assert golden.digest(rows[0]) == golden.digest(rows[1])


# -- the comparison itself ------------------------------------------------------------------------

@pytest.fixture(scope="module")
def small():
    return _golden(SCENARIOS / "small.toml")


def _shifted(rec: dict, **changes) -> dict:
    return {**rec, "behaviour": {**rec["behaviour"], **changes}}


def test_a_record_behaves_as_itself(small):
    assert golden.compare(small, small) is None


def test_differences_within_the_tolerances_are_the_same_behaviour(small):
    b = small["behaviour"]
    rows = [list(r) for r in small["rows"]]
    rows[10][2] += 1e-4  # y at row 10: the trajectory moved, the behaviour did not
    new = _shifted({**small, "rows": rows}, t_end=b["t_end"] + 2 * b["dt"],
                   final_position_error_m=b["final_position_error_m"] + 0.9e-3,
                   final_heading_error_deg=b["final_heading_error_deg"] + 0.04,
                   min_clearance_m=b["min_clearance_m"] - 0.009)
    assert golden.compare(new, small) is None
    assert golden.trajectory_parts(new, small).startswith("the trajectory parts at t = 2.50 s (row 10): y")
    # a long run may end 0.5 % of its time later (a lag the CPU's last bits add up to), no more
    long = _shifted(small, t_end=400.0)
    assert golden.compare(_shifted(long, t_end=402.0), long) is None
    assert "apart" in golden.compare(_shifted(long, t_end=402.25), long)


@pytest.mark.parametrize("change, expect", [
    ({"reason": "contact", "docked": False}, "ended with 'contact' against the golden run's 'docked'"),
    ({"t_end": 3}, "more than 2 control steps and 0.5 % of it apart"),
    ({"final_position_error_m": 2e-3}, "final_position_error_m"),
    ({"final_heading_error_deg": 0.06}, "final_heading_error_deg"),
    ({"min_clearance_m": -0.011}, "min_clearance_m"),
])
def test_a_change_of_behaviour_is_named(small, change, expect):
    b = small["behaviour"]
    delta = {k: (v if isinstance(v, (str, bool)) else b[k] + (v * b["dt"] if k == "t_end" else v))
             for k, v in change.items()}
    problem = golden.compare(_shifted(small, **delta), small)
    assert problem is not None and expect in problem, problem


def test_events_compare_in_order_with_their_times_and_masked_numbers(small):
    ev = [list(e) for e in small["events"]]
    assert ev, "small's golden run has events (modes at least)"
    dt = small["behaviour"]["dt"]
    moved = [[t + 2 * dt, k, golden._NUMBER.sub("9.99", d)] for t, k, d in ev]
    assert golden.compare({**small, "events": moved}, small) is None
    late = [[ev[0][0] + 3 * dt, *ev[0][1:]], *ev[1:]]
    assert golden.compare({**small, "events": late}, small).startswith("event 0 differs")
    assert "events against the golden run's" in golden.compare({**small, "events": ev[:-1]}, small)
    renamed = [[ev[0][0], "replan", ev[0][2]], *ev[1:]]
    assert golden.compare({**small, "events": renamed}, small).startswith("event 0 differs")
