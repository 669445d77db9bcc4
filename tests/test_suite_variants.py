"""The suite's own variants: random starts clear of obstacles that events add later (and of the
traffic at t = 0), kinematic variants of a file with weather run calm, and progress lines on a
stderr that is not a terminal."""
from __future__ import annotations

import re
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import pytest

from autoberth import geometry, load_scenario, suite
from autoberth.scenario import Environment, Event, Traffic
from autoberth.suite import berths

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "scenarios" / "small.toml"
APPEARS = ROOT / "scenarios" / "traffic" / "obstacle-appears.toml"

# Most of the fairway west of the moles, taken by an obstacle 1 s into the run: a start drawn
# without looking at the events lands in it about every other draw.
BIG = ((20.0, 10.0), (95.0, 10.0), (95.0, 100.0), (20.0, 100.0))


def _appears_big():
    sc = load_scenario(APPEARS)
    return replace(sc, events=(Event(at=1.0, kind="add_obstacle", polygon=BIG, name="big"),))


def _event_gaps(sc, pose) -> list[float]:
    hull = geometry.hull_polygon(pose, sc.vessel.length, sc.vessel.beam)
    from shapely.geometry import Polygon
    return [geometry.signed_distance(hull, Polygon(e.polygon)) for e in sc.events
            if e.kind == "add_obstacle"]


def test_random_variants_keep_the_margin_from_obstacles_that_events_add():
    sc = _appears_big()
    variants = suite.random_variants(sc, 0, 12, seed=4)
    assert len(variants) == 12
    for v in variants:
        assert v.events == sc.events  # the event stays: only the start avoids it
        assert min(_event_gaps(sc, v.start)) >= sc.harbor.safety_margin, v.start


def test_the_event_check_only_rejects_more_draws():
    """Variant k is the first clear draw of its own generator: where the start drawn without the
    event is clear of it too, the start is the same (so files without add_obstacle events keep
    their variants)."""
    sc = _appears_big()
    with_event = suite.random_variants(sc, 1, 8, seed=2)
    without = suite.random_variants(replace(sc, events=()), 1, 8, seed=2)
    same = [min(_event_gaps(sc, b.start)) >= sc.harbor.safety_margin for b in without]
    assert 0 < sum(same) < len(same)  # the test means something: some draws were in the way
    for a, b, clear in zip(with_event, without, same):
        assert (a.start == b.start) == clear


def test_random_starts_keep_their_clearance_from_event_obstacles_and_traffic():
    sc = _appears_big()
    boat = Traffic(center=(180.0, 55.0), velocity=(0.0, 0.0), semi_axes=(25.0, 12.0), heading=0.0)
    sc = replace(sc, start=(10.0, 55.0, 0.0), traffic=(boat,))
    starts = berths.random_starts(sc, 10, seed=3, clearance=3.0)
    assert len(starts) == 10
    for pose in starts:
        assert min(_event_gaps(sc, pose)) >= 3.0 - 1e-9, pose
        hull = geometry.hull_polygon(pose, sc.vessel.length, sc.vessel.beam)
        assert geometry.signed_distance(hull, geometry.traffic_ellipse(boat, 0.0)) >= 3.0 - 1e-9


def _small_with_wind(tmp_path) -> Path:
    text = SMALL.read_text() + "\n[environment]\nwind = [6.0, 45.0]\ncurrent = [0.1, 0.0]\n"
    f = tmp_path / "windy.toml"
    f.write_text(text.replace('name = "small"', 'name = "windy"'))
    return f


def test_kinematic_variants_of_a_file_with_weather_run_calm(tmp_path):
    sc = load_scenario(_small_with_wind(tmp_path))
    assert not sc.environment.calm
    tasks = suite.make_tasks([sc], tmp_path / "o", random=2, seed=1)
    assert tasks[0].scenario.environment == sc.environment  # the file's own run: the file's
    assert all(t.scenario.environment is None for t in tasks[1:])
    row = suite.run_one(tasks[1])
    assert row["status"] == "ok", row["failure"]
    assert row["weather"] == suite.CALM_ON_KINEMATIC
    assert row["wind_speed_mps"] == 0.0 and row["current_mps"] == 0.0
    own = suite.failed_row(tasks[0], "x")
    assert own["weather"] == "file"
    # on a plant that models the weather nothing is dropped
    wet = suite.make_tasks([sc], tmp_path / "d", random=1, seed=1, plant="dynamic")
    assert [suite.failed_row(t, "x")["weather"] for t in wet] == ["file", "random"]
    plain = suite.make_tasks([load_scenario(SMALL)], tmp_path / "p", random=1, seed=1)
    assert [suite.failed_row(t, "x")["weather"] for t in plain] == ["calm", "calm"]


_PROGRESS = re.compile(r"^\[(\d+)/(\d+)\] (\S+): (docked in \d+\.\d s|failed: .+)$")


def test_progress_is_one_line_per_run_when_stderr_is_not_a_terminal(tmp_path, capsys):
    sc = load_scenario(SMALL)
    brief = replace(sc, name="brief", goal=replace(sc.goal, time_limit=5.0))
    tasks = suite.make_tasks([sc, brief], tmp_path, random=0)
    rows = suite.run_tasks(tasks, workers=1, progress=True)
    lines = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(lines) == 2, lines
    parsed = [_PROGRESS.match(ln) for ln in lines]
    assert all(parsed), lines
    assert [m.group(1, 2) for m in parsed] == [("1", "2"), ("2", "2")]
    by_run = {m.group(3): m.group(4) for m in parsed}
    assert by_run["small"] == f"docked in {rows[0]['time_to_dock_s']:.1f} s"
    assert by_run["brief"] == "failed: not docked: time limit"
    suite.run_tasks(tasks[:1], workers=1)  # progress off: nothing
    assert capsys.readouterr().err == ""


def test_the_command_prints_progress_to_a_pipe(tmp_path):
    r = subprocess.run([sys.executable, "-m", "autoberth.cli", "suite", str(SMALL), "--workers", "1",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and _PROGRESS.match(lines[0]), r.stderr
    assert lines[0].startswith("[1/1] small: docked in ")


@pytest.mark.parametrize("env", [None, Environment(), Environment(seed=3)])
def test_a_calm_file_is_calm(env, tmp_path):
    sc = replace(load_scenario(SMALL), environment=env)
    tasks = suite.make_tasks([sc], tmp_path, random=1, seed=0)
    assert [suite.failed_row(t, "x")["weather"] for t in tasks] == ["calm", "calm"]
