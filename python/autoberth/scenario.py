"""Load and validate scenario files (see docs/scenario-format.md) into frozen dataclasses.

All angles are stored in radians; files give degrees. Polygons are stored counter-clockwise
without a closing vertex. One extension to the format: an entry of ``harbor.obstacles`` may be a
table ``{ name = "east-pier", vertices = [[x, y], ...] }`` instead of a plain vertex list; the
name goes to ``Harbor.obstacle_names`` (None for plain entries) and into messages.
"""
from __future__ import annotations

import difflib
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import geometry

Polygon = tuple[tuple[float, float], ...]


MAX_MAGNITUDE = 1e9  # any number in a scenario file: m, m/s, s or degrees
MAX_TIME_LIMIT = 86400.0  # s: a day of simulated time
MAX_SPEED = 100.0  # m/s, for vessel bounds and traffic
DEFAULT_TRAFFIC_MARGIN = 3.0  # m hull to hull to every moving vessel (harbor.traffic_margin)
MAX_TRAFFIC_MARGIN = 100.0  # m: a larger margin leaves no harbor navigable
TRAFFIC_BEHAVIOURS = ("script", "colreg")  # traffic.behaviour
MAX_FILE_BYTES = 16 * 2**20  # a scenario file larger than this is not a scenario
DEFAULT_SPEED_LIMIT = 1.54  # m/s: 3 knots, a common marina limit
APPROACHES = ("auto", "bow", "stern")


class ScenarioError(ValueError):
    """A scenario file is unusable. The message names the file, the key and the problem."""


class FieldError(ValueError):
    """A scenario value that fails validation, with the file key it belongs to.

    Raised by the dataclasses' own validation (so ``dataclasses.replace`` is checked too); the
    loader turns it into one ``ScenarioError`` line ``"<file>: <key>: <problem>"``.
    """

    def __init__(self, key: str, problem: str, text: str | None = None):
        super().__init__(text or f"{key}: {problem}")
        self.key, self.problem = key, problem


def _metres(x: float) -> str:
    """Two decimals for harbor-sized distances, three significant digits for absurd ones."""
    return f"{x:.2f}" if abs(x) < 1e6 else f"{x:.3g}"


def _require_finite(what: str, values) -> None:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be numbers, got {values!r}") from None
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite numbers, got {values!r}")


def _require_positive(what: str, value) -> None:
    try:
        ok = math.isfinite(float(value)) and float(value) > 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"{what} must be a finite number > 0, got {value!r}")


@dataclass(frozen=True)
class Vessel:
    length: float = 12.5  # m, Cranchi Endurance 41 class
    beam: float = 3.9  # m
    surge: tuple[float, float] = (-1.0, 2.5)  # m/s, min/max u
    sway: tuple[float, float] = (-0.5, 0.5)  # m/s, min/max v
    yaw_rate: float = 0.25  # rad/s, symmetric bound on r
    cruise_speed: float = 1.5  # m/s, reference surge while transiting

    def __post_init__(self) -> None:
        for name in ("length", "beam", "yaw_rate", "cruise_speed"):
            _require_positive(f"Vessel.{name}", getattr(self, name))
        for name in ("surge", "sway"):
            lo, hi = getattr(self, name)
            _require_finite(f"Vessel.{name}", (lo, hi))
            if not lo < hi:
                raise ValueError(f"Vessel.{name}: min {lo:g} must be below max {hi:g}")
        if max(abs(self.surge[0]), abs(self.surge[1]), abs(self.sway[0]), abs(self.sway[1])) > MAX_SPEED:
            raise ValueError(f"Vessel: speed bounds beyond {MAX_SPEED:g} m/s")

    @property
    def nu_min(self) -> np.ndarray:
        return np.array([self.surge[0], self.sway[0], -self.yaw_rate])

    @property
    def nu_max(self) -> np.ndarray:
        return np.array([self.surge[1], self.sway[1], self.yaw_rate])


@dataclass(frozen=True)
class Harbor:
    """Navigable water and what is in it; validates itself (simple polygons, finite numbers,
    a margin >= 0). Boundary and obstacles may be any simple polygons: ``obstacles`` keep the
    original shapes (clearance is measured on them), ``pieces`` gives them as the MPC's convex
    slots."""

    boundary: Polygon  # counter-clockwise, navigable water
    obstacles: tuple[Polygon, ...]  # each counter-clockwise
    safety_margin: float = 0.5  # m beyond the hull
    obstacle_names: tuple[str | None, ...] = ()  # optional names, same length as obstacles
    speed_limit: float = DEFAULT_SPEED_LIMIT  # m/s over ground, never exceeded (3 knots)
    origin: tuple[float, float] | None = None  # lat, lon (deg) of the local frame's origin
    traffic_margin: float = DEFAULT_TRAFFIC_MARGIN  # m hull to hull, kept to every moving vessel

    def __post_init__(self) -> None:
        _require_positive("harbor.speed_limit", self.speed_limit)
        tm = self.traffic_margin
        if isinstance(tm, bool) or not isinstance(tm, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(tm) and 0 <= tm <= MAX_TRAFFIC_MARGIN):
            raise FieldError("harbor.traffic_margin",
                             f"must be a number from 0 to {MAX_TRAFFIC_MARGIN:g} m, got {tm!r}")
        object.__setattr__(self, "traffic_margin", float(tm))
        if self.origin is not None:
            _require_finite("harbor.origin", self.origin)
            if len(self.origin) != 2:
                raise FieldError("harbor.origin", f"must be [lat, lon], got {self.origin!r}")
            lat, lon = self.origin
            if not (-90 < lat < 90 and -180 <= lon <= 180):
                raise FieldError("harbor.origin", f"latitude must be in (-90, 90) and longitude in "
                                                  f"[-180, 180] degrees, got [{lat:g}, {lon:g}]")
            object.__setattr__(self, "origin", (float(lat), float(lon)))
        problem = geometry.check_simple_polygon(self.boundary)
        if problem is not None:
            raise FieldError("harbor.boundary", problem)
        try:
            obstacles = tuple(self.obstacles)
        except TypeError:
            raise FieldError("harbor.obstacles", f"must be a list of polygons, got "
                                                 f"{type(self.obstacles).__name__}") from None
        for i, obstacle in enumerate(obstacles):
            problem = geometry.check_simple_polygon(obstacle)
            if problem is not None:
                raise FieldError(f"harbor.obstacles[{i}]", problem)
        m = self.safety_margin
        if isinstance(m, bool) or not isinstance(m, (int, float, np.integer, np.floating)) \
                or not (math.isfinite(m) and 0 <= m <= MAX_MAGNITUDE):
            raise FieldError("harbor.safety_margin", f"must be a finite number >= 0, got {m!r}",
                             f"harbor.safety_margin must be a finite number >= 0, got {m!r}")
        if self.obstacle_names and len(self.obstacle_names) != len(obstacles):
            raise FieldError("harbor.obstacles", f"{len(self.obstacle_names)} names for "
                                                 f"{len(obstacles)} obstacles")
        object.__setattr__(self, "obstacles", obstacles)

    @property
    def pieces(self) -> geometry.HarborPieces:
        """The obstacles and the boundary's notches as convex pieces of 3 or 4 vertices, and
        the boundary's convex hull (``geometry.convex_pieces``, cached per shape)."""
        return geometry.convex_pieces(self)

    def obstacle_label(self, i: int) -> str:
        """"obstacle 3" or "obstacle 3 ('fuel-dock')"."""
        what = f"obstacle {i}"
        if self.obstacle_names and self.obstacle_names[i] is not None:
            what += f" ({self.obstacle_names[i]!r})"
        return what


@dataclass(frozen=True)
class Goal:
    pose: tuple[float, float, float]  # x, y (m), psi (rad)
    position_tolerance: float = 0.25  # m
    heading_tolerance: float = float(np.deg2rad(3.0))  # rad
    time_limit: float = 600.0  # s of simulated time
    approach: str = "auto"  # "auto" | "bow" | "stern": which end enters the berth first
    settle_time: float = 5.0  # s at rest inside the tolerances before the run counts as docked

    def __post_init__(self) -> None:
        if self.approach not in APPROACHES:
            raise FieldError("goal.approach", f"must be one of {', '.join(map(repr, APPROACHES))}, "
                                              f"got {self.approach!r}")
        _require_finite("Goal.settle_time", (self.settle_time,))
        if not 0 <= self.settle_time <= 600:
            raise FieldError("goal.settle_time", f"must be between 0 and 600 s, got {self.settle_time:g}")
        _require_finite("Goal.pose", self.pose)
        if len(self.pose) != 3:
            raise ValueError(f"Goal.pose must be 3 numbers, got {len(self.pose)}")
        _require_positive("Goal.position_tolerance", self.position_tolerance)
        _require_positive("Goal.heading_tolerance", self.heading_tolerance)
        _require_positive("Goal.time_limit", self.time_limit)
        if self.time_limit > MAX_TIME_LIMIT:
            raise ValueError(f"Goal.time_limit must be at most {MAX_TIME_LIMIT:g} s, got {self.time_limit:g}")


@dataclass(frozen=True)
class Traffic:
    center: tuple[float, float]  # m at t = 0
    velocity: tuple[float, float]  # m/s, world frame
    semi_axes: tuple[float, float]  # m, (along, across) its heading, a >= b not required
    heading: float  # rad, major-axis direction
    name: str | None = None
    # "script": moves as written (velocity and events); "colreg": also gives way to our boat
    # when it is the give-way vessel (sim.world), and stands on otherwise
    behaviour: str = "script"

    def __post_init__(self) -> None:
        if self.behaviour not in TRAFFIC_BEHAVIOURS:
            raise FieldError("traffic.behaviour", f"must be one of "
                                                  f"{', '.join(map(repr, TRAFFIC_BEHAVIOURS))}, "
                                                  f"got {self.behaviour!r}")
        _require_finite("Traffic.center", self.center)
        _require_finite("Traffic.velocity", self.velocity)
        _require_finite("Traffic.heading", self.heading)
        if min(self.semi_axes) <= 0 or not np.all(np.isfinite(self.semi_axes)):
            raise ValueError(f"Traffic.semi_axes must be positive, got {self.semi_axes!r}")
        if float(np.hypot(*self.velocity)) > MAX_SPEED:
            raise ValueError(f"Traffic.velocity: speed {float(np.hypot(*self.velocity)):.3g} m/s "
                             f"is beyond {MAX_SPEED:g} m/s")

    def center_at(self, t: float) -> np.ndarray:
        return np.asarray(self.center) + t * np.asarray(self.velocity)


@dataclass(frozen=True)
class Event:
    """A timed change of the true world (scenario extension ``[[events]]``).

    kind "add_obstacle" (polygon, optional name), "remove_obstacle" (name), or "traffic"
    (vessel index; new velocity and/or heading: a vessel stops, starts or turns).
    """

    at: float  # s
    kind: str
    polygon: Polygon | None = None
    name: str | None = None
    vessel: int | None = None
    velocity: tuple[float, float] | None = None
    heading: float | None = None  # rad

    KINDS = ("add_obstacle", "remove_obstacle", "traffic")

    def __post_init__(self) -> None:
        if self.kind not in self.KINDS:
            raise ValueError(f"Event.kind must be one of {', '.join(self.KINDS)}, got {self.kind!r}")
        _require_finite("Event.at", self.at)
        if self.at < 0:
            raise ValueError(f"Event.at must be >= 0 s, got {self.at:g}")
        if self.kind == "add_obstacle":
            problem = geometry.check_simple_polygon(self.polygon) if self.polygon is not None else "missing"
            if problem is not None:
                raise ValueError(f"Event.polygon: {problem}")
        if self.kind == "remove_obstacle" and not self.name:
            raise ValueError("Event.name: remove_obstacle needs the name of an obstacle")
        if self.kind == "traffic":
            if self.velocity is None and self.heading is None:
                raise ValueError("a vessel event needs velocity and/or heading")
            if self.velocity is not None:
                _require_finite("Event.velocity", self.velocity)
                speed = float(np.hypot(*self.velocity))
                if speed > MAX_SPEED:
                    raise ValueError(f"speed {speed:.3g} m/s is beyond {MAX_SPEED:g} m/s")
            if self.heading is not None:
                _require_finite("Event.heading", self.heading)


@dataclass(frozen=True)
class Environment:
    current: tuple[float, float] = (0.0, 0.0)  # m/s, world frame
    wind: tuple[float, float] = (0.0, 0.0)  # speed m/s, direction FROM in rad (compass)
    gusts: bool = False  # NORSOK gust spectrum on top of the mean wind
    seed: int = 0  # seeds the gusts (and sensor noise)

    def __post_init__(self) -> None:
        if not isinstance(self.gusts, bool):
            raise FieldError("environment.gusts", f"must be true or false, got {self.gusts!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or not 0 <= self.seed < 2**63:
            raise FieldError("environment.seed", f"must be an integer >= 0, got {self.seed!r}")
        _require_finite("Environment.current", self.current)
        _require_finite("Environment.wind", self.wind)
        if self.wind[0] < 0:
            raise FieldError("environment.wind", f"speed must be >= 0, got {self.wind[0]:g}")

    @property
    def calm(self) -> bool:
        """No wind and no current."""
        return self.wind[0] == 0 and not any(self.current)


@dataclass(frozen=True)
class Sensors:
    """What the boat's sensors add to the true state (used by the dynamic and CAN plants)."""

    position_noise: float = 0.0  # m, standard deviation of each GNSS position coordinate
    heading_noise: float = 0.0  # rad, standard deviation of the heading
    latency: float = 0.0  # s between a measurement and the controller seeing it
    seed: int = 0

    def __post_init__(self) -> None:
        for key in ("position_noise", "heading_noise", "latency"):
            x = getattr(self, key)
            _require_finite(f"sensors.{key}", (x,))
            if x < 0:
                raise FieldError(f"sensors.{key}", f"must be >= 0, got {x:g}")
        if self.latency > 2.0:
            raise FieldError("sensors.latency", f"must be at most 2 s, got {self.latency:g}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) \
                or not 0 <= self.seed < 2**63:
            raise FieldError("sensors.seed", f"must be an integer >= 0, got {self.seed!r}")

    @property
    def ideal(self) -> bool:
        return self.position_noise == 0 and self.heading_noise == 0 and self.latency == 0


AIS_CLASSES = ("A", "B", "none")


@dataclass(frozen=True)
class AisSettings:
    """``[perception.ais]``: which vessels carry a transponder and what its reports carry."""

    default_class: str = "A"  # every vessel's: "A" (messages 1/3), "B" (message 18) or "none"
    classes: tuple[tuple[str, str], ...] = ()  # (vessel name, class) overrides
    position_noise: float = 3.0  # m, GNSS standard deviation of each position coordinate
    speed_noise: float = 0.1  # m/s, standard deviation of SOG and of the velocity across it
    heading_noise: float = 1.0  # deg, standard deviation of the reported true heading
    loss: float = 0.1  # probability that a report is not received

    def class_of(self, name: str | None) -> str:
        return dict(self.classes).get(name or "", self.default_class)


@dataclass(frozen=True)
class RadarSettings:
    """``[perception.radar]``: a scanning radar on the boat (range and bearing in the world frame)."""

    period: float = 2.5  # s per antenna turn (24 rpm)
    range: float = 750.0  # m
    range_noise: float = 2.0  # m, standard deviation
    bearing_noise: float = 1.0  # deg, standard deviation
    detection_probability: float = 0.9  # per target and scan
    clutter: float = 2.0  # mean false returns per scan, uniform over the covered area
    blind_zone: float = 15.0  # m: nothing closer is seen


@dataclass(frozen=True)
class LidarSettings:
    """``[perception.lidar]``: a 2D 360-degree scanner at the boat's reference point."""

    period: float = 1.0  # s between scans
    range: float = 100.0  # m
    angle_resolution: float = 0.5  # deg between beams
    range_noise: float = 0.05  # m, standard deviation


@dataclass(frozen=True)
class TrackerSettings:
    """``[perception.tracker]``: the Stone Soup tracker and how its tracks reach the MPC."""

    process_noise: float = 0.005  # m^2/s^3, the constant-velocity model's acceleration density
    confirm: int = 3  # radar and lidar detections before a track is confirmed (AIS: at once)
    delete_after: float = 200.0  # s without an update before a track with AIS reports is dropped
    coast: float = 10.0  # s without an update before a track with none (radar, lidar) is dropped
    max_sigma: float = 30.0  # m: a track whose position standard deviation grows past this is dropped
    n_sigma: float = 2.0  # the ellipse grows by this many position standard deviations
    semi_axes: tuple[float, float] = (6.0, 2.5)  # m, the size of a vessel no AIS report describes
    gate: float = 4.0  # Mahalanobis distance beyond which a detection is not a track's


PERCEPTION_MODES = ("truth", "ais", "radar", "fused")


@dataclass(frozen=True)
class Perception:
    """``[perception]``: the sensors and the tracker of ``--perception ais|radar|fused``."""

    seed: int = 0
    traffic: str = "truth"  # the mode a run takes when none is given: one of PERCEPTION_MODES
    # names of harbor obstacles that are in the water but not on the chart: the sensors must
    # find them (with perception; truth knows them)
    uncharted: tuple[str, ...] = ()
    ais: AisSettings = field(default_factory=AisSettings)
    radar: RadarSettings = field(default_factory=RadarSettings)
    lidar: LidarSettings = field(default_factory=LidarSettings)
    tracker: TrackerSettings = field(default_factory=TrackerSettings)


@dataclass(frozen=True)
class Scenario:
    name: str
    harbor: Harbor
    start: tuple[float, float, float]  # x, y (m), psi (rad)
    goal: Goal
    vessel: Vessel = field(default_factory=Vessel)
    traffic: tuple[Traffic, ...] = ()
    environment: Environment | None = None
    sensors: Sensors = field(default_factory=Sensors)
    description: str = ""
    source: str = "<memory>"
    events: tuple[Event, ...] = ()
    perception: Perception = field(default_factory=Perception)

    def __post_init__(self) -> None:
        """Everything a scenario must satisfy, however it was built (``replace`` included)."""
        for key, value, cls in (("harbor", self.harbor, Harbor), ("goal", self.goal, Goal),
                                ("vessel", self.vessel, Vessel)):
            if not isinstance(value, cls):
                raise FieldError(key, f"expected a {cls.__name__}, got {type(value).__name__}")
        if not isinstance(self.name, str) or not self.name.strip():
            raise FieldError("name", "must not be empty")
        try:
            start = tuple(float(x) for x in self.start)
        except (TypeError, ValueError):
            raise FieldError("start.pose", f"must be 3 numbers, got {self.start!r}") from None
        if len(start) != 3 or not all(math.isfinite(x) for x in start):
            raise FieldError("start.pose", f"must be 3 finite numbers, got {self.start!r}")
        object.__setattr__(self, "traffic", tuple(self.traffic))
        object.__setattr__(self, "events", tuple(self.events))
        for i, tr in enumerate(self.traffic):
            if not isinstance(tr, Traffic):
                raise FieldError(f"traffic[{i}]", f"expected a Traffic, got {type(tr).__name__}")
        goal = self.goal.pose
        if np.allclose(goal[:2], start[:2]) and abs(math.remainder(goal[2] - start[2], 2 * math.pi)) < 1e-9:
            raise FieldError("goal.pose", f"equals start.pose [{goal[0]:g}, {goal[1]:g}, "
                                          f"{math.degrees(goal[2]):g}]: nothing to dock")
        for key, pose in (("start.pose", start), ("goal.pose", goal)):
            _check_pose_clear(key, pose, self.vessel, self.harbor)
        _check_traffic_clear(start, self.vessel, self.harbor.safety_margin, self.traffic)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario TOML file.

    Raises
    ------
    ScenarioError
        One line ``"<path>: <key>: <problem>"``, e.g. ``"scenarios/nope.toml: file not found"``.
    """
    source = str(path)
    try:
        p = Path(path)
        if p.exists() and not p.is_dir() and not p.is_file():
            raise ScenarioError(f"{source}: not a regular file")
        if p.is_file() and p.stat().st_size > MAX_FILE_BYTES:
            raise ScenarioError(f"{source}: {p.stat().st_size} bytes; a scenario file is at most "
                                f"{MAX_FILE_BYTES // 2**20} MiB")
        raw = p.read_bytes()
    except FileNotFoundError:
        raise ScenarioError(f"{source}: file not found") from None
    except IsADirectoryError:
        raise ScenarioError(f"{source}: is a directory, not a scenario file") from None
    except OSError as e:
        raise ScenarioError(f"{source}: cannot read: {e.strerror or e}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as e:
        raise ScenarioError(f"{source}: not UTF-8 text (byte {e.start})") from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{source}: invalid TOML: {_one_line(str(e))}") from None
    return parse_scenario(doc, source)


def parse_scenario(doc: dict, source: str = "<memory>") -> Scenario:
    """Validate an already-parsed TOML document (see docs/scenario-format.md).

    Raises
    ------
    ScenarioError
        One line ``"<source>: <key>: <problem>"``.
    """
    c = _Checker(source)
    if not isinstance(doc, dict):
        raise ScenarioError(f"{source}: expected a TOML table at the top level")
    c.keys(doc, "", _TOP_KEYS)
    name = c.string(doc, "name", "name")
    if not name.strip():
        c.fail("name", "must not be empty")
    description = c.string(doc, "description", "description", default="")

    vessel = _parse_vessel(c, c.table(doc, "vessel", "vessel", default={}))
    harbor = _parse_harbor(c, c.table(doc, "harbor", "harbor"))

    start_doc = c.table(doc, "start", "start")
    c.keys(start_doc, "start", ("pose",))
    start = c.pose(start_doc, "pose", "start.pose")

    goal_doc = c.table(doc, "goal", "goal")
    c.keys(goal_doc, "goal", _GOAL_KEYS)
    goal_pose = c.pose(goal_doc, "pose", "goal.pose")
    heading_tol = c.number(goal_doc, "heading_tolerance", "goal.heading_tolerance", default=3.0,
                           positive=True)
    if heading_tol >= 180:
        c.fail("goal.heading_tolerance", "must be below 180 degrees")
    time_limit = c.number(goal_doc, "time_limit", "goal.time_limit", default=600.0, positive=True)
    if time_limit > MAX_TIME_LIMIT:
        c.fail("goal.time_limit", f"must be at most {MAX_TIME_LIMIT:g} s, got {time_limit:.3g}")
    goal = c.build("goal", Goal, pose=goal_pose, position_tolerance=c.number(
        goal_doc, "position_tolerance", "goal.position_tolerance", default=0.25, positive=True),
        heading_tolerance=float(np.deg2rad(heading_tol)), time_limit=time_limit,
        approach=c.string(goal_doc, "approach", "goal.approach", default="auto"),
        settle_time=c.number(goal_doc, "settle_time", "goal.settle_time", default=5.0))

    traffic = tuple(
        _parse_traffic(c, t, f"traffic[{i}]")
        for i, t in enumerate(c.array_of_tables(doc, "traffic", "traffic"))
    )
    events = _parse_events(c, c.array_of_tables(doc, "events", "events"), harbor, traffic)
    env_doc = c.table(doc, "environment", "environment", default=None)
    environment = None if env_doc is None else _parse_environment(c, env_doc)
    sensors = _parse_sensors(c, c.table(doc, "sensors", "sensors", default={}))
    perception = _parse_perception(c, c.table(doc, "perception", "perception", default={}), traffic, harbor)

    return c.build(
        "scenario", Scenario,
        name=name,
        harbor=harbor,
        start=start,
        goal=goal,
        vessel=vessel,
        traffic=traffic,
        environment=environment,
        sensors=sensors,
        description=description,
        source=source,
        events=events,
        perception=perception,
    )


# ---------------------------------------------------------------------------------------------
# Sections

_EVENT_KEYS = ("at", "add_obstacle", "name", "remove_obstacle", "vessel", "velocity", "heading")
_TOP_KEYS = ("name", "description", "vessel", "harbor", "start", "goal", "traffic", "events",
             "environment", "sensors", "perception")
_SENSOR_KEYS = ("position_noise", "heading_noise", "latency", "seed")
_VESSEL_KEYS = ("length", "beam", "surge", "sway", "yaw_rate", "cruise_speed")
_HARBOR_KEYS = ("boundary", "obstacles", "safety_margin", "speed_limit", "origin", "traffic_margin")
_GOAL_KEYS = ("pose", "position_tolerance", "heading_tolerance", "time_limit", "approach",
              "settle_time")
_TRAFFIC_KEYS = ("center", "velocity", "semi_axes", "heading", "name", "behaviour")
_ENVIRONMENT_KEYS = ("current", "wind", "gusts", "seed")
_OBSTACLE_KEYS = ("name", "vertices")
_OBSTACLE_SUPPORT = ("an obstacle added by an event must be convex with 3 or 4 vertices "
                     "(harbor.obstacles may be any simple polygon)")


def _parse_vessel(c: _Checker, d: dict) -> Vessel:
    c.keys(d, "vessel", _VESSEL_KEYS)
    dv = Vessel()
    surge = c.numbers(d, "surge", "vessel.surge", 2, default=dv.surge)
    sway = c.numbers(d, "sway", "vessel.sway", 2, default=dv.sway)
    for key, (lo, hi) in (("vessel.surge", surge), ("vessel.sway", sway)):
        if not lo < hi:
            c.fail(key, f"min {lo:g} must be below max {hi:g}")
    cruise = c.number(d, "cruise_speed", "vessel.cruise_speed", default=dv.cruise_speed,
                      positive=True)
    if cruise > surge[1]:
        c.fail("vessel.cruise_speed", f"{cruise:g} m/s exceeds the maximum surge {surge[1]:g} m/s")
    return c.build(
        "vessel", Vessel,
        length=c.number(d, "length", "vessel.length", default=dv.length, positive=True),
        beam=c.number(d, "beam", "vessel.beam", default=dv.beam, positive=True),
        surge=surge,
        sway=sway,
        yaw_rate=c.number(d, "yaw_rate", "vessel.yaw_rate", default=dv.yaw_rate, positive=True),
        cruise_speed=cruise,
    )


def _parse_harbor(c: _Checker, d: dict) -> Harbor:
    c.keys(d, "harbor", _HARBOR_KEYS)
    boundary = c.polygon(d, "boundary", "harbor.boundary")
    _check_decomposes(c, "harbor.boundary", boundary, notches=True)
    obstacles: list[Polygon] = []
    names: list[str | None] = []
    # Extension: an obstacle is either a plain vertex list [[x, y], ...] or a table
    # { name = "east-pier", vertices = [[x, y], ...] }; the name shows up in messages and plots.
    for i, item in enumerate(c.array(d, "obstacles", "harbor.obstacles", default=[])):
        key = f"harbor.obstacles[{i}]"
        if isinstance(item, dict):
            c.keys(item, key, _OBSTACLE_KEYS)
            obs_name = c.string(item, "name", f"{key}.name", default=None)
            key_v = f"{key}.vertices"
            if "vertices" not in item:
                c.fail(key_v, "missing required key")
            poly = c.polygon_value(item["vertices"], key_v)
        else:
            obs_name = None
            key_v = key
            poly = c.polygon_value(item, key)
        _check_decomposes(c, key if obs_name is None else f"{key} ({obs_name!r})", poly)
        obstacles.append(poly)
        names.append(obs_name)
    margin = c.number(d, "safety_margin", "harbor.safety_margin", default=0.5)
    if margin < 0:
        c.fail("harbor.safety_margin", f"must be >= 0, got {margin:g}")
    return c.build(
        "harbor", Harbor,
        boundary=boundary,
        obstacles=tuple(obstacles),
        safety_margin=margin,
        obstacle_names=tuple(names),
        speed_limit=c.number(d, "speed_limit", "harbor.speed_limit", default=DEFAULT_SPEED_LIMIT,
                             positive=True),
        origin=None if "origin" not in d else c.numbers(d, "origin", "harbor.origin", 2),
        traffic_margin=c.number(d, "traffic_margin", "harbor.traffic_margin",
                                default=DEFAULT_TRAFFIC_MARGIN),
    )


def _check_decomposes(c: _Checker, key: str, poly: Polygon, notches: bool = False) -> None:
    """Any simple polygon is accepted: the MPC takes it as convex pieces of 3 or 4 vertices
    (``geometry.convex_decomposition``; a boundary as its convex hull minus notches). A polygon
    that cannot be split (not expected) is one clear error here rather than a failed run."""
    try:
        shapes = geometry.boundary_notches(poly)[1] if notches else (poly,)
        for shape in shapes:
            geometry.convex_decomposition(shape)
    except (ValueError, np.linalg.LinAlgError) as exc:
        c.fail(key, f"cannot be split into convex pieces of 3 or 4 vertices ({exc})")


def _parse_traffic(c: _Checker, d, key: str) -> Traffic:
    if not isinstance(d, dict):
        c.fail(key, f"expected a table, got {_type_name(d)}")
    c.keys(d, key, _TRAFFIC_KEYS)
    axes = c.numbers(d, "semi_axes", f"{key}.semi_axes", 2)
    if min(axes) <= 0:
        c.fail(f"{key}.semi_axes", f"must be positive, got [{axes[0]:g}, {axes[1]:g}]")
    for name in ("center", "semi_axes"):
        v = axes if name == "semi_axes" else c.numbers(d, "center", f"{key}.center", 2)
        if max(abs(v[0]), abs(v[1])) > MAX_MAGNITUDE:
            c.fail(f"{key}.{name}", f"must be at most {MAX_MAGNITUDE:g} m, got [{v[0]:g}, {v[1]:g}]")
    vel = c.numbers(d, "velocity", f"{key}.velocity", 2, default=(0.0, 0.0))
    if math.hypot(*vel) > MAX_SPEED:
        c.fail(f"{key}.velocity", f"speed {math.hypot(*vel):.3g} m/s is beyond {MAX_SPEED:g} m/s")
    return c.build(
        key, Traffic,
        center=c.numbers(d, "center", f"{key}.center", 2),
        velocity=c.numbers(d, "velocity", f"{key}.velocity", 2, default=(0.0, 0.0)),
        semi_axes=axes,
        heading=float(np.deg2rad(c.number(d, "heading", f"{key}.heading", default=0.0))),
        name=c.string(d, "name", f"{key}.name", default=None),
        behaviour=_behaviour(c, d, key),
    )


def _behaviour(c: _Checker, d: dict, key: str) -> str:
    b = c.string(d, "behaviour", f"{key}.behaviour", default="script")
    if b not in TRAFFIC_BEHAVIOURS:
        c.fail(f"{key}.behaviour", f"must be one of {', '.join(map(repr, TRAFFIC_BEHAVIOURS))}, got {b!r}")
    return b


def _parse_events(c: _Checker, items: list, harbor: Harbor, traffic: tuple) -> tuple[Event, ...]:
    """[[events]]: exactly one of add_obstacle, remove_obstacle or vessel per entry."""
    names = {n for n in harbor.obstacle_names if n}
    vessel_names = {t.name: i for i, t in enumerate(traffic) if t.name}
    events = []
    for i, d in enumerate(items):
        key = f"events[{i}]"
        if not isinstance(d, dict):
            c.fail(key, f"expected a table, got {_type_name(d)}")
        c.keys(d, key, _EVENT_KEYS)
        at = c.number(d, "at", f"{key}.at")
        if at < 0:
            c.fail(f"{key}.at", f"must be >= 0 s, got {at:g}")
        actions = [a for a in ("add_obstacle", "remove_obstacle", "vessel") if a in d]
        if len(actions) != 1:
            c.fail(key, "needs exactly one of add_obstacle, remove_obstacle or vessel"
                   + (f", got {', '.join(actions)}" if actions else ""))
        action = actions[0]
        for other in ("velocity", "heading"):
            if other in d and action != "vessel":
                c.fail(f"{key}.{other}", "only goes with vessel")
        if "name" in d and action != "add_obstacle":
            c.fail(f"{key}.name", "only goes with add_obstacle (remove_obstacle names its target)")
        if action == "add_obstacle":
            poly = c.polygon_value(d["add_obstacle"], f"{key}.add_obstacle")
            if len(poly) not in (3, 4) or not geometry.is_convex(poly):
                c.fail(f"{key}.add_obstacle", _OBSTACLE_SUPPORT)
            name = c.string(d, "name", f"{key}.name", default=None)
            if name:
                names.add(name)
            events.append(Event(at=at, kind="add_obstacle", polygon=poly, name=name))
        elif action == "remove_obstacle":
            name = c.string(d, "remove_obstacle", f"{key}.remove_obstacle")
            if name not in names:
                c.fail(f"{key}.remove_obstacle", f"no obstacle named {name!r}"
                       + (f" (named: {', '.join(sorted(names))})" if names else ""))
            events.append(Event(at=at, kind="remove_obstacle", name=name))
        else:
            v = d["vessel"]
            if isinstance(v, str):
                if v not in vessel_names:
                    c.fail(f"{key}.vessel", f"no traffic vessel named {v!r}")
                idx = vessel_names[v]
            elif isinstance(v, int) and not isinstance(v, bool) and 0 <= v < len(traffic):
                idx = v
            else:
                c.fail(f"{key}.vessel", f"must be a traffic index 0..{len(traffic) - 1} or a name, got {v!r}")
            if "velocity" not in d and "heading" not in d:
                c.fail(key, "a vessel event needs velocity and/or heading")
            vel = c.numbers(d, "velocity", f"{key}.velocity", 2) if "velocity" in d else None
            hd = c.number(d, "heading", f"{key}.heading") if "heading" in d else None
            if vel is not None and math.hypot(*vel) > MAX_SPEED:
                c.fail(f"{key}.velocity", f"speed {math.hypot(*vel):.3g} m/s is beyond {MAX_SPEED:g} m/s")
            events.append(Event(at=at, kind="traffic", vessel=idx, velocity=vel,
                                heading=None if hd is None else float(np.deg2rad(hd))))
    return tuple(sorted(events, key=lambda e: e.at))


def _parse_environment(c: _Checker, d: dict) -> Environment:
    c.keys(d, "environment", _ENVIRONMENT_KEYS)
    speed, direction = c.numbers(d, "wind", "environment.wind", 2, default=(0.0, 0.0))
    if speed < 0:
        c.fail("environment.wind", f"speed must be >= 0, got {speed:g}")
    gusts = c.get(d, "gusts", "environment.gusts", False)
    if not isinstance(gusts, bool):
        c.fail("environment.gusts", f"expected true or false, got {_type_name(gusts)}")
    return c.build(
        "environment", Environment,
        current=c.numbers(d, "current", "environment.current", 2, default=(0.0, 0.0)),
        wind=(speed, float(np.deg2rad(direction))),
        gusts=gusts,
        seed=c.integer(d, "seed", "environment.seed", default=0),
    )


def _parse_sensors(c: _Checker, d: dict) -> Sensors:
    c.keys(d, "sensors", _SENSOR_KEYS)
    return c.build(
        "sensors", Sensors,
        position_noise=c.number(d, "position_noise", "sensors.position_noise", default=0.0),
        heading_noise=float(np.deg2rad(c.number(d, "heading_noise", "sensors.heading_noise",
                                                default=0.0))),
        latency=c.number(d, "latency", "sensors.latency", default=0.0),
        seed=c.integer(d, "seed", "sensors.seed", default=0),
    )


_PERCEPTION_KEYS = ("seed", "traffic", "uncharted", "ais", "radar", "lidar", "tracker")
_AIS_KEYS = ("class", "vessels", "position_noise", "speed_noise", "heading_noise", "loss")
_RADAR_KEYS = ("period", "range", "range_noise", "bearing_noise", "detection_probability", "clutter",
               "blind_zone")
_LIDAR_KEYS = ("period", "range", "angle_resolution", "range_noise")
_TRACKER_KEYS = ("process_noise", "confirm", "delete_after", "coast", "max_sigma", "n_sigma", "semi_axes", "gate")
MAX_LIDAR_RANGE = 100.0  # m: the scanner's reach


def _parse_perception(c: _Checker, d: dict, traffic: tuple, harbor: Harbor) -> Perception:
    """[perception]: every number checked against its range, one line naming the key."""
    c.keys(d, "perception", _PERCEPTION_KEYS)

    def num(t: dict, where: str, name: str, default: float, lo: float = 0.0, hi: float = MAX_MAGNITUDE,
            low_open: bool = False) -> float:
        key = f"perception.{where}.{name}"
        x = c.number(t, name, key, default=default)
        if x < lo or (low_open and x <= lo) or x > hi:
            c.fail(key, f"must be {'>' if low_open else '>='} {lo:g} and at most {hi:g}, got {x:g}")
        return x

    a = c.table(d, "ais", "perception.ais", default={})
    c.keys(a, "perception.ais", _AIS_KEYS)
    default_class = c.string(a, "class", "perception.ais.class", default="A")
    if default_class not in AIS_CLASSES:
        c.fail("perception.ais.class", f"must be one of {', '.join(AIS_CLASSES)}, got {default_class!r}")
    names = {t.name for t in traffic if t.name}
    overrides = []
    for name, cls in c.table(a, "vessels", "perception.ais.vessels", default={}).items():
        key = f"perception.ais.vessels.{name}"
        if name not in names:
            c.fail(key, f"no vessel is named {name!r}" + (f" (vessels: {', '.join(sorted(names))})" if names else ""))
        if cls not in AIS_CLASSES:
            c.fail(key, f"must be one of {', '.join(AIS_CLASSES)}, got {cls!r}")
        overrides.append((name, cls))
    ais = AisSettings(default_class=default_class, classes=tuple(overrides),
                      position_noise=num(a, "ais", "position_noise", 3.0, hi=100.0),
                      speed_noise=num(a, "ais", "speed_noise", 0.1, hi=10.0),
                      heading_noise=num(a, "ais", "heading_noise", 1.0, hi=180.0),
                      loss=num(a, "ais", "loss", 0.1, hi=0.99))
    r = c.table(d, "radar", "perception.radar", default={})
    c.keys(r, "perception.radar", _RADAR_KEYS)
    radar = RadarSettings(period=num(r, "radar", "period", 2.5, 0.25, 60.0),
                          range=num(r, "radar", "range", 750.0, 0.0, 1e5, low_open=True),
                          range_noise=num(r, "radar", "range_noise", 2.0, hi=100.0),
                          bearing_noise=num(r, "radar", "bearing_noise", 1.0, hi=45.0),
                          detection_probability=num(r, "radar", "detection_probability", 0.9, 0.0, 1.0),
                          clutter=num(r, "radar", "clutter", 2.0, hi=1000.0),
                          blind_zone=num(r, "radar", "blind_zone", 15.0, hi=1e5))
    if radar.blind_zone >= radar.range:
        c.fail("perception.radar.blind_zone", f"must be below perception.radar.range ({radar.range:g} m), "
                                              f"got {radar.blind_zone:g}")
    li = c.table(d, "lidar", "perception.lidar", default={})
    c.keys(li, "perception.lidar", _LIDAR_KEYS)
    lidar = LidarSettings(period=num(li, "lidar", "period", 1.0, 0.25, 60.0),
                          range=num(li, "lidar", "range", MAX_LIDAR_RANGE, 0.0, MAX_LIDAR_RANGE, low_open=True),
                          angle_resolution=num(li, "lidar", "angle_resolution", 0.5, 0.05, 10.0),
                          range_noise=num(li, "lidar", "range_noise", 0.05, hi=5.0))
    tk = c.table(d, "tracker", "perception.tracker", default={})
    c.keys(tk, "perception.tracker", _TRACKER_KEYS)
    confirm = c.integer(tk, "confirm", "perception.tracker.confirm", default=3)
    if not 1 <= confirm <= 50:
        c.fail("perception.tracker.confirm", f"must be 1 to 50 detections, got {confirm}")
    axes = c.numbers(tk, "semi_axes", "perception.tracker.semi_axes", 2, default=(6.0, 2.5))
    if min(axes) <= 0 or max(axes) > 500:
        c.fail("perception.tracker.semi_axes", f"must be positive and at most 500 m, got [{axes[0]:g}, {axes[1]:g}]")
    tracker = TrackerSettings(process_noise=num(tk, "tracker", "process_noise", 0.005, 0.0, 100.0, low_open=True),
                              confirm=confirm,
                              delete_after=num(tk, "tracker", "delete_after", 200.0, 1.0, 3600.0),
                              coast=num(tk, "tracker", "coast", 10.0, 1.0, 3600.0),
                              max_sigma=num(tk, "tracker", "max_sigma", 30.0, 0.0, 1e4, low_open=True),
                              n_sigma=num(tk, "tracker", "n_sigma", 2.0, hi=10.0),
                              semi_axes=(float(axes[0]), float(axes[1])),
                              gate=num(tk, "tracker", "gate", 4.0, 0.0, 100.0, low_open=True))
    uncharted = c.array(d, "uncharted", "perception.uncharted", default=[])
    known = [n for n in harbor.obstacle_names if n]
    for i, name in enumerate(uncharted):
        if not isinstance(name, str) or name not in known:
            c.fail(f"perception.uncharted[{i}]", f"no obstacle of harbor.obstacles is named {name!r}"
                   + (f" (obstacles: {', '.join(known)})" if known else " (the obstacles have no names)"))
    mode = c.string(d, "traffic", "perception.traffic", default="truth")
    if mode not in PERCEPTION_MODES:
        c.fail("perception.traffic", f"must be one of {', '.join(PERCEPTION_MODES)}, got {mode!r}")
    return Perception(seed=c.integer(d, "seed", "perception.seed", default=0), traffic=mode,
                      uncharted=tuple(dict.fromkeys(uncharted)), ais=ais, radar=radar,
                      lidar=lidar, tracker=tracker)


def _check_pose_clear(key: str, pose, vessel: Vessel, harbor: Harbor) -> None:
    """The real hull at ``pose`` inside the boundary and ``safety_margin`` from every obstacle."""
    hull = geometry.hull_polygon(pose, vessel.length, vessel.beam)
    inside = geometry.boundary_clearance(hull, harbor.boundary)
    if inside < 0:
        raise FieldError(key, f"hull sticks {_metres(-inside)} m out of the harbor boundary")
    for i, gap in enumerate(geometry.obstacle_clearances(hull, harbor)):
        if gap < harbor.safety_margin:
            _too_close(key, gap, harbor.obstacle_label(i), harbor.safety_margin)


def _check_traffic_clear(start, vessel: Vessel, margin: float, traffic) -> None:
    """Every traffic vessel's true ellipse ``margin`` from the hull at the start, at t = 0."""
    hull = geometry.hull_polygon(start, vessel.length, vessel.beam)
    for i, tr in enumerate(traffic):
        gap = geometry.signed_distance(hull, geometry.traffic_ellipse(tr, 0.0))
        if gap < margin:
            what = f"traffic[{i}]" + (f" ({tr.name!r})" if tr.name else "")
            _too_close("start.pose", gap, what, margin)


def _too_close(key: str, gap: float, what: str, margin: float):
    state = f"overlaps {what} by {_metres(-gap)} m" if gap < 0 else f"is {_metres(gap)} m from {what}"
    raise FieldError(key, f"hull {state} (needs >= {margin:.2f} m safety margin)")


# ---------------------------------------------------------------------------------------------
# Checking helpers: every failure is one ScenarioError line "<source>: <key>: <problem>".

_MISSING = object()


def _one_line(text: str) -> str:
    return " ".join(text.split())


def _type_name(value) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, (int, float)):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return "an array"
    return f"a {type(value).__name__}"


class _Checker:
    def __init__(self, source: str):
        self.source = source

    def build(self, key: str, cls, **kwargs):
        """Construct a dataclass; its own validation error becomes one ScenarioError line
        (under the error's own key when it names one)."""
        try:
            return cls(**kwargs)
        except FieldError as exc:
            where, problem = exc.key, exc.problem
        except ValueError as exc:
            where, problem = key, str(exc)
        self.fail(where, problem)  # outside the except: no chained traceback material

    def fail(self, key: str, problem: str):
        raise ScenarioError(_one_line(f"{self.source}: {key}: {problem}"))

    def keys(self, d: dict, where: str, allowed: tuple[str, ...]) -> None:
        for k in d:
            if k not in allowed:
                hint = difflib.get_close_matches(k, allowed, n=1)
                tip = f" (did you mean {hint[0]!r}?)" if hint else (
                    f" (expected one of: {', '.join(allowed)})")
                self.fail(f"{where}.{k}" if where else k, f"unknown key {k!r}{tip}")

    def get(self, d: dict, name: str, key: str, default):
        if name in d:
            return d[name]
        if default is _MISSING:
            self.fail(key, "missing required key")
        return default

    def table(self, d: dict, name: str, key: str, default=_MISSING):
        v = self.get(d, name, key, default)
        if v is not default and not isinstance(v, dict):
            self.fail(key, f"expected a table, got {_type_name(v)}")
        return v

    def array(self, d: dict, name: str, key: str, default=_MISSING):
        v = self.get(d, name, key, default)
        if not isinstance(v, list):
            self.fail(key, f"expected an array, got {_type_name(v)}")
        return v

    def array_of_tables(self, d: dict, name: str, key: str) -> list:
        v = self.array(d, name, key, default=[])
        for i, t in enumerate(v):
            if not isinstance(t, dict):
                self.fail(f"{key}[{i}]", f"expected a table, got {_type_name(t)}")
        return v

    def string(self, d: dict, name: str, key: str, default=_MISSING):
        v = self.get(d, name, key, default)
        if v is not default and not isinstance(v, str):
            self.fail(key, f"expected a string, got {_type_name(v)}")
        return v

    def number_value(self, v, key: str) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            self.fail(key, f"expected a number, got {_type_name(v)}")
        try:
            x = float(v)
        except OverflowError:
            self.fail(key, f"must be a finite number, got an integer of {len(str(abs(v)))} digits")
        if not math.isfinite(x):
            self.fail(key, f"must be a finite number, got {x}")
        return x

    def number(self, d: dict, name: str, key: str, default=_MISSING, positive=False) -> float:
        v = self.get(d, name, key, default)
        x = self.number_value(v, key)
        if positive and x <= 0:
            self.fail(key, f"must be > 0, got {x:g}")
        return x

    def integer(self, d: dict, name: str, key: str, default=_MISSING) -> int:
        v = self.get(d, name, key, default)
        if isinstance(v, bool) or not isinstance(v, int):
            self.fail(key, f"expected an integer, got {_type_name(v)}")
        if not 0 <= v < 2**63:
            self.fail(key, f"must be an integer >= 0 and below 2**63, got {v}")
        return v

    def numbers_value(self, v, key: str, n: int) -> tuple[float, ...]:
        if not isinstance(v, list):
            self.fail(key, f"expected an array of {n} numbers, got {_type_name(v)}")
        if len(v) != n:
            self.fail(key, f"expected {n} numbers, got {len(v)}")
        return tuple(self.number_value(x, f"{key}[{i}]") for i, x in enumerate(v))

    def numbers(self, d: dict, name: str, key: str, n: int, default=_MISSING):
        v = self.get(d, name, key, default)
        if v is default:
            return tuple(float(x) for x in default)
        return self.numbers_value(v, key, n)

    def pose(self, d: dict, name: str, key: str) -> tuple[float, float, float]:
        x, y, heading = self.numbers(d, name, key, 3)
        return (x, y, float(np.deg2rad(heading)))

    def polygon_value(self, v, key: str) -> Polygon:
        if not isinstance(v, list):
            self.fail(key, f"expected an array of [x, y] vertices, got {_type_name(v)}")
        pts = [self.numbers_value(p, f"{key}[{i}]", 2) for i, p in enumerate(v)]
        problem = geometry.check_simple_polygon(np.array(pts, dtype=float).reshape(-1, 2))
        if problem is not None:
            self.fail(key, problem)
        arr = np.array(pts, dtype=float)
        if np.array_equal(arr[0], arr[-1]):
            arr = arr[:-1]  # an explicit closing vertex, as GIS files write it
        return tuple((float(x), float(y)) for x, y in geometry.orient_ccw(arr))

    def polygon(self, d: dict, name: str, key: str) -> Polygon:
        return self.polygon_value(self.get(d, name, key, _MISSING), key)
