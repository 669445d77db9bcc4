"""A benchmark of harbors: dock many scenarios (and seeded random variants of them), one row each.

``autoberth suite [PATH...]`` (docs/suite.md) runs every scenario found in PATH (files, or
folders searched recursively for ``*.toml``), optionally with ``K`` random start poses beside
each, in local worker processes or on a Dask cluster, and writes into DIR:

- ``runs/<run>/``: the run outputs of each run (``trajectory.csv``, ``metrics.json``,
  ``events.csv``, ``run.png``), exactly as ``autoberth dock`` writes them;
- ``suite.csv``: one row per run, the columns of :data:`COLUMNS` in that order;
- ``suite.md``: a markdown table and the summary;
- ``summary.json``: the summary figures (:func:`summarize`) and every failure;
- ``report.html``: a static, self-contained report (:mod:`autoberth.suite.report`).

Rows
----
One run is one :class:`Task`, run by :func:`run_one` (a top-level function, so it pickles for
worker processes and for Dask). It never raises: an exception inside the run (no path, a solver
error, anything) becomes a row with ``status`` ``"failed"`` and a one-line ``failure``. A run
that completes but does not dock, or touches something, is ``"failed"`` too (``failure`` says
why); ``"ok"`` means docked without contact. A scenario file that does not load is a row with
``status`` ``"error"`` (not a run: its ``failure`` is the loader's one-line message).

Rows come back in task order (scenarios in the order found; each followed by its variants; then
the files that did not load), whatever the number of workers or the scheduler, so a local run and
a Dask run give the same rows except for the columns of :data:`TIMING_COLUMNS`.

Random variants
---------------
``random=K, seed=S`` adds ``K`` variants ``<name>-r1`` ... ``<name>-rK`` of each scenario: the same
harbor, berth and traffic with a random start pose. Variant ``k`` of scenario ``i`` (its position
among the loaded scenarios) draws from ``numpy.random.default_rng([S, i, k])``: a uniform point in
the boundary's bounding box and a uniform heading, until the pose is valid: the scenario is
rebuilt with ``dataclasses.replace(scenario, start=...)``, whose own validation rejects a hull
outside the boundary, closer than ``safety_margin`` to an obstacle or to a traffic vessel at
t = 0 (``FieldError``), and the hull must also keep ``safety_margin`` from the boundary and from
every obstacle that an ``add_obstacle`` event adds later (it would appear on the boat). Rejected
draws are simply followed by the next draw of the same generator, so the variants depend on
(S, i, k) only: not on the worker count or the order runs finish in. A variant whose planned
route is longer than the scenario's own gets the goal's ``time_limit`` scaled by the ratio of the
two route lengths (the file's limit was written for the file's start).

Weather
-------
With ``plant="dynamic"`` (or ``"can"``) every random variant also gets random weather, drawn
from its own generator ``default_rng([S, i, k, 1])`` (so its start pose is the kinematic
suite's): a wind of U(0, ``WIND_MAX``) m/s from a uniform direction with NORSOK gusts, and a
uniform current of U(0, ``CURRENT_MAX``) m/s towards a uniform direction, ``environment.seed``
drawn too. The file's own run keeps the file's ``[environment]``. The kinematic plant has no
wind or current: its variants run calm (the file's ``[environment]`` is left out of them, and the
``weather`` column says so: :data:`CALM_ON_KINEMATIC`), while the file's own run on it keeps the
file's weather and is refused as ``autoberth dock --plant kinematic`` refuses it. The ``weather``
column is ``calm``, ``file`` (the file's wind or current), ``random`` or that note.

Progress
--------
``progress=True`` (the command line's default) shows a rich progress bar when stderr is a
terminal; otherwise it prints one line per finished run to stderr, in the order runs finish:
``[3/12] small-r2: docked in 93.2 s`` or ``[4/12] short: failed: not docked: time limit``.

Score
-----
A VRX-style score per run, in [0, 100]. It is 0 when the run failed (an error, a timeout, not
docked, or contact). Otherwise, with e_p and e_psi the final position and heading errors, tol_p
and tol_psi the goal's tolerances, T the time to dock, T_max the goal's ``time_limit`` and c the
minimum clearance of the real hull::

    score = 100 * (0.4 * (1 - e_p / tol_p)
                   + 0.2 * (1 - e_psi / tol_psi)
                   + 0.2 * (1 - T / T_max)
                   + 0.2 * min(c / 1 m, 1))

each term clipped to [0, 1] (a docked run has e_p <= tol_p and e_psi <= tol_psi). Position
accuracy weighs most; a quick docking and a clearance of a metre or more earn the rest.

Timeouts
--------
``timeout`` seconds of wall time per run. :func:`run_one` checks the clock after every control
step and stops a run that is over time (this works locally and on Dask). Locally, a run that does
not come back within ``timeout + HARD_KILL_GRACE_S`` (a solver hung inside one step, a crashed
process) is ended by killing its worker process, which is replaced; either way the row says
``timeout after N s``. On Dask only the per-step check applies (a Dask worker cannot be killed
from the client).
"""
from __future__ import annotations

import csv
import json
import math
import multiprocessing
import os
import re
import sys
import time
from collections import deque
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, replace
from multiprocessing.connection import wait as _wait_any
from pathlib import Path

import numpy as np

from ..control.supervisor import Mode
from ..scenario import Environment, Scenario, ScenarioError, load_scenario
from ..solvers import Solver
from .report import SUMMARY_LABELS, format_value, write_report

__all__ = [
    "CALM_ON_KINEMATIC",
    "COLUMNS",
    "ENCOUNTER_COLUMNS",
    "HARD_KILL_GRACE_S",
    "SCORE_WEIGHTS",
    "TIMING_COLUMNS",
    "SuiteError",
    "SuiteResult",
    "Task",
    "collect",
    "connect",
    "make_tasks",
    "progress_line",
    "random_variants",
    "run_one",
    "run_suite",
    "run_tasks",
    "score",
    "summarize",
    "write_suite",
]

HARD_KILL_GRACE_S = 10.0  # s past the timeout before a local worker is killed
DEFAULT_TIMEOUT_S = 600.0
CONNECT_TIMEOUT = "10s"  # to a Dask scheduler
MAX_DRAWS = 10_000  # random start poses tried per variant
WIND_MAX = 8.0  # m/s, the weather of random variants on a plant that models it
CURRENT_MAX = 0.3  # m/s
PLANTS = ("kinematic", "dynamic", "can")
SCORE_WEIGHTS = {"position": 0.4, "heading": 0.2, "time": 0.2, "clearance": 0.2}
SCORE_CLEARANCE_M = 1.0  # clearance that earns the whole clearance term
#: The ``weather`` of a kinematic run whose file has wind or current: it ran calm.
CALM_ON_KINEMATIC = "calm: the file's wind and current left out (the kinematic plant has none)"

# The modes and fallbacks of metrics.json, flattened into fixed columns.
_MODES = tuple(mode.value for mode in Mode)
#: metrics.json keys that describe the plant and the bus (nested; they stay in each run's
#: metrics.json and are not columns)
_PLANT_KEYS = ("bus", "environment", "rig", "velocity_mismatch", "perception")  # and the sensors
_FALLBACKS = ("kept_warm_start", "shifted_plan", "controlled_stop")

#: The columns of a run's closest encounter (the one with the smallest dcpa_m), from
#: metrics.json's ``traffic[].encounters[]``
_ENCOUNTER_FIELDS = ("class", "dcpa_predicted_m", "dcpa_m", "first_action_s", "first_action_tcpa_s",
                     "course_change_deg", "speed_change_pct", "crossed_ahead")
ENCOUNTER_COLUMNS = ("encounter_vessel", *(f"encounter_{f}" for f in _ENCOUNTER_FIELDS))

#: Every column of suite.csv, in order.
COLUMNS = (
    "run", "source", "seed", "variant", "status", "failure",
    "start_x", "start_y", "start_heading_deg",
    "wind_speed_mps", "wind_from_deg", "current_mps", "current_to_deg", "weather",
    # metrics.json, flattened (contract keys first, as there)
    "scenario", "solver", "plant", "docked", "collision",
    "final_position_error_m", "final_heading_error_deg", "time_to_dock_s", "min_clearance_m",
    "path_length_m", "solve_ms_median", "solve_ms_p95", "solve_ms_max", "solver_failures", "steps",
    "solver_iterations_median", "solver_iterations_p95", "solver_iterations_max", "reason",
    *(f"fallbacks_{f}" for f in _FALLBACKS),
    "planned_path_length_m", "min_clearance_vessels_m",
    "max_abs_nu_u", "max_abs_nu_v", "max_abs_nu_r",
    "max_abs_accel_u", "max_abs_accel_v", "max_abs_accel_r",
    "replans", *(f"time_in_mode_s_{m}" for m in _MODES), "time_held_s", "events_count",
    "top_speed_mps", "speed_limit_mps", "transit_speed_mps", "transit_speed_ratio", "transit_time_s",
    "min_margin_clearance_m", "min_clearance_swept_m", "settle_started_s", "settle_held_s",
    "solve_ms_p99", "solve_ms_over_5ms", "solver_iterations_p99",
    # traffic (metrics.json's traffic keys; the encounter columns are the closest encounter's)
    "traffic_margin_m", "min_traffic_clearance_m", "traffic_margin_held", "traffic_margin_broken",
    "channel_transit_s", "starboard_share", "encounters_count", *ENCOUNTER_COLUMNS,
    # derived here
    "cross_track_rms_m", "cross_track_max_m",
    "accel_rms_ms2", "accel_max_ms2", "yaw_accel_rms_rads2", "yaw_accel_max_rads2",
    "score", "wall_s",
)

#: Columns that depend on the machine's clock: left out when two runs of a suite are compared.
TIMING_COLUMNS = frozenset({"wall_s", "solve_ms_median", "solve_ms_p95", "solve_ms_max", "solve_ms_p99",
                            "solve_ms_over_5ms"})


class SuiteError(ValueError):
    """Bad input for a suite (no scenarios, an empty folder, an unreachable scheduler): one line."""


class _RunTimeout(Exception):
    pass


def _one_line(text: object) -> str:
    return " ".join(str(text).split())


# ---------------------------------------------------------------------------------------------
# Scenarios and tasks


def collect(paths: Iterable[str | Path]) -> tuple[list[Scenario], list[tuple[str, str]]]:
    """Load the scenarios named by ``paths``: files, or folders (``*.toml`` recursively, sorted).

    Returns
    -------
    scenarios : the scenarios that loaded, in order (a file named twice is loaded once).
    errors : ``(file, message)`` for each file that did not load (``ScenarioError``'s one line).

    Raises
    ------
    SuiteError
        No paths, a folder with no ``*.toml`` in it, or no scenario loaded at all.
    """
    files: list[Path] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir():
            found = sorted(f for f in p.rglob("*.toml") if f.is_file())
            if not found:
                raise SuiteError(f"{raw}: no *.toml scenario files in this folder")
            files.extend(found)
        else:
            files.append(p)
    if not files:
        raise SuiteError("no scenario files given")
    scenarios, errors, seen = [], [], set()
    for f in files:
        key = os.path.realpath(f)
        if key in seen:
            continue
        seen.add(key)
        try:
            scenarios.append(load_scenario(f))
        except ScenarioError as exc:
            errors.append((str(f), _one_line(exc)))
    if not scenarios:
        if len(errors) == 1:
            raise SuiteError(errors[0][1])
        raise SuiteError(f"no scenario loaded: {len(errors)} files failed, the first: {errors[0][1]}")
    return scenarios, errors


def _start_keeps_margin(sc: Scenario) -> bool:
    """The hull at the start ``safety_margin`` from the boundary and from every obstacle that an
    event adds later (the scenario's own validation covers the chart's obstacles and the traffic
    at t = 0)."""
    from .. import geometry
    from .berths import event_obstacle_clearance

    hull = geometry.hull_polygon(sc.start, sc.vessel.length, sc.vessel.beam)
    m = sc.harbor.safety_margin
    return (geometry.boundary_clearance(hull, sc.harbor.boundary) >= m
            and event_obstacle_clearance(sc, hull) >= m)


def random_weather(seed: int, index: int, k: int) -> Environment:
    """The random weather of variant ``k`` of scenario ``index`` (see the module docstring)."""
    rng = np.random.default_rng([int(seed), int(index), int(k), 1])
    wind, wind_from = rng.uniform(0.0, WIND_MAX), rng.uniform(0.0, 2 * math.pi)
    current, current_to = rng.uniform(0.0, CURRENT_MAX), rng.uniform(0.0, 2 * math.pi)
    # compass direction: x east, y north
    return Environment(current=(float(current * math.sin(current_to)), float(current * math.cos(current_to))),
                       wind=(float(wind), float(wind_from)), gusts=True,
                       seed=int(rng.integers(0, 2**31)))


def random_variants(scenario: Scenario, index: int, count: int, seed: int,
                    weather: bool = False) -> list[Scenario]:
    """``count`` variants ``<name>-r1`` ... of ``scenario`` with random valid start poses (and,
    with ``weather``, random wind and current: :func:`random_weather`).

    Variant ``k`` draws from ``numpy.random.default_rng([seed, index, k])`` (see the module
    docstring); a draw whose pose is not clear is followed by the next draw.

    Raises
    ------
    SuiteError
        No valid pose in ``MAX_DRAWS`` draws (a harbor with almost no free water).
    """
    from ..scenario import FieldError

    bx, by = np.asarray(scenario.harbor.boundary, dtype=float).T
    out = []
    for k in range(1, count + 1):
        rng = np.random.default_rng([int(seed), int(index), k])
        for _ in range(MAX_DRAWS):
            x, y = rng.uniform(bx.min(), bx.max()), rng.uniform(by.min(), by.max())
            psi = rng.uniform(-math.pi, math.pi)
            try:
                variant = replace(scenario, name=f"{scenario.name}-r{k}", start=(float(x), float(y), float(psi)))
            except (FieldError, ValueError):
                continue
            if _start_keeps_margin(variant):
                if weather:
                    variant = replace(variant, environment=random_weather(seed, index, k))
                out.append(_scaled_time_limit(scenario, variant))
                break
        else:
            raise SuiteError(f"{scenario.source}: no clear random start pose in {MAX_DRAWS} draws")
    return out


def _route_length(sc: Scenario) -> float | None:
    from ..control.mpc import plan_route

    try:
        route = plan_route(sc, sc.harbor, sc.start)
    except Exception:  # noqa: BLE001 - no path: the run itself reports it
        return None
    return float(route.tracker.length)


def _scaled_time_limit(scenario: Scenario, variant: Scenario) -> Scenario:
    """``variant`` with the scenario's ``time_limit`` scaled by the ratio of their planned route
    lengths, when the variant's is longer (a start across the harbor is not given the time of
    one beside the berth)."""
    from ..scenario import MAX_TIME_LIMIT

    mine, theirs = _route_length(scenario), _route_length(variant)
    if not mine or not theirs or theirs <= mine:
        return variant
    limit = min(scenario.goal.time_limit * theirs / mine, MAX_TIME_LIMIT)
    return replace(variant, goal=replace(variant.goal, time_limit=float(limit)))


@dataclass(frozen=True)
class Task:
    """One run of a suite: everything :func:`run_one` needs (picklable)."""

    index: int  # position in the suite: rows are sorted by it
    run: str  # the run's name: the scenario's, or <name>-r<k>
    source: str  # the scenario file
    scenario: Scenario
    variant: int  # 0: the scenario as written; k: the random variant <name>-r<k>
    seed: int | None  # the suite's seed for a random variant, None for the file's own start
    out_dir: str  # DIR/runs/<run>
    solver: str | Solver = "panoc"  # a solver name, or a (picklable) solver object
    timeout: float = DEFAULT_TIMEOUT_S
    plant: str = "kinematic"  # one of PLANTS
    weather: str = ""  # the weather column (:func:`_weather_of`); "": "calm" or "file"
    perception: str | None = None  # what the controller knows of the traffic; None: the scenario's
    realtime: bool = False  # PANOC capped at its wall-clock budget (the run depends on the load)


def _windy(env: Environment | None) -> bool:
    return env is not None and not env.calm


def _weather_of(variant: Scenario, k: int, plant: str, file_env: Environment | None) -> str:
    """The ``weather`` column of variant ``k`` (0: the file's own run) of a file whose
    environment is ``file_env``."""
    if _windy(variant.environment):
        return "random" if k and plant != "kinematic" else "file"
    if k and plant == "kinematic" and _windy(file_env):
        return CALM_ON_KINEMATIC
    return "calm"


def _folder_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", name).strip("._") or "run"


def make_tasks(scenarios: Sequence[Scenario], out: str | Path, *, random: int = 0, seed: int = 0,
               solver: str | Solver = "panoc", timeout: float = DEFAULT_TIMEOUT_S,
               plant: str = "kinematic", perception: str | None = None, realtime: bool = False) -> list[Task]:
    """The suite's tasks, in order: each scenario, then its ``random`` variants (with random
    weather on a plant other than the kinematic one).

    Run names are unique (a repeated scenario name gets ``-2``, ``-3``, ...); each run writes
    into ``out/runs/<run>``.
    """
    if plant not in PLANTS:
        raise SuiteError(f"plant: must be one of {', '.join(PLANTS)}, got {plant!r}")
    weather = plant != "kinematic"
    runs = Path(out).resolve() / "runs"
    tasks: list[Task] = []
    taken: set[str] = set()
    for i, sc in enumerate(scenarios):
        variants = random_variants(sc, i, random, seed, weather=weather) if random else []
        if not weather:  # the kinematic plant: the variants run calm (the module docstring)
            variants = [replace(v, environment=None) if v.environment is not None else v
                        for v in variants]
        for k, variant in enumerate([sc, *variants]):
            name, n = _folder_name(variant.name), 2
            while name in taken:
                name, n = f"{_folder_name(variant.name)}-{n}", n + 1
            taken.add(name)
            tasks.append(Task(index=len(tasks), run=name, source=str(sc.source), scenario=variant,
                              variant=k, seed=int(seed) if k else None, out_dir=str(runs / name),
                              solver=solver, timeout=float(timeout), plant=plant,
                              weather=_weather_of(variant, k, plant, sc.environment), perception=perception,
                              realtime=bool(realtime)))
    return tasks


# ---------------------------------------------------------------------------------------------
# One run


def _base_row(task: Task) -> dict:
    x, y, psi = task.scenario.start
    return {"run": task.run, "source": task.source, "seed": task.seed, "variant": task.variant,
            "status": "failed", "failure": "", "start_x": float(x), "start_y": float(y),
            "start_heading_deg": math.degrees(float(psi)),
            "scenario": str(task.scenario.name),
            "solver": task.solver if isinstance(task.solver, str) else getattr(task.solver, "name", "?"),
            "plant": task.plant, **_weather_columns(task.scenario.environment),
            "weather": task.weather or ("file" if _windy(task.scenario.environment) else "calm")}


def _weather_columns(env: Environment | None) -> dict:
    env = env if env is not None else Environment()
    cx, cy = env.current
    return {"wind_speed_mps": float(env.wind[0]), "wind_from_deg": math.degrees(float(env.wind[1])) % 360.0,
            "current_mps": float(math.hypot(cx, cy)),
            "current_to_deg": math.degrees(math.atan2(cx, cy)) % 360.0 if cx or cy else 0.0}


def failed_row(task: Task, failure: str, wall_s: float | None = None, reason: str = "error") -> dict:
    """The row of a run that did not complete (an exception, a timeout, a dead worker)."""
    row = _base_row(task)
    row.update(failure=_one_line(failure), reason=reason, docked=False, score=0.0, wall_s=wall_s)
    return row


def _flatten_metrics(m: dict) -> dict:
    """metrics.json -> flat columns: nested dicts as ``<key>_<field>``, the 3-vectors as
    ``<key>_u/_v/_r``, the per-vessel clearances as their minimum, ``events`` as a count."""
    row: dict[str, object] = {}
    for key, value in m.items():
        if key in _PLANT_KEYS:
            continue
        if key == "events":
            row["events_count"] = len(value)
        elif key == "traffic_margin_broken":
            row[key] = "; ".join(value) if value else None
        elif key == "traffic":
            row.update(_encounter_columns(value))
        elif key == "min_clearance_per_vessel_m":
            finite = [v for v in value if v is not None]
            row["min_clearance_vessels_m"] = min(finite) if finite else None
        elif key in ("max_abs_nu", "max_abs_accel"):
            row.update({f"{key}_{c}": v for c, v in zip("uvr", value)})
        elif key == "time_in_mode_s":
            row.update({f"{key}_{mode}": 0.0 for mode in _MODES})
            row.update({f"{key}_{mode}": v for mode, v in value.items()})
        elif key == "fallbacks":
            row.update({f"{key}_{f}": 0 for f in _FALLBACKS})
            row.update({f"{key}_{f}": v for f, v in value.items()})
        elif isinstance(value, dict):
            row.update({f"{key}_{f}": v for f, v in value.items()})
        else:
            row[key] = value
    return row


def _encounter_columns(vessels: list) -> dict:
    """The closest encounter of a run (smallest ``dcpa_m``) as :data:`ENCOUNTER_COLUMNS`."""
    found = [(e, v["name"]) for v in vessels for e in v.get("encounters", [])]
    row: dict[str, object] = {"encounters_count": len(found)}
    row.update(dict.fromkeys(ENCOUNTER_COLUMNS))
    if found:
        e, name = min(found, key=lambda x: math.inf if x[0]["dcpa_m"] is None else x[0]["dcpa_m"])
        row["encounter_vessel"] = name
        row.update({f"encounter_{f}": e.get(f) for f in _ENCOUNTER_FIELDS})
    return row


def _finite(x) -> float | None:
    return float(x) if x is not None and math.isfinite(float(x)) else None


def _rms_max(x: np.ndarray) -> tuple[float | None, float | None]:
    x = np.asarray(x, dtype=float)
    if x.size == 0:
        return 0.0, 0.0
    return _finite(np.sqrt(np.mean(x ** 2))), _finite(np.max(np.abs(x)))


def derived_metrics(result) -> dict:
    """Cross-track error to the planned path and the comfort figures of one run.

    ``cross_track_*``: distance from every trajectory point to the run's ``path`` polyline (the
    last re-plan's). ``accel_*``: |(du, dv)| / dt between consecutive applied commands (m/s²);
    ``yaw_accel_*``: |dr| / dt (rad/s²). The final zero row of ``nu`` (nothing is applied after
    the run ends) is left out, as in metrics.json's ``max_abs_accel``.
    """
    import shapely

    t = np.asarray(result.t, dtype=float)
    eta = np.asarray(result.eta, dtype=float).reshape(len(t), 3)
    nu = np.asarray(result.nu, dtype=float).reshape(len(t), 3)
    path = np.asarray(result.path, dtype=float).reshape(-1, 2)
    if len(path) >= 2:
        line = shapely.LineString(path)
    else:
        line = shapely.Point(path[0]) if len(path) else None
    xte = (shapely.distance(line, shapely.points(eta[:, :2])) if line is not None and len(eta)
           else np.zeros(0))
    applied = nu[:-1]
    if len(applied) >= 2:
        dt = np.diff(t[: len(applied)])
        ok = dt > 0
        d = np.diff(applied, axis=0)[ok] / dt[ok, None]
        lin, yaw = np.hypot(d[:, 0], d[:, 1]), d[:, 2]
    else:
        lin = yaw = np.zeros(0)
    out = {}
    for key, values in (("cross_track", xte), ("accel", lin), ("yaw_accel", yaw)):
        unit = {"cross_track": "m", "accel": "ms2", "yaw_accel": "rads2"}[key]
        out[f"{key}_rms_{unit}"], out[f"{key}_max_{unit}"] = _rms_max(values)
    return out


def score(row: dict, scenario: Scenario) -> float:
    """The VRX-style score of a run's row (the module docstring has the formula), in [0, 100]."""
    if row.get("status") != "ok" or not row.get("docked") or row.get("collision"):
        return 0.0
    g = scenario.goal

    def term(x):
        return min(max(float(x), 0.0), 1.0) if x is not None and math.isfinite(float(x)) else 0.0

    e_p, e_h = row.get("final_position_error_m"), row.get("final_heading_error_deg")
    t, c = row.get("time_to_dock_s"), row.get("min_clearance_m")
    w = SCORE_WEIGHTS
    s = (w["position"] * term(None if e_p is None else 1.0 - e_p / g.position_tolerance)
         + w["heading"] * term(None if e_h is None else 1.0 - e_h / math.degrees(g.heading_tolerance))
         + w["time"] * term(None if t is None else 1.0 - t / g.time_limit)
         + w["clearance"] * term(None if c is None else c / SCORE_CLEARANCE_M))
    return round(100.0 * s, 6)


def _clear_run_dir(out: Path) -> None:
    """Remove the run outputs a previous suite left in this run's folder (only those files)."""
    for name in ("trajectory.csv", "metrics.json", "events.csv", "run.png", "run.gif"):
        try:
            (out / name).unlink()
        except FileNotFoundError:
            pass


def run_one(task: Task) -> dict:
    """Dock one task, write its run outputs into ``task.out_dir`` and return its row.

    Never raises (``KeyboardInterrupt`` aside): any exception becomes a ``"failed"`` row whose
    ``failure`` is ``"<ExceptionType>: <message>"`` on one line.
    """
    from ..api import simulate
    from ..outputs import write_outputs

    t0 = time.perf_counter()

    def check_clock(t, total):
        if time.perf_counter() - t0 > task.timeout:
            raise _RunTimeout

    try:
        out = Path(task.out_dir)
        out.mkdir(parents=True, exist_ok=True)
        _clear_run_dir(out)
        result = simulate(task.scenario, solver=task.solver, plant=task.plant, progress=check_clock,
                          perception=task.perception, realtime=task.realtime)
        metrics = write_outputs(result, out)
        row = _base_row(task)
        row.update(_flatten_metrics(metrics))
        row.update(derived_metrics(result))
    except _RunTimeout:
        return failed_row(task, f"timeout after {task.timeout:g} s", time.perf_counter() - t0, "timeout")
    except Exception as exc:  # noqa: BLE001 - every failure is a row, never a crash of the suite
        text = f"{type(exc).__name__}: {exc}" if str(exc).strip() else type(exc).__name__
        return failed_row(task, text, time.perf_counter() - t0)
    if row["collision"]:
        row["status"], row["failure"] = "failed", f"contact: min clearance {row['min_clearance_m']:.3f} m"
    elif not row["docked"]:
        row["status"], row["failure"] = "failed", f"not docked: {row['reason']}"
    else:
        row["status"] = "ok"
    row["score"] = score(row, task.scenario)
    row["wall_s"] = time.perf_counter() - t0
    return row


def error_row(source: str, message: str) -> dict:
    """The row of a scenario file that did not load (status ``"error"``: not a run)."""
    return {"run": Path(source).stem, "source": source, "status": "error",
            "failure": _one_line(message), "reason": "bad scenario", "score": 0.0}


# ---------------------------------------------------------------------------------------------
# Running the tasks: local worker processes or a Dask cluster


def _worker_main(conn) -> None:  # pragma: no cover - runs in a child process
    """A local worker: run tasks from the pipe until it closes."""
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        conn.send(run_one(task))


class _Slot:
    """One local worker process and the task it is running."""

    def __init__(self, ctx):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker_main, args=(child,), daemon=True)
        self.proc.start()
        child.close()
        self.task: Task | None = None
        self.started = 0.0

    def give(self, task: Task) -> None:
        self.task, self.started = task, time.perf_counter()
        self.conn.send(task)

    def stop(self, kill: bool = False) -> None:
        if not kill:
            try:
                self.conn.send(None)
            except (OSError, ValueError):
                kill = True
            self.proc.join(5.0)
        if self.proc.is_alive():
            self.proc.kill()
            self.proc.join(5.0)
        self.conn.close()


def _run_local(tasks: Sequence[Task], workers: int, on_row: Callable[[Task, dict], None]) -> None:
    """Run the tasks in ``workers`` spawned processes, killing (and replacing) a worker whose
    run exceeds its timeout by ``HARD_KILL_GRACE_S``, or that dies."""
    ctx = multiprocessing.get_context("spawn")
    pending = deque(tasks)
    slots = [_Slot(ctx) for _ in range(max(1, min(workers, len(tasks))))]
    try:
        for s in slots:
            if pending:
                s.give(pending.popleft())
        while any(s.task is not None for s in slots):
            busy = [s for s in slots if s.task is not None]
            deadline = min(s.started + s.task.timeout + HARD_KILL_GRACE_S for s in busy if s.task is not None)
            _wait_any([s.conn for s in busy] + [s.proc.sentinel for s in busy],
                      timeout=max(0.0, deadline - time.perf_counter()))
            for i, s in enumerate(slots):
                if s.task is None:
                    continue
                task, row, replace_worker = s.task, None, False
                if s.conn.poll():
                    try:
                        row = s.conn.recv()
                    except (EOFError, OSError):
                        row, replace_worker = failed_row(task, f"worker process died (exit code "
                                                               f"{s.proc.exitcode})", reason="error"), True
                elif not s.proc.is_alive():
                    row = failed_row(task, f"worker process died (exit code {s.proc.exitcode})",
                                     time.perf_counter() - s.started)
                    replace_worker = True
                elif time.perf_counter() >= s.started + task.timeout + HARD_KILL_GRACE_S:
                    row = failed_row(task, f"timeout after {task.timeout:g} s",
                                     time.perf_counter() - s.started, "timeout")
                    replace_worker = True
                if row is None:
                    continue
                s.task = None
                on_row(task, row)
                if replace_worker:
                    s.stop(kill=True)
                    slots[i] = s = _Slot(ctx)
                if pending:
                    s.give(pending.popleft())
    finally:
        for s in slots:
            s.stop(kill=s.task is not None)


def connect(address: str, timeout: str = CONNECT_TIMEOUT):
    """A ``distributed.Client`` on the scheduler at ``address``.

    Raises
    ------
    SuiteError
        One line when the scheduler cannot be reached within ``timeout``.
    """
    from distributed import Client

    try:
        return Client(address, timeout=timeout)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise SuiteError(f"--scheduler {address}: cannot reach the Dask scheduler: "
                         f"{_one_line(exc) or type(exc).__name__}") from None


def _run_dask(tasks: Sequence[Task], client, on_row: Callable[[Task, dict], None]) -> None:
    """Run the tasks on a Dask cluster, as they complete."""
    from distributed import as_completed

    futures = client.map(run_one, list(tasks), pure=False)
    by_key = {f.key: t for f, t in zip(futures, tasks)}
    for fut in as_completed(futures):
        task = by_key[fut.key]
        try:
            row = fut.result()
        except Exception as exc:  # noqa: BLE001 - e.g. a worker that died (KilledWorker)
            row = failed_row(task, f"dask: {type(exc).__name__}: {exc}")
        on_row(task, row)


def _is_terminal(stream) -> bool:
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed stream
        return False


def progress_line(done: int, total: int, run: str, row: dict) -> str:
    """The progress line of a finished run where stderr is not a terminal:
    ``[3/12] small-r2: docked in 93.2 s`` or ``[4/12] short: failed: not docked: time limit``."""
    if row.get("status") == "ok" and row.get("time_to_dock_s") is not None:
        what = f"docked in {float(row['time_to_dock_s']):.1f} s"
    else:
        what = f"{row.get('status') or 'failed'}: {_one_line(row.get('failure') or row.get('reason') or '?')}"
    return f"[{done}/{total}] {run}: {what}"


def run_tasks(tasks: Sequence[Task], *, workers: int | None = None, client=None,
              progress: bool = False) -> list[dict]:
    """Run every task, locally (``workers`` processes, default the CPU count) or on the Dask
    ``client``; return the rows in task order. ``progress``: a rich progress bar on stderr when
    it is a terminal, else one line per finished run (:func:`progress_line`)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    rows: list[dict | None] = [None] * len(tasks)
    position = {t.index: i for i, t in enumerate(tasks)}
    live = progress and _is_terminal(sys.stderr)
    done = 0
    with Progress(TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TextColumn("runs"), TimeElapsedColumn(), transient=True, disable=not live) as bar:
        bar_task = bar.add_task("suite", total=len(tasks))

        def on_row(task: Task, row: dict) -> None:
            nonlocal done
            rows[position[task.index]] = row
            done += 1
            bar.update(bar_task, advance=1, description=f"suite: {task.run} {row['status']}")
            if progress and not live:
                print(progress_line(done, len(tasks), task.run, row), file=sys.stderr, flush=True)

        if not tasks:
            return []
        if client is not None:
            _run_dask(tasks, client, on_row)
        else:
            _run_local(tasks, workers or os.cpu_count() or 1, on_row)
    return [r for r in rows if r is not None]


# ---------------------------------------------------------------------------------------------
# Summary and outputs


def _values(rows, key) -> np.ndarray:
    return np.array([float(r[key]) for r in rows if r.get(key) is not None
                     and math.isfinite(float(r[key]))], dtype=float)


def _stat(x: np.ndarray, how: str) -> float | None:
    if x.size == 0:
        return None
    stats: dict[str, Callable[[np.ndarray], float]] = {
        "median": np.median, "min": np.min, "max": np.max, "mean": np.mean,
        "p95": lambda a: np.percentile(a, 95)}
    value = stats[how](x)
    return float(value)


def _share_over(done: Sequence[dict]) -> float | None:
    """Of the solves of the completed runs, the share above ``metrics.SOLVE_BAR_MS``."""
    over = steps = 0
    for r in done:
        if r.get("solve_ms_over_5ms") is not None and r.get("steps"):
            over, steps = over + int(r["solve_ms_over_5ms"]), steps + int(r["steps"])
    return over / steps if steps else None


def summarize(rows: Sequence[dict]) -> dict:
    """The suite's summary figures over its runs (rows with status ``"error"`` are files that
    did not load: counted, not runs). Distributions are over the runs that completed; the
    success rate and the mean score over every run (a failed run scores 0)."""
    runs = [r for r in rows if r.get("status") != "error"]
    done = [r for r in runs if r.get("steps") is not None]  # completed: it has metrics
    docked = [r for r in done if r.get("docked")]
    ok = [r for r in runs if r.get("status") == "ok"]
    s = {
        "runs": len(runs),
        "ok": len(ok),
        "failed": len(runs) - len(ok),
        "errors": sum(1 for r in runs if r.get("reason") in ("error", "timeout")),
        "scenario_errors": len(rows) - len(runs),
        "success_rate": len(ok) / len(runs) if runs else None,
        "docked": len(docked),
        "contacts": sum(1 for r in done if r.get("collision")),
        "traffic_margin_broken": sum(1 for r in done if r.get("traffic_margin_held") is False),
        "min_traffic_clearance_m_min": _stat(_values(done, "min_traffic_clearance_m"), "min"),
        "final_position_error_m_median": _stat(_values(done, "final_position_error_m"), "median"),
        "final_position_error_m_p95": _stat(_values(done, "final_position_error_m"), "p95"),
        "final_heading_error_deg_median": _stat(_values(done, "final_heading_error_deg"), "median"),
        "final_heading_error_deg_p95": _stat(_values(done, "final_heading_error_deg"), "p95"),
        "time_to_dock_s_median": _stat(_values(docked, "time_to_dock_s"), "median"),
        "min_clearance_m_min": _stat(_values(done, "min_clearance_m"), "min"),
        "min_clearance_m_median": _stat(_values(done, "min_clearance_m"), "median"),
        "cross_track_rms_m_median": _stat(_values(done, "cross_track_rms_m"), "median"),
        "accel_rms_ms2_median": _stat(_values(done, "accel_rms_ms2"), "median"),
        "accel_max_ms2_max": _stat(_values(done, "accel_max_ms2"), "max"),
        "yaw_accel_rms_rads2_median": _stat(_values(done, "yaw_accel_rms_rads2"), "median"),
        "yaw_accel_max_rads2_max": _stat(_values(done, "yaw_accel_max_rads2"), "max"),
        "solve_ms_median_median": _stat(_values(done, "solve_ms_median"), "median"),
        "solve_ms_p95_max": _stat(_values(done, "solve_ms_p95"), "max"),
        "solve_ms_p99_max": _stat(_values(done, "solve_ms_p99"), "max"),
        # the share of every solve of the suite above SOLVE_BAR_MS: the pooled p99 is under it
        # exactly when this is at most 0.01
        "solve_share_over_5ms": _share_over(done),
        "score_mean": _stat(_values(runs, "score"), "mean"),
    }
    return s


def _csv_value(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def columns_of(rows: Sequence[dict]) -> list[str]:
    """:data:`COLUMNS`, then any other key the rows carry (sorted), so nothing is dropped."""
    extra = sorted({k for r in rows for k in r} - set(COLUMNS))
    return [*COLUMNS, *extra]


MD_COLUMNS = ("run", "status", "reason", "time_to_dock_s", "final_position_error_m",
              "final_heading_error_deg", "min_clearance_m", "cross_track_rms_m", "accel_rms_ms2",
              "solve_ms_median", "solve_ms_p95", "score", "failure")


def _md_cell(text: str) -> str:
    return text.replace("|", "\\|")


def write_suite(rows: Sequence[dict], summary: dict, out: str | Path) -> None:
    """Write suite.csv, suite.md, summary.json and report.html into ``out``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    cols = columns_of(rows)
    with open(out / "suite.csv", "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(cols)
        for r in rows:
            w.writerow([_csv_value(r.get(c)) for c in cols])
    md = ["| " + " | ".join(MD_COLUMNS) + " |", "|" + "---|" * len(MD_COLUMNS)]
    for r in rows:
        md.append("| " + " | ".join(_md_cell(format_value(c, r.get(c))) for c in MD_COLUMNS) + " |")
    md += ["", "## Summary", ""]
    md += [f"- {label}: {format_value(key, summary.get(key)) or '—'}" for key, label in SUMMARY_LABELS]
    failures = [r for r in rows if r.get("status") != "ok"]
    if failures:
        md += ["", "## Failures", ""]
        md += [f"- `{r['run']}` ({r['source']}): {r['failure']}" for r in failures]
    broken = [r for r in rows if r.get("traffic_margin_broken")]
    if broken:
        md += ["", "## Traffic margin broken", ""]
        md += [f"- `{r['run']}`: {_md_cell(str(r['traffic_margin_broken']))}" for r in broken]
    (out / "suite.md").write_text("# Suite\n\n" + "\n".join(md) + "\n", encoding="utf-8")
    doc = dict(summary)
    doc["failures"] = [{"run": r["run"], "source": r["source"], "status": r["status"],
                        "failure": r["failure"]} for r in failures]
    (out / "summary.json").write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    write_report(rows, summary, out)


@dataclass
class SuiteResult:
    rows: list[dict]
    summary: dict
    tasks: list[Task]
    wall_s: float

    @property
    def failed(self) -> list[dict]:
        """The runs that failed or did not dock (files that did not load are not runs)."""
        return [r for r in self.rows if r.get("status") == "failed"]


def run_suite(scenarios: Sequence[Scenario], out: str | Path, *, errors: Sequence[tuple[str, str]] = (),
              random: int = 0, seed: int = 0, workers: int | None = None, client=None,
              solver: str | Solver = "panoc", timeout: float = DEFAULT_TIMEOUT_S,
              progress: bool = False, plant: str = "kinematic", perception: str | None = None,
              realtime: bool = False) -> SuiteResult:
    """Run a suite and write its outputs into ``out``.

    ``errors`` (from :func:`collect`) become rows with status ``"error"`` after the runs.
    ``client``: a ``distributed.Client`` (:func:`connect`) to run on a Dask cluster instead of
    ``workers`` local processes; it is not closed here.
    """
    t0 = time.perf_counter()
    tasks = make_tasks(scenarios, out, random=random, seed=seed, solver=solver, timeout=timeout,
                       plant=plant, perception=perception, realtime=realtime)
    rows = run_tasks(tasks, workers=workers, client=client, progress=progress)
    rows += [error_row(src, msg) for src, msg in errors]
    summary = summarize(rows)
    write_suite(rows, summary, out)
    return SuiteResult(rows=rows, summary=summary, tasks=tasks, wall_s=time.perf_counter() - t0)
