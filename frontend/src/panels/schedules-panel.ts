// Schedules: recurring missions of a field (a stored plan, or planned for a vehicle profile at each run),
// the days, the start time and the allowed window; each shows its next start and what its last run came to.

import { messageOf } from "../api";
import { can, type AppContext } from "../context";
import { h, replaceChildren, showError } from "../dom";
import { formatTime } from "../format";
import type { Schedule, ScheduleInput, Weekday } from "../types";

const DAYS: [Weekday, string][] = [
  ["mon", "Mon"],
  ["tue", "Tue"],
  ["wed", "Wed"],
  ["thu", "Thu"],
  ["fri", "Fri"],
  ["sat", "Sat"],
  ["sun", "Sun"],
];
const REFRESH_MS = 10_000;

const STATUS_TEXT: Record<string, string> = {
  started: "Started",
  waiting: "Waiting",
  missed: "Missed",
  failed: "Failed",
  starting: "Starting",
};

export class SchedulesPanel {
  readonly element: HTMLElement;
  private readonly list = h("ul", { class: "item-list", testid: "schedule-list" });
  private readonly error = h("div", { class: "error", testid: "schedule-error", role: "alert", hidden: true });
  private readonly name = h("input", { type: "text", testid: "schedule-name", required: true, maxLength: 200, autocomplete: "off" });
  private readonly field = h("select", { testid: "schedule-field", required: true });
  private readonly source = h("select", { testid: "schedule-source", required: true });
  private readonly startTime = h("input", { type: "time", testid: "schedule-start", required: true, value: "07:00" });
  private readonly notBefore = h("input", { type: "time", testid: "schedule-not-before" });
  private readonly notAfter = h("input", { type: "time", testid: "schedule-not-after" });
  private readonly zone = h("input", {
    type: "text",
    testid: "schedule-timezone",
    required: true,
    value: Intl.DateTimeFormat().resolvedOptions().timeZone || "UTC",
  });
  private readonly battery = h("input", { type: "number", testid: "schedule-battery", min: 0, max: 100, step: 1, value: 50 });
  private readonly days = DAYS.map(([id]) => h("input", { type: "checkbox", value: id, testid: `schedule-day-${id}` }));
  private timer: number | undefined;

  constructor(private readonly ctx: AppContext) {
    const parts: (HTMLElement | null)[] = [];
    if (can(ctx, "operator")) parts.push(this.form());
    parts.push(this.error, h("h3", { class: "list-title" }, "Schedules"), this.list);
    this.element = h("section", { class: "panel", testid: "schedules-panel" }, ...parts);
    ctx.bus.on("fields-changed", () => void this.fillFields());
    ctx.bus.on("plans-changed", () => void this.fillSources());
  }

  private form(): HTMLElement {
    const dayBoxes = h(
      "fieldset",
      { class: "days" },
      h("legend", {}, "Days"),
      ...DAYS.map(([, label], i) => h("label", { class: "inline" }, this.days[i], label)),
    );
    this.field.addEventListener("change", () => void this.fillSources());
    const form = h(
      "form",
      { class: "schedule-form", testid: "schedule-form" },
      h("h3", {}, "New schedule"),
      h("label", {}, "Name", this.name),
      h("label", {}, "Field", this.field),
      h("label", {}, "Plan or vehicle to plan for", this.source),
      dayBoxes,
      h("label", {}, "Start time", this.startTime),
      h("label", {}, "Not before", this.notBefore),
      h("label", {}, "Not after (must be done by)", this.notAfter),
      h("label", {}, "Time zone", this.zone),
      h("label", {}, "Least battery to start (%)", this.battery),
      h("div", { class: "toolbar" }, h("button", { type: "submit", class: "primary", testid: "schedule-create" }, "Add schedule")),
    );
    form.addEventListener("submit", (e) => {
      e.preventDefault();
      void this.create();
    });
    return form;
  }

  start(): void {
    void this.fillFields();
    void this.load();
    this.timer = window.setInterval(() => void this.load(), REFRESH_MS);
  }

  stop(): void {
    window.clearInterval(this.timer);
  }

  private async fillFields(): Promise<void> {
    const chosen = this.field.value;
    replaceChildren(
      this.field,
      ...this.ctx.state.fields.map((f) => h("option", { value: f.id, selected: String(f.id) === chosen }, f.name)),
    );
    await this.fillSources();
  }

  private async fillSources(): Promise<void> {
    const fieldId = Number(this.field.value);
    const chosen = this.source.value;
    const options: HTMLOptionElement[] = [];
    try {
      if (fieldId) {
        const plans = (await this.ctx.api.listPlans(fieldId)) ?? [];
        for (const p of plans) {
          const width = p.params.cut_width_m;
          const label = `plan ${p.id}${typeof width === "number" ? ` (${width} m cut)` : ""}`;
          options.push(h("option", { value: `plan:${p.id}` }, label));
        }
      }
      for (const v of (await this.ctx.api.listVehicleProfiles()) ?? []) {
        options.push(h("option", { value: `profile:${v.id}` }, `plan for ${v.name} at each run`));
      }
    } catch (err) {
      showError(this.error, messageOf(err));
    }
    replaceChildren(this.source, ...options);
    if (options.some((o) => o.value === chosen)) this.source.value = chosen;
  }

  async load(): Promise<void> {
    try {
      const schedules = (await this.ctx.api.listSchedules()) ?? [];
      replaceChildren(this.list, ...schedules.map((s) => this.item(s)));
      if (schedules.length === 0) this.list.append(h("li", { class: "muted" }, "No schedules yet."));
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }

  private item(s: Schedule): HTMLElement {
    const days = s.days.map((d) => DAYS.find(([id]) => id === d)?.[1] ?? d).join(" ");
    const allowed = [s.not_before ? `not before ${s.not_before}` : "", s.not_after ? `done by ${s.not_after}` : ""]
      .filter(Boolean)
      .join(", ");
    const last = s.last_result;
    return h(
      "li",
      { class: "item schedule-item", testid: "schedule-item", "data-schedule-id": s.id },
      h("span", { class: "item-name" }, s.name),
      h("span", { class: "item-meta" }, `${this.ctx.state.fieldName(s.field_id)} · ${days} at ${s.start_time} (${s.timezone})`),
      allowed ? h("span", { class: "item-meta" }, allowed) : null,
      h("span", { class: "item-meta", testid: "schedule-next" }, `next: ${s.next_start ? formatTime(s.next_start) : "–"}`),
      h(
        "span",
        { class: `schedule-last status-${last?.status ?? "none"}`, testid: "schedule-last" },
        last ? `${STATUS_TEXT[last.status] ?? last.status}: ${last.reason}` : "Not run yet",
      ),
      can(this.ctx, "operator")
        ? h("button", { class: "danger small", testid: "schedule-delete", onclick: () => void this.remove(s.id) }, "Delete")
        : null,
    );
  }

  private input(): ScheduleInput | string {
    const [kind, id] = this.source.value.split(":");
    const days = this.days.filter((d) => d.checked).map((d) => d.value as Weekday);
    if (!this.field.value) return "Choose a field.";
    if (!id) return "Choose a plan or a vehicle profile (plan the field first, or have an admin add a profile).";
    if (days.length === 0) return "Choose at least one day.";
    return {
      name: this.name.value.trim(),
      field_id: Number(this.field.value),
      plan_id: kind === "plan" ? Number(id) : null,
      vehicle_profile_id: kind === "profile" ? Number(id) : null,
      days,
      start_time: this.startTime.value,
      not_before: this.notBefore.value || null,
      not_after: this.notAfter.value || null,
      timezone: this.zone.value.trim(),
      min_battery_pct: Number(this.battery.value),
    };
  }

  private async create(): Promise<void> {
    showError(this.error, "");
    const body = this.input();
    if (typeof body === "string") {
      showError(this.error, body);
      return;
    }
    try {
      await this.ctx.api.createSchedule(body);
      this.name.value = "";
      await this.load();
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }

  private async remove(id: number): Promise<void> {
    showError(this.error, "");
    try {
      await this.ctx.api.deleteSchedule(id);
      await this.load();
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }
}
