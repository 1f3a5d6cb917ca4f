// Fields: the list, drawing a new field, exclusion zones, vertex editing, rename, delete, import and export.

import { messageOf, saveDownload } from "../api";
import { can, type AppContext } from "../context";
import { h, replaceChildren, showError } from "../dom";
import { formatArea } from "../format";
import { approxArea } from "../geo-area";
import { holeCount, vertexCount, withHole } from "../map/geometry";
import type { ExportFormat, Field } from "../types";
import { ImportForm } from "./import-form";

type Mode = "idle" | "drawing" | "draft" | "selected" | "hole";

export class FieldsPanel {
  readonly element: HTMLElement;
  private mode: Mode = "idle";
  private busy = false;

  private readonly list = h("ul", { class: "item-list", testid: "field-list" });
  private readonly count = h("span", { class: "count" });
  private readonly error = h("div", { class: "error", testid: "field-error", role: "alert", hidden: true });
  private readonly notice = h("div", { class: "notice", testid: "field-notice", hidden: true });
  private readonly hint = h("div", { class: "hint", testid: "draw-hint", hidden: true });
  private readonly editor = h("div", { class: "editor", testid: "field-editor", hidden: true });
  private readonly importForm: ImportForm;
  private readonly nameInput = h("input", {
    type: "text",
    testid: "field-name",
    maxlength: 200,
    placeholder: "Field name",
    autocomplete: "off",
  });

  constructor(private readonly ctx: AppContext) {
    const operator = can(ctx, "operator");
    this.importForm = new ImportForm(
      ctx,
      (fields) => this.imported(fields),
      (err) => this.fail(err),
    );
    const toolbar = operator
      ? h(
          "div",
          { class: "toolbar" },
          h("button", { class: "primary", testid: "draw-field", onclick: () => this.startDrawing() }, "Draw field"),
          h(
            "button",
            {
              testid: "import-toggle",
              onclick: () => {
                this.clearMessages();
                this.importForm.toggle();
              },
            },
            "Import file…",
          ),
        )
      : h("p", { class: "muted", testid: "read-only-note" }, "Read-only access: fields can be viewed and exported.");
    this.element = h(
      "section",
      { class: "panel", testid: "fields-panel" },
      toolbar,
      this.hint,
      operator ? this.importForm.element : null,
      this.editor,
      this.error,
      this.notice,
      h("h3", { class: "list-title" }, "All fields ", this.count),
      this.list,
    );
    document.addEventListener("keydown", (e) => {
      if (e.key === "Escape" && (this.mode === "drawing" || this.mode === "hole")) this.cancel();
    });
    ctx.bus.on("field-selected", (f) => this.onSelected(f));
  }

  async load(): Promise<void> {
    try {
      this.setFields(await this.ctx.api.listFields());
    } catch (err) {
      this.fail(err);
    }
  }

  private setFields(fields: Field[]): void {
    this.ctx.state.fields = fields;
    this.ctx.layers.fields.setFields(fields);
    this.ctx.bus.emit("fields-changed", fields);
    this.renderList();
  }

  private upsert(field: Field): void {
    const others = this.ctx.state.fields.filter((f) => f.id !== field.id);
    this.setFields([...others, field].sort((a, b) => a.id - b.id));
  }

  private renderList(): void {
    const fields = this.ctx.state.fields;
    this.count.textContent = `(${fields.length})`;
    if (fields.length === 0) {
      replaceChildren(this.list, h("li", { class: "empty" }, "No fields yet."));
      return;
    }
    replaceChildren(
      this.list,
      ...fields.map((f) =>
        h(
          "li",
          {
            class: f.id === this.ctx.state.selectedFieldId ? "item selected" : "item",
            "data-field-id": f.id,
            tabindex: 0,
            onclick: () => this.select(f.id, true),
            onkeydown: (e: Event) => {
              if ((e as KeyboardEvent).key === "Enter") this.select(f.id, true);
            },
          },
          h("span", { class: "item-name" }, f.name),
          h("span", { class: "item-meta", testid: "field-area" }, formatArea(f.area_m2)),
        ),
      ),
    );
  }

  /** Selects a field (from the list or the map). */
  select(id: number | null, fit = false): void {
    if (this.mode === "drawing" || this.mode === "hole") this.ctx.layers.fields.cancelDraw();
    if (this.mode === "draft") this.ctx.layers.fields.clearDraft();
    this.ctx.layers.fields.stopEdit(this.ctx.state.selectedField() ?? undefined);
    this.ctx.state.selectedFieldId = id;
    this.ctx.layers.fields.select(id);
    if (fit && id !== null) this.ctx.layers.fields.fit(id);
    this.ctx.bus.emit("field-selected", this.ctx.state.selectedField());
  }

  private onSelected(f: Field | null): void {
    this.mode = f ? "selected" : "idle";
    this.clearMessages();
    this.renderList();
    this.renderEditor();
  }

  private clearMessages(): void {
    showError(this.error, "");
    showError(this.notice, "");
  }

  private fail(err: unknown): void {
    showError(this.notice, "");
    showError(this.error, messageOf(err));
  }

  private info(message: string): void {
    showError(this.notice, message);
  }

  private startDrawing(): void {
    this.select(null);
    this.mode = "drawing";
    this.clearMessages();
    this.hint.textContent = "Click on the map to place the corners; click the first corner again to finish. Esc cancels.";
    this.hint.hidden = false;
    this.renderEditor();
    this.ctx.layers.fields.drawField(
      () => {
        this.mode = "draft";
        this.hint.hidden = true;
        this.nameInput.value = this.suggestName();
        this.renderEditor();
        this.nameInput.focus();
        this.nameInput.select();
      },
      () => this.renderEditor(),
    );
  }

  private startHole(): void {
    const field = this.ctx.state.selectedField();
    if (!field) return;
    this.ctx.layers.fields.stopEdit(field);
    this.mode = "hole";
    this.clearMessages();
    this.hint.textContent = `Draw the exclusion zone inside “${field.name}”; click its first corner to finish. Esc cancels.`;
    this.hint.hidden = false;
    this.renderEditor();
    this.ctx.layers.fields.drawHole(async (ring) => {
      this.hint.hidden = true;
      this.mode = "selected";
      try {
        const updated = await this.ctx.api.updateField(field.id, {
          name: field.name,
          geometry: withHole(field.geometry, ring),
        });
        this.upsert(updated);
        this.renderEditor();
        this.info("Exclusion zone added.");
      } catch (err) {
        this.renderEditor();
        this.fail(err);
      }
    });
  }

  private cancel(): void {
    const layers = this.ctx.layers.fields;
    layers.cancelDraw();
    layers.clearDraft();
    layers.stopEdit(this.ctx.state.selectedField() ?? undefined);
    this.hint.hidden = true;
    this.mode = this.ctx.state.selectedFieldId !== null ? "selected" : "idle";
    this.clearMessages();
    this.renderEditor();
  }

  private suggestName(): string {
    const names = new Set(this.ctx.state.fields.map((f) => f.name));
    for (let i = this.ctx.state.fields.length + 1; ; i++) {
      const name = `Field ${i}`;
      if (!names.has(name)) return name;
    }
  }

  private async save(): Promise<void> {
    if (this.busy) return;
    const layers = this.ctx.layers.fields;
    const name = this.nameInput.value.trim();
    this.clearMessages();
    this.busy = true;
    try {
      if (this.mode === "draft") {
        const geometry = layers.draftGeometry();
        if (!geometry) return;
        const created = await this.ctx.api.createField({ name, geometry });
        layers.clearDraft();
        this.upsert(created);
        this.select(created.id);
        this.info(`Saved “${created.name}”.`);
      } else if (this.mode === "selected") {
        const field = this.ctx.state.selectedField();
        if (!field) return;
        const geometry = layers.isEditing(field.id) ? layers.editedGeometry(field.id) : field.geometry;
        const updated = await this.ctx.api.updateField(field.id, { name, geometry: geometry ?? field.geometry });
        layers.stopEdit();
        this.upsert(updated);
        this.renderEditor();
        this.info(`Saved “${updated.name}”.`);
      }
    } catch (err) {
      this.fail(err);
    } finally {
      this.busy = false;
    }
  }

  private async remove(field: Field): Promise<void> {
    try {
      await this.ctx.api.deleteField(field.id);
      this.select(null);
      this.setFields(this.ctx.state.fields.filter((f) => f.id !== field.id));
      this.info(`Deleted “${field.name}”.`);
    } catch (err) {
      this.fail(err);
    }
  }

  private async exportAs(field: Field, format: ExportFormat): Promise<void> {
    try {
      saveDownload(await this.ctx.api.exportField(field.id, format));
    } catch (err) {
      this.fail(err);
    }
  }

  private imported(fields: Field[]): void {
    for (const f of fields) this.upsert(f);
    if (fields.length === 0) return;
    this.select(fields[0].id, fields.length === 1);
    if (fields.length > 1) this.ctx.layers.fields.fit();
    const names = fields.map((f) => `“${f.name}”`).join(", ");
    this.info(fields.length === 1 ? `Imported ${names}.` : `Imported ${fields.length} fields: ${names}.`);
  }

  private renderEditor(): void {
    const operator = can(this.ctx, "operator");
    const field = this.ctx.state.selectedField();
    const layers = this.ctx.layers.fields;
    if (this.mode === "idle" || this.mode === "drawing" || (this.mode !== "draft" && !field)) {
      this.editor.hidden = true;
      if (this.mode === "drawing") {
        replaceChildren(this.editor);
        this.editor.hidden = false;
        this.editor.append(
          h("div", { class: "toolbar" }, h("button", { testid: "cancel-field", onclick: () => this.cancel() }, "Cancel drawing")),
        );
      }
      return;
    }
    this.editor.hidden = false;
    const saveButton = h(
      "button",
      { class: "primary", testid: "save-field", onclick: () => void this.save() },
      this.mode === "draft" ? "Save field" : "Save",
    );
    const cancelButton = h("button", { testid: "cancel-field", onclick: () => this.cancel() }, "Cancel");
    this.nameInput.readOnly = !operator;
    this.nameInput.onkeydown = (e) => {
      if (e.key === "Enter") void this.save();
    };

    if (this.mode === "draft") {
      const g = layers.draftGeometry();
      replaceChildren(
        this.editor,
        h("h3", {}, "New field"),
        h("label", {}, "Name", this.nameInput),
        h(
          "dl",
          { class: "facts" },
          h("dt", {}, "Area"),
          h("dd", { testid: "draft-area" }, g ? `≈ ${formatArea(approxArea(g))}` : "–"),
          h("dt", {}, "Corners"),
          h("dd", {}, g ? String(vertexCount(g)) : "–"),
        ),
        h("p", { class: "muted" }, "Drag the corners to adjust before saving."),
        h("div", { class: "toolbar" }, saveButton, cancelButton),
      );
      return;
    }

    if (!field) return;
    if (document.activeElement !== this.nameInput) this.nameInput.value = field.name;
    const editing = layers.isEditing(field.id);
    const exportButtons = h(
      "div",
      { class: "toolbar" },
      h("span", { class: "muted" }, "Export"),
      h("button", { testid: "export-geojson", onclick: () => void this.exportAs(field, "geojson") }, "GeoJSON"),
      h("button", { testid: "export-kml", onclick: () => void this.exportAs(field, "kml") }, "KML"),
    );
    const confirmRow = h(
      "div",
      { class: "confirm", hidden: true, testid: "delete-confirm" },
      h("span", {}, `Delete “${field.name}” and its plans?`),
      h("button", { class: "danger", testid: "confirm-delete", onclick: () => void this.remove(field) }, "Delete"),
      h("button", { onclick: () => (confirmRow.hidden = true) }, "Keep"),
    );
    replaceChildren(
      this.editor,
      h("h3", {}, operator ? "Field" : field.name),
      operator ? h("label", {}, "Name", this.nameInput) : null,
      h(
        "dl",
        { class: "facts" },
        h("dt", {}, "Area"),
        h("dd", { testid: "selected-area" }, formatArea(field.area_m2)),
        h("dt", {}, "Corners"),
        h("dd", {}, String(vertexCount(field.geometry))),
        h("dt", {}, "Exclusion zones"),
        h("dd", { testid: "hole-count" }, String(holeCount(field.geometry))),
        h("dt", {}, "Created by"),
        h("dd", {}, field.created_by),
      ),
      editing
        ? h("p", { class: "muted", testid: "edit-hint" }, "Drag corners; click a midpoint to add one; right-click a corner to remove it. Then Save.")
        : null,
      operator
        ? h(
            "div",
            { class: "toolbar" },
            saveButton,
            editing
              ? cancelButton
              : h(
                  "button",
                  {
                    testid: "edit-field",
                    onclick: () => {
                      layers.startEdit(field.id);
                      this.renderEditor();
                    },
                  },
                  "Edit shape",
                ),
            h("button", { testid: "draw-hole", disabled: this.mode === "hole", onclick: () => this.startHole() }, "Add exclusion zone"),
          )
        : null,
      operator
        ? h(
            "div",
            { class: "toolbar" },
            h("button", { testid: "plan-field", onclick: () => this.ctx.bus.emit("show-panel", "plan") }, "Plan coverage…"),
            h("button", { class: "danger", testid: "delete-field", onclick: () => (confirmRow.hidden = false) }, "Delete"),
          )
        : null,
      confirmRow,
      exportButtons,
    );
  }
}
