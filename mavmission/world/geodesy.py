"""Local east/north/up metres <-> WGS84 latitude/longitude/altitude, and degE7 integers.

It lives with the world because obstacle files (GeoJSON, KML, QGroundControl fences) are
geodetic and become local obstacles here; the mission stage uses it to write positions.
The only module of mavmission that imports pymap3d. Thin, pure wrappers over pymap3d
(WGS84 ellipsoid) so that no trigonometry is hand-rolled here. Units: metres, degrees;
altitudes are metres above the WGS84 ellipsoid as pymap3d defines them, which for a local
frame around a map origin is the same reference as the origin's altitude (we treat
``origin.alt`` as AMSL, as the map format does).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import pymap3d

if TYPE_CHECKING:  # mapfile imports the importers, which import this module
    from mavmission.world.mapfile import Origin

__all__ = [
    "E7",
    "deg_to_e7",
    "e7_to_deg",
    "enu_to_geodetic",
    "enu_to_geodetic_many",
    "geodetic_to_enu",
    "geodetic_to_enu_many",
]

#: Scale of MAVLink's integer latitude/longitude (degrees × 10⁷).
E7 = 10_000_000
_INT32_MAX = 2**31 - 1


def enu_to_geodetic(
    east_m: float, north_m: float, up_m: float, origin: Origin
) -> tuple[float, float, float]:
    """Local ENU metres around ``origin`` -> ``(lat_deg, lon_deg, alt_m)``.

    Longitudes are normalised to [-180, 180), also across the antimeridian.

    Examples
    --------
    >>> lat, lon, alt = enu_to_geodetic(0.0, 0.0, 10.0, Origin(47.0, 8.0, 500.0))
    >>> (round(lat, 9), round(lon, 9), round(alt, 6))
    (47.0, 8.0, 510.0)
    """
    lat, lon, alt = pymap3d.enu2geodetic(
        east_m, north_m, up_m, origin.lat, origin.lon, origin.alt, deg=True
    )
    lon_f = float(lon)
    if lon_f >= 180.0 or lon_f < -180.0:
        lon_f = (lon_f + 180.0) % 360.0 - 180.0
    return float(lat), lon_f, float(alt)


def enu_to_geodetic_many(
    east_m: Sequence[float] | np.ndarray,
    north_m: Sequence[float] | np.ndarray,
    up_m: Sequence[float] | np.ndarray,
    origin: Origin,
) -> list[tuple[float, float, float]]:
    """:func:`enu_to_geodetic` for many points in one vectorised pymap3d call (fences of
    thousands of obstacles), with the same longitude normalisation.
    """
    if len(east_m) == 0:
        return []
    lat, lon, alt = pymap3d.enu2geodetic(
        np.asarray(east_m, float),
        np.asarray(north_m, float),
        np.asarray(up_m, float),
        origin.lat,
        origin.lon,
        origin.alt,
        deg=True,
    )
    lon = np.where((lon >= 180.0) | (lon < -180.0), (lon + 180.0) % 360.0 - 180.0, lon)
    return [(float(a), float(b), float(c)) for a, b, c in zip(lat, lon, alt, strict=True)]


def geodetic_to_enu(
    lat_deg: float, lon_deg: float, alt_m: float, origin: Origin
) -> tuple[float, float, float]:
    """``(lat_deg, lon_deg, alt_m)`` -> local ENU metres ``(east, north, up)`` around ``origin``.

    Examples
    --------
    >>> e, n, u = geodetic_to_enu(47.0, 8.0, 510.0, Origin(47.0, 8.0, 500.0))
    >>> (round(e, 6), round(n, 6), round(u, 6))
    (0.0, 0.0, 10.0)
    """
    e, n, u = pymap3d.geodetic2enu(
        lat_deg, lon_deg, alt_m, origin.lat, origin.lon, origin.alt, deg=True
    )
    return float(e), float(n), float(u)


def geodetic_to_enu_many(
    lat_deg: Sequence[float] | np.ndarray, lon_deg: Sequence[float] | np.ndarray, origin: Origin
) -> list[tuple[float, float]]:
    """Many ``(lat, lon)`` points on the origin's altitude -> local ``(east, north)`` metres, in
    one vectorised pymap3d call (an imported city has thousands of building vertices).
    """
    if len(lat_deg) == 0:
        return []
    lat = np.asarray(lat_deg, float)
    e, n, _ = pymap3d.geodetic2enu(
        lat,
        np.asarray(lon_deg, float),
        np.full(lat.shape, origin.alt),
        origin.lat,
        origin.lon,
        origin.alt,
        deg=True,
    )
    return [(float(a), float(b)) for a, b in zip(np.atleast_1d(e), np.atleast_1d(n), strict=True)]


def deg_to_e7(deg: float, *, limit: float = 180.0) -> int:
    """Degrees -> MAVLink degE7 integer, rounded half away from zero (never truncated).

    ``limit`` is the largest magnitude allowed: 90 for latitudes, 180 for longitudes.
    Rounding matches MAVSDK's importers (``std::round``); ``int(deg * 1e7)`` as in
    pymavlink/MAVProxy truncates and moves points by up to 1.1 cm.

    Examples
    --------
    >>> deg_to_e7(47.39774196)
    473977420
    >>> deg_to_e7(-8.54559406)  # int() would truncate to -85455940
    -85455941
    """
    if not math.isfinite(deg):
        raise ValueError(f"coordinate must be finite, got {deg!r}")
    if abs(deg) > limit:
        raise ValueError(f"coordinate {deg!r} is outside [-{limit:g}, {limit:g}] degrees")
    scaled = deg * E7
    value = math.floor(scaled + 0.5) if scaled >= 0 else -math.floor(-scaled + 0.5)
    if abs(value) > _INT32_MAX:  # pragma: no cover - impossible within ±180°
        raise ValueError(f"coordinate {deg!r} does not fit a degE7 int32")
    return int(value)


def e7_to_deg(e7: int) -> float:
    """MAVLink degE7 integer -> degrees (the nearest double to ``e7 / 10⁷``).

    Examples
    --------
    >>> e7_to_deg(-353632610)
    -35.363261
    """
    return e7 / E7
