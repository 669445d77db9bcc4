"""``CanPlant`` (name ``"can"``): the boat behind a CAN bus, as in the thesis's Unity/EVC runs.

Controller side (this class, in the caller's thread): each ``step`` converts the Table 3.1
setpoints to (lat, lon) (:mod:`autoberth.bus.geodesy`), encodes them (:mod:`autoberth.bus.codec`),
sends them on a python-can bus with a ``SimSync`` frame, and waits until the rig has simulated
the control period; the NMEA 2000 state frames that reached it by then are decoded, converted
back to the local frame, and returned as the :class:`~autoberth.plants.Measurement`.

Rig side (:class:`autoberth.bus.rig.Rig`, its own thread, python-can's in-process ``virtual``
interface): receives the setpoints, drives the underlying plant (the dynamic plant when
``autoberth.plants.dynamics`` provides one, else the kinematic plant; or as chosen), and sends the
state frames at their NMEA rates.

Lockstep in simulated time makes a run independent of thread scheduling and machine load; the
wall-clock timeout only guards against a dead rig thread. Faults (:class:`BusFaults`) are drawn
from seeded generators in simulated time. A watchdog commands a controlled stop (within
``stop_decel``) when the state is older than three control periods; when the boat is stopped
and the state is still stale, ``stop_reason`` becomes ``"bus silent"`` and the run ends.
"""
from __future__ import annotations

import itertools
import math
import threading

import numpy as np

from ..plants import PLANTS, KinematicPlant, Measurement, Setpoint, make_plant
from .codec import SETPOINT_MESSAGES, STATE_MESSAGES, Codec, heading_to_psi, setpoint_values
from .geodesy import LocalFrame, frame_for
from .rig import BusFaults, Link, Rig, garbage_frame, ramp_to_zero

__all__ = ["BusOpenError", "CanPlant", "UNDERLYING", "open_bus", "run_rig"]

#: underlying plants the rig can drive ("auto": the dynamic plant if there is one)
UNDERLYING = ("auto", "dynamic", "kinematic")
#: the share of the deceleration limit a watchdog stop ramps the dynamic plant's commands at:
#: krossholmen, silent at 60 s from 0.96 m/s: ramping at the limit (0.4 m/s^2) the true boat
#: decelerated at up to 0.57 m/s^2 (the drives shift through neutral, 0.8 s without thrust, then
#: the rig catches up); at half of it, at most 0.29 m/s^2, and it was at rest when the stop ended
DYNAMIC_RAMP_SHARE = 0.5
_US = 1_000_000
_channels = itertools.count()


def _underlying_name(name: str) -> str:
    if name not in UNDERLYING:
        raise ValueError(f"unknown underlying plant {name!r}; choose one of {', '.join(UNDERLYING)}")
    if name == "auto":
        return "dynamic" if "dynamic" in PLANTS else "kinematic"
    return name


def _advance(eta, nu, dt: float) -> np.ndarray:
    """The pose after ``dt`` at body velocity ``nu`` (one Euler step: the setpoint's "next")."""
    c, s = math.cos(eta[2]), math.sin(eta[2])
    return np.asarray(eta, float) + dt * np.array([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]])


class CanPlant:
    """The Plant protocol over a CAN bus (see the module docstring).

    Parameters
    ----------
    dt : s, the control period.
    scenario : gives the harbor's origin (Krossholmen's if it has none) and is handed to the
        underlying plant's factory when that takes it.
    faults : :class:`autoberth.bus.rig.BusFaults` (none by default).
    geodesy : ``"wgs84"`` (pymap3d, exact) or ``"equirectangular"`` (thesis eqs. 3.30-3.33).
    underlying : ``"auto"``, ``"dynamic"`` or ``"kinematic"``: the plant the rig drives.
    vessel : the vessel file (or ``VesselModel``) of a dynamic underlying plant.
    rounding : the reading of eq. 3.34 for the setpoints (``"half-away"`` or ``"literal"``).
    stop_decel : m/s^2, m/s^2, rad/s^2: the deceleration limit of the watchdog's controlled stop
        (MpcConfig.stop_decel; ``MpcConfig.for_plant`` derives it from the boat).
    ramp_share : the share of ``stop_decel`` the stop's commands ramp at (None: 1 on the kinematic
        plant, which follows them exactly; ``DYNAMIC_RAMP_SHARE`` on the dynamic plant, whose
        drives lag the ramp, shift through neutral and then catch up harder, so that the true
        boat, not only the command, stays within ``stop_decel``; docs/can.md, "Measured").
    watchdog_periods : the state may be this many control periods old before the watchdog stops
        the boat (3: 0.75 s at dt = 0.25 s).
    tick : s, the rig's step with the kinematic plant (its state frames go out on this grid);
        a divisor of ``dt``. The dynamic plant ticks at its own rig rate.
    wall_timeout : s of wall clock to wait for the rig before declaring its thread dead.
    """

    name = "can"
    uses_environment = True  # as the plant the rig drives ("auto": the dynamic one); per instance

    def __init__(self, dt: float, *, scenario=None, faults: BusFaults | None = None,
                 geodesy: str = "wgs84", underlying: str = "auto", vessel=None,
                 rounding: str = "half-away", stop_decel=(0.4, 0.25, 0.15), watchdog_periods: int = 3,
                 tick: float = 0.05, wall_timeout: float = 60.0, ramp_share: float | None = None):
        self.dt = float(dt)
        self.scenario = scenario
        self.faults = faults if faults is not None else BusFaults()
        if not isinstance(self.faults, BusFaults):
            raise TypeError(f"faults must be a BusFaults, got {type(self.faults).__name__}")
        self.frame: LocalFrame = frame_for(getattr(scenario, "harbor", None), geodesy)
        self.underlying = _underlying_name(underlying)
        self.vessel = vessel
        if self.underlying == "kinematic" and vessel is not None:
            raise ValueError("the kinematic plant takes no vessel file (it is the MPC's own model)")
        self.rounding = rounding
        Codec(rounding)  # fail now on a bad rule
        self.stop_decel = tuple(float(a) for a in stop_decel)
        if ramp_share is None:
            ramp_share = 1.0 if self.underlying == "kinematic" else DYNAMIC_RAMP_SHARE
        if not 0.0 < float(ramp_share) <= 1.0:
            raise ValueError(f"ramp_share must be in (0, 1], got {ramp_share!r}")
        self.ramp_share = float(ramp_share)
        self.ramp_decel = tuple(self.ramp_share * a for a in self.stop_decel)  # what the stop commands
        self.dt_us = int(round(self.dt * _US))
        self.tick_us = int(round(float(tick) * _US))
        if self.tick_us <= 0 or self.dt_us % self.tick_us:
            self.tick_us = self.dt_us  # no common grid: one kinematic step per control period
        self.watchdog_us = int(watchdog_periods) * self.dt_us
        self.wall_timeout = float(wall_timeout)
        self.uses_environment = bool(getattr(PLANTS.get(self.underlying), "uses_environment", False))
        self._thread: threading.Thread | None = None
        self.stop_reason: str | None = None
        self.events: list[dict] = []

    # --- the Plant protocol --------------------------------------------------------------
    def reset(self, eta) -> Measurement:
        import can

        eta = np.asarray(eta, float).reshape(-1)
        if eta.shape != (3,) or not np.all(np.isfinite(eta)):
            raise ValueError(f"plant pose must be 3 finite numbers, got {eta!r}")
        self.close()
        f, seed = self.faults, self.faults.seed
        channel = f"autoberth-can-{next(_channels)}"
        self.bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        rig_bus = can.Bus(interface="virtual", channel=channel, receive_own_messages=False)
        self.codec = Codec(self.rounding)
        self.link = Link(f, np.random.default_rng([seed, 1]), True, self.codec)
        self.garbage_rng = np.random.default_rng([seed, 3])
        rig_codec = Codec(self.rounding)
        self.rig = Rig(self._make_underlying(), self.frame, rig_codec, rig_bus,
                       link=Link(f, np.random.default_rng([seed, 2]), f.silent == "all", rig_codec),
                       garbage_rng=np.random.default_rng([seed, 4]), garbage=f.garbage,
                       period_us=self.dt_us, stop_decel=self.ramp_decel,
                       watchdog_us=self.watchdog_us + self.dt_us)  # one lost period more: see docs/can.md
        self.rig.reset(eta)
        self.k, self.t_us = 0, 0
        self.sent: dict[str, int] = {}  # per message name
        self.received: dict[str, int] = {}
        self.garbage_sent = self.garbage_received = 0
        self.stale_episodes = self.watchdog_stops = 0
        self.max_state_age_us = 0
        self.watchdog, self.stop_reason, self.events = False, None, []
        self.dead_reckoned = eta.copy()
        self.nu_sent = np.zeros(3)
        self.commands: list[tuple[float, ...]] = []  # (t, u, v, r) per control period
        # the estimate: the pose the boat was put at, until frames say otherwise
        self.pos, self.psi, self.r = eta[:2].copy(), float(eta[2]), 0.0
        self.vel = np.zeros(2)
        self.pos_us = self.head_us = 0  # arrival (us) of the position and heading in use
        self._stop = threading.Event()
        self._thread = thread = threading.Thread(target=self.rig.run_lockstep, args=(self._stop,),
                                                 name=f"autoberth-rig-{channel}", daemon=True)
        thread.start()
        self._collect(0)
        return self._measurement()

    def step(self, nu_cmd, setpoint: Setpoint | None = None) -> Measurement:
        nu = np.asarray(nu_cmd, float)
        if nu.shape != (3,) or not np.all(np.isfinite(nu)):
            raise ValueError(f"plant command must be 3 finite numbers, got {nu!r}")
        if self._thread is None:
            raise RuntimeError("CanPlant.step before reset")
        if self.watchdog:  # the controlled stop, from the last command, on the bus grid
            nu = ramp_to_zero(self.nu_sent, self.ramp_decel, self.dt)
            setpoint = Setpoint(eta0=self.dead_reckoned, nu0=nu, eta1=_advance(self.dead_reckoned, nu, self.dt),
                                nu1=ramp_to_zero(nu, self.ramp_decel, self.dt))
        elif setpoint is None:
            est = self._measurement().eta
            setpoint = Setpoint(eta0=est, nu0=nu, eta1=_advance(est, nu, self.dt), nu1=nu)
        else:
            setpoint = Setpoint(eta0=setpoint.eta0, nu0=nu, eta1=setpoint.eta1, nu1=setpoint.nu1)
        for name, values in setpoint_values(setpoint, self.frame).items():
            self._send(self.codec.encode(name, values), name)
        self.bus.send(self.codec.encode("SimSync", {"Step": self.k, "PeriodUs": self.dt_us}))
        self.k += 1
        self._collect(self.k * self.dt_us)
        self.t_us = self.k * self.dt_us
        self.nu_sent = nu
        self.commands.append((self.t_us / _US - self.dt, *map(float, nu)))
        if self.watchdog:
            self.dead_reckoned = setpoint.eta1
        self._watch(self.t_us / _US)
        if self.watchdog and not np.any(nu) and self.stop_reason is None:
            self.stop_reason = "bus silent"
            self.events.append({"t": self.t_us / _US, "event": "bus_silent_stop",
                                "detail": f"stopped; state {self._age_us() / _US:.2f} s old"})
        return self._measurement()

    # --- inside --------------------------------------------------------------------------
    @classmethod
    def for_scenario(cls, dt: float, scenario, vessel=None, **kwargs) -> CanPlant:
        """The CAN plant of ``scenario`` (``plants.make_plant`` calls this); ``kwargs`` as for
        the constructor."""
        return cls(dt, scenario=scenario, vessel=vessel, **kwargs)

    def _make_underlying(self):
        if self.underlying == "kinematic":
            return KinematicPlant(self.tick_us / _US)
        # the dynamic plant's own rig reads each period's setpoints: it keeps the control period
        return make_plant(self.underlying, self.dt, scenario=self.scenario, vessel=self.vessel)

    def _send(self, frame, name: str) -> None:
        self.bus.send(frame)
        self.sent[name] = self.sent.get(name, 0) + 1
        if self.garbage_rng.random() < self.faults.garbage:
            self.bus.send(garbage_frame(self.garbage_rng, self.codec.frame_ids))
            self.garbage_sent += 1

    def _collect(self, end_us: int) -> None:
        """Read the bus until the rig's SimClock at ``end_us`` with Done; each state frame
        arrived at the simulated time of the SimClock that follows it."""
        pending = []
        waited = 0.0
        while True:
            frame = self.bus.recv(timeout=0.5)
            if frame is None:
                waited += 0.5
                if self.rig.error is not None:
                    raise RuntimeError(f"the CAN rig failed: {self.rig.error!r}") from self.rig.error
                if waited >= self.wall_timeout or self._thread is None or not self._thread.is_alive():
                    raise RuntimeError(f"the CAN rig did not answer for {waited:.0f} s of wall clock "
                                       f"(simulated time {self.t_us / _US:.2f} s)")
                continue
            decoded = self.codec.decode(frame)
            if decoded is None or decoded[0] != "SimClock":
                pending.append(frame)
                continue
            t_us, done = int(decoded[1]["SimTimeUs"]), int(decoded[1]["Done"])
            for f in pending:
                self.link.arrive(f, t_us)
            pending = []
            for due, f in self.link.release(t_us):
                self._take(f, due)
            if done and t_us >= end_us:
                return

    def _take(self, frame, due_us: int) -> None:
        decoded = self.codec.decode(frame)
        if decoded is None:
            self.garbage_received += 1
            return
        name, v = decoded
        if name not in STATE_MESSAGES:
            return
        self.received[name] = self.received.get(name, 0) + 1
        if name == "PositionRapidUpdate":
            x, y = self.frame.to_local(v["Latitude"], v["Longitude"])
            self.pos, self.pos_us = np.array([float(x), float(y)]), due_us
        elif name == "VesselHeading":
            self.psi, self.head_us = heading_to_psi(v["Heading"], self.psi), due_us
        elif name == "RateOfTurn":
            self.r = -float(v["Rate"])
        else:
            cog, sog = float(v["COG"]), float(v["SOG"])
            self.vel = np.array([sog * math.sin(cog), sog * math.cos(cog)])  # east, north

    def _age_us(self) -> int:
        return self.t_us - min(self.pos_us, self.head_us)

    def _watch(self, t: float) -> None:
        """After each period: a state older than the watchdog allows starts the controlled stop
        (from the last state carried forward to now), a fresh one ends it."""
        age = self._age_us()
        self.max_state_age_us = max(self.max_state_age_us, age)
        stale = age > self.watchdog_us
        if stale and not self.watchdog:
            self.dead_reckoned = self._measurement().eta
            self.watchdog = True
            self.stale_episodes += 1
            self.watchdog_stops += 1
            self.events.append({"t": t, "event": "bus_watchdog",
                                "detail": f"state {age / _US:.2f} s old: controlled stop"})
        elif not stale and self.watchdog:
            self.watchdog = False
            self.events.append({"t": t, "event": "bus_state_back", "detail": f"state {age / _US:.2f} s old"})

    def _measurement(self) -> Measurement:
        """The estimate at the current simulated time: the last pose, carried forward by the
        last velocity over its age; while the watchdog stops the boat, the pose dead-reckoned
        with the stop's commands, and those commands."""
        if self.watchdog:
            return Measurement(eta=self.dead_reckoned.copy(), nu=self.nu_sent.copy())
        now = self.t_us
        pos = self.pos + self.vel * (now - self.pos_us) / _US
        psi = self.psi + self.r * (now - self.head_us) / _US
        c, s = math.cos(psi), math.sin(psi)
        u, v = c * self.vel[0] + s * self.vel[1], -s * self.vel[0] + c * self.vel[1]
        return Measurement(eta=np.array([pos[0], pos[1], psi]), nu=np.array([u, v, self.r]))

    # --- outside -------------------------------------------------------------------------
    @property
    def true_eta(self) -> np.ndarray:
        """The boat's true pose now (the underlying plant's, not its sensors')."""
        return self.rig.true_eta

    eta_true = true_eta  # the name every plant with a truth of its own uses (sim records it)

    @property
    def command_log(self) -> np.ndarray:
        """(k, 4) rows t, u, v, r: the command this side sent for each period (the watchdog's
        included)."""
        return np.array(self.commands, float).reshape(-1, 4)

    @property
    def rig_log(self) -> np.ndarray:
        """(n, 10) rows, one per rig tick: t; the true x, y, psi; the command u, v, r the rig
        applied; the true u, v, r."""
        return np.array([[t, *eta, *cmd, *nu] for t, eta, cmd, nu in self.rig.log])

    def stats(self) -> dict:
        """Every count of the bus, as plain JSON values (``metrics.json``'s ``"bus"``); {} before
        the first ``reset``."""
        if not hasattr(self, "rig"):
            return {}
        rig, f = self.rig, self.faults
        assert rig.link is not None  # the lockstep rig of reset always has its link
        dropped = dict(self.link.dropped + rig.link.dropped)
        delayed = dict(self.link.delayed + rig.link.delayed)
        silenced = dict(self.link.silenced + rig.link.silenced)
        clipped = dict(self.codec.clipped + rig.codec.clipped)
        sent = {**self.sent, **dict(rig.sent)}
        received = {**dict(rig.received), **self.received}
        return {
            "interface": "virtual", "lockstep": True, "underlying_plant": self.underlying,
            "geodesy": self.frame.method, "origin": list(self.frame.origin),
            "origin_defaulted": self.frame.defaulted, "rounding": self.rounding,
            "faults": {"drop": f.drop, "delay_s": f.delay, "garbage": f.garbage,
                       "silent_after_s": f.silent_after, "silent": f.silent, "seed": int(f.seed)},
            "sent": {m: int(sent.get(m, 0)) for m in (*SETPOINT_MESSAGES, *STATE_MESSAGES)},
            "received": {m: int(received.get(m, 0)) for m in (*SETPOINT_MESSAGES, *STATE_MESSAGES)},
            "dropped": {k: int(v) for k, v in sorted(dropped.items())},
            "dropped_total": int(sum(dropped.values())),
            "delayed": {k: int(v) for k, v in sorted(delayed.items())},
            "delayed_total": int(sum(delayed.values())),
            "max_delay_s": max(self.link.max_delay_us, rig.link.max_delay_us) / _US,
            "in_flight_at_end": int(sum(v for k, v in (self.link.in_flight() + rig.link.in_flight()).items()
                                        if k != "garbage")),
            "silenced_total": int(sum(silenced.values())),
            "garbage_sent": int(self.garbage_sent + rig.garbage_sent),
            "garbage_ignored": int(self.garbage_received + rig.garbage_received),
            "clipped": {k: int(v) for k, v in sorted(clipped.items())},
            "stale_state_episodes": int(self.stale_episodes),
            "watchdog_stops": int(self.watchdog_stops),
            "rig_watchdog_stops": int(rig.watchdog_stops),
            "max_state_age_s": self.max_state_age_us / _US,
            "true_final": {"eta": [float(x) for x in rig.true_eta], "nu": [float(x) for x in rig.true_nu]},
            "stop": self.stop_report(),
            "stop_reason": self.stop_reason,
            "events": list(self.events),
            "underlying": (rig.driver.plant.stats() if callable(getattr(rig.driver.plant, "stats", None))
                           else {}),
        }

    def stop_report(self) -> dict | None:
        """The first watchdog stop (controller's or rig's), commanded against true: the limit
        (``stop_decel``), the ramp the commands follow, the largest commanded and true change
        per axis over each control period from the watchdog on (m/s^2, m/s^2, rad/s^2), and
        the true speed and yaw rate at the end. None when no stop happened."""
        starts = [e["t"] for e in self.events if e["event"] == "bus_watchdog"]
        if self.rig.first_stop_s is not None:
            starts.append(self.rig.first_stop_s)
        starts = sorted(starts)
        if not starts or len(self.rig.log) < 2:
            return None
        t0, dt = float(starts[0]), self.dt
        log = self.rig.log
        times = np.array([row[0] for row in log])
        grid = np.arange(t0, times[-1] + 1e-9, dt)
        if len(grid) < 2:
            return None
        idx = [int(np.argmin(np.abs(times - t))) for t in grid]
        true_nu = np.array([log[i][3] for i in idx], float)
        cmd = self.command_log
        cmd = cmd[cmd[:, 0] >= t0 - dt - 1e-9][:, 1:]
        commanded = np.abs(np.diff(cmd, axis=0)).max(axis=0) / dt if len(cmd) > 1 else np.zeros(3)
        true = np.abs(np.diff(true_nu, axis=0)).max(axis=0) / dt
        end = np.asarray(log[-1][3], float)
        return {"t_s": t0, "limit": list(self.stop_decel), "ramp": list(self.ramp_decel),
                "commanded_max": [float(x) for x in commanded], "true_max": [float(x) for x in true],
                "within_limit_commanded": bool(np.all(commanded <= np.array(self.stop_decel) * 1.01 + 0.005)),
                "within_limit_true": bool(np.all(true <= np.array(self.stop_decel) + 1e-9)),
                "true_speed_at_end_mps": float(np.hypot(end[0], end[1])),
                "true_yaw_rate_at_end_radps": float(end[2])}

    def close(self) -> None:
        """Stop the rig thread and shut both buses down (reset does it again itself)."""
        if self._thread is None:
            return
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.bus.shutdown()
        self.rig.bus.shutdown()
        self._thread = None

    def __del__(self):
        try:
            self.close()
        except Exception:  # noqa: BLE001 - __del__ must not raise (at exit the bus may be gone)
            pass


class BusOpenError(Exception):
    """A CAN interface that cannot be opened (one line)."""


def open_bus(interface: str, channel: str):
    """A python-can bus, or :class:`BusOpenError` with one line naming the interface."""
    import can

    try:
        return can.Bus(interface=interface, channel=channel)
    except (OSError, can.CanError, ValueError, ImportError, NotImplementedError) as exc:
        raise BusOpenError(f"cannot open the CAN interface: "
                           f"{str(exc).splitlines()[0] if str(exc) else type(exc).__name__}") from None


def run_rig(scenario, *, interface: str = "socketcan", channel: str = "can0", underlying: str = "auto",
            vessel=None, geodesy: str = "wgs84", duration: float | None = None, dt: float = 0.25,
            stop_decel=(0.4, 0.25, 0.15), log=print) -> dict:
    """The rig side alone on the wall clock (``autoberth rig``): the boat of ``scenario`` at its
    start pose, setpoints from the bus (docs/can.md), state frames at their NMEA rates, until
    ``duration`` s (None: until interrupted). No faults, no lockstep frames.

    Returns the rig's counts (frames sent, setpoint frames received, garbage ignored).

    Raises
    ------
    BusOpenError
        The interface cannot be opened.
    """
    proto = CanPlant(dt, scenario=scenario, geodesy=geodesy, underlying=underlying, vessel=vessel,
                     stop_decel=stop_decel)
    bus = open_bus(interface, channel)
    try:
        codec = Codec(proto.rounding)
        rig = Rig(proto._make_underlying(), proto.frame, codec, bus, link=None, garbage_rng=None,
                  garbage=0.0, period_us=proto.dt_us, stop_decel=proto.stop_decel,
                  watchdog_us=proto.watchdog_us + proto.dt_us)
        rig.reset(np.asarray(scenario.start, float))
        where = "Krossholmen's: the harbor has none" if proto.frame.defaulted else "the harbor's"
        log(f"rig: {scenario.name} on {interface} {channel}, {proto.underlying} plant, {rig.tick_us / 1000:g} ms "
            f"ticks, origin {proto.frame.origin[0]:.6f} N {proto.frame.origin[1]:.6f} E ({where}); "
            f"Ctrl-C stops")
        try:
            rig.run_realtime(duration)
        except KeyboardInterrupt:
            pass
        return {"sent": dict(rig.sent), "received": dict(rig.received),
                "garbage_ignored": rig.garbage_received, "watchdog_stops": rig.watchdog_stops}
    finally:
        bus.shutdown()


PLANTS.setdefault(CanPlant.name, CanPlant)  # plants.py cannot import this module (it imports plants)
