"""The harbor's local frame (x east, y north, metres) and geographic coordinates (lat, lon).

The EVC rig of the thesis works in latitude and longitude, the MPC in a flat local frame whose
origin is ``Harbor.origin``. Two conversions, chosen by name:

``"wgs84"`` (default)
    Exact: pymap3d's east-north-up frame on the WGS-84 ellipsoid, for points at sea level
    (height 0 on the ellipsoid, where a boat is). ``to_local`` is ``geodetic2enu`` at height 0;
    ``to_geodetic`` is ``enu2geodetic`` with the up coordinate of that sea-level point, found by
    two fixed-point passes, so that the two directions invert each other to well under a
    micrometre.
``"equirectangular"``
    The thesis's eqs. 3.30-3.33 on a sphere of radius R = 6 371 km::

        lat = lat_ref + (y / R) (180 / pi)                                   (3.30)
        lon = lon_ref + (x / (R cos(lat_ref pi / 180))) (180 / pi)           (3.31)
        x   = (lon - lon_ref) (pi / 180) R cos(lat_ref pi / 180)             (3.32)
        y   = (lat - lat_ref) (pi / 180) R                                   (3.33)

    Its error against the exact frame grows with the distance from the origin
    (:func:`equirectangular_error`; docs/can.md has the table).

A harbor without an origin is placed at Krossholmen (:data:`KROSSHOLMEN`), the thesis's test
harbor; :attr:`LocalFrame.defaulted` says so.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["EARTH_RADIUS_M", "GEODESY_METHODS", "KROSSHOLMEN", "LocalFrame", "equirectangular_error",
           "frame_for"]

#: lat, lon (deg) of the Krossholmen test harbor: the origin of a harbor that names none
KROSSHOLMEN = (57.688, 11.845)
#: the sphere of the thesis's equirectangular formula (m)
EARTH_RADIUS_M = 6_371_000.0
GEODESY_METHODS = ("wgs84", "equirectangular")


@dataclass(frozen=True)
class LocalFrame:
    """Local x east, y north (m) about ``origin`` (lat, lon in degrees), by ``method``.

    Parameters
    ----------
    origin : (lat, lon) in degrees.
    method : one of :data:`GEODESY_METHODS`.
    radius : the sphere's radius for ``"equirectangular"`` (m).
    defaulted : True when the harbor had no origin and Krossholmen's was taken.
    """

    origin: tuple[float, float] = KROSSHOLMEN
    method: str = "wgs84"
    radius: float = EARTH_RADIUS_M
    defaulted: bool = False

    def __post_init__(self) -> None:
        if self.method not in GEODESY_METHODS:
            raise ValueError(f"unknown geodesy {self.method!r}; choose one of {', '.join(GEODESY_METHODS)}")
        lat, lon = (float(v) for v in self.origin)
        if not (-90 < lat < 90 and -180 <= lon <= 180):
            raise ValueError(f"origin must be a latitude in (-90, 90) and a longitude in [-180, 180], "
                             f"got {self.origin!r}")
        if not (math.isfinite(self.radius) and self.radius > 0):
            raise ValueError(f"radius must be > 0, got {self.radius!r}")
        object.__setattr__(self, "origin", (lat, lon))

    def to_geodetic(self, x, y):
        """Local (x east, y north) in m -> (lat, lon) in degrees (scalars or arrays)."""
        lat0, lon0 = self.origin
        x, y = np.asarray(x, float), np.asarray(y, float)
        if self.method == "equirectangular":
            lat = lat0 + np.degrees(y / self.radius)
            lon = lon0 + np.degrees(x / (self.radius * math.cos(math.radians(lat0))))
            return lat, lon
        import pymap3d

        up = np.zeros_like(x)
        for _ in range(2):  # the up coordinate of the sea-level point with these east, north
            lat, lon, _h = pymap3d.enu2geodetic(x, y, up, lat0, lon0, 0.0)
            up = pymap3d.geodetic2enu(lat, lon, 0.0 * lat, lat0, lon0, 0.0)[2]
        lat, lon, _h = pymap3d.enu2geodetic(x, y, up, lat0, lon0, 0.0)
        return np.asarray(lat, float), np.asarray(lon, float)

    def to_local(self, lat, lon):
        """(lat, lon) in degrees -> local (x east, y north) in m (scalars or arrays)."""
        lat0, lon0 = self.origin
        lat, lon = np.asarray(lat, float), np.asarray(lon, float)
        if self.method == "equirectangular":
            x = np.radians(lon - lon0) * self.radius * math.cos(math.radians(lat0))
            y = np.radians(lat - lat0) * self.radius
            return x, y
        import pymap3d

        e, n, _u = pymap3d.geodetic2enu(lat, lon, 0.0 * lat, lat0, lon0, 0.0)
        return np.asarray(e, float), np.asarray(n, float)


def frame_for(harbor, method: str = "wgs84") -> LocalFrame:
    """The local frame of a :class:`autoberth.scenario.Harbor` (Krossholmen's origin if it has none)."""
    origin = getattr(harbor, "origin", None)
    if origin is None:
        return LocalFrame(KROSSHOLMEN, method, defaulted=True)
    return LocalFrame(tuple(origin), method)


def equirectangular_error(distance_m: float, origin=KROSSHOLMEN, radius: float = EARTH_RADIUS_M,
                          bearings: int = 360) -> float:
    """The largest horizontal error (m) of eqs. 3.30-3.31 against the exact WGS-84 frame, over
    ``bearings`` directions at ``distance_m`` from ``origin``.

    The local point (x, y) is converted to (lat, lon) by the formula; the error is the distance
    between (x, y) and where that (lat, lon) really is in the exact local frame.
    """
    exact = LocalFrame(origin, "wgs84")
    approx = LocalFrame(origin, "equirectangular", radius=radius)
    b = np.radians(np.arange(bearings) * 360.0 / bearings)
    x, y = distance_m * np.sin(b), distance_m * np.cos(b)
    xe, ye = exact.to_local(*approx.to_geodetic(x, y))
    return float(np.max(np.hypot(xe - x, ye - y)))
