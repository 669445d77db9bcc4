"""The boat in the water: Fossen's 3-DOF model, its drives, their allocation, wind and current.

    M nu_r_dot + C_RB(nu_r) nu_r + C_A(nu_r) nu_r + D(nu_r) nu_r = tau + tau_wind,  nu_r = nu - nu_c

nu = (u, v, r) is the body velocity over ground (x forward, y to port, r counter-clockwise, as
the MPC's kinematics), eta = (x, y, psi) the pose in the map frame. The current is constant in
the map frame, so in the body frame nu_c = R(psi)^T (V_x, V_y, 0) and nu_c_dot = (r v_c, -r u_c, 0):
nu_dot = nu_r_dot + nu_c_dot. Every term is in the relative velocity: for such a current
M_RB nu_dot + C_RB(nu) nu = M_RB nu_r_dot + C_RB(nu_r) nu_r (Fossen 2021, ch. 10); C_RB on the
velocity over ground beside M nu_r_dot would add a false force m r V_c across the current
whenever the boat turns. M = M_RB + M_A (diagonal: the centre of gravity is the body origin),
C_RB(nu_r) nu_r = (-m v_r r, m u_r r, 0), C_A(nu_r) nu_r = (Y_vdot v_r r, -X_udot u_r r,
(X_udot - Y_vdot) u_r v_r), D(nu_r) nu_r = (X_u u_r + X_uu |u_r| u_r, Y_v v_r + Y_vv |v_r| v_r,
N_r r + N_rrr r^3).

- :class:`Hull`: the equations above, RK4 over any step length.
- :class:`Drive`, :class:`Thruster`: one steerable drive (gear, shift delay through neutral, least
  thrust in gear, thrust lag and rate, steering angle limit and rate) and the bow thruster.
- :class:`Allocation`: demanded (X, Y, N) -> each drive's thrust vector and the thruster's force,
  on the extended thrust configuration: the cheapest (L1) solution within what each drive can do
  (its steering cone and thrust range), saturated heading first.
- :class:`Boat`: hull + actuators + wind (Blendermann, NORSOK gusts) + current, advanced by
  :meth:`Boat.advance` over any interval with the actuator commands held.

Everything here is plain Python floats on purpose: the boat is stepped at 50 Hz for every 0.25 s
control step, and small numpy arrays would cost more than the arithmetic.
"""
from __future__ import annotations

import math

import numpy as np

from .vessel_model import VesselModel
from .weather import Gusts, blendermann, wind_world

__all__ = ["Allocation", "Boat", "Drive", "Hull", "Thruster"]


class Hull:
    """The rigid body with added mass and damping of one :class:`VesselModel`."""

    def __init__(self, vessel: VesselModel):
        h, a, d = vessel.hull, vessel.added_mass, vessel.damping
        self.m, self.xud, self.yvd = h.mass, a.X_udot, a.Y_vdot
        self.m11, self.m22, self.m33 = h.mass - a.X_udot, h.mass - a.Y_vdot, h.yaw_inertia - a.N_rdot
        self.d = (d.X_u, d.Y_v, d.N_r, d.X_uu, d.Y_vv, d.N_rrr)

    def damping(self, u: float, v: float, r: float) -> tuple[float, float, float]:
        """D(nu_r) nu_r (N, N, N m) at the relative velocity (u, v, r)."""
        xu, yv, nr, xuu, yvv, nrrr = self.d
        return xu * u + xuu * abs(u) * u, yv * v + yvv * abs(v) * v, nr * r + nrrr * r * r * r

    def coriolis(self, u: float, v: float, r: float) -> tuple[float, float, float]:
        """C_RB(nu_r) nu_r + C_A(nu_r) nu_r (N, N, N m) at the relative velocity (u, v, r)."""
        m = self.m  # term by term: in still water the same floating-point sums as C_RB(nu) nu + C_A(nu_r) nu_r
        return (-m * v * r + self.yvd * v * r, m * u * r - self.xud * u * r,
                (self.xud - self.yvd) * u * v)

    def derivative(self, s, tau, current):
        """d/dt of the state s = (x, y, psi, u, v, r) under the force tau = (X, Y, N) (body frame)
        and the world-frame current (V_x, V_y): M nu_r_dot from the forces at nu_r, plus
        nu_c_dot = (r v_c, -r u_c, 0) (nu_c turns with the boat) for nu_dot."""
        _, _, psi, u, v, r = s
        c, sn = math.cos(psi), math.sin(psi)
        uc, vc = c * current[0] + sn * current[1], -sn * current[0] + c * current[1]
        ur, vr = u - uc, v - vc
        du, dv, dr = self.damping(ur, vr, r)
        cu, cv, cr = self.coriolis(ur, vr, r)
        return (c * u - sn * v, sn * u + c * v, r,
                (tau[0] - cu - du) / self.m11 + r * vc,
                (tau[1] - cv - dv) / self.m22 - r * uc,
                (tau[2] - cr - dr) / self.m33)

    def rk4(self, s, tau, current, h: float):
        """One RK4 step of length h (s) with tau and the current held."""
        f = self.derivative
        k1 = f(s, tau, current)
        k2 = f(tuple(x + 0.5 * h * k for x, k in zip(s, k1)), tau, current)
        k3 = f(tuple(x + 0.5 * h * k for x, k in zip(s, k2)), tau, current)
        k4 = f(tuple(x + h * k for x, k in zip(s, k3)), tau, current)
        return tuple(x + h / 6.0 * (a + 2.0 * b + 2.0 * c + d) for x, a, b, c, d in zip(s, k1, k2, k3, k4))


class Drive:
    """One steerable drive at (x, y): gear -1 / 0 / +1, thrust magnitude (N), steering angle (rad).

    A command is a gear and a thrust in that gear and an angle. Changing gear goes through
    neutral: the engine holds the shift until the thrust is below ``shift_max_thrust`` (the
    1000 rpm rule), the clutch opens (no thrust) and the new gear engages ``shift_delay`` s later
    at the least thrust in gear. In gear the thrust follows its command with a first-order lag
    and a rate limit, within [least thrust, most thrust] of that gear (astern both scale by
    ``reverse_ratio``); the angle follows with a rate limit within +-``max_angle``.
    """

    def __init__(self, vessel: VesselModel, y: float):
        d = vessel.drives
        self.spec, self.x, self.y = d, d.x, y
        self.reset()

    def reset(self) -> None:
        """Neutral, straight, at rest."""
        self.gear, self.thrust, self.angle, self.shift_timer = 0, 0.0, 0.0, 0.0
        self.cmd_gear, self.cmd_thrust, self.cmd_angle = 0, 0.0, 0.0
        self.shifts = 0

    def limits(self, gear: int) -> tuple[float, float]:
        """(least, most) thrust in ``gear`` (N)."""
        d = self.spec
        k = 1.0 if gear > 0 else d.reverse_ratio
        return k * d.min_thrust, k * d.max_thrust

    def command(self, gear: int, thrust: float, angle: float) -> None:
        d = self.spec
        self.cmd_gear = gear
        self.cmd_angle = min(d.max_angle, max(-d.max_angle, angle))
        lo, hi = self.limits(gear) if gear else (0.0, 0.0)
        self.cmd_thrust = min(hi, max(lo, thrust))

    def advance(self, h: float) -> None:
        d = self.spec
        step = d.angle_rate * h
        self.angle += min(step, max(-step, self.cmd_angle - self.angle))
        if self.cmd_gear != self.gear:
            if self.gear != 0:  # come down to shift speed, then open the clutch
                if self.thrust > d.shift_max_thrust:
                    self._follow(0.0, h)
                else:
                    self.gear, self.thrust, self.shift_timer = 0, 0.0, 0.0
                return
            self.shift_timer += h  # in neutral, engaging
            if self.shift_timer >= d.shift_delay - 1e-9:
                self.gear, self.shift_timer, self.shifts = self.cmd_gear, 0.0, self.shifts + 1
                self.thrust = self.limits(self.gear)[0]
            return
        self.shift_timer = 0.0
        if self.gear != 0:
            self._follow(self.cmd_thrust, h)

    def _follow(self, target: float, h: float) -> None:
        d = self.spec
        lo = self.limits(self.gear)[0]
        change = (target - self.thrust) * (1.0 - math.exp(-h / d.time_constant))
        rate = d.thrust_rate * h
        self.thrust = max(lo, self.thrust + min(rate, max(-rate, change)))

    def force(self) -> tuple[float, float]:
        """Body-frame (Fx, Fy) the drive produces now (N)."""
        f = self.gear * self.thrust
        return f * math.cos(self.angle), f * math.sin(self.angle)


class Thruster:
    """The bow thruster: a sideways force with a first-order lag, within +-max_thrust."""

    def __init__(self, vessel: VesselModel):
        b = vessel.bow_thruster
        assert b is not None  # built only for a vessel that has one (Boat)
        self.x, self.max, self.tc = b.x, b.max_thrust, b.time_constant
        self.reset()

    def reset(self) -> None:
        self.thrust = self.cmd = 0.0

    def command(self, f: float) -> None:
        self.cmd = min(self.max, max(-self.max, f))

    def advance(self, h: float) -> None:
        self.thrust += (self.cmd - self.thrust) * (1.0 - math.exp(-h / self.tc))


class Allocation:
    """(X, Y, N) demanded -> each drive's thrust vector and the thruster's force.

    The extended thrust configuration f = (Fx1, Fy1, Fx2, Fy2[, F_bow]) with B f = (X, Y, N):

        X = Fx1 + Fx2,   Y = Fy1 + Fy2 + F_bow,   N = -y (Fx1 - Fx2) + x (Fy1 + Fy2) + x_bow F_bow

    Both drives sit at the same x, so for a given thruster force b the demand fixes Fx1 + Fx2,
    Fy1 + Fy2 and Fx1 - Fx2; the sideways part is split in proportion to |Fx_i| (both drives at
    the same angle). That leaves one free number, b: it is chosen among the breakpoints of the
    cost |Fx1| + |Fx2| + |b| (the ends of its range, 0, no sideways drive force, a drive at zero,
    equal drives) as the cheapest of them that every drive can give (a solution that shifts a
    drive out of its gear costs ``SHIFT_COST`` more): within its steering cone
    |Fy| <= tan(max_angle) |Fx| and its thrust (astern: ``reverse_ratio`` of ahead). Seven
    candidates, no iteration; where none of them is feasible the demand counts as out of reach
    (a feasible b strictly between two candidates is not searched for).

    A demand out of reach is saturated with a priority, heading first, then surge, then sway: the
    sway force is scaled down (bisection) until the rest is in reach, then the surge force, then
    the yaw moment.
    :meth:`solve` returns the forces; :meth:`achieved` what they add up to.

    A drive whose force is below the least thrust in gear goes to neutral (with hysteresis:
    engaged until below ``DISENGAGE`` of it, engaged again from ``ENGAGE`` of it).
    """

    ENGAGE, DISENGAGE = 0.6, 0.3
    BISECTIONS = 16
    SHIFT_COST = 5000.0  # N: what keeping a drive in its gear is worth (a shift loses ~1 s of thrust)

    def __init__(self, vessel: VesselModel):
        d, b = vessel.drives, vessel.bow_thruster
        self.x, self.y, self.tan = d.x, d.y, math.tan(d.max_angle)
        self.fwd, self.rev = d.max_thrust, d.reverse_ratio * d.max_thrust
        self.bow = b
        self.xb = b.x if b is not None else 0.0
        self.bmax = b.max_thrust if b is not None else 0.0
        cols = [(1.0, 0.0, -d.y), (0.0, 1.0, d.x), (1.0, 0.0, d.y), (0.0, 1.0, d.x)]
        if b is not None:
            cols.append((0.0, 1.0, b.x))
        self.B = np.array(cols, float).T  # (3, n)
        self.n = self.B.shape[1]
        # no demand beyond these is ever in reach: clip to them before the bisection
        self.reach = (2 * self.fwd, 2 * self.fwd + self.bmax,
                      2 * self.fwd * (self.y + abs(self.x)) + abs(self.xb) * self.bmax)

    def _forces(self, tau, b: float, gears=(0, 0)):
        """The drive forces for thruster force b, whether the drives can give them, and their
        cost (a drive that would have to shift out of its gear ``gears[i]`` costs SHIFT_COST)."""
        X, Y, N = tau
        side = Y - b
        diff = (self.x * side + self.xb * b - N) / self.y
        fx1, fx2 = 0.5 * (X + diff), 0.5 * (X - diff)
        total = abs(fx1) + abs(fx2)
        ok = abs(side) <= self.tan * total * (1.0 + 1e-9) + 1e-6
        if total > 0:
            fy1, fy2 = side * abs(fx1) / total, side * abs(fx2) / total
        else:
            fy1 = fy2 = 0.5 * side
        cost = total + abs(b)
        for fx, fy, gear in ((fx1, fy1, gears[0]), (fx2, fy2, gears[1])):
            if math.hypot(fx, fy) > (self.fwd if fx >= 0 else self.rev) * (1.0 + 1e-9):
                ok = False
            if gear * fx < 0:
                cost += self.SHIFT_COST
        return ok, cost, [fx1, fy1, fx2, fy2] + ([b] if self.bow is not None else [])

    def _best(self, tau, gears=(0, 0)):
        """The cheapest feasible forces for ``tau``, or None."""
        if self.bow is None:
            ok, _, f = self._forces(tau, 0.0, gears)
            return f if ok else None
        X, Y, N = tau
        span = self.xb - self.x
        cands = {0.0, self.bmax, -self.bmax, Y}
        for c in (0.0, X, -X):  # Fx1 - Fx2 = 0 (equal drives), +-X (one drive at zero)
            cands.add((c * self.y - self.x * Y + N) / span)
        best = None
        for b in cands:
            b = min(self.bmax, max(-self.bmax, b))
            ok, cost, f = self._forces(tau, b, gears)
            if ok and (best is None or cost < best[0]):
                best = (cost, f)
        return None if best is None else best[1]

    def solve(self, tau, gears=(0, 0)) -> list[float]:
        """The forces (Fx1, Fy1, Fx2, Fy2[, F_bow]) for the demand ``tau`` = (X, Y, N), the
        drives now in ``gears`` (-1, 0, +1 each: a solution that keeps them is preferred)."""
        X, Y, N = (min(r, max(-r, float(t))) for t, r in zip(tau, self.reach))
        f = self._best((X, Y, N), gears)
        if f is not None:
            return f
        f0 = self._best((X, 0.0, N), gears)
        if f0 is not None:  # keep surge and yaw; scale the sway force
            return self._bisect(lambda a: (X, a * Y, N), f0, gears)
        f0 = self._best((0.0, 0.0, N), gears)
        if f0 is not None:  # keep yaw; scale the surge force
            return self._bisect(lambda a: (a * X, 0.0, N), f0, gears)
        return self._bisect(lambda a: (0.0, 0.0, a * N), [0.0] * self.n, gears)

    def _bisect(self, scaled, f_lo, gears):
        lo, hi = 0.0, 1.0
        for _ in range(self.BISECTIONS):
            mid = 0.5 * (lo + hi)
            f = self._best(scaled(mid), gears)
            if f is None:
                hi = mid
            else:
                lo, f_lo = mid, f
        return f_lo

    def achieved(self, f) -> tuple[float, float, float]:
        """B f: the force and moment the forces ``f`` add up to."""
        B = self.B
        return tuple(sum(B[k, j] * f[j] for j in range(self.n)) for k in range(3))

    def commands(self, f, drives) -> None:
        """Turn the forces into each drive's gear, thrust and angle (and the neutral band)."""
        for i, drive in enumerate(drives):
            fx, fy = f[2 * i], f[2 * i + 1]
            mag = math.hypot(fx, fy)
            gear = 1 if fx >= 0 else -1
            least = drive.limits(gear)[0]
            engaged = drive.gear == gear or drive.cmd_gear == gear
            if mag < least * (self.DISENGAGE if engaged else self.ENGAGE):
                gear = 0
            angle = math.atan2(gear * fy, gear * fx) if gear else drive.cmd_angle
            drive.command(gear, mag, angle)


class Boat:
    """The hull in wind and current, with its drives and thruster.

    ``advance(h)`` integrates h seconds with the actuator commands held: actuators first (their
    own lags and rates), then one RK4 step of the hull with their forces and the wind at the
    start of the step. The true state is ``eta`` and ``nu``; ``t`` is the time.
    """

    def __init__(self, vessel: VesselModel, environment=None):
        self.vessel = vessel
        self.hull = Hull(vessel)
        self.drives = [Drive(vessel, vessel.drives.y), Drive(vessel, -vessel.drives.y)]
        self.thruster = Thruster(vessel) if vessel.bow_thruster is not None else None
        self.allocation = Allocation(vessel)
        env = environment
        self.current = tuple(map(float, env.current)) if env is not None else (0.0, 0.0)
        speed, direction = env.wind if env is not None else (0.0, 0.0)
        self.wind_speed, self.wind_from = float(speed), float(direction)
        self.gusts = Gusts(speed, env.seed) if env is not None and env.gusts and speed > 0 else None
        self.t = 0.0
        self.state = (0.0,) * 6

    def reset(self, eta, nu=(0.0, 0.0, 0.0)) -> None:
        x, y, psi = map(float, eta)
        u, v, r = map(float, nu)
        self.state = (x, y, psi, u, v, r)
        self.t = 0.0
        for d in self.drives:
            d.reset()
        if self.thruster is not None:
            self.thruster.reset()

    @property
    def eta(self) -> tuple[float, float, float]:
        return self.state[:3]

    @property
    def nu(self) -> tuple[float, float, float]:
        return self.state[3:]

    def wind_now(self) -> float:
        """The wind speed (m/s) at the current time, gusts included."""
        return self.gusts.speed(self.t) if self.gusts is not None else self.wind_speed

    def wind_force(self) -> tuple[float, float, float]:
        """Blendermann's wind force and moment on the hull now (body frame)."""
        speed = self.wind_now()
        if speed == 0.0:
            return 0.0, 0.0, 0.0
        wx, wy = wind_world(speed, self.wind_from)
        _, _, psi, u, v, _ = self.state
        c, s = math.cos(psi), math.sin(psi)
        uw, vw = c * wx + s * wy, -s * wx + c * wy
        return blendermann(u - uw, v - vw, self.vessel.windage, self.vessel.hull.length)

    def actuator_force(self) -> tuple[float, float, float]:
        """The drives' and thruster's (X, Y, N) now."""
        X = Y = N = 0.0
        for d in self.drives:
            fx, fy = d.force()
            X, Y, N = X + fx, Y + fy, N + d.x * fy - d.y * fx
        if self.thruster is not None:
            Y += self.thruster.thrust
            N += self.thruster.x * self.thruster.thrust
        return X, Y, N

    def demand(self, tau) -> tuple[float, float, float]:
        """Allocate the demand ``tau`` = (X, Y, N) to the actuators; returns what the
        allocation can give (the saturated demand)."""
        # the gear each drive is in, or is engaging: the allocation prefers to keep it
        f = self.allocation.solve(tau, tuple(d.gear or d.cmd_gear for d in self.drives))
        self.allocation.commands(f, self.drives)
        if self.thruster is not None:
            self.thruster.command(f[4])
        return self.allocation.achieved(f)

    def advance(self, h: float) -> None:
        if h <= 0:
            return
        for d in self.drives:
            d.advance(h)
        if self.thruster is not None:
            self.thruster.advance(h)
        a, w = self.actuator_force(), self.wind_force()
        tau = (a[0] + w[0], a[1] + w[1], a[2] + w[2])
        self.state = self.hull.rk4(self.state, tau, self.current, h)
        self.t += h
