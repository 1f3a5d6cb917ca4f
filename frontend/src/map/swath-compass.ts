// The direction a shown plan's swaths run, on the map: a double arrow turned to the bearing (clockwise from
// north, the planner's convention) with the bearing written out.

import L from "./leaflet";
import { formatBearing } from "../format";

export class SwathCompass {
  private readonly control: L.Control;
  private readonly el: HTMLElement;
  private readonly arrow: SVGElement;
  private readonly text: HTMLElement;
  private shown = false;

  constructor(private readonly map: L.Map) {
    this.el = L.DomUtil.create("div", "mf-swath-compass");
    this.el.dataset.testid = "swath-compass";
    this.el.innerHTML =
      '<svg viewBox="-20 -20 40 40" width="40" height="40" aria-hidden="true">' +
      '<circle r="18" class="mf-compass-ring"/><text y="-12" class="mf-compass-n">N</text>' +
      '<g class="mf-compass-arrow"><path d="M0,-11 L0,14 M-4,-6 L0,-11 L4,-6 M-4,9 L0,14 L4,9"/></g></svg>' +
      '<span class="mf-compass-text"></span>';
    this.arrow = this.el.querySelector(".mf-compass-arrow") as SVGElement;
    this.text = this.el.querySelector(".mf-compass-text") as HTMLElement;
    const el = this.el;
    const Compass = L.Control.extend({ onAdd: () => el });
    this.control = new Compass({ position: "bottomright" });
  }

  show(bearingDeg: number): void {
    this.arrow.setAttribute("transform", `rotate(${bearingDeg})`);
    this.text.textContent = `Swaths ${formatBearing(bearingDeg)}`;
    this.el.dataset.bearing = String(bearingDeg);
    if (!this.shown) this.control.addTo(this.map);
    this.shown = true;
  }

  hide(): void {
    if (this.shown) this.control.remove();
    this.shown = false;
  }
}
