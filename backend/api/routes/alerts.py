"""Alerts raised by mowers, acknowledged by operators."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, Request, status
from sqlalchemy import select

from backend import audit
from backend.api.deps import DB, Operator, Viewer, in_session
from backend.api.schemas import AlertOut
from backend.db.models import Alert
from backend.db.types import utcnow

router = APIRouter(prefix="/alerts", tags=["alerts"])


def alert_out(a: Alert) -> AlertOut:
    return AlertOut(
        id=a.id,
        mower_id=a.mower_id,
        mission_id=a.mission_id,
        code=a.code,
        message=a.message,
        at=a.at,
        acknowledged_by=a.acknowledged_by,
        acknowledged_at=a.acknowledged_at,
    )


@router.get("", response_model=list[AlertOut])
async def list_alerts(
    request: Request, _user: Viewer, unacknowledged: bool = False, mower_id: str | None = None
) -> list[AlertOut]:
    q = select(Alert).order_by(Alert.id.desc()).limit(500)
    if unacknowledged:
        q = q.where(Alert.acknowledged_at.is_(None))
    if mower_id:
        q = q.where(Alert.mower_id == mower_id)
    return await in_session(request, lambda db: [alert_out(a) for a in db.scalars(q)])


@router.post("/{alert_id}/acknowledge", response_model=AlertOut)
def acknowledge(alert_id: int, db: DB, user: Operator) -> AlertOut:
    a = db.get(Alert, alert_id)
    if a is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no alert with id {alert_id}")
    if a.acknowledged_at is None:
        a.acknowledged_by, a.acknowledged_at = user.username, utcnow()
        audit.record(db, user.username, "alert.acknowledge", f"alert {alert_id}", detail=a.code)
        db.commit()
    return alert_out(a)
