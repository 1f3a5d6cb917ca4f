"""The audit log: who did what, when, with which result."""

from __future__ import annotations

from sqlalchemy.orm import Session

from backend.db.models import AuditEntry


def record(
    db: Session, username: str, action: str, target: str, result: str = "ok", detail: str = ""
) -> None:
    """Adds an entry to the session; it is committed with the change it describes."""
    db.add(
        AuditEntry(username=username, action=action, target=target[:128], result=result, detail=detail[:2000])
    )
