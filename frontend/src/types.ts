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

export type ImportFormat = "geojson" | "kml" | "nmea";
export type ExportFormat = "geojson" | "kml";

export type Pattern = "auto" | "round_trip" | "boustrophedon";

export interface PlanParams {
  cut_width_m: number;
  min_turn_radius_m: number;
  pattern: Pattern;
  headland_passes: number | "auto";
  angle_deg: number | "auto";
}

export type SegmentKind = "swath" | "headland" | "turn" | "transit";
export type Direction = "forward" | "reverse";

export interface PlanSegmentProps {
  seq: number;
  kind: SegmentKind;
  direction: Direction;
  cutting: boolean;
}

/** The planner's figures; the keys beyond these are shown as they come. */
export interface PlanStats {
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

export interface Telemetry {
  lon?: number;
  lat?: number;
  heading_deg?: number;
  speed_mps?: number;
  fix_quality?: number;
  battery_pct?: number | null;
  fuel_pct?: number | null;
  progress?: number;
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
}

export type MissionState = "pending" | "dispatched" | "running" | "paused" | "completed" | "aborted" | "failed";

export const ACTIVE_STATES: readonly MissionState[] = ["pending", "dispatched", "running", "paused"];

export interface Mission {
  id: number;
  plan_id: number;
  mower_id: string;
  state: MissionState;
  progress?: number; // 0..1
  covered_fraction?: number; // 0..1 of the field
  covered_area_m2?: number;
  missed_fraction?: number;
  created_at?: string;
  started_at?: string | null;
  finished_at?: string | null;
  ended_at?: string | null;
  duration_s?: number | null;
  field_id?: number;
  [key: string]: unknown;
}

export type AlertKind = "fix_lost" | "obstacle" | "link_lost" | "low_battery" | string;

export interface Alert {
  key: string; // local identity, for acknowledgement
  id?: number | string;
  mower_id?: string;
  mission_id?: number;
  kind: AlertKind;
  message: string;
  at: string;
}

/** Messages of the WebSocket /api/v1/live. */
export type LiveMessage =
  | ({ type: "telemetry"; mower_id: string; telemetry?: Telemetry } & Telemetry)
  | ({ type: "mission"; mission?: Mission } & Partial<Mission> & { mission_id?: number })
  | {
      type: "alert";
      id?: number | string;
      mower_id?: string;
      mission_id?: number;
      kind?: string;
      alert?: string;
      message?: string;
      at?: string;
      ts?: string;
    };
