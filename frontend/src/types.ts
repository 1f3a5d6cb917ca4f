// Shapes of the JSON the backend sends (REST under /api/v1 and the live WebSocket).
// Where the server's schemas describe a shape, the type here is an alias of the generated one
// (src/generated/, made by scripts/generate-types.sh from the OpenAPI document and protocol.schema).

import type { components } from "./generated/api";
import type * as Live from "./generated/live";
import type * as PlanFormat from "./generated/plan";

type Schemas = components["schemas"];

export type Role = Schemas["Role"];

export type Position = [number, number] | [number, number, number];
export interface PolygonGeometry {
  type: "Polygon";
  coordinates: Position[][];
}
export interface MultiPolygonGeometry {
  type: "MultiPolygon";
  coordinates: Position[][][];
}
export type FieldGeometry = PolygonGeometry | MultiPolygonGeometry;

export interface LineStringFeature<P> {
  type: "Feature";
  geometry: { type: "LineString"; coordinates: Position[] };
  properties: P;
}

/** Any GeoJSON object (a Feature or a FeatureCollection, as the server sends it). */
export interface GeoJsonObject {
  type: string;
  [member: string]: unknown;
}

export interface FeatureCollection<F = unknown> {
  type: "FeatureCollection";
  features: F[];
  [member: string]: unknown;
}

export type Token = Schemas["Token"];

export interface UiConfig {
  tile_url: string;
  version: string;
}

export type User = Schemas["UserOut"];

/** The server's schema has the geometry as any object: it is a Polygon or MultiPolygon. */
export type Field = Omit<Schemas["FieldOut"], "geometry"> & { geometry: FieldGeometry };

export interface FieldInput {
  name: string;
  geometry: FieldGeometry;
}

/** A remote command to one mower (POST /mowers/{id}/commands). */
export interface MowerCommand {
  command: "estop" | "estop_reset" | "deck_height" | "return_to_start" | "return_home" | "record_boundary_start" | "manual_drive";
  point?: [number, number]; // return_home: lon, lat (else the mower's own home)
  deck_height_cm?: number;
  speed_mps?: number;
  steering_deg?: number;
  duration_s?: number;
}

export type CommandReply = Schemas["CommandOut"];

export type ImportFormat = "geojson" | "kml" | "kmz" | "shapefile" | "gpkg" | "gpx" | "nmea";

/** One polygon of an uploaded boundary file, as the import would make it a field. */
export interface ImportFeature {
  index: number;
  name: string;
  /** null when it cannot be a field: then `problem` says why. */
  area_m2: number | null;
  geometry_type: string;
  /** "track": a boundary recorded by driving it (GPX, NMEA). */
  source: "polygon" | "track";
  geometry: FieldGeometry | null;
  problem: string | null;
}

export interface ImportPreview {
  format: ImportFormat;
  features: ImportFeature[];
}
export type ExportFormat = "geojson" | "kml";

export type Pattern = "auto" | "round_trip" | "boustrophedon";

/** A mower's vehicle profile (GET /mowers/{id} `vehicle`, GET /vehicle-profiles). */
export interface Vehicle {
  name: string;
  cut_width_m: number;
  min_turn_radius_m: number;
  cutter_offset_m: number;
  wheelbase_m: number;
  track_m: number;
  max_steer_deg: number;
  footprint: { type: "Polygon"; coordinates: number[][][] };
  max_speed_mps: number;
  max_reverse_speed_mps: number;
  deck_height_cm: [number, number];
}

export interface VehicleProfileRecord {
  id: number;
  name: string;
  vehicle: Vehicle;
}

/** Whether a mower can drive a plan (GET /plans/{id}/mowers). */
export type PlanFit = Schemas["PlanFitOut"];

/** A plan is made for a mower, a named profile, or explicit numbers. */
export interface PlanParams {
  cut_width_m?: number;
  min_turn_radius_m?: number;
  mower_id?: string;
  vehicle_profile_id?: number;
  pattern: Pattern;
  headland_passes: number | "auto";
  /** Left out for "auto": the server's default is "auto". */
  angle_deg?: number | "auto";
}

export type SegmentKind = "swath" | "headland" | "turn" | "transit";
export type Direction = "forward" | "reverse";

/** A plan feature's properties as the server writes them: the first four always there. */
export type PlanSegmentProps = Required<Pick<PlanFormat.PlanProperties, "seq" | "kind" | "direction" | "cutting">> &
  PlanFormat.PlanProperties;

/** A piece of grass the plan leaves uncut: its area, why, and a point inside it ([lon, lat]). */
export type UnmowedRegion = PlanFormat.UnmowedRegion;

/** The planner's figures; the keys beyond these are shown as they come. */
export type PlanStats = PlanFormat.PlanStats;

export interface Plan {
  id: number;
  field_id: number;
  params: Partial<PlanParams> & Record<string, unknown>;
  stats: PlanStats;
  geojson: FeatureCollection<LineStringFeature<PlanSegmentProps>>;
  created_at?: string;
}

/** The hybrid power system: engine, generator, battery pack (under the telemetry's `power`). */
export type Power = Live.Power;

/** A telemetry sample as the mower sends it (the live feed's and GET /mowers' `telemetry`); the UI reads
 * each member only when it is there. */
export type Telemetry = Partial<Live.Telemetry>;

/** The server's schema has telemetry and vehicle as any object: they are a sample and a profile. */
export type Mower = Omit<Schemas["MowerOut"], "telemetry" | "vehicle"> & {
  telemetry: Telemetry | null;
  vehicle?: Vehicle | null;
};

export type MissionState = Live.MissionState;

export const ACTIVE_STATES: readonly MissionState[] = ["pending", "dispatched", "running", "paused"];

export type MissionTransition = Schemas["TransitionOut"];

export type Mission = Schemas["MissionOut"];

/** The history's filters (GET /missions): since / until are ISO 8601 dates. */
export interface MissionFilter {
  field_id?: string;
  mower_id?: string;
  since?: string;
  until?: string;
}

export interface MissionStop {
  at: string;
  state: string;
  by: string;
  reason: string;
  until: string | null;
  duration_s: number | null;
}

/** GET /missions/{id}/report */
export interface MissionReport {
  mission_id: number;
  duration_s: number | null;
  mowing_time_s: number;
  mowing_distance_m: number;
  not_mowing_time_s: number;
  not_mowing_distance_m: number;
  stationary_time_s: number;
  mowed_area_m2: number;
  missed_area_m2: number;
  covered_fraction: number;
  area_per_hour_m2: number | null;
  stops: MissionStop[];
  /** From the power model's levels in the track, in percent of the tank and of the pack; null if not recorded. */
  energy: MissionEnergy | null;
}

export interface MissionEnergy {
  unit: "%";
  fuel_start_pct: number;
  fuel_end_pct: number;
  fuel_used_pct: number;
  battery_start_pct: number;
  battery_end_pct: number;
  battery_used_pct: number;
}

/** An alert as GET /alerts lists it. */
export type AlertRecord = Schemas["AlertOut"];

export type AlertKind = "fix_lost" | "obstacle" | "link_lost" | "low_battery" | string;

/** An alert on screen until acknowledged. */
export interface Alert {
  key: string; // local identity
  id?: number; // the server's, when it keeps alerts
  mower_id?: string;
  mission_id?: number | null;
  kind: AlertKind;
  message: string;
  at: string;
}

/** Messages of the WebSocket /api/v1/live (protocol/live.py). */
export type LiveMessage = Live.LiveMessage;

export type Weekday = "mon" | "tue" | "wed" | "thu" | "fri" | "sat" | "sun";

/** A recurring mission (POST /schedules): a stored plan, or a vehicle profile to plan for at each run. */
export interface ScheduleInput {
  name: string;
  field_id: number;
  plan_id?: number | null;
  vehicle_profile_id?: number | null;
  days: Weekday[];
  start_time: string;
  not_before?: string | null;
  not_after?: string | null;
  timezone: string;
  min_battery_pct: number;
  enabled?: boolean;
}

/** What one occurrence of a schedule came to, and why. */
export interface ScheduleRun {
  occurrence: string;
  deadline: string;
  status: "starting" | "waiting" | "started" | "missed" | "failed" | string;
  reason: string;
  mission_id: number | null;
  mower_id: string | null;
  updated_at: string;
}

export interface Schedule extends ScheduleInput {
  id: number;
  created_by: string;
  created_at: string;
  next_start: string | null;
  last_result: ScheduleRun | null;
}

/** One mower's region of a fleet plan: its GeoJSON area (WGS84) and its own coverage plan. */
export type FleetPlanPart = Omit<Schemas["FleetPlanPartOut"], "region"> & { region: FieldGeometry };

/** A field split among several mowers (POST /fields/{id}/fleet-plans). */
export type FleetPlan = Omit<Schemas["FleetPlanOut"], "plans"> & { plans: FleetPlanPart[] };

/** The missions that carry out a fleet plan, watched as one (GET /fleet-missions/{id}). */
export type FleetMission = Schemas["FleetMissionOut"];
export type FleetMissionPart = Schemas["FleetMissionPartOut"];

/** A fleet mission as GET /fleet-missions lists it: its missions' states, no coverage. */
export type FleetMissionListItem = Schemas["FleetMissionListItemOut"];

export type FleetCommand = "pause" | "resume" | "abort";
