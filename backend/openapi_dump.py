"""``python -m backend.openapi_dump``: the OpenAPI document the server serves at /openapi.json, on stdout.

The app is built, not started (an in-memory database, no fleet link), so no server is needed. The
frontend's REST types are generated from it (``frontend/src/generated/``).
"""

from __future__ import annotations

import json
import sys
from typing import Any


def openapi_document() -> dict[str, Any]:
    from backend.app import create_app
    from backend.config import Settings

    app = create_app(Settings(database_url="sqlite://", fleet_link=False, sim_mowers=0))
    return app.openapi()


def main() -> int:
    json.dump(openapi_document(), sys.stdout, indent=2, sort_keys=True)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
