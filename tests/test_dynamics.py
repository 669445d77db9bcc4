"""The dynamic plant: hull, wind, gusts, current, drives, allocation, rig, sensors, vessel files,
the command line, and a closed loop (docs/vessel-model.md)."""
import dataclasses as dc
import json
import math
from pathlib import Path

import numpy as np
import pytest

import autoberth
import autoberth.api
from autoberth import cli
from autoberth.control.mpc import (
    DEFAULT_WEIGHTS,
    PLANT_ACCEL_SHARE,
    PLANT_APPROACH_BUFFER,
    PLANT_TRAFFIC_BUFFER,
    PLANT_TRAFFIC_LAG,
    MpcConfig,
)
from autoberth.plants import PLANTS, DynamicPlant, Setpoint, check_environment, make_plant
from autoberth.plants.dynamics import Allocation, Boat, Hull
from autoberth.plants.report import capability
from autoberth.plants.vessel_model import DEFAULT_VESSEL, VesselError, load_vessel
from autoberth.plants.weather import GUST_BAND, Gusts, blendermann, norsok_spectrum
from autoberth.scenario import Environment, Sensors

ROOT = Path(__file__).resolve().parents[1]
VESSEL = load_vessel(DEFAULT_VESSEL)


def run_boat(boat: Boat, seconds: float, tau=(0.0, 0.0, 0.0), h=0.02):
    for _ in range(int(round(seconds / h))):
        boat.demand(tau)
        boat.advance(h)
    return boat


def surge_balance(force: float) -> float:
    """u with X_u u + X_uu u^2 = force."""
    d = VESSEL.damping
    return (-d.X_u + math.sqrt(d.X_u ** 2 + 4 * d.X_uu * force)) / (2 * d.X_uu)


# -- hull and drives ---------------------------------------------------------------------------

def test_steady_speed_matches_the_thrust_drag_balance():
    boat = Boat(VESSEL)
    boat.reset((0.0, 0.0, 0.0))
    run_boat(boat, 120.0, tau=(1000.0, 0.0, 0.0))  # 500 N a drive: in gear, above the least thrust
    assert boat.nu[0] == pytest.approx(surge_balance(1000.0), rel=2e-3)
    assert abs(boat.nu[1]) < 1e-6 and abs(boat.nu[2]) < 1e-6
    # the drag figures the vessel file quotes: 0.43 kN at 1 m/s, 1.45 kN at 2 m/s
    assert surge_balance(428.0) == pytest.approx(1.0, abs=1e-3)
    assert surge_balance(1446.0) == pytest.approx(2.0, abs=1e-3)


def test_zero_thrust_in_a_current_drifts_at_the_current_speed():
    env = Environment(current=(0.3, -0.2))
    boat = Boat(VESSEL, env)
    boat.reset((0.0, 0.0, math.radians(30.0)))
    run_boat(boat, 900.0)  # the linear damping's time constant at low speed is m11 / X_u = 107 s
    psi = boat.eta[2]
    u, v = boat.nu[:2]
    world = (u * math.cos(psi) - v * math.sin(psi), u * math.sin(psi) + v * math.cos(psi))
    assert world == pytest.approx((0.3, -0.2), abs=2e-3)
    assert all(d.gear == 0 for d in boat.drives)


def test_a_turn_on_the_spot_in_a_current_stays_with_its_water_parcel():
    # at rest in the water (nu = nu_c) and turning at r: no force acts across the current, so the
    # hull turns on the spot of its water parcel, which drifts with the current
    hull, r, current = Hull(VESSEL), 0.1, (0.3, 0.0)
    psi0 = math.radians(30.0)
    uc, vc = (math.cos(psi0) * current[0] + math.sin(psi0) * current[1],
              -math.sin(psi0) * current[0] + math.cos(psi0) * current[1])
    s = (5.0, -3.0, psi0, uc, vc, r)
    tau = (0.0, 0.0, hull.damping(0.0, 0.0, r)[2])  # the yaw moment that holds r; nothing else
    # the force balance: u_r, v_r stay zero (u_dot, v_dot only turn nu_c with the boat)
    d = hull.derivative(s, tau, current)
    assert d[3] - r * vc == pytest.approx(0.0, abs=1e-12)
    assert d[4] + r * uc == pytest.approx(0.0, abs=1e-12)
    assert d[5] == pytest.approx(0.0, abs=1e-12)
    h, seconds = 0.02, 30.0
    for _ in range(int(round(seconds / h))):
        s = hull.rk4(s, tau, current, h)
    parcel = (5.0 + current[0] * seconds, -3.0 + current[1] * seconds)
    assert math.hypot(s[0] - parcel[0], s[1] - parcel[1]) <= 0.01
    assert s[5] == pytest.approx(r, abs=1e-9)
    assert s[2] == pytest.approx(psi0 + r * seconds, abs=1e-6)


def test_a_10_mps_beam_wind_gives_1_65_kn_and_the_expected_drift():
    # heading east, wind from north (compass 0): it blows south, onto the starboard side
    X, Y, N = blendermann(0.0, 10.0, VESSEL.windage, VESSEL.hull.length)
    assert Y == pytest.approx(-0.5 * 1.224 * 100 * 0.9 * 30.0, rel=1e-9)  # -1652 N: pushed south
    assert abs(Y) == pytest.approx(1650.0, rel=0.01) and abs(X) < 1e-9
    # the same wind from the east, head on: pushed back, no side force
    X2, Y2, _ = blendermann(10.0, 0.0, VESSEL.windage, VESSEL.hull.length)
    assert X2 == pytest.approx(-0.5 * 1.224 * 100 * 0.55 * 11.0) and abs(Y2) < 1e-9
    # a wind from port mirrors one from starboard
    assert blendermann(3.0, -7.0, VESSEL.windage, 12.5) == pytest.approx(
        tuple(s * f for s, f in zip((1, -1, -1), blendermann(3.0, 7.0, VESSEL.windage, 12.5))))
    # drift: no yaw moment at the beam (s_L = 0), drives in neutral, heading held by symmetry
    v = dc.replace(VESSEL, windage=dc.replace(VESSEL.windage, lateral_centroid=0.0))
    boat = Boat(v, Environment(wind=(10.0, 0.0)))
    boat.reset((0.0, 0.0, 0.0))
    run_boat(boat, 120.0)
    drift = -boat.nu[1]
    d = v.damping
    vs = np.linspace(0.3, 0.7, 40001)  # balance with the relative wind 10 - drift
    balance = d.Y_v * vs + d.Y_vv * vs ** 2 - 0.5 * 1.224 * 0.9 * 30.0 * (10.0 - vs) ** 2
    assert drift == pytest.approx(vs[np.argmin(np.abs(balance))], abs=2e-3)
    assert 0.45 < drift < 0.6  # vessel-model.md: "about 0.56 m/s" before the relative-wind loss
    assert abs(boat.eta[2]) < 1e-6


# -- gusts -------------------------------------------------------------------------------------

def test_gusts_are_seeded_and_have_the_norsok_variance():
    t = np.arange(0.0, 4 * 3600.0, 0.5)
    a, b, c = Gusts(8.0, seed=1), Gusts(8.0, seed=1), Gusts(8.0, seed=2)
    sa = a.series(t)
    assert np.array_equal(sa, b.series(t))
    assert not np.allclose(sa, c.series(t))
    assert a.speed(12.3) == b.speed(12.3) != c.speed(12.3)
    # the series' variance is the spectrum's over the simulated band
    f = np.geomspace(*GUST_BAND, 200001)
    s = norsok_spectrum(f, 8.0)
    band = float(np.sum(0.5 * (s[1:] + s[:-1]) * np.diff(f)))
    assert a.variance == pytest.approx(band, rel=0.05)
    assert np.var(sa) == pytest.approx(a.variance, rel=0.15)
    assert np.mean(sa) == pytest.approx(8.0, abs=0.15)
    # the spectrum itself: 320 (U/10)^2 at f -> 0, decaying
    assert norsok_spectrum(1e-15, 8.0) == pytest.approx(320 * 0.64, rel=1e-4)
    assert norsok_spectrum(0.1, 8.0) < norsok_spectrum(0.01, 8.0)


def test_a_gusting_wind_moves_the_boat_the_same_way_every_time():
    env = Environment(wind=(8.0, math.radians(90.0)), gusts=True, seed=4)
    runs = [run_boat(Boat(VESSEL, env), 30.0).state for _ in range(2)]
    assert runs[0] == runs[1]
    calm = run_boat(Boat(VESSEL, dc.replace(env, gusts=False)), 30.0).state
    assert runs[0] != calm


# -- allocation --------------------------------------------------------------------------------

def test_allocation_reproduces_a_feasible_demand_and_saturates_an_infeasible_one():
    alloc = Allocation(VESSEL)
    d = VESSEL.drives
    for tau in ((2000.0, 500.0, 1000.0), (0.0, 3000.0, 0.0), (0.0, 0.0, 10000.0), (-5000.0, -800.0, -4000.0)):
        f = alloc.solve(tau)
        assert alloc.achieved(f) == pytest.approx(tau, rel=1e-6, abs=1e-6)
    def feasible(f):
        for fx, fy in ((f[0], f[1]), (f[2], f[3])):
            assert abs(fy) <= math.tan(d.max_angle) * abs(fx) + 1e-6
            assert math.hypot(fx, fy) <= (d.max_thrust if fx >= 0 else d.reverse_ratio * d.max_thrust) + 1e-6
        assert abs(f[4]) <= VESSEL.bow_thruster.max_thrust + 1e-9
    f = alloc.solve((1e5, 0.0, 0.0))  # beyond the drives: full ahead, nothing else
    feasible(f)
    assert alloc.achieved(f) == pytest.approx((2 * d.max_thrust, 0.0, 0.0), rel=1e-3, abs=1.0)
    f = alloc.solve((-1e5, 0.0, 0.0))
    assert alloc.achieved(f)[0] == pytest.approx(-2 * d.reverse_ratio * d.max_thrust, rel=1e-3)
    f = alloc.solve((3000.0, 1e5, 500.0))  # too much sway: surge and yaw kept, sway saturated
    feasible(f)
    got = alloc.achieved(f)
    assert got[0] == pytest.approx(3000.0, rel=1e-6) and got[2] == pytest.approx(500.0, rel=1e-6)
    assert 4000.0 < got[1] < 1e5


# -- the rig and the plant ---------------------------------------------------------------------

def track(plant: DynamicPlant, nu, seconds: float, history=None):
    """Send the constant setpoint ``nu`` for ``seconds``; the last measurement (and every one
    appended to ``history``)."""
    nu = np.asarray(nu, float)
    for _ in range(int(round(seconds / plant.dt))):
        eta0 = plant.eta_true
        c, s = math.cos(eta0[2]), math.sin(eta0[2])
        eta1 = eta0 + plant.dt * np.array([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]])
        m = plant.step(nu, Setpoint(eta0=eta0, nu0=nu, eta1=eta1, nu1=nu))
        if history is not None:
            history.append(m.nu)
    return m


@pytest.mark.parametrize("nu", [(1.0, 0.0, 0.0), (0.0, 0.2, 0.0), (0.5, 0.0, 0.05)])
def test_the_rig_tracks_a_constant_velocity_setpoint(nu):
    plant = DynamicPlant(0.25, vessel=VESSEL)
    plant.reset((0.0, 0.0, 0.0))
    seen = []
    track(plant, nu, 80.0, seen)
    last = np.array(seen[-80:])  # the last 20 s
    assert last.mean(axis=0) == pytest.approx(nu, abs=0.005)
    # at 1 m/s each drive would need 214 N, less than the least thrust in gear (330 N): they
    # go in and out of gear, and the speed wanders by about 2 %
    assert np.abs(last - nu).max() < 0.03
    assert plant.stats()["rig"]["saturated_ticks"]["X"] < 200


def test_the_rig_integrates_out_a_beam_current_and_wind():
    env = Environment(current=(0.0, 0.3), wind=(8.0, math.radians(0.0)))
    plant = DynamicPlant(0.25, vessel=VESSEL, environment=env)
    plant.reset((0.0, 0.0, 0.0))
    m = track(plant, (1.0, 0.0, 0.0), 90.0)
    assert m.nu == pytest.approx((1.0, 0.0, 0.0), abs=0.02)
    stats = plant.stats()
    assert stats["environment"]["current_mps"] == [0.0, 0.3]
    assert stats["velocity_mismatch"]["steps"] == 360


def test_sensors_are_seeded_noisy_and_late():
    sensors = Sensors(position_noise=0.1, heading_noise=0.01, latency=0.5, seed=7)
    plants = [DynamicPlant(0.25, vessel=VESSEL, sensors=sensors) for _ in range(3)]
    plants[2] = DynamicPlant(0.25, vessel=VESSEL, sensors=dc.replace(sensors, seed=8))
    ms = []
    for p in plants:
        p.reset((0.0, 0.0, 0.0))
        ms.append(track(p, (1.0, 0.0, 0.0), 20.0))
    assert np.array_equal(ms[0].eta, ms[1].eta) and not np.array_equal(ms[0].eta, ms[2].eta)
    # half a second late: about 0.5 m behind at 1 m/s, within the noise
    assert plants[0].eta_true[0] - ms[0].eta[0] == pytest.approx(0.5, abs=0.4)
    assert ms[0].nu[0] == pytest.approx(1.0, abs=0.02)


def test_make_plant_builds_the_dynamic_plant_from_a_scenario():
    sc = autoberth.load_scenario(ROOT / "scenarios" / "small.toml")
    windy = dc.replace(sc, environment=Environment(wind=(6.0, 1.0)))
    plant = make_plant("dynamic", 0.25, scenario=windy)
    assert isinstance(plant, DynamicPlant) and plant.boat.wind_speed == 6.0
    assert PLANTS["dynamic"] is DynamicPlant
    check_environment(windy, "dynamic")  # accepted
    with pytest.raises(autoberth.ScenarioError, match="kinematic plant has no wind"):
        check_environment(windy, "kinematic")
    with pytest.raises(ValueError, match="takes no vessel file"):
        make_plant("kinematic", 0.25, vessel=VESSEL)


def test_the_capability_matches_the_analytic_top_speed():
    cap = capability(VESSEL)
    assert cap.top_ahead == pytest.approx(surge_balance(2 * VESSEL.drives.max_thrust), rel=0.01)
    assert 0.5 < cap.top_sideways < 2.0 and cap.stop_distance < 5.0
    assert cap.accel_yaw < 0.15  # the MPC's stop_decel for yaw is beyond this boat


# -- vessel files ------------------------------------------------------------------------------

def bad_vessel(tmp_path, old: str, new: str) -> Path:
    text = (DEFAULT_VESSEL).read_text()
    assert old in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(old, new, 1))
    return path


@pytest.mark.parametrize("old, new, message", [
    ("mass = 12900.0", "mas = 12900.0", "hull.mas: unknown key 'mas' (did you mean 'mass'?)"),
    ("mass = 12900.0", "mass = -5", "hull.mass: must be > 0, got -5"),
    ("mass = 12900.0", 'mass = "heavy"', "hull.mass: expected a number, got a string"),
    ("reverse_ratio = 0.6", "reverse_ratio = 1.5", "drives.reverse_ratio: must be <= 1, got 1.5"),
    ("X_udot = -1290.0", "X_udot = 1290.0", "added_mass.X_udot: must be <= 0, got 1290"),
    ("[bow_thruster]", "[bow_thrusters]",
     "bow_thrusters: unknown key 'bow_thrusters' (did you mean 'bow_thruster'?)"),
])
def test_a_bad_vessel_file_gets_one_line(tmp_path, old, new, message):
    path = bad_vessel(tmp_path, old, new)
    with pytest.raises(VesselError) as exc:
        load_vessel(path)
    assert str(exc.value) == f"{path}: {message}"
    assert isinstance(exc.value, autoberth.ScenarioError)


def test_a_missing_vessel_file_gets_one_line(tmp_path):
    with pytest.raises(VesselError) as exc:
        load_vessel(tmp_path / "nope.toml")
    assert str(exc.value) == f"{tmp_path / 'nope.toml'}: file not found"


def test_dock_with_a_bad_vessel_exits_2_with_one_line(tmp_path, capsys):
    path = bad_vessel(tmp_path, "mass = 12900.0", "mass = -5")
    code = cli.main(["dock", str(ROOT / "scenarios" / "small.toml"), "--plant", "dynamic",
                     "--vessel", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == cli.EXIT_BAD_INPUT
    assert err == f"autoberth: {path}: hull.mass: must be > 0, got -5\n"
    code = cli.main(["dock", str(ROOT / "scenarios" / "small.toml"), "--vessel", str(path),
                     "--out", str(tmp_path / "out")])
    assert code == cli.EXIT_BAD_INPUT and capsys.readouterr().err.count("\n") == 1
    assert not (tmp_path / "out" / "metrics.json").exists()


def test_autoberth_vessel_prints_the_capability_table(capsys):
    assert cli.main(["vessel"]) == 0
    out = capsys.readouterr().out
    assert "top speed sideways (m/s)" in out and "beyond the plant" in out


# -- closed loop -------------------------------------------------------------------------------

def test_the_mpc_settings_for_the_plant_are_derived_from_the_vessel_model():
    base = MpcConfig()
    assert MpcConfig.for_plant("kinematic") == base  # the kinematic plant: bit-identical runs
    assert MpcConfig.for_plant("can", base=base) != base  # the CAN plant drives the dynamic one
    cfg = MpcConfig.for_plant("dynamic", VESSEL)
    cap, share = capability(VESSEL), PLANT_ACCEL_SHARE
    plant = (share * cap.accel_ahead, share * cap.accel_sideways, share * cap.accel_yaw)
    assert cfg.stop_decel == pytest.approx(tuple(min(b, p) for b, p in zip(base.stop_decel, plant)))
    assert cfg.stop_decel[2] == pytest.approx(share * cap.accel_yaw) and cfg.stop_decel[2] < 0.05
    w = cfg.full_weights()
    assert w["acc_r"] == pytest.approx(DEFAULT_WEIGHTS["acc_r"] * (0.15 / cfg.stop_decel[2]) ** 2)
    assert w["acc_v"] == pytest.approx(DEFAULT_WEIGHTS["acc_v"] * (0.25 / cfg.stop_decel[1]) ** 2)
    assert w["sway_acc"] / DEFAULT_WEIGHTS["sway_acc"] == pytest.approx(w["acc_v"] / DEFAULT_WEIGHTS["acc_v"])
    assert w["acc_u"] == DEFAULT_WEIGHTS["acc_u"]  # surge deceleration is not the limit
    horizon = base.sizes.horizon * base.sizes.dt
    assert cfg.yaw_rate_max == pytest.approx(min(cfg.stop_decel[2] * horizon / 2, 0.9 * cap.yaw_rate_at_cruise))
    assert cfg.sway_max == pytest.approx(min(cfg.stop_decel[1] * horizon / 2, 0.9 * cap.top_sideways))
    # the MPC's Vessel is the scenario's, narrowed; the kinematic settings leave it as it is
    sc = autoberth.load_scenario(ROOT / "scenarios" / "small.toml")
    mv = cfg.vessel_for(sc.vessel)
    assert mv.yaw_rate == pytest.approx(cfg.yaw_rate_max) and mv.yaw_rate < sc.vessel.yaw_rate
    assert (mv.length, mv.beam, mv.surge) == (sc.vessel.length, sc.vessel.beam, sc.vessel.surge)
    assert base.vessel_for(sc.vessel) is sc.vessel
    # a boat that turns more slowly gets a gentler MPC: the numbers follow the vessel file
    heavy = dc.replace(VESSEL, hull=dc.replace(VESSEL.hull, yaw_inertia=2 * VESSEL.hull.yaw_inertia))
    slow = MpcConfig.for_plant("dynamic", heavy)
    assert slow.stop_decel[2] == pytest.approx(share * capability(heavy).accel_yaw)
    assert slow.stop_decel[2] < cfg.stop_decel[2]
    assert slow.full_weights()["acc_r"] > w["acc_r"] and slow.yaw_rate_max < cfg.yaw_rate_max
    # a boat that lags its commands slows sooner near obstacles and at the berth
    assert cfg.slow_zone == (base.slow_zone[0] + 0.5, base.slow_zone[1] / 2, base.slow_zone[2] / 2)
    # along them no faster than the kinematic slow zone allows: it drifts off its line as it passes
    assert base.slow_zone_along is not None and cfg.slow_zone_along == base.slow_zone
    assert cfg.give_way and not base.give_way  # it stops for crossing traffic rather than race it
    assert cfg.berthing == (base.berthing[0] / 2, base.berthing[1] / 2)
    assert cfg.approach_buffer == PLANT_APPROACH_BUFFER > base.approach_buffer
    # it keeps farther from moving vessels (it dodges later than it plans), not from moored ones
    from autoberth.control.problem import ProblemSpec
    from autoberth.scenario import Traffic

    spec, kin = ProblemSpec.of(sc, cfg), ProblemSpec.of(sc, base)
    ferry = Traffic(center=(0.0, 0.0), velocity=(0.0, 1.0), semi_axes=(12.0, 4.0), heading=0.0)
    fast = Traffic(center=(0.0, 0.0), velocity=(3.0, 0.0), semi_axes=(8.0, 3.0), heading=0.0)
    moored = Traffic(center=(0.0, 0.0), velocity=(0.0, 0.0), semi_axes=(6.0, 2.2), heading=0.0)
    # every plant keeps harbor.traffic_margin (hull to hull) from moving vessels: the ellipse
    # grows by what it asks beyond the safety margin, or by the plant's lag, whichever is more
    keep = sc.harbor.traffic_margin - sc.harbor.safety_margin
    assert spec.vessel_margin == kin.vessel_margin == pytest.approx(keep) and keep > 0
    assert spec.traffic_margin(ferry) == pytest.approx(max(PLANT_TRAFFIC_BUFFER, PLANT_TRAFFIC_LAG * 1.0, keep))
    assert spec.traffic_margin(fast) == pytest.approx(max(PLANT_TRAFFIC_LAG * 3.0, keep))
    assert spec.traffic_margin(fast) > kin.traffic_margin(fast)  # the lagging boat keeps more
    assert spec.traffic_margin(moored) == kin.traffic_margin(moored) == 0.0
    assert kin.traffic_margin(ferry) == kin.traffic_margin(fast) == pytest.approx(keep)


def test_dock_uses_the_settings_for_its_plant(monkeypatch):
    seen = []
    real = autoberth.api.Controller

    def spy(scenario, solver, config):
        seen.append((scenario.vessel, config))
        return real(scenario, solver, config)

    monkeypatch.setattr(autoberth.api, "Controller", spy)
    sc = autoberth.load_scenario(ROOT / "scenarios" / "small.toml")
    sc = dc.replace(sc, goal=dc.replace(sc.goal, time_limit=1.0))
    autoberth.simulate(sc)
    autoberth.simulate(sc, plant="dynamic")
    assert seen[0][1] == MpcConfig() and seen[1][1] == MpcConfig.for_plant("dynamic")
    assert seen[1][1].plant == "dynamic"


def test_a_closed_loop_on_the_dynamic_plant_docks_and_reports(tmp_path):
    sc = autoberth.load_scenario(ROOT / "scenarios" / "small.toml")
    run = autoberth.dock(sc, plant="dynamic")  # MpcConfig.for_plant("dynamic"): no tuning by hand
    m = run.metrics()
    assert run.docked and not m["collision"], m["reason"]
    assert m["plant"] == "dynamic" and m["final_position_error_m"] <= 0.15
    assert m["final_heading_error_deg"] <= 1.5 and m["min_clearance_m"] > 0.5
    r = run.result
    assert r.nu_actual.shape == r.eta.shape and r.plant_stats["rig"]["ticks"] > 0
    assert set(m) >= {"environment", "rig", "velocity_mismatch"}
    mismatch = m["velocity_mismatch"]
    assert mismatch["steps"] == len(r.t) - 1 and mismatch["rms"][2] < 0.02  # yaw rate: what it can do
    json.dumps(m, allow_nan=False)
    run.save(tmp_path)
    assert (tmp_path / "run.png").stat().st_size > 0


def test_the_kinematic_settings_are_beyond_the_boat():
    """What MpcConfig.for_plant fixes: with the kinematic plant's settings the yaw-rate command
    changes faster than the boat can follow (docs/vessel-model.md, "Closed loop")."""
    sc = autoberth.load_scenario(ROOT / "scenarios" / "small.toml")
    sc = dc.replace(sc, goal=dc.replace(sc.goal, time_limit=60.0))
    raw = autoberth.simulate(sc, plant="dynamic", config=MpcConfig()).plant_stats["velocity_mismatch"]
    fit = autoberth.simulate(sc, plant="dynamic").plant_stats["velocity_mismatch"]
    assert fit["rms"][2] < 0.5 * raw["rms"][2]
