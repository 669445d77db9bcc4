"""The CAN link: geodesy, the DBC codec and eq. 3.34, the lockstep plant, faults and the watchdog."""
import math
from dataclasses import replace

import numpy as np
import pytest

import autoberth
from autoberth import cli
from autoberth.bus.codec import (
    SETPOINT_MESSAGES,
    SETPOINT_SIGNALS,
    STATE_MESSAGES,
    Codec,
    eq334,
    heading_to_psi,
    psi_to_heading,
)
from autoberth.bus.geodesy import KROSSHOLMEN, LocalFrame, equirectangular_error, frame_for
from autoberth.bus.plant import CanPlant
from autoberth.bus.rig import BusFaults, garbage_frame, ramp_to_zero
from autoberth.control.mpc import MpcConfig

SMALL = "scenarios/small.toml"
DECEL = MpcConfig().stop_decel


# --- geodesy ------------------------------------------------------------------------------
@pytest.mark.parametrize("distance, expect", [(100.0, 0.35), (1000.0, 3.5), (5000.0, 18.5)])
def test_the_equirectangular_error_at_krossholmen(distance, expect):
    err = equirectangular_error(distance, KROSSHOLMEN)
    assert err == pytest.approx(expect, rel=0.03)


def test_the_exact_frame_inverts_itself_and_the_formula_is_eqs_330_to_333():
    exact, approx = LocalFrame(), LocalFrame(method="equirectangular")
    x, y = np.array([0.0, 120.0, -800.0, 4000.0]), np.array([0.0, -35.0, 600.0, 3000.0])
    xb, yb = exact.to_local(*exact.to_geodetic(x, y))
    assert np.max(np.hypot(xb - x, yb - y)) < 1e-6
    lat, lon = approx.to_geodetic(x, y)
    R, (lat0, lon0) = 6_371_000.0, KROSSHOLMEN
    assert np.allclose(lat, lat0 + y / R * 180 / math.pi, rtol=0, atol=1e-12)
    assert np.allclose(lon, lon0 + x / (R * math.cos(math.radians(lat0))) * 180 / math.pi, rtol=0, atol=1e-12)
    xa, ya = approx.to_local(lat, lon)
    assert np.allclose(xa, x, atol=1e-8) and np.allclose(ya, y, atol=1e-8)
    # 1 m north is 1 m north, to the metre's millionth
    lat1, lon1 = exact.to_geodetic(0.0, 1.0)
    assert float(lon1) == pytest.approx(lon0, abs=1e-12) and float(lat1) > lat0


def test_a_harbor_without_origin_is_placed_at_krossholmen():
    sc = autoberth.load_scenario(SMALL)
    assert sc.harbor.origin is None
    f = frame_for(sc.harbor)
    assert f.origin == KROSSHOLMEN and f.defaulted
    g = frame_for(replace(sc.harbor, origin=(10.0, 20.0)), "equirectangular")
    assert g.origin == (10.0, 20.0) and not g.defaulted and g.method == "equirectangular"
    with pytest.raises(ValueError, match="unknown geodesy"):
        LocalFrame(method="flat")


# --- eq. 3.34 and the codec -------------------------------------------------------------------
def test_eq334_rounds_half_away_from_zero_and_the_literal_reading_moves_one_step_out():
    cases = {0.0: 0, 0.49: 0, 0.5: 1, 1.5: 2, 2.5: 3, 2.4999: 2, -0.5: -1, -2.5: -3, -0.49: 0, 7.0: 7}
    for x, raw in cases.items():
        assert eq334(x) == raw, x
    assert round(2.5) == 2 and round(0.5) == 0  # Python's and cantools' rule: ties to even
    literal = {0.0: 0, 0.01: 1, -0.01: -1, 1.0: 2, 1.7: 2, -1.7: -2}
    for x, raw in literal.items():
        assert eq334(x, "literal") == raw, x
    with pytest.raises(ValueError):
        eq334(float("nan"))


def test_the_dbc_has_table_31s_twelve_setpoints_and_the_nmea_frames():
    codec = Codec()
    names = {s.name for m in SETPOINT_MESSAGES for s in codec.db.get_message_by_name(m).signals}
    assert names == set(SETPOINT_SIGNALS) and len(SETPOINT_SIGNALS) == 12
    for name, pgn, prio in (("PositionRapidUpdate", 129025, 2), ("VesselHeading", 127250, 2),
                            ("RateOfTurn", 127251, 2), ("COGSOGRapidUpdate", 129026, 2)):
        m = codec.db.get_message_by_name(name)
        assert m.is_extended_frame and (m.frame_id >> 8) & 0x3FFFF == pgn and m.frame_id >> 26 == prio
    scales = {s.name: s.scale for m in STATE_MESSAGES for s in codec.db.get_message_by_name(m).signals}
    assert scales["Latitude"] == 1e-7 and scales["Heading"] == 1e-4 and scales["Rate"] == 3.125e-8
    assert scales["COG"] == 1e-4 and scales["SOG"] == 0.01


def _signals(codec, message):
    return codec.db.get_message_by_name(message).signals


def round_trip_errors(seed=0, n=400) -> dict:
    """The largest |decoded - sent| of every signal over random values in range, small values
    (1e-3, 1e-4, and their negatives) and both ends of the range."""
    codec, rng = Codec(), np.random.default_rng(seed)
    worst = {}
    for message in (*SETPOINT_MESSAGES, *STATE_MESSAGES):
        sigs = [s for s in _signals(codec, message)
                if not s.name.startswith(("Reserved", "SID")) and not s.name.endswith("Reference")]
        for i in range(n + 6):
            values = {s.name: (s.maximum if s.name.startswith("Reserved") else 0) for s in _signals(codec, message)}
            for s in sigs:
                small = [1e-3, -1e-3, 1e-4, -1e-4, s.minimum, s.maximum]
                v = small[i - n] if i >= n else rng.uniform(s.minimum, s.maximum)
                values[s.name] = min(max(v, s.minimum), s.maximum) if s.minimum >= 0 or v >= s.minimum else v
            frame = codec.encode(message, values)
            name, decoded = codec.decode(frame)
            assert name == message
            for s in sigs:
                worst[s.name] = max(worst.get(s.name, 0.0), abs(decoded[s.name] - values[s.name]))
    assert not codec.clipped, codec.clipped
    return worst


def test_every_signal_round_trips_within_half_a_step():
    codec = Codec()
    scale = {s.name: s.scale for m in (*SETPOINT_MESSAGES, *STATE_MESSAGES) for s in _signals(codec, m)}
    worst = round_trip_errors()
    assert set(SETPOINT_SIGNALS) <= set(worst)
    for name, err in worst.items():
        assert err <= scale[name] / 2 * (1 + 1e-6), (name, err, scale[name])


def test_small_values_keep_their_sign_and_ties_follow_eq334_not_cantools():
    codec = Codec()
    base = {"HeadingSetPoint0": 1.0, "LatSpeedSetPoint0": 0.0, "LongSpeedSetPoint0": 0.0, "YawRateSetPoint0": 0.0}
    for v, raw in ((1e-3, 1), (-1e-3, -1), (4e-4, 0), (-6e-4, -1), (0.0025, 3), (-0.0025, -3), (0.0005, 1)):
        assert 0.0025 / 0.001 == 2.5 and 0.0005 / 0.001 == 0.5  # exact ties in binary
        raws = codec.raw("SetPoint0Motion", {**base, "LongSpeedSetPoint0": v})
        assert raws["LongSpeedSetPoint0"] == raw, v
        _, dec = codec.decode(codec.encode("SetPoint0Motion", {**base, "LongSpeedSetPoint0": v}))
        assert dec["LongSpeedSetPoint0"] == pytest.approx(raw * 1e-3, abs=1e-12)
    # cantools alone takes 2.5 to 2: the codec does not leave the setpoints to it
    msg = codec.db.get_message_by_name("SetPoint0Motion")
    data = msg.encode({**base, "LongSpeedSetPoint0": 0.0025}, strict=True)
    assert msg.decode(data, scaling=False)["LongSpeedSetPoint0"] == 2
    # the NMEA frames use cantools' rule: 2.5 steps of SOG -> 2
    sog = codec.raw("COGSOGRapidUpdate", {"SID": 0, "COGReference": 0, "Reserved1": 63, "COG": 0.0,
                                          "SOG": 0.025, "Reserved2": 65535})["SOG"]
    assert 0.025 / 0.01 == 2.5 and sog == 2


def test_out_of_range_values_are_clipped_and_counted():
    codec = Codec()
    values = {"HeadingSetPoint1": 1.0, "LatSpeedSetPoint1": -50.0, "LongSpeedSetPoint1": 40.0,
              "YawRateSetPoint1": 0.1}
    for _ in range(3):
        _, dec = codec.decode(codec.encode("SetPoint1Motion", values))
    assert dec["LongSpeedSetPoint1"] == pytest.approx(32.767) and dec["LatSpeedSetPoint1"] == pytest.approx(-32.767)
    assert codec.clipped == {"LongSpeedSetPoint1": 3, "LatSpeedSetPoint1": 3}
    codec.encode("PositionRapidUpdate", {"Latitude": 95.0, "Longitude": 0.0})
    assert codec.clipped["Latitude"] == 1
    with pytest.raises(ValueError):
        codec.encode("PositionRapidUpdate", {"Latitude": float("nan"), "Longitude": 0.0})


def test_headings_convert_without_jumps():
    for psi in (0.0, 1.0, math.pi / 2, -3.0, 3.1, 10.0):
        h = psi_to_heading(psi)
        assert 0 <= h < 2 * math.pi
        assert heading_to_psi(h, psi) == pytest.approx(psi, abs=1e-12)
    assert psi_to_heading(0.0) == pytest.approx(math.pi / 2)  # east is 090 true


def test_garbage_is_not_a_frame_of_the_dbc():
    codec, rng = Codec(), np.random.default_rng(0)
    for _ in range(500):
        assert codec.decode(garbage_frame(rng, codec.frame_ids)) is None
    good = codec.encode("PositionRapidUpdate", {"Latitude": 57.7, "Longitude": 11.8})
    import can

    short = can.Message(arbitration_id=good.arbitration_id, is_extended_id=True, data=bytes(good.data[:5]))
    assert codec.decode(short) is None


def test_bus_faults_are_validated():
    for bad in (dict(drop=1.5), dict(delay=0.3), dict(garbage=-0.1), dict(silent_after=-1.0),
                dict(seed=-1), dict(silent="some")):
        with pytest.raises(ValueError):
            BusFaults(**bad)


def test_the_stop_ramp_never_exceeds_the_limit_on_the_bus_grid():
    nu = np.array([1.2345, -0.4321, 0.1234])
    codec = Codec()
    prev = None
    for _ in range(40):
        values = {"HeadingSetPoint0": 0.0, "LatSpeedSetPoint0": -nu[1], "LongSpeedSetPoint0": nu[0],
                  "YawRateSetPoint0": -nu[2]}
        _, d = codec.decode(codec.encode("SetPoint0Motion", values))
        bus = np.array([d["LongSpeedSetPoint0"], -d["LatSpeedSetPoint0"], -d["YawRateSetPoint0"]])
        if prev is not None:
            assert np.all(np.abs(bus - prev) / 0.25 <= np.array(DECEL) + 1e-9)
        prev, nu = bus, ramp_to_zero(bus, DECEL, 0.25)
    assert not np.any(prev)


# --- the plant over the bus ---------------------------------------------------------------------
def _short(scenario, time_limit):
    return replace(scenario, goal=replace(scenario.goal, time_limit=time_limit))


def _kinematic(scenario, faults=None):
    """The CAN plant driving the kinematic plant (its runs follow the commands exactly)."""
    return CanPlant.for_scenario(0.25, scenario, underlying="kinematic", faults=faults)


def test_the_can_plant_docks_small():
    sc = autoberth.load_scenario(SMALL)
    m = autoberth.dock(sc, plant=_kinematic(sc)).metrics()
    assert m["docked"] and not m["collision"], m["reason"]
    assert m["final_position_error_m"] < 0.1
    bus = m["bus"]
    assert bus["underlying_plant"] == "kinematic" and bus["origin_defaulted"] and bus["geodesy"] == "wgs84"
    assert bus["dropped_total"] == 0 and bus["watchdog_stops"] == 0 and bus["stop_reason"] is None
    assert bus["received"] == bus["sent"] and not bus["clipped"]


def test_with_loss_and_delay_it_still_docks_and_counts_them():
    sc = autoberth.load_scenario(SMALL)
    m = autoberth.dock(sc, plant=_kinematic(sc, BusFaults(drop=0.05, delay=0.05, seed=3))).metrics()
    assert m["docked"] and not m["collision"], m["reason"]
    bus = m["bus"]
    assert bus["dropped_total"] > 0 and bus["delayed_total"] > 0 and 0 < bus["max_delay_s"] <= 0.05
    sent, received = sum(bus["sent"].values()), sum(bus["received"].values())
    # every frame not dropped arrived, once (but those still delayed when the run ended)
    assert received == sent - bus["dropped_total"] - bus["in_flight_at_end"]
    assert bus["dropped_total"] == pytest.approx(0.05 * sent, rel=0.35)


def test_plant_can_is_the_dynamic_plant_behind_a_bus():
    sc = _short(autoberth.load_scenario(SMALL), 10.0)
    direct, bus = autoberth.simulate(sc, plant="dynamic"), autoberth.simulate(sc, plant="can")
    assert bus.plant_stats["underlying_plant"] == "dynamic" and len(bus.t) == len(direct.t) == 41
    # the same boat: apart by the bus's rounding and the rig's own 50 Hz clock only (a setpoint
    # lands on the next 20 ms tick: at the start, accelerating to the harbor's limit, that is
    # about 10 cm and 0.013 rad in 10 s; a kinematic boat behind the bus would be metres apart)
    assert np.max(np.hypot(*(bus.eta[:, :2] - direct.eta[:, :2]).T)) < 0.15
    assert np.max(np.abs(bus.eta[:, 2] - direct.eta[:, 2])) < 0.02


def test_plant_can_with_its_default_dynamic_plant_docks_small_through_loss_and_delay():
    run = autoberth.dock(autoberth.load_scenario(SMALL), plant="can", bus=BusFaults(drop=0.05, delay=0.05))
    m = run.metrics()
    assert run.docked and not m["collision"], run.reason
    # the bounds in weather (a lossy, late bus is a disturbance too): 0.3 m and 3 deg
    assert m["final_position_error_m"] <= 0.3 and m["final_heading_error_deg"] <= 3.0
    bus = m["bus"]
    assert bus["underlying_plant"] == "dynamic" and bus["dropped_total"] > 0 and bus["watchdog_stops"] == 0
    assert bus["stop"] is None and m["velocity_mismatch"]["steps"] > 0  # the rig's periods, counted


def test_a_silent_bus_stops_the_dynamic_boat_within_the_limit_of_the_true_boat():
    sc = _short(autoberth.load_scenario(SMALL), 40.0)
    cfg = MpcConfig.for_plant("can")
    run = autoberth.dock(sc, plant="can", bus=BusFaults(silent_after=15.0, drop=0.05, delay=0.05))
    assert run.reason == "bus silent"
    stop = run.metrics()["bus"]["stop"]
    assert stop["limit"] == pytest.approx(cfg.stop_decel)  # derived from the boat (MpcConfig.for_plant)
    assert stop["ramp"] == pytest.approx([0.5 * a for a in cfg.stop_decel])
    assert stop["within_limit_commanded"] and stop["within_limit_true"], stop
    assert stop["true_speed_at_end_mps"] < 0.1


def test_a_silent_bus_ends_in_a_controlled_stop_within_the_deceleration_limit():
    sc = _short(autoberth.load_scenario(SMALL), 60.0)
    plant = CanPlant.for_scenario(0.25, sc, underlying="kinematic", faults=BusFaults(silent_after=12.0))
    run = autoberth.dock(sc, plant=plant)
    assert run.reason == "bus silent" and run.result.t[-1] < 30.0
    bus = run.metrics()["bus"]
    assert bus["watchdog_stops"] == 1 and bus["stale_state_episodes"] == 1
    assert [e["event"] for e in bus["events"]] == ["bus_watchdog", "bus_silent_stop"]
    t_stop = bus["events"][0]["t"]
    assert 12.75 <= t_stop <= 13.0 + 1e-9  # the state is older than 0.75 s
    cmd = plant.command_log  # t, u, v, r sent for each period
    after = cmd[cmd[:, 0] >= t_stop - 0.25 - 1e-9]  # from the last command before the stop
    decel = np.abs(np.diff(after[:, 1:], axis=0)) / 0.25
    # the MPC's last command is off the bus grid by up to half a step, the stop's are on it
    half_step = 0.5 * np.array([1e-3, 1e-3, 1e-4]) / 0.25
    assert decel.max() > 0 and np.all(decel <= np.array(DECEL) + half_step + 1e-9), decel.max(axis=0)
    assert np.all(decel[1:] <= np.array(DECEL) + 1e-9)
    assert not np.any(cmd[-1, 1:])
    log = plant.rig_log  # every 50 ms tick: t, true x, y, psi, command applied, true u, v, r
    per_period = log[::5][log[::5, 0] >= t_stop - 1e-9]  # the row at t_stop: the MPC's last command
    true_decel = np.abs(np.diff(per_period[:, 7:10], axis=0)) / 0.25
    assert np.all(true_decel <= np.array(DECEL) + 1e-9), true_decel.max(axis=0)
    assert not np.any(log[-1, 7:10])  # the boat is stopped


def test_when_nothing_gets_through_the_rig_stops_the_boat_itself():
    sc = _short(autoberth.load_scenario(SMALL), 60.0)
    plant = CanPlant.for_scenario(0.25, sc, underlying="kinematic",
                                  faults=BusFaults(silent_after=12.0, silent="all"))
    run = autoberth.dock(sc, plant=plant)
    bus = run.metrics()["bus"]
    assert run.reason == "bus silent" and bus["rig_watchdog_stops"] == 1 and bus["watchdog_stops"] == 1
    log = plant.rig_log
    cmd = log[log[:, 0] >= 12.0][:, 4:7]  # what the rig applied every 50 ms tick
    assert np.all(np.abs(np.diff(cmd, axis=0)) <= np.array(DECEL) * 0.25 + 1e-9)  # one stop step a period


def test_garbage_frames_are_ignored_and_counted():
    sc = _short(autoberth.load_scenario(SMALL), 10.0)
    clean = autoberth.simulate(sc, plant=_kinematic(sc))
    noisy = autoberth.simulate(sc, plant=_kinematic(sc, BusFaults(garbage=0.3, seed=1)))
    assert noisy.plant_stats["garbage_ignored"] > 50
    assert noisy.plant_stats["garbage_ignored"] == noisy.plant_stats["garbage_sent"]
    assert np.array_equal(clean.eta, noisy.eta)  # garbage changes nothing


def test_the_same_seed_gives_the_same_run():
    sc = _short(autoberth.load_scenario(SMALL), 15.0)
    faults = BusFaults(drop=0.1, delay=0.15, garbage=0.05, seed=7)
    a = autoberth.simulate(sc, plant="can", bus=faults)
    b = autoberth.simulate(sc, plant="can", bus=faults)
    c = autoberth.simulate(sc, plant="can", bus=replace(faults, seed=8))
    assert np.array_equal(a.eta, b.eta) and np.array_equal(a.nu, b.nu)
    sa, sb = dict(a.plant_stats), dict(b.plant_stats)
    sa.pop("underlying"), sb.pop("underlying")
    assert sa == sb
    assert not np.array_equal(a.eta, c.eta)


def test_bus_settings_need_the_can_plant():
    with pytest.raises(ValueError, match="plant='can'"):
        autoberth.simulate(SMALL, bus=BusFaults(drop=0.1))


# --- the command line ----------------------------------------------------------------------------
def _one_line(capsys, argv):
    assert cli.main(argv) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_a_missing_socketcan_interface_gives_one_line(capsys):
    line = _one_line(capsys, ["rig", SMALL, "--bus", "socketcan", "--channel", "autoberth-missing0"])
    assert "--bus socketcan --channel autoberth-missing0: cannot open the CAN interface" in line


def test_bad_bus_flags_give_one_line(capsys, tmp_path):
    for argv, expect in ((["--bus-drop", "1.5"], "--bus-drop: must be a probability"),
                         (["--bus-delay", "0.5"], "--bus-delay: must be in [0, 0.2] s"),
                         (["--bus-silent-at", "nan"], "--bus-silent-at: must be a time"),
                         (["--bus-garbage", "-1"], "--bus-garbage: must be a probability")):
        assert expect in _one_line(capsys, ["dock", SMALL, "--out", str(tmp_path), *argv])
    assert "--duration: must be > 0" in _one_line(capsys, ["rig", SMALL, "--bus", "virtual", "--duration", "0"])


def test_the_standalone_rig_runs_on_a_virtual_bus(capsys):
    assert cli.main(["rig", SMALL, "--bus", "virtual", "--channel", "autoberth-test", "--duration", "0.3",
                     "--underlying", "kinematic"]) == 0
    out = capsys.readouterr()
    assert "sent 14 state frames" in out.out  # t = 0, then 0.05 ... 0.3 s and "Krossholmen" in out.err
