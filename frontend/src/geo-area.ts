// Area of a lon/lat polygon on the sphere (for the preview of a drawing; the server's geodesic area is
// what is stored and shown once saved).

import type { FieldGeometry, Position } from "./types";

const R = 6_371_008.8;
const RAD = Math.PI / 180;

function ringArea(ring: Position[]): number {
  let sum = 0;
  const n = ring.length;
  if (n < 3) return 0;
  for (let i = 0; i < n; i++) {
    const [lon1, lat1] = ring[i]!;
    const [lon2, lat2] = ring[(i + 1) % n]!;
    sum += (lon2 - lon1) * RAD * (2 + Math.sin(lat1 * RAD) + Math.sin(lat2 * RAD));
  }
  return Math.abs((sum * R * R) / 2);
}

export function approxArea(g: FieldGeometry): number {
  const polys = g.type === "Polygon" ? [g.coordinates] : g.coordinates;
  let area = 0;
  for (const rings of polys) {
    rings.forEach((r, i) => (area += i === 0 ? ringArea(r) : -ringArea(r)));
  }
  return area;
}
