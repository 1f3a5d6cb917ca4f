// The fields on the map: one polygon each (holes are exclusion zones), selection, and drawing and
// vertex editing through leaflet-geoman.

import L from "./leaflet";
import "./geoman";
import type { Field, FieldGeometry, Position } from "../types";
import { closedRing, fromPolygon, toLatLngs, type Ring } from "./geometry";

const STYLE: L.PathOptions = { color: "#2f6f4f", weight: 2, fillColor: "#5fb37f", fillOpacity: 0.18 };
const SELECTED: L.PathOptions = { color: "#1f5fbf", weight: 3, fillColor: "#5f95e0", fillOpacity: 0.16 };
const DRAFT: L.PathOptions = { color: "#c2410c", weight: 2, dashArray: "6 4", fillColor: "#fb923c", fillOpacity: 0.15 };

export class FieldsLayer {
  private readonly group = L.featureGroup();
  private readonly layers = new Map<number, L.Polygon>();
  private selected: number | null = null;
  private draft: L.Polygon | null = null;
  private editing: number | null = null;
  private onCreate: ((layer: L.Polygon) => void) | null = null;

  constructor(
    private readonly map: L.Map,
    private readonly onSelect: (id: number) => void,
  ) {
    this.group.addTo(map);
    map.pm.setGlobalOptions({ snappable: true, snapDistance: 12, allowSelfIntersection: true });
    map.on("pm:create", (e) => {
      const layer = (e as unknown as { layer: L.Layer }).layer;
      const handler = this.onCreate;
      this.onCreate = null;
      if (handler && layer instanceof L.Polygon) handler(layer);
      else layer.remove();
    });
    map.on("pm:drawend", () => this.setDrawing(false));
  }

  setFields(fields: Field[]): void {
    const seen = new Set<number>();
    for (const f of fields) {
      seen.add(f.id);
      if (this.editing === f.id) continue; // keep the operator's unsaved edits on screen
      let layer = this.layers.get(f.id);
      const latlngs = toLatLngs(f.geometry);
      if (layer) {
        layer.setLatLngs(latlngs);
        layer.setTooltipContent(escapeText(f.name));
      } else {
        layer = L.polygon(latlngs, { ...STYLE, pmIgnore: false });
        layer.bindTooltip(escapeText(f.name), { permanent: true, direction: "center", className: "mf-field-label" });
        layer.on("click", () => {
          if (this.onCreate === null && this.editing === null) this.onSelect(f.id);
        });
        layer.addTo(this.group);
        this.layers.set(f.id, layer);
      }
    }
    for (const [id, layer] of this.layers) {
      if (!seen.has(id)) {
        layer.remove();
        this.layers.delete(id);
      }
    }
    this.restyle();
  }

  select(id: number | null): void {
    this.selected = id;
    this.restyle();
  }

  private restyle(): void {
    for (const [id, layer] of this.layers) {
      layer.setStyle(id === this.selected ? SELECTED : STYLE);
      if (id === this.selected) layer.bringToFront();
    }
  }

  /** Fits the view to one field, or to all of them. */
  fit(id?: number): void {
    const bounds = id !== undefined ? this.layers.get(id)?.getBounds() : this.group.getBounds();
    if (bounds?.isValid()) this.map.fitBounds(bounds, { padding: [40, 40], maxZoom: 19, animate: false });
  }

  /** Where the fields are (invalid when there are none). */
  bounds(): L.LatLngBounds {
    return this.group.getBounds();
  }

  hasFields(): boolean {
    return this.layers.size > 0;
  }

  /** Starts drawing a polygon with clicks; the first corner clicked again finishes it. */
  private draw(style: L.PathOptions, done: (layer: L.Polygon) => void): void {
    this.cancelDraw();
    this.onCreate = (layer) => {
      this.setDrawing(false);
      done(layer);
    };
    this.setDrawing(true);
    this.map.pm.enableDraw("Polygon", {
      pathOptions: style,
      templineStyle: { color: style.color ?? "#c2410c" },
      hintlineStyle: { color: style.color ?? "#c2410c", dashArray: [4, 4] },
      allowSelfIntersection: true,
      finishOn: null,
    });
  }

  cancelDraw(): void {
    this.onCreate = null;
    this.setDrawing(false);
    this.map.pm.disableDraw();
  }

  /** While drawing, mower markers let clicks through to the map: every click places a corner. */
  private setDrawing(on: boolean): void {
    this.map.getContainer().classList.toggle("mf-drawing", on);
  }

  isDrawing(): boolean {
    return this.onCreate !== null;
  }

  /** Draws a new field; the result stays on the map as an editable draft until saved or cleared.
   * `changed` is called whenever the operator moves, adds or removes a corner of the draft. */
  drawField(done: () => void, changed: () => void): void {
    this.clearDraft();
    this.draw(DRAFT, (layer) => {
      layer.setStyle(DRAFT);
      this.draft = layer;
      layer.pm.enable({ allowSelfIntersection: true, snappable: true });
      layer.on("pm:edit", changed);
      done();
    });
  }

  /** Draws an exclusion zone; hands over its closed ring and takes it off the map. */
  drawHole(done: (ring: Position[]) => void): void {
    this.draw({ ...DRAFT, color: "#9f1239", fillColor: "#fda4af" }, (layer) => {
      const latlngs = layer.getLatLngs() as Ring[];
      layer.remove();
      done(closedRing(latlngs[0] ?? []));
    });
  }

  draftGeometry(): FieldGeometry | null {
    return this.draft ? fromPolygon(this.draft) : null;
  }

  clearDraft(): void {
    if (this.draft) {
      this.draft.pm.disable();
      this.draft.remove();
      this.draft = null;
    }
  }

  /** Lets the operator drag, add (click a midpoint) and remove (right-click) vertices of a field. */
  startEdit(id: number): void {
    this.stopEdit();
    const layer = this.layers.get(id);
    if (!layer) return;
    this.editing = id;
    layer.pm.enable({ allowSelfIntersection: true, snappable: true, removeLayerBelowMinVertexCount: false });
  }

  isEditing(id: number): boolean {
    return this.editing === id;
  }

  editedGeometry(id: number): FieldGeometry | null {
    const layer = this.layers.get(id);
    return layer ? fromPolygon(layer) : null;
  }

  /** Ends vertex editing; pass the stored field to put its shape back (cancel). */
  stopEdit(restore?: Field): void {
    if (this.editing === null) return;
    const layer = this.layers.get(this.editing);
    layer?.pm.disable();
    if (layer && restore) layer.setLatLngs(toLatLngs(restore.geometry));
    this.editing = null;
  }
}

/** Text made safe for a Leaflet tooltip, which takes HTML. */
export function escapeText(s: string): string {
  const el = document.createElement("span");
  el.textContent = s;
  return el.innerHTML;
}
