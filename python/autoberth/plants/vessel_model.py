"""Vessel files (``vessels/*.toml``): the dynamic plant's boat, as frozen dataclasses.

A vessel file gives the hull (rigid body, added mass, damping), the drives, the optional bow
thruster, the windage and the EVC rig's tuning of one boat; docs/vessel-model.md describes every
key, its unit and where its value comes from. Every dataclass validates itself (so
``dataclasses.replace`` is checked too), unknown keys are refused with the closest key
suggested, and every problem is one line ``"<file>: <key>: <problem>"`` raised as
:class:`VesselError` (a :class:`autoberth.scenario.ScenarioError`, so the command line prints it
after ``autoberth:`` and exits 2).

>>> from autoberth.plants.vessel_model import load_vessel
>>> v = load_vessel("vessels/cranchi-e41.toml")
>>> round(v.hull.mass)
12900
"""
from __future__ import annotations

import math
import tomllib
from dataclasses import MISSING, dataclass, field, fields
from importlib import resources
from pathlib import Path

from ..scenario import _MISSING, FieldError, ScenarioError, _Checker

__all__ = ["AddedMass", "BLENDERMANN", "BowThruster", "DEFAULT_VESSEL", "Damping", "Drives", "Hull",
           "RigTuning", "VesselError", "VesselModel", "Windage", "load_vessel", "parse_vessel"]

#: the default vessel file, shipped as package data (``autoberth/plants/vessels/``)
DEFAULT_VESSEL = Path(str(resources.files(__package__) / "vessels" / "cranchi-e41.toml"))
MAX_FILE_BYTES = 1 << 20

#: Blendermann (1994) wind-load rows, as in Fossen's MSS ``blendermann94.m``:
#: CD_t, CD_l,AF(0), CD_l,AF(pi), delta, kappa
BLENDERMANN = {"speed boat": (0.90, 0.55, 0.60, 0.60, 1.1)}


class VesselError(ScenarioError):
    """A vessel file is unusable: one line ``"<file>: <key>: <problem>"``."""


def _check(key: str, value, *, low=None, high=None, low_open=False, high_open=False) -> None:
    """A finite number within [low, high] (an open end with ``*_open``), else a FieldError."""
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise FieldError(key, f"must be a finite number, got {value!r}")
    if low is not None and (value <= low if low_open else value < low):
        raise FieldError(key, f"must be {'>' if low_open else '>='} {low:g}, got {value:g}")
    if high is not None and (value >= high if high_open else value > high):
        raise FieldError(key, f"must be {'<' if high_open else '<='} {high:g}, got {value:g}")


@dataclass(frozen=True)
class Hull:
    """Rigid body: main dimensions, mass and yaw inertia about the centre of gravity."""

    length: float  # m, overall
    beam: float  # m
    mass: float  # kg
    yaw_inertia: float  # kg m^2

    def __post_init__(self) -> None:
        for f in fields(self):
            _check(f"hull.{f.name}", getattr(self, f.name), low=0.0, low_open=True)


@dataclass(frozen=True)
class AddedMass:
    """Hydrodynamic added mass (Fossen's sign: the derivatives are <= 0)."""

    X_udot: float  # kg
    Y_vdot: float  # kg
    N_rdot: float  # kg m^2

    def __post_init__(self) -> None:
        for f in fields(self):
            _check(f"added_mass.{f.name}", getattr(self, f.name), high=0.0)


@dataclass(frozen=True)
class Damping:
    """D(nu_r) nu_r = (X_u u + X_uu |u| u, Y_v v + Y_vv |v| v, N_r r + N_rrr r^3), all >= 0."""

    X_u: float  # N s/m
    Y_v: float  # N s/m
    N_r: float  # N m s
    X_uu: float  # N s^2/m^2
    Y_vv: float  # N s^2/m^2
    N_rrr: float  # N m s^3

    def __post_init__(self) -> None:
        for f in fields(self):
            _check(f"damping.{f.name}", getattr(self, f.name), low=0.0)


@dataclass(frozen=True)
class Drives:
    """Two steerable drives (IPS-style pods) at (x, +-y) from the centre of gravity."""

    x: float  # m, forward of the centre of gravity (aft < 0)
    y: float  # m, each drive's distance to the centre line (port +y, starboard -y)
    max_thrust: float  # N per drive, ahead
    reverse_ratio: float  # astern thrust / ahead thrust at equal rpm
    max_angle: float  # rad, steering limit either way
    angle_rate: float  # rad/s
    time_constant: float  # s, first-order lag of the thrust
    thrust_rate: float  # N/s per drive
    idle_thrust: float  # N per drive in gear at idle rpm, clutch fully engaged
    clutch_slip: float  # fraction of the idle rpm the clutch slips (low-speed mode), [0, 1)
    shift_delay: float  # s through neutral to engage a gear
    shift_max_thrust: float  # N: a shift is held until the thrust is below this (the rpm limit)

    def __post_init__(self) -> None:
        _check("drives.x", self.x, low=-1e3, high=1e3)
        _check("drives.y", self.y, low=0.0, low_open=True, high=1e3)
        _check("drives.max_thrust", self.max_thrust, low=0.0, low_open=True)
        _check("drives.reverse_ratio", self.reverse_ratio, low=0.0, low_open=True, high=1.0)
        _check("drives.max_angle", self.max_angle, low=0.0, high=math.pi / 2, high_open=True)
        _check("drives.angle_rate", self.angle_rate, low=0.0, low_open=True)
        _check("drives.time_constant", self.time_constant, low=0.0, low_open=True)
        _check("drives.thrust_rate", self.thrust_rate, low=0.0, low_open=True)
        _check("drives.idle_thrust", self.idle_thrust, low=0.0, high=self.max_thrust * self.reverse_ratio,
               high_open=True)
        _check("drives.clutch_slip", self.clutch_slip, low=0.0, high=1.0, high_open=True)
        _check("drives.shift_delay", self.shift_delay, low=0.0, high=10.0)
        _check("drives.shift_max_thrust", self.shift_max_thrust, low=self.min_thrust)

    @property
    def min_thrust(self) -> float:
        """N: the least thrust ahead in gear (idle, less the clutch slip; thrust ~ rpm^2)."""
        return self.idle_thrust * (1.0 - self.clutch_slip) ** 2


@dataclass(frozen=True)
class BowThruster:
    """An electric, proportional tunnel thruster at x forward of the centre of gravity."""

    x: float  # m
    max_thrust: float  # N either way
    time_constant: float  # s

    def __post_init__(self) -> None:
        _check("bow_thruster.x", self.x, low=-1e3, high=1e3)
        _check("bow_thruster.max_thrust", self.max_thrust, low=0.0, low_open=True)
        _check("bow_thruster.time_constant", self.time_constant, low=0.0, low_open=True)


@dataclass(frozen=True)
class Windage:
    """Projected areas above water and the Blendermann row of the superstructure."""

    lateral_area: float  # m^2, A_L
    frontal_area: float  # m^2, A_F
    lateral_centroid: float  # m, s_L: centroid of A_L forward of midships
    air_density: float = 1.224  # kg/m^3
    coefficients: str = "speed boat"  # a row of BLENDERMANN

    def __post_init__(self) -> None:
        _check("wind.lateral_area", self.lateral_area, low=0.0, low_open=True)
        _check("wind.frontal_area", self.frontal_area, low=0.0, low_open=True)
        _check("wind.lateral_centroid", self.lateral_centroid, low=-1e3, high=1e3)
        _check("wind.air_density", self.air_density, low=0.0, low_open=True, high=10.0)
        if self.coefficients not in BLENDERMANN:
            raise FieldError("wind.coefficients", f"unknown Blendermann row {self.coefficients!r}; "
                                                  f"choose one of {', '.join(map(repr, BLENDERMANN))}")


@dataclass(frozen=True)
class RigTuning:
    """The EVC rig's tracking controller (docs/vessel-model.md, "The rig")."""

    rate: float = 50.0  # Hz
    velocity_bandwidth: tuple[float, float, float] = (0.8, 0.8, 1.0)  # 1/s, surge, sway, yaw
    integral_time: tuple[float, float, float] = (5.0, 5.0, 5.0)  # s
    pose_gain: tuple[float, float, float] = (0.4, 0.4, 0.6)  # 1/s, position and heading errors
    feedforward_accel_max: tuple[float, float, float] = (0.4, 0.15, 0.05)  # m/s^2, m/s^2, rad/s^2

    def __post_init__(self) -> None:
        _check("rig.rate", self.rate, low=1.0, high=1000.0)
        for name in ("velocity_bandwidth", "integral_time", "pose_gain", "feedforward_accel_max"):
            value = tuple(getattr(self, name))
            if len(value) != 3:
                raise FieldError(f"rig.{name}", f"expected 3 numbers (surge, sway, yaw), got {len(value)}")
            for i, x in enumerate(value):
                _check(f"rig.{name}[{i}]", x, low=0.0, low_open=name == "integral_time", high=100.0)
            object.__setattr__(self, name, tuple(float(x) for x in value))


@dataclass(frozen=True)
class VesselModel:
    """One boat for the dynamic plant."""

    name: str
    hull: Hull
    added_mass: AddedMass
    damping: Damping
    drives: Drives
    windage: Windage
    bow_thruster: BowThruster | None = None
    rig: RigTuning = field(default_factory=RigTuning)
    source: str = "<memory>"

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise FieldError("name", "must not be empty")
        for key, cls in (("hull", Hull), ("added_mass", AddedMass), ("damping", Damping),
                         ("drives", Drives), ("wind", Windage), ("rig", RigTuning)):
            value = getattr(self, "windage" if key == "wind" else key)
            if not isinstance(value, cls):
                raise FieldError(key, f"expected a {cls.__name__}, got {type(value).__name__}")
        if self.bow_thruster is not None and not isinstance(self.bow_thruster, BowThruster):
            raise FieldError("bow_thruster", f"expected a BowThruster, got {type(self.bow_thruster).__name__}")


_TABLES = {
    "hull": (Hull, {}),
    "added_mass": (AddedMass, {}),
    "damping": (Damping, {}),
    "drives": (Drives, {"max_angle": "deg", "angle_rate": "deg"}),
    "bow_thruster": (BowThruster, {}),
    "wind": (Windage, {}),
    "rig": (RigTuning, {}),
}
_TOP_KEYS = ("name", "description", *_TABLES)


class _VesselChecker(_Checker):
    def fail(self, key: str, problem: str):
        raise VesselError(" ".join(f"{self.source}: {key}: {problem}".split()))


def _read_table(c: _VesselChecker, d: dict, key: str):
    cls, degrees = _TABLES[key]
    table = c.table(d, key, key, default=None if key in ("bow_thruster", "rig") else _MISSING)
    if table is None:
        return None
    names = tuple(f.name for f in fields(cls))
    c.keys(table, key, names)
    kwargs = {}
    for f in fields(cls):
        k = f"{key}.{f.name}"
        default = (f.default if f.default is not MISSING else
                   f.default_factory() if f.default_factory is not MISSING else _MISSING)
        if f.name not in table:
            if default is _MISSING:
                c.fail(k, "missing required key")
            kwargs[f.name] = default
        elif f.name == "coefficients":
            kwargs[f.name] = c.string(table, f.name, k)
        elif isinstance(default, tuple):
            kwargs[f.name] = c.numbers(table, f.name, k, len(default))
        else:
            x = c.number(table, f.name, k)
            kwargs[f.name] = math.radians(x) if degrees.get(f.name) == "deg" else x
    return c.build(key, cls, **kwargs)


def parse_vessel(data: dict, source: str = "<memory>") -> VesselModel:
    """A :class:`VesselModel` from a parsed TOML table (see :func:`load_vessel`)."""
    c = _VesselChecker(source)
    c.keys(data, "", _TOP_KEYS)
    name = c.string(data, "name", "name")
    c.string(data, "description", "description", default="")
    parts = {key: _read_table(c, data, key) for key in _TABLES}
    return c.build("vessel", VesselModel, name=name, hull=parts["hull"], added_mass=parts["added_mass"],
                   damping=parts["damping"], drives=parts["drives"], windage=parts["wind"],
                   bow_thruster=parts["bow_thruster"], rig=parts["rig"] or RigTuning(), source=source)


def load_vessel(path: str | Path | None = None) -> VesselModel:
    """Read and validate a vessel file (default: ``vessels/cranchi-e41.toml``).

    Raises
    ------
    VesselError
        One line ``"<file>: <key>: <problem>"``, e.g. ``"bad.toml: hull.mass: must be > 0, got -1"``
        or ``"nope.toml: file not found"``.
    """
    p = Path(DEFAULT_VESSEL if path is None else path)
    source = str(path if path is not None else p)
    try:
        if p.is_dir():
            raise VesselError(f"{source}: is a directory, not a vessel file")
        if p.is_file() and p.stat().st_size > MAX_FILE_BYTES:
            raise VesselError(f"{source}: {p.stat().st_size} bytes; a vessel file is at most 1 MiB")
        raw = p.read_bytes()
    except FileNotFoundError:
        raise VesselError(f"{source}: file not found") from None
    except OSError as e:
        raise VesselError(f"{source}: cannot read: {e.strerror or e}") from None
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except UnicodeDecodeError as e:
        raise VesselError(f"{source}: not UTF-8 text (byte {e.start})") from None
    except tomllib.TOMLDecodeError as e:
        raise VesselError(" ".join(f"{source}: TOML syntax error: {e}".split())) from None
    return parse_vessel(data, source)
