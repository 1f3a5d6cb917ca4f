// Import of a boundary file: the file's polygons are previewed (a checkbox each, drawn on the map), then the
// checked ones become one field each.

import type { AppContext } from "../context";
import { h, replaceChildren, showError } from "../dom";
import { formatArea } from "../format";
import { ImportLayer } from "../map/import-layer";
import type { Field, ImportFormat, ImportPreview } from "../types";

const FORMATS: [ImportFormat | "", string][] = [
  ["", "Detect from the file"],
  ["geojson", "GeoJSON"],
  ["kml", "KML"],
  ["kmz", "KMZ"],
  ["shapefile", "Shapefile (zip)"],
  ["gpkg", "GeoPackage"],
  ["gpx", "GPX track (recorded boundary)"],
  ["nmea", "NMEA log (recorded boundary)"],
];
const ACCEPT = ".geojson,.json,.kml,.kmz,.zip,.gpkg,.gpx,.nmea,.nma,.log,.txt";

export class ImportForm {
  readonly element: HTMLFormElement;
  private readonly file = h("input", { type: "file", testid: "import-file", accept: ACCEPT, required: true });
  private readonly format = h(
    "select",
    { testid: "import-format" },
    ...FORMATS.map(([value, label]) => h("option", { value }, label)),
  );
  private readonly name = h("input", {
    type: "text",
    testid: "import-name",
    maxlength: 200,
    placeholder: "Field name (one polygon)",
  });
  private readonly list = h("ul", { class: "item-list import-list", testid: "import-preview", hidden: true });
  private readonly summary = h("p", { class: "muted", testid: "import-summary", hidden: true });
  private readonly submit = h("button", { type: "submit", class: "primary", testid: "import-submit", disabled: true }, "Import");
  private readonly layer: ImportLayer;
  private preview: ImportPreview | null = null;
  private readonly checked = new Set<number>();
  private busy = false;

  constructor(
    private readonly ctx: AppContext,
    private readonly onImported: (fields: Field[]) => void,
    private readonly onError: (err: unknown) => void,
  ) {
    this.layer = new ImportLayer(ctx.map);
    const all = h("button", { type: "button", testid: "import-all", onclick: () => this.checkAll(true) }, "All");
    const none = h("button", { type: "button", testid: "import-none", onclick: () => this.checkAll(false) }, "None");
    this.element = h(
      "form",
      { class: "import-form", testid: "import-form", hidden: true },
      h("label", {}, "File", this.file),
      h("label", {}, "Format", this.format),
      h("label", {}, "Name", this.name),
      this.summary,
      this.list,
      h("div", { class: "toolbar" }, this.submit, all, none, h("button", { type: "button", onclick: () => this.close() }, "Cancel")),
    );
    this.file.addEventListener("change", () => void this.load());
    this.format.addEventListener("change", () => void this.load());
    this.element.addEventListener("submit", (e) => {
      e.preventDefault();
      void this.importChecked();
    });
  }

  toggle(): void {
    if (this.element.hidden) this.element.hidden = false;
    else this.close();
  }

  close(): void {
    this.element.reset();
    this.element.hidden = true;
    this.reset();
  }

  private reset(): void {
    this.preview = null;
    this.checked.clear();
    this.layer.clear();
    replaceChildren(this.list);
    this.list.hidden = true;
    showError(this.summary, "");
    this.submit.disabled = true;
  }

  /** Asks the server what the chosen file holds and shows it. */
  private async load(): Promise<void> {
    const f = this.file.files?.[0];
    this.reset();
    if (!f) return;
    const chosen = this.format.value as ImportFormat | "";
    try {
      const preview = await this.ctx.api.previewImport(f, chosen || undefined);
      if (this.file.files?.[0] !== f) return; // another file was chosen meanwhile
      this.preview = preview;
      this.format.value = preview.format;
      for (const feat of preview.features) if (!feat.problem) this.checked.add(feat.index);
      const only = preview.features.length === 1 ? preview.features[0] : null;
      this.name.disabled = only === null;
      if (only) this.name.value = only.name;
      this.layer.show(preview.features, (index) => this.flip(index));
      this.render();
    } catch (err) {
      this.onError(err);
    }
  }

  private flip(index: number): void {
    if (this.checked.has(index)) this.checked.delete(index);
    else this.checked.add(index);
    this.render();
  }

  private checkAll(on: boolean): void {
    for (const feat of this.preview?.features ?? []) {
      if (on && !feat.problem) this.checked.add(feat.index);
      else this.checked.delete(feat.index);
    }
    this.render();
  }

  private render(): void {
    if (!this.preview) return;
    const features = this.preview.features;
    const usable = features.filter((f) => !f.problem).length;
    showError(
      this.summary,
      `${features.length} polygon${features.length === 1 ? "" : "s"} in the file` +
        (usable < features.length ? `, ${features.length - usable} of them cannot be fields` : "") +
        `; ${this.checked.size} checked.`,
    );
    this.list.hidden = features.length === 0;
    replaceChildren(
      this.list,
      ...features.map((f) => {
        const box = h("input", {
          type: "checkbox",
          testid: "import-feature",
          "data-index": f.index,
          "aria-label": f.name,
          checked: this.checked.has(f.index),
          disabled: Boolean(f.problem),
          onchange: () => this.flip(f.index),
        });
        return h(
          "li",
          { class: f.problem ? "item refused" : "item", "data-index": f.index },
          h(
            "label",
            { class: "import-choice" },
            box,
            h("span", { class: "item-name" }, f.name),
            h("span", { class: "item-meta" }, f.area_m2 === null ? "" : formatArea(f.area_m2)),
          ),
          f.problem ? h("div", { class: "muted problem", testid: "import-problem" }, f.problem) : null,
        );
      }),
    );
    const n = this.checked.size;
    this.submit.textContent = n === 1 ? "Import 1 field" : `Import ${n} fields`;
    this.submit.disabled = n === 0 || this.busy;
    const refused = new Set(features.filter((f) => f.problem).map((f) => f.index));
    this.layer.mark(this.checked, refused);
  }

  private async importChecked(): Promise<void> {
    const f = this.file.files?.[0];
    if (!f || !this.preview || this.checked.size === 0 || this.busy) return;
    const indices = [...this.checked].sort((a, b) => a - b);
    const name = indices.length === 1 && !this.name.disabled ? this.name.value.trim() : "";
    this.busy = true;
    this.submit.disabled = true;
    try {
      const made = await this.ctx.api.importFields(f, this.preview.format, indices, name || undefined);
      this.close();
      this.onImported(made);
    } catch (err) {
      this.onError(err);
    } finally {
      this.busy = false;
      this.render();
    }
  }
}
