// A mower's camera: WebSocket /api/v1/mowers/{id}/video (backend/api/routes/video.py). The token rides in
// the Sec-WebSocket-Protocol header as for the live feed. The first message is text (hello, or no_video with
// the reason); each later one is binary: a 24-byte little-endian header (magic "MFV1", capture time as
// float64 unix seconds, sequence uint32, width and height uint16, JPEG quality uint8) and the JPEG.

import { API_BASE } from "./api";

export interface VideoFrame {
  capturedAt: number; // unix seconds, the mower's clock
  seq: number;
  width: number;
  height: number;
  quality: number;
  jpeg: Blob;
}

export interface VideoHandlers {
  onHello: (info: { camera: string; width: number; height: number; fps: number }) => void;
  onFrame: (frame: VideoFrame) => void;
  onNoVideo: (reason: string) => void;
  onUnauthorized: () => void;
}

const HEADER_BYTES = 24;
const MAGIC = 0x3156464d; // "MFV1" read as a little-endian uint32

export function parseFrame(buf: ArrayBuffer): VideoFrame | null {
  if (buf.byteLength < HEADER_BYTES) return null;
  const v = new DataView(buf);
  if (v.getUint32(0, true) !== MAGIC) return null;
  return {
    capturedAt: v.getFloat64(4, true),
    seq: v.getUint32(12, true),
    width: v.getUint16(16, true),
    height: v.getUint16(18, true),
    quality: v.getUint8(20),
    jpeg: new Blob([buf.slice(HEADER_BYTES)], { type: "image/jpeg" }),
  };
}

export class VideoFeed {
  private ws: WebSocket | null = null;
  private noVideoSaid = false;

  constructor(
    private readonly mowerId: string,
    private readonly token: () => string | null,
    private readonly handlers: VideoHandlers,
  ) {}

  start(): void {
    const proto = location.protocol === "https:" ? "wss:" : "ws:";
    const url = `${proto}//${location.host}${API_BASE}/mowers/${encodeURIComponent(this.mowerId)}/video`;
    const ws = new WebSocket(url, ["mowfleet.v1", `bearer.${this.token() ?? ""}`]);
    ws.binaryType = "arraybuffer";
    this.ws = ws;
    ws.onmessage = (ev: MessageEvent) => {
      if (typeof ev.data !== "string") {
        const frame = parseFrame(ev.data as ArrayBuffer);
        if (frame) this.handlers.onFrame(frame);
        return;
      }
      let msg: { type?: string; reason?: string; camera?: string; width?: number; height?: number; fps?: number };
      try {
        msg = JSON.parse(ev.data);
      } catch {
        return;
      }
      if (msg.type === "hello") {
        this.handlers.onHello({ camera: msg.camera ?? "", width: msg.width ?? 0, height: msg.height ?? 0, fps: msg.fps ?? 0 });
      } else if (msg.type === "no_video") {
        this.noVideoSaid = true;
        this.handlers.onNoVideo(msg.reason ?? "no video");
      }
    };
    ws.onclose = (ev: CloseEvent) => {
      if (this.ws !== ws) return;
      this.ws = null;
      if (ev.code === 4401) this.handlers.onUnauthorized();
      else if (!this.noVideoSaid) this.handlers.onNoVideo(ev.reason || "the video link closed");
    };
  }

  stop(): void {
    const ws = this.ws;
    this.ws = null;
    ws?.close(1000, "closed by the viewer");
  }
}
