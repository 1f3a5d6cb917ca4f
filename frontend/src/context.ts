// What every panel gets: the API client, the session, the event bus, the map layers and the shared state.

import type L from "./map/leaflet";
import type { Api } from "./api";
import { allows, type Session } from "./auth";
import type { EventBus } from "./events";
import type { FieldsLayer } from "./map/fields-layer";
import type { FleetLayer } from "./map/fleet-layer";
import type { FleetPlanLayer } from "./map/fleet-plan-layer";
import type { MissionLayer } from "./map/mission-layer";
import type { PlanLayer } from "./map/plan-layer";
import type { Field, Mission, Mower, Plan, Role } from "./types";

export interface Layers {
  fields: FieldsLayer;
  plan: PlanLayer;
  fleet: FleetLayer;
  fleetPlan: FleetPlanLayer;
  mission: MissionLayer;
}

/** State shared by the panels; each panel owns the part it fetches and announces changes on the bus. */
export class AppState {
  fields: Field[] = [];
  selectedFieldId: number | null = null;
  readonly plans = new Map<number, Plan>();
  mowers: Mower[] = [];
  readonly missions = new Map<number, Mission>();
  /** The missions of fleet missions: their own card follows them, the single mission card does not. */
  readonly fleetMissionIds = new Set<number>();

  selectedField(): Field | null {
    return this.fields.find((f) => f.id === this.selectedFieldId) ?? null;
  }

  fieldName(id: number | undefined): string {
    return this.fields.find((f) => f.id === id)?.name ?? (id === undefined ? "–" : `field ${id}`);
  }

  mowerName(id: string | undefined): string {
    return this.mowers.find((m) => m.id === id)?.name ?? id ?? "–";
  }
}

export interface AppContext {
  api: Api;
  session: Session;
  bus: EventBus;
  map: L.Map;
  layers: Layers;
  state: AppState;
}

export function can(ctx: AppContext, role: Role): boolean {
  return allows(ctx.session.role, role);
}
