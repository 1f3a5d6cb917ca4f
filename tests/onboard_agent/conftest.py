import sys
from pathlib import Path

# the plan fixture builder lives with the benchmark
sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "bench"))
