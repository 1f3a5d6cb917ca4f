// Several mowers on one field, in the plan panel: choose the mowers, split the field among them (one region
// and one coverage plan each), see the regions in their colours with each mower's estimated time, the
// makespan and the predicted missed share, and dispatch them all at once.

import { messageOf } from "../api";
import { can, type AppContext } from "../context";
import { h, replaceChildren, showError } from "../dom";
import { fleetColour, fleetColourName } from "../fleet-colours";
import { formatDuration, formatPercent, formatTime } from "../format";
import type { Field, FleetPlan, Mower } from "../types";

export class FleetPlanForm {
  readonly element: HTMLElement;
  private readonly choices = h("div", { class: "fleet-choices", testid: "fleet-mowers" });
  private readonly submit = h("button", { type: "submit", class: "primary", testid: "fleet-plan-submit", disabled: true }, "Split among the mowers");
  private readonly error = h("div", { class: "error", testid: "fleet-plan-error", role: "alert", hidden: true });
  private readonly result = h("div", { class: "stats", testid: "fleet-plan-result" });
  private readonly history = h("ul", { class: "item-list", testid: "fleet-plan-list" });
  private readonly chosen = new Set<string>();
  private fieldId: number | null = null;
  private mowersKey = "";
  private plans: FleetPlan[] = [];
  private busy = false;

  constructor(private readonly ctx: AppContext) {
    const operator = can(ctx, "operator");
    const form = h(
      "form",
      { class: "plan-form", testid: "fleet-plan-form" },
      h("p", { class: "muted" }, "Split the field among mowers: each mows its own region, planned for its own deck and turning radius."),
      h("fieldset", { class: "fleet-fieldset" }, h("legend", {}, "Mowers"), this.choices),
      h("div", { class: "toolbar" }, this.submit),
    );
    form.addEventListener("submit", (e) => {
      e.preventDefault();
      void this.plan();
    });
    this.element = h(
      "div",
      { class: "fleet-plan", testid: "fleet-plan-section" },
      h("h3", { class: "list-title" }, "Several mowers"),
      operator ? form : null,
      this.error,
      this.result,
      h("h4", { class: "list-title" }, "Fleet plans of this field"),
      this.history,
    );
    ctx.bus.on("mowers-changed", () => this.renderChoices());
    ctx.bus.on("field-selected", (f) => this.onField(f));
    ctx.bus.on("plan-ready", () => this.forgetShown());
    this.onField(null);
  }

  private onField(field: Field | null): void {
    this.fieldId = field?.id ?? null;
    this.element.hidden = !field;
    showError(this.error, "");
    this.plans = [];
    const shown = this.ctx.layers.fleetPlan.shown;
    if (shown && shown.field_id === field?.id) this.renderResult(shown);
    else {
      if (shown && !this.ctx.layers.fleetPlan.pinned) this.ctx.layers.fleetPlan.clear();
      replaceChildren(this.result);
    }
    replaceChildren(this.history);
    if (field) void this.loadHistory(field.id);
    this.renderChoices();
  }

  /** A single plan took the map: this section's figures no longer describe what is drawn. */
  private forgetShown(): void {
    if (!this.ctx.layers.fleetPlan.pinned) this.ctx.layers.fleetPlan.clear();
    replaceChildren(this.result);
    this.renderHistory();
  }

  private async loadHistory(fieldId: number): Promise<void> {
    try {
      const plans = await this.ctx.api.listFleetPlans(fieldId);
      if (this.fieldId !== fieldId) return;
      this.plans = plans ?? [];
    } catch {
      // the listing is a convenience: a new fleet plan is still made and shown
    }
    this.renderHistory();
  }

  private renderHistory(): void {
    if (this.plans.length === 0) {
      replaceChildren(this.history, h("li", { class: "empty" }, "No fleet plans yet."));
      return;
    }
    const shown = this.ctx.layers.fleetPlan.shown?.id;
    replaceChildren(
      this.history,
      ...[...this.plans]
        .sort((a, b) => b.id - a.id)
        .map((fp) =>
          h(
            "li",
            {
              class: fp.id === shown ? "item selected" : "item",
              "data-fleet-plan-id": fp.id,
              tabindex: 0,
              onclick: () => void this.show(fp, true),
              onkeydown: (e: Event) => {
                if ((e as KeyboardEvent).key === "Enter") void this.show(fp, true);
              },
            },
            h("span", { class: "item-name" }, `Fleet plan ${fp.id}`),
            h(
              "span",
              { class: "item-meta" },
              `${fp.plans.map((p) => this.ctx.state.mowerName(p.mower_id ?? undefined)).join(", ")} · ${formatDuration(fp.makespan_s)} · ${formatTime(fp.created_at)}`,
            ),
          ),
        ),
    );
  }

  /** The mowers that can take a region: approved and with an announced vehicle profile. */
  private candidates(): Mower[] {
    return this.ctx.state.mowers.filter((m) => m.approved && m.vehicle);
  }

  /** Checkboxes, redrawn only when the fleet changes (a tick stays under the operator's finger). */
  private renderChoices(): void {
    const mowers = this.candidates();
    const key = JSON.stringify(mowers.map((m) => [m.id, m.name, m.online, m.vehicle?.cut_width_m]));
    if (key !== this.mowersKey) {
      this.mowersKey = key;
      for (const id of [...this.chosen]) if (!mowers.some((m) => m.id === id)) this.chosen.delete(id);
      replaceChildren(
        this.choices,
        mowers.length === 0 ? h("p", { class: "muted" }, "No approved mower has announced its vehicle yet.") : null,
        ...mowers.map((m) => {
          const box = h("input", { type: "checkbox", value: m.id, checked: this.chosen.has(m.id), "data-mower-id": m.id });
          box.addEventListener("change", () => {
            if (box.checked) this.chosen.add(m.id);
            else this.chosen.delete(m.id);
            this.updateSubmit();
          });
          return h(
            "label",
            { class: "inline fleet-choice" },
            box,
            `${m.name}${m.online ? "" : " (offline)"}${m.vehicle ? ` · ${m.vehicle.cut_width_m} m deck` : ""}`,
          );
        }),
      );
    }
    this.updateSubmit();
  }

  private updateSubmit(): void {
    const n = this.chosen.size;
    this.submit.disabled = this.busy || n < 2;
    this.submit.textContent = this.busy ? "Splitting…" : n < 2 ? "Choose two or more mowers" : `Split among ${n} mowers`;
  }

  private async plan(): Promise<void> {
    const fieldId = this.fieldId;
    if (fieldId === null || this.busy || this.chosen.size < 2) return;
    showError(this.error, "");
    this.busy = true;
    this.updateSubmit();
    // in the fleet's order, so the same choice makes the same request
    const ids = this.candidates()
      .map((m) => m.id)
      .filter((id) => this.chosen.has(id));
    try {
      const fp = await this.ctx.api.createFleetPlan(fieldId, ids);
      this.plans.push(fp);
      if (this.fieldId === fieldId) await this.show(fp, false);
    } catch (err) {
      showError(this.error, messageOf(err));
    } finally {
      this.busy = false;
      this.updateSubmit();
    }
  }

  /** Draws the regions, then each region's path as its plan arrives. */
  private async show(fp: FleetPlan, fit: boolean): Promise<void> {
    this.ctx.layers.plan.clear();
    this.ctx.layers.fleetPlan.pinned = false;
    this.ctx.layers.fleetPlan.show(fp, (id) => this.ctx.state.mowerName(id ?? undefined));
    if (fit) this.ctx.layers.fleetPlan.fit();
    this.renderResult(fp);
    this.renderHistory();
    this.ctx.bus.emit("fleet-plan-shown", fp);
    await Promise.all(
      fp.plans.map(async (part) => {
        try {
          const plan = this.ctx.state.plans.get(part.plan_id) ?? (await this.ctx.api.getPlan(part.plan_id));
          if (this.ctx.layers.fleetPlan.shown?.id === fp.id) this.ctx.layers.fleetPlan.setPath(part.position, plan);
        } catch {
          // the region is drawn; its path is left out
        }
      }),
    );
  }

  private renderResult(fp: FleetPlan): void {
    const stat = (label: string, testid: string, value: string) =>
      h("div", { class: "stat" }, h("dt", {}, label), h("dd", { testid }, value));
    const dispatchError = h("div", { class: "error", testid: "fleet-dispatch-error", role: "alert", hidden: true });
    const dispatch = h("button", { class: "primary", testid: "fleet-dispatch" }, "Dispatch all");
    dispatch.addEventListener("click", () => void this.dispatch(fp, dispatch, dispatchError));
    replaceChildren(
      this.result,
      h("h4", {}, `Fleet plan ${fp.id}`),
      h(
        "ul",
        { class: "fleet-parts", testid: "fleet-plan-parts" },
        ...[...fp.plans]
          .sort((a, b) => a.position - b.position)
          .map((p) =>
            h(
              "li",
              { class: "fleet-part", "data-mower-id": p.mower_id ?? "", style: `border-left-color: ${fleetColour(p.position)}` },
              h("span", { class: "fleet-swatch", style: `background: ${fleetColour(p.position)}`, title: fleetColourName(p.position) }),
              h("span", { class: "item-name" }, this.ctx.state.mowerName(p.mower_id ?? undefined)),
              h("span", { class: "item-meta" }, `region ${p.position + 1} (${fleetColourName(p.position)}) · plan ${p.plan_id}`),
              h("span", { class: "fleet-part-time", testid: "fleet-part-time" }, formatDuration(p.est_duration_s)),
              p.start_delay_s > 0
                ? h("span", { class: "item-meta", testid: "fleet-part-delay" }, `starts ${formatDuration(p.start_delay_s)} later to keep clear`)
                : null,
            ),
          ),
      ),
      h(
        "dl",
        { class: "stat-grid" },
        stat("Makespan (all done)", "fleet-makespan", formatDuration(fp.makespan_s)),
        stat("Predicted missed area", "fleet-missed", formatPercent(fp.predicted_missed_fraction, 2)),
        stat("Overlap between regions", "fleet-margin", `${fp.margin_m.toFixed(1)} m`),
        stat("Safety distance", "fleet-safety", `${fp.safety_distance_m.toFixed(1)} m`),
        fp.predicted_min_distance_m !== null
          ? stat("Closest approach (forecast)", "fleet-closest", `${fp.predicted_min_distance_m.toFixed(1)} m`)
          : null,
      ),
      can(this.ctx, "operator") && fp.plans.every((p) => p.mower_id) ? h("div", { class: "toolbar" }, dispatch) : null,
      dispatchError,
    );
  }

  private async dispatch(fp: FleetPlan, button: HTMLButtonElement, error: HTMLElement): Promise<void> {
    showError(error, "");
    button.disabled = true;
    try {
      const fm = await this.ctx.api.createFleetMission(fp.id);
      this.ctx.bus.emit("fleet-mission-follow", fm);
      this.ctx.bus.emit("show-panel", "missions");
    } catch (err) {
      showError(error, messageOf(err));
    } finally {
      button.disabled = false;
    }
  }
}
