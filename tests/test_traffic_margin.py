"""harbor.traffic_margin: the key, the MPC's moving slots that keep it, and the metrics, suite
row and report that say when it held and when it broke (and whose doing it was)."""
from __future__ import annotations

import math
from dataclasses import replace
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from autoberth import geometry
from autoberth.api import simulate
from autoberth.control.mpc import MpcConfig
from autoberth.control.problem import ProblemSpec
from autoberth.outputs.metrics import compute_metrics
from autoberth.scenario import ScenarioError, Traffic, load_scenario
from autoberth.suite import _flatten_metrics
from autoberth.suite.report import render_report

ROOT = Path(__file__).resolve().parents[1]
TRAFFIC = ROOT / "scenarios" / "traffic"


def _with_harbor_line(tmp_path, line: str, traffic_line: str = "") -> Path:
    text = (TRAFFIC / "overtaking.toml").read_text(encoding="utf-8")
    text = text.replace("safety_margin = 0.5", f"safety_margin = 0.5\n{line}", 1)
    if traffic_line:
        text = text.replace('name = "overtaker"', f'name = "overtaker"\n{traffic_line}', 1)
    p = tmp_path / "s.toml"
    p.write_text(text, encoding="utf-8")
    return p


def test_traffic_margin_defaults_to_3_m_and_is_read(tmp_path):
    assert load_scenario(TRAFFIC / "overtaking.toml").harbor.traffic_margin == 3.0
    assert load_scenario(_with_harbor_line(tmp_path, "traffic_margin = 5")).harbor.traffic_margin == 5.0


@pytest.mark.parametrize("value, problem", [
    ("-1", "harbor.traffic_margin: must be a number from 0 to 100 m, got -1.0"),
    ("101", "harbor.traffic_margin: must be a number from 0 to 100 m, got 101.0"),
    ("true", "harbor.traffic_margin: expected a number, got a boolean"),
])
def test_bad_traffic_margin_is_one_line(tmp_path, value, problem):
    p = _with_harbor_line(tmp_path, f"traffic_margin = {value}")
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    assert str(info.value) == f"{p}: {problem}"


def test_bad_behaviour_is_one_line(tmp_path):
    p = _with_harbor_line(tmp_path, "", 'behaviour = "polite"')
    with pytest.raises(ScenarioError) as info:
        load_scenario(p)
    assert str(info.value) == f"{p}: traffic[0].behaviour: must be one of 'script', 'colreg', got 'polite'"
    with pytest.raises(ValueError, match="traffic.behaviour"):
        Traffic(center=(0, 0), velocity=(0, 0), semi_axes=(1, 1), heading=0.0, behaviour="polite")
    with pytest.raises(ValueError, match="traffic_margin"):
        replace(load_scenario(TRAFFIC / "overtaking.toml").harbor, traffic_margin=math.nan)


def test_moving_slots_keep_the_traffic_margin_and_stopped_vessels_the_safety_margin():
    sc = load_scenario(TRAFFIC / "overtaking.toml")
    v = sc.vessel
    r = geometry.hull_radius(v.length, v.beam)
    spec = ProblemSpec.of(sc, MpcConfig())
    moving = Traffic(center=(0, 0), velocity=(1.0, 0.0), semi_axes=(8.0, 3.0), heading=0.0)
    stopped = replace(moving, velocity=(0.0, 0.0))
    assert spec.mpc_axes(moving) == pytest.approx(geometry.inflate_ellipse_axes((8.0, 3.0), r + 3.0))
    assert spec.mpc_axes(stopped) == pytest.approx(geometry.inflate_ellipse_axes((8.0, 3.0), r + 0.5))
    wide = replace(sc, harbor=replace(sc.harbor, traffic_margin=6.0))
    assert ProblemSpec.of(wide, MpcConfig()).mpc_axes(moving) == pytest.approx(
        geometry.inflate_ellipse_axes((8.0, 3.0), r + 6.0))


@cache
def _metrics(name: str) -> dict:
    return compute_metrics(simulate(load_scenario(TRAFFIC / f"{name}.toml")))


def test_crossing_ferry_is_passed_at_the_traffic_margin():
    m = _metrics("crossing-ferry")
    (ferry,) = m["traffic"]
    assert m["traffic_margin_m"] == 3.0 and m["traffic_margin_held"] and m["traffic_margin_broken"] == []
    assert m["min_traffic_clearance_m"] >= 3.0
    assert ferry["closest_m"] == pytest.approx(m["min_clearance_per_vessel_m"][0])
    assert 0 < ferry["closest_t_s"] < m["time_to_dock_s"]
    (enc,) = ferry["encounters"]
    assert enc["class"] == "crossing give-way" and enc["give_way"] == "us"
    assert enc["crossed_ahead"] is False  # we pass astern of the ferry
    assert any(e["event"] == "encounter" and e["detail"].startswith("ferry: safe -> crossing give-way")
               for e in m["events"])


def test_an_overtaker_that_drives_at_us_breaks_the_margin_and_the_metrics_say_whose_doing_it_was():
    m = _metrics("overtaking")
    (v,) = m["traffic"]
    assert not m["traffic_margin_held"] and not v["margin_held"]
    assert v["encounter_then"] == "being overtaken"
    assert v["broken_by"] == "overtaker" and v["give_way"] == "overtaker"
    assert 0 < v["closest_moving_m"] < 3.0 and m["min_traffic_clearance_m"] == v["closest_moving_m"]
    (line,) = m["traffic_margin_broken"]
    assert line.startswith("overtaker at ") and "closed by overtaker, give-way: overtaker" in line
    row = _flatten_metrics(m)
    row.update(run="overtaking", status="ok", source="overtaking.toml")
    assert row["traffic_margin_broken"] == line and row["traffic_margin_held"] is False
    assert row["encounter_class"] == "being overtaken" and row["encounter_vessel"] == "overtaker"
    html = render_report([row], {}, ROOT / "nowhere")
    assert "Traffic margin broken (1)" in html and "closed by overtaker" in html


class _Track:
    """A straight transit along the channel of scenarios/traffic/ (y from 35 to 75 m)."""

    def __init__(self, y: float, reverse: bool = False):
        self.dt = 0.25
        xs = np.arange(105.0, 165.0, 1.4 * self.dt)
        if reverse:
            xs = xs[::-1]
        self.eta = np.column_stack([xs, np.full(len(xs), y), np.full(len(xs), math.pi if reverse else 0.0)])
        self.t = np.arange(len(xs)) * self.dt
        self.modes = ["transit"] * (len(xs) - 1)
        self._harbor = load_scenario(TRAFFIC / "overtaking.toml").harbor

    def harbor_at(self, k):
        return self._harbor


@pytest.mark.parametrize("y, reverse, share", [(45.0, False, 1.0), (65.0, False, 0.0), (65.0, True, 1.0)])
def test_starboard_share_of_channel_transit(y, reverse, share):
    from autoberth.colreg import own_velocities
    from autoberth.outputs.traffic import starboard_share

    run = _Track(y, reverse)
    got, seconds = starboard_share(run, own_velocities(run.t, run.eta))
    assert got == share  # eastbound, starboard is south (y < 55); westbound, north
    assert seconds == pytest.approx((len(run.t) - 1) * run.dt)
