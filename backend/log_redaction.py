"""No bearer token in a log line: ``token=...`` in a logged URL (a script's live socket, a mistaken
request) is written as ``token=[redacted]``, and so is anything shaped like one of our tokens (a JWT)."""

from __future__ import annotations

import copy
import http
import logging
import re
from typing import Any

from uvicorn.logging import AccessFormatter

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


ACCESS_FORMAT = '%(levelprefix)s %(client_addr)s - "%(request_line)s" %(status_code)s'  # uvicorn's
_PHRASES = {s.value: f"{s.value} {s.phrase}" for s in http.HTTPStatus}


class AccessLines(AccessFormatter):
    """uvicorn's access log line, character for character, at a fraction of the cost: uvicorn's formatter
    copies every record and formats it twice over, a tenth of a small request's CPU. Coloured output, or
    another format, is left to uvicorn's own code."""

    def formatMessage(self, record: logging.LogRecord) -> str:
        args = record.args
        if self.use_colors or self._fmt != ACCESS_FORMAT or not isinstance(args, tuple) or len(args) != 5:
            return super().formatMessage(record)
        client_addr, method, full_path, http_version, status = args
        code = int(status)  # type: ignore[call-overload]
        status_line = _PHRASES.get(code) or f"{code} "
        level = record.levelname
        return (
            f'{level}:{" " * (8 - len(level))} {client_addr} - "{method} {full_path} HTTP/{http_version}" '
            f"{status_line}"
        )


def uvicorn_log_config() -> dict[str, Any]:
    """uvicorn's own logging configuration with the redaction on every one of its handlers, and its
    access lines made by :class:`AccessLines`."""
    from uvicorn.config import LOGGING_CONFIG

    config = copy.deepcopy(LOGGING_CONFIG)
    config["formatters"]["access"]["()"] = f"{__name__}.AccessLines"
    config.setdefault("filters", {})["redact_tokens"] = {"()": RedactTokens}
    for handler in config["handlers"].values():
        handler.setdefault("filters", []).append("redact_tokens")
    return config
