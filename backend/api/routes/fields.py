"""Fields: CRUD as GeoJSON (WGS84), import from boundary files (GeoJSON, KML, KMZ, Shapefile, GeoPackage, GPX,
NMEA) with a preview of their polygons, export as GeoJSON / KML."""

from __future__ import annotations

from typing import Annotated

from anyio.to_thread import run_sync
from fastapi import APIRouter, File, Form, HTTPException, Query, Request, UploadFile, status
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, Response
from pydantic import ValidationError
from sqlalchemy import select
from sqlalchemy.orm import Session

from backend.api.deps import DB, Operator, Viewer, in_session
from backend.api.field_http import field_out, get_field, validated
from backend.api.schemas import FieldIn, FieldOut, ImportFeatureOut, ImportPreviewOut
from backend.db.models import FieldRecord
from backend.fields import store
from backend.fields.formats import to_kml
from backend.fields.imports import Candidate, candidates, choose
from backend.fields.validation import GeometryError

router = APIRouter(prefix="/fields", tags=["fields"])

MAX_UPLOAD_BYTES = 5 * 1024 * 1024


@router.post("", response_model=FieldOut, status_code=201)
def create_field(body: FieldIn, db: DB, user: Operator) -> FieldOut:
    return field_out(store.create_field(db, user.username, body.name, validated(body.geometry)))


def _fields(db: Session) -> list[FieldOut]:
    return [field_out(f) for f in db.scalars(select(FieldRecord).order_by(FieldRecord.id))]


@router.get("", response_model=list[FieldOut])
async def list_fields(request: Request, _user: Viewer) -> list[FieldOut]:
    return await in_session(request, _fields)


@router.get("/{field_id}", response_model=FieldOut)
async def read_field(request: Request, field_id: int, _user: Viewer) -> FieldOut:
    return await in_session(request, lambda db: field_out(get_field(db, field_id)))


@router.put("/{field_id}", response_model=FieldOut)
def update_field(field_id: int, body: FieldIn, db: DB, user: Operator) -> FieldOut:
    f = get_field(db, field_id)
    return field_out(store.update_field(db, f, user.username, body.name, validated(body.geometry)))


@router.delete("/{field_id}", status_code=204)
def delete_field(field_id: int, db: DB, user: Operator) -> None:
    store.delete_field(db, get_field(db, field_id), user.username)


async def _read_upload(file: UploadFile) -> bytes:
    raw = await file.read(MAX_UPLOAD_BYTES + 1)
    if len(raw) > MAX_UPLOAD_BYTES:
        raise HTTPException(status.HTTP_413_CONTENT_TOO_LARGE, "file is larger than 5 MB")
    return raw


def _candidates(raw: bytes, fmt: str | None, filename: str | None) -> tuple[str, list[Candidate]]:
    try:
        return candidates(raw, fmt, filename)
    except GeometryError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(exc)) from exc


def _clean_file_name(name: str) -> str:
    return " ".join("".join(c if ord(c) >= 32 else " " for c in name).split())[:200] or "imported field"


FILE_DOC = "GeoJSON, KML, KMZ, zipped Shapefile, GeoPackage, GPX track or NMEA log"
NAME_DOC = "the field's name (one field), or a prefix to the names in the file (several)"
FORMAT_DOC = "geojson | kml | kmz | shapefile | gpkg | gpx | nmea; detected from the content when omitted"


@router.post("/import/preview", response_model=ImportPreviewOut)
async def preview_import(
    _user: Operator,
    file: Annotated[UploadFile, File(description=FILE_DOC)],
    format: Annotated[str | None, Form(description=FORMAT_DOC)] = None,
) -> ImportPreviewOut:
    """Every polygon of the file (not points or lines): name, area, and whether it can be a field."""
    fmt, cands = await run_in_threadpool(_candidates, await _read_upload(file), format, file.filename)
    return ImportPreviewOut(
        format=fmt,
        features=[
            ImportFeatureOut(
                index=c.index,
                name=_clean_file_name(c.name),
                area_m2=c.valid.area_m2 if c.valid else None,
                geometry_type=c.geometry_type,
                source=c.source,  # type: ignore[arg-type]
                geometry=c.valid.geometry if c.valid else None,
                problem=c.problem,
            )
            for c in cands
        ],
    )


@router.post("/import", response_model=FieldOut | list[FieldOut], status_code=201)
async def import_field(
    db: DB,
    user: Operator,
    file: Annotated[UploadFile, File(description=FILE_DOC)],
    name: Annotated[str | None, Form(max_length=200, description=NAME_DOC)] = None,
    format: Annotated[str | None, Form(description=FORMAT_DOC)] = None,
    feature: Annotated[list[int] | None, Form(description="a polygon's index (repeatable)")] = None,
    take_all: Annotated[bool, Form(alias="all", description="import every polygon of the file")] = False,
) -> FieldOut | list[FieldOut]:
    """One field per chosen polygon, all in one transaction. A file with one polygon needs no choice; with
    several, `feature` or `all=true` says which (the answer is a list with `all` or several `feature`)."""
    raw = await _read_upload(file)
    prefix = None
    if name is not None:
        try:
            prefix = FieldIn(name=name, geometry={}).name
        except ValidationError as exc:
            detail = f"name: {exc.errors()[0]['msg']}"
            raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, detail) from exc
    fmt, cands = await run_in_threadpool(_candidates, raw, format, file.filename)
    try:
        picked = choose(cands, fmt, feature or [], take_all)
    except GeometryError as exc:
        raise HTTPException(status.HTTP_422_UNPROCESSABLE_CONTENT, str(exc)) from exc

    def named(c: Candidate) -> str:
        own = _clean_file_name(c.name)
        if prefix is None:
            return own
        return prefix if len(picked) == 1 else f"{prefix} — {own}"[:200]

    def add_all() -> list[FieldOut]:  # database work: off the event loop
        made = [store.add_field(db, user.username, named(c), c.valid) for c in picked if c.valid is not None]
        db.commit()
        return [field_out(f) for f in made]

    out = await run_sync(add_all)
    return out if take_all or len(feature or []) > 1 else out[0]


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
