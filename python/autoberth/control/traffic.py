"""The supervisor's traffic rules (``MpcConfig.give_way``, a dynamic boat): give way to a vessel
crossing the path ahead (:class:`GiveWay`), and move over for one on the boat's line
(:class:`KeepClear`)."""
from __future__ import annotations

import math

import numpy as np
from shapely.geometry import LineString

from .. import geometry
from ..scenario import Scenario, Traffic
from .config import SupervisorConfig
from .rules import Note, wrap
from .situation import Situation

__all__ = ["GiveWay", "KeepClear", "stop_short"]


def stop_short(tracker, s: float, eta_f: np.ndarray, nu_ref: np.ndarray, s_stop: float,
               decel: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Stop short of a crossing vessel's zone at arc length ``s_stop`` (the boat at ``s``): the
    target no farther, the reference and the surge ahead braking to it at ``decel`` m/s^2
    (backing and crabbing stay free: the boat may dodge). Returns the target, the reference and
    the surge bound (m/s)."""
    if tracker.project(eta_f[:2], s_hint=s) > s_stop:
        eta_f = np.array([*tracker.point_at(s_stop), eta_f[2]])
    surge_max = math.sqrt(2.0 * decel * max(s_stop - s, 0.0))
    nu_ref = np.array([float(np.clip(nu_ref[0], -surge_max, surge_max)), nu_ref[1], nu_ref[2]])
    return eta_f, nu_ref, surge_max


class GiveWay:
    """Stop short of a vessel crossing the path ahead, and wait for it to pass.

    Every vessel under way whose track crosses the path ahead (at least
    ``SupervisorConfig.give_way_crossing`` off the path's direction where they meet) is swept
    along its track as the MPC sees it (``vessel_axes``: its ellipse inflated by the hull
    padding and the traffic margin). A path point is in conflict when the boat, going on at
    cruise speed or at its speed now, would be there, give or take the time its reference
    points take to pass and ``traffic_lag``, while the vessel covers it. With a conflict ahead
    the boat is to stop with the bow's reference point ``give_way_short`` m short of the first
    point the vessel will still cover (:func:`stop_short`). A yield is not begun when the boat
    is already too close to stop there, and none is made once the boat is inside the vessel's
    zone: the MPC dodges.
    """

    def __init__(self, scenario: Scenario, config, cfg: SupervisorConfig, vessel_axes, note: Note):
        self.scenario, self.config, self.cfg = scenario, config, cfg
        self.vessel_axes, self.note = vessel_axes, note
        self.giving_way: str | None = None  # the vessel given way to

    def stop_at(self, sit: Situation, tracker, s: float) -> float | None:
        """m along the path where the boat stops short of a crossing vessel's zone, or None."""
        best, who = None, None
        moving = [(i, sit.traffic[i]) for i in sit.moving]
        ss = np.arange(s, min(s + self.cfg.give_way_lookahead, tracker.length), self.cfg.give_way_step)
        if moving and len(ss) >= 2:
            pts = tracker.point_at(ss)
            speed_now = float(np.hypot(*sit.nu[:2]))
            for i, t in moving:
                name = t.name or f"vessel {i}"
                stop = self._short_of(t, name, s, ss, pts, speed_now)
                if stop is not None and (best is None or stop < best):
                    best, who = stop, name
        if who != self.giving_way:
            self.note(sit.t, "give_way", f"{who} crosses the path ahead: stop short of it and let it pass"
                      if who is not None else "the way ahead is clear")
            self.giving_way = who
        return best

    def _short_of(self, t: Traffic, name: str, s: float, ss, pts, speed_now: float) -> float | None:
        """m along the path where the boat stops for vessel ``t``, or None; ``pts`` are the
        path's points at arc lengths ``ss`` ahead."""
        cfg, own, v = self.config, self.cfg, self.scenario.vessel
        t0, t1, covered = geometry.ellipse_crossing_times(pts, t.center, t.velocity,
                                                          self.vessel_axes(t), t.heading)
        ahead = covered & (t1 > 0.0)  # points it covers now or will
        if not np.any(ahead):
            return None
        k0 = int(np.argmax(ahead))
        d = pts[k0 + 1] - pts[k0] if k0 + 1 < len(pts) else pts[k0] - pts[k0 - 1]
        crossing = abs(math.sin(math.atan2(t.velocity[1], t.velocity[0]) - math.atan2(d[1], d[0])))
        if crossing < math.sin(own.give_way_crossing) or k0 == 0:
            return None  # along the path (overtaking, oncoming), or in its zone already: the MPC dodges
        fast = max(v.cruise_speed, speed_now, 1e-3)
        slow = max(min(speed_now, v.cruise_speed), own.give_way_min_speed)
        slack = (v.length / 3) / fast + cfg.traffic_lag  # L/3: the MPC's bow and stern points
        if not np.any(ahead & (t0 <= (ss - s) / slow + slack) & (t1 >= (ss - s) / fast - slack)):
            return None  # the boat passes ahead of it, or behind
        room = float(ss[k0] - s) - (v.length / 3 + own.give_way_short)  # the bow's point short of it
        brake = 2.0 * own.give_way_decel_share * cfg.stop_decel[0]
        if name != self.giving_way and speed_now ** 2 > brake * max(room, 0.0):
            return None  # too close to stop short of it: pass on (a yield goes on)
        return s + max(room, 0.0)


class KeepClear:
    """m to the left of the path that the boat moves over to let a vessel on its line by.

    Two kinds of vessel under way along the path, whose zone as the MPC sees it
    (``vessel_axes``: inflated by the hull padding and the traffic margin) covers the boat's
    line: one overtaking (:meth:`overtaker`) and one coming head-on (:meth:`oncoming`). The boat
    moves to the side away from it (from one dead ahead to starboard, as COLREG rule 14 asks)
    until its line is outside that zone, as far as the free water allows (for a head-on vessel
    the other way if the water allows only that, and not at all if it allows neither move in
    full, :meth:`move_over`), and keeps there until the zone is past. The MPC sees a vessel only
    within its horizon, and a lagging boat that dodges at the last moment at speed asks for
    sway and yaw together, which the drives cannot give; moving over early asks for neither.
    """

    def __init__(self, scenario: Scenario, config, cfg: SupervisorConfig, vessel_axes, note: Note,
                 lookahead: float):
        self.scenario, self.config, self.cfg = scenario, config, cfg
        self.vessel_axes, self.note, self.lookahead = vessel_axes, note, lookahead
        self.keeping_clear: str | None = None  # the vessel moved over for

    def offset(self, sit: Situation, tracker, s: float, transit_left: float) -> float:
        """This step's lane (m to the left); ``transit_left``: m of transit left ahead."""
        n = tracker.normal_at(s)
        frame = (tracker.point_at(s), np.array([n[1], -n[0]]), n)  # the point, along, to the left
        u_now, best, who, kind = float(sit.nu[0]), 0.0, None, ""

        def straight(dist: float) -> bool:
            return self.straight_ahead(tracker, s, dist, transit_left)

        for i, t in enumerate(sit.traffic):
            name = t.name or f"vessel {i}"
            held = name == self.keeping_clear
            for how, wants, whole in (("overtakes", self.overtaker(t, frame, u_now, held), False),
                                      ("comes head-on", self.oncoming(t, frame, u_now, held, straight), True)):
                got = self.move_over(wants, whole, sit.free, tracker, s)
                if abs(got) > abs(best):
                    best, who, kind = got, name, how
        if (who is None) != (self.keeping_clear is None):
            self.note(sit.t, "keep_clear", f"{who} {kind}: move over {abs(best):.1f} m to "
                                           f"{'port' if best > 0 else 'starboard'}" if who is not None
                      else "the vessel on the line is past: back on the path")
        self.keeping_clear = who
        return best

    def overtaker(self, t: Traffic, frame, u_now: float, held: bool = False) -> tuple[float, ...]:
        """(m to the left that takes the boat's line out of vessel ``t``'s zone,) when ``t``
        overtakes, else (); ``frame`` is the path's point at the boat and its direction and left
        normal; ``held``: the boat keeps clear of ``t`` already."""
        here, e, n = frame
        speed, along = math.hypot(*t.velocity), float(np.dot(t.velocity, e))
        closing = along - max(u_now, 0.0)
        if (speed < self.config.stopped_speed or along < math.cos(self.cfg.give_way_crossing) * speed
                or closing <= self.cfg.keep_clear_closing):
            return ()  # stopped, crossing, or not gaining on the boat
        a, b = self.vessel_axes(t)
        rel = np.asarray(t.center, float) - here
        x, y = float(rel @ e), float(rel @ n)
        half = self.scenario.vessel.length / 2
        if x - a > half or -x - a - half > closing * self.cfg.keep_clear_time or abs(y) >= b:
            return ()  # its zone is past the bow, far astern, or clear of the boat's line
        return ((-1.0 if y > 0 else 1.0) * (b - abs(y)),)

    def oncoming(self, t: Traffic, frame, u_now: float, held: bool, straight) -> tuple[float, ...]:
        """The two moves (m to the left) that take the boat's line out of the band vessel
        ``t``'s zone sweeps across it while passing the hull, the smaller first (starboard
        unless port is ``head_on_starboard`` less, as COLREG rule 14 asks), when ``t`` comes
        head-on, else (): its track within ``give_way_crossing`` of the path's reverse, its zone
        ahead of the stern, meeting the bow within ``keep_clear_time`` s on a straight stretch
        of the transit (``straight(m)``, :meth:`straight_ahead`), and the band across the boat's
        line. The band: the zone's offset from the line where it meets the bow and where it
        leaves the stern, on its track, widened by its half-width. Once ``held``, only the vessel
        passing the stern or clearing the line ends it."""
        here, e, n = frame
        speed, along = math.hypot(*t.velocity), float(np.dot(t.velocity, e))
        closing = max(u_now, 0.0) - along
        if (speed < self.config.stopped_speed or -along < math.cos(self.cfg.give_way_crossing) * speed
                or closing <= self.cfg.keep_clear_closing):
            return ()  # stopped, crossing, going the boat's way, or not closing
        a, b = self.vessel_axes(t)
        rel = np.asarray(t.center, float) - here
        x, y = float(rel @ e), float(rel @ n)
        half = self.scenario.vessel.length / 2
        t_in, t_out = max((x - a - half) / closing, 0.0), (x + a + half) / closing
        if t_out < 0.0 or not held and (t_in > self.cfg.keep_clear_time or not straight(x + a)):
            return ()  # its zone is past the stern, far ahead, or beyond a bend of the path
        drift = float(np.dot(t.velocity, n))
        lo, hi = sorted((y + drift * t_in, y + drift * t_out))
        if lo - b >= 0.0 or hi + b <= 0.0:
            return ()  # its zone passes clear of the boat's line
        starboard, port = lo - b, hi + b  # starboard unless port is the smaller move by 1 m
        return (starboard, port) if -starboard <= port + self.cfg.head_on_starboard else (port, starboard)

    def straight_ahead(self, tracker, s: float, dist: float, transit_left: float) -> bool:
        """Whether the path runs straight (within ``head_on_bend`` of its heading at ``s``) for
        ``dist`` m ahead, all of it in transit (``transit_left`` m): the lane of
        :meth:`oncoming` is a straight line, and a vessel beyond a bend, or where the boat turns
        to its berth, is met on another heading, if at all."""
        if dist > transit_left:
            return False
        h0, step = tracker.heading_at(s), self.cfg.head_on_step
        return all(abs(wrap(tracker.heading_at(min(s + d, tracker.length)) - h0)) <= self.cfg.head_on_bend
                   for d in np.arange(0.0, max(dist, 0.0) + step, step))

    def move_over(self, wants: tuple[float, ...], whole: bool, free, tracker, s: float) -> float:
        """The first of ``wants`` (m to the left) that the free water allows in full; else, with
        ``whole``, none (0: a part of the move leaves the line in the vessel's zone, and the MPC
        dodges anyway), without, the allowed part of the one that leaves the least undone."""
        best, short = 0.0, math.inf
        for want in wants:
            got = self.free_offset(want, free, tracker, s)
            if got == want:
                return got
            if not whole and abs(want - got) < short:
                best, short = got, abs(want - got)
        return best

    def free_offset(self, want: float, free, tracker, s: float) -> float:
        """The largest part of ``want`` (m to the left) for which the path window ahead, moved
        over, stays in the ``free`` water (bisection); ``want`` when there is no map."""
        if free is None:
            return want
        points = self.cfg.lane_window_points

        def fits(o: float) -> bool:
            return bool(free.covers(LineString(tracker.window(s, points, self.lookahead / (points - 1), o))))

        if fits(want):
            return want
        lo, hi = 0.0, 1.0
        for _ in range(self.cfg.lane_bisections):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if fits(mid * want) else (lo, mid)
        return lo * want
