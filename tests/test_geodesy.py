"""ENU <-> WGS84 round trips (hypothesis), degE7 rounding, and literals checked without pymap3d."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mavmission.world.geodesy import (
    deg_to_e7,
    e7_to_deg,
    enu_to_geodetic,
    enu_to_geodetic_many,
    geodetic_to_enu,
)
from mavmission.world.mapfile import Origin

WGS84_A = 6378137.0

origins = st.builds(
    Origin,
    lat=st.floats(-85.0, 85.0),
    lon=st.floats(-180.0, 180.0),
    alt=st.floats(-400.0, 5000.0),
)
# Any point within 50 km of the origin, up to 3 km above or 500 m below it.
offsets = st.tuples(
    st.floats(-50_000.0, 50_000.0), st.floats(-50_000.0, 50_000.0), st.floats(-500.0, 3000.0)
).filter(lambda p: math.hypot(p[0], p[1]) <= 50_000.0)


@settings(max_examples=300, deadline=None)
@given(origins, offsets)
def test_enu_geodetic_enu_round_trip_within_1mm(
    origin: Origin, enu: tuple[float, float, float]
) -> None:
    lat, lon, alt = enu_to_geodetic(*enu, origin)
    assert -90.0 <= lat <= 90.0
    assert -180.0 <= lon < 180.0
    back = geodetic_to_enu(lat, lon, alt, origin)
    assert math.dist(back, enu) < 1e-3


@settings(max_examples=200, deadline=None)
@given(
    st.floats(-85.0, 85.0),
    st.sampled_from([179.9, -179.9, 180.0, -180.0, 179.999]),
    st.floats(-50_000.0, 50_000.0),
    st.floats(-30_000.0, 30_000.0),
)
def test_round_trip_across_the_antimeridian(
    lat0: float, lon0: float, east: float, north: float
) -> None:
    origin = Origin(lat0, lon0, 100.0)
    lat, lon, alt = enu_to_geodetic(east, north, 0.0, origin)
    assert -180.0 <= lon < 180.0
    assert math.dist(geodetic_to_enu(lat, lon, alt, origin), (east, north, 0.0)) < 1e-3


def test_east_step_at_the_equator_matches_closed_form() -> None:
    # On the equator the east axis is tangent to the equator circle (radius a), so a point
    # d metres east lies at longitude atan(d / a) and sqrt(a² + d²) - a above the ellipsoid.
    d = 1000.0
    lat, lon, alt = enu_to_geodetic(d, 0.0, 0.0, Origin(0.0, 0.0, 0.0))
    assert lat == pytest.approx(0.0, abs=1e-12)
    assert lon == pytest.approx(math.degrees(math.atan2(d, WGS84_A)), abs=1e-12)
    assert alt == pytest.approx(math.hypot(WGS84_A, d) - WGS84_A, abs=1e-6)


def test_crossing_the_antimeridian_wraps_longitude() -> None:
    _, lon, _ = enu_to_geodetic(1000.0, 0.0, 0.0, Origin(0.0, 179.995, 0.0))
    assert lon == pytest.approx(179.995 + math.degrees(math.atan2(1000.0, WGS84_A)) - 360.0)


def test_up_is_altitude_at_the_origin() -> None:
    origin = Origin(-35.363261, 149.16523, 584.0)
    lat, lon, alt = enu_to_geodetic(0.0, 0.0, 25.0, origin)
    assert (lat, lon) == pytest.approx((origin.lat, origin.lon), abs=1e-12)
    assert alt == pytest.approx(609.0, abs=1e-9)


@pytest.mark.parametrize(
    ("deg", "e7"),
    [
        (47.3977419, 473977419),
        (-35.3632621, -353632621),
        (8.54559405, 85455941),  # half rounds away from zero ...
        (-8.54559405, -85455941),  # ... on both sides
        (0.00000004, 0),
        (-0.00000006, -1),  # truncation would give 0
        (179.99999996, 1800000000),
        (-180.0, -1800000000),
    ],
)
def test_deg_to_e7_rounds(deg: float, e7: int) -> None:
    assert deg_to_e7(deg) == e7


@settings(max_examples=300)
@given(st.integers(-1_800_000_000, 1_800_000_000))
def test_e7_survives_degrees(e7: int) -> None:
    assert deg_to_e7(e7_to_deg(e7)) == e7
    assert deg_to_e7(float(f"{e7_to_deg(e7):.8f}")) == e7  # the WPL text form


@settings(max_examples=300)
@given(st.floats(-180.0, 180.0))
def test_deg_to_e7_is_within_half_a_unit(deg: float) -> None:
    assert abs(deg_to_e7(deg) - deg * 1e7) <= 0.5 + 1e-6


@pytest.mark.parametrize("bad", [180.0000001, -181.0, math.nan, math.inf])
def test_deg_to_e7_range(bad: float) -> None:
    with pytest.raises(ValueError, match="coordinate"):
        deg_to_e7(bad)


def test_latitude_limit() -> None:
    with pytest.raises(ValueError, match=r"\[-90, 90\]"):
        deg_to_e7(90.5, limit=90.0)


@settings(max_examples=50, deadline=None)
@given(origins, st.lists(offsets, min_size=1, max_size=20))
def test_many_equals_one_by_one(origin: Origin, points: list[tuple[float, float, float]]) -> None:
    many = enu_to_geodetic_many(
        [p[0] for p in points], [p[1] for p in points], [p[2] for p in points], origin
    )
    for got, p in zip(many, points, strict=True):
        # Same pymap3d formulas; SIMD array loops may differ from scalar ones in the last ulp.
        assert got == pytest.approx(enu_to_geodetic(*p, origin), abs=1e-9, rel=0)
