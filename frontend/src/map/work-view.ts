// Where the map opens and what it keeps in view: after login it shows the fields and the fleet together;
// a mower can be followed as it drives (moving the map by hand stops that).

import L from "./leaflet";
import type { AppContext } from "../context";
import { h } from "../dom";

const FITTED_KEY = "mowfleet.fitted"; // once per browser session: a reload keeps the operator's view
const FLEET_WAIT_MS = 4000; // fit without the mowers if the fleet list takes longer than this

/** Fits the map to the fields and the mowers once both are known, the first time after login; not if the
 * operator has moved the map meanwhile. */
export function fitWorkAfterLogin(ctx: AppContext, fieldsLoaded: Promise<void>): void {
  if (sessionStorage.getItem(FITTED_KEY)) return;
  let moved = false;
  const noteMove = (): void => {
    moved = true;
  };
  ctx.map.on("movestart", noteMove);
  const fleetKnown = new Promise<void>((resolve) => {
    const off = ctx.bus.on("mowers-changed", () => {
      off();
      resolve();
    });
    window.setTimeout(resolve, FLEET_WAIT_MS);
  });
  void Promise.all([fieldsLoaded, fleetKnown]).then(() => {
    ctx.map.off("movestart", noteMove);
    if (moved || fitWork(ctx)) sessionStorage.setItem(FITTED_KEY, "1");
  });
}

/** Fits the map to every field and every mower with a position; false when there is nothing to show. */
export function fitWork(ctx: AppContext): boolean {
  const bounds = L.latLngBounds([]);
  for (const b of [ctx.layers.fields.bounds(), ctx.layers.fleet.bounds()]) if (b.isValid()) bounds.extend(b);
  if (!bounds.isValid()) return false;
  ctx.map.fitBounds(bounds, { padding: [40, 40], maxZoom: 19, animate: false });
  return true;
}

/** The map tools' "Follow" button: keeps the mower last chosen (in the fleet list or on the map) centred. */
export function followButton(ctx: AppContext): HTMLButtonElement {
  const fleet = ctx.layers.fleet;
  let chosen: string | null = null;
  const button = h("button", {
    type: "button",
    testid: "follow-mower",
    class: "follow",
    disabled: true,
    "aria-pressed": "false",
    title: "Keep the selected mower in the middle of the map",
  });
  const label = (): void => {
    const following = fleet.followed();
    const name = chosen ? ctx.state.mowerName(chosen) : "";
    button.textContent = following ? `Following ${ctx.state.mowerName(following)}` : chosen ? `Follow ${name}` : "Follow";
    button.setAttribute("aria-pressed", String(following !== null));
    button.classList.toggle("active", following !== null);
    button.disabled = chosen === null;
  };
  ctx.bus.on("mower-focus", (id) => {
    chosen = id;
    if (fleet.followed() !== null && fleet.followed() !== id) fleet.follow(null);
    label();
  });
  ctx.bus.on("mowers-changed", label);
  fleet.onFollow(label);
  button.addEventListener("click", () => fleet.follow(fleet.followed() === null ? chosen : null));
  label();
  return button;
}
