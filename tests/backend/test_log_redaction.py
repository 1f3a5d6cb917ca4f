"""Logged URLs lose their tokens, and uvicorn's formatters still get records of the shape they expect."""

import logging

from backend.log_redaction import RedactTokens, redact, uvicorn_log_config


def test_query_tokens_and_jwts_are_redacted():
    jwt = "eyJhbGciOiJIUzI1NiJ9.eyJzdWIiOiIxMjM0In0.c2lnbmF0dXJlLXNpZ25hdHVyZQ"
    assert redact(f"/api/v1/live?batch=1&token={jwt}") == "/api/v1/live?batch=1&token=[redacted]"
    assert redact("/api/v1/live?token=abc&batch=1") == "/api/v1/live?token=[redacted]&batch=1"
    assert redact(f"Authorization: Bearer {jwt}") == "Authorization: Bearer [redacted]"
    assert redact("/api/v1/fields?name=tokens") == "/api/v1/fields?name=tokens"


def test_an_access_log_record_keeps_its_arguments_shape():
    from uvicorn.logging import AccessFormatter

    args = ("127.0.0.1:5000", "GET", "/api/v1/live?token=secret-value", "1.1", 200)
    record = logging.LogRecord("uvicorn.access", logging.INFO, __file__, 1, "%s %s %s %s %d", args, None)
    assert RedactTokens().filter(record)
    line = AccessFormatter('%(client_addr)s - "%(request_line)s" %(status_code)s').format(record)
    assert "secret-value" not in line and "token=[redacted]" in line


def test_every_uvicorn_handler_redacts():
    config = uvicorn_log_config()
    assert all("redact_tokens" in h["filters"] for h in config["handlers"].values())
