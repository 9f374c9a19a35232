"""Geodesy: local ENU metres <-> WGS84, checked against pymap3d called directly and a geodesic distance."""
import math

import pymap3d
import pytest
from pymap3d.vincenty import vdist

from mtsp_mav.core.geodesy import Origin, from_e7, to_e7

ZURICH = Origin(47.397742, 8.545594, 488.0)


@pytest.mark.parametrize("origin", [ZURICH, Origin(-33.8688, 151.2093, 20.0), Origin(69.6, -18.9, 0.0)])
def test_1000_m_east_round_trip_within_1_mm(origin):
    lat, lon, alt = origin.to_geodetic(1000.0, 0.0, 0.0)
    e, n, u = origin.to_local(lat, lon, alt)
    assert math.hypot(e - 1000.0, n) < 1e-3 and abs(u) < 1e-3
    # independent truth: pymap3d called here, not through the code under test
    lat_ref, lon_ref, alt_ref = pymap3d.enu2geodetic(1000.0, 0.0, 0.0, origin.lat, origin.lon, origin.alt)
    assert lat == pytest.approx(float(lat_ref), abs=1e-12) and lon == pytest.approx(float(lon_ref), abs=1e-12)
    # and an ellipsoidal geodesic (Vincenty): the point is due east, 1000 m away on the tangent plane at the
    # origin's height h, i.e. 1000 N / (N + h) m along the ellipsoid (N: prime-vertical radius of curvature)
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)
    big_n = a / math.sqrt(1 - e2 * math.sin(math.radians(origin.lat)) ** 2)
    dist_m, az_deg = vdist(origin.lat, origin.lon, lat, lon)
    assert float(dist_m) == pytest.approx(1000.0 * big_n / (big_n + origin.alt), abs=1e-3)
    assert float(az_deg) == pytest.approx(90.0, abs=0.01)


def test_degE7_survives_the_round_trip_to_within_a_centimetre():
    lat, lon, _ = ZURICH.to_geodetic(-321.5, 654.25)
    e, n, _ = ZURICH.to_local(from_e7(to_e7(lat)), from_e7(to_e7(lon)))
    assert math.hypot(e + 321.5, n - 654.25) < 0.012    # degE7 is ~1.1 cm of latitude


def test_to_e7_rounds_and_from_e7_inverts():
    assert to_e7(47.39774206) == 473977421 and to_e7(-8.54559406) == -85455941
    assert to_e7(47.39774204) == 473977420
    assert isinstance(to_e7(1.0), int)
    for v in (0, 1, -1, 473977420, -1799999999, 900000000):
        assert to_e7(from_e7(v)) == v
