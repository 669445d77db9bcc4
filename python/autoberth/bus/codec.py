"""The CAN frames of the MPC <-> EVC rig link: the DBC, eq. 3.34, and the conversions.

One DBC (``autoberth/dbc/autoberth.dbc``) holds every frame, with 29-bit ISO 11783 identifiers
(priority << 26 | PGN << 8 | source address):

* the twelve setpoints of the thesis's Table 3.1 in four proprietary frames (PGN 0xFF10-0xFF13,
  from the controller): ``LatSetPoint0``, ``LongSetPoint0`` (deg, 1e-7), ``HeadingSetPoint0``
  (rad, 1e-4, true heading clockwise from north), ``LatSpeedSetPoint0``, ``LongSpeedSetPoint0``
  (m/s, 1e-3; sway positive to starboard, surge), ``YawRateSetPoint0`` (rad/s, 1e-4, positive to
  starboard), and the same with 1. Their raw integers are computed here by the thesis's eq. 3.34
  (:func:`eq334`) and encoded with ``scaling=False``;
* the boat's state in the standard NMEA 2000 frames, from the rig: 129025 position rapid update
  (1e-7 deg), 127250 vessel heading (1e-4 rad), 127251 rate of turn (3.125e-8 rad/s), 129026
  COG/SOG rapid update (1e-4 rad, 0.01 m/s); encoded by cantools' own scaling, which rounds half
  to even;
* two simulation-only frames (``SimSync``, ``SimClock``) that keep the rig in lockstep with the
  controller's simulated time (docs/can.md).

Every value outside its signal's DBC range is clipped to it and counted (``Codec.clipped``).
The local frame is x east, y north, psi counter-clockwise from east, v to port, r
counter-clockwise; on the bus, headings are true (clockwise from north) and sway and yaw rate
are positive to starboard, as NMEA 2000 has them.
"""
from __future__ import annotations

import math
from collections import Counter
from functools import lru_cache
from pathlib import Path

import numpy as np

__all__ = ["CLOCK_MESSAGES", "Codec", "DBC_PATH", "ROUNDING_RULES", "SETPOINT_MESSAGES",
           "SETPOINT_SIGNALS", "STATE_MESSAGES", "STATE_PERIOD_S", "eq334", "heading_to_psi",
           "psi_to_heading", "setpoint_values", "state_values"]

DBC_PATH = Path(__file__).with_name("dbc") / "autoberth.dbc"

SETPOINT_MESSAGES = ("SetPoint0Position", "SetPoint0Motion", "SetPoint1Position", "SetPoint1Motion")
STATE_MESSAGES = ("PositionRapidUpdate", "VesselHeading", "RateOfTurn", "COGSOGRapidUpdate")
CLOCK_MESSAGES = ("SimSync", "SimClock")
#: NMEA 2000 transmission interval of each state frame (s)
STATE_PERIOD_S = {"PositionRapidUpdate": 0.1, "VesselHeading": 0.1, "RateOfTurn": 0.1,
                  "COGSOGRapidUpdate": 0.25}
SETPOINT_SIGNALS = tuple(f"{q}SetPoint{i}" for i in (0, 1)
                         for q in ("Lat", "Long", "Heading", "LatSpeed", "LongSpeed", "YawRate"))
#: eq. 3.34 as read here (default), and its literal reading (docs/can.md)
ROUNDING_RULES = ("half-away", "literal")

_TWO_PI = 2.0 * math.pi


def eq334(x: float, rule: str = "half-away") -> int:
    """The raw integer of eq. 3.34 for ``x = (value - offset) / scale``.

    ``"half-away"``: bitdata = trunc(x + sgn(x) / 2), the "rounding sum" of ½ sgn added before
    the integer conversion truncates: round to nearest, ties away from zero, symmetric in the
    sign (cantools and Python's ``round`` take ties to even). ``"literal"``: bitdata =
    trunc(x + sgn(x)), the sum as the OCR of the equation shows it: every non-zero value moves
    one step away from zero, so that no small value is sent as 0.
    """
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"eq. 3.34: cannot convert {x!r}")
    s = (x > 0) - (x < 0)
    if rule == "half-away":
        return int(math.trunc(x + 0.5 * s))
    if rule == "literal":
        return int(math.trunc(x + s))
    raise ValueError(f"unknown rounding rule {rule!r}; choose one of {', '.join(ROUNDING_RULES)}")


@lru_cache(maxsize=4)
def _database(path: str):
    import cantools

    return cantools.database.load_file(path, strict=True)


def _raw_limits(signal) -> tuple[int, int]:
    n = signal.length
    return (-(1 << (n - 1)), (1 << (n - 1)) - 1) if signal.is_signed else (0, (1 << n) - 1)


class Codec:
    """Encode and decode the frames of the DBC; counts every clipped value per signal.

    Parameters
    ----------
    rounding : the reading of eq. 3.34 used for the setpoint frames (:data:`ROUNDING_RULES`).
    path : the DBC file (default: the package's ``dbc/autoberth.dbc``).
    """

    def __init__(self, rounding: str = "half-away", path: str | Path = DBC_PATH):
        if rounding not in ROUNDING_RULES:
            raise ValueError(f"unknown rounding rule {rounding!r}; choose one of {', '.join(ROUNDING_RULES)}")
        self.rounding = rounding
        self.db = _database(str(path))
        self.clipped: Counter = Counter()
        self._by_id = {m.frame_id: m for m in self.db.messages}
        self.frame_ids = frozenset(self._by_id)

    def _clip(self, signal, value: float) -> float:
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"{signal.name}: cannot send {value!r}")
        lo, hi = signal.minimum, signal.maximum
        if value < lo or value > hi:
            self.clipped[signal.name] += 1
            return min(max(value, lo), hi)
        return value

    def raw(self, message: str, values: dict) -> dict:
        """The raw integers of a frame: clipped to the DBC range, then eq. 3.34 for a setpoint
        frame, or cantools' rule (round half to even) for the others."""
        msg = self.db.get_message_by_name(message)
        out = {}
        for sig in msg.signals:
            v = self._clip(sig, values[sig.name])
            x = (v - sig.offset) / sig.scale
            r = eq334(x, self.rounding) if message in SETPOINT_MESSAGES else round(x)
            lo, hi = _raw_limits(sig)
            out[sig.name] = min(max(int(r), lo), hi)
        return out

    def encode(self, message: str, values: dict):
        """A ``can.Message`` of ``message`` with the physical ``values`` (every signal)."""
        import can

        msg = self.db.get_message_by_name(message)
        data = msg.encode(self.raw(message, values), scaling=False, strict=True)
        return can.Message(arbitration_id=msg.frame_id, is_extended_id=msg.is_extended_frame,
                           data=data)

    def decode(self, frame) -> tuple[str, dict] | None:
        """(message name, physical values) of a received ``can.Message``, or None when it is
        not one of the DBC's frames (unknown identifier, wrong kind of identifier or length)."""
        msg = self._by_id.get(frame.arbitration_id)
        if (msg is None or bool(frame.is_extended_id) != msg.is_extended_frame
                or len(frame.data) != msg.length or frame.is_remote_frame or frame.is_error_frame):
            return None
        try:
            return msg.name, msg.decode(bytes(frame.data), decode_choices=False)
        except Exception:  # noqa: BLE001 - a malformed payload is garbage, whatever cantools calls it
            return None


def psi_to_heading(psi: float) -> float:
    """Local heading (rad, CCW from east) -> true heading (rad, clockwise from north, [0, 2 pi))."""
    return float((math.pi / 2 - psi) % _TWO_PI)


def heading_to_psi(heading: float, psi_ref: float = 0.0) -> float:
    """True heading -> local psi, the branch nearest ``psi_ref`` (no 2 pi jumps)."""
    psi = math.pi / 2 - heading
    return float(psi_ref + math.remainder(psi - psi_ref, _TWO_PI))


def setpoint_values(setpoint, frame) -> dict[str, dict]:
    """The four setpoint frames' physical values of a :class:`autoberth.plants.Setpoint`, the
    poses converted to (lat, lon) by ``frame`` (:class:`autoberth.bus.geodesy.LocalFrame`)."""
    out = {}
    for i, (eta, nu) in enumerate(((setpoint.eta0, setpoint.nu0), (setpoint.eta1, setpoint.nu1))):
        lat, lon = frame.to_geodetic(eta[0], eta[1])
        out[f"SetPoint{i}Position"] = {f"LatSetPoint{i}": float(lat), f"LongSetPoint{i}": float(lon)}
        out[f"SetPoint{i}Motion"] = {f"HeadingSetPoint{i}": psi_to_heading(eta[2]),
                                     f"LatSpeedSetPoint{i}": -float(nu[1]),
                                     f"LongSpeedSetPoint{i}": float(nu[0]),
                                     f"YawRateSetPoint{i}": -float(nu[2])}
    return out


def setpoint_part(values: dict, i: int, frame, psi_ref: float):
    """(eta_i, nu_i) in the local frame from the decoded signals of Table 3.1 index ``i``."""
    x, y = frame.to_local(values[f"LatSetPoint{i}"], values[f"LongSetPoint{i}"])
    psi = heading_to_psi(values[f"HeadingSetPoint{i}"], psi_ref)
    nu = np.array([values[f"LongSpeedSetPoint{i}"], -values[f"LatSpeedSetPoint{i}"],
                   -values[f"YawRateSetPoint{i}"]])
    return np.array([float(x), float(y), psi]), nu


def state_values(eta, nu, frame, sid: int) -> dict[str, dict]:
    """The four NMEA 2000 state frames' physical values of the local state (eta, nu)."""
    eta, nu = np.asarray(eta, float), np.asarray(nu, float)
    lat, lon = frame.to_geodetic(eta[0], eta[1])
    c, s = math.cos(eta[2]), math.sin(eta[2])
    ve, vn = c * nu[0] - s * nu[1], s * nu[0] + c * nu[1]  # over ground, east and north
    sog = math.hypot(ve, vn)
    cog = math.atan2(ve, vn) % _TWO_PI if sog > 0 else 0.0
    sid = int(sid) % 253
    return {
        "PositionRapidUpdate": {"Latitude": float(lat), "Longitude": float(lon)},
        "VesselHeading": {"SID": sid, "Heading": psi_to_heading(eta[2]), "Deviation": 3.2767,
                          "Variation": 3.2767, "Reference": 0, "Reserved": 63},
        "RateOfTurn": {"SID": sid, "Rate": -float(nu[2]), "Reserved": 16777215},
        "COGSOGRapidUpdate": {"SID": sid, "COGReference": 0, "Reserved1": 63, "COG": cog,
                              "SOG": sog, "Reserved2": 65535},
    }
