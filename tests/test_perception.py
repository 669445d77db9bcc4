"""Perception: AIS sentences (pyais), radar and lidar, the Stone Soup tracker, the modes."""
import csv
import json
import math
import subprocess
import sys
import tomllib
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from pyais import decode
from pyais.encode import encode_dict

from autoberth.api import simulate
from autoberth.bus.geodesy import LocalFrame
from autoberth.outputs import TRACKS_HEADER, write_outputs
from autoberth.perception import Perceiver, lidar_clusters
from autoberth.perception.ais import KNOT, MMSI_BASE, AisReceiver, compass, report_interval
from autoberth.perception.sensors import Lidar
from autoberth.perception.tracker import Tracker
from autoberth.scenario import (
    AisSettings,
    LidarSettings,
    RadarSettings,
    ScenarioError,
    TrackerSettings,
    Traffic,
    load_scenario,
    parse_scenario,
)
from autoberth.sim.world import World

ROOT = Path(__file__).resolve().parents[1]
FERRY = ROOT / "scenarios/traffic/crossing-ferry.toml"


def _vessel(x, y, vx, vy, name=None, axes=(6.0, 2.2)):
    return Traffic(center=(x, y), velocity=(vx, vy), semi_axes=axes, heading=math.atan2(vy, vx), name=name)


# -- AIS -------------------------------------------------------------------------------------

def test_report_intervals_are_itu_r_m1371():
    assert report_interval("A", 1.0) == 10.0
    assert report_interval("A", 15 * KNOT) == 6.0
    assert report_interval("A", 30 * KNOT) == 2.0
    assert report_interval("B", 1.5 * KNOT) == 180.0  # at 2 kn or less
    assert report_interval("B", 5 * KNOT) == 30.0
    assert report_interval("B", 20 * KNOT) == 15.0
    assert report_interval("B", 30 * KNOT) == 5.0


def _listen(classes, vessels, seconds, **noise):
    settings = AisSettings(classes=tuple((v.name, c) for v, c in zip(vessels, classes)), loss=0.0, **noise)
    rx = AisReceiver(vessels, settings, LocalFrame((57.688, 11.845)), np.random.default_rng(3))
    reports = []
    for k in range(int(seconds / 0.25) + 1):
        t = k * 0.25
        now = tuple(replace(v, center=tuple(v.center_at(t))) for v in vessels)
        reports += [(r, now) for r in rx.receive(t, now)]
    return rx, reports


def test_ais_sentences_decode_to_the_encoded_values_at_the_standards_resolution():
    vessels = (_vessel(10.0, 20.0, 1.5, 0.5, "a"), _vessel(-50.0, 5.0, 0.3, -2.4, "b"))
    rx, reports = _listen(("A", "B"), vessels, 120.0, position_noise=0.0, speed_noise=0.0, heading_noise=0.0)
    frame = LocalFrame((57.688, 11.845))
    assert {r.msg_type for r, _ in reports} == {1, 18}
    for r, _ in reports:
        assert all(s.startswith("!AIVDM,1,1,") for s in r.sentences)
        msg = decode(*r.sentences)  # pyais, independently of the receiver
        i = msg.mmsi - MMSI_BASE
        v = vessels[i]
        assert msg.msg_type == (1 if i == 0 else 18)
        true_xy = np.asarray(v.center_at(r.t))
        lat, lon = frame.to_geodetic(*true_xy)
        # 1/10000 minute of arc (pyais gives 6 decimals of a degree)
        assert abs(msg.lat - float(lat)) <= 0.5 / 600000 + 5e-7
        assert abs(msg.lon - float(lon)) <= 0.5 / 600000 + 5e-7
        speed = math.hypot(*v.velocity) / KNOT
        assert abs(msg.speed - speed) <= 0.05 + 1e-9  # 0.1 kn
        course = compass(math.atan2(v.velocity[1], v.velocity[0]))
        assert abs((msg.course - course + 180) % 360 - 180) <= 0.05 + 1e-9  # 0.1 degree
        assert msg.heading == round(compass(v.heading)) % 360  # 1 degree
        assert msg.second == int(r.t) % 60
        # and the receiver's local position is the truth to the resolution (0.19 m of latitude)
        assert math.dist(r.position, true_xy) < 0.25
    # class A every 10 s, class B every 30 s (over 2 kn)
    ta = [r.t for r, _ in reports if r.mmsi == MMSI_BASE]
    tb = [r.t for r, _ in reports if r.mmsi == MMSI_BASE + 1]
    assert np.allclose(np.diff(ta), 10.0) and np.allclose(np.diff(tb), 30.0)
    # the receiver was on before the run: each vessel's last report before t = 0 is heard at once
    assert -10.0 <= ta[0] < 0.0 and -30.0 <= tb[0] < 0.0
    assert rx.dimensions[MMSI_BASE] == (6, 6, 3, 3)  # the static reports (messages 5 and 24B)


def test_ais_loss_and_noise_are_seeded():
    vessels = (_vessel(0.0, 0.0, 2.0, 0.0, "a"),)
    settings = AisSettings(loss=0.5)
    runs = []
    for seed in (1, 1, 2):
        rx = AisReceiver(vessels, settings, LocalFrame(), np.random.default_rng(seed))
        got = []
        for k in range(2400):
            t = k * 0.25
            got += [r.position for r in rx.receive(t, (replace(vessels[0], center=tuple(vessels[0].center_at(t))),))]
        runs.append((got, rx.lost, rx.sent))
    assert runs[0] == runs[1] and runs[0] != runs[2]
    got, lost, sent = runs[0]
    assert 0.3 < lost / sent < 0.7


# Real-world sentences, as pyais's own tests decode them (M0r13n/pyais, tests/test_decode.py:
# test_msg_type_1_a, test_msg_type_3 and test_msg_type_18; pyais took them from the aishub.net feed).
REAL = [
    ("!AIVDM,1,1,,B,15M67FC000G?ufbE`FepT@3n00Sa,0*5C",
     dict(msg_type=1, mmsi=366053209, speed=0.0, lon=-122.341618, lat=37.802118, course=219.3, heading=1, second=59)),
    ("!AIVDM,1,1,,A,35NSH95001G?wopE`beasVk@0E5:,0*6F",
     dict(msg_type=3, mmsi=367581220, speed=0.1, lon=-122.3343, lat=37.8107, course=254.2, heading=217, second=40)),
    ("!AIVDM,1,1,,A,B5NJ;PP005l4ot5Isbl03wsUkP06,0*76",
     dict(msg_type=18, mmsi=367430530, speed=0.0, lon=-122.27, lat=37.79, course=0.0, heading=511, second=55)),
]


@pytest.mark.parametrize("sentence, want", REAL)
def test_real_world_sentences_decode(sentence, want):
    frame = LocalFrame((37.8, -122.3))
    rx = AisReceiver((), AisSettings(), frame, np.random.default_rng(0))
    r = rx.decode_report(0.0, [sentence])
    msg = decode(sentence)
    for key, value in want.items():
        got = getattr(msg, key)
        digits = len(repr(value).split(".")[-1]) if isinstance(value, float) else 0  # as pyais's tests state it
        assert (round(got, digits) if isinstance(value, float) else got) == value, key
    assert r.mmsi == want["mmsi"] and r.msg_type == want["msg_type"]
    # the report in the local frame: the position through the project's geodesy, the velocity from SOG/COG
    x, y = frame.to_local(msg.lat, msg.lon)
    assert r.position == pytest.approx((float(x), float(y)))
    assert math.hypot(*r.velocity) == pytest.approx(want["speed"] * KNOT)
    if want["speed"] > 0:
        assert compass(math.atan2(r.velocity[1], r.velocity[0])) == pytest.approx(want["course"])
    assert (r.heading is None) == (want["heading"] == 511)
    # encoding the decoded fields again gives the same payload: every field at its resolution
    fields = {k: v for k, v in msg.asdict().items() if v is not None}
    fields["type"] = fields["msg_type"]
    again = encode_dict(fields, talker_id="AI", sentence_type="VDM", radio_channel=sentence.split(",")[4])
    assert again[0].split(",")[5] == sentence.split(",")[5]


# -- radar and lidar -------------------------------------------------------------------------

def test_lidar_sees_a_vessel_within_range_and_not_beyond():
    sc = load_scenario(FERRY)
    lidar = Lidar(LidarSettings(range_noise=0.0), np.random.default_rng(0))
    near = (_vessel(40.0, 55.0, 0.0, 0.0, axes=(6.0, 2.0)),)
    scan = lidar.scan(0.0, (15.0, 55.0), near, sc.harbor)
    hit = scan.ranges[np.argmin(np.abs(scan.angles))]  # the beam due east
    assert hit == pytest.approx(40.0 - 6.0 - 15.0, abs=0.05)
    assert np.all(scan.ranges[np.isfinite(scan.ranges)] <= 100.0)
    water = Perceiver(sc, "fused")._water_mask(sc.harbor)
    clusters = lidar_clusters(scan.points(), water)
    assert len(clusters) == 1 and math.dist(clusters[0][0], (40.0, 55.0)) < 6.0
    far = (_vessel(140.0, 55.0, 0.0, 0.0),)  # 125 m away, beyond the 100 m range
    assert lidar_clusters(lidar.scan(1.0, (15.0, 55.0), far, sc.harbor).points(), water) == []


# -- the tracker -----------------------------------------------------------------------------

def _radar_run(vessels, seconds, lost_after=None, settings=None, seed=0):
    """Two vessels crossing in front of a radar at the origin: the tracker's tracks each scan."""
    from autoberth.perception.sensors import Radar
    from autoberth.scenario import Harbor

    harbor = Harbor(boundary=((-500.0, -500.0), (500.0, -500.0), (500.0, 500.0), (-500.0, 500.0)), obstacles=())
    radar = Radar(RadarSettings(clutter=0.0 if seed is None else 1.0), np.random.default_rng(seed or 0))
    tk = Tracker(settings or TrackerSettings(), radar.s.period)
    out = []
    for k in range(int(seconds / 2.5) + 1):
        t = 2.5 * k
        now = tuple(replace(v, center=tuple(v.center_at(t))) for v in vessels)
        if lost_after is None or t < lost_after:
            rets = [r for r in radar.scan(t, (0.0, 0.0), now, harbor) if r.source != "edge"]
            tk.update([tk.radar_detection(r, 2.0, 1.0) for r in rets])
        out.append((t, tk.tracks_at(t), now))
    return out


def test_tracker_confirms_crossing_vessels_with_their_velocity():
    vessels = (_vessel(-120.0, 60.0, 2.0, 0.0), _vessel(0.0, -60.0, 0.0, 1.5))
    run = _radar_run(vessels, 120.0)
    t, tracks, now = run[-1]
    assert len(tracks) == 2
    for v in now:
        tr = min(tracks, key=lambda tr: math.dist(tr.position, v.center))
        assert math.dist(tr.position, v.center) < 4.0
        assert math.dist(tr.velocity, v.velocity) < 0.3
        assert tr.sigma < 5.0
    # confirmed only after `confirm` detections: nothing on the first scans
    assert run[0][1] == [] and run[1][1] == []


def test_a_lost_track_grows_and_is_dropped():
    vessels = (_vessel(-120.0, 60.0, 2.0, 0.0),)
    settings = TrackerSettings(coast=30.0)  # a radar-only track: `coast`, not `delete_after`
    run = _radar_run(vessels, 100.0, lost_after=50.0, settings=settings, seed=None)
    sigma = {t: tracks[0].sigma for t, tracks, _ in run if tracks}
    assert sigma[45.0] < sigma[60.0] < sigma[75.0]  # held, and grown with the age of its last update
    assert max(t for t, tracks, _ in run if tracks) <= 50.0 + 30.0 + 2.5  # then dropped
    assert run[-1][1] == []


def test_the_controller_sees_tracks_grown_with_their_uncertainty():
    sc = load_scenario(FERRY)
    p = Perceiver(sc, "ais")
    w = World(sc)
    for k in range(121):
        seen = p.observe(0.25 * k, (15.0, 55.0, 0.0), w.traffic(0.25 * k), w.harbor)
    assert len(seen) == 1 and "MMSI" in seen[0].name
    tr = p.log[-1].tracks[0]
    a, b = seen[0].semi_axes
    assert a == pytest.approx(12.0 + 2.0 * tr.sigma) and b == pytest.approx(4.0 + 2.0 * tr.sigma)
    assert math.dist(seen[0].center, w.traffic(30.0)[0].center) < 8.0


# -- the modes -------------------------------------------------------------------------------

def _short(path, seconds=60.0):
    sc = load_scenario(path)
    return replace(sc, goal=replace(sc.goal, time_limit=seconds))


def test_same_seed_same_run_and_tracks_csv(tmp_path):
    sc = _short(FERRY)
    a = simulate(sc, perception="fused")
    b = simulate(sc, perception="fused")
    assert np.array_equal(a.eta, b.eta)
    m = write_outputs(a, tmp_path / "a")
    write_outputs(b, tmp_path / "b")
    assert (tmp_path / "a/tracks.csv").read_bytes() == (tmp_path / "b/tracks.csv").read_bytes()
    with open(tmp_path / "a/tracks.csv", newline="") as f:
        rows = list(csv.reader(f))
    assert tuple(rows[0]) == TRACKS_HEADER and len(rows) > 100
    assert m["perception"]["mode"] == "fused" and m["perception"]["false_tracks"] == 0
    other = simulate(replace(sc, perception=replace(sc.perception, seed=7)), perception="fused")
    assert not np.array_equal(other.eta, a.eta)


def test_truth_is_the_default_and_has_no_sensors(tmp_path):
    r = simulate(_short(ROOT / "scenarios/small.toml", 5.0))
    assert r.perception is None
    assert "perception" not in write_outputs(r, tmp_path)
    assert not (tmp_path / "tracks.csv").exists()
    with pytest.raises(ValueError, match="unknown perception 'sonar'"):
        simulate(ROOT / "scenarios/small.toml", perception="sonar")


BASE = ("name='x'\n[harbor]\nboundary=[[0,0],[100,0],[100,100],[0,100]]\n[start]\npose=[10,10,0]\n"
        "[goal]\npose=[90,90,0]\n[[traffic]]\nname='ferry'\ncenter=[50,20]\nsemi_axes=[5,2]\n")


@pytest.mark.parametrize("table, expect", [
    ("[perception]\nsonar = 1\n", "perception.sonar: unknown key 'sonar'"),
    ("[perception.ais]\nclass = 'C'\n", "perception.ais.class: must be one of A, B, none, got 'C'"),
    ("[perception.ais]\nvessels = { tug = 'B' }\n", "perception.ais.vessels.tug: no vessel is named 'tug'"),
    ("[perception.ais]\nloss = 1.5\n", "perception.ais.loss: must be >= 0 and at most 0.99, got 1.5"),
    ("[perception.radar]\nblind_zone = 800\n", "perception.radar.blind_zone: must be below"),
    ("[perception.lidar]\nrange = 150\n", "perception.lidar.range: must be > 0 and at most 100, got 150"),
    ("[perception.tracker]\nconfirm = 0\n", "perception.tracker.confirm: must be 1 to 50"),
    ("[perception]\nseed = -1\n", "perception.seed: must be an integer >= 0"),
    ("[perception]\ntraffic = 'sonar'\n", "perception.traffic: must be one of truth, ais, radar, fused, got 'sonar'"),
])
def test_bad_perception_tables_are_one_line(table, expect):
    with pytest.raises(ScenarioError) as exc:
        parse_scenario(tomllib.loads(BASE + table), "bad.toml")
    assert expect in str(exc.value) and "\n" not in str(exc.value)


def test_perception_table_is_read():
    sc = parse_scenario(tomllib.loads(
        BASE + "[perception]\nseed = 4\ntraffic = 'ais'\n[perception.ais]\nclass = 'B'\nvessels = { ferry = 'none' }\n"
        "[perception.radar]\nclutter = 0\n[perception.tracker]\nsemi_axes = [8, 3]\n"))
    p = sc.perception
    assert p.seed == 4 and p.traffic == "ais" and p.ais.class_of("ferry") == "none" and p.ais.class_of("other") == "B"
    assert p.radar.clutter == 0 and p.tracker.semi_axes == (8.0, 3.0)


def test_cli_perception_flag(tmp_path):
    r = subprocess.run([sys.executable, "-m", "autoberth.cli", "dock", "scenarios/small.toml", "--perception",
                        "sonar", "--out", str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "invalid choice: 'sonar'" in r.stderr
    r = subprocess.run([sys.executable, "-m", "autoberth.cli", "dock", "scenarios/small.toml", "--perception",
                        "radar", "--out", str(tmp_path)], cwd=ROOT, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    assert "perception radar:" in r.stdout
    assert json.loads((tmp_path / "metrics.json").read_text())["perception"]["tracks"] == 0
    assert (tmp_path / "tracks.csv").read_text().splitlines() == [",".join(TRACKS_HEADER)]


def test_suite_runs_take_the_perception(tmp_path):
    from autoberth import suite

    sc = _short(FERRY, 10.0)
    (task,) = suite.make_tasks([sc], tmp_path, perception="ais")
    assert task.perception == "ais" and not task.realtime
    assert all(t.realtime for t in suite.make_tasks([sc], tmp_path, random=1, realtime=True))
    row = suite.run_one(task)
    assert row["reason"] == "time limit" and "perception_mode" not in row
    assert (Path(task.out_dir) / "tracks.csv").read_text().startswith(",".join(TRACKS_HEADER))
    assert json.loads((Path(task.out_dir) / "metrics.json").read_text())["perception"]["mode"] == "ais"


# -- the map from the lidar ------------------------------------------------------------------

def test_the_lidar_finds_an_uncharted_dinghy_and_the_route_goes_round_it(tmp_path):
    from shapely.geometry import LineString, Polygon

    from autoberth import geometry
    from autoberth.api import route
    from autoberth.perception.measure import dinghy_scenario

    sc = dinghy_scenario()
    r = simulate(sc, perception="fused")
    assert r.docked
    found = [e for e in r.events if e["event"] == "sensed_obstacle"]
    sensed = [e for e in found if " grown: " not in e["detail"]]
    assert len(sensed) == 1 and sensed[0]["t"] <= 10.0  # found within 10 s of the start
    # seen from elsewhere as the boat goes round it, it grows (the lidar saw its near faces first)
    assert all(e["detail"].startswith("sensed-1 grown: ") for e in found if e not in sensed)
    k = int(round(sensed[0]["t"] / r.dt))
    dinghy = Polygon(sc.harbor.obstacles[-1])
    assert dinghy.distance(geometry.hull_polygon(r.eta[k], sc.vessel.length, sc.vessel.beam)) <= 100.0
    assert any(e["event"] == "replan" and "harbor changed" in e["detail"] and e["t"] == sensed[0]["t"]
               for e in r.events)
    # the margin to the true dinghy, every row: the route went round it with the safety margin
    gaps = [dinghy.distance(geometry.hull_polygon(eta, sc.vessel.length, sc.vessel.beam)) for eta in r.eta]
    assert min(gaps) >= sc.harbor.safety_margin
    # the chart the controller planned on had no dinghy at first: its first route crossed it
    charted = route(sc).path
    uncharted = route(replace(sc, harbor=Perceiver(sc, "fused").chart(sc.harbor))).path
    assert dinghy.distance(LineString(uncharted)) == 0.0 and dinghy.distance(LineString(charted)) > 0.0
    write_outputs(r, tmp_path)
    assert "sensed_obstacle" in (tmp_path / "events.csv").read_text()


def test_uncharted_must_name_an_obstacle():
    doc = tomllib.loads((ROOT / "scenarios/small.toml").read_text())
    doc["perception"] = {"uncharted": ["dinghy"]}
    with pytest.raises(ScenarioError, match=r"perception.uncharted\[0\]: no obstacle of harbor.obstacles is named"):
        parse_scenario(doc, "x.toml")
