"""`plan` = `dock`: `autoberth plan` and `autoberth.plan` run the planning that a docking runs
before its first step, accept the files dock runs and refuse the others with dock's message."""
import json
from pathlib import Path

import numpy as np
import pytest

import autoberth
from autoberth import cli
from autoberth.api import route
from autoberth.control.mpc import Controller, MpcConfig
from autoberth.planning.planner import PlanningError
from autoberth.scenario import parse_scenario
from autoberth.solvers import make_solver

ROOT = Path(__file__).resolve().parents[1]
SHIPPED = sorted((ROOT / "scenarios").glob("**/*.toml"))

_BOATS = """\
  { name = "pier", vertices = [[30, 62], [120, 62], [120, 65], [30, 65]] },
  { name = "boat-w2", vertices = [[62.55, 49], [66.55, 49], [66.55, 61], [62.55, 61]] },
  { name = "boat-w1", vertices = [[68.05, 49], [72.05, 49], [72.05, 61], [68.05, 61]] },
  { name = "boat-e1", vertices = [[77.95, 49], [81.95, 49], [81.95, 61], [77.95, 61]] },
  { name = "boat-e2", vertices = [[83.45, 49], [87.45, 49], [87.45, 61], [83.45, 61]] },
"""


def _slip(start, goal, extra: str = "") -> str:
    """A slip of beam + 2 m (1.0 m to the boat each side), bow 1 m off the pier, between
    rectangular boats moored bow-to (``extra``: more obstacle lines)."""
    return (f'name = "slip-1m"\n[harbor]\nboundary = [[0, 0], [150, 0], [150, 90], [0, 90]]\n'
            f"obstacles = [\n{_BOATS}{extra}]\n[start]\npose = {start}\n[goal]\npose = {goal}\ntime_limit = 400.0\n")


INTO_SLIP = _slip([20.0, 15.0, 0.0], [75.0, 54.75, 90.0])  # the 1.0 m slip that plan used to refuse
OUT_OF_SLIP = _slip([75.0, 54.75, 90.0], [40.0, 20.0, 0.0])  # a start deep in it
# the same with a boat moored across the slip's mouth, 1.0 m off the stern: no way out
ACROSS = '  { name = "boat-across", vertices = [[71, 46], [79, 46], [79, 47.5], [71, 47.5]] },\n'
BLOCKED_SLIP = _slip([75.0, 54.75, 90.0], [40.0, 20.0, 0.0], ACROSS)


def _run(argv, capsys):
    rc = cli.main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def _controller_route(sc, config=None):
    """The route the docking controller starts with (what dock plans before its first step)."""
    config = config or MpcConfig()
    return Controller(sc, make_solver("panoc", config.sizes), config).supervisor.route


def _same(a, b) -> bool:
    return a.kind == b.kind and np.array_equal(a.path, b.path) and a.s_stage == b.s_stage and a.astern == b.astern


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: str(p.relative_to(ROOT / "scenarios")))
def test_every_shipped_scenario_plans_the_route_dock_starts_with(path, capsys):
    sc = autoberth.load_scenario(path)
    r = route(sc)
    assert _same(r, _controller_route(sc))
    assert np.array_equal(autoberth.plan(sc), r.path)
    rc, out, err = _run(["plan", str(path)], capsys)
    assert rc == 0 and not err
    assert f"route of {r.tracker.length:.1f} m" in out and f"approach {r.kind}:" in out


def test_the_dynamic_plant_plans_as_its_docking_does(tmp_path):
    sc = autoberth.load_scenario(ROOT / "scenarios" / "small.toml")
    config = MpcConfig.for_plant("dynamic")
    assert _same(route(sc, plant="dynamic"), _controller_route(sc, config))


def test_a_one_metre_slip_is_planned_as_dock_plans_it(tmp_path, capsys):
    f = tmp_path / "slip.toml"
    f.write_text(INTO_SLIP)
    sc = autoberth.load_scenario(f)
    r = route(sc)
    assert r.kind in ("bow", "stern", "side") and _same(r, _controller_route(sc))
    rc, out, err = _run(["plan", str(f)], capsys)
    assert rc == 0, err
    lines = out.splitlines()
    assert lines[0].startswith(f"slip-1m: route of {r.tracker.length:.1f} m, {len(r.path)} points; approach {r.kind}: ")
    assert lines[1].strip().startswith(f"{r.s_stage:.1f} m of path to the staging pose")
    assert lines[2].split() == ["#", "x_m", "y_m", "s_m", "psi_deg", "point"]
    rows = [ln.split() for ln in lines[3:]]
    assert len(rows) == len(r.path)
    assert rows[0][-1] == "start" and rows[-1][-1] == "berth" and rows[-2][-2:] == ["staging", "pose"]
    assert np.allclose([[float(x), float(y)] for _, x, y, *_ in rows], r.path, atol=0.006)
    assert float(rows[-1][3]) == pytest.approx(r.tracker.length, abs=0.006)
    assert float(rows[-1][4]) == pytest.approx(90.0)


def test_plan_json_is_the_same_route(tmp_path, capsys):
    f = tmp_path / "slip.toml"
    f.write_text(INTO_SLIP)
    r = route(autoberth.load_scenario(f))
    rc, out, err = _run(["plan", str(f), "--json"], capsys)
    assert rc == 0, err
    d = json.loads(out)
    assert d["approach"] == r.kind and d["plant"] == "kinematic"
    assert d["length_m"] == pytest.approx(r.tracker.length, abs=1e-3)
    assert d["columns"] == ["x_m", "y_m", "s_m", "psi_deg", "point"]
    assert np.allclose([p[:2] for p in d["path"]], r.path, atol=1e-3)
    assert [p[4] for p in d["path"]][::len(d["path"]) - 1] == ["start", "berth"]


def test_plan_help_explains_the_output_and_that_it_plans_as_dock(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["plan", "--help"])
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "exactly as `autoberth dock` plans it" in text and "same message" in text
    for word in ("x_m y_m", "s_m", "psi_deg", "bow", "stern", "side", "direct", "--json", "length"):
        assert word in text, word


def test_a_start_deep_in_a_slip_leaves_along_its_axis_in_plan_as_in_dock(tmp_path, capsys):
    f = tmp_path / "leave.toml"
    f.write_text(OUT_OF_SLIP)
    rc, out, err = _run(["plan", str(f)], capsys)
    assert rc == 0 and not err
    rows = [ln.split() for ln in out.splitlines() if ln.split() and ln.split()[0].isdigit()]
    (x0, y0), (x1, y1) = [(float(r[1]), float(r[2])) for r in rows[:2]]
    assert (x0, y0) == (75.0, 54.75) and x1 == pytest.approx(75.0, abs=0.01) and y1 < y0 - 6.7  # astern, out
    assert np.allclose(autoberth.plan(autoberth.load_scenario(f))[1], [x1, y1], atol=0.01)


def test_a_start_deep_in_a_blocked_slip_is_refused_by_plan_and_dock_alike(tmp_path, capsys):
    f = tmp_path / "leave.toml"
    f.write_text(BLOCKED_SLIP)
    rc_plan, out, plan_err = _run(["plan", str(f)], capsys)
    rc_dock, _, dock_err = _run(["dock", str(f), "--out", str(tmp_path / "out")], capsys)
    assert rc_plan == rc_dock == cli.EXIT_BAD_INPUT and not out
    assert plan_err == dock_err and len(plan_err.splitlines()) == 1 and "Traceback" not in plan_err
    line = plan_err.strip()
    assert line.startswith(f"autoberth: {f}: the start (75, 54.75, 90°) is 11.8 m from free water")
    assert "no approach into the berth" not in line
    assert "more than the 6.7 m allowed" in line  # the exact padding's limit (2 x 3.35 m)
    assert ("the nearest obstacles are 0 (pier), 2 (boat-w1), 3 (boat-e1) and 5 (boat-across), "
            "1.00 m from the hull") in line
    with pytest.raises(PlanningError) as info:
        autoberth.plan(autoberth.load_scenario(f))
    assert info.value.about == "start" and line.endswith(str(info.value))


def test_a_start_refusal_names_the_obstacle_by_index_without_names():
    sc = parse_scenario({
        "name": "t",
        "harbor": {"boundary": [[0, 0], [150, 0], [150, 90], [0, 90]],
                   "obstacles": [[[30, 62], [120, 62], [120, 65], [30, 65]],
                                 [[68.05, 49], [72.05, 49], [72.05, 61], [68.05, 61]],
                                 [[78.45, 49], [82.45, 49], [82.45, 61], [78.45, 61]],
                                 [[71, 45.5], [79, 45.5], [79, 47.0], [71, 47.0]]]},  # across the mouth
        "start": {"pose": [75.0, 54.25, 90.0]}, "goal": {"pose": [40.0, 20.0, 0.0]}}, "t.toml")
    with pytest.raises(PlanningError) as info:
        autoberth.plan(sc)
    msg = str(info.value)
    assert msg.startswith("the start (75, 54.25, 90°) is ") and info.value.about == "start"
    assert msg.endswith("the nearest obstacles are 1 and 3, 1.00 m from the hull at the start")


def test_a_berth_refusal_says_the_berth_and_the_obstacle(tmp_path, capsys):
    f = tmp_path / "enclosed.toml"
    f.write_text("name='enclosed'\n[harbor]\nboundary=[[0,0],[120,0],[120,80],[0,80]]\n"
                 "obstacles=[{ name = 'pier', vertices = [[60,30],[64,30],[64,80],[60,80]] },"
                 " [[60,26],[120,26],[120,30],[60,30]]]\n"
                 "[start]\npose=[20,20,0]\n[goal]\npose=[90,55,0]\n")
    rc_plan, _, plan_err = _run(["plan", str(f)], capsys)
    rc_dock, _, dock_err = _run(["dock", str(f), "--out", str(tmp_path / "out")], capsys)
    assert rc_plan == rc_dock == cli.EXIT_BAD_INPUT and plan_err == dock_err
    assert plan_err.strip() == (
        f"autoberth: {f}: no approach into the berth (90, 55, 0°): no path from start (20.0, 20.0) to the "
        "berth (90.0, 55.0): the berth is enclosed by obstacles 0 (pier) and 1 and the boundary (their "
        "padded shapes close it off from the start)")


def test_plan_says_when_the_route_is_planned_in_water_narrower_than_the_turning_circle(tmp_path, capsys):
    """A canal narrowed by moored boats: the route is planned in the widest water that joins the
    berth (``approach.widest_map``), and plan prints its padding, in the JSON too."""
    from autoberth.control.problem import padding_of
    from autoberth.suite import marinas

    path, = marinas.write_marinas(tmp_path, [15058], kind="canal")
    rc, out, err = _run(["plan", str(path)], capsys)
    assert rc == 0 and err == ""
    expect = route(autoberth.load_scenario(path))
    assert expect.padding is not None
    assert (f"planned in the widest water that reaches the berth: padded {expect.padding:.2f} m, less than the "
            f"{padding_of(autoberth.load_scenario(path)):.2f} m the hull needs to turn anywhere on the path") in out
    rc, out, _ = _run(["plan", str(path), "--json"], capsys)
    assert rc == 0 and json.loads(out)["padding_m"] == expect.padding
    rc, out, _ = _run(["plan", str(ROOT / "scenarios" / "small.toml"), "--json"], capsys)
    assert json.loads(out)["padding_m"] is None and "widest water" not in out
