"""No bearer token in a log line: ``token=...`` in a logged URL (a script's live socket, a mistaken
request) is written as ``token=[redacted]``, and so is anything shaped like one of our tokens (a JWT)."""

from __future__ import annotations

import copy
import logging
import re
from typing import Any

_QUERY_TOKEN = re.compile(r"((?:^|[?&;])(?:access_)?token=)[^&\s\"']+", re.IGNORECASE)
_JWT = re.compile(r"eyJ[\w-]{5,}\.[\w-]{5,}\.[\w-]{5,}")
REDACTED = "[redacted]"


def redact(text: str) -> str:
    return _JWT.sub(REDACTED, _QUERY_TOKEN.sub(r"\1" + REDACTED, text))


class RedactTokens(logging.Filter):
    """Rewrites a record's message and arguments (keeping their shape: formatters unpack them)."""

    def filter(self, record: logging.LogRecord) -> bool:
        if isinstance(record.msg, str):
            record.msg = redact(record.msg)
        if isinstance(record.args, tuple):
            record.args = tuple(redact(a) if isinstance(a, str) else a for a in record.args)
        elif isinstance(record.args, dict):
            record.args = {k: redact(v) if isinstance(v, str) else v for k, v in record.args.items()}
        return True


def uvicorn_log_config() -> dict[str, Any]:
    """uvicorn's own logging configuration with the redaction on every one of its handlers."""
    from uvicorn.config import LOGGING_CONFIG

    config = copy.deepcopy(LOGGING_CONFIG)
    config.setdefault("filters", {})["redact_tokens"] = {"()": RedactTokens}
    for handler in config["handlers"].values():
        handler.setdefault("filters", []).append("redact_tokens")
    return config
