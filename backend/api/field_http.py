"""Fields in the API's terms, for every router that takes or answers one: the record an id names (404 when
there is none), a geometry checked (422 with the reason) and the response model."""

from __future__ import annotations

from typing import Any

from fastapi import HTTPException, status
from sqlalchemy.orm import Session

from backend.api.schemas import FieldOut
from backend.db.models import FieldRecord
from backend.fields.validation import GeometryError, ValidField, validate_field_geometry


def field_out(f: FieldRecord) -> FieldOut:
    return FieldOut(
        id=f.id,
        name=f.name,
        geometry=f.geometry,
        area_m2=f.area_m2,
        origin=(f.origin_lon, f.origin_lat),
        created_at=f.created_at,
        updated_at=f.updated_at,
        created_by=f.created_by,
    )


def validated(geometry: Any) -> ValidField:
    try:
        return validate_field_geometry(geometry)
    except GeometryError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"geometry: {exc}") from exc


def get_field(db: Session, field_id: int) -> FieldRecord:
    f = db.get(FieldRecord, field_id)
    if f is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no field with id {field_id}")
    return f
