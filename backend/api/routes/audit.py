"""GET /audit (admin only): the audit log, newest first, a page at a time."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Query
from sqlalchemy import select

from backend.api.deps import DB, Admin
from backend.api.schemas import AuditOut, AuditPage
from backend.db.models import AuditEntry

router = APIRouter(prefix="/audit", tags=["audit"])


@router.get("", response_model=AuditPage)
def list_audit(
    db: DB,
    _admin: Admin,
    limit: Annotated[int, Query(ge=1, le=500)] = 100,
    before: Annotated[int | None, Query(ge=1, description="only entries older than this id")] = None,
    username: Annotated[str | None, Query(max_length=64)] = None,
    action: Annotated[str | None, Query(max_length=64)] = None,
) -> AuditPage:
    q = select(AuditEntry).order_by(AuditEntry.id.desc()).limit(limit + 1)
    if before is not None:
        q = q.where(AuditEntry.id < before)
    if username is not None:
        q = q.where(AuditEntry.username == username)
    if action is not None:
        q = q.where(AuditEntry.action == action)
    rows = list(db.scalars(q))
    more = len(rows) > limit
    rows = rows[:limit]
    entries = [
        AuditOut(
            id=r.id,
            at=r.at,
            username=r.username,
            action=r.action,
            target=r.target,
            result=r.result,
            detail=r.detail,
        )
        for r in rows
    ]
    return AuditPage(entries=entries, next_before=rows[-1].id if more else None)
