"""``python -m protocol.schema``: the JSON Schema of the live WebSocket's messages, on stdout.

The frontend's types of those messages are generated from it (``frontend/src/generated/``).
"""

from __future__ import annotations

import json
import sys
from typing import Any

from pydantic.json_schema import GenerateJsonSchema

from protocol.live import LIVE_ADAPTER


class _UntitledFields(GenerateJsonSchema):
    """Titles for the messages only: a title per field would become a type per field in TypeScript."""

    def field_title_should_be_set(self, schema: Any) -> bool:
        return False


def live_schema() -> dict[str, Any]:
    """One schema: ``LiveMessage`` (any message, told apart by ``type``) and each message in ``$defs``."""
    schema = LIVE_ADAPTER.json_schema(mode="serialization", schema_generator=_UntitledFields)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": "LiveMessage", **schema}


def main() -> int:
    json.dump(live_schema(), sys.stdout, indent=2, sort_keys=True)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
