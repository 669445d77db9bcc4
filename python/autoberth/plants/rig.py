"""The EVC rig's tracking controller: Table 3.1 setpoints -> demanded (X, Y, N), at 50 Hz.

The thesis's rig took the MPC's setpoints ("current" pose and velocity, 0, and "next", 1) over
CAN and tracked them with a proportional controller. This one, run every tick (1 / ``rig.rate``
s) between two setpoints that arrive every control period T:

    nu_ref(s)  = nu0 + s (nu1 - nu0),  s = time since the setpoint / T, within [0, 1]
    eta_ref(s) = anchor + s (eta1 - eta0)                       (the setpoint poses' step)
    nu_d       = nu_ref + K_pose (R(psi)^T (eta_ref - eta))     (pose error -> velocity)
    e          = nu_d - nu
    tau        = M a_ff + C(nu_ref) nu_ref + D(nu_ref) nu_ref                  (feed-forward)
               + M diag(w) (e + integral of e / T_i)                         (PI)

with a_ff = (nu1 - nu0) / T clipped to ``rig.feedforward_accel_max`` and to what the drives can
give on each axis: the MPC's commands are steps, and its next command can differ from this one by
far more than the boat can change in a period (unclipped, a 0.02 rad/s change of yaw rate asks
for 30 kN m, and a re-planned stop for 20 kN against a boat already going too fast).
``anchor`` is the rig's own pose when the setpoint arrives; with ideal sensors it is eta0, the
pose the MPC measured, and it keeps GNSS noise and latency in the MPC's measurement from being
fed back into the rig. (Carrying the reference over from one period to the next instead, so that
an overshoot is still owed, was tried: it fights the MPC, which re-plans from the measured pose,
and docked worse.) The feed-forward is the model's mass, Coriolis and damping at the setpoint
velocity; wind and current are left to the integral. Anti-windup: an axis whose demand the drives
cannot give (the allocation saturated it) stops integrating towards the saturation, and the
integral is clamped to the force the drives can give on that axis; an axis whose actuators are
behind their demand (a shift through neutral, the thrust lag, the neutral band) does not
integrate either.

:class:`Rig` is independent of any bus: ``setpoint(sp, eta)`` when a setpoint arrives,
``tick(eta, nu, h)`` every 1 / rate s -> the demand; ``saturated(achievable, actual)`` tells it
what the allocation could give and what the actuators give now. The rig reads the boat's true
pose and velocity (its own navigation).
"""
from __future__ import annotations

import math

from .dynamics import Allocation, Hull
from .vessel_model import VesselModel

__all__ = ["Rig", "TrackingStats"]

POSE_CORRECTION_MAX = (0.3, 0.3, 0.1)  # m/s, m/s, rad/s: the most the pose loop adds


def _wrap(a: float) -> float:
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class TrackingStats:
    """Running RMS and maximum of the rig's tracking errors and its saturation counts."""

    KEYS = ("position_m", "heading_deg", "u_mps", "v_mps", "r_radps")

    def __init__(self):
        self.n = 0
        self.sq = dict.fromkeys(self.KEYS, 0.0)
        self.max = dict.fromkeys(self.KEYS, 0.0)
        self.saturated = [0, 0, 0]  # ticks each axis of the demand was cut by the allocation

    def add(self, errors: tuple[float, ...]) -> None:
        self.n += 1
        for k, e in zip(self.KEYS, errors):
            e = abs(e)
            self.sq[k] += e * e
            self.max[k] = max(self.max[k], e)

    def summary(self) -> dict:
        n = max(self.n, 1)
        return {"ticks": self.n,
                "rms": {k: math.sqrt(self.sq[k] / n) for k in self.KEYS},
                "max": dict(self.max),
                "saturated_ticks": {"X": self.saturated[0], "Y": self.saturated[1], "N": self.saturated[2]}}


class Rig:
    """PI velocity tracking with model feed-forward and a proportional pose loop."""

    nu0: tuple[float, ...]  # the setpoint's velocities at the period's start and end
    nu1: tuple[float, ...]

    def __init__(self, vessel: VesselModel, period: float):
        self.hull = Hull(vessel)
        tune = vessel.rig
        self.period = float(period)
        self.gain = tune.velocity_bandwidth
        self.ti = tune.integral_time
        self.kpose = tune.pose_gain
        alloc = Allocation(vessel)  # what the drives give on each axis alone
        self.force_max = tuple(abs(alloc.achieved(alloc.solve(tuple(1e12 * (i == j) for j in range(3))))[i])
                               for i in range(3))
        self.mass = (self.hull.m11, self.hull.m22, self.hull.m33)
        # the feed-forward asks for no more acceleration than the drives can give, nor than the
        # vessel file allows (the MPC's plan jumps between steps)
        self.acc_max = tuple(min(f / m, a) for f, m, a in zip(self.force_max, self.mass,
                                                              tune.feedforward_accel_max))
        self.stats = TrackingStats()
        self.reset((0.0, 0.0, 0.0))

    def reset(self, eta) -> None:
        self.integral = [0.0, 0.0, 0.0]
        self.last_error = (0.0, 0.0, 0.0)
        self.demanded = (0.0, 0.0, 0.0)
        self.elapsed, self._h = 0.0, 0.0
        eta = tuple(map(float, eta))
        self.nu0 = self.nu1 = (0.0, 0.0, 0.0)
        self.anchor, self.step = eta, (0.0, 0.0, 0.0)

    def setpoint(self, sp, eta) -> None:
        """A new setpoint ``sp`` (eta0, nu0, eta1, nu1; ``autoberth.plants.Setpoint``) arrives while
        the boat is at ``eta``."""
        e0, e1 = sp.eta0, sp.eta1
        self.anchor = tuple(float(x) for x in eta)
        self.nu0 = tuple(float(x) for x in sp.nu0)
        self.nu1 = tuple(float(x) for x in sp.nu1)
        self.step = (float(e1[0] - e0[0]), float(e1[1] - e0[1]), _wrap(float(e1[2] - e0[2])))
        self.elapsed = 0.0

    def reference(self) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
        """(eta_ref, nu_ref) now."""
        return self.reference_at(min(1.0, self.elapsed / self.period))

    def reference_at(self, s: float):
        """(eta_ref, nu_ref) at the fraction ``s`` of the period."""
        nu = tuple(a + s * (b - a) for a, b in zip(self.nu0, self.nu1))
        eta = tuple(a + s * d for a, d in zip(self.anchor, self.step))
        return eta, nu

    def tick(self, eta, nu, h: float) -> tuple[float, float, float]:
        """The demand (X, Y, N) for the next ``h`` seconds, the boat at ``eta`` moving at ``nu``."""
        eta_ref, nu_ref = self.reference()
        psi = eta[2]
        c, s = math.cos(psi), math.sin(psi)
        dx, dy = eta_ref[0] - eta[0], eta_ref[1] - eta[1]
        epose = (c * dx + s * dy, -s * dx + c * dy, _wrap(eta_ref[2] - psi))
        nu_d = tuple(r + max(-m, min(m, k * e))
                     for r, k, e, m in zip(nu_ref, self.kpose, epose, POSE_CORRECTION_MAX))
        err = tuple(d - x for d, x in zip(nu_d, nu))
        ur, vr, rr = nu_ref
        damp = self.hull.damping(ur, vr, rr)
        cor = self.hull.coriolis(ur, vr, rr)
        acc = tuple(max(-m, min(m, (b - a) / self.period)) for a, b, m in zip(self.nu0, self.nu1, self.acc_max))
        tau = []
        for i in range(3):
            ff = self.mass[i] * acc[i] + cor[i] + damp[i]
            fb = self.mass[i] * self.gain[i] * (err[i] + self.integral[i])
            tau.append(ff + fb)
        self.last_error = err
        self._h = h
        self.stats.add((math.hypot(dx, dy), math.degrees(epose[2]), nu_ref[0] - nu[0],
                        nu_ref[1] - nu[1], nu_ref[2] - nu[2]))
        self.demanded = tuple(tau)
        self.elapsed += h
        return self.demanded

    def saturated(self, achievable, actual=None) -> None:
        """Integrate the last tick's error, except on an axis whose demand the actuators do not
        give, in the direction the error pushes (anti-windup): ``achievable`` is what the
        allocation could give (saturation, counted in the stats), ``actual`` what the drives
        give now (shift delay, lag, neutral band). Each integral stays within the drives' reach."""
        actual = achievable if actual is None else actual
        for i in range(3):
            limit = 0.02 * self.force_max[i] + 1.0
            cut = self.demanded[i] - achievable[i]
            if abs(cut) > limit:
                self.stats.saturated[i] += 1
            short = self.demanded[i] - actual[i]
            e = self.last_error[i]
            if abs(short) > limit and e * short > 0:
                continue
            self.integral[i] += e * self._h / self.ti[i]
            bound = self.force_max[i] / (self.mass[i] * max(self.gain[i], 1e-9))
            self.integral[i] = max(-bound, min(bound, self.integral[i]))
