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
  private rows = new Map<string, MowerRow>();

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
      this.rows.clear();
      replaceChildren(this.list, h("li", { class: "empty" }, "No mowers."));
      return;
    }
    const ids = mowers.map((m) => m.id);
    if (ids.join("\n") !== [...this.rows.keys()].join("\n")) {
      this.rows = new Map(mowers.map((m) => [m.id, this.rows.get(m.id) ?? new MowerRow(m.id, this.ctx)]));
      replaceChildren(this.list, ...[...this.rows.values()].map((r) => r.element));
    }
    for (const m of mowers) this.rows.get(m.id)?.update(m, m.id === this.focused, () => void this.approve(m));
  }
}

/** One mower in the list; its elements stay while telemetry streams in, only their text changes. */
class MowerRow {
  readonly element: HTMLElement;
  private readonly dot = h("span", { class: "dot" });
  private readonly name = h("span", { class: "item-name" });
  private readonly online = h("span", { class: "item-meta", testid: "mower-online" });
  private readonly chips = h("div", { class: "chips" });
  private readonly approveButton = h("button", { testid: "approve-mower" }, "Approve");
  private readonly cameraButton = h("button", { testid: "mower-camera", title: "see what the mower sees", hidden: true }, "Camera");
  private onApprove: () => void = () => {};
  private signature = "";

  constructor(
    id: string,
    private readonly ctx: AppContext,
  ) {
    this.approveButton.addEventListener("click", (e) => {
      e.stopPropagation();
      this.onApprove();
    });
    this.cameraButton.addEventListener("click", (e) => {
      e.stopPropagation();
      ctx.bus.emit("camera-open", id);
    });
    this.element = h(
      "li",
      { class: "item mower", "data-mower-id": id, tabindex: 0, onclick: () => ctx.bus.emit("mower-focus", id) },
      h("div", { class: "mower-head" }, this.dot, this.name, this.online),
      this.chips,
      this.approveButton,
      this.cameraButton,
    );
  }

  /** Touches only what changed: the list is updated every second while 50 mowers stream telemetry. */
  update(m: Mower, focused: boolean, onApprove: () => void): void {
    this.onApprove = onApprove;
    this.element.classList.toggle("selected", focused);
    if (this.cameraButton.hidden === focused) this.cameraButton.hidden = !focused; // the selected mower's camera
    this.dot.classList.toggle("on", m.online);
    this.dot.classList.toggle("off", !m.online);
    setText(this.name, m.name);
    setText(this.online, m.online ? "online" : `offline · last seen ${formatTime(m.last_seen)}`);
    const title = m.online ? "online" : "offline";
    if (this.dot.title !== title) this.dot.title = title;
    const hidden = m.approved || !can(this.ctx, "admin");
    if (this.approveButton.hidden !== hidden) this.approveButton.hidden = hidden;
    const chips = chipsOf(m);
    const signature = JSON.stringify(chips);
    if (signature !== this.signature) {
      this.signature = signature;
      replaceChildren(this.chips, ...chips.map(([text, level, testid]) => h("span", { class: `chip ${level}`, testid }, text)));
    }
  }
}

function setText(el: HTMLElement, text: string): void {
  if (el.textContent !== text) el.textContent = text;
}

/** The state of a mower as chips: [text, level, testid]. */
export function chipsOf(m: Mower): Array<[string, string, string]> {
  const t = m.telemetry ?? {};
  const fix = fixLabel(typeof t.fix_quality === "number" ? t.fix_quality : undefined);
  const { battery, fuel } = energyOf(t);
  const speed = typeof t.speed_mps === "number" ? t.speed_mps : null;
  const chips: Array<[string, string, string]> = [[fix.text, fix.level, "mower-fix"]];
  if (battery !== null) chips.push([`battery ${Math.round(battery)} %`, battery < 20 ? "bad" : "", "mower-battery"]);
  if (fuel !== null) chips.push([`fuel ${Math.round(fuel)} %`, fuel < 15 ? "bad" : "", "mower-fuel"]);
  const moving = speed === null ? "speed –" : `${formatSpeed(Math.abs(speed))}${speed < -0.05 ? " reversing" : ""}`;
  chips.push([moving, "", "mower-speed"]);
  const mission = m.mission_id !== null && m.mission_id !== undefined ? `mission ${m.mission_id}` : "idle";
  chips.push([mission, "", "mower-mission"]);
  if (t.safety) chips.push([`halted: ${t.safety}`, "bad", "mower-safety"]);
  if (!m.approved) chips.push(["not approved", "warn", "mower-approval"]);
  return chips;
}

/** Whether telemetry `a` is more recent than `b` by the agent's clock `t` (unix seconds). */
function isNewer(a: Telemetry, b: Telemetry | null): boolean {
  return typeof a.t === "number" && (typeof b?.t !== "number" || a.t > b.t);
}

/** Battery and fuel levels in percent (under the telemetry's `power`). */
export function energyOf(t: Telemetry): { battery: number | null; fuel: number | null } {
  const pick = (...vs: unknown[]): number | null => {
    for (const v of vs) if (typeof v === "number" && Number.isFinite(v)) return v;
    return null;
  };
  return { battery: pick(t.power?.battery_pct), fuel: pick(t.power?.fuel_pct) };
}
