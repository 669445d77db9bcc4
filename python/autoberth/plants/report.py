"""What the dynamic plant reports: a run's extra ``metrics.json`` keys, and a vessel's capability.

- :func:`metrics_extras` -> ``{"environment", "rig", "velocity_mismatch"}`` for one run (plain
  JSON: no numpy scalars, no NaN; ``rig`` is None for a plant without one).
- :func:`capability` measures what a vessel file's boat can do behind its rig and drives (top
  speeds, stopping from cruise, turning, accelerations), open loop on the same model the dynamic
  plant runs; :func:`capability_table` sets it beside the MPC's kinematic bounds (``Vessel``,
  ``MpcConfig.stop_decel``), as ``autoberth vessel [FILE]`` prints it.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .dynamics import Allocation, Boat
from .rig import Rig
from .vessel_model import VesselModel, load_vessel

__all__ = ["Capability", "capability", "capability_table", "metrics_extras"]

CRUISE = 1.5  # m/s, the cruise speed the stopping distance starts from (Vessel.cruise_speed)


def _clean(x):
    """Plain JSON: numpy scalars and arrays to Python, NaN and infinity to None."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_clean(v) for v in x]
    if isinstance(x, (bool, np.bool_)):
        return bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    return x


def _environment(scenario) -> dict:
    env = scenario.environment
    if env is None:
        return {"wind_speed_mps": 0.0, "wind_from_deg": 0.0, "current_mps": [0.0, 0.0], "gusts": False,
                "seed": 0}
    return {"wind_speed_mps": env.wind[0], "wind_from_deg": math.degrees(env.wind[1]) % 360.0,
            "current_mps": list(env.current), "gusts": env.gusts, "seed": env.seed}


def _mismatch_from_arrays(run) -> dict | None:
    """Command over step k against the velocity measured at its end (plants without stats)."""
    nu, act = np.asarray(run.nu, float), np.asarray(getattr(run, "nu_actual", ()), float)
    if act.ndim != 2 or len(act) != len(nu) or len(nu) < 2:
        return None
    err = np.abs(nu[:-1] - act[1:])
    return {"steps": len(err), "rms": np.sqrt(np.mean(err ** 2, axis=0)), "max": err.max(axis=0)}


def metrics_extras(run) -> dict:
    """The keys ``environment``, ``rig`` and ``velocity_mismatch`` of a run's metrics.json.

    ``environment``: what the plant ran in (wind speed and compass direction FROM, current,
    gusts and their standard deviation, seed; for a plant without one, the scenario's).
    ``rig``: the EVC rig's tracking errors against its setpoints (RMS and max of position,
    heading, u, v, r), the ticks each axis was saturated, the gear shifts, and the speed at the
    end; None without a rig. ``velocity_mismatch``: per u, v, r, the RMS and max of the MPC's
    command minus the boat's mean velocity over each step. A plant that wraps the dynamic plant
    (the CAN plant) gives the wrapped plant's stats under ``plant_stats["underlying"]``.
    """
    stats = dict(getattr(run, "plant_stats", None) or {})
    inner = stats.get("underlying")  # a plant wrapping another (the CAN plant) reports its stats there
    if isinstance(inner, dict) and "rig" in inner and "rig" not in stats:
        stats = inner
    env = stats.get("environment") or dict(_environment(run.scenario), modelled=False)
    out = {"environment": env, "rig": stats.get("rig"),
           "velocity_mismatch": stats.get("velocity_mismatch") or _mismatch_from_arrays(run)}
    return _clean(out)


# -- capability --------------------------------------------------------------------------------

@dataclass(frozen=True)
class Capability:
    """What the boat of one vessel file can do (m/s, m, s, rad/s, m/s^2, rad/s^2)."""

    name: str
    top_ahead: float
    top_astern: float
    top_sideways: float
    top_yaw_rate: float  # turning on the spot
    yaw_rate_at_cruise: float  # steady turn at CRUISE with no sideslip
    stop_distance: float  # from CRUISE, all astern
    stop_time: float
    accel_ahead: float  # the most each axis can be accelerated (or stopped) from rest
    accel_sideways: float
    accel_yaw: float


def _steady(vessel: VesselModel, nu_sp, seconds: float = 90.0, rate: float = 50.0) -> tuple[float, ...]:
    """The velocity the boat settles at behind its rig asked for ``nu_sp`` (out of reach)."""
    from types import SimpleNamespace

    boat, rig = Boat(vessel), Rig(vessel, 0.25)
    boat.reset((0.0, 0.0, 0.0))
    rig.reset(boat.eta)
    h = 1.0 / rate
    for k in range(int(seconds * rate)):
        if k % int(0.25 * rate) == 0:
            eta = boat.eta
            rig.setpoint(SimpleNamespace(eta0=eta, nu0=nu_sp, eta1=eta, nu1=nu_sp), eta)
            rig.anchor = eta
        tau = rig.tick(boat.eta, boat.nu, h)
        rig.saturated(boat.demand(tau), boat.actuator_force())
        boat.advance(h)
    return boat.nu


def _stop(vessel: VesselModel, rate: float = 50.0) -> tuple[float, float]:
    """(distance, time) to stop from CRUISE with all astern, from a steady cruise."""
    boat, h = Boat(vessel), 1.0 / rate
    boat.reset((0.0, 0.0, 0.0), (CRUISE, 0.0, 0.0))
    hull = boat.hull
    drag = hull.damping(CRUISE, 0.0, 0.0)[0]
    for _ in range(int(20 * rate)):  # engage ahead at the cruise thrust
        boat.demand((drag, 0.0, 0.0))
        boat.advance(h)
        boat.state = (0.0, 0.0, 0.0, CRUISE, 0.0, 0.0)
    boat.t, x0 = 0.0, boat.eta[0]
    while boat.nu[0] > 0.0 and boat.t < 60.0:
        boat.demand((-1e9, 0.0, 0.0))
        boat.advance(h)
    return boat.eta[0] - x0, boat.t


def _yaw_at_cruise(vessel: VesselModel) -> float:
    """The largest steady yaw rate at CRUISE with v = 0 the allocation can hold."""
    hull, alloc = Boat(vessel).hull, Allocation(vessel)
    lo, hi = 0.0, 2.0
    for _ in range(30):
        r = 0.5 * (lo + hi)
        c = hull.coriolis(CRUISE, 0.0, r)
        d = hull.damping(CRUISE, 0.0, r)
        tau = (c[0] + d[0], c[1] + d[1], c[2] + d[2])
        got = alloc.achieved(alloc.solve(tau))
        if all(abs(a - b) <= 1e-3 * (1 + abs(b)) for a, b in zip(got, tau)):
            lo = r
        else:
            hi = r
    return lo


def capability(vessel: VesselModel | str | None = None) -> Capability:
    """Measure the boat of ``vessel`` (a VesselModel, a file, None for the default file)."""
    return _capability(vessel if isinstance(vessel, VesselModel) else load_vessel(vessel))


@lru_cache(maxsize=8)
def _capability(v: VesselModel) -> Capability:
    alloc, hull = Allocation(v), Boat(v).hull
    ahead = _steady(v, (30.0, 0.0, 0.0))[0]
    astern = _steady(v, (-30.0, 0.0, 0.0))[0]
    side = _steady(v, (0.0, 10.0, 0.0))[1]
    yaw = _steady(v, (0.0, 0.0, 3.0))[2]
    dist, time = _stop(v)
    fx = alloc.achieved(alloc.solve((-1e9, 0.0, 0.0)))[0]
    fy = alloc.achieved(alloc.solve((0.0, 1e9, 0.0)))[1]
    fn = alloc.achieved(alloc.solve((0.0, 0.0, 1e9)))[2]
    return Capability(name=v.name, top_ahead=ahead, top_astern=astern, top_sideways=side,
                      top_yaw_rate=yaw, yaw_rate_at_cruise=_yaw_at_cruise(v), stop_distance=dist,
                      stop_time=time, accel_ahead=abs(fx) / hull.m11, accel_sideways=abs(fy) / hull.m22,
                      accel_yaw=abs(fn) / hull.m33)


def capability_table(cap: Capability, stop_decel, vessel=None) -> list[str]:
    """Markdown rows: the plant's capability beside the MPC's kinematic bounds (``vessel``, the
    scenario's Vessel, default the 12.5 m boat) and its ``stop_decel`` (``MpcConfig``'s)."""
    from ..scenario import Vessel

    vb = vessel or Vessel()
    sd = stop_decel
    mpc_stop = CRUISE ** 2 / (2 * sd[0])

    def verdict(ok: bool) -> str:
        return "ok" if ok else "**beyond the plant**"

    rows = [
        ("top speed ahead (m/s)", cap.top_ahead, vb.surge[1], cap.top_ahead >= vb.surge[1]),
        ("top speed astern (m/s)", cap.top_astern, vb.surge[0], cap.top_astern <= vb.surge[0]),
        ("top speed sideways (m/s)", cap.top_sideways, vb.sway[1], cap.top_sideways >= vb.sway[1]),
        ("yaw rate on the spot (rad/s)", cap.top_yaw_rate, vb.yaw_rate, cap.top_yaw_rate >= vb.yaw_rate),
        (f"yaw rate at {CRUISE:g} m/s, no sideslip (rad/s)", cap.yaw_rate_at_cruise, vb.yaw_rate,
         cap.yaw_rate_at_cruise >= vb.yaw_rate),
        (f"stopping distance from {CRUISE:g} m/s (m)", cap.stop_distance, mpc_stop, cap.stop_distance <= mpc_stop),
        (f"stopping time from {CRUISE:g} m/s (s)", cap.stop_time, CRUISE / sd[0], cap.stop_time <= CRUISE / sd[0]),
        ("surge deceleration (m/s^2)", cap.accel_ahead, sd[0], cap.accel_ahead >= sd[0]),
        ("sway acceleration (m/s^2)", cap.accel_sideways, sd[1], cap.accel_sideways >= sd[1]),
        ("yaw acceleration (rad/s^2)", cap.accel_yaw, sd[2], cap.accel_yaw >= sd[2]),
    ]
    out = [f"| {cap.name} | dynamic plant | MPC (Vessel, stop_decel) | |", "|---|---|---|---|"]
    out += [f"| {what} | {have:.3g} | {want:.3g} | {verdict(ok)} |" for what, have, want, ok in rows]
    return out
