"""Input validation everywhere: every bad input gets one clear error that names the offending value.

One table, ``CASES``, drives the tests and the documentation: each row is an input tried against a
public entry point (scenario loading, geometry, planner, parameter layout, solvers, controller,
command line) and the exact outcome it must get. Rows marked ``needs`` describe a change wanted in
a module this work may not edit; they run as strict xfails until that change lands.

``docs/bad-inputs.md`` is generated from the table::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python tests/test_validation.py > docs/bad-inputs.md

and ``test_bad_inputs_doc_is_current`` keeps the two in step.
"""
from __future__ import annotations

import atexit
import copy
import math
import shutil
import subprocess
import sys
import tempfile
import tomllib
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
from shapely.geometry import Polygon as ShapelyPolygon

from autoberth import _solver as ext
from autoberth import geometry, ocp
from autoberth.ocp import Formulation, ParamLayout, Sizes
from autoberth.planning import planner
from autoberth.planning.planner import PathTracker, PlanningError
from autoberth.scenario import FieldError, Harbor, ScenarioError, Vessel, load_scenario, parse_scenario
from autoberth.sim.world import Snapshot
from autoberth.solvers.panoc import compiled_solver

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "bad-inputs.md"
NAN, INF = float("nan"), float("inf")


# ---------------------------------------------------------------------------------------------
# The table


@dataclass(frozen=True)
class Case:
    area: str
    what: str  # the input, in words
    call: Callable  # () -> result; raises for a bad input
    exc: type | None  # the exception expected; None: a clean result is expected
    message: str  # the exact message (or, with exc None, a description of the result)
    check: Callable | None = None  # with exc None: result -> bool
    needs: str | None = None  # a change wanted in a file this work may not edit

    @property
    def id(self) -> str:
        return f"{self.area}: {self.what}"


GOOD = {
    "name": "t",
    "harbor": {"boundary": [[0, 0], [90, 0], [90, 60], [0, 60]],
               "obstacles": [[[40, 30], [48, 30], [48, 59], [40, 59]]]},
    "start": {"pose": [12.0, 15.0, 0.0]},
    "goal": {"pose": [50.95, 45.0, 90.0]},
}


def doc(**changes):
    """GOOD with changes: ``harbor__boundary=[...]`` sets doc["harbor"]["boundary"]."""
    d = copy.deepcopy(GOOD)
    for key, value in changes.items():
        *parents, last = key.split("__")
        node = d
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = value
    return d


def parse(**changes):
    return lambda: parse_scenario(doc(**changes), "bad.toml")


def _square(x0=0.0, y0=0.0, side=10.0):
    return [[x0, y0], [x0 + side, y0], [x0 + side, y0 + side], [x0, y0 + side]]


HARBOR = Harbor(boundary=tuple(map(tuple, _square(0, 0, 100))), obstacles=())
PMAP = None  # built lazily: padded_map is cheap, but keep import time low


def pmap():
    global PMAP
    if PMAP is None:
        PMAP = planner.padded_map(HARBOR, Vessel())
    return PMAP


SIZES = Sizes()
LAY = ParamLayout(SIZES)


def blocks(**changes):
    s = SIZES
    b = dict(eta0=np.zeros(3), nu_prev=np.zeros(3), eta_f=np.array([20.0, 3.0, 0.2]),
             nu_ref=np.array([1.5, 0, 0]), nu_min=np.array([-1.0, -0.5, -0.25]),
             nu_max=np.array([2.5, 0.5, 0.25]), weights=np.ones(len(ocp.WEIGHT_NAMES)),
             ref_offset=12.5 / 3, boundary=LAY.empty("boundary"), static=LAY.empty("static"),
             moving=LAY.empty("moving"), path=np.c_[np.linspace(0, 20, s.n_path), np.zeros(s.n_path)])
    b.update(changes)
    return b


def params(**changes):
    return LAY.pack(**blocks(**changes))


P0 = params()
WARM = np.tile([1.0, 0.0, 0.0], (SIZES.horizon, 1))


def p_with(index, value):
    p = P0.copy()
    p[index] = value
    return p


_PANOC = None


def panoc():
    global _PANOC
    if _PANOC is None:
        from autoberth.solvers.panoc import PanocSolver

        _PANOC = PanocSolver()
    return _PANOC


_IPOPT = None


def ipopt():
    global _IPOPT
    if _IPOPT is None:
        from autoberth.solvers import make_solver

        _IPOPT = make_solver("ipopt-ms")
    return _IPOPT


def ext_solver():
    return compiled_solver()


Z0 = np.full(ext.N_DECISION, 0.5)


# --- command line ------------------------------------------------------------------------------

_CLI_DIR = Path(tempfile.mkdtemp(prefix="autoberth-bad-"))
atexit.register(shutil.rmtree, _CLI_DIR, True)

TOML_GOOD = """name = "t"
[harbor]
boundary = [[0, 0], [90, 0], [90, 60], [0, 60]]
obstacles = [[[40, 30], [48, 30], [48, 59], [40, 59]]]
[start]
pose = [12.0, 15.0, 0.0]
[goal]
pose = [50.95, 45.0, 90.0]
"""


def cli(*args, toml: str | None = None, file: str = "bad.toml"):
    """Run the CLI in a scratch folder (relative paths keep messages stable); returns
    (exit status, the stderr lines, whether a traceback appeared)."""

    def run():
        if toml is not None:
            (_CLI_DIR / file).write_text(toml)
        r = subprocess.run([sys.executable, "-m", "autoberth.cli", *args], cwd=_CLI_DIR,
                           capture_output=True, text=True, timeout=600)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        return r.returncode, lines, "Traceback" in r.stderr

    return run


# A start deep in a slip with 1.0 m to the boat on each side and the bow 1 m off the pier: no
# route can leave it (planned for a point, the padding closes the slip). plan and dock refuse it
# with the same line, about the start.
TOML_SLIP_START = """name = "t"
[harbor]
boundary = [[0, 0], [150, 0], [150, 90], [0, 90]]
obstacles = [
  { name = "pier", vertices = [[30, 62], [120, 62], [120, 65], [30, 65]] },
  { name = "boat-w2", vertices = [[62.55, 49], [66.55, 49], [66.55, 61], [62.55, 61]] },
  { name = "boat-w1", vertices = [[68.05, 49], [72.05, 49], [72.05, 61], [68.05, 61]] },
  { name = "boat-e1", vertices = [[77.95, 49], [81.95, 49], [81.95, 61], [77.95, 61]] },
  { name = "boat-across", vertices = [[71, 46], [79, 46], [79, 47.5], [71, 47.5]] },
]
[start]
pose = [75.0, 54.75, 90.0]
[goal]
pose = [40.0, 20.0, 0.0]
"""
SLIP_START_MESSAGE = (
    "the start (75, 54.75, 90°) is 10.4 m from free water (in the padding of obstacles 2 (boat-w1) "
    "and 3 (boat-e1)), more than the 6.7 m allowed; the nearest obstacles are 0 (pier), 2 (boat-w1), "
    "3 (boat-e1) and 4 (boat-across), 1.00 m from the hull at the start")
# A berth in water that a pier and a quay close off from the start.
TOML_ENCLOSED = """name = "t"
[harbor]
boundary = [[0, 0], [120, 0], [120, 80], [0, 80]]
obstacles = [[[60, 30], [64, 30], [64, 80], [60, 80]], [[60, 26], [120, 26], [120, 30], [60, 30]]]
[start]
pose = [20.0, 20.0, 0.0]
[goal]
pose = [90.0, 55.0, 0.0]
"""
ENCLOSED_MESSAGE = ("no approach into the berth (90, 55, 0°): no path from start (20.0, 20.0) to the berth "
                    "(90.0, 55.0): the berth is enclosed by obstacles 0 and 1 and the boundary (their padded "
                    "shapes close it off from the start)")


def one_line_exit_2(message: str):
    return lambda r: r[0] == 2 and r[1] == [message] and not r[2]


def _traffic(**kw):
    t = {"center": [70.0, 50.0], "velocity": [0.0, 0.0], "semi_axes": [5.0, 2.0]}
    t.update(kw)
    return [t]


SCENARIO_NEEDS = "scenario.py parse_scenario"

CASES: list[Case] = [
    # --- scenario documents (parse_scenario / load_scenario) ----------------------------------
    Case("scenario", "start.pose = [nan, 15, 0]", parse(start__pose=[NAN, 15.0, 0.0]), ScenarioError,
         "bad.toml: start.pose[0]: must be a finite number, got nan"),
    Case("scenario", "goal.pose = [50.95, inf, 90]", parse(goal__pose=[50.95, INF, 90.0]),
         ScenarioError, "bad.toml: goal.pose[1]: must be a finite number, got inf"),
    Case("scenario", "start.pose with 2 numbers", parse(start__pose=[12.0, 15.0]), ScenarioError,
         "bad.toml: start.pose: expected 3 numbers, got 2"),
    Case("scenario", "start.pose = [[12, 15, 0]] (nested)", parse(start__pose=[[12.0, 15.0, 0.0]]),
         ScenarioError, "bad.toml: start.pose: expected 3 numbers, got 1"),
    Case("scenario", "harbor.boundary = [] (empty list)", parse(harbor__boundary=[]), ScenarioError,
         "bad.toml: harbor.boundary: needs at least 3 distinct vertices, got 0"),
    Case("scenario", "harbor.obstacles = [[]] (an empty polygon)", parse(harbor__obstacles=[[]]),
         ScenarioError, "bad.toml: harbor.obstacles[0]: needs at least 3 distinct vertices, got 0"),
    Case("scenario", "harbor.obstacles = [] (no obstacles)", parse(harbor__obstacles=[]), None,
         "accepted: open water", check=lambda sc: sc.harbor.obstacles == ()),
    Case("scenario", "L-shaped obstacle (6 vertices, not convex)",
         parse(harbor__obstacles=[[[40, 30], [48, 30], [48, 59], [44, 59], [44, 34], [40, 34]]]),
         None, "accepted: the original shape, 2 convex pieces for the MPC",
         check=lambda sc: len(sc.harbor.obstacles[0]) == 6 and len(sc.harbor.pieces.pieces) == 2),
    Case("scenario", "non-convex boundary",
         parse(harbor__boundary=[[0, 0], [90, 0], [90, 60], [70, 60], [70, 55], [0, 55]]), None,
         "accepted: its convex hull minus 1 notch",
         check=lambda sc: len(sc.harbor.pieces.notches) == 1),
    Case("scenario", "event adds a non-convex obstacle",
         parse(events=[{"at": 1.0, "add_obstacle": [[70, 5], [80, 5], [75, 8], [80, 12], [70, 12]]}]),
         ScenarioError, "bad.toml: events[0].add_obstacle: an obstacle added by an event must be "
         "convex with 3 or 4 vertices (harbor.obstacles may be any simple polygon)"),
    Case("scenario", "obstacle with 2 vertices", parse(harbor__obstacles=[[[40, 30], [48, 30]]]),
         ScenarioError, "bad.toml: harbor.obstacles[0]: needs at least 3 distinct vertices, got 2"),
    Case("scenario", "obstacle with collinear vertices",
         parse(harbor__obstacles=[[[40, 30], [44, 30], [48, 30]]]), ScenarioError,
         "bad.toml: harbor.obstacles[0]: edges 0 and 2 overlap at (40, 30)"),
    Case("scenario", "obstacle with a repeated vertex",
         parse(harbor__obstacles=[[[40, 30], [48, 30], [48, 30], [40, 59]]]), ScenarioError,
         "bad.toml: harbor.obstacles[0]: vertex 2 repeats vertex 1 at (48, 30)"),
    Case("scenario", "obstacle of zero size (three equal vertices)",
         parse(harbor__obstacles=[[[40, 30], [40, 30], [40, 30]]]), ScenarioError,
         "bad.toml: harbor.obstacles[0]: vertex 1 repeats vertex 0 at (40, 30)"),
    Case("scenario", "obstacle 1e-9 m across (degenerate)",
         parse(harbor__obstacles=[[[40, 30], [40 + 1e-9, 30], [40, 30 + 1e-9]]]), ScenarioError,
         "bad.toml: harbor.obstacles[0]: edges 0 and 1 overlap at (40, 30)"),
    Case("scenario", "self-crossing obstacle (bow tie)",
         parse(harbor__obstacles=[[[40, 30], [48, 30], [40, 59], [48, 59]]]), ScenarioError,
         "bad.toml: harbor.obstacles[0]: edges 1 and 3 cross at (44.0, 44.5)"),
    Case("scenario", "boundary corner at 1e200 m",
         parse(harbor__boundary=[[0, 0], [1e200, 0], [1e200, 1e200], [0, 1e200]]), ScenarioError,
         "bad.toml: harbor.boundary: vertex 1 is (1e+200, 0): coordinates must be within 1e+09 m "
         "of the origin"),
    Case("scenario", "vessel.surge = [2.5, -1] (inverted)", parse(vessel__surge=[2.5, -1.0]),
         ScenarioError, "bad.toml: vessel.surge: min 2.5 must be below max -1"),
    Case("scenario", "vessel.length = nan", parse(vessel__length=NAN), ScenarioError,
         "bad.toml: vessel.length: must be a finite number, got nan"),
    Case("scenario", "goal.time_limit = 0", parse(goal__time_limit=0), ScenarioError,
         "bad.toml: goal.time_limit: must be > 0, got 0"),
    Case("scenario", "traffic semi_axes = [5, 0]", parse(traffic=_traffic(semi_axes=[5.0, 0.0])),
         ScenarioError, "bad.toml: traffic[0].semi_axes: must be positive, got [5, 0]"),
    Case("scenario", "harbor.safety_margin = -inf", parse(harbor__safety_margin=-INF),
         ScenarioError, "bad.toml: harbor.safety_margin: must be a finite number, got -inf"),
    Case("scenario", "start pose equal to the goal pose", parse(start__pose=[50.95, 45.0, 90.0]),
         ScenarioError, "bad.toml: goal.pose: equals start.pose [50.95, 45, 90]: nothing to dock"),
    Case("scenario", "harbor.safety_margin = 10**400 (integer beyond float range)",
         parse(harbor__safety_margin=10 ** 400), ScenarioError,
         "bad.toml: harbor.safety_margin: must be a finite number, got an integer of 401 digits"),
    Case("scenario", "harbor.speed_limit = 0", parse(harbor__speed_limit=0), ScenarioError,
         "bad.toml: harbor.speed_limit: must be > 0, got 0"),
    Case("scenario", "harbor.origin = [95, 11] (latitude out of range)",
         parse(harbor__origin=[95, 11]), ScenarioError,
         "bad.toml: harbor.origin: latitude must be in (-90, 90) and longitude in [-180, 180] "
         "degrees, got [95, 11]"),
    Case("scenario", "goal.approach = 'sideways'", parse(goal__approach="sideways"), ScenarioError,
         "bad.toml: goal.approach: must be one of 'auto', 'bow', 'stern', got 'sideways'"),
    Case("scenario", "goal.settle_time = -1", parse(goal__settle_time=-1), ScenarioError,
         "bad.toml: goal.settle_time: must be between 0 and 600 s, got -1"),
    Case("scenario", "environment.gusts = 1 (not a boolean)", parse(environment={"gusts": 1}),
         ScenarioError, "bad.toml: environment.gusts: expected true or false, got a number"),
    Case("scenario", "environment.seed = -3", parse(environment={"seed": -3}), ScenarioError,
         "bad.toml: environment.seed: must be an integer >= 0 and below 2**63, got -3"),
    Case("scenario", "sensors.latency = 5", parse(sensors={"latency": 5}), ScenarioError,
         "bad.toml: sensors.latency: must be at most 2 s, got 5"),
    Case("scenario", "sensors.position_nose (typo)", parse(sensors={"position_nose": 0.1}),
         ScenarioError, "bad.toml: sensors.position_nose: unknown key 'position_nose' (did you mean "
         "'position_noise'?)"),
    Case("planner", "autoberth.plan: a start deep in a 1.0 m slip",
         lambda: __import__("autoberth").plan(parse_scenario(tomllib.loads(TOML_SLIP_START), "bad.toml")),
         PlanningError, SLIP_START_MESSAGE),
    Case("planner", "goal.approach = 'stern' where no stern approach fits (the berth backs onto the boundary)",
         lambda: __import__("autoberth").plan(parse_scenario(doc(goal__pose=[50.95, 52.0, 90.0],
                                                                 goal__approach="stern"), "bad.toml")),
         PlanningError, "no stern approach into the berth (50.95, 52, 90°): stern 12.5 m: leg too "
         "close to the boundary; stern 15.6 m: leg too close to the boundary; stern 18.8 m: leg too "
         "close to the boundary; ..."),
    Case("scenario", "goal.time_limit = 1e300", parse(goal__time_limit=1e300), ScenarioError,
         "bad.toml: goal.time_limit: must be at most 86400 s, got 1e+300"),
    Case("scenario", "start.pose = [1e300, 15, 0] (message length)",
         parse(start__pose=[1e300, 15.0, 0.0]), ScenarioError,
         "bad.toml: start.pose: hull sticks 1e+300 m out of the harbor boundary"),
    Case("scenario", "traffic velocity = [1e308, 0]", parse(traffic=_traffic(velocity=[1e308, 0.0])),
         ScenarioError, "bad.toml: traffic[0].velocity: speed 1e+308 m/s is beyond 100 m/s"),
    # --- scenario dataclasses built in code -------------------------------------------------------
    Case("scenario", "Vessel(length=nan) built in code", lambda: Vessel(length=NAN), ValueError,
         "Vessel.length must be a finite number > 0, got nan"),
    # --- geometry ------------------------------------------------------------------------------
    Case("geometry", "hull_radius(nan, 3.9)", lambda: geometry.hull_radius(NAN, 3.9), ValueError,
         "hull length must be a finite number, got nan"),
    Case("geometry", "hull_radius(-1, 3.9)", lambda: geometry.hull_radius(-1.0, 3.9), ValueError,
         "hull length must be > 0, got -1"),
    Case("geometry", "hull_polygon((0, 0), ...) (pose of 2 numbers)",
         lambda: geometry.hull_polygon((0, 0), 12.5, 3.9), ValueError, "pose must be 3 numbers, got 2"),
    Case("geometry", "hull_polygon((nan, 0, 0), ...)",
         lambda: geometry.hull_polygon((NAN, 0, 0), 12.5, 3.9), ValueError,
         "pose must be finite numbers, got [nan, 0.0, 0.0]"),
    Case("geometry", "reference_points((0, 0, inf), 12.5)",
         lambda: geometry.reference_points((0, 0, INF), 12.5), ValueError,
         "pose must be finite numbers, got [0.0, 0.0, inf]"),
    Case("geometry", "check_simple_polygon([]) (empty list)",
         lambda: geometry.check_simple_polygon([]), None,
         "returns 'needs at least 3 distinct vertices, got 0'",
         check=lambda r: r == "needs at least 3 distinct vertices, got 0"),
    Case("geometry", "check_simple_polygon with a vertex at 1e300",
         lambda: geometry.check_simple_polygon([[0, 0], [1e300, 0], [0, 1]]), None,
         "returns 'vertex 1 is (1e+300, 0): coordinates must be within 1e+09 m of the origin'",
         check=lambda r: r == "vertex 1 is (1e+300, 0): coordinates must be within 1e+09 m of the "
                              "origin"),
    Case("geometry", "is_convex with a NaN vertex",
         lambda: geometry.is_convex([[0, 0], [1, 0], [NAN, 1]]), ValueError,
         "is_convex: vertex 2 is (nan, 1): coordinates must be finite numbers"),
    Case("geometry", "is_convex([]) (empty list)", lambda: geometry.is_convex([]), None,
         "returns False", check=lambda r: r is False),
    Case("geometry", "halfspaces([]) (empty list)", lambda: geometry.halfspaces([]), ValueError,
         "halfspaces: needs at least 3 vertices, got 0"),
    Case("geometry", "halfspaces of an (3, 3) array", lambda: geometry.halfspaces(np.zeros((3, 3))),
         ValueError, "halfspaces: vertices must have shape (m, 2), got (3, 3)"),
    Case("geometry", "halfspaces of a square with a repeated vertex",
         lambda: geometry.halfspaces([[0, 0], [0, 0], [10, 0], [10, 10]]), ValueError,
         "halfspaces needs a strictly convex polygon, got [(0, 0), (0, 0), (10, 0), (10, 10)]"),
    Case("geometry", "pad_convex(square, nan)", lambda: geometry.pad_convex(_square(), NAN),
         ValueError, "pad_convex distance must be a finite number, got nan"),
    Case("geometry", "pad_convex(square, inf)", lambda: geometry.pad_convex(_square(), INF),
         ValueError, "pad_convex distance must be a finite number, got inf"),
    Case("geometry", "pad_convex of collinear points",
         lambda: geometry.pad_convex([[0, 0], [1, 0], [2, 0]], 1.0), ValueError,
         "pad_convex needs a strictly convex polygon, got [(0, 0), (1, 0), (2, 0)]"),
    Case("geometry", "pad_convex(10 m square, -6) (shrinks to nothing)",
         lambda: geometry.pad_convex(_square(), -6.0), ValueError,
         "shrinking by 6 m collapses the polygon (edge 0 flips over)"),
    Case("geometry", "ellipse_polygon with semi-axes (nan, 1)",
         lambda: geometry.ellipse_polygon((0, 0), (NAN, 1), 0.0), ValueError,
         "semi-axes must be positive finite numbers, got (nan, 1)"),
    Case("geometry", "ellipse_polygon with n = 2", lambda: geometry.ellipse_polygon((0, 0), (2, 1), 0.0, n=2),
         ValueError, "ellipse_polygon needs an integer n >= 3 vertices, got 2"),
    Case("geometry", "inflate_ellipse_axes((8, 3), inf)",
         lambda: geometry.inflate_ellipse_axes((8, 3), INF), ValueError,
         "inflation distance must be a finite number, got inf"),
    Case("geometry", "signed_distance(hull, empty polygon)",
         lambda: geometry.signed_distance(geometry.hull_polygon((0, 0, 0), 12.5, 3.9), ShapelyPolygon()),
         ValueError, "expected a non-empty shapely geometry, got an empty one"),
    Case("geometry", "boundary_clearance with a 2-vertex boundary",
         lambda: geometry.boundary_clearance(geometry.hull_polygon((0, 0, 0), 12.5, 3.9), [[0, 0], [1, 0]]),
         ValueError, "boundary: needs at least 3 vertices, got 2"),
    # --- planner -------------------------------------------------------------------------------
    Case("scenario", "Harbor: boundary with a NaN corner (built in code)",
         lambda: Harbor(boundary=((0, 0), (90, 0), (NAN, 60)), obstacles=()),
         FieldError, "harbor.boundary: coordinates must be finite numbers"),
    Case("scenario", "Harbor: empty boundary (built in code)",
         lambda: Harbor(boundary=(), obstacles=()), FieldError,
         "harbor.boundary: needs at least 3 distinct vertices, got 0"),
    Case("scenario", "Harbor: obstacle with a repeated vertex (built in code)",
         lambda: Harbor(boundary=HARBOR.boundary, obstacles=(((10, 10), (20, 10), (20, 10), (10, 20)),)),
         FieldError, "harbor.obstacles[0]: vertex 2 repeats vertex 1 at (20, 10)"),
    Case("scenario", "replace(scenario, start=...) onto a pier (validated like a file)",
         lambda: replace(load_scenario(ROOT / "scenarios" / "small.toml"), start=(44.0, 40.0, 0.0)),
         FieldError, "start.pose: hull overlaps obstacle 0 by 10.25 m (needs >= 0.50 m safety margin)"),
    Case("planner", "padded_map: Vessel(length=nan)",
         lambda: planner.padded_map(HARBOR, Vessel(length=NAN)), ValueError,
         "Vessel.length must be a finite number > 0, got nan"),
    Case("scenario", "Harbor: safety_margin = -1 (built in code)",
         lambda: Harbor(boundary=HARBOR.boundary, obstacles=(), safety_margin=-1.0), FieldError,
         "harbor.safety_margin must be a finite number >= 0, got -1.0"),
    Case("planner", "padded_map: padding = nan", lambda: planner.padded_map(HARBOR, Vessel(), padding=NAN),
         PlanningError, "padding must be a finite number >= 0, got nan"),
    Case("planner", "padded_map: 20 x 6 m harbor for a 12.5 m boat",
         lambda: planner.padded_map(Harbor(boundary=((0, 0), (20, 0), (20, 6), (0, 6)), obstacles=()),
                                    Vessel()), PlanningError,
         "the harbor boundary is too small for the padding: shrinking by 3.35356 m collapses the "
         "polygon (edge 1 flips over)"),
    Case("planner", "plan_path: start (nan, 1)", lambda: planner.plan_path(pmap(), (NAN, 1), (50, 50)),
         PlanningError, "start must be two finite numbers (x, y), got [nan, 1.0]"),
    Case("planner", "plan_path: start of 3 numbers", lambda: planner.plan_path(pmap(), (1, 2, 3), (50, 50)),
         PlanningError, "start must be two finite numbers (x, y), got [1.0, 2.0, 3.0]"),
    Case("planner", "plan_path: start at 1e300 m", lambda: planner.plan_path(pmap(), (1e300, 20), (50, 50)),
         PlanningError, "start must lie within 1e+09 m of the origin, got [1e+300, 20.0]"),
    Case("planner", "plan_path: max_snap = nan",
         lambda: planner.plan_path(pmap(), (20, 20), (50, 50), max_snap=NAN), ValueError,
         "max_snap must be a finite number >= 0, got nan"),
    Case("planner", "plan_path: not a PaddedMap", lambda: planner.plan_path(HARBOR, (20, 20), (50, 50)),
         TypeError, "plan_path needs a PaddedMap (from padded_map), got Harbor"),
    Case("planner", "plan_path: start equal to goal", lambda: planner.plan_path(pmap(), (20, 20), (20, 20)),
         None, "returns the two-point path [[20, 20], [20, 20]] (documented)",
         check=lambda r: np.array_equal(r, [[20.0, 20.0], [20.0, 20.0]])),
    Case("planner", "PathTracker of an empty path", lambda: PathTracker(np.zeros((0, 2))), ValueError,
         "path must have shape (K, 2) with K >= 1, got (0, 2)"),
    Case("planner", "PathTracker with a NaN point", lambda: PathTracker([[0, 0], [NAN, 1]]), ValueError,
         "path must contain finite coordinates, got point 1 = [nan, 1.0]"),
    Case("planner", "PathTracker with zero-length segments",
         lambda: PathTracker([[0, 0], [0, 0], [3, 4], [3, 4]]), None,
         "accepted: repeated points dropped, length 5",
         check=lambda t: t.length == 5.0 and len(t.path) == 2),
    Case("planner", "PathTracker of one repeated point", lambda: PathTracker([[3, 4], [3, 4]]), None,
         "accepted: length 0, every point_at is (3, 4)",
         check=lambda t: t.length == 0.0 and np.array_equal(t.point_at(7.0), [3.0, 4.0])),
    Case("planner", "PathTracker.project((nan, 0))", lambda: PathTracker([[0, 0], [1, 0]]).project((NAN, 0)),
         ValueError, "position must be two finite numbers (x, y), got [nan, 0.0]"),
    Case("planner", "PathTracker.point_at(nan)", lambda: PathTracker([[0, 0], [1, 0]]).point_at(NAN),
         ValueError, "arc length s must be finite, got nan"),
    Case("planner", "PathTracker.window(0, 0, 1)", lambda: PathTracker([[0, 0], [1, 0]]).window(0, 0, 1.0),
         ValueError, "n_points must be an integer >= 1, got 0"),
    Case("planner", "PathTracker.window(0, 3, nan)", lambda: PathTracker([[0, 0], [1, 0]]).window(0, 3, NAN),
         ValueError, "spacing must be a finite number >= 0, got nan"),
    # --- the parameter layout and the formulation -----------------------------------------------
    Case("ocp", "Sizes(horizon=0)", lambda: Sizes(horizon=0), ValueError,
         "Sizes.horizon must be a positive integer, got 0"),
    Case("ocp", "Sizes(horizon=True)", lambda: Sizes(horizon=True), ValueError,
         "Sizes.horizon must be a positive integer, got True"),
    Case("ocp", "Sizes(dt='0.25')", lambda: Sizes(dt="0.25"), ValueError,
         "Sizes.dt must be a positive number of seconds, got '0.25'"),
    Case("ocp", "Sizes(dt=nan)", lambda: Sizes(dt=NAN), ValueError,
         "Sizes.dt must be a positive number of seconds, got nan"),
    Case("ocp", "Sizes(n_path=1)", lambda: Sizes(n_path=1), ValueError,
         "Sizes.n_path must be at least 2, got 1"),
    Case("ocp", "ParamLayout(None)", lambda: ParamLayout(None), TypeError,
         "ParamLayout needs an autoberth.ocp.Sizes, got NoneType"),
    Case("ocp", "Formulation(3)", lambda: Formulation(3), TypeError,
         "Formulation needs an autoberth.ocp.Sizes, got int"),
    Case("ocp", "pack: eta0 = [nan, 0, 0]", lambda: params(eta0=[NAN, 0, 0]), ValueError,
         "parameter block 'eta0' is not finite: entry 0 is nan"),
    Case("ocp", "pack: eta0 of 2 numbers", lambda: params(eta0=[0, 0]), ValueError,
         "parameter block 'eta0' needs 3 numbers, got 2"),
    Case("ocp", "pack: boundary transposed (6, 8)", lambda: params(boundary=np.zeros((6, 8))), ValueError,
         "parameter block 'boundary' needs shape (8, 6) (or 48 numbers, flat), got shape (6, 8)"),
    Case("ocp", "pack: eta0 = ['a', 0, 0]", lambda: params(eta0=["a", 0, 0]), ValueError,
         "parameter block 'eta0' must be numbers, got ['a', 0, 0]"),
    Case("ocp", "pack: ref_offset = inf", lambda: params(ref_offset=INF), ValueError,
         "parameter block 'ref_offset' is not finite: entry 0 is inf"),
    Case("ocp", "weights_vector with obstacle = nan",
         lambda: ocp.weights_vector(**{**dict.fromkeys(ocp.WEIGHT_NAMES, 1.0), "obstacle": NAN}),
         ValueError, "weight 'obstacle' must be a finite number >= 0, got nan"),
    Case("ocp", "Formulation.scale with nu_min == nu_max",
         lambda: Formulation(SIZES).scale(WARM, params(nu_max=[-1.0, -0.5, -0.25])), ValueError,
         "scale: nu_max must exceed nu_min in every component, got nu_min [-1.0, -0.5, -0.25], "
         "nu_max [-1.0, -0.5, -0.25]"),
    Case("ocp", "Formulation.rollout of a (39, 3) plan",
         lambda: Formulation(SIZES).rollout(WARM[:-1], P0), ValueError,
         "rollout: the plan needs shape (40, 3) or (120,), got (39, 3)"),
    # --- solvers -------------------------------------------------------------------------------
    Case("solver", "PanocSolver.solve: p one entry short", lambda: panoc().solve(P0[:-1], WARM), ValueError,
         "panoc: parameter vector needs shape (760,), got (759,)"),
    Case("solver", "PanocSolver.solve: NaN in eta_f", lambda: panoc().solve(p_with(6, NAN), WARM), ValueError,
         "panoc: parameter vector is not finite in block(s) eta_f (p[6] = nan)"),
    Case("solver", "PanocSolver.solve: inf in the path", lambda: panoc().solve(p_with(LAY.size - 1, INF), WARM),
         ValueError, "panoc: parameter vector is not finite in block(s) path (p[759] = inf)"),
    Case("solver", "PanocSolver.solve: all-zero p (nu_min == nu_max)",
         lambda: panoc().solve(np.zeros(LAY.size), WARM), ValueError,
         "panoc: nu_max must exceed nu_min in every component (PANOC works on z = (nu - nu_min) / "
         "(nu_max - nu_min)), got nu_min [0.0, 0.0, 0.0], nu_max [0.0, 0.0, 0.0]"),
    Case("solver", "PanocSolver.solve: warm start with NaN",
         lambda: panoc().solve(P0, np.full_like(WARM, NAN)), ValueError,
         "panoc: warm start is not finite: step 0 is [nan, nan, nan]"),
    Case("solver", "PanocSolver.solve: warm start (3, 40) (transposed)",
         lambda: panoc().solve(P0, WARM.T), ValueError,
         "panoc: warm start needs shape (40, 3) or (120,), got (3, 40)"),
    Case("solver", "PanocSolver.solve: warm start far outside the bounds",
         lambda: panoc().solve(P0, WARM * 1e6), None,
         "accepted: clipped into the box, a plan within the bounds",
         check=lambda out: np.all(out.nu <= [2.5, 0.5, 0.25]) and np.all(out.nu >= [-1, -0.5, -0.25])),
    Case("solver", "PanocSolver(tolerance=nan)",
         lambda: __import__("autoberth.solvers.panoc", fromlist=["x"]).PanocSolver(tolerance=NAN),
         ValueError, "tolerance must be a positive number, got NaN"),
    Case("solver", "PanocSolver(gradient_tolerance=0)",
         lambda: __import__("autoberth.solvers.panoc", fromlist=["x"]).PanocSolver(gradient_tolerance=0.0),
         ValueError, "gradient_tolerance must be a positive number or None, got 0"),
    Case("solver", "PanocSolver(backend='x')",
         lambda: __import__("autoberth.solvers.panoc", fromlist=["x"]).PanocSolver(backend="x"),
         ValueError, 'backend must be \'native\' or \'casadi\', got "x"'),
    Case("solver", "PanocSolver(3) (sizes not a Sizes)",
         lambda: __import__("autoberth.solvers.panoc", fromlist=["x"]).PanocSolver(3), TypeError,
         "Formulation needs an autoberth.ocp.Sizes, got int"),
    Case("solver", "PanocSolver(Sizes(horizon=20)) (not the compiled sizes)",
         lambda: __import__("autoberth.solvers.panoc", fromlist=["x"]).PanocSolver(Sizes(horizon=20)),
         RuntimeError, "the compiled solver has 760 parameters and 120 decision variables, but sizes "
                       "N20_dt250ms_O16_D4_P10_B8 need 760 and 60: run ./build.sh to regenerate it"),
    Case("solver", "_solver.Solver.solve: params one short", lambda: ext_solver().solve(P0[:-1], Z0),
         ValueError, "params must have length 760, got 759"),
    Case("solver", "_solver.Solver.solve: params[5] = nan", lambda: ext_solver().solve(p_with(5, NAN), Z0),
         ValueError, "params[5] is NaN, not a finite number"),
    Case("solver", "_solver.Solver.solve: params strided (not contiguous)",
         lambda: ext_solver().solve(np.repeat(P0, 2)[::2], Z0), ValueError,
         "params must be a contiguous 1-D float64 array"),
    Case("solver", "_solver.Solver.solve: all-zero params", lambda: ext_solver().solve(np.zeros(LAY.size), Z0),
         None, "accepted: status 'converged' (every term off)", check=lambda r: r.status == "converged"),
    Case("solver", "_solver.Solver.solve: params of 1e300", lambda: ext_solver().solve(np.full(LAY.size, 1e300), Z0),
         None, "accepted: status 'not_finite', cost NaN, z the clipped warm start",
         check=lambda r: r.status == "not_finite" and math.isnan(r.cost) and np.array_equal(r.z, Z0)),
    Case("solver", "_solver.Solver(max_iterations=0)", lambda: compiled_solver(max_iterations=0), ValueError,
         "max_iterations must be at least 1, got 0"),
    Case("solver", "make_solver('nope')",
         lambda: __import__("autoberth.solvers", fromlist=["x"]).make_solver("nope"), ValueError,
         "unknown solver 'nope'; choose one of panoc, panoc-casadi, ipopt-ss, ipopt-ms, fatrop, "
         "ipopt-ss-full, ipopt-ms-full, fatrop-full, ipopt-ms-jit, fatrop-jit, acados-sqp, acados-rti"),
    Case("solver", "ipopt-ms solve: NaN in eta_f", lambda: ipopt().solve(p_with(6, NAN), WARM), ValueError,
         "ipopt-ms: parameter vector is not finite in block(s) eta_f (p[6] = nan)"),
    Case("solver", "ipopt-ms solve: warm start (3, 40)", lambda: ipopt().solve(P0, WARM.T), ValueError,
         "ipopt-ms: warm start needs 40 x 3 numbers, got shape (3, 40)"),
    Case("solver", "IpoptMultipleShooting(tol=-1)",
         lambda: __import__("autoberth.solvers.casadi_nlp", fromlist=["x"]).IpoptMultipleShooting(tol=-1.0),
         ValueError, "ipopt-ms: tol must be a positive finite number, got -1.0"),
    Case("solver", "FatropMultipleShooting(max_iter=0)",
         lambda: __import__("autoberth.solvers.casadi_nlp", fromlist=["x"]).FatropMultipleShooting(max_iter=0),
         ValueError, "fatrop: max_iter must be a positive integer, got 0"),
    # --- the controller ------------------------------------------------------------------------
    Case("mpc", "Snapshot: eta = (nan, 15, 0)", lambda: Snapshot(t=0.0, eta=(NAN, 15, 0), nu=(0, 0, 0)),
         ValueError, "eta must be 3 finite numbers (x, y, psi), got [nan, 15.0, 0.0]"),
    Case("mpc", "Snapshot: nu_prev = (nan, 0, 0)", lambda: Snapshot(t=0.0, eta=(12, 15, 0), nu=(NAN, 0, 0)),
         ValueError, "nu_prev must be 3 finite numbers (u, v, r), got [nan, 0.0, 0.0]"),
    Case("mpc", "Snapshot: eta of 2 numbers", lambda: Snapshot(t=0.0, eta=(12, 15), nu=(0, 0, 0)),
         ValueError, "eta must be 3 finite numbers (x, y, psi), got [12.0, 15.0]"),
    Case("mpc", "Snapshot: t = nan", lambda: Snapshot(t=NAN, eta=(12, 15, 0), nu=(0, 0, 0)),
         ValueError, "t must be a finite time >= 0 s, got nan"),
    Case("mpc", "MpcConfig(stop_decel=(nan, 0.25, 0.15))",
         lambda: __import__("autoberth.control.mpc", fromlist=["x"]).MpcConfig(stop_decel=(NAN, 0.25, 0.15)),
         ValueError, "MpcConfig.stop_decel must be 3 finite numbers > 0, got (nan, 0.25, 0.15)"),
    # --- the command line ----------------------------------------------------------------------
    Case("cli", "dock bad.toml with start.pose = [nan, 15, 0]",
         cli("dock", "bad.toml", "--out", "o", toml=TOML_GOOD.replace("[12.0, 15.0, 0.0]", "[nan, 15.0, 0.0]")),
         None, "exit 2, one line: autoberth: bad.toml: start.pose[0]: must be a finite number, got nan",
         check=one_line_exit_2("autoberth: bad.toml: start.pose[0]: must be a finite number, got nan")),
    Case("cli", "plan bad.toml with an empty boundary",
         cli("plan", "bad.toml", toml=TOML_GOOD.replace("[[0, 0], [90, 0], [90, 60], [0, 60]]", "[]")),
         None, "exit 2, one line: autoberth: bad.toml: harbor.boundary: needs at least 3 distinct "
               "vertices, got 0",
         check=one_line_exit_2("autoberth: bad.toml: harbor.boundary: needs at least 3 distinct "
                               "vertices, got 0")),
    Case("cli", "plan a 20 x 6 m harbor (too small for the padding)",
         cli("plan", "bad.toml", toml="name = 't'\n[harbor]\nboundary = [[0, 0], [20, 0], [20, 6], [0, 6]]\n"
                                      "[start]\npose = [10.0, 3.0, 0.0]\n[goal]\npose = [10.5, 3.0, 0.0]\n"),
         None, "exit 2, one line: autoberth: bad.toml: the harbor boundary is too small for the "
               "padding: shrinking by 3.35356 m collapses the polygon (edge 1 flips over)",
         check=one_line_exit_2("autoberth: bad.toml: the harbor boundary is too small for the padding: "
                               "shrinking by 3.35356 m collapses the polygon (edge 1 flips over)")),
    Case("cli", "dock --out pointing at a file", cli("dock", "good.toml", "--out", "good.toml", toml=TOML_GOOD,
                                                     file="good.toml"),
         None, "exit 2, one line: autoberth: --out: good.toml is a file, not a folder",
         check=one_line_exit_2("autoberth: --out: good.toml is a file, not a folder")),
    Case("cli", "bench --solvers nope", cli("bench", "good.toml", "--solvers", "nope", "--out", "b",
                                            toml=TOML_GOOD, file="good.toml"),
         None, "exit 2, one line: autoberth: --solvers: unknown solver 'nope'; choose one of panoc, "
               "panoc-casadi, ipopt-ss, ipopt-ms, fatrop, ipopt-ss-full, ipopt-ms-full, fatrop-full, "
               "ipopt-ms-jit, fatrop-jit, acados-sqp, acados-rti",
         check=one_line_exit_2("autoberth: --solvers: unknown solver 'nope'; choose one of panoc, "
                               "panoc-casadi, ipopt-ss, ipopt-ms, fatrop, ipopt-ss-full, ipopt-ms-full, "
                               "fatrop-full, ipopt-ms-jit, fatrop-jit, acados-sqp, acados-rti")),
    Case("cli", "dock bad.toml with traffic semi_axes = [1e300, 1e300]",
         cli("dock", "bad.toml", "--out", "o",
             toml=TOML_GOOD + "[[traffic]]\ncenter = [70.0, 50.0]\nsemi_axes = [1e300, 1e300]\n"),
         None, "exit 2, one line: autoberth: bad.toml: traffic[0].semi_axes: must be at most 1e+09 m, "
               "got [1e+300, 1e+300]",
         check=one_line_exit_2("autoberth: bad.toml: traffic[0].semi_axes: must be at most 1e+09 m, "
                               "got [1e+300, 1e+300]")),
    Case("cli", "plan a start deep in a 1.0 m slip", cli("plan", "bad.toml", toml=TOML_SLIP_START),
         None, f"exit 2, one line: autoberth: bad.toml: {SLIP_START_MESSAGE}",
         check=one_line_exit_2(f"autoberth: bad.toml: {SLIP_START_MESSAGE}")),
    Case("cli", "dock a start deep in a 1.0 m slip (as plan)",
         cli("dock", "bad.toml", "--out", "o", toml=TOML_SLIP_START),
         None, f"exit 2, one line: autoberth: bad.toml: {SLIP_START_MESSAGE}",
         check=one_line_exit_2(f"autoberth: bad.toml: {SLIP_START_MESSAGE}")),
    Case("cli", "plan a berth closed off from the start", cli("plan", "bad.toml", toml=TOML_ENCLOSED),
         None, f"exit 2, one line: autoberth: bad.toml: {ENCLOSED_MESSAGE}",
         check=one_line_exit_2(f"autoberth: bad.toml: {ENCLOSED_MESSAGE}")),
    Case("cli", "dock a berth closed off from the start (as plan)",
         cli("dock", "bad.toml", "--out", "o", toml=TOML_ENCLOSED),
         None, f"exit 2, one line: autoberth: bad.toml: {ENCLOSED_MESSAGE}",
         check=one_line_exit_2(f"autoberth: bad.toml: {ENCLOSED_MESSAGE}")),
    Case("cli", "plan with wind on the kinematic plant (as dock)",
         cli("plan", "bad.toml", toml=TOML_GOOD + "[environment]\nwind = [6.0, 225.0]\n"),
         None, "exit 2, one line: autoberth: bad.toml: environment: wind 6 m/s from 225 deg and current "
               "(0, 0) m/s would be ignored: the kinematic plant has no wind or current (remove "
               "[environment], or choose a plant that models them)",
         check=one_line_exit_2("autoberth: bad.toml: environment: wind 6 m/s from 225 deg and current "
                               "(0, 0) m/s would be ignored: the kinematic plant has no wind or current "
                               "(remove [environment], or choose a plant that models them)")),
    Case("cli", "plan --plant nope", cli("plan", "good.toml", "--plant", "nope", toml=TOML_GOOD, file="good.toml"),
         None, "exit 2, one line: autoberth: --plant: unknown plant 'nope'; choose one of kinematic, dynamic, can",
         check=one_line_exit_2("autoberth: --plant: unknown plant 'nope'; choose one of kinematic, dynamic, can")),
    Case("cli", "plan bad.toml with safety_margin = 1 followed by 400 zeros",
         cli("plan", "bad.toml", toml=TOML_GOOD.replace("[harbor]", "[harbor]\nsafety_margin = 1" + "0" * 400)),
         None, "exit 2, one line: autoberth: bad.toml: harbor.safety_margin: must be a finite number, "
               "got an integer of 401 digits",
         check=one_line_exit_2("autoberth: bad.toml: harbor.safety_margin: must be a finite number, "
                               "got an integer of 401 digits")),
]


# ---------------------------------------------------------------------------------------------
# Tests


def _marks(case: Case):
    if case.needs:
        return [pytest.mark.xfail(strict=True, reason=f"needs: {case.needs}")]
    return []


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=_marks(c)) for c in CASES])
def test_bad_input_gets_one_clear_error(case: Case):
    if case.exc is None:
        result = case.call()
        assert case.check(result), (case.message, result)
        return
    with pytest.raises(Exception) as info:
        case.call()
    assert type(info.value) is case.exc or isinstance(info.value, case.exc), info.value
    message = str(info.value)
    assert "\n" not in message and "Traceback" not in message
    assert message == case.message


def test_the_table_covers_every_kind_of_bad_input():
    text = " ".join(c.what.lower() for c in CASES)
    for kind in ("nan", "inf", "empty", "2 numbers", "(3, 40)", "collinear", "repeated",
                 "zero-length", "equal to the goal", "1e300", "transposed", "strided"):
        assert kind in text, kind
    areas = {c.area for c in CASES}
    assert areas >= {"scenario", "geometry", "planner", "ocp", "solver", "mpc", "cli"}


def outcome(case: Case) -> str:
    """What the input gets today (run it)."""
    try:
        result = case.call()
    except Exception as exc:  # noqa: BLE001 - describing it is the point
        return f"{type(exc).__name__}: {exc}"
    if case.area == "cli":
        code, lines, traceback = result
        if traceback:
            last = next((ln for ln in reversed(lines) if "Error" in ln), lines[-1] if lines else "")
            return f"exit {code}, traceback ({last.strip()})"
        return f"exit {code}, " + (f"one line: {lines[0]}" if len(lines) == 1 else f"{len(lines)} lines")
    if case.exc is not None:
        return f"accepted ({type(result).__name__})"
    return case.message


def markdown() -> str:
    rows = []
    for c in CASES:
        got = outcome(c)
        want = c.message if c.exc is None else f"{c.exc.__name__}: {c.message}"
        status = "ok" if not c.needs else f"**needs**: {c.needs}"
        if c.needs:
            got = f"today: {got}<br>wanted: {want}"
        rows.append(f"| {c.area} | {c.what} | {_cell(got)} | {_cell(status)} |")
    return "\n".join([
        "# Bad inputs and the message each gets",
        "",
        "Generated from `CASES` in `tests/test_validation.py` (one row per input tried), with",
        "",
        "    OPENBLAS_NUM_THREADS=1 .venv/bin/python tests/test_validation.py > docs/bad-inputs.md",
        "",
        "`test_bad_inputs_doc_is_current` fails when this file and the table disagree. Scenario",
        "messages are `<file>: <key>: <problem>` (here the file is `bad.toml`); the command line",
        "prints them after `autoberth: ` on one stderr line and exits with status 2. Rows marked",
        "**needs** are inputs that still get a traceback or no error: the change they need is in a",
        "module owned elsewhere, and their tests are strict xfails until it lands.",
        "",
        "| area | input | exact outcome | status |",
        "|---|---|---|---|",
        *rows,
        "",
    ])


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def test_bad_inputs_doc_is_current():
    text = DOC.read_text(encoding="utf-8")
    for c in CASES:
        want = c.message if c.exc is None else f"{c.exc.__name__}: {c.message}"
        assert _cell(want) in text, f"docs/bad-inputs.md lacks the row {c.id!r}: {want}"
        assert f"| {c.area} | {c.what} |" in text, c.id


if __name__ == "__main__":
    sys.stdout.write(markdown())
