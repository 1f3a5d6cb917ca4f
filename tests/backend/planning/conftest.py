import json
import sys
from pathlib import Path

import pytest
from shapely.geometry import Polygon, shape

sys.path.insert(0, str(Path(__file__).resolve().parents[3] / "bench"))

FIXTURE = Path(__file__).resolve().parents[2] / "fixtures" / "paper_field.geojson"
PAPER_COORDS = [(0, 0), (0, 50), (50, 100), (120, 50), (150, 0), (50, -50)]


@pytest.fixture(scope="session")
def paper_field() -> Polygon:
    if FIXTURE.exists():
        return shape(json.loads(FIXTURE.read_text())["geometry"])
    return Polygon(PAPER_COORDS)


@pytest.fixture(scope="session")
def l_field() -> Polygon:
    return Polygon([(0, 0), (80, 0), (80, 30), (30, 30), (30, 70), (0, 70)])


@pytest.fixture(scope="session")
def pond_field() -> Polygon:
    pond = Polygon([(40, 25), (55, 22), (60, 35), (45, 40)])
    return Polygon([(0, 0), (100, 0), (100, 60), (0, 60)], [pond.exterior.coords])
