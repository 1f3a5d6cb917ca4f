// Alerts from the mowers (fix lost, obstacle, link lost, low battery, ...) stay in a banner over the map
// until an operator acknowledges them; the server records who acknowledged which alert.

import { ApiError, messageOf } from "../api";
import { can, type AppContext } from "../context";
import { h, replaceChildren } from "../dom";
import { formatClock, formatTime } from "../format";
import type { Alert, AlertRecord } from "../types";
import { alertText } from "../alert-texts";

const REFRESH_MS = 20_000;
const SHOWN = 3;

export function kindLabel(kind: string): string {
  return alertText(kind).title;
}

export function alertKey(id: number | undefined, mowerId: string | undefined, kind: string, at: string): string {
  return id !== undefined ? `id:${id}` : `${mowerId ?? ""}|${kind}|${at}`;
}

function fromRecord(r: AlertRecord): Alert {
  return {
    key: alertKey(r.id, r.mower_id, r.code, r.at),
    id: r.id,
    mower_id: r.mower_id,
    mission_id: r.mission_id,
    kind: r.code,
    message: r.message,
    at: r.at,
  };
}

export class AlertsBanner {
  readonly element = h("div", { class: "alert-banner", testid: "alert-banner", role: "alert", hidden: true });
  readonly counter = h("span", { class: "alert-count", testid: "alert-count", hidden: true });
  private open: Alert[] = [];
  private timer: number | undefined;

  constructor(private readonly ctx: AppContext) {
    ctx.bus.on("alert", (a) => this.add(a));
    ctx.bus.on("mowers-changed", () => this.render()); // mower names
  }

  start(): void {
    void this.refresh();
  }

  stop(): void {
    window.clearTimeout(this.timer);
  }

  /** The server's open alerts: new ones appear, ones acknowledged elsewhere go. */
  private async refresh(): Promise<void> {
    try {
      const records = await this.ctx.api.openAlerts();
      if (records !== null) {
        const keys = new Set(records.map((r) => alertKey(r.id, r.mower_id, r.code, r.at)));
        this.open = this.open.filter((a) => a.id === undefined || keys.has(a.key));
        for (const r of records) this.add(fromRecord(r), false);
        this.render();
      }
    } catch {
      // the live feed still brings new alerts
    }
    this.timer = window.setTimeout(() => void this.refresh(), REFRESH_MS);
  }

  add(alert: Alert, render = true): void {
    if (this.open.some((a) => a.key === alert.key)) return;
    this.open.push(alert);
    this.open.sort((a, b) => Date.parse(b.at) - Date.parse(a.at));
    if (render) this.render();
  }

  private async acknowledge(alert: Alert, button: HTMLButtonElement): Promise<void> {
    button.disabled = true;
    try {
      if (alert.id !== undefined) await this.ctx.api.acknowledgeAlert(alert.id);
    } catch (err) {
      if (!(err instanceof ApiError && err.status === 404)) {
        button.disabled = false;
        button.title = messageOf(err);
        return;
      }
    }
    this.open = this.open.filter((a) => a.key !== alert.key);
    this.render();
  }

  private expanded = false;

  private render(): void {
    const n = this.open.length;
    if (n <= SHOWN) this.expanded = false;
    this.element.hidden = n === 0;
    this.counter.hidden = n === 0;
    this.counter.textContent = `${n} alert${n === 1 ? "" : "s"}`;
    const operator = can(this.ctx, "operator");
    replaceChildren(
      this.element,
      ...this.open.slice(0, this.expanded ? n : SHOWN).map((a) => {
        const ack = h("button", { testid: "alert-ack" }, "Acknowledge");
        ack.addEventListener("click", () => void this.acknowledge(a, ack));
        return h(
          "div",
          { class: `alert-item alert-${a.kind}`, testid: "alert-item", "data-alert-kind": a.kind },
          h("strong", {}, kindLabel(a.kind)),
          h(
            "span",
            {
              class: "alert-text",
              title: `${a.message || a.kind} (${formatTime(a.at)})`,
              onclick: () => a.mower_id && this.ctx.bus.emit("mower-show", a.mower_id),
            },
            `${this.ctx.state.mowerName(a.mower_id)} — ${alertText(a.kind).text}`,
            // the mower's own words, with its figures, unless it only repeated the code
            a.message && a.message !== a.kind
              ? h("span", { class: "alert-detail", testid: "alert-detail" }, ` (${a.message})`)
              : null,
          ),
          h("span", { class: "alert-time" }, formatClock(a.at)),
          a.kind.startsWith("obstacle") && a.mower_id
            ? h("button", { testid: "alert-camera", onclick: () => this.ctx.bus.emit("camera-open", a.mower_id as string) }, "Look")
            : null,
          operator ? ack : null,
        );
      }),
      n > SHOWN
        ? h(
            "button",
            {
              class: "alert-more",
              testid: "alert-more",
              onclick: () => {
                this.expanded = !this.expanded;
                this.render();
              },
            },
            this.expanded ? "Show fewer" : `${n - SHOWN} more alert${n - SHOWN === 1 ? "" : "s"}…`,
          )
        : null,
    );
  }
}
