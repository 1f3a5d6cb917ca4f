"""How long planning a way back takes, and how long the way is against the straight distance.

Each row plans the way for the default profile in a 40 x 30 m lawn with a 10 x 10 m pond in its middle:
round the pond, along an edge, out of a corner facing the boundary (it backs up first), and one with no
way (a corridor too narrow to turn in), which is searched until it is ruled out.

Run: .venv/bin/python bench/bench_way_back.py
"""

from __future__ import annotations

import math
import time

from shapely.geometry import Polygon

from backend.planning.turns import Pose
from backend.planning.types import PlanningError
from backend.planning.vehicle import plan_params
from backend.planning.way_back import plan_way_back
from protocol.vehicle import VehicleProfile

PARAMS = plan_params(VehicleProfile())
LAWN = Polygon([(0, 0), (40, 0), (40, 30), (0, 30)], [[(15, 10), (25, 10), (25, 20), (15, 20)]])
CORRIDOR = Polygon([(0, 0), (60, 0), (60, 3), (0, 3)])

CASES = [
    ("round the pond", LAWN, Pose(33.0, 15.0, math.pi / 2), (6.0, 15.0), -math.pi / 2),
    ("along the edge", LAWN, Pose(33.0, 5.0, math.pi), (6.0, 5.0), None),
    ("out of a corner", LAWN, Pose(37.5, 27.5, 0.0), (5.0, 15.0), -math.pi / 2),
    ("no way", CORRIDOR, Pose(40.0, 1.5, 0.0), (10.0, 1.5), 0.0),
]


def main() -> None:
    print(f"{'case':18s} {'seconds':>8s} {'way m':>7s} {'straight m':>10s} pieces")
    for name, field, start, target, heading in CASES:
        t0 = time.perf_counter()
        straight = math.dist(start[:2], target)
        try:
            way = plan_way_back(field, PARAMS, start, target, heading)
        except PlanningError:
            print(f"{name:18s} {time.perf_counter() - t0:8.2f} {'-':>7s} {straight:10.1f} refused")
            continue
        pieces = " ".join(f["properties"]["direction"] for f in way.plan["features"])
        print(f"{name:18s} {time.perf_counter() - t0:8.2f} {way.length_m:7.1f} {straight:10.1f} {pieces}")


if __name__ == "__main__":
    main()
