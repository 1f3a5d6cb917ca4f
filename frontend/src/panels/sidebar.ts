// The side bar: every panel stacked in one scrolling column, each under a header that folds it, with a
// row of jump buttons on top. Nothing is ever on a hidden page, so every control is one scroll away.
// On a phone it is a sheet over the bottom of the map: its handle pulls it up or down (touch, pen or
// mouse, through pointer events), a tap on the handle opens or lowers it, and a jump button opens it.

import { h } from "../dom";

export interface Section {
  id: string;
  label: string;
  element: HTMLElement;
}

const FOLDED_KEY = "mowfleet.folded";
const PHONE = window.matchMedia("(max-width: 640px)");
type SheetState = "peek" | "half" | "full";
const TAP_PX = 6; // a pointer that moved less than this on the handle tapped it

export class Sidebar {
  readonly element: HTMLElement;
  private readonly nav = h("nav", { class: "section-nav", "aria-label": "Panels" });
  private readonly host = h("div", { class: "panel-host" });
  private readonly sections = new Map<string, { wrapper: HTMLElement; toggle: HTMLButtonElement; body: HTMLElement }>();
  private readonly folded: Set<string>;
  /** The section jumped to stays marked until the side bar scrolls away from where the jump left it
   * (the last sections cannot scroll up to the top). */
  private pinned: { id: string; top: number } | null = null;
  private readonly handle = h(
    "button",
    { class: "sheet-handle", testid: "sheet-handle", "aria-label": "Pull the panels up or down", "aria-expanded": "false" },
    h("span", { class: "sheet-grip" }),
  );

  constructor(sections: Section[]) {
    this.folded = new Set(readFolded());
    for (const s of sections) {
      const toggle = h(
        "button",
        { class: "section-toggle", testid: `section-${s.id}`, "aria-expanded": "true", onclick: () => this.fold(s.id) },
        s.label,
      );
      const wrapper = h("section", { class: "sidebar-section", "data-section": s.id }, h("h2", {}, toggle), s.element);
      this.sections.set(s.id, { wrapper, toggle, body: s.element });
      this.host.append(wrapper);
      this.nav.append(h("button", { "data-tab": s.id, testid: `tab-${s.id}`, onclick: () => this.show(s.id) }, s.label));
      this.setFolded(s.id, this.folded.has(s.id));
    }
    this.host.addEventListener("scroll", () => this.spy(), { passive: true });
    this.element = h("aside", { class: "sidebar", "aria-label": "Side panels", "data-sheet": "peek" }, this.handle, this.nav, this.host);
    this.dragHandle();
    requestAnimationFrame(() => this.spy()); // once laid out
  }

  /** The sheet's height on a phone: peek (the handle and the jump buttons), half the screen, or all of it. */
  setSheet(state: SheetState): void {
    this.element.dataset.sheet = state;
    this.element.style.removeProperty("--sheet-h");
    this.handle.setAttribute("aria-expanded", String(state !== "peek"));
  }

  private dragHandle(): void {
    let start: { y: number; height: number; id: number } | null = null;
    let moved = 0;
    this.handle.addEventListener("pointerdown", (e) => {
      start = { y: e.clientY, height: this.element.getBoundingClientRect().height, id: e.pointerId };
      moved = 0;
      this.handle.setPointerCapture(e.pointerId);
      this.element.classList.add("dragging");
    });
    this.handle.addEventListener("pointermove", (e) => {
      if (!start || e.pointerId !== start.id) return;
      moved = Math.max(moved, Math.abs(e.clientY - start.y));
      const height = Math.min(window.innerHeight - 48, Math.max(72, start.height + start.y - e.clientY));
      this.element.style.setProperty("--sheet-h", `${height}px`);
    });
    const end = (e: PointerEvent): void => {
      if (!start || e.pointerId !== start.id) return;
      const height = this.element.getBoundingClientRect().height;
      const startHeight = start.height;
      start = null;
      this.element.classList.remove("dragging");
      if (moved < TAP_PX) {
        this.setSheet(this.element.dataset.sheet === "peek" ? "half" : "peek");
        return;
      }
      // it settles the way the finger went: pulled up past the middle it opens fully, pulled down below it
      // it lowers to the peek, and half way in between
      const f = height / window.innerHeight;
      if (height >= startHeight) this.setSheet(f > 0.6 ? "full" : f > 0.25 ? "half" : "peek");
      else this.setSheet(f < 0.4 ? "peek" : f < 0.8 ? "half" : "full");
    };
    this.handle.addEventListener("pointerup", end);
    this.handle.addEventListener("pointercancel", end);
  }

  /** Unfolds a section and scrolls it to the top of the side bar. */
  show(id: string): void {
    const s = this.sections.get(id);
    if (!s) return;
    if (PHONE.matches && this.element.dataset.sheet === "peek") this.setSheet("half");
    this.setFolded(id, false);
    this.host.scrollTo({ top: s.wrapper.offsetTop, behavior: "auto" });
    this.pinned = { id, top: this.host.scrollTop };
    this.markActive(id);
  }

  private fold(id: string): void {
    this.setFolded(id, !this.folded.has(id));
  }

  private setFolded(id: string, folded: boolean): void {
    const s = this.sections.get(id);
    if (!s) return;
    if (folded) this.folded.add(id);
    else this.folded.delete(id);
    s.body.hidden = folded;
    s.toggle.setAttribute("aria-expanded", String(!folded));
    s.wrapper.classList.toggle("folded", folded);
    localStorage.setItem(FOLDED_KEY, JSON.stringify([...this.folded]));
  }

  /** The jump button of the section at the top of the view is marked. */
  private spy(): void {
    if (this.pinned && Math.abs(this.host.scrollTop - this.pinned.top) <= 2) {
      this.markActive(this.pinned.id);
      return;
    }
    this.pinned = null;
    const top = this.host.scrollTop + 8;
    let current = this.sections.keys().next().value ?? "";
    for (const [id, s] of this.sections) if (s.wrapper.offsetTop <= top) current = id;
    this.markActive(current);
  }

  private markActive(id: string): void {
    for (const b of this.nav.querySelectorAll<HTMLElement>("[data-tab]")) b.classList.toggle("active", b.dataset.tab === id);
  }
}

function readFolded(): string[] {
  try {
    const v = JSON.parse(localStorage.getItem(FOLDED_KEY) ?? "[]") as unknown;
    return Array.isArray(v) ? v.filter((x): x is string => typeof x === "string") : [];
  } catch {
    return [];
  }
}
