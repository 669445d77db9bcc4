"""Run outputs: trajectory.csv, metrics.json, run.png, run.gif (docs/scenario-format.md)."""
from __future__ import annotations

import csv
import json
import math

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from autoberth import geometry
from autoberth.outputs import write_outputs
from autoberth.outputs.metrics import CONTRACT_KEYS, compute_metrics, trajectory_rows
from autoberth.outputs.plot import animate_run, plot_map, plot_run
from autoberth.scenario import Goal, Harbor, Scenario, Traffic, Vessel
from autoberth.sim import RunResult

L, B = 12.5, 3.9
DT = 0.5
T_END = 30.0
BOUNDARY = ((0.0, 0.0), (100.0, 0.0), (100.0, 50.0), (0.0, 50.0))
OBSTACLE = ((30.0, 30.0), (40.0, 30.0), (40.0, 36.0), (30.0, 36.0))
# Directly above the boat and sinking towards it: centre (10 + t, 45 - 0.5 t), boat (10 + t, 20).
TRAFFIC = Traffic(center=(10.0, 45.0), velocity=(1.0, -0.5), semi_axes=(4.0, 2.0), heading=0.0)
# The final pose is (40, 20, 0): the goal is 0.1 m (a 3-4-5 triangle) and 2 degrees away,
# the heading given as 358 degrees so the error is only right if it is wrapped.
GOAL_POSE = (40.06, 20.08, math.radians(358.0))


def make_run(y: float = 20.0, traffic: bool = True, docked: bool = True,
             rows: int | None = None) -> RunResult:
    """A straight run at 1 m/s along +x from (10, y) for 30 s, sampled every 0.5 s."""
    scenario = Scenario(
        name="synthetic-straight",
        harbor=Harbor(boundary=BOUNDARY, obstacles=(OBSTACLE,), safety_margin=0.5),
        start=(10.0, y, 0.0),
        goal=Goal(pose=GOAL_POSE, position_tolerance=0.25,
                  heading_tolerance=math.radians(3.0), time_limit=60.0),
        vessel=Vessel(length=L, beam=B),
        traffic=(TRAFFIC,) if traffic else (),
    )
    t = np.arange(0.0, T_END + DT / 2, DT)
    if rows is not None:
        t = t[:rows]
    k = len(t)
    eta = np.stack([10.0 + t, np.full(k, y), np.zeros(k)], axis=1)
    nu = np.zeros((k, 3))
    nu[:-1, 0] = 1.0  # the last row repeats zeros
    rng = np.random.default_rng(0)
    solve_ms = rng.uniform(2.0, 9.0, size=k - 1)
    status = ["converged"] * (k - 1)
    if k > 3:
        status[3] = "max_iterations"
    n = 10
    predictions = [
        np.stack([eta[i, 0] + DT * np.arange(n + 1), np.full(n + 1, y), np.zeros(n + 1)], axis=1)
        for i in range(k - 1)
    ]
    radius = geometry.hull_radius(L, B) + 0.5
    return RunResult(
        scenario=scenario,
        solver="panoc",
        plant="kinematic",
        dt=DT,
        t=t,
        eta=eta,
        nu=nu,
        solve_ms=solve_ms,
        solver_status=status,
        solver_failures=status.count("max_iterations"),
        fallbacks={"shifted_plan": 1, "controlled_stop": 0},
        docked=docked,
        path=np.array([[10.0, y], [25.0, y], [40.0, y]]),
        padded_obstacles=[geometry.pad_convex(np.array(OBSTACLE), radius)],
        padded_boundary=geometry.pad_convex(np.array(BOUNDARY), -radius),
        predictions=predictions,
        reason="docked" if docked else "time limit",
    )


def _strict_load(path):
    def refuse(name):
        raise AssertionError(f"metrics.json contains {name}")

    return json.loads(path.read_text(encoding="utf-8"), parse_constant=refuse)


def _assert_plain(value, where="metrics"):
    """Only plain JSON types, exactly (np.float64 subclasses float, so check type identity)."""
    if isinstance(value, dict):
        for k, v in value.items():
            assert type(k) is str, where
            _assert_plain(v, f"{where}.{k}")
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _assert_plain(v, f"{where}[{i}]")
    else:
        assert type(value) in (bool, int, float, str, type(None)), (where, type(value))
        if type(value) is float:
            assert math.isfinite(value), where


# ---------------------------------------------------------------------------------------------
# trajectory.csv


def test_trajectory_csv(tmp_path):
    run = make_run()
    write_outputs(run, tmp_path / "out")
    with open(tmp_path / "out" / "trajectory.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert rows[0] == ["t", "x", "y", "psi", "u", "v", "r"]
    assert len(rows) - 1 == len(run.t) == 61
    first = [float(x) for x in rows[1]]
    assert first == pytest.approx([0.0, 10.0, 20.0, 0.0, 1.0, 0.0, 0.0])
    last = [float(x) for x in rows[-1]]
    assert last == pytest.approx([30.0, 40.0, 20.0, 0.0, 0.0, 0.0, 0.0])
    assert len(list(trajectory_rows(run))) == len(run.t)


def test_trajectory_psi_in_radians(tmp_path):
    run = make_run()
    run.eta[:, 2] = 0.5  # rad
    write_outputs(run, tmp_path)
    with open(tmp_path / "trajectory.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert float(rows[0]["psi"]) == pytest.approx(0.5)


# ---------------------------------------------------------------------------------------------
# metrics


def test_metrics_keys_and_types():
    m = compute_metrics(make_run())
    assert list(m)[: len(CONTRACT_KEYS)] == list(CONTRACT_KEYS)
    extras = {"reason", "fallbacks", "planned_path_length_m", "min_clearance_per_vessel_m",
              "max_abs_nu", "max_abs_accel"}
    assert extras <= set(m)
    _assert_plain(m)
    assert m["scenario"] == "synthetic-straight"
    assert (m["solver"], m["plant"]) == ("panoc", "kinematic")
    assert type(m["docked"]) is bool and type(m["collision"]) is bool
    assert set(m["solve_ms"]) == {"median", "p95", "max", "p99", "over_5ms"}  # the contract's three, and more
    assert type(m["solver_failures"]) is int and m["solver_failures"] == 1
    assert type(m["steps"]) is int and m["steps"] == 60
    assert m["fallbacks"] == {"shifted_plan": 1, "controlled_stop": 0}
    assert m["reason"] == "docked"


def test_metric_values():
    run = make_run()
    m = compute_metrics(run)
    assert m["final_position_error_m"] == pytest.approx(0.1, abs=1e-9)
    assert m["final_heading_error_deg"] == pytest.approx(2.0, abs=1e-9)
    assert m["time_to_dock_s"] == pytest.approx(30.0)
    assert m["path_length_m"] == pytest.approx(30.0)
    assert m["planned_path_length_m"] == pytest.approx(30.0)
    assert m["solve_ms"]["median"] == pytest.approx(float(np.median(run.solve_ms)))
    assert m["solve_ms"]["p95"] == pytest.approx(float(np.percentile(run.solve_ms, 95)))
    assert m["solve_ms"]["max"] == pytest.approx(float(np.max(run.solve_ms)))
    assert m["solve_ms"]["p99"] == pytest.approx(float(np.percentile(run.solve_ms, 99)))
    assert m["solve_ms"]["over_5ms"] == int(np.sum(np.asarray(run.solve_ms) > 5.0))
    assert m["max_abs_nu"] == pytest.approx([1.0, 0.0, 0.0])
    # The conventional zero last row is not an applied stop, so the acceleration stays 0.
    assert m["max_abs_accel"] == pytest.approx([0.0, 0.0, 0.0])
    # The closest thing is the boundary behind the stern at the start: 10 - L/2.
    assert m["min_clearance_m"] == pytest.approx(10.0 - L / 2)
    assert m["collision"] is False


def test_heading_error_wraps_both_ways():
    run = make_run()
    run.eta[-1, 2] = math.radians(-179.0)
    g = run.scenario.goal
    run.scenario = Scenario(**{**run.scenario.__dict__,
                               "goal": Goal(pose=(*g.pose[:2], math.radians(179.0)))})
    assert compute_metrics(run)["final_heading_error_deg"] == pytest.approx(2.0)


def test_acceleration_from_applied_nu():
    run = make_run()
    run.nu[:5, 0] = [0.0, 0.25, 0.5, 0.75, 1.0]  # 0.5 m/s^2 at dt = 0.5 s
    run.nu[10, 2] = 0.1  # a yaw-rate blip: 0.2 rad/s^2 up and down
    m = compute_metrics(run)
    assert m["max_abs_accel"] == pytest.approx([0.5, 0.0, 0.2])
    assert m["max_abs_nu"] == pytest.approx([1.0, 0.0, 0.1])


def test_not_docked_has_no_time_to_dock():
    m = compute_metrics(make_run(docked=False))
    assert m["docked"] is False
    assert m["time_to_dock_s"] is None
    assert m["reason"] == "time limit"


def test_collision_through_obstacle():
    # y = 33: the hull (y 31.05..34.95) runs through the obstacle (x 30..40, y 30..36).
    m = compute_metrics(make_run(y=33.0, traffic=False))
    assert m["collision"] is True
    assert m["min_clearance_m"] <= 0.0
    # Fully inside in y, the shallowest way out is up or down: min(34.95 - 30, 36 - 31.05).
    assert m["min_clearance_m"] == pytest.approx(-(36.0 - (33.0 - B / 2)))


def test_no_collision_when_clear():
    m = compute_metrics(make_run(traffic=False))
    assert m["collision"] is False
    assert m["min_clearance_m"] > 0.0
    assert m["min_clearance_per_vessel_m"] == []


def test_min_clearance_per_vessel_hand_computation():
    # The ellipse stays centred over the boat and sinks 0.5 m/s; the gap is smallest at the end,
    # from the ellipse's lowest point (a vertex of the polygon) to the hull's top edge.
    m = compute_metrics(make_run())
    centre_y_end = 45.0 - 0.5 * T_END
    expected = (centre_y_end - TRAFFIC.semi_axes[1]) - (20.0 + B / 2)
    assert expected == pytest.approx(6.05)
    assert m["min_clearance_per_vessel_m"] == pytest.approx([expected], abs=1e-9)


def test_traffic_contact_counts_as_collision():
    run = make_run()
    # Move the vessel so that it ends on top of the boat.
    sc = run.scenario
    run.scenario = Scenario(**{**sc.__dict__, "traffic": (
        Traffic(center=(10.0, 35.0), velocity=(1.0, -0.5), semi_axes=(4.0, 2.0), heading=0.0),)})
    m = compute_metrics(run)
    assert m["min_clearance_per_vessel_m"][0] < 0.0
    assert m["collision"] is True
    assert m["min_clearance_m"] <= m["min_clearance_per_vessel_m"][0]


def test_no_steps_gives_nulls_not_nan(tmp_path):
    run = make_run(rows=1)
    assert len(run.solve_ms) == 0
    m = write_outputs(run, tmp_path)
    assert m["steps"] == 0
    assert m["solve_ms"] == {"median": None, "p95": None, "p99": None, "max": None, "over_5ms": 0}
    assert m["path_length_m"] == 0.0
    _assert_plain(m)
    assert _strict_load(tmp_path / "metrics.json") == m


# ---------------------------------------------------------------------------------------------
# files and figures


def test_write_outputs_files(tmp_path):
    out = tmp_path / "nested" / "dir"
    m = write_outputs(make_run(), out, animate=True)
    assert {p.name for p in out.iterdir()} == {"trajectory.csv", "metrics.json", "run.png",
                                                "run.gif", "events.csv"}
    assert (out / "events.csv").read_text().splitlines()[0] == "t,event,detail"
    text = (out / "metrics.json").read_text()
    assert "NaN" not in text and "Infinity" not in text
    assert _strict_load(out / "metrics.json") == m

    png = (out / "run.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    gif = (out / "run.gif").read_bytes()
    assert gif[:6] in (b"GIF89a", b"GIF87a") and 10_000 < len(gif) < 5_000_000
    with Image.open(out / "run.gif") as im:
        assert im.n_frames > 10
    assert plt.get_fignums() == []  # nothing left open in pyplot


def test_no_gif_without_animate(tmp_path):
    write_outputs(make_run(), tmp_path)
    assert not (tmp_path / "run.gif").exists()
    assert (tmp_path / "run.png").stat().st_size > 20_000


def test_animate_subsamples_frames(tmp_path):
    run = make_run()
    run.predictions = []  # predictions are optional
    animate_run(run, tmp_path / "a.gif", fps=5, max_frames=12)
    with Image.open(tmp_path / "a.gif") as im:
        assert im.n_frames <= 12


def test_plot_functions_return_their_objects():
    run = make_run()
    fig = plot_run(run)
    assert isinstance(fig, Figure)
    assert len(fig.axes) == 3
    assert "synthetic-straight" in fig.axes[0].get_title()

    fig2, ax = plt.subplots()
    assert plot_map(ax, run.scenario, run.padded_obstacles, run.padded_boundary) is ax
    assert plot_map(ax, run.scenario) is ax
    assert ax.get_aspect() == 1.0


def test_transit_speed_counts_open_water_transit_steps_only():
    """Issue 23, item 6: the mean speed over ground in ``transit`` mode with the hull >= 3 m from
    everything. The synthetic run sails at 1 m/s along y = 26, which passes the obstacle's side
    (y = 30) 2.05 m from the hull, and the first 10 steps are labelled ``staging``."""
    import dataclasses

    from autoberth.outputs.metrics import TRANSIT_CLEARANCE, clearance_series

    run = make_run(y=26.0, traffic=False)
    steps = len(run.solve_ms)
    run = dataclasses.replace(run, modes=["staging"] * 10 + ["transit"] * (steps - 10))
    total, _ = clearance_series(run)
    m = compute_metrics(run)
    open_rows = [k for k in range(10, steps) if total[k] >= TRANSIT_CLEARANCE]
    assert 0 < len(open_rows) < steps - 10  # abeam of the obstacle: those transit rows do not count
    assert m["transit_time_s"] == pytest.approx(len(open_rows) * DT)
    assert m["transit_speed_mps"] == pytest.approx(1.0)  # every counted row sails at 1 m/s
    assert m["transit_speed_ratio"] == pytest.approx(1.0 / run.scenario.harbor.speed_limit)
    # a run that never leaves staging has no transit speed
    still = compute_metrics(dataclasses.replace(run, modes=["staging"] * steps))
    assert still["transit_speed_mps"] is None and still["transit_time_s"] == 0.0
