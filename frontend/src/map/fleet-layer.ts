// Mowers on the map: an arrow rotated to the heading, the name, online state, and a trail of recent fixes.
//
// A fleet of 50 mowers at 5 Hz sends 250 samples a second. Samples are only noted when they arrive; the map
// is brought up to date once per animation frame (each marker moved and turned once, with its latest
// sample). Trails take their new points together every TRAIL_REDRAW_MS: redrawing a trail re-projects all
// of its points, and any change to the trails' canvas repaints and uploads it whole, so one frame a second
// does that work instead of every frame. Trails are drawn on one canvas of their own pane.

import L from "./leaflet";
import type { Mower, Telemetry } from "../types";

const TRAIL_POINTS = 3000;
const TRAIL_REDRAW_MS = 1000;

const ARROW_SVG =
  '<svg viewBox="-16 -16 32 32" width="32" height="32" aria-hidden="true">' +
  '<circle r="13" class="mf-mower-halo"/>' +
  '<path d="M0,-11 L7,8 L0,4 L-7,8 Z" class="mf-mower-arrow"/></svg>';

type MowerInfo = Pick<Mower, "name" | "online">;

interface MowerMarker {
  marker: L.Marker;
  trail: L.Polyline;
  points: L.LatLng[]; // the trail's points, drawn and not yet drawn
  drawn: number; // how many of them the trail shows
  heading: number | null; // the rotation shown
  // the latest sample and mower info not yet shown
  pending: { t: Telemetry | null | undefined; mower?: MowerInfo } | null;
}

function position(t: Telemetry | null | undefined): L.LatLng | null {
  if (!t || typeof t.lat !== "number" || typeof t.lon !== "number") return null;
  if (!Number.isFinite(t.lat) || !Number.isFinite(t.lon)) return null;
  return L.latLng(t.lat, t.lon);
}

export class FleetLayer {
  private readonly markers = new Map<string, MowerMarker>();
  private readonly group = L.layerGroup();
  private readonly trails = L.layerGroup();
  private readonly trailRenderer: L.Canvas;
  private focused: string | null = null;
  private following: string | null = null;
  private readonly followListeners: ((id: string | null) => void)[] = [];
  private frame: number | null = null;
  private trailsDrawnAt = 0; // performance.now()
  private trailTimer: number | undefined;

  constructor(
    private readonly map: L.Map,
    private readonly onClick: (id: string) => void,
  ) {
    const pane = map.createPane("mf-trails");
    pane.style.zIndex = "450"; // over fields, plans and mowed area (400), under markers (600)
    pane.style.pointerEvents = "none";
    this.trailRenderer = L.canvas({ pane: "mf-trails", padding: 0.2 });
    this.trails.addTo(map);
    this.group.addTo(map);
    // the operator moving the map takes it back from the mower being followed
    map.on("dragstart", () => this.follow(null));
  }

  /** Keeps a mower in the middle of the map as it drives (null: stop following). */
  follow(id: string | null): void {
    if (id === this.following) return;
    this.following = id;
    const mm = id === null ? undefined : this.markers.get(id);
    if (mm) this.map.setView(mm.marker.getLatLng(), Math.max(this.map.getZoom(), 18), { animate: false });
    for (const listener of this.followListeners) listener(id);
  }

  followed(): string | null {
    return this.following;
  }

  onFollow(listener: (id: string | null) => void): void {
    this.followListeners.push(listener);
  }

  /** Where the mowers are that report a position (invalid when none does). */
  bounds(): L.LatLngBounds {
    return L.latLngBounds([...this.markers.values()].map((mm) => mm.marker.getLatLng()));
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

  /** One telemetry sample (from the list or the live feed); shown at the next animation frame. */
  update(id: string, t: Telemetry | null | undefined, mower?: MowerInfo): void {
    const pos = position(t);
    let mm = this.markers.get(id);
    if (!mm) {
      if (!pos) return;
      mm = this.create(id, pos, mower);
    }
    mm.pending = { t, mower: mower ?? mm.pending?.mower };
    if (pos) {
      const last = mm.points[mm.points.length - 1];
      if (!last || !last.equals(pos, 1e-9)) mm.points.push(pos);
    }
    this.requestFrame();
  }

  focus(id: string): void {
    this.focused = id;
    for (const [mid, mm] of this.markers) mm.marker.getElement()?.classList.toggle("focused", mid === id);
    const mm = this.markers.get(id);
    if (mm) this.map.setView(mm.marker.getLatLng(), Math.max(this.map.getZoom(), 18));
  }

  clearTrail(id: string): void {
    const mm = this.markers.get(id);
    if (!mm) return;
    mm.points = [];
    mm.drawn = 0;
    mm.trail.setLatLngs([]);
  }

  private create(id: string, pos: L.LatLng, mower: MowerInfo | undefined): MowerMarker {
    const icon = L.divIcon({
      className: "mf-mower",
      html: `${ARROW_SVG}<span class="mf-mower-label"></span>`,
      iconSize: [32, 32],
      iconAnchor: [16, 16],
    });
    const marker = L.marker(pos, { icon, keyboard: true, title: mower?.name ?? id, zIndexOffset: 1000 });
    marker.on("click", () => this.onClick(id));
    marker.addTo(this.group);
    marker.getElement()?.setAttribute("data-mower-id", id);
    const trail = L.polyline([], {
      color: "#0e7490",
      weight: 2,
      opacity: 0.7,
      interactive: false,
      renderer: this.trailRenderer,
    });
    trail.addTo(this.trails);
    const mm: MowerMarker = { marker, trail, points: [], drawn: 0, heading: null, pending: null };
    this.markers.set(id, mm);
    return mm;
  }

  private requestFrame(): void {
    if (this.frame === null) this.frame = requestAnimationFrame(() => this.flush());
  }

  /** Shows what arrived since the last frame: each marker once, with its latest sample; the trails'
   * new points when their time has come. */
  private flush(): void {
    this.frame = null;
    const wait = this.trailsDrawnAt + TRAIL_REDRAW_MS - performance.now();
    let undrawn = false;
    for (const [id, mm] of this.markers) {
      if (mm.pending) {
        this.show(id, mm, mm.pending.t, mm.pending.mower);
        mm.pending = null;
      }
      if (mm.points.length > mm.drawn) {
        if (wait <= 0) this.drawTrail(mm);
        else undrawn = true;
      }
    }
    if (wait <= 0) this.trailsDrawnAt = performance.now();
    if (undrawn && this.trailTimer === undefined) {
      this.trailTimer = window.setTimeout(() => {
        this.trailTimer = undefined;
        this.requestFrame();
      }, wait);
    }
  }

  private show(id: string, mm: MowerMarker, t: Telemetry | null | undefined, mower?: MowerInfo): void {
    const pos = position(t);
    if (pos && !mm.marker.getLatLng().equals(pos, 1e-9)) {
      mm.marker.setLatLng(pos);
      if (this.following === id) this.map.panTo(pos, { animate: false });
    }
    const el = mm.marker.getElement();
    if (!el) return;
    el.dataset.mowerId = id;
    if (mower) el.classList.toggle("offline", !mower.online);
    el.classList.toggle("focused", this.focused === id);
    const label = el.querySelector<HTMLElement>(".mf-mower-label");
    if (label && mower && label.textContent !== mower.name) label.textContent = mower.name;
    const heading = t?.heading_deg;
    if (typeof heading === "number" && heading !== mm.heading) {
      mm.heading = heading;
      const svg = el.querySelector("svg");
      if (svg) svg.style.transform = `rotate(${heading}deg)`;
    }
  }

  private drawTrail(mm: MowerMarker): void {
    if (mm.points.length > TRAIL_POINTS) mm.points = mm.points.slice(-TRAIL_POINTS);
    mm.drawn = mm.points.length;
    mm.trail.setLatLngs(mm.points);
  }
}
