// Coverage planning for the selected field: the parameters form, the preview on the map and the figures.

import { messageOf } from "../api";
import { can, type AppContext } from "../context";
import { h, replaceChildren, showError } from "../dom";
import { formatBearing, formatDuration, formatLength, formatPercent } from "../format";
import { SEGMENT_STYLES } from "../map/plan-layer";
import { FleetPlanForm } from "./fleet-plan-form";
import type { Field, Mower, Pattern, Plan, PlanParams, PlanStats, Vehicle, VehicleProfileRecord } from "../types";

const CUSTOM = "custom";

/** One line about a vehicle: deck, turning radius, body. */
function vehicleSummary(v: Vehicle): string {
  const ring = v.footprint.coordinates[0] ?? [];
  const xs = ring.map((p) => p[0]);
  const ys = ring.map((p) => p[1]);
  const length = Math.max(...xs) - Math.min(...xs);
  const width = Math.max(...ys) - Math.min(...ys);
  return `${v.cut_width_m} m deck · turns on ${v.min_turn_radius_m.toFixed(2)} m · body ${length.toFixed(2)} × ${width.toFixed(2)} m`;
}

/** The planner's figures, in the order operators read them. */
const FIGURES: Array<[keyof PlanStats & string, string, (v: number) => string]> = [
  ["path_length_m", "Path length", formatLength],
  ["cutting_length_m", "Cutting length", formatLength],
  ["est_duration_s", "Estimated time", formatDuration],
  ["predicted_missed_fraction", "Predicted missed area", (v) => formatPercent(v, 2)],
  ["swaths", "Swaths", String],
  ["turns", "Turns", String],
  ["reversals", "Reversals", String],
  ["angle_deg", "Swath bearing", formatBearing],
  ["body_clearance_m", "Body clearance", (v) => `${v.toFixed(2)} m`],
  ["violations", "Body outside the field", String],
  ["planning_seconds", "Planning time", (v) => `${v.toFixed(2)} s`],
];

export class PlanPanel {
  readonly element: HTMLElement;
  private readonly title = h("h3", {});
  private readonly form: HTMLFormElement;
  private readonly error = h("div", { class: "error", testid: "plan-error", role: "alert", hidden: true });
  private readonly stats = h("div", { class: "stats", testid: "plan-stats" });
  private readonly history = h("ul", { class: "item-list", testid: "plan-list" });
  private readonly submit = h("button", { type: "submit", class: "primary", testid: "plan-submit" }, "Plan coverage");
  private readonly vehicleInfo = h("p", { class: "muted", testid: "plan-vehicle-info" });
  private profiles: VehicleProfileRecord[] = [];
  private vehicleChosen = false;
  private vehiclesKey = "";
  private readonly inputs = {
    vehicle: h("select", { testid: "plan-vehicle" }, h("option", { value: CUSTOM }, "Other (enter the numbers)")),
    cutWidth: h("input", { type: "number", testid: "plan-cut-width", min: 0.1, max: 20, step: 0.01, required: true }),
    turnRadius: h("input", { type: "number", testid: "plan-turn-radius", min: 0, max: 100, step: 0.01, required: true }),
    pattern: h(
      "select",
      { testid: "plan-pattern" },
      h("option", { value: "auto" }, "Auto (best of both)"),
      h("option", { value: "round_trip" }, "Round trip (with reversing)"),
      h("option", { value: "boustrophedon" }, "Boustrophedon (U-turns)"),
    ),
    headland: h(
      "select",
      { testid: "plan-headland" },
      h("option", { value: "auto" }, "Auto"),
      ...Array.from({ length: 7 }, (_, i) => h("option", { value: String(i) }, String(i))),
    ),
    angle: h("input", { type: "number", testid: "plan-angle", min: -180, max: 180, step: 0.1, placeholder: "auto" }),
  };

  constructor(private readonly ctx: AppContext) {
    const operator = can(ctx, "operator");
    const i = this.inputs;
    this.form = h(
      "form",
      { class: "plan-form", testid: "plan-form" },
      h("label", {}, "Plan for", i.vehicle),
      this.vehicleInfo,
      h("label", {}, "Cutting width (m)", i.cutWidth),
      h("label", {}, "Min. turning radius (m)", i.turnRadius),
      h("label", {}, "Pattern", i.pattern),
      h("label", {}, "Headland passes", i.headland),
      h("label", {}, "Swath bearing (° clockwise from north: 0 = N–S lines, 90 = E–W; empty = auto)", i.angle),
      operator ? h("div", { class: "toolbar" }, this.submit) : null,
    );
    if (!operator) for (const el of Object.values(i)) el.disabled = true;
    i.vehicle.addEventListener("change", () => {
      this.vehicleChosen = true;
      this.applyVehicle();
    });
    ctx.bus.on("mowers-changed", () => this.renderVehicles());
    ctx.bus.on("mower-focus", (id) => {
      if (this.vehicleOf(`mower:${id}`)) {
        this.inputs.vehicle.value = `mower:${id}`;
        this.applyVehicle();
      }
    });
    void this.loadProfiles();
    this.form.addEventListener("submit", (e) => {
      e.preventDefault();
      void this.plan();
    });
    this.element = h(
      "section",
      { class: "panel", testid: "plan-panel" },
      this.title,
      this.form,
      this.error,
      this.stats,
      h(
        "div",
        { class: "legend", testid: "plan-legend" },
        ...SEGMENT_STYLES.map((s) =>
          h(
            "span",
            { class: "legend-item" },
            h("span", {
              class: "swatch",
              style: `border-top: 3px ${s.options.dashArray ? "dashed" : "solid"} ${s.options.color}`,
            }),
            s.label,
          ),
        ),
      ),
      h("h3", { class: "list-title" }, "Plans of this field"),
      this.history,
    );
    // after the single plan's form and figures, before its history: one field, several mowers
    this.element.insertBefore(new FleetPlanForm(ctx).element, this.element.querySelector(".list-title"));
    ctx.bus.on("fleet-plan-shown", (fp) => {
      replaceChildren(this.stats);
      this.renderHistory(fp.field_id);
    });
    ctx.bus.on("field-selected", (f) => this.onField(f));
    ctx.bus.on("fields-changed", (fields) => this.forgetDeleted(new Set(fields.map((f) => f.id))));
    this.onField(null);
  }

  /** Plans of deleted fields leave the map and the lists. */
  private forgetDeleted(fieldIds: Set<number>): void {
    let removed = false;
    for (const [id, p] of this.ctx.state.plans) {
      if (fieldIds.has(p.field_id)) continue;
      this.ctx.state.plans.delete(id);
      if (this.ctx.layers.plan.shownPlanId === id) this.ctx.layers.plan.clear();
      removed = true;
    }
    if (removed) this.ctx.bus.emit("plans-changed", null);
  }

  private async loadProfiles(): Promise<void> {
    try {
      this.profiles = (await this.ctx.api.listVehicleProfiles()) ?? [];
    } catch {
      this.profiles = []; // planning for a mower or with numbers still works
    }
    this.renderVehicles();
  }

  private mowersWithProfile(): Mower[] {
    return this.ctx.state.mowers.filter((m) => m.approved && m.vehicle);
  }

  private vehicleOf(choice: string): Vehicle | null {
    const [kind, id] = [choice.slice(0, choice.indexOf(":")), choice.slice(choice.indexOf(":") + 1)];
    if (kind === "mower") return this.ctx.state.mowers.find((m) => m.id === id)?.vehicle ?? null;
    if (kind === "profile") return this.profiles.find((p) => String(p.id) === id)?.vehicle ?? null;
    return null;
  }

  /** The choices: every approved mower that announced its profile, the named profiles, or numbers. The
   * first online mower is the default until the operator picks something else. */
  private renderVehicles(): void {
    const sel = this.inputs.vehicle;
    const keep = sel.value;
    const mowers = this.mowersWithProfile();
    // the list is redrawn only when it changes: an open drop-down stays open while the fleet refreshes
    const key = JSON.stringify([mowers.map((m) => [m.id, m.name, m.online, m.vehicle]), this.profiles]);
    if (key === this.vehiclesKey) return;
    this.vehiclesKey = key;
    replaceChildren(
      sel,
      ...mowers.map((m) => h("option", { value: `mower:${m.id}` }, `${m.name}${m.online ? "" : " (offline)"}`)),
      ...this.profiles.map((p) => h("option", { value: `profile:${p.id}` }, `Profile “${p.name}”`)),
      h("option", { value: CUSTOM }, "Other (enter the numbers)"),
    );
    const first = mowers.find((m) => m.online) ?? mowers[0];
    const keepable = keep !== CUSTOM && this.vehicleOf(keep) !== null;
    if (keepable || (keep === CUSTOM && this.vehicleChosen)) sel.value = keep;
    else sel.value = first ? `mower:${first.id}` : this.profiles[0] ? `profile:${this.profiles[0].id}` : CUSTOM;
    this.applyVehicle();
  }

  /** The numbers follow the chosen vehicle (read-only then); "Other" lets the operator type them. */
  private applyVehicle(): void {
    const i = this.inputs;
    const v = this.vehicleOf(i.vehicle.value);
    i.cutWidth.readOnly = i.turnRadius.readOnly = v !== null;
    if (v) {
      i.cutWidth.value = String(v.cut_width_m);
      i.turnRadius.value = v.min_turn_radius_m.toFixed(2);
    }
    this.vehicleInfo.textContent = v ? vehicleSummary(v) : "The plan is made for a deck of this width; the body is not checked.";
  }

  private params(): PlanParams {
    const i = this.inputs;
    const angle = i.angle.value.trim();
    const choice = i.vehicle.value;
    const params: PlanParams = {
      pattern: i.pattern.value as Pattern,
      headland_passes: i.headland.value === "auto" ? "auto" : Number(i.headland.value),
    };
    if (choice.startsWith("mower:")) params.mower_id = choice.slice("mower:".length);
    else if (choice.startsWith("profile:")) params.vehicle_profile_id = Number(choice.slice("profile:".length));
    else {
      params.cut_width_m = Number(i.cutWidth.value);
      params.min_turn_radius_m = Number(i.turnRadius.value);
    }
    if (angle !== "") params.angle_deg = Number(angle); // empty: the planner picks the angle
    return params;
  }

  private onField(field: Field | null): void {
    showError(this.error, "");
    this.title.textContent = field ? `Field “${field.name}”` : "";
    this.title.hidden = !field;
    this.form.hidden = !field;
    if (!field) {
      replaceChildren(this.stats, h("p", { class: "muted" }, "Select a field in the list or on the map to plan its coverage."));
      replaceChildren(this.history);
      return;
    }
    const shown = this.ctx.layers.plan.shownPlanId;
    const plan = shown !== null ? this.ctx.state.plans.get(shown) : undefined;
    if (plan && plan.field_id === field.id) this.renderStats(plan);
    else {
      this.ctx.layers.plan.clear();
      replaceChildren(this.stats);
    }
    void this.loadHistory(field.id);
  }

  private async loadHistory(fieldId: number): Promise<void> {
    try {
      const plans = await this.ctx.api.listPlans(fieldId);
      for (const p of plans ?? []) this.ctx.state.plans.set(p.id, p);
      if (plans?.length) this.ctx.bus.emit("plans-changed", null);
    } catch {
      // the listing is a convenience; the plans made in this session are still shown
    }
    if (this.ctx.state.selectedFieldId === fieldId) this.renderHistory(fieldId);
  }

  private renderHistory(fieldId: number): void {
    const plans = [...this.ctx.state.plans.values()].filter((p) => p.field_id === fieldId).sort((a, b) => b.id - a.id);
    if (plans.length === 0) {
      replaceChildren(this.history, h("li", { class: "empty" }, "No plans yet."));
      return;
    }
    replaceChildren(
      this.history,
      ...plans.map((p) =>
        h(
          "li",
          {
            class: p.id === this.ctx.layers.plan.shownPlanId ? "item selected" : "item",
            "data-plan-id": p.id,
            onclick: () => this.show(p, true),
          },
          h("span", { class: "item-name" }, `Plan ${p.id}`),
          h(
            "span",
            { class: "item-meta" },
            `${String(p.params.pattern ?? "")} · ${p.params.cut_width_m ?? "?"} m` +
              (typeof p.stats.path_length_m === "number" ? ` · ${formatLength(p.stats.path_length_m)}` : ""),
          ),
        ),
      ),
    );
  }

  private async plan(): Promise<void> {
    const field = this.ctx.state.selectedField();
    if (!field || this.submit.disabled) return;
    showError(this.error, "");
    this.submit.disabled = true;
    this.submit.textContent = "Planning…";
    try {
      const plan = await this.ctx.api.createPlan(field.id, this.params());
      this.ctx.state.plans.set(plan.id, plan);
      this.show(plan, false);
    } catch (err) {
      showError(this.error, messageOf(err));
    } finally {
      this.submit.disabled = false;
      this.submit.textContent = "Plan coverage";
    }
  }

  private show(plan: Plan, fit: boolean): void {
    const t0 = performance.now();
    const points = this.ctx.layers.plan.show(plan);
    if (fit) this.ctx.layers.plan.fit();
    this.renderStats(plan, points, performance.now() - t0);
    this.renderHistory(plan.field_id);
    this.ctx.bus.emit("plan-ready", plan);
  }

  private renderStats(plan: Plan, points?: number, drawMs?: number): void {
    const rows = FIGURES.filter(([key]) => typeof plan.stats[key] === "number").map(([key, label, fmt]) =>
      h("div", { class: "stat", "data-stat": key }, h("dt", {}, label), h("dd", {}, fmt(plan.stats[key] as number))),
    );
    const left = plan.stats.unmowed_regions ?? [];
    if (left.length) {
      const area = left.reduce((sum, r) => sum + (r.area_m2 ?? 0), 0);
      rows.push(
        h(
          "div",
          { class: "stat", "data-stat": "unmowed_regions" },
          h("dt", {}, "Left uncut (on the map)"),
          h("dd", {}, `${left.length} piece${left.length === 1 ? "" : "s"}, ${area.toFixed(1)} m²`),
        ),
      );
    }
    replaceChildren(
      this.stats,
      h("h4", {}, `Plan ${plan.id}`),
      h("dl", { class: "stat-grid" }, ...rows),
      points !== undefined
        ? h("p", { class: "muted", testid: "plan-draw-info" }, `${points.toLocaleString("en-US")} points drawn in ${Math.round(drawMs ?? 0)} ms`)
        : null,
      can(this.ctx, "operator")
        ? h("button", { testid: "plan-to-mission", onclick: () => this.ctx.bus.emit("show-panel", "missions") }, "Dispatch this plan…")
        : null,
    );
  }
}
