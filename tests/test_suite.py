"""`autoberth suite`: collecting scenarios, random variants, failed runs as rows, local = Dask,
the command line and the HTML report (rendered by headless Chromium)."""
import csv
import html
import json
import math
import re
import shutil
import socket
import subprocess
import sys
import time
from dataclasses import replace
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest

from autoberth import geometry, load_scenario, suite
from autoberth.solvers.base import SolveOutcome
from autoberth.suite.report import REPORT_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
SMALL = ROOT / "scenarios" / "small.toml"
SMALL_BUSY = ROOT / "scenarios" / "busy" / "small.toml"

# The berth sits in a pocket closed by two piers and the boundary: no path (PlanningError).
ENCLOSED = ("name='enclosed'\n[harbor]\nboundary=[[0,0],[120,0],[120,80],[0,80]]\n"
            "obstacles=[[[60,30],[64,30],[64,80],[60,80]], [[60,26],[120,26],[120,30],[60,30]]]\n"
            "[start]\npose=[20,20,0]\n[goal]\npose=[90,55,0]\n")
BROKEN = "name = 'broken'\n[harbor\n"


def autoberth(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "autoberth.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def _short(tmp: Path) -> Path:
    """small.toml with a 5 s time limit: it runs, draws its picture and does not dock."""
    text = SMALL.read_text().replace('name = "small"', 'name = "short"').replace(
        "time_limit = 200.0", "time_limit = 5.0")
    assert "time_limit = 5.0" in text
    f = tmp / "short.toml"
    f.write_text(text)
    return f


def _extras(tmp: Path) -> Path:
    """A folder: a scenario that does not dock, one with no path, one that does not load."""
    extra = tmp / "extra"
    (extra / "deeper").mkdir(parents=True)
    _short(extra / "deeper")
    (extra / "enclosed.toml").write_text(ENCLOSED)
    (extra / "broken.toml").write_text(BROKEN)
    return extra


def _without_timing(rows):
    return [{k: v for k, v in r.items() if k not in suite.TIMING_COLUMNS} for r in rows]


@pytest.fixture(scope="module")
def suite_inputs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("inputs")
    scenarios, errors = suite.collect([SMALL, SMALL_BUSY, _extras(tmp)])
    return scenarios, errors


@pytest.fixture(scope="module")
def local_suite(suite_inputs, tmp_path_factory):
    """small + small-busy + the extras, one random variant each, on 2 local workers."""
    scenarios, errors = suite_inputs
    out = tmp_path_factory.mktemp("local")
    result = suite.run_suite(scenarios, out, errors=errors, random=1, seed=7, workers=2)
    return result, out


# ---------------------------------------------------------------------------------------------
# collect


def test_collect_recurses_into_folders_in_sorted_order(tmp_path):
    for rel, name in (("b.toml", "b"), ("a/z.toml", "az"), ("a/deep/y.toml", "ay"), ("a/notes.txt", None)):
        f = tmp_path / rel
        f.parent.mkdir(parents=True, exist_ok=True)
        f.write_text(SMALL.read_text().replace('name = "small"', f'name = "{name}"') if name else "hi")
    scenarios, errors = suite.collect([tmp_path, SMALL, tmp_path / "b.toml"])
    assert errors == []
    # sorted paths (a/deep/y before a/z before b), then the file; b.toml named twice runs once
    assert [s.name for s in scenarios] == ["ay", "az", "b", "small"]


def test_a_broken_file_is_an_error_row_and_the_good_ones_run(local_suite, suite_inputs):
    scenarios, errors = suite_inputs
    assert [s.name for s in scenarios] == ["small", "small-busy", "short", "enclosed"]  # deeper/ < e
    assert len(errors) == 1 and errors[0][0].endswith("broken.toml")
    assert "broken.toml: invalid TOML" in errors[0][1] and "\n" not in errors[0][1]
    result, _ = local_suite
    error_rows = [r for r in result.rows if r["status"] == "error"]
    assert len(error_rows) == 1 and error_rows[0]["failure"] == errors[0][1]
    assert result.rows[-1] is error_rows[0]  # after the runs
    assert [r["run"] for r in result.rows if r["run"].startswith("small")] == [
        "small", "small-r1", "small-busy", "small-busy-r1"]
    assert all(r["status"] == "ok" for r in result.rows if r["run"].startswith("small"))
    assert result.summary["scenario_errors"] == 1 and result.summary["runs"] == 8


def test_an_empty_folder_or_no_scenario_is_a_clear_error(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(suite.SuiteError, match=r"empty: no \*\.toml scenario files in this folder"):
        suite.collect([SMALL, tmp_path / "empty"])
    (tmp_path / "broken.toml").write_text(BROKEN)
    with pytest.raises(suite.SuiteError, match=r"broken\.toml: invalid TOML"):
        suite.collect([tmp_path / "broken.toml"])
    with pytest.raises(suite.SuiteError, match="no scenario files given"):
        suite.collect([])


# ---------------------------------------------------------------------------------------------
# random variants


def _clear_of_everything(sc) -> bool:
    hull = geometry.hull_polygon(sc.start, sc.vessel.length, sc.vessel.beam)
    m = sc.harbor.safety_margin
    return (geometry.boundary_clearance(hull, sc.harbor.boundary) >= m
            and all(g >= m for g in geometry.obstacle_clearances(hull, sc.harbor))
            and all(geometry.signed_distance(hull, geometry.traffic_ellipse(t, 0.0)) >= m
                    for t in sc.traffic))


def test_random_variants_are_reproducible_and_every_start_is_clear():
    sc = load_scenario(ROOT / "scenarios" / "busy" / "krossholmen.toml")  # obstacles and traffic
    a = suite.random_variants(sc, 3, 6, seed=1)
    assert [v.name for v in a] == [f"krossholmen-busy-r{k}" for k in range(1, 7)]
    assert [v.start for v in a] == [v.start for v in suite.random_variants(sc, 3, 6, seed=1)]
    assert [v.start for v in a[:2]] == [v.start for v in suite.random_variants(sc, 3, 2, seed=1)]
    for other in (suite.random_variants(sc, 3, 6, seed=2), suite.random_variants(sc, 4, 6, seed=1)):
        assert all(x.start != y.start for x, y in zip(a, other))
    assert len({v.start for v in a}) == 6
    for v in a:
        assert _clear_of_everything(v), v.start
        assert (v.harbor, v.traffic, v.events) == (sc.harbor, sc.traffic, sc.events)
        assert replace(v.goal, time_limit=sc.goal.time_limit) == sc.goal
        assert -math.pi <= v.start[2] < math.pi
    # a harbor with little free water: still only clear poses (many draws are rejected)
    crowded = load_scenario(ROOT / "scenarios" / "narrow-passage.toml")
    assert all(_clear_of_everything(v) for v in suite.random_variants(crowded, 0, 10, seed=5))


def test_a_variant_farther_from_the_berth_gets_a_longer_time_limit():
    from autoberth.control.mpc import plan_route

    sc = load_scenario(ROOT / "scenarios" / "shapes" / "t-pier.toml")

    def length(s):
        return plan_route(s, s.harbor, s.start).tracker.length

    base = length(sc)
    for v in suite.random_variants(sc, 0, 6, seed=1):
        ratio = length(v) / base
        assert v.goal.time_limit == pytest.approx(sc.goal.time_limit * max(ratio, 1.0))
        assert replace(v.goal, time_limit=sc.goal.time_limit) == sc.goal  # nothing else changes
    far = replace(sc, start=(94.5, 12.85, 0.22))
    assert suite._scaled_time_limit(sc, far).goal.time_limit > 1.5 * sc.goal.time_limit
    assert suite._scaled_time_limit(sc, sc).goal.time_limit == sc.goal.time_limit


def test_on_a_plant_with_weather_the_variants_get_random_wind_and_current(tmp_path):
    sc = load_scenario(ROOT / "scenarios" / "busy" / "krossholmen.toml")
    calm = suite.random_variants(sc, 2, 5, seed=3)
    wet = suite.random_variants(sc, 2, 5, seed=3, weather=True)
    assert [v.start for v in wet] == [v.start for v in calm]  # the weather has its own generator
    assert all(v.environment is None for v in calm)
    envs = [v.environment for v in wet]
    assert envs == [v.environment for v in suite.random_variants(sc, 2, 5, seed=3, weather=True)]
    assert len({e.wind for e in envs}) == 5 and len({e.seed for e in envs}) == 5
    for e in envs:
        assert 0 <= e.wind[0] <= suite.WIND_MAX and 0 <= e.wind[1] < 2 * math.pi and e.gusts
        assert math.hypot(*e.current) <= suite.CURRENT_MAX + 1e-12
    tasks = suite.make_tasks([sc], tmp_path, random=2, seed=3, plant="dynamic")
    assert [t.plant for t in tasks] == ["dynamic"] * 3
    assert tasks[0].scenario.environment == sc.environment  # the file's own run: the file's weather
    assert tasks[1].scenario.environment == suite.random_weather(3, 0, 1)
    with pytest.raises(suite.SuiteError, match="plant: must be one of kinematic, dynamic, can, got 'boat'"):
        suite.make_tasks([sc], tmp_path, plant="boat")


def test_a_dynamic_suite_docks_in_its_random_weather(tmp_path):
    sc = load_scenario(SMALL)
    result = suite.run_suite([sc], tmp_path, random=1, seed=2, workers=1, plant="dynamic")
    assert [r["status"] for r in result.rows] == ["ok", "ok"], [r["failure"] for r in result.rows]
    variant = result.rows[1]
    env = result.tasks[1].scenario.environment
    assert variant["plant"] == "dynamic" and variant["wind_speed_mps"] == pytest.approx(env.wind[0])
    assert variant["wind_speed_mps"] > 0 and variant["current_mps"] == pytest.approx(math.hypot(*env.current))
    m = json.loads((tmp_path / "runs" / "small-r1" / "metrics.json").read_text())
    assert m["plant"] == "dynamic" and m["environment"]["wind_speed_mps"] == pytest.approx(env.wind[0])


def test_the_tasks_carry_the_variants_in_order(tmp_path):
    sc = load_scenario(SMALL)
    tasks = suite.make_tasks([sc, sc], tmp_path, random=2, seed=9)
    assert [t.run for t in tasks] == ["small", "small-r1", "small-r2", "small-2", "small-r1-2", "small-r2-2"]
    assert [t.seed for t in tasks] == [None, 9, 9, None, 9, 9]
    assert tasks[0].scenario.start == sc.start
    assert tasks[1].scenario.start == suite.random_variants(sc, 0, 1, 9)[0].start
    assert tasks[4].scenario.start == suite.random_variants(sc, 1, 1, 9)[0].start
    assert tasks[1].scenario.start != tasks[4].scenario.start  # the scenario index is in the seed
    assert all(Path(t.out_dir) == tmp_path.resolve() / "runs" / t.run for t in tasks)


# ---------------------------------------------------------------------------------------------
# one run, failures


def test_the_rows_of_a_suite(local_suite):
    result, out = local_suite
    rows = {r["run"]: r for r in result.rows}
    small = rows["small"]
    assert small["status"] == "ok" and small["failure"] == "" and small["docked"] is True
    assert small["source"] == str(SMALL) and small["seed"] is None and small["variant"] == 0
    m = json.loads((out / "runs" / "small" / "metrics.json").read_text())
    for key in ("final_position_error_m", "min_clearance_m", "steps", "reason", "replans"):
        assert small[key] == m[key]
    assert small["solve_ms_median"] == m["solve_ms"]["median"]
    assert small["solve_ms_p99"] == m["solve_ms"]["p99"] and small["solve_ms_over_5ms"] == m["solve_ms"]["over_5ms"]
    assert small["fallbacks_controlled_stop"] == m["fallbacks"]["controlled_stop"]
    assert small["events_count"] == len(m["events"]) and "events" not in small
    assert small["max_abs_accel_u"] == m["max_abs_accel"][0]
    assert sum(small[f"time_in_mode_s_{k}"] for k in suite._MODES) == pytest.approx(m["steps"] * 0.25)
    assert 0 < small["cross_track_rms_m"] <= small["cross_track_max_m"] < 5
    assert 0 < small["accel_rms_ms2"] <= small["accel_max_ms2"]
    assert small["accel_max_ms2"] >= max(m["max_abs_accel"][:2]) - 1e-12
    assert small["yaw_accel_max_rads2"] == pytest.approx(m["max_abs_accel"][2])
    assert 0 < small["score"] < 100
    variant = rows["small-r1"]
    assert variant["seed"] == 7 and variant["variant"] == 1
    assert (variant["start_x"], variant["start_y"]) != (small["start_x"], small["start_y"])
    for r in result.rows:
        if r["status"] != "error":
            assert (out / "runs" / r["run"]).is_dir()
    assert set(suite.TIMING_COLUMNS) <= set(suite.COLUMNS)


def test_a_run_that_raises_or_does_not_dock_is_a_failed_row(local_suite):
    result, out = local_suite
    rows = {r["run"]: r for r in result.rows}
    enclosed = rows["enclosed"]
    assert enclosed["status"] == "failed" and enclosed["reason"] == "error"
    assert enclosed["failure"].startswith("PlanningError: ") and "enclosed" in enclosed["failure"]
    assert "\n" not in enclosed["failure"] and enclosed["score"] == 0.0
    assert not (out / "runs" / "enclosed" / "run.png").exists()
    short = rows["short"]
    assert short["status"] == "failed" and short["failure"] == "not docked: time limit"
    assert short["docked"] is False and short["score"] == 0.0
    assert (out / "runs" / "short" / "run.png").is_file()
    assert result.summary["ok"] == sum(r["status"] == "ok" for r in result.rows)
    assert result.summary["success_rate"] == result.summary["ok"] / result.summary["runs"]
    assert {r["run"] for r in result.failed} >= {"enclosed", "short"}


class RaisingSolver:
    """A solver whose every solve raises (picklable: module level)."""

    name = "raising"

    def solve(self, p, nu_warm):
        raise RuntimeError("the solver fell over")


class HangingSolver:
    """A solver that hangs inside one solve, past any per-step clock check."""

    name = "hanging"

    def solve(self, p, nu_warm):
        time.sleep(120)
        return SolveOutcome(nu=nu_warm, cost=0.0, status="converged", iterations=0, solve_ms=0.0)


def _task(tmp_path, scenario, run, **kw):
    return suite.Task(index=kw.pop("index", 0), run=run, source=str(scenario.source), scenario=scenario,
                      variant=0, seed=None, out_dir=str(tmp_path / "runs" / run), **kw)


def test_exceptions_and_timeouts_inside_run_one_are_rows(tmp_path):
    small = load_scenario(SMALL)
    brief = replace(small, goal=replace(small.goal, time_limit=3.0))
    row = suite.run_one(_task(tmp_path, brief, "raising", solver=RaisingSolver()))
    assert row["status"] == "failed" and row["failure"] == "not docked: time limit"
    assert row["solver_failures"] == row["steps"] > 0  # every solve failed; the boat was stopped
    row = suite.run_one(_task(tmp_path, small, "unknown", solver="snopt"))
    assert row["status"] == "failed" and row["failure"].startswith("ValueError: unknown solver 'snopt'")
    row = suite.run_one(_task(tmp_path, small, "late", timeout=1e-6))
    assert row["status"] == "failed" and row["reason"] == "timeout"
    assert row["failure"] == "timeout after 1e-06 s"


def test_a_hung_run_is_killed_and_the_suite_goes_on(tmp_path, monkeypatch):
    monkeypatch.setattr(suite, "HARD_KILL_GRACE_S", 1.0)
    small = load_scenario(SMALL)
    tasks = [_task(tmp_path, small, "hung", index=0, solver=HangingSolver(), timeout=1.0),
             _task(tmp_path, small, "after", index=1)]
    t0 = time.perf_counter()
    rows = suite.run_tasks(tasks, workers=1)
    assert time.perf_counter() - t0 < 60
    assert [r["run"] for r in rows] == ["hung", "after"]
    assert rows[0]["status"] == "failed" and rows[0]["failure"] == "timeout after 1 s"
    assert rows[1]["status"] == "ok"  # on a fresh worker


def test_the_score():
    sc = load_scenario(SMALL)
    perfect = {"status": "ok", "docked": True, "collision": False, "final_position_error_m": 0.0,
               "final_heading_error_deg": 0.0, "time_to_dock_s": 0.0, "min_clearance_m": 2.0}
    assert suite.score(perfect, sc) == 100.0
    worst = dict(perfect, final_position_error_m=0.25, final_heading_error_deg=3.0,
                 time_to_dock_s=sc.goal.time_limit, min_clearance_m=1e-9)
    assert suite.score(worst, sc) == pytest.approx(0.0, abs=1e-5)
    half = dict(perfect, final_position_error_m=0.125)
    assert suite.score(half, sc) == pytest.approx(80.0)
    for bad in ({"docked": False}, {"collision": True}, {"status": "failed"}):
        assert suite.score(dict(perfect, **bad), sc) == 0.0


# ---------------------------------------------------------------------------------------------
# outputs


def test_the_suite_files(local_suite):
    result, out = local_suite
    with open(out / "suite.csv", newline="") as f:
        table = list(csv.reader(f))
    assert tuple(table[0]) == suite.COLUMNS
    assert [row[0] for row in table[1:]] == [r["run"] for r in result.rows]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["runs"] == 8 and summary["success_rate"] == result.summary["success_rate"]
    done = [r for r in result.rows if r.get("steps")]
    over, steps = sum(r["solve_ms_over_5ms"] for r in done), sum(r["steps"] for r in done)
    assert summary["solve_share_over_5ms"] == pytest.approx(over / steps)  # pooled over every solve
    assert summary["solve_ms_p99_max"] == max(r["solve_ms_p99"] for r in done)
    assert {f["run"] for f in summary["failures"]} == {r["run"] for r in result.rows if r["status"] != "ok"}
    md = (out / "suite.md").read_text()
    assert len([ln for ln in md.splitlines() if ln.startswith("| ")]) == 1 + len(result.rows)
    assert "success rate: " in md and "PlanningError" in md


# ---------------------------------------------------------------------------------------------
# Dask


def test_a_dask_cluster_gives_the_same_rows(local_suite, suite_inputs, tmp_path):
    from distributed import Client, LocalCluster

    scenarios, errors = suite_inputs
    local, _ = local_suite
    # the dashboard on a free loopback port: None would mean distributed's default 8787, taken when
    # another cluster (a second test run, a user's) is up, and the retry leaks a socket
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as cluster, Client(cluster) as client:
        remote = suite.run_suite(scenarios, tmp_path, errors=errors, random=1, seed=7, client=client)
    assert [r["run"] for r in remote.rows] == [r["run"] for r in local.rows]
    assert _without_timing(remote.rows) == _without_timing(local.rows)
    assert (tmp_path / "runs" / "small-busy-r1" / "run.png").is_file()
    assert (tmp_path / "report.html").is_file()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_an_unreachable_scheduler_is_one_line_and_exit_2(tmp_path):
    address = f"tcp://127.0.0.1:{_free_port()}"
    r = autoberth("suite", "scenarios/small.toml", "--scheduler", address, "--out", str(tmp_path / "o"))
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in r.stderr, r.stderr
    assert lines[0].startswith(f"autoberth: --scheduler {address}: cannot reach the Dask scheduler")
    assert r.stdout == "" and not (tmp_path / "o").exists()


# ---------------------------------------------------------------------------------------------
# The command line


def test_the_command_warns_about_a_broken_file_and_runs_the_others(tmp_path):
    (tmp_path / "in").mkdir()
    shutil.copy(SMALL, tmp_path / "in" / "small.toml")
    (tmp_path / "in" / "broken.toml").write_text(BROKEN)
    r = autoberth("suite", str(tmp_path / "in"), "--workers", "1", "--out", str(tmp_path / "o"))
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    # the warning, then one progress line per run (stderr is a pipe here)
    assert len(lines) == 2 and lines[0].startswith("autoberth: warning: skipped ")
    assert "broken.toml: invalid TOML" in lines[0]
    assert lines[1].startswith("[1/1] small: docked in ")
    assert r.stdout.startswith("suite: 1 run, 1 docked without contact (100.0 %), 0 failed")
    with open(tmp_path / "o" / "suite.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [(row["run"], row["status"]) for row in rows] == [("small", "ok"), ("broken", "error")]


def test_the_command_exits_1_when_a_run_fails(tmp_path):
    f = _short(tmp_path)
    r = autoberth("suite", str(f), "--workers", "1", "--out", str(tmp_path / "o"))
    assert r.returncode == 1, r.stderr
    assert "  short: not docked: time limit" in r.stderr


@pytest.mark.parametrize("args, expect", [
    (["EMPTY"], "EMPTY: no *.toml scenario files in this folder"),
    (["scenarios/small.toml", "--out", "FILE"], "--out: FILE is a file, not a folder"),
    (["scenarios/small.toml", "--workers", "0"], "--workers: must be >= 1, got 0"),
    (["scenarios/small.toml", "--solver", "snopt"], "--solver: unknown solver 'snopt'"),
])
def test_bad_suite_input_is_one_line_and_exit_2(tmp_path, args, expect):
    (tmp_path / "EMPTY").mkdir()
    (tmp_path / "FILE").write_text("not a folder")
    args = [str(ROOT / a) if a.startswith("scenarios/") else a for a in args]
    r = autoberth("suite", *args, cwd=tmp_path)
    assert r.returncode == 2, (r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("autoberth: ") and expect in lines[0], r.stderr
    assert r.stdout == ""


# ---------------------------------------------------------------------------------------------
# The HTML report, in headless Chromium


@pytest.fixture(scope="session")
def chromium():
    """Debian's chromium on PATH. The tests install nothing (./build.sh does, when it can): a
    machine without it fails here, saying how to install it. Never skipped."""
    exe = shutil.which("chromium")
    if exe is None:
        pytest.fail("chromium is not on PATH (the HTML report is rendered in headless Chromium): "
                    "install Debian's chromium, as root `apt-get install chromium` "
                    "(`apt-get update` first if it is not found), or run ./build.sh as root, "
                    "which installs it")
    return exe


def _chromium(exe, tmp_path, *args):
    r = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu",
                        f"--user-data-dir={tmp_path / 'chromium-profile'}", *args],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr[-2000:]
    return r


class _Dom(HTMLParser):
    """Rows of table#runs (their cells' text) and every <img src> and <a href>."""

    def __init__(self):
        super().__init__()
        self.rows, self.imgs, self.links = [], [], []
        self._in_runs = self._in_body = False
        self._cell = None

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "table":
            self._in_runs = a.get("id") == "runs"
        elif tag == "tbody" and self._in_runs:
            self._in_body = True
        elif tag == "tr" and self._in_body:
            self.rows.append([])
        elif tag == "td" and self._in_body:
            self._cell = ""
        elif tag == "img":
            self.imgs.append(a["src"])
        elif tag == "a":
            self.links.append(a["href"])

    def handle_endtag(self, tag):
        if tag == "td" and self._cell is not None:
            self.rows[-1].append(self._cell.strip())
            self._cell = None
        elif tag == "tbody":
            self._in_body = False
        elif tag == "table":
            self._in_runs = False

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


def _dom(exe, tmp_path, page: Path) -> _Dom:
    dom = _Dom()
    dom.feed(_chromium(exe, tmp_path, "--dump-dom", page.as_uri()).stdout)
    return dom


def test_the_report_renders_in_headless_chromium(local_suite, chromium, tmp_path):
    from PIL import Image

    result, out = local_suite
    page = out / "report.html"
    text = page.read_text()
    assert not re.search(r"(src|href)=\"(https?:)?//", text), "the report must not load anything"

    shot = tmp_path / "report.png"
    _chromium(chromium, tmp_path, f"--screenshot={shot}", "--window-size=1280,2000", page.as_uri())
    with Image.open(shot) as img:
        assert img.format == "PNG" and img.size == (1280, 2000)
        colours = img.convert("RGB").getcolors(maxcolors=1 << 20)
        assert colours is None or len(colours) > 50  # not blank: text, table and pictures

    dom = _dom(chromium, tmp_path, page)
    assert [row[0] for row in dom.rows] == [r["run"] for r in result.rows]  # one row per run
    failed = [r for r in result.rows if r["status"] != "ok"]
    pictures = [f"runs/{r['run']}/run.png" for r in failed if (out / "runs" / r["run"] / "run.png").exists()]
    assert "runs/short/run.png" in pictures and sorted(dom.imgs) == sorted(pictures)
    for src in dom.imgs + [h for h in dom.links if h.endswith(".png")]:
        assert (out / src).is_file(), src
    linked = {h.split("/")[1] for h in dom.links if h.endswith("run.png")}
    assert linked == {r["run"] for r in result.rows if (out / "runs" / r["run"] / "run.png").exists()}
    for r in failed:
        assert html.escape(r["failure"]) in text


def test_a_click_on_a_header_sorts_the_table(local_suite, chromium, tmp_path):
    result, out = local_suite
    page = out / "report-sorted.html"
    click = ("<script>var th = document.querySelector('th[data-key=\"score\"]');"
             "th.click(); th.click();</script></body>")  # twice: descending
    page.write_text((out / "report.html").read_text().replace("</body>", click))
    try:
        dom = _dom(chromium, tmp_path, page)
    finally:
        page.unlink()
    col = [k for k, _ in REPORT_COLUMNS].index("score")
    scores = [float(row[col]) for row in dom.rows]
    assert scores == sorted(scores, reverse=True) and len(scores) == len(result.rows)
    assert scores[0] == pytest.approx(max(r["score"] for r in result.rows), abs=1e-3)
    assert np.isfinite(scores).all()


_MEASURE = """<script>
(function () {
  var table = document.getElementById("runs");
  var box = table.parentElement;
  var r = function (el) { var b = el.getBoundingClientRect(); return [b.left, b.right]; };
  var fail = table.querySelector('th[data-key="failure"]');
  var cells = Array.prototype.map.call(table.tBodies[0].rows, function (row) {
    return r(row.cells[fail ? fail.cellIndex : 0]); });
  document.body.setAttribute("data-measure", JSON.stringify({
    viewport: document.documentElement.clientWidth,
    page: document.documentElement.scrollWidth,
    box: r(box), boxScrolls: getComputedStyle(box).overflowX,
    failure: fail ? r(fail) : null, failureCells: cells}));
})();
</script></body>"""


def _measure(exe, tmp_path, report: str, name: str) -> dict:
    page = tmp_path / name
    page.write_text(report.replace("</body>", _MEASURE))
    r = _chromium(exe, tmp_path, "--window-size=1280,900", "--dump-dom", page.as_uri())
    found = re.search(r'data-measure="([^"]*)"', r.stdout)
    assert found, "the measuring script did not run"
    return json.loads(html.unescape(found.group(1)))


def test_the_runs_table_fits_1280_px_with_the_failure_column_in_view(local_suite, chromium, tmp_path):
    """At 1280 px the page never scrolls sideways: the table fits, or scrolls inside its own box;
    either way the failure column is in view without scrolling, also with long names, paths and
    failures."""
    from autoberth.suite.report import render_report

    result, out = local_suite
    long = dict(next(r for r in result.rows if r["run"] == "short"),
                run="a-rather-long-scenario-name-from-a-generated-marina-r12",
                source="/" + "/".join(["a-deeply-nested-folder-of-generated-harbors"] * 4) + "/x.toml",
                failure="PlanningError: " + "no approach into the berth clears the moored boat " * 6)
    for name, report in (("real.html", (out / "report.html").read_text()),
                         ("long.html", render_report([*result.rows, long], result.summary, out))):
        m = _measure(chromium, tmp_path, report, name)
        assert 1200 <= m["viewport"] <= 1280, m  # 1280 less a scroll bar, if any
        assert m["page"] <= m["viewport"], f"{name}: the page scrolls sideways: {m}"
        left, right = m["box"]
        assert 0 <= left and right <= m["viewport"], f"{name}: the table's box is wider than the window: {m}"
        assert m["failure"] is not None, f"{name}: the table has no failure column"
        visible = min(right, m["viewport"])
        assert left <= m["failure"][0] and m["failure"][1] <= visible, f"{name}: failure column out of view: {m}"
        for cell in m["failureCells"]:
            assert left <= cell[0] and cell[1] <= visible, f"{name}: a failure cell out of view: {m}"
