// Follows one fleet mission: its card (fleet-mission-card.ts), its regions and paths on the map in each
// mower's colour and what each has mowed, refreshed while any of its missions goes on. After a reload it
// finds the newest fleet mission that has not finished.

import { ApiError, messageOf } from "../api";
import { can, type AppContext } from "../context";
import { h, showError } from "../dom";
import type { FleetCommand, FleetMission } from "../types";
import { FleetMissionCard } from "./fleet-mission-card";

const POLL_MS = 2000;
const COVERAGE_MS = 5000;

export class FleetMissionView {
  readonly element: HTMLElement;
  private readonly body = h("div", {});
  private readonly error = h("div", { class: "error", testid: "fleet-mission-error", role: "alert", hidden: true });
  private current: FleetMission | null = null;
  private card: FleetMissionCard | null = null;
  private pollTimer: number | undefined;
  private coverageTimer: number | undefined;

  constructor(private readonly ctx: AppContext) {
    this.element = h("div", { class: "mission-card fleet-mission-card", testid: "fleet-mission-card", hidden: true }, this.body, this.error);
    ctx.bus.on("fleet-mission-follow", (fm) => this.follow(fm));
  }

  /** Follows the newest fleet mission still going on, if there is one; notes which missions belong to a
   * fleet mission (the missions panel leaves those to this card). */
  async start(): Promise<void> {
    try {
      const listed = await this.ctx.api.listFleetMissions();
      for (const f of listed ?? []) for (const m of f.missions) this.ctx.state.fleetMissionIds.add(m.id);
      const open = (listed ?? []).find((f) => !f.finished);
      if (open && !this.current) this.follow(await this.ctx.api.getFleetMission(open.id));
    } catch {
      // nothing to follow: a fleet mission dispatched from the plan panel is still shown
    }
  }

  stop(): void {
    window.clearTimeout(this.pollTimer);
    window.clearTimeout(this.coverageTimer);
  }

  private follow(fm: FleetMission): void {
    this.stop();
    this.current = fm;
    for (const m of fm.missions) this.ctx.state.fleetMissionIds.add(m.id);
    this.card = null;
    showError(this.error, fm.errors?.length ? fm.errors.join("; ") : "");
    this.render();
    void this.showRegions(fm);
    this.pollTimer = window.setTimeout(() => void this.poll(fm.id), POLL_MS);
    this.coverageTimer = window.setTimeout(() => void this.pollCoverage(fm.id), COVERAGE_MS / 2);
  }

  /** The fleet plan's regions and paths; they stay on the map while the mission is followed. */
  private async showRegions(fm: FleetMission): Promise<void> {
    const layer = this.ctx.layers.fleetPlan;
    try {
      const fp = layer.shown?.id === fm.fleet_plan_id ? layer.shown : await this.ctx.api.getFleetPlan(fm.fleet_plan_id);
      if (this.current?.id !== fm.id) return;
      if (layer.shown?.id !== fp.id) {
        this.ctx.layers.plan.clear();
        layer.show(fp, (id) => this.ctx.state.mowerName(id ?? undefined));
        for (const part of fp.plans) {
          void this.ctx.api
            .getPlan(part.plan_id)
            .then((plan) => layer.shown?.id === fp.id && layer.setPath(part.position, plan))
            .catch(() => undefined);
        }
      }
      layer.pinned = true;
    } catch {
      // the card still shows the missions
    }
  }

  private update(fm: FleetMission): void {
    if (this.current?.id !== fm.id) return;
    this.current = fm;
    for (const m of fm.missions) this.ctx.state.fleetMissionIds.add(m.id); // a hand-over adds one
    this.render();
  }

  private render(): void {
    const fm = this.current;
    if (!fm) {
      this.element.hidden = true;
      this.body.replaceChildren();
      return;
    }
    if (this.card?.fleetMissionId !== fm.id) {
      this.card = new FleetMissionCard(fm, can(this.ctx, "operator"), (id) => this.ctx.state.mowerName(id), {
        command: (cmd, mowerId) => void this.command(cmd, mowerId),
        handOver: (from, to) => void this.handOver(from, to),
        close: () => this.close(),
      });
      this.body.replaceChildren(this.card.element);
    }
    const idle = this.ctx.state.mowers.filter((m) => m.approved && m.online && m.vehicle && m.mission_id === null).map((m) => m.id);
    this.card.update(fm, this.ctx.state.fieldName(fm.field_id), idle);
    this.element.hidden = false;
  }

  private async poll(id: number): Promise<void> {
    if (this.current?.id !== id) return;
    try {
      this.update(await this.ctx.api.getFleetMission(id));
    } catch {
      // the next poll will tell
    }
    if (this.current?.id === id && !this.current.finished) this.pollTimer = window.setTimeout(() => void this.poll(id), POLL_MS);
  }

  /** What each mower mowed, in its colour; once more after the last mission ended. */
  private async pollCoverage(id: number): Promise<void> {
    const fm = this.current;
    if (fm?.id !== id) return;
    await Promise.all(
      fm.missions.map(async (m) => {
        try {
          const coverage = await this.ctx.api.missionCoverage(m.id);
          if (this.current?.id === id && this.ctx.layers.fleetPlan.shown?.id === fm.fleet_plan_id) {
            this.ctx.layers.fleetPlan.setMowed(m.position, coverage);
          }
        } catch {
          // drawn with the next round
        }
      }),
    );
    if (this.current?.id === id && !fm.finished) this.coverageTimer = window.setTimeout(() => void this.pollCoverage(id), COVERAGE_MS);
  }

  private async command(cmd: FleetCommand, mowerId?: string): Promise<void> {
    const fm = this.current;
    if (!fm) return;
    showError(this.error, "");
    try {
      const after = await this.ctx.api.fleetMissionCommand(fm.id, cmd, mowerId);
      showError(this.error, after.errors?.length ? after.errors.join("; ") : "");
      this.update(after);
      this.resume(fm.id);
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }

  private async handOver(fromMowerId: string, toMowerId: string): Promise<void> {
    const fm = this.current;
    if (!fm) return;
    showError(this.error, "");
    try {
      const after = await this.ctx.api.reassignFleetMission(fm.id, fromMowerId, toMowerId);
      showError(this.error, after.errors?.length ? after.errors.join("; ") : "");
      // the answer is the fleet mission as it is now; read it again if the server sent something else
      this.update(Array.isArray(after.missions) ? after : await this.ctx.api.getFleetMission(fm.id));
      this.resume(fm.id);
    } catch (err) {
      // a server without the hand-over answers with a bare 404 or 405: say so rather than "Not Found"
      const bare = err instanceof ApiError && err.missing && /^(Not Found|Method Not Allowed|Not Implemented)$/.test(err.detail);
      const why = bare ? "this server cannot hand a mower's part over (it has no such request yet)" : messageOf(err);
      showError(this.error, `Could not hand over what ${this.ctx.state.mowerName(fromMowerId)} left to ${this.ctx.state.mowerName(toMowerId)}: ${why}`);
    }
  }

  /** Polling starts again if an action brought a finished fleet mission back to life. */
  private resume(id: number): void {
    if (this.current?.id !== id || this.current.finished) return;
    window.clearTimeout(this.pollTimer);
    this.pollTimer = window.setTimeout(() => void this.poll(id), POLL_MS);
    window.clearTimeout(this.coverageTimer);
    this.coverageTimer = window.setTimeout(() => void this.pollCoverage(id), COVERAGE_MS / 2);
  }

  private close(): void {
    this.stop();
    this.current = null;
    this.card = null;
    this.ctx.layers.fleetPlan.pinned = false;
    showError(this.error, "");
    this.render();
  }
}
