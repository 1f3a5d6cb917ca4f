// The card of a fleet mission: what all its mowers mowed together and the makespan so far, commands for all
// of them, and one row per mower in its region's colour with its state, progress, own commands and the
// hand-over of what a stopped mower left to another mower. Built once per fleet mission and updated in
// place (rows are rebuilt only when the set of missions changes), so a click never lands on a replaced
// button while the card refreshes.

import { h, replaceChildren } from "../dom";
import { fleetColour, fleetColourName } from "../fleet-colours";
import { formatClock, formatDuration, formatPercent } from "../format";
import type { FleetCommand, FleetMission, FleetMissionPart, MissionState } from "../types";
import { COMMANDS_BY_STATE, fractionOf, setText } from "./mission-card";

/** What a card's buttons ask for; `mowerId` undefined means every mission it applies to. */
/** A mower the hand-over select offers; `why` says why it cannot take over now (the option is disabled). */
export interface HandOverTarget {
  id: string;
  name: string;
  why?: string;
}

export interface FleetCardActions {
  command(cmd: FleetCommand, mowerId?: string): void;
  handOver(fromMowerId: string, toMowerId: string): void;
  close(): void;
}

/** A mower whose mission stopped before its region was done: what it left can go to another mower (which
 * starts where it stopped, backend/fleet/fleet_handover.py). */
const HANDOVER_STATES: readonly MissionState[] = ["paused", "failed", "aborted"];

const COMMAND_LABELS: Record<FleetCommand, string> = { pause: "Pause", resume: "Resume", abort: "Abort" };

function progressBar(testid: string, label: string): { bar: HTMLElement; set: (fraction: number, text: string) => void } {
  const fill = h("div", { class: "progress-fill" });
  const text = h("span", { class: "progress-text" });
  const bar = h("div", { class: "progress", testid, role: "progressbar", "aria-label": label, "aria-valuemin": 0, "aria-valuemax": 100 }, fill, text);
  return {
    bar,
    set: (fraction, caption) => {
      bar.setAttribute("aria-valuenow", String(Math.round(fraction * 100)));
      fill.style.width = `${(fraction * 100).toFixed(1)}%`;
      setText(text, caption);
    },
  };
}

class MemberRow {
  readonly element: HTMLElement;
  private readonly state = h("span", { testid: "fleet-member-state" });
  private readonly progress: ReturnType<typeof progressBar>;
  private readonly covered = h("div", { class: "muted", testid: "fleet-member-covered" });
  private readonly reason = h("div", { class: "muted", testid: "fleet-member-reason" });
  private readonly buttons: Record<FleetCommand, HTMLButtonElement>;
  private readonly handOver = h("div", { class: "handover", testid: "fleet-handover", hidden: true });
  private readonly target = h("select", { testid: "fleet-handover-to" });
  private readonly handOverButton = h("button", { testid: "fleet-handover-submit" }, "Hand over");
  private targetsKey = "";

  constructor(
    readonly part: FleetMissionPart,
    private readonly mowerName: string,
    canCommand: boolean,
    actions: FleetCardActions,
  ) {
    const colour = fleetColour(part.position);
    this.progress = progressBar("fleet-member-progress", `Progress of ${mowerName}`);
    const button = (cmd: FleetCommand): HTMLButtonElement =>
      h(
        "button",
        { class: cmd === "abort" ? "danger" : "", testid: `fleet-member-${cmd}`, "aria-label": `${COMMAND_LABELS[cmd]} ${mowerName}`, onclick: () => actions.command(cmd, part.mower_id) },
        COMMAND_LABELS[cmd],
      );
    this.buttons = { pause: button("pause"), resume: button("resume"), abort: button("abort") };
    this.target.setAttribute("aria-label", `Hand over what ${mowerName} left to`);
    this.handOverButton.addEventListener("click", () => {
      if (this.target.value) actions.handOver(part.mower_id, this.target.value);
    });
    this.handOver.append(h("span", { class: "muted" }, "Hand over to…"), this.target, this.handOverButton);
    this.element = h(
      "li",
      { class: "fleet-member", "data-mower-id": part.mower_id, "data-mission-id": part.id, style: `border-left-color: ${colour}` },
      h(
        "div",
        { class: "mission-head" },
        h("span", { class: "fleet-member-name" }, h("span", { class: "fleet-swatch", style: `background: ${colour}`, title: fleetColourName(part.position) }), mowerName),
        this.state,
      ),
      h("div", { class: "muted" }, `Region ${part.position + 1} (${fleetColourName(part.position)}) · mission ${part.id}`),
      this.progress.bar,
      this.covered,
      this.reason,
      canCommand ? h("div", { class: "toolbar" }, this.buttons.pause, this.buttons.resume, this.buttons.abort) : null,
      canCommand ? this.handOver : null,
    );
  }

  update(m: FleetMissionPart, others: HandOverTarget[], missionMower: (missionId: number) => string): void {
    setText(this.state, m.state);
    this.state.className = `state state-${m.state}`;
    const fraction = fractionOf(m.progress) ?? 0;
    this.progress.set(fraction, formatPercent(fraction, 1));
    setText(this.covered, `Mowed ${formatPercent(m.covered_fraction)} of the field`);
    const notes = [
      m.takes_over_mission_id ? `Takes over from ${missionMower(m.takes_over_mission_id)} (mission ${m.takes_over_mission_id})` : "",
      m.handed_over_to_mission_id ? `Handed over to ${missionMower(m.handed_over_to_mission_id)} (mission ${m.handed_over_to_mission_id})` : "",
      m.state === "pending" && m.dispatch_at ? `Waits to keep clear of the others: starts at ${formatClock(m.dispatch_at)}` : "",
      m.handed_over_to_mission_id ? "" : m.reason,
    ].filter(Boolean);
    this.reason.hidden = notes.length === 0;
    setText(this.reason, notes.join(" · "));
    const allowed = COMMANDS_BY_STATE[m.state] ?? [];
    for (const [cmd, b] of Object.entries(this.buttons) as Array<[FleetCommand, HTMLButtonElement]>) b.disabled = !allowed.includes(cmd);
    this.handOver.hidden = !HANDOVER_STATES.includes(m.state) || Boolean(m.handed_over_to_mission_id) || others.length === 0;
    const key = JSON.stringify(others);
    if (key !== this.targetsKey) {
      // redrawn only when the choice changes: an open drop-down stays open while the card refreshes
      this.targetsKey = key;
      const keep = this.target.value;
      replaceChildren(this.target, ...others.map((o) => h("option", { value: o.id, disabled: Boolean(o.why) }, o.why ? `${o.name} (${o.why})` : o.name)));
      const usable = others.filter((o) => !o.why);
      this.target.value = usable.some((o) => o.id === keep) ? keep : (usable[0]?.id ?? "");
    }
    this.handOverButton.disabled = !others.some((o) => !o.why);
  }

  get name(): string {
    return this.mowerName;
  }
}

export class FleetMissionCard {
  readonly element: HTMLElement;
  readonly fleetMissionId: number;
  private readonly title = h("strong", {});
  private readonly summary = h("span", { testid: "fleet-mission-state" });
  private readonly sub = h("div", { class: "muted" });
  private readonly covered = progressBar("fleet-covered", "Field mowed by all mowers together");
  private readonly coveredText = h("div", { class: "muted", testid: "fleet-covered-text" });
  private readonly makespan = h("div", { class: "muted", testid: "fleet-mission-makespan" });
  private readonly rows = h("ul", { class: "fleet-members", testid: "fleet-members" });
  private readonly buttons: Record<FleetCommand, HTMLButtonElement>;
  private readonly closeButton: HTMLButtonElement;
  private members = new Map<number, MemberRow>();
  private membersKey = "";

  constructor(
    fm: FleetMission,
    private readonly canCommand: boolean,
    private readonly mowerName: (id: string) => string,
    private readonly actions: FleetCardActions,
  ) {
    this.fleetMissionId = fm.id;
    const button = (cmd: FleetCommand): HTMLButtonElement =>
      h("button", { class: cmd === "abort" ? "danger" : "", testid: `fleet-${cmd}-all`, onclick: () => actions.command(cmd) }, `${COMMAND_LABELS[cmd]} all`);
    this.buttons = { pause: button("pause"), resume: button("resume"), abort: button("abort") };
    this.closeButton = h("button", { testid: "fleet-mission-close", onclick: () => actions.close() }, "Close");
    this.element = h(
      "div",
      { class: "mission-card-body" },
      h("div", { class: "mission-head" }, this.title, this.summary),
      this.sub,
      this.covered.bar,
      this.coveredText,
      this.makespan,
      canCommand ? h("div", { class: "toolbar" }, this.buttons.pause, this.buttons.resume, this.buttons.abort) : null,
      this.rows,
      this.closeButton,
    );
  }

  /** `idle`: approved online mowers outside this fleet mission that are on no mission (they may take over). */
  update(fm: FleetMission, fieldName: string, idle: string[] = []): void {
    setText(this.title, `Fleet mission ${fm.id}`);
    const states = fm.missions.map((m) => m.state);
    const open = states.filter((s) => s !== "completed" && s !== "aborted" && s !== "failed");
    const summary = fm.finished ? "finished" : open.includes("running") ? "running" : open.every((s) => s === "paused") ? "paused" : (open[0] ?? "running");
    setText(this.summary, summary);
    this.summary.className = `state state-${summary === "finished" ? "completed" : summary}`;
    setText(this.sub, `${fieldName} · fleet plan ${fm.fleet_plan_id} · ${fm.missions.length} mowers`);
    this.covered.set(fm.covered_fraction, formatPercent(fm.covered_fraction, 1));
    setText(this.coveredText, `Field mowed by all together: ${formatPercent(fm.covered_fraction)} of the ${formatPercent(fm.predicted_covered_fraction)} planned`);
    setText(
      this.makespan,
      fm.makespan_s === null
        ? `Not started yet · estimated ${formatDuration(fm.predicted_makespan_s)} until all are done`
        : `${fm.finished ? "Took" : "Running for"} ${formatDuration(fm.makespan_s)} · estimated ${formatDuration(fm.predicted_makespan_s)}`,
    );
    for (const cmd of Object.keys(this.buttons) as FleetCommand[]) {
      this.buttons[cmd].disabled = !states.some((s) => (COMMANDS_BY_STATE[s] ?? []).includes(cmd));
    }
    const key = fm.missions.map((m) => m.id).join(",");
    if (key !== this.membersKey) {
      this.membersKey = key;
      this.members = new Map(fm.missions.map((m) => [m.id, new MemberRow(m, this.mowerName(m.mower_id), this.canCommand, this.actions)]));
      replaceChildren(this.rows, ...[...this.members.values()].map((r) => r.element));
    }
    // a stopped mower's part goes to a member whose own (newest) mission has completed, or to an idle mower
    const newest = new Map<string, FleetMissionPart>();
    for (const m of fm.missions) if ((newest.get(m.mower_id)?.id ?? -1) < m.id) newest.set(m.mower_id, m);
    const byMission = new Map(fm.missions.map((m) => [m.id, m.mower_id]));
    const missionMower = (id: number) => this.mowerName(byMission.get(id) ?? "");
    for (const m of fm.missions) {
      const others: HandOverTarget[] = [
        ...[...newest.values()]
          .filter((o) => o.mower_id !== m.mower_id)
          .map((o) => ({ id: o.mower_id, name: this.mowerName(o.mower_id), why: o.state === "completed" ? undefined : "its own region is not done" })),
        ...idle.filter((id) => !newest.has(id)).map((id) => ({ id, name: this.mowerName(id) })),
      ];
      this.members.get(m.id)?.update(m, others, missionMower);
    }
    this.closeButton.hidden = !fm.finished;
  }
}
