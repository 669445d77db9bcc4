"""Fuzzing and injected solver faults: every outcome is a clean result or a clean error.

- Random scenario documents (valid and broken), as dicts and as TOML text with byte-level damage:
  ``parse_scenario`` / ``load_scenario`` return a Scenario or raise one-line ScenarioError, and a
  valid scenario plans (or raises one-line PlanningError) and runs MPC steps with sane commands.
- Random polygons (degenerate, huge, tiny, NaN): the geometry and planner calls return or raise
  ValueError with a message, nothing else.
- The pyo3 solver: 2,000 fuzzed calls here (``tools/soak.py`` runs 10^5), and hypothesis over
  whole parameter vectors.
- Solver trouble in the closed loop (non-convergence with a worse plan, a time-out, a NaN plan,
  an exception, ...): no non-finite or out-of-bounds command is ever applied, and every fallback
  is counted in ``metrics.json``.

Hypothesis runs derandomized here (a stable suite); ``AUTOBERTH_FUZZ_EXAMPLES=N`` raises the
number of examples per target for a longer local hunt.
"""
from __future__ import annotations

import atexit
import copy
import importlib.util
import json
import math
import os
import shutil
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from autoberth import _solver as ext
from autoberth import geometry
from autoberth.api import simulate
from autoberth.control.mpc import Controller
from autoberth.outputs import write_outputs
from autoberth.outputs.metrics import compute_metrics
from autoberth.planning import planner
from autoberth.planning.planner import PlanningError
from autoberth.scenario import FieldError, Harbor, Scenario, ScenarioError, Vessel, load_scenario, parse_scenario
from autoberth.sim.world import Snapshot
from autoberth.solvers import make_solver
from autoberth.solvers.base import SolveOutcome
from autoberth.solvers.panoc import compiled_solver

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = ROOT / "scenarios"


def _load_tool():
    spec = importlib.util.spec_from_file_location("autoberth_soak_tool", ROOT / "tools" / "soak.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


soak_tool = _load_tool()

_EXAMPLES = int(os.environ.get("AUTOBERTH_FUZZ_EXAMPLES", "0"))


def fuzz_settings(n: int):
    return settings(max_examples=_EXAMPLES or n, deadline=None, derandomize=not _EXAMPLES,
                    database=None, suppress_health_check=[HealthCheck.too_slow,
                                                          HealthCheck.filter_too_much,
                                                          HealthCheck.data_too_large])


def assert_one_line(message: str, prefix: str = "") -> None:
    assert message and "\n" not in message and "Traceback" not in message, message
    assert message.startswith(prefix), (prefix, message)


# =============================================================================================
# Scenario documents

JUNK = st.one_of(
    st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 1e-300, 0, -1, 0.0,
                     10 ** 400,
                     -(10 ** 30), "", "x", True, False, [], {}, [[]], [[0, 0]],
                     [[0, 0], [0, 0], [0, 0]], [[0, 0], [1, 1], [2, 2]], [1, 2], [1, 2, 3, 4]]),
    st.floats(),
    st.integers(-(2 ** 70), 2 ** 70),
    st.text(max_size=8),
    st.lists(st.floats(), max_size=4),
    st.lists(st.lists(st.floats(-1e4, 1e4), min_size=2, max_size=2), max_size=6),
    st.dictionaries(st.text(max_size=6), st.integers(), max_size=2),
)


@st.composite
def convex_vertices(draw, centre, radius, n_min=3, n_max=4):
    """A strictly convex polygon: points on a circle at well-separated angles."""
    n = draw(st.integers(n_min, n_max))
    start = draw(st.floats(0, 2 * math.pi))
    gaps = draw(st.lists(st.floats(0.3, 1.0), min_size=n, max_size=n))
    angles = start + np.cumsum(gaps) / sum(gaps) * 2 * math.pi
    pts = [[round(centre[0] + radius * math.cos(a), 3), round(centre[1] + radius * math.sin(a), 3)]
           for a in angles]
    if draw(st.booleans()):
        pts = pts[::-1]  # either orientation
    return pts


@st.composite
def scenario_docs(draw):
    """A scenario document that is often valid: random box harbor, convex obstacles, poses."""
    w = draw(st.floats(20, 300))
    h = draw(st.floats(20, 200))
    doc: dict = {"name": draw(st.sampled_from(["fuzz", "f-1", "dock me", "ø"]))}
    if draw(st.booleans()):
        doc["description"] = draw(st.text(max_size=20))
    harbor: dict = {"boundary": [[0, 0], [w, 0], [w, h], [0, h]]}
    if draw(st.integers(0, 3)) == 0:
        harbor["boundary"] = draw(convex_vertices((w / 2, h / 2), min(w, h) / 2, 3, 10))
    obstacles = []
    for i in range(draw(st.sampled_from([0, 0, 1, 1, 2, 3, 5]))):
        c = (draw(st.floats(0, w)), draw(st.floats(0, h)))
        poly = draw(convex_vertices(c, draw(st.floats(0.5, 25))))
        obstacles.append({"name": f"o{i}", "vertices": poly} if draw(st.booleans()) else poly)
    if obstacles or draw(st.booleans()):
        harbor["obstacles"] = obstacles
    if draw(st.booleans()):
        harbor["safety_margin"] = draw(st.floats(0, 3))
    doc["harbor"] = harbor
    if draw(st.booleans()):
        vessel: dict = {}
        for key, lo, hi in (("length", 0.5, 40), ("beam", 0.3, 10), ("yaw_rate", 0.01, 2)):
            if draw(st.booleans()):
                vessel[key] = draw(st.floats(lo, hi))
        if draw(st.booleans()):
            vessel["surge"] = [draw(st.floats(-3, 0)), draw(st.floats(0.5, 4))]
            vessel["cruise_speed"] = draw(st.floats(0.1, vessel["surge"][1]))
        doc["vessel"] = vessel

    def pose():
        m = 8.0 if draw(st.integers(0, 3)) else 0.0  # mostly well inside the boundary
        return [draw(st.floats(min(m, w / 2), max(w - m, w / 2))),
                draw(st.floats(min(m, h / 2), max(h - m, h / 2))), draw(st.floats(-720, 720))]

    doc["start"] = {"pose": pose()}
    goal: dict = {"pose": pose() if draw(st.integers(0, 9)) else list(doc["start"]["pose"])}
    for key, lo, hi in (("position_tolerance", 0.05, 2), ("heading_tolerance", 0.5, 30),
                        ("time_limit", 1, 50)):
        if draw(st.booleans()):
            goal[key] = draw(st.floats(lo, hi))
    doc["goal"] = goal
    traffic = []
    for _ in range(draw(st.integers(0, 2))):
        traffic.append({"center": [draw(st.floats(-50, w + 50)), draw(st.floats(-50, h + 50))],
                        "velocity": [draw(st.floats(-2, 2)), draw(st.floats(-2, 2))],
                        "semi_axes": [draw(st.floats(1, 10)), draw(st.floats(0.5, 4))],
                        "heading": draw(st.floats(-180, 180))})
    if traffic:
        doc["traffic"] = traffic
    if draw(st.integers(0, 4)) == 0:
        doc["environment"] = {"current": [draw(st.floats(-1, 1)), draw(st.floats(-1, 1))],
                              "wind": [draw(st.floats(0, 20)), draw(st.floats(0, 360))]}
    return doc


def _paths(node, prefix=()):
    """Every (path, value) of a document, tables and arrays included."""
    yield prefix, node
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _paths(v, prefix + (i,))


@st.composite
def broken_docs(draw):
    """A scenario document with 1-3 mutations: a value replaced by junk, a key deleted, an
    unknown key added, or a list emptied."""
    doc = copy.deepcopy(draw(scenario_docs()))
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p, _ in _paths(doc) if p]
        path = draw(st.sampled_from(paths))
        parent = doc
        for key in path[:-1]:
            parent = parent[key]
        op = draw(st.sampled_from(["replace", "replace", "delete", "unknown", "empty"]))
        last = path[-1]
        if op == "replace":
            parent[last] = copy.deepcopy(draw(JUNK))  # JUNK holds shared lists
        elif op == "delete":
            del parent[last]
        elif op == "unknown":
            target = parent[last] if isinstance(parent[last], dict) else parent
            if isinstance(target, dict):
                target[draw(st.sampled_from(["colour", "nmae", "pose_", "x"]))] = 1
        elif isinstance(parent[last], (list, dict)):
            parent[last] = type(parent[last])()
    return doc


def _check_parse(doc):
    try:
        sc = parse_scenario(doc, "fuzz.toml")
    except ScenarioError as exc:
        assert_one_line(str(exc), "fuzz.toml: ")
        event("ScenarioError: " + _reason(str(exc)))
        return None
    assert isinstance(sc, Scenario)
    event("parsed")
    return sc


def _reason(message: str) -> str:
    """The kind of a message, for hypothesis' statistics: its key, without indices."""
    parts = message.split(": ")
    key = parts[1] if len(parts) > 2 else "-"
    return "".join(c for c in key if not c.isdigit()).split(" ")[0]


@fuzz_settings(300)
@given(doc=st.one_of(scenario_docs(), broken_docs(), broken_docs(),
                     st.dictionaries(st.sampled_from(["name", "harbor", "start", "goal", "vessel",
                                                      "traffic", "events", "x"]), JUNK, max_size=6)))
def test_fuzz_scenario_documents_parse_or_fail_cleanly(doc):
    sc = _check_parse(doc)
    if sc is not None:  # what parsed is what the format promises
        assert all(math.isfinite(x) for x in sc.start + sc.goal.pose)
        assert geometry.signed_area(sc.harbor.boundary) > 0


# --- the same documents as TOML text, damaged byte by byte -------------------------------------

def _toml_key(k: str) -> str:
    return k if k and all(c.isalnum() or c in "_-" for c in k) and k.isascii() else json.dumps(k)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}" for k, x in v.items()) + " }"
    raise TypeError(type(v))


def to_toml(doc: dict) -> str:
    """A small TOML writer for scenario documents (tables, arrays of tables, inline values)."""
    lines = [f"{_toml_key(k)} = {_toml_value(v)}" for k, v in doc.items()
             if not isinstance(v, dict) and not (isinstance(v, list) and v and
                                                 all(isinstance(x, dict) for x in v))]
    for k, v in doc.items():
        if isinstance(v, dict):
            lines.append(f"\n[{_toml_key(k)}]")
            lines += [f"{_toml_key(kk)} = {_toml_value(vv)}" for kk, vv in v.items()]
        elif isinstance(v, list) and v and all(isinstance(x, dict) for x in v):
            for item in v:
                lines.append(f"\n[[{_toml_key(k)}]]")
                lines += [f"{_toml_key(kk)} = {_toml_value(vv)}" for kk, vv in item.items()]
    return "\n".join(lines) + "\n"


def test_toml_writer_round_trips():
    text = to_toml({"name": "t", "harbor": {"boundary": [[0, 0], [1.5, 0], [1, 1]]},
                    "traffic": [{"center": [1, 2]}, {"center": [3, 4]}], "x": float("nan")})
    import tomllib

    parsed = tomllib.loads(text)
    assert parsed["harbor"]["boundary"][1] == [1.5, 0] and len(parsed["traffic"]) == 2
    assert math.isnan(parsed["x"])


_TMP = Path(tempfile.mkdtemp(prefix="autoberth-fuzz-"))
atexit.register(shutil.rmtree, _TMP, True)


@fuzz_settings(150)
@given(doc=st.one_of(scenario_docs(), broken_docs()),
       damage=st.lists(st.tuples(st.sampled_from(["flip", "insert", "delete"]), st.integers(0, 10 ** 6),
                                 st.integers(0, 255)), max_size=4))
def test_fuzz_scenario_files_load_or_fail_cleanly(doc, damage):
    data = bytearray(to_toml(doc).encode("utf-8"))
    for op, pos, byte in damage:
        if not data:
            break
        i = pos % len(data)
        if op == "flip":
            data[i] = byte
        elif op == "insert":
            data.insert(i, byte)
        else:
            del data[i]
    path = _TMP / "fuzz.toml"
    path.write_bytes(bytes(data))
    try:
        sc = load_scenario(path)
    except ScenarioError as exc:
        assert_one_line(str(exc), f"{path}: ")
        e = exc
        assert e.__cause__ is None and (e.__context__ is None or e.__suppress_context__)
        event("ScenarioError: " + ("invalid TOML" if "invalid TOML" in str(exc) else
                                   "not UTF-8" if "UTF-8" in str(exc) else "content"))
    else:
        assert isinstance(sc, Scenario)
        event("loaded")


# --- valid scenarios run through the pipeline ---------------------------------------------------

_PANOC = make_solver("panoc")


@fuzz_settings(100)
@given(doc=scenario_docs())
def test_fuzz_valid_scenarios_plan_and_step_cleanly(doc):
    sc = _check_parse(doc)
    if sc is None:
        return
    try:
        ctrl = Controller(sc, _PANOC)
    except PlanningError as exc:
        assert_one_line(str(exc))
        event("PlanningError")
        return
    event("planned and stepped")
    assert np.all(np.isfinite(ctrl.path)) and ctrl.path.shape[1] == 2
    eta, nu = np.array(sc.start, float), np.zeros(3)
    v = sc.vessel
    for k in range(3):
        r = ctrl.step(Snapshot(t=k * 0.25, eta=eta, nu=nu, traffic=sc.traffic))
        assert np.all(np.isfinite(r.nu))
        assert np.all(r.nu >= v.nu_min - 1e-9) and np.all(r.nu <= v.nu_max + 1e-9)
        eta = eta + 0.25 * np.array([r.nu[0] * math.cos(eta[2]) - r.nu[1] * math.sin(eta[2]),
                                     r.nu[0] * math.sin(eta[2]) + r.nu[1] * math.cos(eta[2]),
                                     r.nu[2]])
        nu = r.nu


# =============================================================================================
# Random polygons

SPECIAL = [float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 1e10, 1e-300, 0.0]


@st.composite
def polygons(draw):
    kind = draw(st.sampled_from(["random", "convex", "convex", "collinear", "repeated", "scaled",
                                 "special", "closing"]))
    if kind == "random":
        return draw(st.lists(st.tuples(st.floats(-100, 100), st.floats(-100, 100)), max_size=9))
    if kind in ("convex", "closing", "scaled"):
        pts = [tuple(p) for p in draw(convex_vertices((50, 50), 20, 3, 8))]
        if kind == "scaled":  # from 1e-14 (a speck) to 1e12 m (beyond MAX_COORD)
            scale = 10.0 ** draw(st.integers(-14, 12))
            pts = [(x * scale, y * scale) for x, y in pts]
        if kind == "closing":
            pts.append(pts[0])
        return pts
    if kind == "collinear":
        n = draw(st.integers(2, 6))
        a, b = draw(st.floats(-10, 10)), draw(st.floats(-10, 10))
        return [(float(t), a * t + b) for t in draw(st.lists(st.floats(-50, 50), min_size=n, max_size=n))]
    if kind == "repeated":
        pts = draw(convex_vertices((0, 0), 10, 3, 5))
        i = draw(st.integers(0, len(pts) - 1))
        return [tuple(p) for p in pts[: i + 1] + [pts[i]] + pts[i + 1:]]
    pts = [list(p) for p in draw(convex_vertices((0, 0), 10, 3, 5))]
    i, j = draw(st.integers(0, len(pts) - 1)), draw(st.integers(0, 1))
    pts[i][j] = draw(st.sampled_from(SPECIAL))
    return [tuple(p) for p in pts]


def _finite_small(v) -> bool:
    a = np.asarray(v, float).reshape(-1, 2) if len(v) else np.zeros((0, 2))
    return bool(np.all(np.isfinite(a)) and np.all(np.abs(a) <= geometry.MAX_COORD))


@fuzz_settings(400)
@given(poly=polygons(), d=st.floats(-30, 30))
def test_fuzz_polygons_geometry_returns_or_raises_value_error(poly, d):
    problem = geometry.check_simple_polygon(poly)
    assert problem is None or (isinstance(problem, str) and problem and "\n" not in problem)
    try:
        convex = geometry.is_convex(poly)
    except ValueError as exc:
        assert not _finite_small(poly), exc  # only unusable coordinates are an error
        event("is_convex: ValueError")
        return
    assert isinstance(convex, bool)
    event("simple and convex" if problem is None and convex else
          "not simple" if problem is not None else "simple, not convex")
    if problem is not None or not convex:
        for call in (lambda: geometry.halfspaces(poly), lambda: geometry.pad_convex(poly, d)):
            try:
                call()
            except ValueError as exc:
                assert_one_line(str(exc))
        return
    a, b = geometry.halfspaces(poly)
    assert np.allclose(np.linalg.norm(a, axis=1), 1.0)
    v = np.asarray(poly, float)
    assert np.all(b[:, None] - a @ v.T >= -1e-6 * max(1.0, float(np.abs(v).max())))
    assert geometry.signed_area(geometry.orient_ccw(poly)) > 0
    try:
        padded = geometry.pad_convex(poly, d)
    except ValueError as exc:
        assert d < 0 and "collapses" in str(exc)
    else:
        assert padded.shape == (len(poly), 2) and np.all(np.isfinite(padded))


@fuzz_settings(60)
@given(poly=polygons(), where=st.sampled_from(["obstacle", "boundary"]),
       start=st.tuples(st.floats(-20, 220), st.floats(-20, 220)),
       goal=st.tuples(st.floats(-20, 220), st.floats(-20, 220)))
def test_fuzz_polygons_in_the_planner_plan_or_raise_planning_error(poly, where, start, goal):
    box = ((0.0, 0.0), (200.0, 0.0), (200.0, 200.0), (0.0, 200.0))
    try:  # a Harbor validates itself: a bad polygon is refused when it is built
        harbor = Harbor(boundary=box, obstacles=(tuple(poly),)) if where == "obstacle" else \
            Harbor(boundary=tuple(poly), obstacles=())
    except FieldError as exc:
        assert_one_line(str(exc))
        event("FieldError")
        return
    try:
        pmap = planner.padded_map(harbor, Vessel())
        path = planner.plan_path(pmap, start, goal)
    except PlanningError as exc:
        assert_one_line(str(exc))
        event("PlanningError")
        return
    event("path")
    assert path.shape[1] == 2 and len(path) >= 2 and np.all(np.isfinite(path))
    np.testing.assert_array_equal(path[0], start)
    np.testing.assert_array_equal(path[-1], goal)


# =============================================================================================
# The pyo3 solver


@pytest.fixture(scope="module")
def recorded():
    return soak_tool.recorded_problems("small")


def test_fuzz_solver_2000_calls_no_crash(recorded):
    """2,000 fuzzed calls (every kind of tools/soak.py): zero crashes, every result sane."""
    stats = soak_tool.fuzz_solver(2000, seed=1, base=recorded)
    assert stats.total == 2000
    assert stats.crashes == []
    assert set(stats.calls) == set(soak_tool.KINDS)
    # every kind of outcome showed up: converged and capped solves, overflow, rejections
    for outcome in ("converged", "not_finite", "rejected non-finite", "rejected bad array"):
        assert stats.outcomes[outcome] > 0, stats.outcomes
    assert stats.outcomes["max_duration"] + stats.outcomes["max_iterations"] > 0  # capped solves
    assert stats.solve_calls > 1000
    assert math.isfinite(stats.max_internal_ms) and stats.max_internal_ms > 0


_NP, _NZ = ext.N_PARAMETERS, ext.N_DECISION
_SOLVER = compiled_solver(tolerance=1e-6, lbfgs_memory=20, max_iterations=200, max_duration_ms=4.5)


@fuzz_settings(300)
@given(p=hnp.arrays(np.float64, _NP, elements=st.floats(width=64)),
       z=hnp.arrays(np.float64, _NZ, elements=st.floats(-10, 10)))
def test_fuzz_solver_any_parameter_vector(p, z):
    try:
        r = _SOLVER.solve(p, z)
    except ValueError as exc:
        assert not np.all(np.isfinite(p)), exc
        assert str(exc).startswith("params[")
        event("ValueError (non-finite p)")
        return
    assert np.all(np.isfinite(p))
    assert soak_tool._check_result(r, _NZ) is None
    event(r.status)


# =============================================================================================
# Injected solver trouble in the closed loop


@pytest.fixture(scope="module")
def small():
    return load_scenario(SCENARIOS / "small.toml")


class Troubled:
    """Wraps a solver and injects one kind of trouble on chosen steps.

    faults: "max_iterations" (non-convergence: a worse but feasible plan), "max_duration" (a
    time-out with a worse iterate), "nan_plan" (NaN plan reported as converged with a finite
    cost), "nan_cost", "inf_plan", "out_of_bounds", "wrong_shape", "raise".
    """

    UNUSABLE = ("nan_plan", "nan_cost", "inf_plan", "out_of_bounds", "wrong_shape", "raise")

    def __init__(self, inner, fault: str, steps):
        self.inner, self.fault, self.steps, self.k = inner, fault, set(steps), 0
        self.name = f"troubled-{fault}"
        self.injected: list[int] = []

    def solve(self, p, nu_warm):
        k, self.k = self.k, self.k + 1
        out = self.inner.solve(p, nu_warm)
        if k not in self.steps:
            return out
        self.injected.append(k)
        f = self.fault
        if f in ("max_iterations", "max_duration"):
            lay = self.inner.form.layout
            lo, hi = p[lay["nu_min"]], p[lay["nu_max"]]
            zigzag = np.where(np.arange(out.nu.shape[0])[:, None] % 2 == 0, hi, lo)
            worse = np.broadcast_to(zigzag, out.nu.shape).copy()  # feasible, and very costly
            return SolveOutcome(nu=worse, cost=self.inner.cost(p, worse), status=f,
                                iterations=out.iterations, solve_ms=4.5 if f == "max_duration"
                                else out.solve_ms)
        if f == "nan_plan":
            return SolveOutcome(nu=np.full_like(out.nu, np.nan), cost=1.0, status="converged",
                                iterations=out.iterations, solve_ms=out.solve_ms)
        if f == "nan_cost":
            return SolveOutcome(nu=out.nu, cost=float("nan"), status="not_finite",
                                iterations=0, solve_ms=out.solve_ms)
        if f == "inf_plan":
            nu = out.nu.copy()
            nu[0, 0] = np.inf
            return SolveOutcome(nu=nu, cost=out.cost, status="converged",
                                iterations=out.iterations, solve_ms=out.solve_ms)
        if f == "out_of_bounds":
            return SolveOutcome(nu=out.nu * 100.0 + 10.0, cost=out.cost, status="converged",
                                iterations=out.iterations, solve_ms=out.solve_ms)
        if f == "wrong_shape":
            return SolveOutcome(nu=out.nu[:-1], cost=out.cost, status="converged",
                                iterations=out.iterations, solve_ms=out.solve_ms)
        if f == "raise":
            raise RuntimeError("injected solver failure")
        raise AssertionError(f)

    def cost(self, p, nu):
        return self.inner.cost(p, nu)


FAULT_STEPS = [0, 10, 11, 12, 30, 50, 51]


def _run(small, solver):
    seen = []
    run = simulate(small, solver=solver, on_step=lambda k, eta, res: seen.append(res.fallback))
    return run, seen


def _assert_safe(run, scenario):
    applied = np.asarray(run.nu)[:-1]
    assert np.all(np.isfinite(applied))
    v = scenario.vessel
    assert np.all(applied >= v.nu_min - 1e-9) and np.all(applied <= v.nu_max + 1e-9)


@pytest.mark.parametrize("fault", Troubled.UNUSABLE)
def test_unusable_solves_fall_back_and_are_counted(small, fault):
    solver = Troubled(make_solver("panoc"), fault, FAULT_STEPS)
    run, seen = _run(small, solver)
    _assert_safe(run, small)
    m = compute_metrics(run)
    assert solver.injected == FAULT_STEPS
    # step 0 has no previous plan: a controlled stop; every later fault rides the shifted plan
    assert [seen[k] for k in FAULT_STEPS] == ["controlled_stop"] + ["shifted_plan"] * 6
    assert m["fallbacks"]["controlled_stop"] == seen.count("controlled_stop") >= 1
    assert m["fallbacks"]["shifted_plan"] == seen.count("shifted_plan") >= 6
    assert m["fallbacks"]["kept_warm_start"] == seen.count("kept_warm_start")
    assert m["solver_failures"] >= len(FAULT_STEPS)
    assert m["docked"] and not m["collision"]  # a few bad solves do not spoil the docking


@pytest.mark.parametrize("fault", ["max_iterations", "max_duration"])
def test_worse_capped_solves_keep_the_warm_start(small, fault):
    steps = [s for s in FAULT_STEPS if s > 0]  # step 0 has no warm start to keep
    solver = Troubled(make_solver("panoc"), fault, steps)
    applied = {}

    def on_step(k, eta, res):
        applied[k] = (res.fallback, res.nu.copy(), res.warm[0].copy())

    run = simulate(small, solver=solver, on_step=on_step)
    _assert_safe(run, small)
    for k in steps:
        fallback, nu, warm0 = applied[k]
        assert fallback == "kept_warm_start", (k, fallback)
        np.testing.assert_allclose(nu, warm0)  # the shifted previous plan's first command
    m = compute_metrics(run)
    assert m["fallbacks"]["kept_warm_start"] == sum(f == "kept_warm_start" for f, _, _ in applied.values())
    assert m["fallbacks"]["kept_warm_start"] >= len(steps)
    assert m["solver_failures"] == 0  # a capped but usable solve is not a failure
    assert m["docked"] and not m["collision"]


def test_fallbacks_reach_metrics_json(small, tmp_path):
    solver = Troubled(make_solver("panoc"), "nan_plan", FAULT_STEPS)
    run = simulate(small, solver=solver)
    m = write_outputs(run, tmp_path)
    on_disk = json.loads((tmp_path / "metrics.json").read_text())
    assert on_disk["fallbacks"] == m["fallbacks"] == compute_metrics(run)["fallbacks"]
    assert on_disk["fallbacks"]["shifted_plan"] >= 6 and on_disk["fallbacks"]["controlled_stop"] >= 1
    assert on_disk["solver_failures"] == m["solver_failures"]


class Dies:
    """A solver that works for ``good`` steps and then returns a NaN plan for ever."""

    name = "dies"

    def __init__(self, good: int):
        self.inner, self.good, self.k = make_solver("panoc"), good, 0

    def solve(self, p, nu_warm):
        k, self.k = self.k, self.k + 1
        out = self.inner.solve(p, nu_warm)
        if k < self.good:
            return out
        return SolveOutcome(nu=np.full_like(out.nu, np.nan), cost=float("nan"), status="not_finite",
                            iterations=0, solve_ms=0.0)


def test_a_dead_solver_rides_the_shifted_plan_then_stops(small):
    seen = []
    run = simulate(small, solver=Dies(40), on_step=lambda k, eta, res: seen.append(res.fallback))
    _assert_safe(run, small)
    horizon = 40
    # the shifted plan is used until it runs out (N - 1 steps), then the controlled stop
    assert seen[40:40 + horizon - 1] == ["shifted_plan"] * (horizon - 1)
    assert seen[40 + horizon - 1] == "controlled_stop"
    m = compute_metrics(run)
    assert m["fallbacks"]["shifted_plan"] == seen.count("shifted_plan")
    assert m["fallbacks"]["controlled_stop"] == seen.count("controlled_stop")
    assert m["solver_failures"] == seen.count("shifted_plan") + seen.count("controlled_stop")


def test_a_dead_solver_brings_the_boat_to_rest(small):
    seen = []
    run = simulate(small, solver=Dies(60), on_step=lambda k, eta, res: seen.append(res.fallback))
    _assert_safe(run, small)
    stop = seen.index("controlled_stop")
    nu = np.abs(run.nu[stop:-1])
    # once the controlled stop starts, every component shrinks at the stop deceleration
    # (MpcConfig.stop_decel * dt per step) until the boat is at rest
    decel = np.array([0.4, 0.25, 0.15]) * 0.25
    steps_to_rest = int(np.max(np.ceil(nu[0] / decel)))
    assert len(nu) > steps_to_rest, f"the run ended ({run.reason}) before the boat came to rest"
    assert np.all(np.diff(nu, axis=0) <= 1e-12)
    assert np.all(nu[steps_to_rest] == 0.0), nu[steps_to_rest]


class CostRaises(Troubled):
    """The judge fails on the injected steps (plans of other steps may be judged too: a solve
    that ends step_bound is)."""

    def cost(self, p, nu):
        if self.k - 1 in self.steps:
            raise RuntimeError("injected judge failure")
        return self.inner.cost(p, nu)


def test_a_failing_cost_evaluation_is_a_failed_step_not_a_crash(small):
    run, seen = _run(small, CostRaises(make_solver("panoc"), "max_iterations", [10]))
    _assert_safe(run, small)
    # the capped plan cannot be judged against the warm start: the step has failed, the boat
    # rides the shifted previous plan, and the failure is counted
    assert seen[10] == "shifted_plan"
    assert all(f is None for f in seen[:10])
    m = compute_metrics(run)
    assert m["solver_failures"] == 1 and m["fallbacks"]["shifted_plan"] == 1
    assert m["docked"] and not m["collision"]
