"""Headland passes: closed loops along the field boundary and around every exclusion zone.

Pass i runs at distance d_i = (i + 1/2) W from the boundary, so n passes mow a band n W wide: the ends of
the swaths and the zone where the mower changes lines. A loop must be drivable, so its curvature radius is
kept >= R on both sides:

- convex corners are rounded by a morphological opening with a disc of radius R;
- at a reflex corner of the field (and at every corner of an exclusion zone) the exact offset is an arc
  of radius d_i < R around the corner, too tight. A disc of radius R is removed there, centred behind the
  corner so that it just contains that arc; the loop then swings around the corner on a radius-R arc,
  the smallest detour the mower can drive. The dent it leaves beside the exact offset is
  (R - d_i)(1 - cos(phi / 2)) for a corner turning by phi, which is nothing for gentle corners.

The polygon operations approximate arcs by chords and leave small kinks where pieces meet, so the loops
are built with 10 % more than R (:data:`RADIUS_MARGIN`) and millimetre spikes are removed; the plan's
curvature check then finds every loop at R or wider.
"""

from __future__ import annotations

import math

import numpy as np
import shapely
from shapely.geometry import LinearRing, MultiPolygon, Polygon
from shapely.geometry.base import BaseGeometry
from shapely.geometry.polygon import orient

from backend.planning.geometry import CURVE_STEP_M, quad_segs_for

RADIUS_MARGIN = 1.1
SPIKE_CHORD_M = 0.01


def polygons_of(geom: BaseGeometry) -> list[Polygon]:
    if geom.is_empty:
        return []
    if isinstance(geom, Polygon):
        return [geom]
    if isinstance(geom, MultiPolygon):
        return list(geom.geoms)
    return [g for g in getattr(geom, "geoms", []) if isinstance(g, Polygon) and not g.is_empty]


def reflex_corners(field: Polygon) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Reflex corners of the field as seen from inside (every convex corner of a hole is one).

    Returns (vertices, bisectors pointing into the field, turning angles in radians).
    """
    field = orient(field, 1.0)
    verts, bis, turn = [], [], []
    for ring in [field.exterior, *field.interiors]:
        pts = np.asarray(ring.coords)[:-1]
        pts = pts[np.hypot(*(pts - np.roll(pts, 1, axis=0)).T) > 1e-12]  # repeated vertices
        if len(pts) < 3:
            continue
        e_in = pts - np.roll(pts, 1, axis=0)
        e_out = np.roll(pts, -1, axis=0) - pts
        e_in /= np.linalg.norm(e_in, axis=1, keepdims=True)
        e_out /= np.linalg.norm(e_out, axis=1, keepdims=True)
        cross = e_in[:, 0] * e_out[:, 1] - e_in[:, 1] * e_out[:, 0]
        dot = np.clip((e_in * e_out).sum(axis=1), -1.0, 1.0)
        reflex = cross < -1e-12
        n_in = np.column_stack([-e_in[:, 1], e_in[:, 0]])
        n_out = np.column_stack([-e_out[:, 1], e_out[:, 0]])
        b = n_in + n_out
        norm = np.linalg.norm(b, axis=1, keepdims=True)
        ok = reflex & (norm[:, 0] > 1e-9)
        verts.append(pts[ok])
        bis.append(b[ok] / norm[ok])
        turn.append(np.arccos(dot[ok]))
    if not verts:
        return np.empty((0, 2)), np.empty((0, 2)), np.empty(0)
    return np.vstack(verts), np.vstack(bis), np.concatenate(turn)


def pass_region(field: Polygon, offset: float, radius: float) -> BaseGeometry:
    """Region whose boundary is the drivable loop at ``offset`` from the field's edges (see module doc)."""
    radius = radius * RADIUS_MARGIN
    q = quad_segs_for(max(radius, offset), step=0.12)
    region: BaseGeometry = field.buffer(-offset, quad_segs=q)
    if region.is_empty:
        return region
    if offset < radius:
        verts, bis, _ = reflex_corners(field)
        if len(verts):
            centres = verts - (radius - offset) * bis
            # circumscribed polygons, so the chords never cut inside the true disc
            grown = radius / math.cos(math.pi / (4 * q))
            discs = shapely.buffer(shapely.points(centres), grown, quad_segs=q)
            region = region.difference(shapely.union_all(discs))
    if radius > 1e-3 and not region.is_empty:
        region = region.buffer(-radius, quad_segs=q).buffer(radius, quad_segs=q)
        region = _remove_cusps(region, radius, q)
    return region


#: a vertex turning more than this (radians) is a corner, not a step of a sampled arc
CUSP_ANGLE = 0.15


def _remove_cusps(region: BaseGeometry, radius: float, q: int, rounds: int = 3) -> BaseGeometry:
    """Bite a disc of radius R out of every sharp concave corner, then re-open.

    Where two pieces of an opening meet (between two trees, or two obstacles' detours) the loop has a
    concave cusp no mower can follow; the bite replaces it by a radius-R arc just inside it.
    """
    grown = radius / math.cos(math.pi / (4 * q))
    for _ in range(rounds):
        bites = []
        for poly in polygons_of(region):
            # GEOS leaves zigzags of a fraction of a millimetre where offset pieces meet: each turns by
            # up to 90 degrees and back, which is no corner; a bite there would tear the loop apart
            v, b, turn = reflex_corners(despiked(poly))
            sharp = turn > CUSP_ANGLE
            if sharp.any():
                bites.append(v[sharp] + (grown - 0.02) * b[sharp])
        if not bites:
            return region
        discs = shapely.buffer(shapely.points(np.vstack(bites)), grown, quad_segs=q)
        region = region.difference(shapely.union_all(discs))
        if region.is_empty:
            return region
        region = region.buffer(-radius, quad_segs=q).buffer(radius, quad_segs=q)
    return region


def remove_spikes(ring: np.ndarray) -> np.ndarray:
    """Drop vertices of a closed ring that turn sharply next to a chord shorter than 1 cm."""
    pts = ring[:-1]
    changed = True
    while changed and len(pts) > 4:
        changed = False
        prev, nxt = np.roll(pts, 1, axis=0), np.roll(pts, -1, axis=0)
        a, b = pts - prev, nxt - pts
        la, lb = np.hypot(*a.T), np.hypot(*b.T)
        cos = (a * b).sum(axis=1) / np.maximum(la * lb, 1e-30)
        bad = (cos < math.cos(0.3)) & (np.minimum(la, lb) < SPIKE_CHORD_M) | (la < 1e-9)
        if bad.any():
            pts = pts[~bad]
            changed = True
    return np.vstack([pts, pts[:1]])


#: chords longer than this are straights; shorter ones may lie on a curve and are split to CURVE_STEP_M
CURVE_CHORD_M = 2.0


def densify_curves(ring: np.ndarray, step: float = CURVE_STEP_M) -> np.ndarray:
    """Split every chord between ``step`` and :data:`CURVE_CHORD_M` long into pieces of ``step`` or
    less. Polygon operations keep their arcs' chords short, but where two arcs are cut against each
    other a chord of up to twice the arc step can remain; the plan's curves must be sampled finer."""
    d = np.diff(ring, axis=0)
    ln = np.hypot(d[:, 0], d[:, 1])
    parts = np.where((ln > step) & (ln < CURVE_CHORD_M), np.ceil(ln / step).astype(int), 1)
    if (parts == 1).all():
        return ring
    out = [ring[:1]]
    for i in range(len(d)):
        t = np.arange(1, parts[i] + 1)[:, None] / parts[i]
        out.append(ring[i] + t * d[i])
    return np.vstack(out)


def despiked(poly: Polygon) -> Polygon:
    """The polygon with :func:`remove_spikes` applied to every ring."""
    rings = [remove_spikes(np.asarray(r.coords)) for r in [poly.exterior, *poly.interiors]]
    return Polygon(rings[0], rings[1:])


def loops(region: BaseGeometry) -> list[tuple[np.ndarray, int]]:
    """Closed loops of a pass region: (coords, hole_index) with hole_index -1 for outer boundaries.

    Outer loops run counter-clockwise, loops around holes clockwise, so the field is always on the left.
    """
    out: list[tuple[np.ndarray, int]] = []
    for poly in polygons_of(region):
        poly = orient(poly, 1.0)
        out.append((densify_curves(remove_spikes(np.asarray(poly.exterior.coords))), -1))
        for j, ring in enumerate(poly.interiors):
            out.append((densify_curves(remove_spikes(np.asarray(ring.coords))), j))
    return out


def headland_loops(field: Polygon, cut_width: float, radius: float, passes: int) -> list[list[np.ndarray]]:
    """Loops of each pass, outermost first: ``result[i]`` lists the closed loops of pass i."""
    result = []
    for i in range(passes):
        region = pass_region(field, (i + 0.5) * cut_width, radius)
        if region.is_empty:
            break
        result.append([c for c, _ in loops(region) if LinearRing(c).length > 1e-6])
    return result


def inner_region(field: BaseGeometry, cut_width: float, passes: int, overlap: float) -> BaseGeometry:
    """What the swaths must cover: the field less the band mowed by ``passes`` headland passes."""
    if passes == 0:
        return field
    return field.buffer(-(passes * cut_width - overlap), quad_segs=quad_segs_for(passes * cut_width))


def safe_region(field: BaseGeometry, cut_width: float) -> BaseGeometry:
    """Where the cutter centre may go: footprint (disc of W/2) inside the field, with 0.1 mm to spare."""
    return field.buffer(-(cut_width / 2 + 1e-4), quad_segs=quad_segs_for(cut_width, 0.05))


__all__ = ["headland_loops", "inner_region", "loops", "pass_region", "reflex_corners", "safe_region"]
