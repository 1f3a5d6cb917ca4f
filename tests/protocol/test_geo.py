import math

import pytest

from protocol.geo import LocalFrame, geodesic_polygon_area_m2


def test_round_trip_is_sub_millimetre():
    frame = LocalFrame(8.54, 47.37)
    x, y = frame.to_local(8.5432, 47.3721)
    lon, lat = frame.to_wgs84(x, y)
    assert abs(lon - 8.5432) < 1e-9 and abs(lat - 47.3721) < 1e-9


def test_local_distances_match_the_ground():
    frame = LocalFrame(0.0, 45.0)
    # 0.001 deg of latitude at 45 N is about 111.13 m on the WGS84 ellipsoid
    _, y = frame.to_local(0.0, 45.001)
    assert y == pytest.approx(111.13, abs=0.05)


def test_geodesic_area_of_a_hectare():
    frame = LocalFrame(10.0, 50.0)
    ring = frame.coords_to_wgs84([(0, 0), (100, 0), (100, 100), (0, 100), (0, 0)])
    assert geodesic_polygon_area_m2([ring]) == pytest.approx(10_000, rel=1e-4)
    hole = frame.coords_to_wgs84([(10, 10), (20, 10), (20, 20), (10, 20), (10, 10)])
    assert geodesic_polygon_area_m2([ring, hole]) == pytest.approx(9_900, rel=1e-4)


def test_frame_rejects_bad_origin():
    with pytest.raises(ValueError):
        LocalFrame(math.nan, 0.0)
    with pytest.raises(ValueError):
        LocalFrame(200.0, 0.0)


ORIGINS = [(8.54, 47.37), (-122.4, 37.8), (151.2, -33.9), (0.0, 0.0), (179.9, 70.0)]


@pytest.mark.parametrize("lon0, lat0", ORIGINS)
def test_frame_is_the_tmerc_projection_of_wgs84(lon0, lat0):
    """The frame's pipeline gives exactly what pyproj derives from the CRS definitions."""
    import numpy as np
    from pyproj import Transformer

    proj = f"+proj=tmerc +lat_0={lat0} +lon_0={lon0} +k=1 +x_0=0 +y_0=0 +ellps=WGS84 +units=m +no_defs"
    reference = Transformer.from_crs("EPSG:4326", proj, always_xy=True)
    rng = np.random.default_rng(1)
    lon = lon0 + rng.uniform(-0.05, 0.05, 200)
    lat = lat0 + rng.uniform(-0.05, 0.05, 200)
    frame = LocalFrame(lon0, lat0)
    x, y = frame.to_local(lon, lat)
    rx, ry = reference.transform(lon, lat)
    assert np.abs(x - rx).max() < 1e-6 and np.abs(y - ry).max() < 1e-6
    back_lon, back_lat = frame.to_wgs84(x, y)
    assert np.abs(back_lon - lon).max() < 1e-10 and np.abs(back_lat - lat).max() < 1e-10
