// Users (admin): who may log in, with which role.

import { messageOf } from "../api";
import type { AppContext } from "../context";
import { h, replaceChildren, showError } from "../dom";
import { formatTime } from "../format";
import type { Role } from "../types";

export class UsersPanel {
  readonly element: HTMLElement;
  private readonly list = h("ul", { class: "item-list", testid: "user-list" });
  private readonly error = h("div", { class: "error", testid: "user-error", role: "alert", hidden: true });
  private readonly username = h("input", { type: "text", testid: "user-name", placeholder: "user name", required: true, autocomplete: "off" });
  private readonly password = h("input", {
    type: "password",
    testid: "user-password",
    placeholder: "at least 8 characters",
    required: true,
    autocomplete: "new-password",
  });
  private readonly role = h(
    "select",
    { testid: "user-role" },
    h("option", { value: "viewer" }, "viewer (read only)"),
    h("option", { value: "operator" }, "operator (fields, plans, missions)"),
    h("option", { value: "admin" }, "admin (also users, mower approval)"),
  );

  constructor(private readonly ctx: AppContext) {
    const form = h(
      "form",
      { class: "user-form" },
      h("h3", {}, "New user"),
      h("label", {}, "User name", this.username),
      h("label", {}, "Password", this.password),
      h("label", {}, "Role", this.role),
      h("div", { class: "toolbar" }, h("button", { type: "submit", class: "primary", testid: "user-create" }, "Create user")),
    );
    form.addEventListener("submit", (e) => {
      e.preventDefault();
      void this.create(form);
    });
    this.element = h(
      "section",
      { class: "panel", testid: "users-panel" },
      form,
      this.error,
      h("h3", { class: "list-title" }, "Users"),
      this.list,
    );
  }

  async load(): Promise<void> {
    try {
      const users = await this.ctx.api.listUsers();
      replaceChildren(
        this.list,
        ...users.map((u) =>
          h(
            "li",
            { class: "item", "data-username": u.username },
            h("span", { class: "item-name" }, u.username),
            h("span", { class: `role role-${u.role}` }, u.role),
            h("span", { class: "item-meta" }, `since ${formatTime(u.created_at)}`),
            u.username === this.ctx.session.username
              ? null
              : h("button", { class: "danger small", testid: "user-delete", onclick: () => void this.remove(u.username) }, "Delete"),
          ),
        ),
      );
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }

  private async create(form: HTMLFormElement): Promise<void> {
    showError(this.error, "");
    try {
      await this.ctx.api.createUser(this.username.value.trim(), this.password.value, this.role.value as Role);
      form.reset();
      await this.load();
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }

  private async remove(username: string): Promise<void> {
    showError(this.error, "");
    try {
      await this.ctx.api.deleteUser(username);
      await this.load();
    } catch (err) {
      showError(this.error, messageOf(err));
    }
  }
}
