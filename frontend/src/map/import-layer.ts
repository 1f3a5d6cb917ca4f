// The polygons of a boundary file being imported, drawn dashed on the map: the checked ones stronger, those
// that cannot be fields in grey.

import L from "./leaflet";
import type { ImportFeature } from "../types";
import { escapeText } from "./fields-layer";
import { toLatLngs } from "./geometry";

const CHECKED: L.PathOptions = { color: "#7c3aed", weight: 2, dashArray: "6 4", fillColor: "#a78bfa", fillOpacity: 0.25 };
const UNCHECKED: L.PathOptions = { color: "#7c3aed", weight: 1, dashArray: "2 4", fillOpacity: 0.04 };
const REFUSED: L.PathOptions = { color: "#6b7280", weight: 1, dashArray: "2 4", fillOpacity: 0.04 };

export class ImportLayer {
  private readonly group = L.featureGroup();
  private readonly layers = new Map<number, L.Polygon>();

  constructor(private readonly map: L.Map) {
    this.group.addTo(map);
  }

  /** Shows the file's polygons and fits the map to them. */
  show(features: ImportFeature[], onToggle: (index: number) => void): void {
    this.clear();
    for (const f of features) {
      if (!f.geometry) continue;
      const layer = L.polygon(toLatLngs(f.geometry), { ...UNCHECKED, pmIgnore: true });
      layer.bindTooltip(escapeText(f.name), { direction: "center", className: "mf-field-label" });
      if (!f.problem) layer.on("click", () => onToggle(f.index));
      layer.addTo(this.group);
      this.layers.set(f.index, layer);
    }
    const bounds = this.group.getBounds();
    if (bounds.isValid()) this.map.fitBounds(bounds, { padding: [40, 40], maxZoom: 19, animate: false });
  }

  /** Styles each polygon by whether it is checked (or cannot be imported). */
  mark(checked: ReadonlySet<number>, refused: ReadonlySet<number>): void {
    for (const [index, layer] of this.layers) {
      layer.setStyle(refused.has(index) ? REFUSED : checked.has(index) ? CHECKED : UNCHECKED);
    }
  }

  clear(): void {
    this.group.clearLayers();
    this.layers.clear();
  }
}
