// Alerts from the mowers (fix lost, obstacle, link lost, low battery) stay in a banner over the map until
// an operator acknowledges them.

import { type AppContext } from "../context";
import { h, replaceChildren } from "../dom";
import { formatTime } from "../format";
import type { Alert } from "../types";

const KIND_LABELS: Record<string, string> = {
  fix_lost: "RTK fix lost",
  obstacle: "Obstacle",
  link_lost: "Link lost",
  low_battery: "Low battery",
  low_fuel: "Low fuel",
  estop: "Emergency stop",
};

export function kindLabel(kind: string): string {
  return KIND_LABELS[kind] ?? kind.replace(/_/g, " ");
}

export class AlertsBanner {
  readonly element = h("div", { class: "alert-banner", testid: "alert-banner", role: "alert", hidden: true });
  readonly counter = h("span", { class: "alert-count", testid: "alert-count", hidden: true });
  private readonly open: Alert[] = [];

  constructor(private readonly ctx: AppContext) {
    ctx.bus.on("alert", (a) => this.add(a));
  }

  add(alert: Alert): void {
    if (this.open.some((a) => a.key === alert.key)) return;
    this.open.unshift(alert);
    this.render();
  }

  private acknowledge(key: string): void {
    const i = this.open.findIndex((a) => a.key === key);
    if (i >= 0) this.open.splice(i, 1);
    this.render();
  }

  private render(): void {
    this.element.hidden = this.open.length === 0;
    this.counter.hidden = this.open.length === 0;
    this.counter.textContent = `${this.open.length} alert${this.open.length === 1 ? "" : "s"}`;
    replaceChildren(
      this.element,
      ...this.open.slice(0, 5).map((a) =>
        h(
          "div",
          { class: `alert-item alert-${a.kind}`, testid: "alert-item", "data-alert-kind": a.kind },
          h("strong", {}, kindLabel(a.kind)),
          h(
            "span",
            { class: "alert-text", onclick: () => a.mower_id && this.ctx.bus.emit("mower-focus", a.mower_id) },
            `${this.ctx.state.mowerName(a.mower_id)}${a.message ? ` — ${a.message}` : ""} · ${formatTime(a.at)}`,
          ),
          h("button", { testid: "alert-ack", onclick: () => this.acknowledge(a.key) }, "Acknowledge"),
        ),
      ),
      this.open.length > 5 ? h("div", { class: "alert-more" }, `and ${this.open.length - 5} more`) : null,
    );
  }
}
