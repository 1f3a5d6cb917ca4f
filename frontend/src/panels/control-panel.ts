// Remote control of the chosen mower, for operators (a viewer sees none of it): emergency stop and its reset,
// deck height, return to the mission's start or home (a way the server plans inside the field and the mower
// drives as a mission of its own, its cutter off), manual drive with a dead-man button, boundary recording.
// Every command goes through the server, which audits it. The stop for the whole fleet is in the top bar.

import { messageOf } from "../api";
import type { AppContext } from "../context";
import { h, replaceChildren, showError } from "../dom";
import type { Field, MowerCommand } from "../types";

export const DECK_MIN_CM = 8; // the mower's deck travel (the command's limits on the wire)
export const DECK_MAX_CM = 30;
export const MANUAL_MAX_MPS = 1.0; // the fastest the dead-man button drives
const DEADMAN_REPEAT_MS = 250; // held: the drive command is repeated this often ...
const DEADMAN_HOLD_S = 0.6; // ... and the mower stops by itself this long after the last one

export class ControlPanel {
  readonly element: HTMLElement;
  private mowerId: string | null = null;
  private readonly title = h("h3", {}, "No mower chosen");
  private readonly body = h("div", { class: "control-body", hidden: true });
  private readonly result = h("div", { class: "notice", testid: "control-notice", role: "status", hidden: true });
  private readonly error = h("div", { class: "error", testid: "control-error", role: "alert", hidden: true });
  private readonly resetConfirm: HTMLElement;
  private readonly returnConfirm: HTMLElement;
  private readonly returnQuestion = h("span", {});
  private returnTo: "return_to_start" | "return_home" = "return_to_start";
  private readonly returnHome = h("button", { testid: "return-home", hidden: true, onclick: () => this.askReturn("return_home") }, "Return home");
  private readonly deck = h("input", {
    type: "number",
    testid: "deck-height",
    min: DECK_MIN_CM,
    max: DECK_MAX_CM,
    step: 0.5,
    value: "12",
    "aria-label": "deck height in cm",
  });
  private readonly speed = h("input", { type: "range", testid: "manual-speed", min: -MANUAL_MAX_MPS, max: MANUAL_MAX_MPS, step: 0.1, value: "0.5" });
  private readonly steer = h("input", { type: "range", testid: "manual-steer", min: -30, max: 30, step: 1, value: "0" });
  private readonly recordName = h("input", { type: "text", testid: "record-name", maxlength: 200, placeholder: "Name of the new field" });
  private timer: number | undefined;

  constructor(
    private readonly ctx: AppContext,
    private readonly onField: (field: Field) => void,
  ) {
    this.resetConfirm = h(
      "div",
      { class: "confirm", testid: "estop-reset-confirm", hidden: true },
      h("span", {}, "Is the mower clear to move again?"),
      h("button", { class: "danger", testid: "estop-reset-yes", onclick: () => void this.resetStop() }, "Reset the stop"),
      h("button", { onclick: () => (this.resetConfirm.hidden = true) }, "Keep stopped"),
    );
    this.returnConfirm = h(
      "div",
      { class: "confirm", testid: "return-confirm", hidden: true },
      this.returnQuestion,
      h("button", { testid: "return-yes", onclick: () => void this.sendBack() }, "Drive back"),
      h("button", { onclick: () => (this.returnConfirm.hidden = true) }, "Stay"),
    );
    const deadman = h(
      "button",
      { class: "deadman", testid: "deadman", title: "Drives while held; lets go: the mower stops" },
      "Hold to drive",
    );
    deadman.addEventListener("pointerdown", (e) => {
      deadman.setPointerCapture((e as PointerEvent).pointerId);
      this.startDriving(deadman);
    });
    for (const ev of ["pointerup", "pointercancel", "lostpointercapture"]) deadman.addEventListener(ev, () => this.stopDriving(deadman));
    // a finger held on it is a hold, not a long press that opens a menu
    deadman.addEventListener("contextmenu", (e) => e.preventDefault());
    replaceChildren(
      this.body,
      h(
        "div",
        { class: "toolbar" },
        h("button", { class: "estop", testid: "estop-mower", onclick: () => void this.send({ command: "estop" }, "Emergency stop sent.") }, "Emergency stop"),
        h("button", { testid: "estop-reset", onclick: () => (this.resetConfirm.hidden = false) }, "Reset stop…"),
      ),
      this.resetConfirm,
      h(
        "div",
        { class: "toolbar" },
        h("label", { class: "inline" }, `Deck height (${DECK_MIN_CM}–${DECK_MAX_CM} cm)`, this.deck),
        h("button", { testid: "deck-set", onclick: () => void this.setDeck() }, "Set"),
      ),
      h(
        "div",
        { class: "toolbar" },
        h("button", { testid: "return-start", onclick: () => this.askReturn("return_to_start") }, "Return to start"),
        this.returnHome,
      ),
      this.returnConfirm,
      h("h4", {}, "Manual drive"),
      h("label", {}, `Speed (m/s, at most ${MANUAL_MAX_MPS}; negative backs up)`, this.speed),
      h("label", {}, "Steering (°, positive turns left)", this.steer),
      deadman,
      h("h4", {}, "Boundary recording"),
      h(
        "div",
        { class: "toolbar" },
        h("button", { testid: "record-start", onclick: () => void this.send({ command: "record_boundary_start" }, "Recording: drive round the field, then stop.") }, "Start recording"),
      ),
      h(
        "div",
        { class: "toolbar" },
        this.recordName,
        h("button", { testid: "record-stop", onclick: () => void this.stopRecording() }, "Stop and save field"),
      ),
    );
    this.element = h("section", { class: "panel", testid: "control-panel" }, this.title, this.body, this.result, this.error);
    ctx.bus.on("mower-focus", (id) => this.choose(id));
    ctx.bus.on("mowers-changed", () => this.renderTitle());
  }

  private choose(id: string): void {
    if (id !== this.mowerId) this.stopDriving();
    this.mowerId = id;
    this.resetConfirm.hidden = true;
    this.returnConfirm.hidden = true;
    this.body.hidden = false;
    this.clear();
    this.renderTitle();
  }

  private renderTitle(): void {
    const mower = this.ctx.state.mowers.find((m) => m.id === this.mowerId);
    this.returnHome.hidden = !mower?.home; // only a mower with a home point can be sent home
    this.title.textContent = this.mowerId ? this.ctx.state.mowerName(this.mowerId) : "No mower chosen: pick one in the fleet list or on the map";
  }

  private clear(): void {
    showError(this.result, "");
    showError(this.error, "");
  }

  private async send(cmd: MowerCommand, done: string): Promise<boolean> {
    if (!this.mowerId) return false;
    this.clear();
    try {
      const reply = await this.ctx.api.commandMower(this.mowerId, cmd);
      showError(this.result, reply.reason ? `${done} (${reply.reason})` : done);
      return true;
    } catch (err) {
      showError(this.error, messageOf(err));
      return false;
    }
  }

  private askReturn(to: "return_to_start" | "return_home"): void {
    this.returnTo = to;
    const where = to === "return_home" ? "to its home point" : "to the start of its last mission";
    this.returnQuestion.textContent = `Drive back ${where}, cutter off, on a way planned inside the field? A paused mission ends.`;
    this.returnConfirm.hidden = false;
  }

  private async sendBack(): Promise<void> {
    this.returnConfirm.hidden = true;
    const where = this.returnTo === "return_home" ? "home" : "the mission's start";
    await this.send({ command: this.returnTo }, `Driving back to ${where}.`);
  }

  private async resetStop(): Promise<void> {
    this.resetConfirm.hidden = true;
    await this.send({ command: "estop_reset" }, "Emergency stop reset.");
  }

  private async setDeck(): Promise<void> {
    const cm = Number(this.deck.value);
    if (!Number.isFinite(cm) || cm < DECK_MIN_CM || cm > DECK_MAX_CM) {
      this.clear();
      showError(this.error, `Deck height must be between ${DECK_MIN_CM} and ${DECK_MAX_CM} cm.`);
      return;
    }
    await this.send({ command: "deck_height", deck_height_cm: cm }, `Deck set to ${cm} cm.`);
  }

  private startDriving(button?: HTMLElement): void {
    if (!this.mowerId || this.timer !== undefined) return;
    button?.classList.add("held");
    const drive = (): void => {
      const speed = Math.max(-MANUAL_MAX_MPS, Math.min(MANUAL_MAX_MPS, Number(this.speed.value)));
      const steering = Math.max(-30, Math.min(30, Number(this.steer.value)));
      void this.send({ command: "manual_drive", speed_mps: speed, steering_deg: steering, duration_s: DEADMAN_HOLD_S }, "Driving while held.");
    };
    drive();
    this.timer = window.setInterval(drive, DEADMAN_REPEAT_MS);
  }

  private stopDriving(button?: HTMLElement): void {
    button?.classList.remove("held");
    if (this.timer === undefined) return;
    window.clearInterval(this.timer);
    this.timer = undefined;
    // the mower stops by itself DEADMAN_HOLD_S after the last command; this stops it now
    void this.send({ command: "manual_drive", speed_mps: 0, steering_deg: 0, duration_s: 0.1 }, "Stopped.");
  }

  private async stopRecording(): Promise<void> {
    if (!this.mowerId) return;
    const name = this.recordName.value.trim();
    this.clear();
    if (!name) {
      showError(this.error, "Name the new field first.");
      return;
    }
    try {
      const field = await this.ctx.api.stopRecording(this.mowerId, name);
      this.recordName.value = "";
      showError(this.result, `Field “${field.name}” made from the recorded boundary.`);
      this.onField(field);
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }
}

/** The top bar's stop for every mower: one click, no confirmation; says which mowers did not take it. */
export function stopAllButton(ctx: AppContext): HTMLElement {
  const button = h("button", { class: "estop estop-all", testid: "estop-all", title: "Emergency stop of every mower" }, "STOP ALL");
  const note = h("span", { class: "estop-note", testid: "estop-all-result", role: "status" });
  button.addEventListener("click", async () => {
    const mowers = ctx.state.mowers.filter((m) => m.online);
    note.textContent = "stopping…";
    const results = await Promise.allSettled(mowers.map((m) => ctx.api.commandMower(m.id, { command: "estop" })));
    const failed = mowers.filter((_, k) => results[k]?.status === "rejected").map((m) => m.name);
    note.textContent = failed.length
      ? `${mowers.length - failed.length} stopped; not reached: ${failed.join(", ")}`
      : `${mowers.length} mower${mowers.length === 1 ? "" : "s"} stopped`;
  });
  return h("span", { class: "estop-all-wrap" }, button, note);
}

/** On the map, beside "Follow": the emergency stop of the mower last chosen, one click away wherever the
 * side bar is scrolled to. */
export function stopChosenButton(ctx: AppContext): HTMLButtonElement {
  let chosen: string | null = null;
  const button = h("button", { type: "button", class: "estop", testid: "estop-chosen", disabled: true, title: "Choose a mower first" }, "Stop");
  ctx.bus.on("mower-focus", (id) => {
    chosen = id;
    button.disabled = false;
    button.textContent = `Stop ${ctx.state.mowerName(id)}`;
    button.title = `Emergency stop of ${ctx.state.mowerName(id)}`;
  });
  button.addEventListener("click", async () => {
    if (!chosen) return;
    try {
      await ctx.api.commandMower(chosen, { command: "estop" });
      button.title = `${ctx.state.mowerName(chosen)} stopped`;
      button.classList.add("sent");
    } catch (err) {
      button.title = messageOf(err);
      button.classList.remove("sent");
    }
  });
  return button;
}
