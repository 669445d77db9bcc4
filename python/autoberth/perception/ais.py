"""AIS as a receiver on the boat hears it: position reports encoded and decoded as NMEA 0183
``!AIVDM`` sentences with pyais.

Each vessel of a scenario whose ``[perception.ais]`` class is "A" or "B" carries a transponder
with MMSI ``MMSI_BASE + its index``. It reports at the intervals of ITU-R M.1371-5 (Tables 1
and 2, the vessel underway, not changing course):

========  ======================================================================
class A   message 1: 10 s below 14 kn, 6 s from 14 to 23 kn, 2 s above 23 kn
class B   message 18 (CS): 3 min at 2 kn or less, 30 s from 2 to 14 kn, 15 s from 14 to
          23 kn, 5 s above 23 kn
========  ======================================================================

and its static report (message 5 for class A, message 24 part B for class B: the dimensions
to bow, stern, port and starboard in whole metres) with its first position report and every
6 minutes after. The receiver has been listening before the run starts: each vessel's last
report before t = 0 fell at a seeded moment within its interval before it, and is heard at the
first step (a run starts in a harbor whose traffic has been on AIS for a while, not with every
transponder switched on at t = 0).

A report holds what the transponder knows: the true position plus GNSS noise, the speed over
ground and course over ground with noise, the true heading with noise, at the standard's
resolutions (1/10000 minute of latitude and longitude, 0.1 kn, 0.1 degree, 1 degree of heading)
and the UTC second of the report. Positions go from the harbor's local frame to latitude and
longitude and back through :mod:`autoberth.bus.geodesy` (WGS-84), as the CAN bus's do. A
seeded fraction ``loss`` of the sentences is lost.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pyais import decode
from pyais.encode import encode_dict

from ..bus.geodesy import LocalFrame

__all__ = ["MMSI_BASE", "AisReceiver", "AisReport", "report_interval"]

MMSI_BASE = 265_000_001  # Swedish MID 265; vessel i is MMSI_BASE + i
KNOT = 1852.0 / 3600.0  # m/s
STATIC_INTERVAL = 360.0  # s between static reports (ITU-R M.1371-5)


def report_interval(ais_class: str, speed: float) -> float:
    """s between position reports for a vessel underway at ``speed`` m/s (ITU-R M.1371-5)."""
    kn = speed / KNOT
    if ais_class == "A":
        return 10.0 if kn < 14 else 6.0 if kn <= 23 else 2.0
    if ais_class == "B":
        return 180.0 if kn <= 2 else 30.0 if kn <= 14 else 15.0 if kn <= 23 else 5.0
    raise ValueError(f"no transponder of class {ais_class!r}")


def compass(heading: float) -> float:
    """Degrees clockwise from north of a local-frame direction (rad anticlockwise from east)."""
    return (90.0 - math.degrees(heading)) % 360.0


def local_angle(deg: float) -> float:
    """rad anticlockwise from east of a compass direction in degrees."""
    return math.radians(90.0 - deg)


@dataclass(frozen=True)
class AisReport:
    """One decoded position report, in the local frame (what the tracker takes)."""

    t: float  # s, when it was sent (and heard)
    mmsi: int
    msg_type: int
    position: tuple[float, float]  # m, local x east, y north
    velocity: tuple[float, float]  # m/s, from SOG and COG
    heading: float | None  # rad (local frame), None when the sentence says "not available"
    sentences: tuple[str, ...]  # the NMEA sentences as received


class AisReceiver:
    """The boat's AIS receiver: ``receive(t, traffic)`` returns the reports heard by time t.

    Parameters
    ----------
    traffic : the scenario's vessels (index = the MMSI's offset).
    settings : ``scenario.AisSettings``.
    frame : the harbor's local frame.
    rng : the seeded generator of the noise, the losses and the first report times.
    """

    def __init__(self, traffic, settings, frame: LocalFrame, rng: np.random.Generator):
        self.settings, self.frame, self.rng = settings, frame, rng
        self.classes = [settings.class_of(tr.name) for tr in traffic]
        self._next: list[float] = []
        for tr, cls in zip(traffic, self.classes):
            # the receiver was on before the run: the last report before t = 0 fell at a seeded
            # moment within the interval (it is heard at the first step)
            first = (-float(rng.uniform(0.0, report_interval(cls, float(np.hypot(*tr.velocity)))))
                     if cls != "none" else math.inf)
            self._next.append(first)
        self._next_static = list(self._next)
        self.dimensions: dict[int, tuple[int, int, int, int]] = {}  # mmsi -> to bow, stern, port, starboard
        self.sent = 0
        self.lost = 0
        self.log: list[str] = []  # every sentence heard, in order

    def receive(self, t: float, traffic) -> list[AisReport]:
        """The position reports due by ``t`` s (each sent at its own time, from the vessel's
        true state then, extrapolated at its velocity from ``traffic``, the snapshots at t)."""
        out = []
        for i, (tr, cls) in enumerate(zip(traffic, self.classes)):
            while self._next[i] <= t + 1e-9:
                ts = self._next[i]
                pos = np.asarray(tr.center, float) - (t - ts) * np.asarray(tr.velocity, float)
                if self._next_static[i] <= ts + 1e-9:
                    self._static(i, tr, cls)
                    self._next_static[i] = ts + STATIC_INTERVAL
                report = self._position(ts, i, cls, pos, tr)
                if report is not None:
                    out.append(report)
                self._next[i] = ts + report_interval(cls, float(np.hypot(*tr.velocity)))
        return out

    def _heard(self) -> bool:
        self.sent += 1
        if self.rng.random() < self.settings.loss:
            self.lost += 1
            return False
        return True

    def _static(self, i: int, tr, cls: str) -> None:
        a, b = tr.semi_axes
        dims = {"to_bow": math.ceil(a), "to_stern": math.ceil(a), "to_port": math.ceil(b),
                "to_starboard": math.ceil(b)}
        mmsi = MMSI_BASE + i
        data = {"type": 5, "mmsi": mmsi, **dims} if cls == "A" else {"type": 24, "partno": 1, "mmsi": mmsi, **dims}
        sentences = encode_dict(data, talker_id="AI", sentence_type="VDM", radio_channel="B")
        if not self._heard():
            return
        msg: Any = decode(*sentences)
        self.log.extend(sentences)
        self.dimensions[int(msg.mmsi)] = (int(msg.to_bow), int(msg.to_stern), int(msg.to_port),
                                          int(msg.to_starboard))

    def _position(self, ts: float, i: int, cls: str, pos: np.ndarray, tr) -> AisReport | None:
        s, rng = self.settings, self.rng
        noisy = pos + rng.normal(0.0, s.position_noise, 2)
        vel = np.asarray(tr.velocity, float)
        speed = float(np.hypot(*vel))
        sog = max(speed + float(rng.normal(0.0, s.speed_noise)), 0.0)
        # the course's noise: the speed noise across the track, at most 10 degrees
        cog_rad = math.atan2(vel[1], vel[0]) + (float(rng.normal(0.0, min(s.speed_noise / speed, 0.17)))
                                                if speed > 1e-9 else 0.0)
        lat, lon = self.frame.to_geodetic(noisy[0], noisy[1])
        sog_raw = min(round(sog / KNOT * 10), 1022)  # 0.1 kn; 1023 is "not available"
        cog_raw = round(compass(cog_rad) * 10) % 3600  # 0.1 degree
        hdg = round(compass(tr.heading) + float(rng.normal(0.0, s.heading_noise))) % 360  # 1 degree
        data = {"type": 1 if cls == "A" else 18, "mmsi": MMSI_BASE + i,
                "lat": round(float(lat) * 600000.0) / 600000.0,  # 1/10000 minute
                "lon": round(float(lon) * 600000.0) / 600000.0,
                "speed": sog_raw / 10.0, "course": cog_raw / 10.0, "heading": hdg,
                "second": int(ts) % 60, "accuracy": s.position_noise <= 10.0}
        if cls == "A":
            data["status"] = 0  # under way using engine
        sentences = encode_dict(data, talker_id="AI", sentence_type="VDM", radio_channel="A")
        if not self._heard():
            return None
        self.log.extend(sentences)
        return self.decode_report(ts, sentences)

    def decode_report(self, ts: float, sentences) -> AisReport:
        """A received position report (messages 1, 2, 3 or 18) in the local frame."""
        msg: Any = decode(*sentences)
        x, y = self.frame.to_local(float(msg.lat), float(msg.lon))
        sog = float(msg.speed) * KNOT
        cog = local_angle(float(msg.course))
        heading = None if int(msg.heading) == 511 else local_angle(float(msg.heading))
        return AisReport(t=ts, mmsi=int(msg.mmsi), msg_type=int(msg.msg_type),
                         position=(float(x), float(y)), velocity=(sog * math.cos(cog), sog * math.sin(cog)),
                         heading=heading, sentences=tuple(sentences))
