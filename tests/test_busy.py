"""The busy harbors: the five benchmark harbors with traffic added. Each must still dock without
contact, the traffic must really come close, and nothing else may differ from the benchmark
scenario it copies, so that the pair measures what traffic costs the solver."""
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from autoberth.api import simulate
from autoberth.cli import solve_time_table
from autoberth.outputs.metrics import compute_metrics
from autoberth.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1] / "scenarios"
NAMES = ["krossholmen", "narrow-passage", "sharp-turn", "reverse-berth", "small"]


@cache
def result(name):
    sc = load_scenario(ROOT / "busy" / f"{name}.toml")
    run = simulate(sc)
    return sc, run, compute_metrics(run)


def test_there_is_one_busy_copy_of_each_benchmark_harbor():
    assert sorted(p.stem for p in (ROOT / "busy").glob("*.toml")) == sorted(NAMES)
    assert sorted(p.stem for p in ROOT.glob("*.toml")) == sorted(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_busy_copy_differs_from_its_benchmark_scenario_only_by_traffic(name):
    busy = load_scenario(ROOT / "busy" / f"{name}.toml")
    base = load_scenario(ROOT / f"{name}.toml")
    assert busy.traffic and not base.traffic and not busy.events
    assert busy.name == f"{base.name}-busy"
    assert replace(busy, name=base.name, description=base.description, source=base.source,
                   traffic=()) == base


@pytest.mark.parametrize("name", NAMES)
def test_busy_harbor_docks_without_contact_and_the_traffic_comes_close(name):
    sc, run, m = result(name)
    assert m["docked"], m["reason"]
    assert not m["collision"] and m["min_clearance_m"] > 0
    assert m["final_position_error_m"] <= sc.goal.position_tolerance
    per = m["min_clearance_per_vessel_m"]
    assert len(per) == len(sc.traffic) and all(d > 0 for d in per)
    # Within the MPC's reach (ProblemSpec.reach: the farthest the boat can go in one horizon,
    # plus half a hull): every scenario puts a vessel into the moving slots on the way (the
    # route keeps its own distance, so how close varies).
    from autoberth.control.mpc import MpcConfig
    from autoberth.control.problem import ProblemSpec
    assert min(per) < ProblemSpec.of(sc, MpcConfig()).reach, per
    assert len(run.solver_iterations) == len(run.solve_ms) and run.solver_iterations.min() >= 0


class _Run:
    def __init__(self, ms, its, capped=0):
        self.solve_ms, self.solver_iterations = np.asarray(ms, float), np.asarray(its)
        self.solver_status = ["max_duration"] * capped + ["converged"] * (len(ms) - capped)


def test_solve_time_table_pools_the_steps_of_every_pair():
    a = ("a", _Run([1, 1, 1, 1], [10] * 4, capped=1), _Run([2, 2], [5, 5]))
    b = ("b", _Run([3, 3], [30, 30]), _Run([1, 1, 1, 1], [5] * 4))
    rows = solve_time_table([a, b])
    assert len(rows) == 2 + 3
    cells = [c.strip() for c in rows[2].split("|")[1:-1]]
    assert cells[:5] == ["a", "4 / 2", "1.00 / 1.00", "2.00 / 2.00", "0.50× / 0.50×"]
    pooled = [c.strip() for c in rows[4].split("|")[1:-1]]
    # with: 1,1,1,1,3,3 (median 1, p95 3); without: 2,2,1,1,1,1 (median 1, p95 2)
    assert pooled[:5] == ["**pooled**", "6 / 6", "1.00 / 3.00", "1.00 / 2.00", "1.00× / 1.50×"]
    assert pooled[5:] == ["10 / 30", "5 / 5", "16.7 % / 0.0 %"]
    assert cells[7] == "25.0 % / 0.0 %"
