"""Wind and current for the dynamic plant (docs/vessel-model.md, "Wind").

Frames: the map has x east and y north; headings are counter-clockwise from east; the body frame
has x forward and y to port. A scenario's wind direction is compass, the direction it blows FROM
(0 = from north, 90 deg = from east); its current is a world-frame velocity (m/s).

- :func:`wind_world`: the wind's velocity (where it blows TO) in the map frame.
- :func:`blendermann`: the wind force and moment on the hull from the relative wind, Blendermann
  (1994) coefficients as in Fossen's MSS ``blendermann94.m``.
- :func:`norsok_spectrum` and :class:`Gusts`: the NORSOK gust spectrum and a seeded time series
  of the wind speed as a sum of cosines with random phases.
"""
from __future__ import annotations

import math

import numpy as np

from .vessel_model import BLENDERMANN, Windage

__all__ = ["GUST_BAND", "Gusts", "blendermann", "norsok_spectrum", "wind_world"]

#: Hz: the gust frequencies simulated. Slower changes are changes of the mean wind over a
#: docking (a period of 10 min or more); faster ones do not move a 13 t hull.
GUST_BAND = (1.0 / 600.0, 1.0)
GUST_COMPONENTS = 200


def wind_world(speed: float, direction_from: float) -> tuple[float, float]:
    """(east, north) velocity of a wind of ``speed`` m/s blowing FROM compass ``direction_from``
    (rad; 0 = from north, pi/2 = from east)."""
    return -speed * math.sin(direction_from), -speed * math.cos(direction_from)


def blendermann(u_rw: float, v_rw: float, windage: Windage, length: float) -> tuple[float, float, float]:
    """Wind force (X, Y in N) and moment (N in N m) in the body frame.

    Parameters
    ----------
    u_rw, v_rw : float
        The relative wind's body components, u - u_w and v - v_w (m/s).
    windage : the boat's areas, centroid and coefficient row.
    length : L_oa (m).

    Notes
    -----
    gamma = -atan2(v_rw, u_rw) is the angle of the relative wind (0 = from ahead), and
    ``CX = -CD_lAF cos(gamma) / den``, ``CY = CD_t sin(gamma) / den``,
    ``CN = (s_L / L_oa - 0.18 (|gamma| - pi/2)) CY``, with
    ``den = 1 - delta/2 (1 - CD_l/CD_t) sin^2(2 gamma)``, ``CD_l = CD_lAF A_F / A_L`` and
    ``CD_lAF`` the value at 0 for |gamma| < pi/2, at pi otherwise. The moment's bracket uses
    |gamma| so that a wind from port mirrors one from starboard (the source formula is written
    for 0 <= gamma <= pi).
    """
    speed2 = u_rw * u_rw + v_rw * v_rw
    if speed2 == 0.0:
        return 0.0, 0.0, 0.0
    cd_t, cd_af0, cd_afpi, delta, _kappa = BLENDERMANN[windage.coefficients]
    gamma = -math.atan2(v_rw, u_rw)
    cd_laf = cd_af0 if abs(gamma) < math.pi / 2 else cd_afpi
    cd_l = cd_laf * windage.frontal_area / windage.lateral_area
    den = 1.0 - 0.5 * delta * (1.0 - cd_l / cd_t) * math.sin(2.0 * gamma) ** 2
    cx = -cd_laf * math.cos(gamma) / den
    cy = cd_t * math.sin(gamma) / den
    cn = (windage.lateral_centroid / length - 0.18 * (abs(gamma) - math.pi / 2)) * cy
    q = 0.5 * windage.air_density * speed2
    return (q * cx * windage.frontal_area, q * cy * windage.lateral_area,
            q * cn * windage.lateral_area * length)


def norsok_spectrum(f, mean_speed: float, height: float = 10.0):
    """NORSOK gust spectrum S(f) (m^2/s^2 per Hz) of a wind of 1-hour mean ``mean_speed`` m/s
    at 10 m, seen at ``height`` m: ``320 (U/10)^2 (z/10)^0.45 / (1 + x^n)^(5/(3n))`` with
    ``x = 172 f (z/10)^(2/3) (U/10)^-0.75``, n = 0.468."""
    f = np.asarray(f, float)
    n = 0.468
    u, z = mean_speed / 10.0, height / 10.0
    if mean_speed <= 0:
        return np.zeros_like(f)
    x = 172.0 * f * z ** (2.0 / 3.0) * u ** -0.75
    return 320.0 * u * u * z ** 0.45 / (1.0 + x ** n) ** (5.0 / (3.0 * n))


class Gusts:
    """The gusting wind speed U(t) = mean + sum_i sqrt(2 S(f_i) df_i) cos(2 pi f_i t + phi_i).

    The frequencies are log-spaced bins over :data:`GUST_BAND`, each jittered within its bin, and
    the phases uniform; both are drawn from ``numpy.random.default_rng(seed)``, so the same seed
    gives the same series. ``variance`` is sum_i S(f_i) df_i, the series' long-run variance.
    The speed never goes below zero.
    """

    def __init__(self, mean_speed: float, seed: int, *, height: float = 10.0,
                 components: int = GUST_COMPONENTS, band: tuple[float, float] = GUST_BAND):
        rng = np.random.default_rng(seed)
        edges = np.geomspace(band[0], band[1], components + 1)
        df = np.diff(edges)
        f = edges[:-1] + rng.uniform(0.0, 1.0, components) * df
        self.mean = float(mean_speed)
        self.amplitude = np.sqrt(2.0 * norsok_spectrum(f, mean_speed, height) * df)
        self.omega = 2.0 * np.pi * f
        self.phase = rng.uniform(0.0, 2.0 * np.pi, components)
        self.variance = float(np.sum(self.amplitude ** 2) / 2.0)

    def speed(self, t: float) -> float:
        """The wind speed (m/s) at time ``t`` (s)."""
        return max(0.0, self.mean + float(self.amplitude @ np.cos(self.omega * t + self.phase)))

    def series(self, t) -> np.ndarray:
        """The wind speed at each time of ``t`` (an array), without the clip at zero."""
        t = np.asarray(t, float)
        return self.mean + np.cos(np.multiply.outer(t, self.omega) + self.phase) @ self.amplitude
