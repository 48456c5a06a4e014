// loopbend planning page: builds the request bodies from the form, calls the JSON API and
// shows numbers, plots and validation errors (next to the field each error names).
"use strict";

(function () {
  const $ = (id) => document.getElementById(id);

  // Form inputs -> dotted case paths (the same paths the API's error details name).
  const CASE_FIELDS = [
    ["force", "mechanics.protraction_force_N"],
    ["friction", "mechanics.friction_coefficient"],
    ["bracket-width", "brackets.molar_bracket_width_mm"],
    ["loop-diameter", "loop.diameter_mm"],
    ["loop-distance", "loop.distance_from_molar_bracket_mm"],
    ["interbracket", "brackets.interbracket_distance_mm"],
    ["steps", "steps"],
  ];
  const BEND_FIELDS = [
    ["tip-back", "tip_back_deg"],
    ["toe-in", "toe_in_deg"],
  ];
  const PLOT_POINTS = 300;

  let busy = false;
  const figureUrls = {}; // figure id -> the object URL it shows

  // ---------- formatting ----------
  function fmt(value, digits, unit) {
    if (value === null || value === undefined || Number.isNaN(value)) return "–";
    let text = Number(value).toFixed(digits);
    if (/^-0(\.0*)?$/.test(text)) text = text.slice(1); // no "-0.00"
    return unit ? `${text} ${unit}` : text;
  }

  function setRows(table, rows) {
    table.replaceChildren();
    for (const [label, value, hint] of rows) {
      const tr = document.createElement("tr");
      const th = document.createElement("th");
      th.textContent = label;
      const td = document.createElement("td");
      td.textContent = value;
      tr.append(th, td);
      if (hint) {
        const note = document.createElement("td");
        note.className = "note";
        note.textContent = hint;
        tr.append(note);
      }
      table.append(tr);
    }
  }

  function finalRows(final) {
    return [
      ["Tip", fmt(final.tip_deg, 2, "deg"), "+ = mesial crown tip"],
      ["Rotation", fmt(final.rotation_deg, 2, "deg"), "+ = mesial-in"],
      ["Mesial movement", fmt(final.mesial_mm, 2, "mm"), "+ = towards the premolar"],
      ["Extrusion", fmt(final.extrusion_mm, 3, "mm"), "+ = occlusal"],
      ["Buccal movement", fmt(final.buccal_mm, 3, "mm"), "+ = buccal"],
      ["Net force", fmt(final.net_force_N, 2, "N"), "protraction minus friction"],
      ["Friction", fmt(final.friction_N, 2, "N"), ""],
    ];
  }

  // What the answer assumed or where the run stopped early: space closure, bends taken as 0.
  function spaceRow(r) {
    const travel = fmt(r.travel_available_mm, 2, "mm");
    if (r.closed_space) {
      return ["Space", `closed at step ${r.closed_at_step}: the bracket met the loop after ` +
        `${fmt(r.final.mesial_mm, 2, "mm")} (${travel} available)`,
        `${r.steps_completed} of the steps asked for ran`];
    }
    return ["Space", `open: ${travel} of travel before the bracket meets the loop`,
      `all ${r.steps_completed} steps ran`];
  }

  function showWarnings(caveats) {
    const list = (caveats || []).map((c) => (typeof c === "string" ? c : c.message));
    const box = $("warnings");
    if (!list.length) {
      box.hidden = true;
      box.replaceChildren();
      return;
    }
    const head = document.createElement("strong");
    head.textContent = "Before acting on this answer:";
    const ul = document.createElement("ul");
    for (const text of list) {
      const li = document.createElement("li");
      li.textContent = text;
      ul.append(li);
    }
    box.replaceChildren(head, ul);
    box.hidden = false;
  }

  // ---------- errors ----------
  function fieldBox(path) {
    for (const box of document.querySelectorAll(".field[data-field]")) {
      if (box.dataset.field.split(/\s+/).includes(path)) return box;
    }
    return null;
  }

  function showFieldError(box, message) {
    const slot = box.querySelector(".field-error");
    slot.textContent = slot.textContent ? `${slot.textContent} ${message}` : message;
    box.classList.add("invalid");
    const input = box.querySelector("input, select");
    if (input) input.setAttribute("aria-invalid", "true");
  }

  function clearErrors() {
    for (const box of document.querySelectorAll(".field.invalid")) clearField(box);
    const general = $("form-error");
    general.hidden = true;
    general.replaceChildren();
  }

  function clearField(box) {
    box.classList.remove("invalid");
    box.querySelector(".field-error").textContent = "";
    const input = box.querySelector("input, select");
    if (input) input.removeAttribute("aria-invalid");
  }

  function showGeneralError(title, lines) {
    const general = $("form-error");
    const head = document.createElement("strong");
    head.textContent = title;
    general.replaceChildren(head);
    if (lines && lines.length) {
      const list = document.createElement("ul");
      for (const line of lines) {
        const li = document.createElement("li");
        li.textContent = line;
        list.append(li);
      }
      general.append(list);
    }
    general.hidden = false;
  }

  // Place each detail beside its field; anything without a field goes in the summary.
  function showApiError(status, body) {
    const details = (body && Array.isArray(body.details)) ? body.details : [];
    const unplaced = [];
    let placed = 0;
    for (const d of details) {
      // a union member's name may appear in the path (bends.BendAngles.tip_back_deg)
      const path = String(d.field || "").split(".").filter((p) => !/^[A-Z]/.test(p)).join(".");
      const box = fieldBox(path);
      if (box) {
        showFieldError(box, d.message);
        placed += 1;
      } else {
        unplaced.push(d.field && d.field !== "body" ? `${d.field}: ${d.message}` : d.message);
      }
    }
    if (placed && !unplaced.length) {
      showGeneralError("Please correct the highlighted fields.", []);
    } else {
      const message = (body && body.message) || `request failed (HTTP ${status})`;
      showGeneralError(placed ? "Please correct the highlighted fields." : message,
        unplaced.length ? unplaced : []);
    }
  }

  // ---------- request bodies ----------
  class FormError extends Error {}

  function readNumber(id) {
    const input = $(id);
    const raw = input.value.trim();
    const value = input.dataset.integer ? Number.parseInt(raw, 10) : Number.parseFloat(raw);
    if (raw === "" || !Number.isFinite(value) || (input.dataset.integer && String(value) !== raw)) {
      const box = input.closest(".field");
      const what = input.dataset.integer ? "a whole number" : "a number";
      showFieldError(box, `Enter ${what} (default ${input.dataset.default}).`);
      return null;
    }
    return value;
  }

  function put(target, path, value) {
    const keys = path.split(".");
    let node = target;
    for (const key of keys.slice(0, -1)) node = node[key] = node[key] || {};
    node[keys[keys.length - 1]] = value;
  }

  function buildCase() {
    const c = {};
    let ok = true;
    for (const [id, path] of CASE_FIELDS) {
      const v = readNumber(id);
      if (v === null) ok = false; else put(c, path, v);
    }
    const [h, w] = $("wire").value.split("x").map(Number);
    put(c, "wire.height_in", h);
    put(c, "wire.width_in", w);
    if (!ok) throw new FormError("Please correct the highlighted fields.");
    const tooth = window.loopbendAnatomy;
    if (tooth && $("anatomy-use").checked) put(c, "molar.anatomy_id", tooth.id);
    return c;
  }

  function buildBends() {
    const b = {};
    let ok = true;
    for (const [id, key] of BEND_FIELDS) {
      const v = readNumber(id);
      if (v === null) ok = false; else b[key] = v;
    }
    if (!ok) throw new FormError("Please correct the highlighted fields.");
    return b;
  }

  function historyEvery(c) {
    return Math.max(1, Math.round(c.steps / PLOT_POINTS));
  }

  // ---------- HTTP ----------
  class ApiError extends Error {
    constructor(status, body) {
      super((body && body.message) || `HTTP ${status}`);
      this.status = status;
      this.body = body;
    }
  }

  function headers() {
    const h = { "content-type": "application/json" };
    const key = $("api-key").value.trim();
    if (key) h.authorization = `Bearer ${key}`;
    return h;
  }

  async function post(path, body, asBlob) {
    const res = await fetch(path, { method: "POST", headers: headers(), body: JSON.stringify(body) });
    if (!res.ok) {
      let payload = null;
      try { payload = await res.json(); } catch (_) { payload = null; }
      throw new ApiError(res.status, payload);
    }
    return asBlob ? res.blob() : res.json();
  }

  // ---------- result panels ----------
  function show(id) {
    $("placeholder").hidden = true;
    for (const r of ["result-estimate", "result-optimise", "result-simulate", "map-figure",
      "plot-figure"]) {
      $(r).hidden = !id.includes(r);
    }
  }

  // Shows the image blob in figure `figureId` (its <img> `imgId`, its download link
  // `downloadId`), freeing the figure's previous object URL; resolves once the image loaded
  // (or failed to).
  function showFigure(blob, figureId, imgId, downloadId) {
    if (figureUrls[figureId]) URL.revokeObjectURL(figureUrls[figureId]);
    const url = URL.createObjectURL(blob);
    figureUrls[figureId] = url;
    const img = $(imgId);
    const loaded = new Promise((resolve) => {
      img.onload = resolve;
      img.onerror = resolve;
    });
    img.src = url;
    $(downloadId).href = url;
    $(figureId).hidden = false;
    return loaded;
  }

  function showMap(blob) {
    return showFigure(blob, "map-figure", "map-plot", "map-download");
  }

  function showPlot(blob) {
    return showFigure(blob, "plot-figure", "plot", "plot-download");
  }

  function plotBody(c, bends) {
    return {
      case: c,
      bends,
      history_every: historyEvery(c),
      format: "png",
      compare_without_bends: $("compare").checked && (bends.tip_back_deg !== 0 || bends.toe_in_deg !== 0),
    };
  }

  async function estimate() {
    const c = buildCase();
    const r = await post("/v1/beam", { case: c });
    setRows($("estimate-table"), [
      ["Net force ratio F/P", fmt(r.net_force_ratio, 3), "friction at the bracket edges"],
      ["Net force F", fmt(r.net_force_N, 2, "N"), ""],
      ["Tip (wire elasticity)", fmt(r.tip_deg, 2, "deg"), "+ = mesial crown tip"],
      ["Rotation (wire elasticity)", fmt(r.rotation_deg, 2, "deg"), "+ = mesial-in"],
      ["Slot play, tip", fmt(r.play_tip_deg, 2, "deg"), ""],
      ["Slot play, rotation", fmt(r.play_rotation_deg, 2, "deg"), ""],
      ["Tip with play", fmt(r.tip_with_play_deg, 2, "deg"), ""],
      ["Rotation with play", fmt(r.rotation_with_play_deg, 2, "deg"), ""],
      ["Suggested tip-back", fmt(r.suggested_bends.tip_back_deg, 2, "deg"), "cancels the tip"],
      ["Suggested toe-in", fmt(r.suggested_bends.toe_in_deg, 2, "deg"), "cancels the rotation"],
    ]);
    $("btn-use-suggested").onclick = () => {
      $("tip-back").value = r.suggested_bends.tip_back_deg.toFixed(2);
      $("toe-in").value = r.suggested_bends.toe_in_deg.toFixed(2);
    };
    show(["result-estimate"]);
    return "Beam-theory estimate done.";
  }

  function bendText(b) {
    const tb = fmt(b.tip_back_deg, 2, "deg");
    const ti = fmt(b.toe_in_deg, 2, "deg");
    const m = (b.m1_Nmm !== undefined && b.m2_Nmm !== undefined)
      ? ` (m1 ${fmt(b.m1_Nmm, 0, "N mm")}, m2 ${fmt(b.m2_Nmm, 0, "N mm")})` : "";
    return `tip-back ${tb}, toe-in ${ti}${m}`;
  }

  async function simulate() {
    const c = buildCase();
    const bends = buildBends();
    const body = { case: c, bends, history_every: historyEvery(c) };
    const [r, png] = await Promise.all([
      post("/v1/simulate", body),
      post("/v1/simulate/plot", plotBody(c, bends), true),
    ]);
    const at = r.final.step !== undefined ? ` after ${r.final.step} steps` : "";
    $("simulate-heading").textContent = `Simulation${at}`;
    setRows($("simulate-table"), [
      ["Bends", bendText(r.bends || bends), ""],
      spaceRow(r),
      ...finalRows(r.final),
    ]);
    showWarnings(r.caveats);
    show(["result-simulate", "plot-figure"]);
    await showPlot(png);
    return `Simulation done${r.timing_ms !== undefined ? ` in ${fmt(r.timing_ms, 0, "ms")}` : ""}.`;
  }

  async function optimise() {
    const c = buildCase();
    const r = await post("/v1/optimise", { case: c, ...uncertaintyBody() });
    const b = r.bends;
    for (const [id, value] of [["opt-tip-back", b.tip_back_deg], ["opt-toe-in", b.toe_in_deg]]) {
      $(id).textContent = fmt(value, 2, "deg");
      $(id).dataset.value = String(value);
    }
    $("tip-back").value = b.tip_back_deg.toFixed(2);
    $("toe-in").value = b.toe_in_deg.toFixed(2);
    const beam = r.beam_theory || {};
    setRows($("optimise-table"), [
      ["Moment pairs", `m1 ${fmt(b.m1_Nmm, 0, "N mm")}, m2 ${fmt(b.m2_Nmm, 0, "N mm")}`,
        "the paper's way of making the bends"],
      ["Beam-theory suggestion", `tip-back ${fmt(beam.tip_back_deg, 2, "deg")}, ` +
        `toe-in ${fmt(beam.toe_in_deg, 2, "deg")}`, "closed form, to compare"],
      spaceRow(r),
      ...finalRows(r.final).map(([label, value, hint]) =>
        [`${label} with these bends`, value, hint]),
    ]);
    showWarnings(r.caveats);
    const s = r.solver || {};
    const verdict = s.success ? "converged" : `did NOT converge (${s.status})`;
    $("optimise-solver").textContent =
      `IPOPT ${verdict} in ${s.iterations ?? "?"} iterations, ${fmt(s.wall_ms, 0, "ms")}.` +
      `${s.message ? ` ${s.message}` : ""}`;
    $("optimise-solver").classList.toggle("warn", !s.success || r.closed_space);
    showRanges(r);
    show(["result-optimise"]);
    const bends = { tip_back_deg: b.tip_back_deg, toe_in_deg: b.toe_in_deg };
    const [png, map] = await Promise.all([
      post("/v1/simulate/plot", plotBody(c, bends), true),
      post("/v1/map/plot", { case: c, format: "png" }, true),
    ]);
    show(["result-optimise", "map-figure", "plot-figure"]);
    await Promise.all([showMap(map), showPlot(png)]);
    return "Optimal bends found.";
  }

  // ---------- the answer's uncertainty (sensitivity and ranges of the bends) ----------
  function uncertaintyBody() {
    if (!$("ranges").checked) return {};
    const low = readNumber("friction-low");
    const high = readNumber("friction-high");
    if (low === null || high === null) throw new FormError("Please correct the highlighted fields.");
    return { sensitivity: true, uncertainty: { friction_coefficient: { low, high } } };
  }

  function showRanges(r) {
    const box = $("optimise-ranges");
    const u = r.uncertainty;
    if (!u) {
      box.hidden = true;
      return;
    }
    box.hidden = false;
    if (!u.available) {
      setRows($("ranges-table"), []);
      $("ranges-note").textContent = u.message;
      return;
    }
    const range = (x, unit, digits) =>
      `${fmt(x.recommended, digits, unit)} (${fmt(x.low, digits)} to ${fmt(x.high, digits, unit)})`;
    const rows = [
      ["Tip-back", range(u.tip_back_deg, "deg", 2), "optimal bend over the range, linearised"],
      ["Toe-in", range(u.toe_in_deg, "deg", 2), "optimal bend over the range, linearised"],
    ];
    const s = r.sensitivity;
    if (s && s.available && s.parameters.friction_coefficient) {
      const d = s.parameters.friction_coefficient;
      rows.push(["Per 0.01 of friction", `tip-back ${fmt(0.01 * d.tip_back_deg, 2, "deg")}, ` +
        `toe-in ${fmt(0.01 * d.toe_in_deg, 2, "deg")}`, "d bend / d friction"]);
    }
    for (const p of u.points) {
      const mu = fmt(p.parameters.friction_coefficient, 2);
      rows.push([`With these bends at friction ${mu}`, p.error ? p.error :
        `tip ${fmt(p.final_tip_deg, 2, "deg")}, rotation ${fmt(p.final_rotation_deg, 2, "deg")}`,
      "verified forward run"]);
    }
    setRows($("ranges-table"), rows);
    $("ranges-note").textContent = u.message;
  }

  async function run(button, action) {
    if (busy) return;
    busy = true;
    clearErrors();
    showWarnings([]);
    const buttons = document.querySelectorAll(".buttons button");
    for (const b of buttons) b.disabled = true;
    const started = performance.now();
    $("status").textContent = `${button.textContent}: working…`;
    $("status").className = "status working";
    document.body.dataset.state = "busy";
    try {
      const done = await action();
      const s = ((performance.now() - started) / 1000).toFixed(1);
      $("status").textContent = `${done} (${s} s)`;
      $("status").className = "status done";
      document.body.dataset.state = "done";
    } catch (err) {
      $("status").className = "status failed";
      document.body.dataset.state = "error";
      if (err instanceof FormError) {
        $("status").textContent = err.message;
        showGeneralError(err.message, []);
      } else if (err instanceof ApiError) {
        $("status").textContent = `${button.textContent} failed.`;
        showApiError(err.status, err.body);
      } else {
        $("status").textContent = `${button.textContent} failed.`;
        showGeneralError(`Could not reach the service: ${err.message}`, []);
      }
    } finally {
      for (const b of buttons) b.disabled = false;
      busy = false;
    }
  }

  document.addEventListener("DOMContentLoaded", () => {
    $("btn-estimate").addEventListener("click", (e) => run(e.currentTarget, estimate));
    $("btn-simulate").addEventListener("click", (e) => run(e.currentTarget, simulate));
    $("btn-optimise").addEventListener("click", (e) => run(e.currentTarget, optimise));
    for (const box of document.querySelectorAll(".field[data-field]")) {
      const input = box.querySelector("input, select");
      input.addEventListener("input", () => clearField(box));
    }
    document.body.dataset.state = "ready";
  });
})();

// ---------- the patient's molar: upload a mesh, draw root, cervical line and CR ----------
(() => {
  "use strict";
  const $ = (id) => document.getElementById(id);
  const NS = "http://www.w3.org/2000/svg";
  const VIEWS = [[0, 2, "mesial \u2192"], [1, 2, "buccal \u2192"], [0, 1, "occlusal view"]];

  function el(name, attrs, text) {
    const node = document.createElementNS(NS, name);
    for (const [k, v] of Object.entries(attrs)) node.setAttribute(k, v);
    if (text) node.textContent = text;
    return node;
  }

  function draw(record) {
    const svg = $("anatomy-svg");
    svg.replaceChildren();
    const pts = record.preview_tooth_mm;
    const cr = record.centre_of_resistance_tooth_mm;
    const span = Math.max(...pts.flat().map(Math.abs), 1);
    const s = 50 / span;
    VIEWS.forEach(([i, j, label], k) => {
      const cx = 55 + k * 110, cy = 60;
      const g = el("g", {});
      for (const p of pts) {
        g.appendChild(el("circle", { cx: cx + s * p[i], cy: cy - s * p[j], r: 0.9,
          fill: p[2] < 0 ? "#b5651d" : "#9aa5b1" }));
      }
      if (j === 2) {
        g.appendChild(el("line", { x1: cx - 52, x2: cx + 52, y1: cy, y2: cy, stroke: "#1f6feb",
          "stroke-dasharray": "3 2" }));
      }
      g.appendChild(el("circle", { cx: cx + s * cr[i], cy: cy - s * cr[j], r: 2.5, fill: "#d62728" }));
      g.appendChild(el("text", { x: cx - 50, y: 126, "font-size": 8 }, label));
      svg.appendChild(g);
    });
    const incl = record.crown_inclination_deg;
    $("anatomy-caption").textContent =
      `Root (brown) ${record.root_surface_area_mm2.toFixed(0)} mm\u00b2, ` +
      `${record.root_length_mm.toFixed(1)} mm long; cervical line (blue); CR (red) ` +
      `${record.cr_depth_below_cervical_line_mm.toFixed(1)} mm below it` +
      (incl === null ? "." : `; crown inclination ${incl.toFixed(1)}\u00b0.`) +
      (record.caveats.length ?
        ` Note: ${record.caveats.map((c) => c.message).join(" ")}` : "");
    $("anatomy-figure").hidden = false;
  }

  async function load() {
    const file = $("anatomy-file").files[0];
    if (!file) { $("anatomy-status").textContent = "Choose a mesh file first."; return; }
    const form = new FormData();
    form.append("file", file, file.name);
    form.append("options", JSON.stringify({ tooth: Number($("anatomy-tooth").value) }));
    const h = {};
    const key = $("api-key").value.trim();
    if (key) h.authorization = `Bearer ${key}`;
    $("anatomy-status").textContent = "Reading the tooth\u2026";
    const res = await fetch("/v1/anatomy", { method: "POST", headers: h, body: form });
    const body = await res.json().catch(() => null);
    if (!res.ok) {
      window.loopbendAnatomy = null;
      $("anatomy-status").textContent = (body && body.message) || `HTTP ${res.status}`;
      return;
    }
    window.loopbendAnatomy = body;
    $("anatomy-status").textContent = `Tooth ${body.tooth.fdi} loaded (${body.id}).`;
    draw(body);
  }

  document.addEventListener("DOMContentLoaded", () => {
    $("btn-anatomy").addEventListener("click", () => load().catch((e) => {
      $("anatomy-status").textContent = `Could not reach the service: ${e.message}`;
    }));
  });
})();
