// The default base layer: a metric grid drawn on a canvas, so the map is usable with no tiles at all.
// From zoom 9 up its lines are UTM eastings and northings (labelled in metres) in the zone of the view's
// centre, spaced 1-2-5 so they stay about 120 px apart; below that it is a lon/lat graticule in degrees.

import L from "./leaflet";
import { fromUtm, toUtm, zoneOf } from "./utm";

const TARGET_PX = 120;
const UTM_MIN_ZOOM = 9;
const DEGREE_STEPS = [0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1, 2, 5, 10, 15, 30];
const EQUATOR_M = 40_075_016.686;
const FONT = "11px system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif";

const COLORS = {
  minor: "rgba(60, 80, 70, 0.10)",
  major: "rgba(40, 70, 55, 0.28)",
  label: "#2d4a3c",
  halo: "rgba(240, 244, 238, 0.92)",
};

/** The one of 1, 2, 5 x 10^k nearest to `raw` (on a log scale). */
export function niceStep(raw: number): number {
  const base = 10 ** Math.floor(Math.log10(raw));
  const candidates = [1, 2, 5, 10].map((m) => m * base);
  return candidates.reduce((best, c) => (Math.abs(Math.log(c / raw)) < Math.abs(Math.log(best / raw)) ? c : best));
}

function groupDigits(v: number): string {
  return Math.round(v)
    .toString()
    .replace(/\B(?=(\d{3})+(?!\d))/g, "\u2009");
}

export class MetricGridLayer extends L.Layer {
  private canvas: HTMLCanvasElement | null = null;
  private pending = 0;
  /** What the grid shows now, for the legend and for tests. */
  description = "";

  override onAdd(map: L.Map): this {
    const pane = map.getPane("grid") ?? map.createPane("grid");
    pane.style.zIndex = "250";
    pane.style.pointerEvents = "none";
    this.canvas = L.DomUtil.create("canvas", "mf-grid-canvas", pane);
    this.canvas.dataset.testid = "grid-layer";
    map.on("move resize viewreset zoomend", this.schedule, this);
    map.on("zoomstart", this.hide, this);
    this.redraw();
    return this;
  }

  override onRemove(map: L.Map): this {
    map.off("move resize viewreset zoomend", this.schedule, this);
    map.off("zoomstart", this.hide, this);
    cancelAnimationFrame(this.pending);
    this.canvas?.remove();
    this.canvas = null;
    return this;
  }

  private hide(): void {
    if (this.canvas) this.canvas.style.visibility = "hidden";
  }

  private schedule(): void {
    if (this.pending) return;
    this.pending = requestAnimationFrame(() => {
      this.pending = 0;
      this.redraw();
    });
  }

  redraw(): void {
    const map = this._map;
    const canvas = this.canvas;
    if (!map || !canvas) return;
    const size = map.getSize();
    const dpr = window.devicePixelRatio || 1;
    canvas.width = Math.round(size.x * dpr);
    canvas.height = Math.round(size.y * dpr);
    canvas.style.width = `${size.x}px`;
    canvas.style.height = `${size.y}px`;
    L.DomUtil.setPosition(canvas, map.containerPointToLayerPoint([0, 0]));
    canvas.style.visibility = "visible";
    const ctx = canvas.getContext("2d");
    if (!ctx) return;
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, size.x, size.y);
    const centre = map.getCenter();
    if (map.getZoom() >= UTM_MIN_ZOOM && Math.abs(centre.lat) < 84) {
      this.drawUtm(map, ctx, size);
    } else {
      this.drawGraticule(map, ctx, size);
    }
  }

  private drawUtm(map: L.Map, ctx: CanvasRenderingContext2D, size: L.Point): void {
    const centre = map.getCenter();
    const zone = zoneOf(centre.lng, centre.lat);
    const mpp = (EQUATOR_M * Math.cos((centre.lat * Math.PI) / 180)) / (256 * 2 ** map.getZoom());
    const step = niceStep(mpp * TARGET_PX);
    const lead = Math.round(step / 10 ** Math.floor(Math.log10(step)));
    const minor = step / (lead === 2 ? 4 : 5);

    // the view's extent in UTM, from points along its edges
    let minE = Infinity;
    let maxE = -Infinity;
    let minN = Infinity;
    let maxN = -Infinity;
    for (let i = 0; i <= 4; i++) {
      for (const [x, y] of [
        [(size.x * i) / 4, 0],
        [(size.x * i) / 4, size.y],
        [0, (size.y * i) / 4],
        [size.x, (size.y * i) / 4],
      ] as const) {
        const ll = map.containerPointToLatLng([x, y]);
        const [e, n] = toUtm(ll.lng, ll.lat, zone);
        minE = Math.min(minE, e);
        maxE = Math.max(maxE, e);
        minN = Math.min(minN, n);
        maxN = Math.max(maxN, n);
      }
    }
    const toPx = (e: number, n: number): L.Point => {
      const [lon, lat] = fromUtm(e, n, zone);
      return map.latLngToContainerPoint([lat, lon]);
    };
    const line = (points: L.Point[]): void => {
      ctx.beginPath();
      points.forEach((p, i) => (i === 0 ? ctx.moveTo(p.x, p.y) : ctx.lineTo(p.x, p.y)));
      ctx.stroke();
    };
    const samples = 8;
    const eastings = (s: number): number[] => range(Math.ceil(minE / s) * s, maxE, s);
    const northings = (s: number): number[] => range(Math.ceil(minN / s) * s, maxN, s);
    const verticalLine = (e: number): L.Point[] =>
      Array.from({ length: samples + 1 }, (_, k) => toPx(e, minN + ((maxN - minN) * k) / samples));
    const horizontalLine = (n: number): L.Point[] =>
      Array.from({ length: samples + 1 }, (_, k) => toPx(minE + ((maxE - minE) * k) / samples, n));

    ctx.lineWidth = 1;
    ctx.strokeStyle = COLORS.minor;
    for (const e of eastings(minor)) line(verticalLine(e));
    for (const n of northings(minor)) line(horizontalLine(n));

    ctx.strokeStyle = COLORS.major;
    const eLabels: Array<[number, string]> = [];
    const nLabels: Array<[number, string]> = [];
    for (const e of eastings(step)) {
      const pts = verticalLine(e);
      line(pts);
      const x = crossing(pts, "y", 14);
      if (x !== null) eLabels.push([x, groupDigits(e)]);
    }
    for (const n of northings(step)) {
      const pts = horizontalLine(n);
      line(pts);
      const y = crossing(pts, "x", 6);
      if (y !== null) nLabels.push([y, groupDigits(n)]);
    }
    this.labels(ctx, eLabels, nLabels);
    this.description = `UTM ${zone.zone}${zone.south ? "S" : "N"} · grid ${formatStep(step)}`;
    this.corner(ctx, this.description);
  }

  private drawGraticule(map: L.Map, ctx: CanvasRenderingContext2D, size: L.Point): void {
    const b = map.getBounds();
    const degPerPx = (b.getEast() - b.getWest()) / size.x;
    const step = DEGREE_STEPS.find((s) => s >= degPerPx * TARGET_PX * 0.7) ?? 30;
    const south = Math.max(-85, b.getSouth());
    const north = Math.min(85, b.getNorth());
    ctx.lineWidth = 1;
    ctx.strokeStyle = COLORS.major;
    const eLabels: Array<[number, string]> = [];
    const nLabels: Array<[number, string]> = [];
    for (const lon of range(Math.ceil(b.getWest() / step) * step, b.getEast(), step)) {
      const p = map.latLngToContainerPoint([north, lon]);
      const q = map.latLngToContainerPoint([south, lon]);
      ctx.beginPath();
      ctx.moveTo(p.x, p.y);
      ctx.lineTo(q.x, q.y);
      ctx.stroke();
      eLabels.push([p.x, degreeLabel(lon, "E", "W", step)]);
    }
    for (const lat of range(Math.ceil(south / step) * step, north, step)) {
      const p = map.latLngToContainerPoint([lat, b.getWest()]);
      const q = map.latLngToContainerPoint([lat, b.getEast()]);
      ctx.beginPath();
      ctx.moveTo(p.x, p.y);
      ctx.lineTo(q.x, q.y);
      ctx.stroke();
      nLabels.push([p.y, degreeLabel(lat, "N", "S", step)]);
    }
    this.labels(ctx, eLabels, nLabels);
    this.description = `lon/lat · grid ${step}°`;
    this.corner(ctx, this.description);
  }

  private labels(ctx: CanvasRenderingContext2D, top: Array<[number, string]>, left: Array<[number, string]>): void {
    const blocked = this.controlRects();
    const free = (x: number, y: number, w: number, hgt: number): boolean =>
      !blocked.some((r) => x < r.right && x + w > r.left && y < r.bottom && y + hgt > r.top);
    ctx.font = FONT;
    ctx.fillStyle = COLORS.label;
    ctx.strokeStyle = COLORS.halo;
    ctx.lineWidth = 3;
    ctx.textBaseline = "top";
    ctx.textAlign = "center";
    for (const [x, text] of top) {
      const w = ctx.measureText(text).width;
      if (!free(x - w / 2, 4, w, 12)) continue;
      ctx.strokeText(text, x, 4);
      ctx.fillText(text, x, 4);
    }
    ctx.textAlign = "left";
    ctx.textBaseline = "middle";
    for (const [y, text] of left) {
      const w = ctx.measureText(text).width;
      if (y < 24 || !free(4, y - 6, w, 12)) continue; // keep clear of the top labels and the controls
      ctx.strokeText(text, 4, y);
      ctx.fillText(text, 4, y);
    }
  }

  /** Where the map's controls are, in container pixels: labels are not drawn under them. */
  private controlRects(): DOMRect[] {
    const container = this._map.getContainer();
    const origin = container.getBoundingClientRect();
    const parent = container.parentElement ?? container;
    return [...parent.querySelectorAll(".leaflet-control, .map-tools, .alert-banner:not([hidden])")].map((el) => {
      const r = el.getBoundingClientRect();
      return new DOMRect(r.left - origin.left - 4, r.top - origin.top - 4, r.width + 8, r.height + 8);
    });
  }

  /** What the grid is, just above the scale bar. */
  private corner(ctx: CanvasRenderingContext2D, text: string): void {
    const size = this._map.getSize();
    if (this.canvas) this.canvas.dataset.grid = text;
    ctx.font = FONT;
    ctx.textAlign = "left";
    ctx.textBaseline = "bottom";
    ctx.strokeStyle = COLORS.halo;
    ctx.lineWidth = 3;
    ctx.fillStyle = COLORS.label;
    ctx.strokeText(text, 10, size.y - 34);
    ctx.fillText(text, 10, size.y - 34);
  }
}

function range(start: number, end: number, step: number): number[] {
  const out: number[] = [];
  for (let v = start, i = 0; v <= end && i < 2000; i++, v = start + i * step) out.push(v);
  return out;
}

/** Where a polyline crosses the line axis = value (x of a crossing of y = value, or y of x = value). */
function crossing(pts: L.Point[], axis: "x" | "y", value: number): number | null {
  const other = axis === "y" ? "x" : "y";
  for (let i = 1; i < pts.length; i++) {
    const a = pts[i - 1]!;
    const b = pts[i]!;
    if ((a[axis] - value) * (b[axis] - value) <= 0 && a[axis] !== b[axis]) {
      const t = (value - a[axis]) / (b[axis] - a[axis]);
      return a[other] + t * (b[other] - a[other]);
    }
  }
  return null;
}

function formatStep(m: number): string {
  return m >= 1000 ? `${m / 1000} km` : `${m} m`;
}

function degreeLabel(v: number, pos: string, neg: string, step: number): string {
  const digits = step < 0.1 ? 2 : step < 1 ? 1 : 0;
  const rounded = Number(v.toFixed(digits));
  if (rounded === 0) return "0°";
  return `${Math.abs(rounded).toFixed(digits)}°${rounded > 0 ? pos : neg}`;
}

