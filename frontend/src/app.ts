// The operator's screen after login: header, side bar of panels and the map, wired to the live feed.

import { Api } from "./api";
import { allows, clearSession, type Session } from "./auth";
import { AppState, can, type AppContext } from "./context";
import { h } from "./dom";
import { EventBus } from "./events";
import { LiveFeed, type LiveStatus } from "./live";
import { FieldsLayer } from "./map/fields-layer";
import { FleetLayer } from "./map/fleet-layer";
import { FleetPlanLayer } from "./map/fleet-plan-layer";
import { createMap, parseLatLon } from "./map/map-view";
import { MissionLayer } from "./map/mission-layer";
import { PlanLayer } from "./map/plan-layer";
import { AlertsBanner, alertKey } from "./panels/alerts-panel";
import { CameraPanel } from "./panels/camera-panel";
import { ControlPanel, stopAllButton, stopChosenButton } from "./panels/control-panel";
import { FieldsPanel } from "./panels/fields-panel";
import { FleetMissionView } from "./panels/fleet-mission-view";
import { FleetPanel } from "./panels/fleet-panel";
import { MissionsPanel } from "./panels/missions-panel";
import { MowerStrip } from "./panels/mower-strip";
import { PlanPanel } from "./panels/plan-panel";
import { SchedulesPanel } from "./panels/schedules-panel";
import { type Section, Sidebar } from "./panels/sidebar";
import { UsersPanel } from "./panels/users-panel";
import { fitWork, fitWorkAfterLogin, followButton } from "./map/work-view";
import type { LiveMessage, Mission, Telemetry, UiConfig } from "./types";

const LIVE_LABELS: Record<LiveStatus, string> = { connecting: "connecting…", open: "live", closed: "offline" };

export function startApp(root: HTMLElement, session: Session, config: UiConfig): void {
  const api = new Api(
    () => session.token,
    () => logout(false),
  );
  const mapEl = h("div", { class: "map", id: "map", testid: "map" });
  const mapWrap = h("main", { class: "map-wrap" }, mapEl);
  const liveBadge = h("span", { class: "live live-closed", testid: "live-status", title: "live feed" }, LIVE_LABELS.closed);
  const header = h(
    "header",
    { class: "topbar" },
    h("h1", { class: "brand" }, h("span", { class: "brand-mark" }), h("span", { class: "brand-name" }, "mowfleet")),
    liveBadge,
    h("div", { class: "spacer" }),
    h("span", { class: "user", testid: "session-user" }, session.username),
    h("span", { class: `role role-${session.role}`, testid: "role-badge" }, session.role),
    h("button", { class: "ghost", testid: "logout", onclick: () => logout(true) }, "Log out"),
  );
  const body = h("div", { class: "app-body" }, h("aside", { class: "sidebar" }), mapWrap);
  root.replaceChildren(h("div", { class: "app" }, header, body));

  const { map } = createMap(mapEl, config.tile_url);
  const bus = new EventBus();
  const state = new AppState();
  const ctx: AppContext = {
    api,
    session,
    bus,
    map,
    state,
    layers: {
      fields: new FieldsLayer(map, (id) => fieldsPanel.select(id)),
      plan: new PlanLayer(map),
      fleetPlan: new FleetPlanLayer(map),
      mission: new MissionLayer(map),
      fleet: new FleetLayer(map, (id) => showMower(id)),
    },
  };

  /** Focuses a mower on the map and shows it in the fleet list (a click on its marker or an alert). */
  function showMower(id: string): void {
    bus.emit("show-panel", "fleet");
    bus.emit("mower-focus", id);
  }
  bus.on("mower-show", showMower);

  const fieldsPanel = new FieldsPanel(ctx);
  const planPanel = new PlanPanel(ctx);
  const fleetPanel = new FleetPanel(ctx);
  const fleetMissions = new FleetMissionView(ctx);
  const missionsPanel = new MissionsPanel(ctx, fleetMissions.element);
  const schedulesPanel = new SchedulesPanel(ctx);
  const alerts = new AlertsBanner(ctx);
  header.insertBefore(alerts.counter, header.querySelector(".spacer"));
  const strip = new MowerStrip(ctx);
  // on a phone the tools, the selected mower's state and the alerts stack at the top of the map
  mapWrap.append(h("div", { class: "map-top" }, gotoForm(ctx), strip.element, alerts.element));
  const camera = new CameraPanel(ctx, () => logout(false));
  mapWrap.append(camera.element);

  const sections: Section[] = [
    { id: "fields", label: "Fields", element: fieldsPanel.element },
    { id: "plan", label: "Plan", element: planPanel.element },
    { id: "fleet", label: "Fleet", element: fleetPanel.element },
    { id: "missions", label: "Missions", element: missionsPanel.element },
    { id: "schedules", label: "Schedules", element: schedulesPanel.element },
  ];
  if (allows(session.role, "operator")) {
    const control = new ControlPanel(ctx, () => void fieldsPanel.load());
    sections.splice(3, 0, { id: "control", label: "Control", element: control.element });
    header.insertBefore(stopAllButton(ctx), header.querySelector(".spacer"));
  }
  if (allows(session.role, "admin")) {
    const usersPanel = new UsersPanel(ctx);
    sections.push({ id: "users", label: "Users", element: usersPanel.element });
    void usersPanel.load();
  }
  const sidebar = new Sidebar(sections);
  body.firstElementChild?.replaceWith(sidebar.element);
  bus.on("show-panel", (id) => sidebar.show(id));

  const live = new LiveFeed(
    () => session.token,
    (msg) => onLive(msg),
    (status) => {
      liveBadge.textContent = LIVE_LABELS[status];
      liveBadge.className = `live live-${status}`;
    },
    () => logout(false),
  );

  function onLive(msg: LiveMessage): void {
    switch (msg.type) {
      case "telemetry": {
        if (!msg.mower_id) return;
        const t: Telemetry = msg.telemetry;
        fleetPanel.telemetry(msg.mower_id, t);
        const missionId = t.mission_id;
        if (typeof missionId === "number" && state.missions.has(missionId)) {
          const patch: Partial<Mission> & { id: number } = { id: missionId };
          if (typeof t.progress === "number") patch.progress = t.progress;
          if (typeof msg.covered_fraction === "number") patch.covered_fraction = msg.covered_fraction;
          missionsPanel.update(patch);
        }
        return;
      }
      case "mower":
        if (msg.mower_id && typeof msg.online === "boolean") fleetPanel.setOnline(msg.mower_id, msg.online);
        return;
      case "mission": {
        const { type: _type, mission_id: id, ...patch } = msg;
        missionsPanel.update({ ...patch, id });
        return;
      }
      case "alert": {
        const kind = msg.code || "alert";
        const at = msg.at ?? new Date().toISOString();
        bus.emit("alert", {
          key: alertKey(msg.id, msg.mower_id, kind, at),
          id: msg.id,
          mower_id: msg.mower_id,
          mission_id: msg.mission_id,
          kind,
          message: msg.message ?? "",
          at,
        });
        return;
      }
      default:
        return;
    }
  }

  function logout(tellServer: boolean): void {
    live.stop();
    fleetPanel.stop();
    missionsPanel.stop();
    fleetMissions.stop();
    schedulesPanel.stop();
    strip.stop();
    alerts.stop();
    const done = (): void => {
      clearSession();
      location.reload();
    };
    if (tellServer) api.logout().then(done, done);
    else done();
  }

  fitWorkAfterLogin(ctx, fieldsPanel.load());
  fleetPanel.start();
  // the fleet missions first: the missions panel then knows which missions are followed on their card
  void fleetMissions.start().finally(() => missionsPanel.start());
  schedulesPanel.start();
  strip.start();
  alerts.start();
  live.start();
}

function gotoForm(ctx: AppContext): HTMLElement {
  const input = h("input", { type: "text", testid: "goto-input", placeholder: "lat, lon", "aria-label": "go to lat, lon" });
  const form = h(
    "form",
    { class: "map-tools" },
    input,
    h("button", { type: "submit", testid: "goto-submit", title: "Go to this position" }, "Go"),
    h("button", { type: "button", testid: "fit-fields", title: "Show all fields", onclick: () => ctx.layers.fields.fit() }, "All fields"),
    h("button", { type: "button", testid: "fit-work", title: "Show all fields and mowers", onclick: () => fitWork(ctx) }, "All"),
    followButton(ctx),
    can(ctx, "operator") ? stopChosenButton(ctx) : null,
  );
  form.addEventListener("submit", (e) => {
    e.preventDefault();
    const ll = parseLatLon(input.value);
    input.classList.toggle("invalid", ll === null);
    if (ll) ctx.map.setView(ll, 18, { animate: false });
  });
  return form;
}
