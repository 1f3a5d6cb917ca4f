// The selected mower's state in one line over the map (the first mower until one is chosen): on a phone,
// where the fleet list is down in the sheet, it stays in view under the map tools and their stop button.

import type { AppContext } from "../context";
import { h, replaceChildren } from "../dom";
import { chipsOf } from "./fleet-panel";

const REFRESH_MS = 1000;

export class MowerStrip {
  readonly element: HTMLElement;
  private readonly name = h("span", { class: "strip-name", testid: "strip-mower" });
  private readonly chips = h("span", { class: "chips", testid: "strip-state" });
  private chosen: string | null = null;
  private signature = "";
  private timer: number | undefined;

  constructor(private readonly ctx: AppContext) {
    this.element = h("div", { class: "mower-strip", testid: "mower-strip", role: "status", "aria-label": "Selected mower" }, this.name, this.chips);
    ctx.bus.on("mower-focus", (id) => {
      this.chosen = id;
      this.render();
    });
    ctx.bus.on("mowers-changed", () => this.render());
  }

  start(): void {
    this.timer = window.setInterval(() => this.render(), REFRESH_MS);
  }

  stop(): void {
    window.clearInterval(this.timer);
  }

  private render(): void {
    const mowers = this.ctx.state.mowers;
    const m = mowers.find((x) => x.id === this.chosen) ?? mowers[0];
    const chips = m ? chipsOf(m).filter(([, , id]) => id !== "mower-speed") : [];
    const online: [string, string, string] | null = m ? [m.online ? "online" : "offline", m.online ? "good" : "bad", "strip-online"] : null;
    const all = online ? [online, ...chips] : [];
    const signature = JSON.stringify([m?.name, all]);
    if (signature === this.signature) return;
    this.signature = signature;
    this.name.textContent = m ? m.name : "No mower";
    replaceChildren(this.chips, ...all.map(([text, level, testid]) => h("span", { class: `chip ${level}`, testid }, text)));
  }
}
