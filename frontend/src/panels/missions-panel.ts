// Missions: dispatch a plan to a mower, follow the active mission (state, progress, mowed area, trail),
// pause / resume / abort it, and look back at finished missions with their report and exports.

import { ApiError, messageOf, saveDownload } from "../api";
import { can, type AppContext } from "../context";
import { h, replaceChildren, showError } from "../dom";
import { formatArea, formatDuration, formatLength, formatPercent, formatTime } from "../format";
import { ACTIVE_STATES, type Mission, type MissionFilter, type MissionReport, type PlanFit } from "../types";
import { fractionOf, MissionCard, type MissionCommand } from "./mission-card";

const POLL_MS = 2000;
const COVERAGE_MS = 5000;
const COVERAGE_MIN_MS = 1000;
const COVERAGE_STEP = 0.002; // of the field: fetch the mowed area again when it grew by this much
const HISTORY_MS = 15_000;

function durationOf(m: Mission): number | null {
  if (typeof m.duration_s === "number") return m.duration_s;
  const start = m.started_at ? Date.parse(m.started_at) : NaN;
  const end = m.ended_at ? Date.parse(m.ended_at) : ACTIVE_STATES.includes(m.state) ? Date.now() : NaN;
  return Number.isFinite(start) && Number.isFinite(end) ? Math.max(0, (end - start) / 1000) : null;
}

export class MissionsPanel {
  readonly element: HTMLElement;
  private readonly planSelect = h("select", { testid: "dispatch-plan" });
  private readonly mowerSelect = h("select", { testid: "dispatch-mower" });
  private fit = new Map<string, PlanFit>();
  private readonly dispatchButton = h("button", { type: "submit", class: "primary", testid: "dispatch-submit" }, "Dispatch");
  private readonly error = h("div", { class: "error", testid: "mission-error", role: "alert", hidden: true });
  private readonly card = h("div", { class: "mission-card", testid: "mission-card", hidden: true });
  private readonly history = h("ul", { class: "item-list", testid: "mission-history" });
  private readonly report = h("div", { class: "report", testid: "mission-report", hidden: true });
  private readonly filterField = h("select", { testid: "history-field" });
  private readonly filterMower = h("select", { testid: "history-mower" });
  private readonly filterSince = h("input", { type: "date", testid: "history-since" });
  private readonly filterUntil = h("input", { type: "date", testid: "history-until" });
  /** The missions the filtered history listed; null when no filter is set. */
  private historyIds: Set<number> | null = null;
  private current: Mission | null = null;
  private pollTimer: number | undefined;
  private coverageTimer: number | undefined;
  private historyTimer: number | undefined;
  private coverageFetchedAt = 0;
  private coverageFetchedFraction = 0;
  private cardView: MissionCard | null = null;
  private coverageQueued = false;

  /** `fleetCard`: the card of the fleet mission being followed, shown above the single mission's. */
  constructor(
    private readonly ctx: AppContext,
    fleetCard?: HTMLElement,
  ) {
    const operator = can(ctx, "operator");
    const form = h(
      "form",
      { class: "dispatch-form", testid: "dispatch-form" },
      h("h3", {}, "Dispatch"),
      h("label", {}, "Plan", this.planSelect),
      h("label", {}, "Mower", this.mowerSelect),
      h("div", { class: "toolbar" }, this.dispatchButton),
    );
    form.addEventListener("submit", (e) => {
      e.preventDefault();
      void this.dispatch();
    });
    this.element = h(
      "section",
      { class: "panel", testid: "missions-panel" },
      operator ? form : null,
      this.error,
      fleetCard,
      this.card,
      h("h3", { class: "list-title" }, "Mission history"),
      h(
        "div",
        { class: "history-filters", testid: "history-filters" },
        h("label", {}, "Field", this.filterField),
        h("label", {}, "Mower", this.filterMower),
        h("label", {}, "From", this.filterSince),
        h("label", {}, "To", this.filterUntil),
      ),
      this.history,
      this.report,
    );
    this.mowerSelect.addEventListener("change", () => this.updateDispatchEnabled());
    this.planSelect.addEventListener("change", () => void this.loadFit());
    ctx.bus.on("plan-ready", (plan) => {
      this.renderPlanOptions();
      this.planSelect.value = String(plan.id);
    });
    for (const el of [this.filterField, this.filterMower, this.filterSince, this.filterUntil]) {
      el.addEventListener("change", () => {
        window.clearTimeout(this.historyTimer);
        void this.loadHistory();
      });
    }
    ctx.bus.on("fields-changed", () => {
      this.renderPlanOptions();
      this.renderFilterOptions();
    });
    ctx.bus.on("mowers-changed", () => this.renderFilterOptions());
    ctx.bus.on("plans-changed", () => this.renderPlanOptions());
    ctx.bus.on("mowers-changed", () => this.renderMowerOptions());
    this.renderPlanOptions();
    this.renderMowerOptions();
    this.renderFilterOptions();
  }

  start(): void {
    void this.loadHistory();
  }

  stop(): void {
    window.clearTimeout(this.pollTimer);
    window.clearTimeout(this.coverageTimer);
    window.clearTimeout(this.historyTimer);
  }

  private renderPlanOptions(): void {
    const plans = [...this.ctx.state.plans.values()].sort((a, b) => b.id - a.id);
    const keep = this.planSelect.value;
    replaceChildren(
      this.planSelect,
      plans.length === 0 ? h("option", { value: "" }, "No plan yet: plan a field first") : null,
      ...plans.map((p) => h("option", { value: String(p.id) }, `Plan ${p.id} · ${this.ctx.state.fieldName(p.field_id)}`)),
    );
    if (plans.some((p) => String(p.id) === keep)) this.planSelect.value = keep;
    void this.loadFit();
  }

  /** Asks which mowers can drive the chosen plan; the mower list then says why the others cannot. */
  private async loadFit(): Promise<void> {
    const planId = Number(this.planSelect.value);
    this.fit = new Map();
    if (planId) {
      try {
        for (const f of (await this.ctx.api.planMowers(planId)) ?? []) this.fit.set(f.mower_id, f);
      } catch {
        // without the answer the mower still checks the plan when it is dispatched
      }
    }
    if (Number(this.planSelect.value) === planId) this.renderMowerOptions();
  }

  private renderMowerOptions(): void {
    const mowers = this.ctx.state.mowers.filter((m) => m.approved);
    const keep = this.mowerSelect.value;
    replaceChildren(
      this.mowerSelect,
      mowers.length === 0 ? h("option", { value: "" }, "No approved mower") : null,
      ...mowers.map((m) => {
        const fit = this.fit.get(m.id);
        const cannot = fit !== undefined && !fit.can_drive;
        return h(
          "option",
          {
            value: m.id,
            disabled: !m.online || (m.mission_id !== null && m.mission_id !== undefined) || cannot,
            "data-can-drive": fit ? String(fit.can_drive) : "",
            title: cannot ? fit.reasons.join("; ") : "",
          },
          `${m.name}${m.online ? "" : " (offline)"}${m.mission_id ? ` (on mission ${m.mission_id})` : ""}` +
            (cannot ? ` — cannot drive this plan: ${fit.reasons.join("; ")}` : fit?.can_drive ? " — fits this plan" : ""),
        );
      }),
    );
    const usable = (id: string) => !(this.mowerSelect.querySelector(`option[value="${CSS.escape(id)}"]`) as HTMLOptionElement | null)?.disabled;
    if (mowers.some((m) => m.id === keep) && usable(keep)) this.mowerSelect.value = keep;
    else {
      const first = mowers.find((m) => usable(m.id));
      if (first) this.mowerSelect.value = first.id;
    }
    this.updateDispatchEnabled();
  }

  private updateDispatchEnabled(): void {
    const chosen = this.mowerSelect.selectedOptions[0];
    this.dispatchButton.disabled = !this.planSelect.value || !this.mowerSelect.value || !chosen || chosen.disabled;
  }

  private async dispatch(): Promise<void> {
    const planId = Number(this.planSelect.value);
    const mowerId = this.mowerSelect.value;
    if (!planId || !mowerId) return;
    showError(this.error, "");
    this.dispatchButton.disabled = true;
    try {
      const created = await this.ctx.api.createMission(planId, mowerId);
      this.track(created);
      const dispatched = await this.ctx.api.missionCommand(created.id, "dispatch");
      this.update(dispatched);
      this.ctx.layers.fleet.clearTrail(mowerId);
      this.ctx.bus.emit("mower-focus", mowerId);
    } catch (err) {
      showError(this.error, messageOf(err));
    } finally {
      this.updateDispatchEnabled();
    }
  }

  private async command(cmd: MissionCommand): Promise<void> {
    const m = this.current;
    if (!m) return;
    showError(this.error, "");
    try {
      this.update(await this.ctx.api.missionCommand(m.id, cmd));
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }

  /** Follows a mission in the card, polling its state and coverage while it is active. */
  private track(m: Mission): void {
    this.current = m;
    this.ctx.state.missions.set(m.id, m);
    this.ctx.layers.mission.clear();
    this.renderCard();
    this.renderHistory();
    window.clearTimeout(this.pollTimer);
    window.clearTimeout(this.coverageTimer);
    void this.pollMission(m.id);
    void this.pollCoverage(m.id);
    void this.ctx.api
      .missionTrack(m.id)
      .then((fc) => this.current?.id === m.id && this.ctx.layers.mission.setTrack(fc))
      .catch(() => undefined);
  }

  /** A mission update from a REST answer or the live feed. */
  update(patch: Partial<Mission> & { id: number }): void {
    const old = this.ctx.state.missions.get(patch.id);
    const m = { ...(old ?? {}), ...patch } as Mission;
    this.ctx.state.missions.set(m.id, m);
    if (this.current?.id === m.id) {
      const ended = old !== undefined && ACTIVE_STATES.includes(old.state) && !ACTIVE_STATES.includes(m.state);
      this.current = m;
      this.renderCard();
      if (ended || (m.covered_fraction ?? 0) > this.coverageFetchedFraction + COVERAGE_STEP) this.coverageSoon(m.id);
    } else if (!this.current && m.state && ACTIVE_STATES.includes(m.state) && !this.ctx.state.fleetMissionIds.has(m.id)) {
      this.track(m);
      return;
    }
    if (!old || old.state !== m.state) this.renderHistory();
  }

  private async pollMission(id: number): Promise<void> {
    if (this.current?.id !== id) return;
    try {
      this.update(await this.ctx.api.getMission(id));
    } catch {
      // the next poll or the live feed will tell
    }
    if (this.current?.id === id && ACTIVE_STATES.includes(this.current.state)) {
      this.pollTimer = window.setTimeout(() => void this.pollMission(id), POLL_MS);
    }
  }

  private async pollCoverage(id: number): Promise<void> {
    if (this.current?.id !== id) return;
    this.coverageFetchedAt = Date.now();
    this.coverageFetchedFraction = this.current?.covered_fraction ?? 0;
    try {
      this.ctx.layers.mission.setCoverage(await this.ctx.api.missionCoverage(id));
    } catch {
      // coverage appears with the next poll
    }
    if (this.current?.id === id && ACTIVE_STATES.includes(this.current.state)) {
      this.coverageTimer = window.setTimeout(() => void this.pollCoverage(id), COVERAGE_MS);
    }
  }

  /** Fetches the mowed area again shortly (at most every COVERAGE_MIN_MS) when the mission moved on. */
  private coverageSoon(id: number): void {
    if (this.coverageQueued) return;
    this.coverageQueued = true;
    const wait = Math.max(0, this.coverageFetchedAt + COVERAGE_MIN_MS - Date.now());
    window.setTimeout(() => {
      this.coverageQueued = false;
      window.clearTimeout(this.coverageTimer);
      void this.pollCoverage(id);
    }, wait);
  }

  private renderFilterOptions(): void {
    const keep = [this.filterField.value, this.filterMower.value];
    replaceChildren(
      this.filterField,
      h("option", { value: "" }, "All fields"),
      ...this.ctx.state.fields.map((f) => h("option", { value: String(f.id) }, f.name)),
    );
    replaceChildren(
      this.filterMower,
      h("option", { value: "" }, "All mowers"),
      ...this.ctx.state.mowers.map((m) => h("option", { value: m.id }, m.name)),
    );
    [this.filterField.value, this.filterMower.value] = keep;
  }

  /** The history's filters; the dates are whole days in UTC, "to" included. */
  private filter(): MissionFilter {
    const next = (d: string) => new Date(Date.parse(`${d}T00:00:00Z`) + 86_400_000).toISOString();
    return {
      field_id: this.filterField.value || undefined,
      mower_id: this.filterMower.value || undefined,
      since: this.filterSince.value ? `${this.filterSince.value}T00:00:00Z` : undefined,
      until: this.filterUntil.value ? next(this.filterUntil.value) : undefined,
    };
  }

  private async loadHistory(): Promise<void> {
    try {
      const filter = this.filter();
      const filtered = Object.values(filter).some((v) => v !== undefined);
      const missions = await this.ctx.api.listMissions(filter);
      this.historyIds = filtered ? new Set((missions ?? []).map((m) => m.id)) : null;
      for (const m of missions ?? []) {
        this.ctx.state.missions.set(m.id, { ...(this.ctx.state.missions.get(m.id) ?? {}), ...m });
      }
      if (!this.current && !filtered) {
        const active = (missions ?? [])
          .filter((m) => ACTIVE_STATES.includes(m.state) && !this.ctx.state.fleetMissionIds.has(m.id))
          .sort((a, b) => b.id - a.id)[0];
        if (active) this.track(active);
      }
      if (missions === null) {
        this.renderHistory("The mission service is not available on this server.");
        this.historyTimer = window.setTimeout(() => void this.loadHistory(), HISTORY_MS * 2);
        return;
      }
    } catch (err) {
      if (err instanceof ApiError && err.status === 422) showError(this.error, messageOf(err)); // a refused filter
      // otherwise keep what is known
    }
    this.renderHistory();
    this.historyTimer = window.setTimeout(() => void this.loadHistory(), HISTORY_MS);
  }

  private renderCard(): void {
    const m = this.current;
    if (!m) {
      this.card.hidden = true;
      this.cardView = null;
      return;
    }
    if (this.cardView?.missionId !== m.id) {
      this.cardView = new MissionCard(
        m,
        can(this.ctx, "operator"),
        (cmd) => void this.command(cmd),
        () => this.closeCard(),
      );
      replaceChildren(this.card, this.cardView.element);
    }
    this.cardView.update(m, this.ctx.state.mowerName(m.mower_id), ACTIVE_STATES.includes(m.state));
    this.card.hidden = false;
  }

  private closeCard(): void {
    if (this.current) this.showReport(this.current);
    this.current = null;
    this.renderCard();
  }

  private renderHistory(note?: string): void {
    const ids = this.historyIds;
    const missions = [...this.ctx.state.missions.values()].filter((m) => !ids || ids.has(m.id)).sort((a, b) => b.id - a.id);
    if (missions.length === 0) {
      replaceChildren(this.history, h("li", { class: "empty" }, note ?? (ids ? "No mission matches." : "No missions yet.")));
      return;
    }
    replaceChildren(
      this.history,
      ...missions.map((m) =>
        h(
          "li",
          { class: "item", "data-mission-id": m.id, onclick: () => this.showReport(this.ctx.state.missions.get(m.id) ?? m) },
          h("span", { class: "item-name" }, m.purpose === "way_back" ? `Mission ${m.id} · way back to ${m.way_back_to ?? "a point"}` : `Mission ${m.id}`),
          h("span", { class: `state state-${m.state}` }, m.state),
          h("span", { class: "item-meta" }, `${this.ctx.state.mowerName(m.mower_id)} · ${formatTime(m.started_at ?? m.created_at)}`),
        ),
      ),
    );
  }

  private showReport(m: Mission): void {
    const plan = this.ctx.state.plans.get(m.plan_id);
    const fieldId = m.field_id ?? plan?.field_id;
    const field = this.ctx.state.fields.find((f) => f.id === fieldId);
    const covered = fractionOf(m.covered_fraction);
    const fieldArea = m.field_area_m2 ?? field?.area_m2;
    const mowedArea = m.mowed_area_m2 ?? (covered !== null && fieldArea !== undefined ? covered * fieldArea : null);
    const missedArea = covered !== null && fieldArea !== undefined ? (1 - covered) * fieldArea : null;
    const duration = durationOf(m);
    this.report.dataset.missionId = String(m.id);
    replaceChildren(
      this.report,
      h("h4", {}, `Report · mission ${m.id} (${m.state})`),
      h(
        "dl",
        { class: "stat-grid" },
        h("div", { class: "stat" }, h("dt", {}, "Field"), h("dd", {}, field?.name ?? "–")),
        h("div", { class: "stat" }, h("dt", {}, "Mower"), h("dd", {}, this.ctx.state.mowerName(m.mower_id))),
        h("div", { class: "stat" }, h("dt", {}, "Area mowed"), h("dd", { testid: "report-area" }, mowedArea !== null ? formatArea(mowedArea) : "–")),
        h("div", { class: "stat" }, h("dt", {}, "Duration"), h("dd", { testid: "report-duration" }, duration !== null ? formatDuration(duration) : "–")),
        h("div", { class: "stat" }, h("dt", {}, "Missed area"), h("dd", { testid: "report-missed" }, missedArea !== null && covered !== null ? `${formatArea(missedArea)} · ${formatPercent(1 - covered, 2)}` : "–")),
        h("div", { class: "stat" }, h("dt", {}, "Started"), h("dd", {}, formatTime(m.started_at))),
        h("div", { class: "stat" }, h("dt", {}, "Ended"), h("dd", {}, formatTime(m.ended_at))),
      ),
      m.reason ? h("p", { class: "muted" }, m.reason) : null,
      h("div", { testid: "report-figures" }),
      h(
        "div",
        { class: "toolbar" },
        h("button", { testid: "report-show-map", onclick: () => void this.showOnMap(m.id, m.state) }, "Show on map"),
        h("button", { testid: "export-track", onclick: () => void this.exportMission(m.id, "track") }, "Export track"),
        h("button", { testid: "export-track-kml", onclick: () => void this.exportMission(m.id, "track", "kml") }, "Track KML"),
        h("button", { testid: "export-coverage", onclick: () => void this.exportMission(m.id, "coverage") }, "Export coverage"),
        h("button", { testid: "export-coverage-kml", onclick: () => void this.exportMission(m.id, "coverage", "kml") }, "Coverage KML"),
        h("button", { testid: "export-report-csv", onclick: () => void this.exportMission(m.id, "report", "csv") }, "Report CSV"),
      ),
    );
    this.report.hidden = false;
    if (!ACTIVE_STATES.includes(m.state)) {
      void this.loadReport(m.id);
      void this.showOnMap(m.id, m.state);
    }
  }

  /** The figures of a finished mission from its stored track, transitions and alerts. */
  private async loadReport(id: number): Promise<void> {
    let rep: MissionReport;
    try {
      rep = await this.ctx.api.missionReport(id);
    } catch {
      return; // the report shows what the mission itself says
    }
    const box = this.report.querySelector('[data-testid="report-figures"]');
    if (!box || this.report.dataset.missionId !== String(id)) return;
    const stat = (label: string, testid: string, value: string) =>
      h("div", { class: "stat" }, h("dt", {}, label), h("dd", { testid }, value));
    replaceChildren(
      box as HTMLElement,
      h(
        "dl",
        { class: "stat-grid" },
        stat("Mowing", "report-mowing", `${formatDuration(rep.mowing_time_s)} · ${formatLength(rep.mowing_distance_m)}`),
        stat("Not mowing", "report-not-mowing", `${formatDuration(rep.not_mowing_time_s)} · ${formatLength(rep.not_mowing_distance_m)}`),
        stat("Standing still", "report-still", formatDuration(rep.stationary_time_s)),
        stat("Area per hour", "report-rate", rep.area_per_hour_m2 !== null ? `${formatArea(rep.area_per_hour_m2)} / h` : "–"),
        stat("Energy used", "report-energy", energyText(rep)),
      ),
      h(
        "p",
        { class: "legend", testid: "report-legend" },
        h("span", { class: "swatch swatch-mowed" }),
        "mowed ",
        h("span", { class: "swatch swatch-missed" }),
        "missed (on the map)",
      ),
      h(
        "ul",
        { class: "report-stops", testid: "report-stops" },
        ...(rep.stops.length === 0
          ? [h("li", { class: "muted" }, "No stops.")]
          : rep.stops.map((s) =>
              h(
                "li",
                {},
                `${formatTime(s.at)} ${s.state}${s.duration_s !== null ? ` for ${formatDuration(s.duration_s)}` : ""}: ${s.reason || "no reason given"} (${s.by})`,
              ),
            )),
      ),
    );
  }

  /** The mission's track and mowed area on the map; for an ended one also what it missed. */
  private async showOnMap(id: number, state?: Mission["state"]): Promise<void> {
    const ended = !ACTIVE_STATES.includes(state ?? this.ctx.state.missions.get(id)?.state ?? "running");
    try {
      const [track, coverage, missed] = await Promise.all([
        this.ctx.api.missionTrack(id),
        this.ctx.api.missionCoverage(id),
        ended ? this.ctx.api.missionCoverage(id, "missed") : Promise.resolve(null),
      ]);
      this.ctx.layers.mission.setTrack(track);
      this.ctx.layers.mission.setCoverage(coverage);
      this.ctx.layers.mission.setMissed(missed);
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }

  private async exportMission(id: number, what: "track" | "coverage" | "report", format: "geojson" | "kml" | "csv" = "geojson"): Promise<void> {
    try {
      saveDownload(await this.ctx.api.exportMission(id, what, format));
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }
}

/** Fuel and battery used, in percent of the tank and of the pack (the battery may have been charged). */
function energyText(rep: MissionReport): string {
  const e = rep.energy;
  if (!e) return "not recorded";
  const battery =
    e.battery_used_pct >= 0
      ? `battery ${formatNumber(e.battery_used_pct)} % of the pack`
      : `battery charged ${formatNumber(-e.battery_used_pct)} %`;
  return `fuel ${formatNumber(e.fuel_used_pct)} % of the tank · ${battery}`;
}

function formatNumber(v: number): string {
  return v.toFixed(Math.abs(v) < 10 ? 1 : 0);
}
