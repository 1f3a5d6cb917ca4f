// A fleet plan on the map: each mower's region in its own colour (an outline and a light fill, SVG so that
// each region is an element with its mower's name), each region's plan path in the same colour (merged into
// one canvas polyline per region: big fields have ~1e5 points), where each plan starts, and, while the
// fleet mission runs, what each mower has mowed.

import L from "./leaflet";
import { fleetColour, fleetColourName } from "../fleet-colours";
import { hasGeometry } from "./mission-layer";
import type { FleetPlan, GeoJsonObject, LineStringFeature, Plan, PlanSegmentProps } from "../types";

interface RegionLayers {
  path: L.LayerGroup;
  mowed: L.GeoJSON;
}

export class FleetPlanLayer {
  private readonly renderer = L.canvas({ padding: 0.3, tolerance: 4 });
  private readonly regions = L.featureGroup();
  private readonly paths = L.layerGroup();
  private readonly mowed = L.layerGroup();
  private readonly byPosition = new Map<number, RegionLayers>();
  private fleetPlan: FleetPlan | null = null;
  /** A followed fleet mission draws here: then choosing another field or plan leaves the regions. */
  pinned = false;

  constructor(private readonly map: L.Map) {
    this.mowed.addTo(map);
    this.regions.addTo(map);
    this.paths.addTo(map);
  }

  /** The fleet plan drawn now, or null. */
  get shown(): FleetPlan | null {
    return this.fleetPlan;
  }

  /** Draws the regions and start points of a fleet plan; `mowerName` names each region's mower. */
  show(fp: FleetPlan, mowerName: (id: string | null | undefined) => string): void {
    this.clear();
    this.fleetPlan = fp;
    for (const part of fp.plans) {
      const colour = fleetColour(part.position);
      const name = mowerName(part.mower_id);
      L.geoJSON(part.region as unknown as GeoJSON.GeoJsonObject, {
        style: () => ({ color: colour, weight: 2.5, fillColor: colour, fillOpacity: 0.12, className: "mf-fleet-region" }),
        interactive: true,
      })
        .bindTooltip(`Region ${part.position + 1} (${fleetColourName(part.position)}): ${name}`, { sticky: true })
        .eachLayer((l) => l.on("add", () => tagRegion(l, part.position, part.mower_id)))
        .addTo(this.regions);
      const [lon, lat] = part.start;
      L.circleMarker([lat, lon], { radius: 6, color: "#0f172a", weight: 2, fillColor: colour, fillOpacity: 1 })
        .bindTooltip(`${name} starts here`)
        .addTo(this.regions);
      const layers: RegionLayers = {
        path: L.layerGroup().addTo(this.paths),
        mowed: L.geoJSON(undefined, {
          style: () => ({ color: colour, weight: 0, fillColor: colour, fillOpacity: 0.5, className: "mf-fleet-mowed" }),
          interactive: false,
        }).addTo(this.mowed),
      };
      this.byPosition.set(part.position, layers);
    }
  }

  /** A region's coverage plan: cutting in its colour, the rest (turns, transits, reversing) dashed. */
  setPath(position: number, plan: Plan): void {
    const layers = this.byPosition.get(position);
    if (!layers) return;
    layers.path.clearLayers();
    const cutting: L.LatLngTuple[][] = [];
    const other: L.LatLngTuple[][] = [];
    for (const f of (plan.geojson?.features ?? []) as LineStringFeature<PlanSegmentProps>[]) {
      if (f?.geometry?.type !== "LineString" || f.geometry.coordinates.length < 2) continue;
      const line = f.geometry.coordinates.map(([lon, lat]) => [lat, lon] as L.LatLngTuple);
      const cuts = f.properties?.cutting !== false && f.properties?.direction !== "reverse" && f.properties?.kind !== "transit";
      (cuts ? cutting : other).push(line);
    }
    const colour = fleetColour(position);
    const options = { renderer: this.renderer, interactive: false, smoothFactor: 0.5, color: colour };
    if (other.length) L.polyline(other, { ...options, weight: 1.4, opacity: 0.7, dashArray: "3 5" }).addTo(layers.path);
    if (cutting.length) L.polyline(cutting, { ...options, weight: 1.8, opacity: 0.85 }).addTo(layers.path);
  }

  /** What one region's mission has mowed so far (null: nothing). */
  setMowed(position: number, coverage: GeoJsonObject | null): void {
    const layers = this.byPosition.get(position);
    if (!layers) return;
    layers.mowed.clearLayers();
    if (coverage && hasGeometry(coverage)) layers.mowed.addData(coverage as unknown as GeoJSON.GeoJsonObject);
  }

  clear(): void {
    this.regions.clearLayers();
    this.paths.clearLayers();
    this.mowed.clearLayers();
    this.byPosition.clear();
    this.fleetPlan = null;
    this.pinned = false;
  }

  fit(): void {
    const bounds = this.regions.getBounds();
    if (bounds.isValid()) this.map.fitBounds(bounds, { padding: [30, 30], animate: false });
  }
}

/** The region's SVG element says whose it is (for a test, a style sheet or a screen reader's tooltip). */
function tagRegion(layer: L.Layer, position: number, mowerId: string | null): void {
  const el = (layer as L.Path).getElement?.();
  if (!el) return;
  el.setAttribute("data-region", String(position));
  if (mowerId) el.setAttribute("data-mower-id", mowerId);
}
