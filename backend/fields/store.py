"""Fields kept in the database: created from a checked geometry, updated, deleted, each change audited.

The geometry is checked first (:func:`backend.fields.validation.validate_field_geometry`); these functions
take its :class:`ValidField`, so nothing unchecked is ever stored (docs/ARCHITECTURE.md)."""

from __future__ import annotations

from sqlalchemy.orm import Session

from backend import audit
from backend.db.models import FieldRecord
from backend.fields.validation import ValidField


def add_field(db: Session, user: str, name: str, valid: ValidField) -> FieldRecord:
    """A new field in the session (flushed and audited, not committed): for several in one transaction."""
    f = FieldRecord(
        name=name,
        geometry=valid.geometry,
        origin_lon=valid.frame.lon0,
        origin_lat=valid.frame.lat0,
        area_m2=valid.area_m2,
        created_by=user,
    )
    db.add(f)
    db.flush()
    audit.record(db, user, "field.create", f"field {f.id}", detail=f"{name} ({valid.area_m2:.0f} m2)")
    return f


def create_field(db: Session, user: str, name: str, valid: ValidField) -> FieldRecord:
    """A new field, committed."""
    f = add_field(db, user, name, valid)
    db.commit()
    return f


def update_field(db: Session, f: FieldRecord, user: str, name: str, valid: ValidField) -> FieldRecord:
    """The field renamed and given a new boundary (and with it a new origin and area), committed."""
    f.name = name
    f.geometry = valid.geometry
    f.origin_lon, f.origin_lat = valid.frame.lon0, valid.frame.lat0
    f.area_m2 = valid.area_m2
    audit.record(db, user, "field.update", f"field {f.id}", detail=name)
    db.commit()
    db.refresh(f)
    return f


def delete_field(db: Session, f: FieldRecord, user: str) -> None:
    field_id, name = f.id, f.name
    db.delete(f)
    audit.record(db, user, "field.delete", f"field {field_id}", detail=name)
    db.commit()
