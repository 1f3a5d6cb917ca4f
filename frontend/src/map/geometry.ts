// Conversions between GeoJSON field geometry (lon/lat, closed rings) and Leaflet lat/lng arrays (open rings).

import L from "./leaflet";
import type { FieldGeometry, Position } from "../types";

export type Ring = L.LatLng[];

function openRing(ring: Position[]): Ring {
  const pts = ring.map(([lon, lat]) => L.latLng(lat, lon));
  if (pts.length > 1 && pts[0]!.equals(pts[pts.length - 1]!, 0)) pts.pop();
  return pts;
}

export function closedRing(ring: Ring): Position[] {
  const coords: Position[] = ring.map((p) => [p.lng, p.lat]);
  if (coords.length > 0) coords.push([...coords[0]!] as Position);
  return coords;
}

/** Leaflet lat/lngs of a field: rings of a Polygon, or polygons of rings of a MultiPolygon. */
export function toLatLngs(g: FieldGeometry): Ring[] | Ring[][] {
  return g.type === "Polygon" ? g.coordinates.map(openRing) : g.coordinates.map((poly) => poly.map(openRing));
}

function isRing(v: unknown): v is Ring {
  return Array.isArray(v) && (v.length === 0 || v[0] instanceof L.LatLng);
}

/** The GeoJSON geometry of a Leaflet polygon, full precision. */
export function fromPolygon(layer: L.Polygon): FieldGeometry {
  const latlngs = layer.getLatLngs() as unknown[];
  if (isRing(latlngs)) return { type: "Polygon", coordinates: [closedRing(latlngs)] };
  const first = latlngs[0];
  if (isRing(first)) return { type: "Polygon", coordinates: (latlngs as Ring[]).map(closedRing) };
  const polys = (latlngs as Ring[][]).map((rings) => rings.map(closedRing));
  return polys.length === 1 ? { type: "Polygon", coordinates: polys[0]! } : { type: "MultiPolygon", coordinates: polys };
}

/** Even-odd point in ring test in lon/lat (fine at field scale). */
function inRing(lon: number, lat: number, ring: Position[]): boolean {
  let inside = false;
  for (let i = 0, j = ring.length - 1; i < ring.length; j = i++) {
    const [xi, yi] = ring[i]!;
    const [xj, yj] = ring[j]!;
    if (yi > lat !== yj > lat && lon < ((xj - xi) * (lat - yi)) / (yj - yi) + xi) inside = !inside;
  }
  return inside;
}

/** The field with `hole` added as an exclusion zone of the polygon whose boundary holds its first corner. */
export function withHole(g: FieldGeometry, hole: Position[]): FieldGeometry {
  const [lon, lat] = hole[0]!;
  if (g.type === "Polygon") return { type: "Polygon", coordinates: [...g.coordinates, hole] };
  const k = g.coordinates.findIndex((poly) => inRing(lon, lat, poly[0]!));
  const target = k < 0 ? 0 : k;
  return {
    type: "MultiPolygon",
    coordinates: g.coordinates.map((poly, i) => (i === target ? [...poly, hole] : poly)),
  };
}

export function vertexCount(g: FieldGeometry): number {
  const polys = g.type === "Polygon" ? [g.coordinates] : g.coordinates;
  return polys.reduce((n, rings) => n + rings.reduce((m, r) => m + Math.max(0, r.length - 1), 0), 0);
}

export function holeCount(g: FieldGeometry): number {
  const polys = g.type === "Polygon" ? [g.coordinates] : g.coordinates;
  return polys.reduce((n, rings) => n + rings.length - 1, 0);
}
