// The fleet: every mower with its link, RTK fix, energy, speed and mission; click one to focus it on the map.

import { messageOf } from "../api";
import { can, type AppContext } from "../context";
import { h, replaceChildren, showError } from "../dom";
import { fixLabel, formatSpeed, formatTime } from "../format";
import type { Mower, Telemetry } from "../types";

const POLL_MS = 5000;
const POLL_MISSING_MS = 30_000;

export class FleetPanel {
  readonly element: HTMLElement;
  private readonly list = h("ul", { class: "item-list mower-list", testid: "mower-list" });
  private readonly status = h("p", { class: "muted", testid: "fleet-status" });
  private readonly error = h("div", { class: "error", testid: "fleet-error", role: "alert", hidden: true });
  private timer: number | undefined;
  private renderQueued = false;
  private focused: string | null = null;

  constructor(private readonly ctx: AppContext) {
    this.element = h("section", { class: "panel", testid: "fleet-panel" }, this.status, this.error, this.list);
    ctx.bus.on("mower-focus", (id) => this.focus(id));
  }

  start(): void {
    void this.poll();
  }

  stop(): void {
    window.clearTimeout(this.timer);
  }

  private async poll(): Promise<void> {
    let next = POLL_MS;
    try {
      const mowers = await this.ctx.api.listMowers();
      if (mowers === null) {
        this.status.textContent = "The fleet service is not available on this server.";
        this.setMowers([]);
        next = POLL_MISSING_MS;
      } else {
        this.status.textContent = `${mowers.length} mower${mowers.length === 1 ? "" : "s"}, ${mowers.filter((m) => m.online).length} online`;
        this.setMowers(mowers);
      }
      showError(this.error, "");
    } catch (err) {
      showError(this.error, messageOf(err));
    }
    this.timer = window.setTimeout(() => void this.poll(), next);
  }

  private setMowers(mowers: Mower[]): void {
    // a list fetched a moment ago may be older than what the live feed has brought since
    for (const m of mowers) {
      const known = this.ctx.state.mowers.find((x) => x.id === m.id)?.telemetry;
      if (known && isNewer(known, m.telemetry)) m.telemetry = known;
    }
    this.ctx.state.mowers = mowers;
    this.ctx.layers.fleet.setMowers(mowers);
    this.ctx.bus.emit("mowers-changed", mowers);
    this.render();
  }

  /** A telemetry sample from the live feed. */
  telemetry(mowerId: string, t: Telemetry): void {
    const m = this.ctx.state.mowers.find((x) => x.id === mowerId);
    if (m) {
      m.telemetry = { ...(m.telemetry ?? {}), ...t };
      m.online = true;
      m.last_seen = new Date().toISOString();
    }
    this.ctx.layers.fleet.update(mowerId, m?.telemetry ?? t, m);
    if (!this.renderQueued) {
      this.renderQueued = true;
      window.setTimeout(() => {
        this.renderQueued = false;
        this.render();
      }, 1000);
    }
  }

  /** A mower came online or went offline (live feed). */
  setOnline(mowerId: string, online: boolean): void {
    const m = this.ctx.state.mowers.find((x) => x.id === mowerId);
    if (!m) {
      void this.poll(); // a mower we do not know yet
      return;
    }
    m.online = online;
    this.ctx.layers.fleet.update(m.id, m.telemetry, m);
    this.render();
  }

  private focus(id: string): void {
    this.focused = id;
    this.ctx.layers.fleet.focus(id);
    this.render();
  }

  private async approve(m: Mower): Promise<void> {
    try {
      await this.ctx.api.approveMower(m.id);
      await this.poll();
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }

  private render(): void {
    const mowers = this.ctx.state.mowers;
    if (mowers.length === 0) {
      replaceChildren(this.list, h("li", { class: "empty" }, "No mowers."));
      return;
    }
    replaceChildren(this.list, ...mowers.map((m) => this.row(m)));
  }

  private row(m: Mower): HTMLElement {
    const t = m.telemetry ?? {};
    const fix = fixLabel(typeof t.fix_quality === "number" ? t.fix_quality : undefined);
    const { battery, fuel } = energyOf(t);
    const speed = typeof t.speed_mps === "number" ? t.speed_mps : null;
    const chip = (text: string, level = "", testid?: string): HTMLElement =>
      h("span", { class: `chip ${level}`, testid }, text);
    return h(
      "li",
      {
        class: `item mower${m.id === this.focused ? " selected" : ""}`,
        "data-mower-id": m.id,
        tabindex: 0,
        onclick: () => this.ctx.bus.emit("mower-focus", m.id),
      },
      h(
        "div",
        { class: "mower-head" },
        h("span", { class: `dot ${m.online ? "on" : "off"}`, title: m.online ? "online" : "offline" }),
        h("span", { class: "item-name" }, m.name),
        h("span", { class: "item-meta", testid: "mower-online" }, m.online ? "online" : `offline · last seen ${formatTime(m.last_seen)}`),
      ),
      h(
        "div",
        { class: "chips" },
        chip(fix.text, fix.level, "mower-fix"),
        battery !== null ? chip(`battery ${Math.round(battery)} %`, battery < 20 ? "bad" : "", "mower-battery") : null,
        fuel !== null ? chip(`fuel ${Math.round(fuel)} %`, fuel < 15 ? "bad" : "", "mower-fuel") : null,
        chip(speed === null ? "speed –" : `${formatSpeed(Math.abs(speed))}${speed < -0.05 ? " reversing" : ""}`, "", "mower-speed"),
        chip(m.mission_id !== null && m.mission_id !== undefined ? `mission ${m.mission_id}` : "idle", "", "mower-mission"),
        t.safety ? chip(`halted: ${t.safety}`, "bad", "mower-safety") : null,
        m.approved ? null : chip("not approved", "warn"),
      ),
      !m.approved && can(this.ctx, "admin")
        ? h(
            "button",
            {
              testid: "approve-mower",
              onclick: (e: Event) => {
                e.stopPropagation();
                void this.approve(m);
              },
            },
            "Approve",
          )
        : null,
    );
  }
}

/** Whether telemetry `a` is more recent than `b` by the agent's clock `t` (unix seconds). */
function isNewer(a: Telemetry, b: Telemetry | null): boolean {
  return typeof a.t === "number" && (typeof b?.t !== "number" || a.t > b.t);
}

/** Battery and fuel levels in percent, flat or under `power`. */
export function energyOf(t: Telemetry): { battery: number | null; fuel: number | null } {
  const pick = (...vs: unknown[]): number | null => {
    for (const v of vs) if (typeof v === "number" && Number.isFinite(v)) return v;
    return null;
  };
  return { battery: pick(t.battery_pct, t.power?.battery_pct), fuel: pick(t.fuel_pct, t.power?.fuel_pct) };
}
