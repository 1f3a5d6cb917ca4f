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


def test_the_access_lines_are_uvicorns_own():
    """The server's cheaper access formatter writes exactly the line uvicorn's would."""
    from uvicorn.logging import AccessFormatter

    from backend.log_redaction import ACCESS_FORMAT, AccessLines

    ours, theirs = (
        AccessLines(ACCESS_FORMAT, use_colors=False),
        AccessFormatter(ACCESS_FORMAT, use_colors=False),
    )
    for args in [
        ("127.0.0.1:5000", "GET", "/api/v1/fields", "1.1", 200),
        ("[::1]:41000", "POST", "/api/v1/missions?x=1", "1.1", 422),
        ("10.0.0.2:1", "DELETE", "/api/v1/users/bob", "2", 204),
        ("10.0.0.2:1", "GET", "/api/v1/x", "1.1", 599),  # a status without a phrase
    ]:
        for level in (logging.INFO, logging.WARNING):
            record = logging.LogRecord(
                "uvicorn.access", level, __file__, 1, '%s - "%s %s HTTP/%s" %d', args, None
            )
            assert ours.format(record) == theirs.format(record)
    assert uvicorn_log_config()["formatters"]["access"]["()"] == "backend.log_redaction.AccessLines"
