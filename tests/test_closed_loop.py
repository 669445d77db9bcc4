"""End-to-end: the small scenario docks; the controller's fallbacks never apply a bad command."""
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from autoberth import sim
from autoberth.metrics import compute_metrics
from autoberth.mpc import Controller
from autoberth.scenario import load_scenario
from autoberth.solvers import make_solver
from autoberth.solvers.base import SolveOutcome

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"


@pytest.fixture(scope="module")
def small():
    return load_scenario(SCENARIOS / "small.toml")


@pytest.fixture(scope="module")
def small_run(small):
    return sim.run(small, "panoc")


def test_small_scenario_docks_within_tolerances(small, small_run):
    m = compute_metrics(small_run)
    assert m["docked"] and m["reason"] == "docked"
    assert m["final_position_error_m"] <= small.goal.position_tolerance
    assert m["final_heading_error_deg"] <= np.rad2deg(small.goal.heading_tolerance)
    assert not m["collision"] and m["min_clearance_m"] > 0
    assert m["time_to_dock_s"] <= small.goal.time_limit
    assert m["solver_failures"] == 0


def test_applied_commands_respect_the_vessel_bounds(small, small_run):
    nu = small_run.nu[:-1]
    v = small.vessel
    assert np.all(np.isfinite(nu))
    assert np.all(nu >= v.nu_min - 1e-9) and np.all(nu <= v.nu_max + 1e-9)
    assert np.all(small_run.nu[-1] == 0)


def test_trajectory_starts_at_the_start_pose(small, small_run):
    assert np.allclose(small_run.eta[0], small.start)
    assert small_run.t[0] == 0.0 and np.allclose(np.diff(small_run.t), small_run.dt)


class _Faulty:
    """Wraps a solver and injects one kind of fault on chosen steps."""

    def __init__(self, inner, fault: str, steps):
        self.inner, self.fault, self.steps, self.k = inner, fault, set(steps), 0
        self.name = f"faulty-{fault}"

    def solve(self, p, nu_warm):
        k, self.k = self.k, self.k + 1
        out = self.inner.solve(p, nu_warm)
        if k not in self.steps:
            return out
        if self.fault == "nan":
            return SolveOutcome(nu=np.full_like(out.nu, np.nan), cost=np.nan, status="not_finite",
                                iterations=out.iterations, solve_ms=out.solve_ms)
        if self.fault == "out_of_bounds":
            return SolveOutcome(nu=out.nu * 100.0, cost=out.cost, status="converged",
                                iterations=out.iterations, solve_ms=out.solve_ms)
        if self.fault == "raise":
            raise RuntimeError("injected")
        raise AssertionError(self.fault)


@pytest.mark.parametrize("fault", ["nan", "out_of_bounds", "raise"])
def test_injected_faults_fall_back_and_never_apply_a_bad_command(small, fault):
    ctrl = Controller(small, _Faulty(make_solver("panoc"), fault, steps=[0, 5, 6, 7]))
    eta, nu = np.array(small.start), np.zeros(3)
    from autoberth.plants import KinematicPlant

    plant = KinematicPlant(ctrl.config.sizes.dt)
    fallbacks = []
    for k in range(12):
        r = ctrl.step(eta, nu, k * ctrl.config.sizes.dt)
        assert np.all(np.isfinite(r.nu))
        assert np.all(r.nu >= small.vessel.nu_min) and np.all(r.nu <= small.vessel.nu_max)
        fallbacks.append(r.fallback)
        eta, nu = plant.step(eta, r.nu, ctrl.config.sizes.dt), r.nu
    # step 0 has no previous plan: controlled stop; steps 5-7 ride the shifted plan
    assert fallbacks[0] == "controlled_stop"
    assert fallbacks[5:8] == ["shifted_plan"] * 3
    assert ctrl.failures == 4
    assert ctrl.fallbacks["controlled_stop"] == 1 and ctrl.fallbacks["shifted_plan"] == 3


def test_controlled_stop_decelerates_within_limits(small):
    ctrl = Controller(small, make_solver("panoc"))
    nu = np.array([2.0, -0.4, 0.2])
    nxt = ctrl.controlled_stop(nu)
    dv = np.asarray(ctrl.config.stop_decel) * ctrl.config.sizes.dt
    assert np.all(np.abs(nxt) <= np.abs(nu))
    assert np.allclose(np.abs(nu) - np.abs(nxt), np.minimum(dv, np.abs(nu)))


def _path_heading(ctrl):
    return ctrl.tracker.heading_at(ctrl.s)


def test_a_boat_pointing_back_along_its_path_stops_and_turns_back(small):
    ctrl = Controller(small, make_solver("panoc"))
    lay = ctrl.layout
    back = np.array([*small.start[:2], _path_heading(ctrl) + np.radians(150)])
    p = ctrl.parameters(back, np.zeros(3), 1.0)
    assert ctrl.turning == -1  # 150 degrees to port of the path: the short way is to starboard
    assert ctrl.log[-1]["event"] == "turn_back" and ctrl.log[-1]["t"] == 1.0
    assert np.allclose(p[lay["eta_f"]], [*back[:2], back[2] - np.pi / 2])  # turn on the spot
    assert np.allclose(p[lay["nu_ref"]], 0.0)
    # still turning at 40 degrees off; done at 20
    ctrl.parameters([*back[:2], _path_heading(ctrl) + np.radians(40)], np.zeros(3), 2.0)
    assert ctrl.turning == -1
    ctrl.parameters([*back[:2], _path_heading(ctrl) + np.radians(20)], np.zeros(3), 3.0)
    assert ctrl.turning == 0 and ctrl.log[-1]["event"] == "turned_back"
    assert ctrl.turn_backs == 1


def test_no_turn_back_below_the_threshold_or_in_the_final_approach(small):
    ctrl = Controller(small, make_solver("panoc"))
    ctrl.parameters([*small.start[:2], _path_heading(ctrl) - np.radians(110)], np.zeros(3), 0.0)
    assert ctrl.turning == 0 and not ctrl.log
    # at the berth the boat turns to the berth heading, whatever the path's last leg says
    goal = np.asarray(small.goal.pose, float)
    ctrl.parameters(goal + [0, 0, np.pi], np.zeros(3), 1.0)
    assert ctrl.turning == 0 and not ctrl.log


def test_started_the_wrong_way_round_it_turns_back_then_docks(small):
    ctrl = Controller(small, make_solver("panoc"))
    sc = replace(small, start=(*small.start[:2], _path_heading(ctrl) + np.radians(170)))
    run = sim.run(sc, "panoc")
    m = compute_metrics(run)
    assert m["docked"] and not m["collision"], m["reason"]
    kinds = [e["event"] for e in run.events]
    assert kinds.index("turn_back") < kinds.index("turned_back")
    astern = float(np.sum(np.maximum(-run.nu[:-1, 0], 0.0)) * run.dt)
    assert astern < 5.0  # it turned round instead of backing all the way


def test_a_turn_back_that_cannot_finish_is_given_up_and_not_retried_at_once(small):
    ctrl = Controller(small, make_solver("panoc"))
    back = [*small.start[:2], _path_heading(ctrl) + np.pi * 0.9]
    ctrl.parameters(back, np.zeros(3), 10.0)
    assert ctrl.turning
    ctrl.parameters(back, np.zeros(3), 69.0)
    assert ctrl.turning  # 59 s: still trying
    ctrl.parameters(back, np.zeros(3), 70.0)
    assert not ctrl.turning and "gave up after 60 s" in ctrl.log[-1]["detail"]
    ctrl.parameters(back, np.zeros(3), 100.0)
    assert not ctrl.turning  # the same turn is not retried straight away
    ctrl.parameters(back, np.zeros(3), 130.0)
    assert ctrl.turning and ctrl.turn_backs == 2
