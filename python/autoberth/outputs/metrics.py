"""A run -> the metrics contract (docs/scenario-format.md, ``metrics.json``).

Every value returned here is plain, JSON-serialisable Python: no numpy scalars, and no NaN or
infinity (a quantity that does not exist for a run is ``None``).
"""
from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterator

import numpy as np

from .. import geometry
from ..plants.report import metrics_extras
from ..scenario import Scenario, Traffic
from ..sim import RunResult
from .traffic import traffic_metrics

__all__ = [
    "CONTRACT_KEYS",
    "clearance_series",
    "compute_metrics",
    "final_errors",
    "traffic_ellipse",
    "trajectory_rows",
    "wrap_angle",
]

# Keys the contract requires, in the order they are written.
CONTRACT_KEYS = (
    "scenario",
    "solver",
    "plant",
    "docked",
    "collision",
    "final_position_error_m",
    "final_heading_error_deg",
    "time_to_dock_s",
    "min_clearance_m",
    "path_length_m",
    "solve_ms",
    "solver_failures",
    "steps",
)


def wrap_angle(a):
    """Wrap an angle (rad, scalar or array) to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def _num(x) -> float | None:
    """A finite Python float, or None for NaN/inf/None."""
    if x is None:
        return None
    x = float(x)
    return x if math.isfinite(x) else None


def trajectory_rows(run: RunResult) -> Iterator[tuple[float, ...]]:
    """Rows ``(t, x, y, psi, u, v, r)`` of ``trajectory.csv``, as Python floats."""
    t = np.asarray(run.t, dtype=float)
    eta = np.asarray(run.eta, dtype=float).reshape(len(t), 3)
    nu = np.asarray(run.nu, dtype=float).reshape(len(t), 3)
    for k in range(len(t)):
        yield (float(t[k]), *map(float, eta[k]), *map(float, nu[k]))


def traffic_ellipse(vessel: Traffic, t: float, n: int = 72):
    """The polygonal ellipse of a traffic vessel at time ``t``."""
    return geometry.ellipse_polygon(vessel.center_at(t), vessel.semi_axes, vessel.heading, n=n)


def _hull(scenario: Scenario, pose):
    return geometry.hull_polygon(pose, scenario.vessel.length, scenario.vessel.beam)


def clearance_series(run: RunResult) -> tuple[np.ndarray, np.ndarray]:
    """Clearance of the real hull at every row.

    Returns
    -------
    total : (K,) array
        ``geometry.clearance`` to the harbor (obstacles and boundary) and every traffic
        ellipse at that row's time; <= 0 means contact.
    per_vessel : (K, n_traffic) array
        Hull to each traffic vessel's ellipse alone (``geometry.signed_distance``: minus the
        penetration depth when overlapping).
    """
    sc = run.scenario
    t = np.asarray(run.t, dtype=float)
    eta = np.asarray(run.eta, dtype=float).reshape(len(t), 3)
    total = np.empty(len(t))
    per_vessel = np.empty((len(t), len(sc.traffic)))
    for k in range(len(t)):
        hull = _hull(sc, eta[k])
        ellipses = [traffic_ellipse(v, 0.0) for v in run.traffic_at(k)]  # snapshots at t[k]
        total[k] = geometry.clearance(hull, run.harbor_at(k), ellipses)
        for j, e in enumerate(ellipses):
            per_vessel[k, j] = geometry.signed_distance(hull, e)
    return total, per_vessel


def margin_series(run: RunResult) -> np.ndarray:
    """(K,) the real hull's clearance beyond the margin it must keep, per row: to every
    obstacle ``safety_margin``, or what the berth pose itself leaves when that is less (its own
    pier), and the same to the boundary (``approach.berth_requirements``). >= 0: the margin
    held. Measured on the harbor in force at each row."""
    from ..planning.approach import berth_requirements

    sc = run.scenario
    eta = np.asarray(run.eta, dtype=float).reshape(-1, 3)
    out = np.empty(len(eta))
    cache: dict[int, tuple] = {}
    for k in range(len(eta)):
        harbor = run.harbor_at(k)
        if id(harbor) not in cache:
            cache[id(harbor)] = berth_requirements(sc, harbor)
        req, req_boundary = cache[id(harbor)]
        hull = _hull(sc, eta[k])
        values = [geometry.boundary_clearance(hull, harbor.boundary) - req_boundary]
        if harbor.obstacles:
            values.extend(geometry.obstacle_clearances(hull, harbor) - req)
        out[k] = min(values)
    return out


def swept_min_clearance(run: RunResult) -> float | None:
    """The smallest clearance between the rows too: the hull interpolated at ``sim.SUBSTEPS``
    poses per control step (``sim.swept_clearance``), where a short contact cannot hide."""
    from ..sim import SUBSTEPS, swept_clearance

    eta = np.asarray(run.eta, dtype=float).reshape(-1, 3)
    if len(eta) == 0:
        return None
    v = run.scenario.vessel
    best = np.inf
    for k in range(1, len(eta)):
        c = swept_clearance(v, eta[k - 1], eta[k], run.harbor_at(k), run.traffic_at(k - 1), run.dt,
                            SUBSTEPS, traffic_end=run.traffic_at(k))
        best = min(best, c)
    return _num(best) if np.isfinite(best) else None


def final_errors(run: RunResult) -> tuple[float | None, float | None]:
    """Final position error (m) and absolute, wrap-safe heading error (deg) to the goal pose."""
    if len(run.t) == 0:
        return None, None
    last = np.asarray(run.eta, dtype=float).reshape(-1, 3)[-1]
    goal = run.scenario.goal.pose
    pos = math.hypot(last[0] - goal[0], last[1] - goal[1])
    head = abs(math.degrees(float(wrap_angle(last[2] - goal[2]))))
    return _num(pos), _num(head)


def _polyline_length(xy) -> float:
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) < 2:
        return 0.0
    return float(np.sum(np.hypot(*np.diff(xy, axis=0).T)))


#: ms: the bar a solve's time is judged by (the real-time cap, ``PanocSettings.REALTIME_CAP_MS``,
#: plus its overrun). ``solve_ms.over_5ms`` counts the steps above it: a sweep's pooled p99 is
#: under the bar exactly when their sum is at most 1 % of its steps.
SOLVE_BAR_MS = 5.0


def _solve_stats(solve_ms) -> dict:
    s = np.asarray(solve_ms, dtype=float).ravel()
    s = s[np.isfinite(s)]
    if s.size == 0:
        return {"median": None, "p95": None, "p99": None, "max": None}
    return {
        "median": _num(np.median(s)),
        "p95": _num(np.percentile(s, 95)),
        "p99": _num(np.percentile(s, 99)),
        "max": _num(np.max(s)),
    }


def _solve_times(solve_ms) -> dict:
    """:func:`_solve_stats` of the solve times, and ``over_5ms``: how many exceed
    :data:`SOLVE_BAR_MS`."""
    s = np.asarray(solve_ms, dtype=float).ravel()
    return {**_solve_stats(s), "over_5ms": int(np.sum(s[np.isfinite(s)] > SOLVE_BAR_MS))}


def _max_abs_accel(t: np.ndarray, nu: np.ndarray) -> list[float | None]:
    # The last row of nu is a conventional zero (nothing is applied after the run ends), so it
    # is left out: it would otherwise show up as a spurious stop to zero in one step.
    applied = nu[:-1]
    ta = t[: len(applied)]
    if len(applied) < 2:
        return [0.0, 0.0, 0.0]
    dt = np.diff(ta)
    ok = dt > 0
    if not np.any(ok):
        return [None, None, None]
    acc = np.diff(applied, axis=0)[ok] / dt[ok, None]
    return [_num(a) for a in np.max(np.abs(acc), axis=0)]


def _top_speed(run: RunResult, nu: np.ndarray) -> float | None:
    """m/s over ground: the largest |(u, v)| the boat moved at (measured when the plant reports
    it, else the applied commands; the final zero row left out)."""
    measured = np.asarray(getattr(run, "nu_actual", np.zeros((0, 3))), dtype=float).reshape(-1, 3)
    vel = measured if len(measured) == len(nu) and len(nu) else nu[:-1]
    return _num(np.max(np.hypot(vel[:, 0], vel[:, 1]))) if len(vel) else None


#: m: a row counts as open water for the transit speed when the hull is this far from everything
TRANSIT_CLEARANCE = 3.0


def transit_speed(run: RunResult, total: np.ndarray, nu: np.ndarray) -> dict:
    """The mean speed over ground on the route's legs in open water (issue 23, item 6): over the
    steps in ``transit`` mode whose row has the hull at least :data:`TRANSIT_CLEARANCE` from
    everything (``total``, the clearance series), the measured (u, v) when the plant reports it,
    else the commands. ``transit_speed_mps`` None when there is no such step; ``..._ratio`` is it
    over the harbor's speed limit."""
    modes = list(getattr(run, "modes", []))
    measured = np.asarray(getattr(run, "nu_actual", np.zeros((0, 3))), dtype=float).reshape(-1, 3)
    vel = measured if len(measured) == len(nu) else nu
    n = min(len(modes), len(total), len(vel))
    rows = [k for k in range(n) if modes[k] == "transit" and total[k] >= TRANSIT_CLEARANCE]
    if not rows:
        return {"transit_speed_mps": None, "transit_speed_ratio": None, "transit_time_s": 0.0}
    speed = float(np.mean(np.hypot(vel[rows, 0], vel[rows, 1])))
    return {"transit_speed_mps": speed, "transit_speed_ratio": speed / float(run.scenario.harbor.speed_limit),
            "transit_time_s": float(len(rows) * run.dt)}


def compute_metrics(run: RunResult, clearances: tuple[np.ndarray, np.ndarray] | None = None) -> dict:
    """The ``metrics.json`` dictionary of one run.

    Parameters
    ----------
    run : RunResult
    clearances : optional
        The result of :func:`clearance_series`, if the caller already has it.

    Returns
    -------
    dict
        The contract keys first (docs/scenario-format.md), then ``solver_iterations``,
        ``reason``, ``fallbacks``, ``planned_path_length_m``, ``min_clearance_per_vessel_m``,
        ``max_abs_nu``, ``max_abs_accel``, ``replans``, ``time_in_mode_s`` (seconds in each
        supervisor mode), ``time_held_s`` and ``events``.
    """
    sc = run.scenario
    t = np.asarray(run.t, dtype=float)
    eta = np.asarray(run.eta, dtype=float).reshape(len(t), 3)
    nu = np.asarray(run.nu, dtype=float).reshape(len(t), 3)
    total, per_vessel = clearances if clearances is not None else clearance_series(run)

    min_clear = _num(np.min(total)) if total.size else None
    pos_err, head_err = final_errors(run)
    docked = bool(run.docked)

    m = {
        "scenario": str(sc.name),
        "solver": str(run.solver),
        "plant": str(run.plant),
        "docked": docked,
        "collision": bool(min_clear is not None and min_clear <= 0.0),
        "final_position_error_m": pos_err,
        "final_heading_error_deg": head_err,
        # The run stops at the first row within tolerance, so that row is the last one.
        "time_to_dock_s": _num(t[-1]) if docked and len(t) else None,
        "min_clearance_m": min_clear,
        "path_length_m": _polyline_length(eta[:, :2]),
        "solve_ms": _solve_times(run.solve_ms),
        "solver_failures": int(run.solver_failures),
        "steps": int(len(run.solve_ms)),
        "solver_iterations": _solve_stats(getattr(run, "solver_iterations", ())),
        "reason": str(run.reason),
        "fallbacks": {str(k): int(v) for k, v in dict(run.fallbacks).items()},
        "planned_path_length_m": _polyline_length(run.path),
        "min_clearance_per_vessel_m": [
            _num(np.min(per_vessel[:, j])) if len(per_vessel) else None
            for j in range(per_vessel.shape[1])
        ],
        "max_abs_nu": (
            [_num(a) for a in np.max(np.abs(nu), axis=0)] if len(nu) else [None, None, None]
        ),
        "max_abs_accel": _max_abs_accel(t, nu),
        "replans": int(getattr(run, "replans", 0)),
        "time_in_mode_s": {str(mode): _num(n * run.dt)
                           for mode, n in Counter(getattr(run, "modes", [])).items()},
        "time_held_s": _num(getattr(run, "time_held_s", 0.0)),
        "events": [{"t": _num(e["t"]), "event": str(e["event"]), "detail": str(e["detail"])}
                   for e in getattr(run, "events", [])],
        "top_speed_mps": _top_speed(run, nu),
        "speed_limit_mps": _num(sc.harbor.speed_limit),
        **{k: _num(v) for k, v in transit_speed(run, total, nu).items()},
        "min_margin_clearance_m": _num(np.min(margin_series(run))) if len(t) else None,
        "min_clearance_swept_m": swept_min_clearance(run),
        "settle": {"started_s": _num(getattr(run, "settle_started_s", None)),
                   "held_s": (_num(t[-1] - run.settle_started_s)
                              if getattr(run, "settle_started_s", None) is not None else None)},
        # plant="can": the bus's counts (docs/can.md; its underlying plant's stats left out); None otherwise
        "bus": ({k: v for k, v in (getattr(run, "plant_stats", None) or {}).items() if k != "underlying"}
                if run.plant == "can" else None),
        # the dynamic plant: environment, the EVC rig's tracking, command vs actual velocity
        **metrics_extras(run),
        # the traffic margin, the closest distance to each vessel, the encounters (outputs.traffic)
        **traffic_metrics(run, per_vessel),
    }
    p = getattr(run, "perception", None)
    if p is not None:  # a run with sensors: what they did, how good the tracks were
        from ..perception.quality import track_quality

        m["perception"] = {"mode": p.mode, **p.stats(), **track_quality(p.log, run.traffic_log)}
    return m
