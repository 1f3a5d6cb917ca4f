"""``python -m protocol.schema [live|plan]``: a contract's JSON Schema, on stdout.

``live`` (the default): the live WebSocket's messages; ``plan``: the plan and track format. The frontend's
types of both are generated from them (``frontend/src/generated/``).
"""

from __future__ import annotations

import json
import sys
from typing import Any

from pydantic import TypeAdapter
from pydantic.json_schema import GenerateJsonSchema

from protocol.live import LIVE_ADAPTER
from protocol.plan_format import PLAN_ADAPTER


class _UntitledFields(GenerateJsonSchema):
    """Titles for the messages only: a title per field would become a type per field in TypeScript."""

    def field_title_should_be_set(self, schema: Any) -> bool:
        return False


def _schema(adapter: TypeAdapter[Any], title: str) -> dict[str, Any]:
    schema = adapter.json_schema(mode="serialization", schema_generator=_UntitledFields)
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", **schema, "title": title}


def live_schema() -> dict[str, Any]:
    """One schema: ``LiveMessage`` (any message, told apart by ``type``) and each message in ``$defs``."""
    return _schema(LIVE_ADAPTER, "LiveMessage")


def plan_schema() -> dict[str, Any]:
    """The plan FeatureCollection (``PlanCollection``), its features, their properties and the stats."""
    return _schema(PLAN_ADAPTER, "PlanCollection")


SCHEMAS = {"live": live_schema, "plan": plan_schema}


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    which = args[0] if args else "live"
    if which not in SCHEMAS or len(args) > 1:
        print(f"usage: python -m protocol.schema [{'|'.join(SCHEMAS)}]", file=sys.stderr)
        return 2
    json.dump(SCHEMAS[which](), sys.stdout, indent=2, sort_keys=True)
    sys.stdout.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
