"""The frontend's generated types match the server's schemas as they are now.

frontend/src/generated/ holds the OpenAPI document, the live messages' JSON Schema and the TypeScript
made from them; a change to a response model or to protocol/live.py without regenerating fails here.
"""

import filecmp
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SCRIPT = REPO / "frontend" / "scripts" / "generate-types.sh"
COMMITTED = REPO / "frontend" / "src" / "generated"
REGENERATE = "regenerate them with: frontend/scripts/generate-types.sh (or cd frontend && npm run gen:types)"


def test_committed_frontend_types_are_those_the_schemas_generate(tmp_path):
    run = subprocess.run(
        [str(SCRIPT), str(tmp_path)],
        capture_output=True,
        text=True,
        env={**os.environ, "PYTHON": sys.executable},
        timeout=240,
    )
    assert run.returncode == 0, f"generating the frontend's types failed:\n{run.stderr}"
    fresh = sorted(p.name for p in tmp_path.iterdir())
    assert fresh == sorted(p.name for p in COMMITTED.iterdir()), f"the generated files differ; {REGENERATE}"
    _, drifted, errors = filecmp.cmpfiles(tmp_path, COMMITTED, fresh, shallow=False)
    assert not drifted and not errors, (
        f"frontend/src/generated/ is out of date with the server's schemas ({', '.join(drifted + errors)}); "
        + REGENERATE
    )
