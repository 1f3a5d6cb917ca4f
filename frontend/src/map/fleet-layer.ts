// Mowers on the map: an arrow rotated to the heading, the name, online state, and a trail of recent fixes.

import L from "./leaflet";
import type { Mower, Telemetry } from "../types";

const TRAIL_POINTS = 3000;

const ARROW_SVG =
  '<svg viewBox="-16 -16 32 32" width="32" height="32" aria-hidden="true">' +
  '<circle r="13" class="mf-mower-halo"/>' +
  '<path d="M0,-11 L7,8 L0,4 L-7,8 Z" class="mf-mower-arrow"/></svg>';

interface MowerMarker {
  marker: L.Marker;
  trail: L.Polyline;
}

function position(t: Telemetry | null | undefined): L.LatLngTuple | null {
  if (!t || typeof t.lat !== "number" || typeof t.lon !== "number") return null;
  if (!Number.isFinite(t.lat) || !Number.isFinite(t.lon)) return null;
  return [t.lat, t.lon];
}

export class FleetLayer {
  private readonly markers = new Map<string, MowerMarker>();
  private readonly group = L.layerGroup();
  private readonly trails = L.layerGroup();
  private focused: string | null = null;

  constructor(
    private readonly map: L.Map,
    private readonly onClick: (id: string) => void,
  ) {
    this.trails.addTo(map);
    this.group.addTo(map);
  }

  /** Brings markers in line with the fleet list (adds, moves, removes). */
  setMowers(mowers: Mower[]): void {
    const seen = new Set<string>();
    for (const m of mowers) {
      seen.add(m.id);
      this.update(m.id, m.telemetry, m);
    }
    for (const [id, mm] of this.markers) {
      if (!seen.has(id)) {
        mm.marker.remove();
        mm.trail.remove();
        this.markers.delete(id);
      }
    }
  }

  /** One telemetry sample (from the list or the live feed). */
  update(id: string, t: Telemetry | null | undefined, mower?: Pick<Mower, "name" | "online">): void {
    const pos = position(t);
    let mm = this.markers.get(id);
    if (!mm) {
      if (!pos) return;
      const icon = L.divIcon({
        className: "mf-mower",
        html: `${ARROW_SVG}<span class="mf-mower-label"></span>`,
        iconSize: [32, 32],
        iconAnchor: [16, 16],
      });
      const marker = L.marker(pos, { icon, keyboard: true, title: mower?.name ?? id, zIndexOffset: 1000 });
      marker.on("click", () => this.onClick(id));
      marker.addTo(this.group);
      const trail = L.polyline([], { color: "#0e7490", weight: 2, opacity: 0.7, interactive: false });
      trail.addTo(this.trails);
      mm = { marker, trail };
      this.markers.set(id, mm);
    }
    const el = mm.marker.getElement();
    if (el) {
      el.dataset.mowerId = id;
      el.classList.toggle("offline", mower ? !mower.online : el.classList.contains("offline"));
      el.classList.toggle("focused", this.focused === id);
      const label = el.querySelector(".mf-mower-label");
      if (label && mower) label.textContent = mower.name;
      const svg = el.querySelector("svg");
      if (svg && typeof t?.heading_deg === "number") svg.style.transform = `rotate(${t.heading_deg}deg)`;
    }
    if (pos) {
      const last = mm.marker.getLatLng();
      mm.marker.setLatLng(pos);
      if (!last.equals(pos, 1e-9)) {
        mm.trail.addLatLng(pos);
        const pts = mm.trail.getLatLngs() as L.LatLng[];
        if (pts.length > TRAIL_POINTS) mm.trail.setLatLngs(pts.slice(-TRAIL_POINTS));
      }
    }
  }

  focus(id: string): void {
    this.focused = id;
    for (const [mid, mm] of this.markers) mm.marker.getElement()?.classList.toggle("focused", mid === id);
    const mm = this.markers.get(id);
    if (mm) this.map.setView(mm.marker.getLatLng(), Math.max(this.map.getZoom(), 18));
  }

  clearTrail(id: string): void {
    this.markers.get(id)?.trail.setLatLngs([]);
  }
}
