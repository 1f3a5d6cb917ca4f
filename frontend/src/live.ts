// The live feed: WebSocket /api/v1/live?batch=1, JSON messages of type telemetry, mission or alert; with
// batch=1 a frame may also hold an array of them (the server sends what queued up together). The token
// goes in the Sec-WebSocket-Protocol header (`bearer.<token>` beside `mowfleet.v1`), never in the URL:
// URLs end up in logs.
// Reconnects with exponential backoff (1 s doubling to 30 s) for as long as it is wanted; a close with
// code 4401 (token refused) ends the session instead.

import { API_BASE } from "./api";
import type { LiveMessage } from "./types";

export type LiveStatus = "connecting" | "open" | "closed";

const MIN_DELAY_MS = 1000;
/** Close code of the server when the token is not (or no longer) valid. */
const CLOSE_UNAUTHORIZED = 4401;
const MAX_DELAY_MS = 30_000;
/** The subprotocol the server answers with; the token rides along as a second one. */
const PROTOCOL = "mowfleet.v1";

export class LiveFeed {
  private ws: WebSocket | null = null;
  private delay = MIN_DELAY_MS;
  private timer: number | undefined;
  private stopped = true;

  constructor(
    private readonly token: () => string | null,
    private readonly onMessage: (msg: LiveMessage) => void,
    private readonly onStatus: (status: LiveStatus) => void,
    private readonly onUnauthorized: () => void = () => {},
  ) {}

  start(): void {
    this.stopped = false;
    this.connect();
  }

  stop(): void {
    this.stopped = true;
    window.clearTimeout(this.timer);
    this.ws?.close(1000, "logout");
    this.ws = null;
    this.onStatus("closed");
  }

  private url(): string {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    return `${proto}//${location.host}${API_BASE}/live?batch=1`;
  }

  private connect(): void {
    if (this.stopped || !this.token()) return;
    this.onStatus("connecting");
    const ws = new WebSocket(this.url(), [PROTOCOL, `bearer.${this.token()}`]);
    this.ws = ws;
    ws.onopen = () => {
      this.delay = MIN_DELAY_MS;
      this.onStatus("open");
    };
    ws.onmessage = (ev: MessageEvent) => {
      if (typeof ev.data !== "string") return;
      let msg: unknown;
      try {
        msg = JSON.parse(ev.data);
      } catch {
        return;
      }
      for (const m of Array.isArray(msg) ? msg : [msg]) {
        if (m && typeof m === "object" && "type" in m) this.onMessage(m as LiveMessage);
      }
    };
    ws.onclose = (ev: CloseEvent) => {
      if (this.ws !== ws) return;
      this.ws = null;
      this.onStatus("closed");
      if (ev.code === CLOSE_UNAUTHORIZED) {
        this.stopped = true;
        this.onUnauthorized();
        return;
      }
      if (this.stopped) return;
      this.timer = window.setTimeout(() => this.connect(), this.delay);
      this.delay = Math.min(MAX_DELAY_MS, this.delay * 2);
    };
  }
}
