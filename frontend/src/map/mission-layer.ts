// A mission on the map: the area mowed so far (coverage polygons), the track driven and, once it has
// ended, what of the field it missed.

import L from "./leaflet";
import type { GeoJsonObject } from "../types";

export class MissionLayer {
  private readonly coverage = L.geoJSON(undefined, {
    style: () => ({ color: "#16a34a", weight: 0, fillColor: "#22c55e", fillOpacity: 0.35 }),
    interactive: false,
  });
  private readonly missed = L.geoJSON(undefined, {
    style: () => ({ color: "#c2410c", weight: 1, dashArray: "4 3", fillColor: "#f97316", fillOpacity: 0.45, className: "mf-missed" }),
    interactive: false,
  });
  private readonly track = L.geoJSON(undefined, {
    style: () => ({ color: "#0e7490", weight: 2, opacity: 0.9 }),
    interactive: false,
  });

  constructor(map: L.Map) {
    this.coverage.addTo(map);
    this.missed.addTo(map);
    this.track.addTo(map);
  }

  setCoverage(fc: GeoJsonObject | null): void {
    this.coverage.clearLayers();
    if (fc && hasGeometry(fc)) this.coverage.addData(fc as unknown as GeoJSON.GeoJsonObject);
  }

  /** What of the field a finished mission did not mow (null: nothing shown). */
  setMissed(fc: GeoJsonObject | null): void {
    this.missed.clearLayers();
    if (fc && hasGeometry(fc)) this.missed.addData(fc as unknown as GeoJSON.GeoJsonObject);
  }

  setTrack(fc: GeoJsonObject | null): void {
    this.track.clearLayers();
    if (fc && hasGeometry(fc)) this.track.addData(fc as unknown as GeoJSON.GeoJsonObject);
  }

  clear(): void {
    this.setCoverage(null);
    this.setMissed(null);
    this.setTrack(null);
  }
}

/** Leaflet throws on a Feature whose geometry has no coordinates (nothing mowed yet). */
export function hasGeometry(obj: GeoJsonObject): boolean {
  if (obj.type === "FeatureCollection") return Array.isArray(obj.features) && obj.features.length > 0;
  const geometry = (obj.type === "Feature" ? obj.geometry : obj) as { coordinates?: unknown } | null;
  return Array.isArray(geometry?.coordinates) && geometry.coordinates.length > 0;
}
