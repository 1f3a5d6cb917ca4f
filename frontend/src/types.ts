// Shapes of the JSON the backend sends (REST under /api/v1 and the live WebSocket).

export type Role = "viewer" | "operator" | "admin";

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

export interface Token {
  access_token: string;
  token_type: string;
  expires_at: string;
  username: string;
  role: Role;
}

export interface UiConfig {
  tile_url: string;
  version: string;
}

export interface User {
  username: string;
  role: Role;
  created_at: string;
}

export interface Field {
  id: number;
  name: string;
  geometry: FieldGeometry;
  area_m2: number;
  origin: [number, number];
  created_at: string;
  updated_at: string;
  created_by: string;
}

export interface FieldInput {
  name: string;
  geometry: FieldGeometry;
}

/** A remote command to one mower (POST /mowers/{id}/commands). */
export interface MowerCommand {
  command: "estop" | "estop_reset" | "deck_height" | "return_to_start" | "record_boundary_start" | "manual_drive";
  deck_height_cm?: number;
  speed_mps?: number;
  steering_deg?: number;
  duration_s?: number;
}

export interface CommandReply {
  accepted: boolean;
  reason: string;
  data: Record<string, unknown>;
}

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
export interface PlanFit {
  mower_id: string;
  can_drive: boolean;
  reasons: string[];
  vehicle_known: boolean;
}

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

export interface PlanSegmentProps {
  seq: number;
  kind: SegmentKind;
  direction: Direction;
  cutting: boolean;
}

/** A piece of grass the plan leaves uncut: its area, why, and a point inside it ([lon, lat]). */
export interface UnmowedRegion {
  area_m2: number;
  reason: string;
  at: [number, number];
}

/** The planner's figures; the keys beyond these are shown as they come. */
export interface PlanStats {
  unmowed_regions?: UnmowedRegion[];
  path_length_m?: number;
  cutting_length_m?: number;
  swaths?: number;
  turns?: number;
  reversals?: number;
  est_duration_s?: number;
  predicted_missed_fraction?: number;
  angle_deg?: number;
  planning_seconds?: number;
  [key: string]: unknown;
}

export interface Plan {
  id: number;
  field_id: number;
  params: Partial<PlanParams> & Record<string, unknown>;
  stats: PlanStats;
  geojson: FeatureCollection<LineStringFeature<PlanSegmentProps>>;
  created_at?: string;
}

/** The hybrid power system: engine, generator, battery pack. */
export interface Power {
  engine_on?: boolean;
  fuel_pct?: number;
  battery_pct?: number;
  battery_v?: number;
  [key: string]: unknown;
}

export interface Telemetry {
  t?: number; // the agent's clock, unix seconds
  lon?: number;
  lat?: number;
  heading_deg?: number; // compass, 0 = north, clockwise
  speed_mps?: number; // signed: negative when reversing
  fix_quality?: number; // GGA quality, 4 = RTK fixed
  battery_pct?: number | null;
  fuel_pct?: number | null;
  power?: Power;
  mission_id?: number | null;
  progress?: number;
  cutting?: boolean;
  cross_track_m?: number | null;
  safety?: string | null; // why the mower is halted, if it is
  [key: string]: unknown;
}

export interface Mower {
  id: string;
  name: string;
  online: boolean;
  approved: boolean;
  last_seen: string | null;
  telemetry: Telemetry | null;
  mission_id: number | null;
  vehicle?: Vehicle | null;
}

export type MissionState = "pending" | "dispatched" | "running" | "paused" | "completed" | "aborted" | "failed";

export const ACTIVE_STATES: readonly MissionState[] = ["pending", "dispatched", "running", "paused"];

export interface MissionTransition {
  at: string;
  from_state: string;
  to_state: string;
  by: string;
  reason: string;
}

export interface Mission {
  id: number;
  plan_id: number;
  mower_id: string;
  state: MissionState;
  field_id?: number;
  reason?: string;
  progress?: number; // 0..1 along the plan
  covered_fraction?: number; // 0..1 of the field mowed
  predicted_covered_fraction?: number | null;
  mowed_area_m2?: number;
  field_area_m2?: number;
  created_at?: string;
  updated_at?: string;
  started_at?: string | null;
  ended_at?: string | null;
  duration_s?: number | null;
  transitions?: MissionTransition[];
  [key: string]: unknown;
}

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
export interface AlertRecord {
  id: number;
  mower_id: string;
  mission_id: number | null;
  code: string;
  message: string;
  at: string;
  acknowledged_by: string | null;
  acknowledged_at: string | null;
}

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

/** Messages of the WebSocket /api/v1/live. */
export type LiveMessage =
  | { type: "hello"; user?: string; role?: Role }
  | { type: "telemetry"; mower_id: string; telemetry?: Telemetry; covered_fraction?: number }
  | { type: "mower"; mower_id: string; online?: boolean }
  | ({ type: "mission"; mission_id?: number; mission?: Mission } & Partial<Mission>)
  | {
      type: "alert";
      id?: number;
      mower_id?: string;
      mission_id?: number | null;
      code?: string;
      kind?: string;
      message?: string;
      at?: string;
    };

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
