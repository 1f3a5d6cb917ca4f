// The card of the mission being followed: built once per mission and updated in place, so its buttons
// stay the same elements while telemetry streams in (a click never lands on a replaced button).

import { h } from "../dom";
import { formatPercent } from "../format";
import type { Mission, MissionState } from "../types";

export type MissionCommand = "pause" | "resume" | "abort";

export const COMMANDS_BY_STATE: Record<MissionState, MissionCommand[]> = {
  pending: ["abort"],
  dispatched: ["pause", "abort"],
  running: ["pause", "abort"],
  paused: ["resume", "abort"],
  completed: [],
  aborted: [],
  failed: [],
};

/** A fraction 0..1, whether the server sends a fraction or a percentage. */
export function fractionOf(v: unknown): number | null {
  if (typeof v !== "number" || !Number.isFinite(v)) return null;
  return Math.min(1, Math.max(0, v > 1 ? v / 100 : v));
}

export function progressFraction(m: Mission): number {
  return fractionOf(m.progress) ?? fractionOf(m.covered_fraction) ?? 0;
}

export class MissionCard {
  readonly element: HTMLElement;
  readonly missionId: number;
  private readonly title = h("strong", {});
  private readonly state = h("span", { testid: "mission-state" });
  private readonly sub = h("div", { class: "muted" });
  private readonly bar = h("div", {
    class: "progress",
    testid: "mission-progress",
    role: "progressbar",
    "aria-label": "Progress of the mission",
    "aria-valuemin": 0,
    "aria-valuemax": 100,
  });
  private readonly fill = h("div", { class: "progress-fill" });
  private readonly barText = h("span", { class: "progress-text" });
  private readonly covered = h("div", { class: "muted", testid: "mission-covered" });
  private readonly reason = h("div", { class: "muted", testid: "mission-reason" });
  private readonly buttons: Record<MissionCommand, HTMLButtonElement>;
  private readonly close: HTMLButtonElement;

  constructor(
    mission: Mission,
    canCommand: boolean,
    onCommand: (cmd: MissionCommand) => void,
    onClose: () => void,
  ) {
    this.missionId = mission.id;
    const button = (cmd: MissionCommand, label: string, cls = ""): HTMLButtonElement =>
      h("button", { class: cls, testid: `mission-${cmd}`, onclick: () => onCommand(cmd) }, label);
    this.buttons = { pause: button("pause", "Pause"), resume: button("resume", "Resume"), abort: button("abort", "Abort", "danger") };
    this.close = h("button", { testid: "mission-close", onclick: onClose }, "Close");
    this.bar.append(this.fill, this.barText);
    this.element = h(
      "div",
      { class: "mission-card-body" },
      h("div", { class: "mission-head" }, this.title, this.state),
      this.sub,
      this.bar,
      this.covered,
      this.reason,
      canCommand ? h("div", { class: "toolbar" }, this.buttons.pause, this.buttons.resume, this.buttons.abort) : null,
      this.close,
    );
  }

  update(m: Mission, mowerName: string, active: boolean): void {
    const fraction = progressFraction(m);
    const covered = fractionOf(m.covered_fraction);
    const allowed = COMMANDS_BY_STATE[m.state] ?? [];
    setText(this.title, `Mission ${m.id}`);
    setText(this.state, m.state);
    this.state.className = `state state-${m.state}`;
    setText(this.sub, `${mowerName} · plan ${m.plan_id}`);
    this.bar.setAttribute("aria-valuenow", String(Math.round(fraction * 100)));
    this.fill.style.width = `${(fraction * 100).toFixed(1)}%`;
    setText(this.barText, formatPercent(fraction, 1));
    this.covered.hidden = covered === null;
    setText(this.covered, covered === null ? "" : `Field mowed: ${formatPercent(covered)}`);
    this.reason.hidden = !m.reason;
    setText(this.reason, m.reason ?? "");
    for (const [cmd, b] of Object.entries(this.buttons) as Array<[MissionCommand, HTMLButtonElement]>) {
      b.disabled = !allowed.includes(cmd);
    }
    this.close.hidden = active;
  }
}

/** Sets a text only when it changed (no needless layout while the card refreshes). */
export function setText(el: HTMLElement, text: string): void {
  if (el.textContent !== text) el.textContent = text;
}
