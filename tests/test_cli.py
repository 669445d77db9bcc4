"""The CLI writes the output contract and exits with the documented codes."""
import csv
import json
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def autoberth(*args, cwd=ROOT):
    return subprocess.run([sys.executable, "-m", "autoberth.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_dock_small_writes_the_contract(tmp_path):
    r = autoberth("dock", "scenarios/small.toml", "--out", str(tmp_path), "--animate")
    assert r.returncode == 0, r.stderr
    assert "DOCKED" in r.stdout
    with open(tmp_path / "trajectory.csv", newline="") as fh:
        rows = list(csv.reader(fh))
    assert rows[0] == ["t", "x", "y", "psi", "u", "v", "r"]
    m = json.loads((tmp_path / "metrics.json").read_text())
    for key in ["scenario", "solver", "plant", "docked", "collision", "final_position_error_m",
                "final_heading_error_deg", "time_to_dock_s", "min_clearance_m", "path_length_m",
                "solve_ms", "solver_failures", "steps"]:
        assert key in m
    assert m["docked"] is True and m["solver"] == "panoc" and m["plant"] == "kinematic"
    assert len(rows) - 1 == m["steps"] + 1
    assert (tmp_path / "run.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "run.gif").read_bytes()[:6] in (b"GIF89a", b"GIF87a")


def _one_error_line(r):
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr and "panicked" not in r.stderr
    return lines[0]


@pytest.mark.parametrize("doc, expect", [
    (None, "file not found"),
    ("name = 'x'\n[harbor\n", "line"),
    ("name = 'x'\nvesel = {}\n", "unknown key 'vesel'"),
    ("name = 'x'\n[start]\npose = [1, 1, 0]\n[goal]\npose = [5, 5, 0]\n", "harbor"),
    ("name='x'\n[harbor]\nboundary=[[0,0],[100,0],[100,100],[0,100]]\n"
     "obstacles=[[[40,40],[60,60],[60,40],[40,60]]]\n[start]\npose=[10,10,0]\n[goal]\npose=[90,90,0]\n",
     "cross"),
    ("name='x'\n[harbor]\nboundary=[[0,0],[100,0],[100,0],[100,100],[0,100]]\n"
     "[start]\npose=[10,10,0]\n[goal]\npose=[90,90,0]\n", "repeats"),
    ("name='x'\n[harbor]\nboundary=[[0,0],[100,0],[100,100],[0,100]]\n"
     "obstacles=[[[5,5],[20,5],[20,20],[5,20]]]\n[start]\npose=[10,10,0]\n[goal]\npose=[90,90,0]\n",
     "start.pose"),
])
def test_bad_input_gets_one_clear_line(tmp_path, doc, expect):
    f = tmp_path / "bad.toml"
    if doc is not None:
        f.write_text(doc)
    line = _one_error_line(autoberth("dock", str(f), "--out", str(tmp_path / "o")))
    assert expect in line and "bad.toml" in line
    assert not (tmp_path / "o").exists()


def test_unreachable_goal_is_a_clear_error(tmp_path):
    # the berth sits in a pocket closed by two piers and the boundary
    f = tmp_path / "enclosed.toml"
    f.write_text(
        "name='enclosed'\n[harbor]\nboundary=[[0,0],[120,0],[120,80],[0,80]]\n"
        "obstacles=[[[60,30],[64,30],[64,80],[60,80]], [[60,26],[120,26],[120,30],[60,30]]]\n"
        "[start]\npose=[20,20,0]\n[goal]\npose=[90,55,0]\n")
    line = _one_error_line(autoberth("dock", str(f), "--out", str(tmp_path / "o")))
    assert "enclosed.toml" in line and "the berth is enclosed by obstacles 0 and 1" in line


def test_unknown_solver_is_a_clear_error(tmp_path):
    line = _one_error_line(autoberth("dock", "scenarios/small.toml", "--solver", "snopt",
                                     "--out", str(tmp_path)))
    assert "snopt" in line


def test_plan_prints_the_route():
    r = autoberth("plan", "scenarios/small.toml")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("small: route of 69.8 m, 5 points; approach side: ")
    assert "x_m" in r.stdout and "psi_deg" in r.stdout


def test_table_docks_each_scenario_and_prints_one_row_each():
    r = autoberth("table", "scenarios/small.toml", "scenarios/traffic/obstacle-appears.toml")
    assert r.returncode == 0, r.stderr
    rows = [ln for ln in r.stdout.splitlines() if ln.startswith("| ")]
    assert rows[0].startswith("| scenario | docked")
    assert rows[1].startswith("| small | True") and rows[2].startswith("| obstacle-appears | True")
    assert rows[2].split("|")[9].strip() == "1"  # one re-plan when the barge appears


def test_table_compares_solve_times_with_and_without_traffic():
    r = autoberth("table", "scenarios/small.toml", "scenarios/busy/small.toml")
    assert r.returncode == 0, r.stderr
    tables = r.stdout.strip().split("\n\n")
    assert len(tables) == 2
    rows = [ln for ln in tables[1].splitlines() if ln.startswith("| ")]
    assert rows[0].startswith("| scenario | steps with / without | solve ms with traffic")
    assert len(rows) == 2 and rows[1].startswith("| small-busy | ")  # no pooled row for one pair
    ratio = rows[1].split("|")[5].strip()
    assert ratio.count("×") == 2


OPEN_WATER = """name = "open"
[harbor]
boundary = [[0, 0], [90, 0], [90, 60], [0, 60]]
[start]
pose = [12.0, 15.0, 0.0]
[goal]
pose = [60.0, 30.0, 0.0]
"""
WINDY = OPEN_WATER + """[environment]
wind = [6.0, 225.0]
current = [0.2, -0.1]
"""
FERRY_ON_START = OPEN_WATER + """[[traffic]]
name = "ferry"
center = [16.0, 15.0]
velocity = [0.0, 1.0]
semi_axes = [8.0, 3.0]
heading = 90.0
"""


@pytest.mark.parametrize("out, expect", [
    ("/proc/autoberth-out", "--out: cannot write into /proc/autoberth-out"),
    ("FILE/sub", "--out: cannot write into"),
    ("FILE", "is a file, not a folder"),
    ("", "--out: needs a folder, got an empty string"),
])
def test_an_unusable_out_folder_fails_before_the_run(tmp_path, out, expect):
    (tmp_path / "FILE").write_text("not a folder")
    r = autoberth("dock", str(ROOT / "scenarios" / "small.toml"), "--out", out, cwd=tmp_path)
    line = _one_error_line(r)
    assert expect in line
    assert "DOCKED" not in r.stdout and r.stdout == ""  # nothing ran


@pytest.mark.parametrize("doc, expect", [
    (WINDY, "environment: wind 6 m/s from 225 deg and current (0.2, -0.1) m/s would be ignored: "
            "the kinematic plant has no wind or current"),
    (FERRY_ON_START, "start.pose: hull overlaps traffic[0] ('ferry') by"),
])
def test_scenarios_a_run_cannot_honour_fail_before_the_run(tmp_path, doc, expect):
    f = tmp_path / "s.toml"
    f.write_text(doc)
    r = autoberth("dock", str(f), "--out", str(tmp_path / "o"))
    line = _one_error_line(r)
    assert expect in line and "s.toml" in line
    assert r.stdout == "" and not (tmp_path / "o").exists()
