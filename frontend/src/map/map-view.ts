// The map itself: the metric grid base layer, optional tiles, scale bar, cursor position and "go to".

import L from "./leaflet";
import { MetricGridLayer } from "./grid-layer";
import { toUtm, zoneOf } from "./utm";

const VIEW_KEY = "mowfleet.view";

export interface MapView {
  map: L.Map;
  grid: MetricGridLayer;
}

export function createMap(container: HTMLElement, tileUrl: string): MapView {
  const map = L.map(container, {
    center: [20, 0],
    zoom: 2,
    minZoom: 2,
    maxZoom: 22,
    zoomControl: true,
    attributionControl: false,
    worldCopyJump: true,
  });
  restoreView(map);
  map.on("moveend", () => saveView(map));
  // the layout around the map can change its size (side bar, window): Leaflet must know
  new ResizeObserver(() => map.invalidateSize({ pan: false })).observe(container);

  const grid = new MetricGridLayer();
  grid.addTo(map);
  if (tileUrl) {
    const tiles = L.tileLayer(tileUrl, { maxNativeZoom: 19, maxZoom: 22 });
    tiles.addTo(map);
    L.control
      .layers({ "Map tiles": tiles, "Grid only": L.layerGroup() }, { "Metric grid": grid }, { position: "topright" })
      .addTo(map);
  }
  L.control.scale({ metric: true, imperial: false, maxWidth: 160, position: "bottomleft" }).addTo(map);
  addCursorReadout(map);
  return { map, grid };
}

function restoreView(map: L.Map): void {
  try {
    const raw = localStorage.getItem(VIEW_KEY);
    if (!raw) return;
    const v = JSON.parse(raw) as { lat: number; lng: number; zoom: number };
    if ([v.lat, v.lng, v.zoom].every(Number.isFinite)) map.setView([v.lat, v.lng], v.zoom, { animate: false });
  } catch {
    localStorage.removeItem(VIEW_KEY);
  }
}

function saveView(map: L.Map): void {
  const c = map.getCenter();
  localStorage.setItem(VIEW_KEY, JSON.stringify({ lat: c.lat, lng: c.lng, zoom: map.getZoom() }));
}

function addCursorReadout(map: L.Map): void {
  const Readout = L.Control.extend({
    onAdd(): HTMLElement {
      const el = L.DomUtil.create("div", "mf-readout");
      el.dataset.testid = "cursor-position";
      map.on("mousemove", (e: L.LeafletMouseEvent) => {
        const { lat, lng } = e.latlng.wrap();
        const zone = zoneOf(lng, lat);
        const [east, north] = toUtm(lng, lat, zone);
        el.textContent =
          `${lat.toFixed(6)}, ${lng.toFixed(6)}  ·  UTM ${zone.zone}${zone.south ? "S" : "N"} ` +
          `${east.toFixed(1)} E ${north.toFixed(1)} N`;
      });
      map.on("mouseout", () => (el.textContent = ""));
      return el;
    },
  });
  new Readout({ position: "bottomright" }).addTo(map);
}

/** Parses "lat, lon" (decimal degrees) as typed by an operator; null when it is not a position. */
export function parseLatLon(text: string): L.LatLng | null {
  const m = /^\s*(-?\d+(?:\.\d+)?)\s*[,;\s]\s*(-?\d+(?:\.\d+)?)\s*$/.exec(text);
  if (!m) return null;
  const lat = Number(m[1]);
  const lon = Number(m[2]);
  if (Math.abs(lat) > 90 || Math.abs(lon) > 180) return null;
  return L.latLng(lat, lon);
}
