// Entry point: the UI configuration, then the login form or, with a valid session, the operator's screen.

import "./styles.css";
import { Api, ApiError } from "./api";
import { clearSession, loadSession, type Session } from "./auth";
import { startApp } from "./app";
import { h } from "./dom";
import { loginView } from "./panels/login-panel";
import type { UiConfig } from "./types";

async function main(): Promise<void> {
  const root = document.getElementById("app");
  if (!root) return;
  const anonymous = new Api(() => null);
  let config: UiConfig = { tile_url: "", version: "" };
  try {
    config = await anonymous.uiConfig();
  } catch {
    // an older server: the grid alone works
  }
  const enter = (s: Session): void => startApp(root, s, config);
  const session = loadSession();
  if (session) {
    try {
      await new Api(() => session.token).me();
      enter(session);
      return;
    } catch (err) {
      if (!(err instanceof ApiError) || err.status !== 401) {
        root.replaceChildren(h("main", { class: "login-screen" }, h("div", { class: "login-card error" }, String(err))));
        return;
      }
      clearSession();
    }
  }
  root.replaceChildren(loginView(anonymous, config.version, enter));
}

void main();
