"""Every shipped scenario reproduces its golden closed-loop run (tests/data/golden/).

Runs are reproducible: PANOC stops on its tolerance or iteration cap, never on the clock, so a
run depends only on its scenario, settings and code. A change that moves any trajectory fails
here, saying where it parts; after an intended behaviour change record them again with
``tools/golden.py --update`` and say why in the commit.
"""
import pytest

from autoberth.suite import golden
from autoberth.outputs import write_trajectory

SHIPPED = golden.shipped_scenarios()


def test_every_shipped_scenario_has_a_golden_run():
    assert len(SHIPPED) >= 17
    missing = [p.name for p in SHIPPED if not golden.golden_path(p).exists()]
    assert not missing, f"no golden run for {missing}: tools/golden.py --update"


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(golden.SCENARIOS)))
def test_shipped_scenario_reproduces_its_golden_run(path):
    new = golden.record(path)
    problem = golden.compare(new, golden.load(path))
    assert problem is None, f"{path.name}: {problem}"


def test_compare_names_where_a_run_parts():
    old = golden.load(golden.SCENARIOS / "small.toml")
    new = {**old, "rows": [list(r) for r in old["rows"]]}
    new["rows"][10][2] += 1e-3  # y at row 10
    assert golden.compare(new, old).startswith("parts from the golden run at t = 2.50 s (row 10): y")
    assert golden.compare({**old, "reason": "contact"}, old) == (
        "ended with 'contact' against the golden run's 'docked'")
    n = len(old["rows"])
    assert golden.compare({**old, "rows": old["rows"][:-1]}, old) == (
        f"{n - 1} rows against the golden run's {n}")


def test_the_same_run_twice_writes_the_same_bytes(tmp_path):
    from autoberth.api import simulate

    sc = golden.SCENARIOS / "traffic" / "overtaking.toml"  # the slowest PANOC steps
    for name in ("a.csv", "b.csv"):
        write_trajectory(simulate(sc), tmp_path / name)
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
