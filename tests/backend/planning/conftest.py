import pytest
from shapely.geometry import Polygon

from backend.planning import sample_fields


@pytest.fixture(scope="session")
def paper_field() -> Polygon:
    return sample_fields.paper_field()


@pytest.fixture(scope="session")
def l_field() -> Polygon:
    return Polygon([(0, 0), (80, 0), (80, 30), (30, 30), (30, 70), (0, 70)])


@pytest.fixture(scope="session")
def pond_field() -> Polygon:
    pond = Polygon([(40, 25), (55, 22), (60, 35), (45, 40)])
    return Polygon([(0, 0), (100, 0), (100, 60), (0, 60)], [pond.exterior.coords])
