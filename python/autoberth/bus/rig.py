"""The rig side of the CAN link, and the bus faults.

:class:`Rig` stands for the thesis's twin EVC installation rig: it receives the Table 3.1
setpoints, drives an underlying plant (the dynamic plant, or the kinematic one) and sends the
boat's state in NMEA 2000 frames at their own rates. In a simulation it runs in its own thread
in lockstep with the controller's simulated time (:meth:`Rig.run_lockstep`, docs/can.md); on a
real bus it runs on the wall clock (:meth:`Rig.run_realtime`, ``autoberth rig``).

:class:`BusFaults` are decided where a frame is received (:class:`Link`), by a seeded random
generator consumed in the order frames arrive, in simulated time: a run depends on its seed,
never on thread scheduling.
"""
from __future__ import annotations

import heapq
import math
import time
from collections import Counter
from dataclasses import dataclass

import numpy as np

from ..plants import Setpoint
from .codec import SETPOINT_MESSAGES, STATE_MESSAGES, STATE_PERIOD_S, Codec, setpoint_part, state_values

__all__ = ["BusFaults", "Link", "MAX_DELAY_S", "PlantDriver", "Rig", "garbage_frame", "ramp_to_zero"]

#: the largest frame delay a BusFaults accepts (s)
MAX_DELAY_S = 0.2
#: bus resolution of surge, sway (m/s) and yaw rate (rad/s) in the setpoint frames
COMMAND_LSB = (1e-3, 1e-3, 1e-4)
_US = 1_000_000


@dataclass(frozen=True)
class BusFaults:
    """What goes wrong on the bus (all in simulated time, all decided by ``seed``).

    Parameters
    ----------
    drop : probability that a frame is lost, each frame independently.
    delay : s, the largest extra latency: each frame is delayed by a uniform random time in
        [0, delay] (at most :data:`MAX_DELAY_S`); frames may then arrive out of order.
    garbage : probability that a random frame (random identifier, length and bytes) follows each
        frame a side sends; receivers count and ignore it.
    silent_after : s; from then on the bus carries nothing to the controller (``silent="state"``:
        the rig's transmitter falls silent) or nothing at all (``silent="all"``).
    seed : the seed of every random decision.
    """

    drop: float = 0.0
    delay: float = 0.0
    garbage: float = 0.0
    silent_after: float | None = None
    silent: str = "state"
    seed: int = 0

    def __post_init__(self) -> None:
        for key in ("drop", "garbage"):
            p = getattr(self, key)
            if not (isinstance(p, (int, float)) and math.isfinite(p) and 0.0 <= p <= 1.0):
                raise ValueError(f"bus {key} must be a probability in [0, 1], got {p!r}")
        if not (isinstance(self.delay, (int, float)) and math.isfinite(self.delay)
                and 0.0 <= self.delay <= MAX_DELAY_S):
            raise ValueError(f"bus delay must be in [0, {MAX_DELAY_S:g}] s, got {self.delay!r}")
        if self.silent_after is not None and not (
                isinstance(self.silent_after, (int, float)) and math.isfinite(self.silent_after)
                and self.silent_after >= 0):
            raise ValueError(f"bus silent_after must be a time >= 0 s, got {self.silent_after!r}")
        if self.silent not in ("state", "all"):
            raise ValueError(f"bus silent must be 'state' or 'all', got {self.silent!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ValueError(f"bus seed must be an integer >= 0, got {self.seed!r}")

    @property
    def none(self) -> bool:
        return self.drop == 0 and self.delay == 0 and self.garbage == 0 and self.silent_after is None


class Link:
    """One direction of the bus as its receiver sees it: drops, delays, silence.

    ``arrive(frame, t_us)`` takes a frame the bus delivered at simulated time ``t_us``;
    ``release(t_us)`` returns the frames due by then, in order of due time (then arrival).
    Every frame draws the same two random numbers, dropped or not, so the stream of decisions
    depends only on the seed and the order of frames.
    """

    def __init__(self, faults: BusFaults, rng: np.random.Generator, silenced: bool, codec: Codec):
        self.faults, self.rng, self.codec = faults, rng, codec
        self.silent_us = (None if faults.silent_after is None or not silenced
                          else int(round(faults.silent_after * _US)))
        self.dropped: Counter[str] = Counter()  # per message name
        self.delayed: Counter[str] = Counter()
        self.silenced: Counter[str] = Counter()
        self.max_delay_us = 0
        self._queue: list = []
        self._seq = 0

    def name(self, frame) -> str:
        msg = self.codec._by_id.get(frame.arbitration_id)
        return msg.name if msg is not None and frame.is_extended_id else "garbage"

    def arrive(self, frame, t_us: int) -> None:
        u, lat = self.rng.random(), self.rng.random()
        name = self.name(frame)
        if self.silent_us is not None and t_us >= self.silent_us:
            self.silenced[name] += 1
            return
        if u < self.faults.drop:
            self.dropped[name] += 1
            return
        delay_us = int(round(lat * self.faults.delay * _US))
        if delay_us > 0:
            self.delayed[name] += 1
            self.max_delay_us = max(self.max_delay_us, delay_us)
        heapq.heappush(self._queue, (t_us + delay_us, self._seq, frame))
        self._seq += 1

    def in_flight(self) -> Counter:
        """Frames delayed past now, not yet released, per message."""
        return Counter(self.name(frame) for _, _, frame in self._queue)

    def release(self, t_us: int) -> list:
        """[(due time in us, frame)] due at or before ``t_us``."""
        out = []
        while self._queue and self._queue[0][0] <= t_us:
            due, _, frame = heapq.heappop(self._queue)
            out.append((due, frame))
        return out


def garbage_frame(rng: np.random.Generator, known_ids: frozenset):
    """A random frame: 11- or 29-bit identifier (none of ``known_ids``), 0-8 random bytes."""
    import can

    extended = bool(rng.integers(2))
    while True:
        ident = int(rng.integers(1 << 29 if extended else 1 << 11))
        if not (extended and ident in known_ids):
            break
    data = bytes(rng.integers(256, size=int(rng.integers(9))).astype(np.uint8))
    return can.Message(arbitration_id=ident, is_extended_id=extended, data=data)


def ramp_to_zero(nu, decel, dt: float) -> np.ndarray:
    """One step of a controlled stop on the bus grid: each of surge, sway, yaw rate moves
    towards zero by at most ``decel * dt``, in whole bus steps (:data:`COMMAND_LSB`), so that
    the decoded commands never change faster than ``decel`` either."""
    out = np.zeros(3)
    for i, (x, a, lsb) in enumerate(zip(np.asarray(nu, float), decel, COMMAND_LSB)):
        raw = round(x / lsb)
        step = math.floor(a * dt / lsb + 1e-9)
        out[i] = math.copysign(max(abs(raw) - step, 0), raw) * lsb
    return out


class PlantDriver:
    """How the rig drives its underlying plant, one rig tick at a time.

    A plant with the bus hook (``substep``, ``measure``, ``eta_true``: the dynamic plant) runs at
    its own rig rate (``tick_rate``) and reports what its sensors measure; any other
    :class:`~autoberth.plants.Plant` is stepped by ``step(nu, setpoint)`` with its own ``dt`` as
    the tick.
    """

    def __init__(self, plant):
        self.plant = plant
        self.hooked = callable(getattr(plant, "substep", None)) and callable(getattr(plant, "measure", None))
        self.tick_us = int(round(_US / plant.tick_rate)) if self.hooked else int(round(plant.dt * _US))
        self._setpoint = None

    def reset(self, eta):
        meas = self.plant.reset(np.asarray(eta, float))
        self._setpoint = None
        return meas.eta.copy(), meas.nu.copy()

    def tick(self, nu, setpoint, new: bool):
        """One tick with the command ``nu``; ``setpoint`` is the Table 3.1 setpoint in force
        (``new`` when it changed this tick). Returns the measured (eta, nu)."""
        if not self.hooked:
            meas = self.plant.step(nu, setpoint)
            return meas.eta.copy(), meas.nu.copy()
        self.plant.substep(setpoint if new else None)
        meas = self.plant.measure()
        return np.array(meas.eta, float), np.array(meas.nu, float)

    @property
    def truth(self) -> tuple[np.ndarray, np.ndarray] | None:
        """The plant's true (eta, nu), when it tells them apart from its measurement."""
        eta, nu = getattr(self.plant, "eta_true", None), getattr(self.plant, "nu_true", None)
        return None if eta is None or nu is None else (np.array(eta, float), np.array(nu, float))


class Rig:
    """The EVC rig: setpoints in, plant driven every tick, NMEA 2000 state frames out.

    Parameters
    ----------
    plant : the underlying :class:`autoberth.plants.Plant` (see :class:`PlantDriver`).
    frame : the :class:`autoberth.bus.geodesy.LocalFrame` of the harbor.
    codec : a :class:`autoberth.bus.codec.Codec` (the rig's own: its clip counts are the rig's).
    bus : a python-can bus.
    link : the :class:`Link` of frames from the controller (None on a real bus: no faults).
    garbage_rng : draws the garbage frames this side sends (None: no garbage).
    period_us : the control period (us): the rig's own controlled stop steps once per period.
    stop_decel : m/s^2, m/s^2, rad/s^2 of the rig's own controlled stop when setpoints stop
        coming (older than ``watchdog_us``).
    """

    def __init__(self, plant, frame, codec: Codec, bus, *, link: Link | None, garbage_rng,
                 garbage: float, period_us: int, stop_decel, watchdog_us: int):
        self.driver = PlantDriver(plant)
        self.frame, self.codec, self.bus, self.link = frame, codec, bus, link
        self.garbage_rng, self.garbage = garbage_rng, float(garbage)
        self.tick_us, self.period_us = self.driver.tick_us, int(period_us)
        self.stop_decel, self.watchdog_us = tuple(stop_decel), int(watchdog_us)
        self.sent: Counter[str] = Counter()  # per message name
        self.received: Counter[str] = Counter()
        self.garbage_sent, self.garbage_received = 0, 0
        self.watchdog_stops = 0
        self.first_stop_s: float | None = None  # when the rig's own watchdog first stopped the boat
        self.error: BaseException | None = None
        self.log: list[tuple] = []  # (t, true eta, command, true nu) per tick

    # --- state ------------------------------------------------------------------------------
    def reset(self, eta) -> None:
        self.eta, self.nu = self.driver.reset(eta)
        self.t_us, self.samples = 0, 0
        self.values: dict[str, float] = {}
        self.have: set[str] = set()
        self.cmd_us: int | None = None  # when the last command (SetPoint0Motion) came in
        self.nu_cmd, self.setpoint, self._new = np.zeros(3), Setpoint.hold(self.eta), True
        self.stopping, self._stop_next_us = False, 0
        self._next_due = dict.fromkeys(STATE_MESSAGES, 0)
        self.log = [(0.0, self.true_eta, self.nu_cmd.copy(), self.true_nu)]

    @property
    def true_eta(self) -> np.ndarray:
        truth = self.driver.truth
        return self.eta.copy() if truth is None else truth[0]

    @property
    def true_nu(self) -> np.ndarray:
        truth = self.driver.truth
        return self.nu.copy() if truth is None else truth[1]

    def take(self, frame) -> None:
        """A frame that reached the rig (after the link's faults)."""
        decoded = self.codec.decode(frame)
        if decoded is None or decoded[0] not in SETPOINT_MESSAGES:
            self.garbage_received += decoded is None
            return
        name, values = decoded
        self.received[name] += 1
        self.values.update(values)
        self.have.add(name)
        self._new = True
        if name == "SetPoint0Motion":
            self.cmd_us = self.t_us

    def _command(self) -> None:
        """The command and setpoint in force this tick: the latest setpoints, or the rig's own
        controlled stop once they are older than the watchdog allows."""
        fresh = self.cmd_us is not None and self.t_us - self.cmd_us <= self.watchdog_us
        if fresh and len(self.have) == len(SETPOINT_MESSAGES):
            self.stopping = False
            if self._new:
                eta0, nu0 = setpoint_part(self.values, 0, self.frame, self.eta[2])
                eta1, nu1 = setpoint_part(self.values, 1, self.frame, eta0[2])
                self.nu_cmd, self.setpoint = nu0, Setpoint(eta0=eta0, nu0=nu0, eta1=eta1, nu1=nu1)
            return
        if self.cmd_us is None or fresh:  # not every setpoint frame received yet: hold
            return
        if not self.stopping:  # setpoints stopped coming
            self.stopping, self._stop_next_us = True, self.t_us
            self.watchdog_stops += 1
            if self.first_stop_s is None:
                self.first_stop_s = self.t_us / _US
        if self.t_us >= self._stop_next_us:  # one step of the stop per control period
            self._stop_next_us += self.period_us
            nu = ramp_to_zero(self.nu_cmd, self.stop_decel, self.period_us / _US)
            c, s = math.cos(self.eta[2]), math.sin(self.eta[2])
            dt = self.period_us / _US
            eta1 = self.eta + dt * np.array([c * nu[0] - s * nu[1], s * nu[0] + c * nu[1], nu[2]])
            self.nu_cmd, self.setpoint, self._new = nu, Setpoint(self.eta.copy(), nu, eta1, nu), True

    def tick(self) -> None:
        """Apply the setpoints due now, drive the plant one tick, send the state frames due."""
        if self.link is not None:
            for _, frame in self.link.release(self.t_us):
                self.take(frame)
        self._command()
        self.eta, self.nu = self.driver.tick(self.nu_cmd, self.setpoint, self._new)
        self._new = False
        self.t_us += self.tick_us
        self.log.append((self.t_us / _US, self.true_eta, self.nu_cmd.copy(), self.true_nu))
        self.send_state()

    def send_state(self) -> None:
        """The state frames due at the rig's clock (each at its NMEA interval)."""
        due = [m for m in STATE_MESSAGES if self.t_us >= self._next_due[m]]
        if not due:
            return
        values = state_values(self.eta, self.nu, self.frame, self.samples)
        self.samples += 1
        for name in due:
            period = int(round(STATE_PERIOD_S[name] * _US))
            while self._next_due[name] <= self.t_us:
                self._next_due[name] += period
            self.send(self.codec.encode(name, values[name]), name)

    def send(self, frame, name: str) -> None:
        self.bus.send(frame)
        self.sent[name] += 1
        if self.garbage_rng is not None and self.garbage_rng.random() < self.garbage:
            self.bus.send(garbage_frame(self.garbage_rng, self.codec.frame_ids))
            self.garbage_sent += 1

    # --- lockstep (simulation) -----------------------------------------------------------
    def clock(self, done: bool) -> None:
        self.bus.send(self.codec.encode("SimClock", {"SimTimeUs": self.t_us, "Done": int(done)}))

    def run_lockstep(self, stop, poll_s: float = 0.2) -> None:
        """Thread body: the state at t = 0, then for every ``SimSync`` (step k) ticks until the
        rig's clock reaches (k + 1) periods, each tick followed by a ``SimClock`` frame. Frames
        before a ``SimSync`` arrived at the rig's current simulated time. Ends when ``stop`` (a
        threading.Event) is set."""
        try:
            self.send_state()
            self.clock(done=True)
            while not stop.is_set():
                frame = self.bus.recv(timeout=poll_s)
                if frame is None:
                    continue
                decoded = self.codec.decode(frame)
                if decoded is not None and decoded[0] == "SimSync":
                    end = (int(decoded[1]["Step"]) + 1) * int(decoded[1]["PeriodUs"])
                    while self.t_us < end:
                        self.tick()
                        self.clock(done=self.t_us >= end)
                elif self.link is not None:
                    self.link.arrive(frame, self.t_us)
                else:
                    self.take(frame)
        except BaseException as exc:  # noqa: BLE001 - reported by the controller side, never lost
            self.error = exc

    # --- wall clock (hardware) -----------------------------------------------------------
    def run_realtime(self, duration: float | None = None, clock=time.monotonic) -> int:
        """Run on the wall clock against a real bus until ``duration`` s (None: until
        interrupted). Returns the number of ticks."""
        start, n = clock(), 0
        self.send_state()
        while duration is None or n * self.tick_us < duration * _US:
            deadline = start + (n + 1) * self.tick_us / _US
            while (left := deadline - clock()) > 0:
                frame = self.bus.recv(timeout=left)
                if frame is not None:
                    self.take(frame)
            self.tick()
            n += 1
        return n
