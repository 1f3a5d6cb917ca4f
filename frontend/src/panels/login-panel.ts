// The login form (OAuth2 password flow).

import { messageOf, type Api } from "../api";
import { storeSession, type Session } from "../auth";
import { h, showError } from "../dom";

export function loginView(api: Api, version: string, onLoggedIn: (s: Session) => void): HTMLElement {
  const user = h("input", { type: "text", testid: "login-user", autocomplete: "username", required: true, autofocus: true });
  const password = h("input", { type: "password", testid: "login-password", autocomplete: "current-password", required: true });
  const submit = h("button", { type: "submit", class: "primary wide", testid: "login-submit" }, "Log in");
  const error = h("div", { class: "error", testid: "login-error", role: "alert", hidden: true });
  const form = h(
    "form",
    { class: "login-card" },
    h("h1", { class: "brand big" }, h("span", { class: "brand-mark" }), "mowfleet"),
    h("p", { class: "muted" }, "Fleet and mission control for autonomous GPS-RTK mowers"),
    h("label", {}, "User name", user),
    h("label", {}, "Password", password),
    error,
    submit,
    h("p", { class: "muted small" }, version ? `version ${version}` : ""),
  );
  form.addEventListener("submit", async (e) => {
    e.preventDefault();
    showError(error, "");
    submit.disabled = true;
    try {
      onLoggedIn(storeSession(await api.login(user.value.trim(), password.value)));
    } catch (err) {
      showError(error, messageOf(err));
      password.select();
    } finally {
      submit.disabled = false;
    }
  });
  return h("main", { class: "login-screen", testid: "login-screen" }, form);
}
