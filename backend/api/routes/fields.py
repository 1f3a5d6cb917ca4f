"""Fields: CRUD as GeoJSON (WGS84), import from GeoJSON / KML / NMEA files, export as GeoJSON / KML."""

from __future__ import annotations

from typing import Annotated

from anyio.to_thread import run_sync
from fastapi import APIRouter, File, Form, HTTPException, Query, UploadFile, status
from fastapi.responses import JSONResponse, Response
from pydantic import ValidationError
from sqlalchemy import select

from backend import audit
from backend.api.deps import DB, Operator, Viewer
from backend.api.schemas import FieldIn, FieldOut
from backend.db.models import FieldRecord
from backend.fields.formats import parse_upload, to_kml
from backend.fields.validation import GeometryError, ValidField, validate_field_geometry

router = APIRouter(prefix="/fields", tags=["fields"])

MAX_UPLOAD_BYTES = 5 * 1024 * 1024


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


def _validated(geometry) -> ValidField:
    try:
        return validate_field_geometry(geometry)
    except GeometryError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"geometry: {exc}") from exc


def get_field(db, field_id: int) -> FieldRecord:
    f = db.get(FieldRecord, field_id)
    if f is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no field with id {field_id}")
    return f


def _store(db, user: str, name: str, valid: ValidField) -> FieldRecord:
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
    db.commit()
    return f


@router.post("", response_model=FieldOut, status_code=201)
def create_field(body: FieldIn, db: DB, user: Operator) -> FieldOut:
    return field_out(_store(db, user.username, body.name, _validated(body.geometry)))


@router.get("", response_model=list[FieldOut])
def list_fields(db: DB, _user: Viewer) -> list[FieldOut]:
    return [field_out(f) for f in db.scalars(select(FieldRecord).order_by(FieldRecord.id))]


@router.get("/{field_id}", response_model=FieldOut)
def read_field(field_id: int, db: DB, _user: Viewer) -> FieldOut:
    return field_out(get_field(db, field_id))


@router.put("/{field_id}", response_model=FieldOut)
def update_field(field_id: int, body: FieldIn, db: DB, user: Operator) -> FieldOut:
    f = get_field(db, field_id)
    valid = _validated(body.geometry)
    f.name = body.name
    f.geometry = valid.geometry
    f.origin_lon, f.origin_lat = valid.frame.lon0, valid.frame.lat0
    f.area_m2 = valid.area_m2
    audit.record(db, user.username, "field.update", f"field {f.id}", detail=body.name)
    db.commit()
    db.refresh(f)
    return field_out(f)


@router.delete("/{field_id}", status_code=204)
def delete_field(field_id: int, db: DB, user: Operator) -> None:
    f = get_field(db, field_id)
    db.delete(f)
    audit.record(db, user.username, "field.delete", f"field {field_id}", detail=f.name)
    db.commit()


@router.post("/import", response_model=FieldOut, status_code=201)
async def import_field(
    db: DB,
    user: Operator,
    file: Annotated[UploadFile, File(description="GeoJSON, KML or NMEA log")],
    name: Annotated[str, Form(min_length=1, max_length=200)],
    format: Annotated[str, Form(description="geojson | kml | nmea")] = "geojson",
) -> FieldOut:
    raw = await file.read(MAX_UPLOAD_BYTES + 1)
    if len(raw) > MAX_UPLOAD_BYTES:
        raise HTTPException(status.HTTP_413_CONTENT_TOO_LARGE, "file is larger than 5 MB")
    try:
        body = FieldIn(name=name, geometry={})
    except ValidationError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"name: {exc.errors()[0]['msg']}") from exc

    def parse_and_store() -> FieldOut:  # parsing is CPU work and storing database work: off the event loop
        try:
            geometry = parse_upload(raw, format)
        except GeometryError as exc:
            raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, f"{format} file: {exc}") from exc
        return field_out(_store(db, user.username, body.name, _validated(geometry)))

    return await run_sync(parse_and_store)


@router.get("/{field_id}/export")
def export_field(
    field_id: int, db: DB, _user: Viewer, format: Annotated[str, Query(pattern="^(geojson|kml)$")] = "geojson"
) -> Response:
    f = get_field(db, field_id)
    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in f.name)[:60] or "field"
    if format == "kml":
        return Response(
            to_kml(f.name, f.geometry),
            media_type="application/vnd.google-earth.kml+xml",
            headers={"Content-Disposition": f'attachment; filename="{safe}.kml"'},
        )
    feature = {
        "type": "Feature",
        "properties": {"id": f.id, "name": f.name, "area_m2": f.area_m2},
        "geometry": f.geometry,
    }
    return JSONResponse(
        feature,
        media_type="application/geo+json",
        headers={"Content-Disposition": f'attachment; filename="{safe}.geojson"'},
    )
