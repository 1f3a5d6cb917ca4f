// A small typed event bus between the panels and the map layers.

import type { Alert, Field, FleetMission, FleetPlan, Mission, Mower, Plan } from "./types";

export interface AppEvents {
  "fields-changed": Field[];
  "field-selected": Field | null;
  "plan-ready": Plan;
  "plans-changed": null;
  "mowers-changed": Mower[];
  "mower-focus": string; // centre the map on the mower and highlight it
  "mower-show": string; // the same, with the fleet list in view
  "mission-changed": Mission;
  "fleet-plan-shown": FleetPlan; // a fleet plan's regions took the map
  "fleet-mission-follow": FleetMission; // show this fleet mission's card and follow it
  alert: Alert;
  "show-panel": string; // unfold a side bar panel and scroll it into view
  "camera-open": string; // open the mower's camera over the map
}

type Handler<T> = (payload: T) => void;

export class EventBus {
  private handlers = new Map<keyof AppEvents, Set<Handler<never>>>();

  on<K extends keyof AppEvents>(event: K, handler: Handler<AppEvents[K]>): () => void {
    let set = this.handlers.get(event);
    if (!set) {
      set = new Set();
      this.handlers.set(event, set);
    }
    set.add(handler as Handler<never>);
    return () => set.delete(handler as Handler<never>);
  }

  emit<K extends keyof AppEvents>(event: K, payload: AppEvents[K]): void {
    for (const h of this.handlers.get(event) ?? []) (h as Handler<AppEvents[K]>)(payload);
  }
}
