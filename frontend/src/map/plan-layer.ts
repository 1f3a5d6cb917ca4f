// A plan's path on the map. Plans of big fields have around 1e5 points, so segments are merged into one
// multi-polyline per style and drawn by a canvas renderer: a handful of canvas paths instead of
// thousands of SVG elements.

import L from "./leaflet";
import type { LineStringFeature, Plan, PlanSegmentProps } from "../types";
import { SwathCompass } from "./swath-compass";

export interface SegmentStyle {
  key: string;
  label: string;
  options: L.PolylineOptions;
}

/** Legend order; the first matching rule styles a segment. */
export const SEGMENT_STYLES: SegmentStyle[] = [
  { key: "reverse", label: "Reversing", options: { color: "#dc2626", weight: 2.5, dashArray: "5 4" } },
  { key: "swath", label: "Swath (cutting)", options: { color: "#15803d", weight: 2 } },
  { key: "headland", label: "Headland pass", options: { color: "#6d28d9", weight: 2.5 } },
  { key: "turn", label: "Turn", options: { color: "#ea580c", weight: 1.8 } },
  { key: "transit", label: "Transit (not cutting)", options: { color: "#64748b", weight: 1.8, dashArray: "2 5" } },
];

export function styleKey(p: Partial<PlanSegmentProps>): string {
  if (p.direction === "reverse") return "reverse";
  if (p.kind === "swath" || p.kind === "headland" || p.kind === "turn" || p.kind === "transit") {
    return p.kind === "swath" && p.cutting === false ? "transit" : p.kind;
  }
  return "transit";
}

export class PlanLayer {
  private readonly renderer = L.canvas({ padding: 0.3, tolerance: 4 });
  private readonly group = L.layerGroup();
  private planId: number | null = null;
  private readonly compass: SwathCompass;

  constructor(private readonly map: L.Map) {
    this.group.addTo(map);
    this.compass = new SwathCompass(map);
  }

  get shownPlanId(): number | null {
    return this.planId;
  }

  /** Draws the plan; returns the number of points drawn. */
  show(plan: Plan): number {
    this.clear();
    this.planId = plan.id;
    const buckets = new Map<string, L.LatLngTuple[][]>();
    let points = 0;
    let start: L.LatLngTuple | null = null;
    const features = (plan.geojson?.features ?? []) as LineStringFeature<PlanSegmentProps>[];
    for (const f of features) {
      if (f?.geometry?.type !== "LineString") continue;
      const line = f.geometry.coordinates.map(([lon, lat]) => [lat, lon] as L.LatLngTuple);
      if (line.length < 2) continue;
      start ??= line[0]!;
      points += line.length;
      const key = styleKey(f.properties ?? {});
      let bucket = buckets.get(key);
      if (!bucket) buckets.set(key, (bucket = []));
      bucket.push(line);
    }
    // draw the non-cutting kinds first, so swaths and reversing stay on top
    for (const style of [...SEGMENT_STYLES].reverse()) {
      const lines = buckets.get(style.key);
      if (!lines) continue;
      L.polyline(lines, { ...style.options, renderer: this.renderer, interactive: false, smoothFactor: 0.5 }).addTo(
        this.group,
      );
    }
    for (const r of plan.stats?.unmowed_regions ?? []) {
      if (!Array.isArray(r?.at) || r.at.length !== 2) continue;
      const [lon, lat] = r.at;
      L.circleMarker([lat, lon], {
        renderer: this.renderer,
        radius: 5,
        color: "#b91c1c",
        weight: 2,
        fillColor: "#fecaca",
        fillOpacity: 0.9,
      })
        .bindTooltip(`Left uncut: ${r.area_m2.toFixed(1)} m² (${r.reason})`)
        .addTo(this.group);
    }
    if (start) {
      L.circleMarker(start, {
        renderer: this.renderer,
        radius: 6,
        color: "#0f172a",
        weight: 2,
        fillColor: "#facc15",
        fillOpacity: 1,
      })
        .bindTooltip("Start")
        .addTo(this.group);
    }
    const bearing = plan.stats?.angle_deg;
    if (typeof bearing === "number" && Number.isFinite(bearing)) this.compass.show(bearing);
    return points;
  }

  clear(): void {
    this.group.clearLayers();
    this.compass.hide();
    this.planId = null;
  }

  fit(): void {
    const layers = this.group.getLayers() as L.Polyline[];
    let bounds: L.LatLngBounds | null = null;
    for (const l of layers) {
      if (l instanceof L.Polyline) bounds = bounds ? bounds.extend(l.getBounds()) : l.getBounds();
    }
    if (bounds?.isValid()) this.map.fitBounds(bounds, { padding: [30, 30], animate: false });
  }
}
