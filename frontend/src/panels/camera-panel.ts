// The camera of one mower, over the map: the newest frame, its age, and a plain "no video" state when the
// mower has no camera, does not answer, or its frames stop coming (a weak link). Opened from a mower in the
// fleet list or from an obstacle alert; closing it stops the mower's stream (when nobody else watches).

import type { AppContext } from "../context";
import { h } from "../dom";
import { type VideoFrame, VideoFeed } from "../video-feed";

/** No frame for this long: the link is too weak for video (the mower lowers its rate first). */
const STALE_S = 3;
const AGE_REFRESH_MS = 250;
/** Frames drawn, newest last (capture and draw times, for the browser tests and bench/bench_video.py). */
const DRAWN_KEPT = 2000;

export interface DrawnFrame {
  seq: number;
  captured: number; // unix seconds (the mower's clock)
  drawn: number; // unix seconds (this browser's clock), when drawImage returned
}

declare global {
  interface Window {
    mowfleetVideoDrawn?: DrawnFrame[];
  }
}

export class CameraPanel {
  readonly element: HTMLElement;
  private readonly title = h("strong", { class: "camera-title", testid: "camera-title" });
  private readonly canvas = h("canvas", { class: "camera-canvas", testid: "camera-canvas", width: 640, height: 480 });
  private readonly age = h("span", { class: "camera-age", testid: "camera-age" });
  private readonly noVideo = h("div", { class: "camera-none", testid: "camera-no-video", hidden: true });
  private feed: VideoFeed | null = null;
  private lastCaptured: number | null = null;
  private timer: number | undefined;
  private drawing = false;
  private pending: VideoFrame | null = null;

  constructor(
    private readonly ctx: AppContext,
    private readonly onUnauthorized: () => void,
  ) {
    const close = h("button", { class: "ghost", testid: "camera-close", title: "close the camera" }, "Close");
    close.addEventListener("click", () => this.close());
    this.element = h(
      "section",
      { class: "camera-panel", testid: "camera-panel", hidden: true },
      h("div", { class: "camera-head" }, this.title, this.age, close),
      this.canvas,
      this.noVideo,
    );
    ctx.bus.on("camera-open", (id) => this.open(id));
  }

  open(mowerId: string): void {
    this.close();
    this.element.hidden = false;
    this.element.dataset.mowerId = mowerId;
    this.title.textContent = `Camera · ${this.ctx.state.mowerName(mowerId)}`;
    this.lastCaptured = null;
    this.showNoVideo(null);
    this.age.textContent = "connecting…";
    this.feed = new VideoFeed(mowerId, () => this.ctx.session.token, {
      onHello: (info) => {
        this.canvas.width = info.width || 640;
        this.canvas.height = info.height || 480;
        this.age.textContent = "waiting for a frame…";
      },
      onFrame: (frame) => this.onFrame(frame),
      onNoVideo: (reason) => this.showNoVideo(reason),
      onUnauthorized: () => {
        this.close();
        this.onUnauthorized();
      },
    });
    this.feed.start();
    this.timer = window.setInterval(() => this.refreshAge(), AGE_REFRESH_MS);
  }

  close(): void {
    this.feed?.stop();
    this.feed = null;
    window.clearInterval(this.timer);
    this.pending = null;
    this.element.hidden = true;
    delete this.element.dataset.mowerId;
  }

  /** Newest wins: a frame that comes while one is being decoded replaces the one waiting. */
  private onFrame(frame: VideoFrame): void {
    this.pending = frame;
    if (!this.drawing) void this.drawPending();
  }

  private async drawPending(): Promise<void> {
    this.drawing = true;
    while (this.pending && this.feed) {
      const frame = this.pending;
      this.pending = null;
      try {
        const bitmap = await createImageBitmap(frame.jpeg);
        const g = this.canvas.getContext("2d");
        if (g && this.feed) {
          if (this.canvas.width !== frame.width) this.canvas.width = frame.width;
          if (this.canvas.height !== frame.height) this.canvas.height = frame.height;
          g.drawImage(bitmap, 0, 0);
          this.drawn(frame);
        }
        bitmap.close();
      } catch {
        // a frame that does not decode is skipped; the next one comes within a fraction of a second
      }
    }
    this.drawing = false;
  }

  private drawn(frame: VideoFrame): void {
    const drawn: DrawnFrame = { seq: frame.seq, captured: frame.capturedAt, drawn: Date.now() / 1000 };
    const kept = (window.mowfleetVideoDrawn ??= []);
    kept.push(drawn);
    if (kept.length > DRAWN_KEPT) kept.splice(0, kept.length - DRAWN_KEPT);
    this.lastCaptured = frame.capturedAt;
    this.element.dataset.capturedAt = String(frame.capturedAt);
    this.element.dataset.seq = String(frame.seq);
    this.showNoVideo(null);
    this.refreshAge();
  }

  private refreshAge(): void {
    if (this.lastCaptured === null) return;
    const age = Date.now() / 1000 - this.lastCaptured;
    this.age.textContent = `frame age ${age < 10 ? age.toFixed(2) : age.toFixed(0)} s`;
    if (age > STALE_S && this.noVideo.hidden) this.showNoVideo("no video: the link is too weak (no frame for a few seconds)");
  }

  private showNoVideo(reason: string | null): void {
    this.noVideo.hidden = reason === null;
    this.canvas.classList.toggle("camera-stale", reason !== null);
    if (reason !== null) {
      this.noVideo.textContent = reason.startsWith("no video") ? reason : `no video: ${reason}`;
      if (this.lastCaptured === null) this.age.textContent = "";
    }
  }
}
