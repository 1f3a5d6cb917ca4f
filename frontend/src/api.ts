// Typed client of the REST API under /api/v1. Every failure becomes an ApiError carrying the server's `detail`.

import type {
  AlertRecord,
  CommandReply,
  ExportFormat,
  FeatureCollection,
  Field,
  FieldInput,
  FleetCommand,
  FleetMission,
  FleetMissionListItem,
  FleetPlan,
  GeoJsonObject,
  ImportFormat,
  ImportPreview,
  Mission,
  MissionFilter,
  MissionReport,
  Mower,
  MowerCommand,
  Plan,
  PlanFit,
  PlanParams,
  Role,
  Schedule,
  ScheduleInput,
  Token,
  UiConfig,
  User,
  VehicleProfileRecord,
} from "./types";

export const API_BASE = "/api/v1";

export class ApiError extends Error {
  constructor(
    readonly status: number,
    readonly detail: string,
  ) {
    super(detail);
    this.name = "ApiError";
  }

  /** The endpoint does not exist on this server (yet). */
  get missing(): boolean {
    return this.status === 404 || this.status === 405 || this.status === 501;
  }
}

interface RequestOptions {
  json?: unknown;
  form?: FormData | URLSearchParams;
  query?: Record<string, string>;
  raw?: boolean;
}

export interface Download {
  blob: Blob;
  filename: string;
}

function detailOf(body: unknown, fallback: string): string {
  if (body && typeof body === "object" && "detail" in body) {
    const detail = (body as { detail: unknown }).detail;
    if (typeof detail === "string") return detail;
    if (Array.isArray(detail)) {
      return detail
        .map((d) => (d && typeof d === "object" && "msg" in d ? String((d as { msg: unknown }).msg) : String(d)))
        .join("; ");
    }
  }
  return fallback;
}

function filenameOf(res: Response, fallback: string): string {
  const cd = res.headers.get("content-disposition") ?? "";
  const m = /filename="?([^";]+)"?/i.exec(cd);
  return m?.[1] ?? fallback;
}

export class Api {
  constructor(
    private readonly token: () => string | null,
    private readonly onUnauthorized: () => void = () => {},
  ) {}

  private async send(method: string, path: string, opts: RequestOptions = {}): Promise<Response> {
    const headers: Record<string, string> = { Accept: "application/json" };
    const token = this.token();
    if (token) headers.Authorization = `Bearer ${token}`;
    let body: BodyInit | undefined;
    if (opts.json !== undefined) {
      headers["Content-Type"] = "application/json";
      body = JSON.stringify(opts.json);
    } else if (opts.form) {
      body = opts.form;
    }
    const qs = opts.query ? `?${new URLSearchParams(opts.query).toString()}` : "";
    let res: Response;
    try {
      res = await fetch(`${API_BASE}${path}${qs}`, { method, headers, body });
    } catch {
      throw new ApiError(0, "the server cannot be reached; check the connection");
    }
    if (!res.ok) {
      let parsed: unknown = null;
      try {
        parsed = await res.json();
      } catch {
        // not JSON: keep the status text
      }
      const err = new ApiError(res.status, detailOf(parsed, `${res.status} ${res.statusText}`.trim()));
      if (res.status === 401 && token) this.onUnauthorized();
      throw err;
    }
    return res;
  }

  private async call<T>(method: string, path: string, opts: RequestOptions = {}): Promise<T> {
    const res = await this.send(method, path, opts);
    if (res.status === 204) return undefined as T;
    return (await res.json()) as T;
  }

  private async download(path: string, query: Record<string, string>, fallback: string): Promise<Download> {
    const res = await this.send("GET", path, { query });
    return { blob: await res.blob(), filename: filenameOf(res, fallback) };
  }

  // auth
  login(username: string, password: string): Promise<Token> {
    const form = new URLSearchParams({ username, password });
    return this.call<Token>("POST", "/auth/token", { form });
  }
  logout(): Promise<void> {
    return this.call<void>("POST", "/auth/logout");
  }
  me(): Promise<User> {
    return this.call<User>("GET", "/auth/me");
  }
  uiConfig(): Promise<UiConfig> {
    return this.call<UiConfig>("GET", "/ui-config");
  }

  // users (admin)
  listUsers(): Promise<User[]> {
    return this.call<User[]>("GET", "/users");
  }
  createUser(username: string, password: string, role: Role): Promise<User> {
    return this.call<User>("POST", "/users", { json: { username, password, role } });
  }
  deleteUser(username: string): Promise<void> {
    return this.call<void>("DELETE", `/users/${encodeURIComponent(username)}`);
  }

  // fields
  listFields(): Promise<Field[]> {
    return this.call<Field[]>("GET", "/fields");
  }
  createField(body: FieldInput): Promise<Field> {
    return this.call<Field>("POST", "/fields", { json: body });
  }
  updateField(id: number, body: FieldInput): Promise<Field> {
    return this.call<Field>("PUT", `/fields/${id}`, { json: body });
  }
  deleteField(id: number): Promise<void> {
    return this.call<void>("DELETE", `/fields/${id}`);
  }
  /** Every polygon of a boundary file; the format is detected from the content when not given. */
  previewImport(file: File, format?: ImportFormat): Promise<ImportPreview> {
    const form = new FormData();
    form.append("file", file);
    if (format) form.append("format", format);
    return this.call<ImportPreview>("POST", "/fields/import/preview", { form });
  }
  /** One field per chosen polygon of the file (all in one transaction); `name` names a single one. */
  async importFields(file: File, format: ImportFormat, features: number[], name?: string): Promise<Field[]> {
    const form = new FormData();
    form.append("file", file);
    form.append("format", format);
    if (name) form.append("name", name);
    for (const index of features) form.append("feature", String(index));
    const made = await this.call<Field | Field[]>("POST", "/fields/import", { form });
    return Array.isArray(made) ? made : [made];
  }
  exportField(id: number, format: ExportFormat): Promise<Download> {
    return this.download(`/fields/${id}/export`, { format }, `field-${id}.${format}`);
  }

  // plans
  createPlan(fieldId: number, params: PlanParams): Promise<Plan> {
    return this.call<Plan>("POST", `/fields/${fieldId}/plans`, { json: params });
  }
  getPlan(id: number): Promise<Plan> {
    return this.call<Plan>("GET", `/plans/${id}`);
  }
  /** Which approved mowers can drive a plan, and why the others cannot. */
  planMowers(planId: number): Promise<PlanFit[] | null> {
    return orNullWhenMissing(this.call<PlanFit[]>("GET", `/plans/${planId}/mowers`));
  }
  /** Named vehicle profiles; null when the server keeps none. */
  listVehicleProfiles(): Promise<VehicleProfileRecord[] | null> {
    return orNullWhenMissing(this.call<VehicleProfileRecord[]>("GET", "/vehicle-profiles"));
  }
  /** The plans of a field, newest first; null when the server has no such listing. */
  listPlans(fieldId: number): Promise<Plan[] | null> {
    return orNullWhenMissing(this.call<Plan[]>("GET", `/fields/${fieldId}/plans`));
  }

  // fleet
  /** null when the server has no fleet service. */
  listMowers(): Promise<Mower[] | null> {
    return orNullWhenMissing(this.call<Mower[]>("GET", "/mowers"));
  }
  /** A remote command; the server audits it and answers 409 with the mower's reason if it refuses. */
  commandMower(id: string, body: MowerCommand): Promise<CommandReply> {
    return this.call<CommandReply>("POST", `/mowers/${encodeURIComponent(id)}/commands`, { json: body });
  }
  /** Ends boundary recording on the mower and makes a field of the loop it drove. */
  stopRecording(id: string, name: string): Promise<Field> {
    return this.call<Field>("POST", `/mowers/${encodeURIComponent(id)}/record-boundary/stop`, { json: { name } });
  }
  approveMower(id: string): Promise<Mower> {
    return this.call<Mower>("POST", `/mowers/${encodeURIComponent(id)}/approve`);
  }

  // missions
  createMission(planId: number, mowerId: string): Promise<Mission> {
    return this.call<Mission>("POST", "/missions", { json: { plan_id: planId, mower_id: mowerId } });
  }
  missionCommand(id: number, command: "dispatch" | "pause" | "resume" | "abort"): Promise<Mission> {
    return this.call<Mission>("POST", `/missions/${id}/${command}`);
  }
  getMission(id: number): Promise<Mission> {
    return this.call<Mission>("GET", `/missions/${id}`);
  }
  /** null when the server has no mission listing. */
  listMissions(filter: MissionFilter = {}): Promise<Mission[] | null> {
    const query = Object.fromEntries(Object.entries(filter).filter(([, v]) => v !== undefined && v !== "")) as Record<string, string>;
    return orNullWhenMissing(this.call<Mission[]>("GET", "/missions", { query }));
  }
  /** A finished mission's figures: time and distance mowing and not, stops, area mowed, missed and per hour. */
  missionReport(id: number): Promise<MissionReport> {
    return this.call<MissionReport>("GET", `/missions/${id}/report`);
  }
  /** The mowed area: a GeoJSON Feature (Polygon / MultiPolygon) or FeatureCollection. */
  missionCoverage(id: number, part: "mowed" | "missed" = "mowed"): Promise<GeoJsonObject> {
    const query: Record<string, string> = part === "mowed" ? {} : { part };
    return this.call<GeoJsonObject>("GET", `/missions/${id}/coverage`, { query });
  }
  /** The track as driven, in the plan format (FeatureCollection of LineStrings). */
  missionTrack(id: number): Promise<FeatureCollection> {
    return this.call<FeatureCollection>("GET", `/missions/${id}/track`);
  }

  // fleet plans and fleet missions: one field, several mowers
  createFleetPlan(fieldId: number, mowerIds: string[]): Promise<FleetPlan> {
    return this.call<FleetPlan>("POST", `/fields/${fieldId}/fleet-plans`, { json: { mower_ids: mowerIds } });
  }
  /** The fleet plans of a field, oldest first; null when the server makes none. */
  listFleetPlans(fieldId: number): Promise<FleetPlan[] | null> {
    return orNullWhenMissing(this.call<FleetPlan[]>("GET", `/fields/${fieldId}/fleet-plans`));
  }
  getFleetPlan(id: number): Promise<FleetPlan> {
    return this.call<FleetPlan>("GET", `/fleet-plans/${id}`);
  }
  /** One mission per region, dispatched together; `errors` says what one mower could not take. */
  createFleetMission(fleetPlanId: number): Promise<FleetMission> {
    return this.call<FleetMission>("POST", "/fleet-missions", { json: { fleet_plan_id: fleetPlanId } });
  }
  getFleetMission(id: number): Promise<FleetMission> {
    return this.call<FleetMission>("GET", `/fleet-missions/${id}`);
  }
  /** The fleet missions (of one field), newest first; null when the server has no such listing. */
  listFleetMissions(fieldId?: number): Promise<FleetMissionListItem[] | null> {
    const query: Record<string, string> = fieldId === undefined ? {} : { field_id: String(fieldId) };
    return orNullWhenMissing(this.call<FleetMissionListItem[]>("GET", "/fleet-missions", { query }));
  }
  /** Pause, resume or abort every mission of a fleet mission it applies to, or only one mower's. */
  fleetMissionCommand(id: number, command: FleetCommand, mowerId?: string): Promise<FleetMission> {
    const query: Record<string, string> = mowerId === undefined ? {} : { mower_id: mowerId };
    return this.call<FleetMission>("POST", `/fleet-missions/${id}/${command}`, { query });
  }
  /** Hands what one stopped mower left of its region to another mower, which goes on from there. */
  reassignFleetMission(id: number, fromMowerId: string, toMowerId: string): Promise<FleetMission> {
    return this.call<FleetMission>("POST", `/fleet-missions/${id}/reassign`, {
      json: { from_mower_id: fromMowerId, to_mower_id: toMowerId },
    });
  }

  // schedules
  /** null when the server keeps no schedules. */
  listSchedules(): Promise<Schedule[] | null> {
    return orNullWhenMissing(this.call<Schedule[]>("GET", "/schedules"));
  }
  createSchedule(body: ScheduleInput): Promise<Schedule> {
    return this.call<Schedule>("POST", "/schedules", { json: body });
  }
  deleteSchedule(id: number): Promise<void> {
    return this.call<void>("DELETE", `/schedules/${id}`);
  }

  // alerts
  /** The alerts nobody has acknowledged yet; null when the server keeps no alerts. */
  openAlerts(): Promise<AlertRecord[] | null> {
    return orNullWhenMissing(this.call<AlertRecord[]>("GET", "/alerts", { query: { unacknowledged: "true" } }));
  }
  acknowledgeAlert(id: number): Promise<AlertRecord> {
    return this.call<AlertRecord>("POST", `/alerts/${id}/acknowledge`);
  }
  exportMission(id: number, what: "track" | "coverage" | "report", format: "geojson" | "kml" | "csv" = "geojson"): Promise<Download> {
    const query: Record<string, string> = format === "geojson" ? {} : { format };
    return this.download(`/missions/${id}/${what}`, query, `mission-${id}-${what}.${format}`);
  }
}

async function orNullWhenMissing<T>(p: Promise<T>): Promise<T | null> {
  try {
    return await p;
  } catch (err) {
    if (err instanceof ApiError && err.missing) return null;
    throw err;
  }
}

/** The message to show a user for any failure. */
export function messageOf(err: unknown): string {
  if (err instanceof ApiError) return err.detail;
  if (err instanceof Error) return err.message;
  return String(err);
}

/** Hands a downloaded file to the browser as a file save. */
export function saveDownload(d: Download): void {
  const url = URL.createObjectURL(d.blob);
  const a = document.createElement("a");
  a.href = url;
  a.download = d.filename;
  document.body.append(a);
  a.click();
  a.remove();
  setTimeout(() => URL.revokeObjectURL(url), 10_000);
}
