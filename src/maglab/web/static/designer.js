// The designer page: parameter controls, one coalesced request at a time to /api/evaluate, and the redraw.
// Every control has data-param="NAME"; every metric cell data-metric="NAME" with its SI value in data-value.
"use strict";

const TOKEN = document.body.dataset.token;
const $ = sel => document.querySelector(sel);
const $$ = sel => Array.from(document.querySelectorAll(sel));
const SLIDER_STEPS = 1000;

// Shown metrics: key (analyze --json names), label, display scale and unit.
const METRICS = [
  ["settling_time_s", "settling time (band)", 1e3, "ms"], ["overshoot_pct", "overshoot", 1, "%"],
  ["rise_time_s", "rise time 10-90 %", 1e3, "ms"], ["peak_time_s", "peak time", 1e3, "ms"],
  ["final_value", "final value y(inf)", 1, ""], ["phase_margin_deg", "phase margin", 1, "deg"],
  ["gain_margin_db", "gain margin (nearest 0 dB)", 1, "dB"], ["w_c_rad_s", "crossover w_c", 1, "rad/s"],
  ["delay_margin_s", "delay margin", 1e3, "ms"], ["Ms_db", "Ms", 1, "dB"], ["Mt_db", "Mt", 1, "dB"],
  ["hinf", "Cmax = ||C||inf", 1, "V/m"], ["control_peak_V", "peak |u| for the step", 1, "V"],
  ["sampled_settling_time_s", "sampled: settling time", 1e3, "ms"], ["sampled_overshoot_pct", "sampled: overshoot", 1, "%"],
  ["sampled_phase_margin_deg", "sampled: phase margin", 1, "deg"], ["sampled_Ms_db", "sampled: Ms", 1, "dB"],
  ["sampled_max_pole_magnitude", "sampled: max |pole z|", 1, ""],
  ["marker_w_rad_s", "marker w", 1, "rad/s"], ["S_abs", "|S(jw)| at the marker", 1, ""], ["T_abs", "|T(jw)| at the marker", 1, ""],
];
const LOOP_PARAMS = [
  {name: "z0_m", label: "gap z0 (m)", minimum: 0.001, maximum: 0.02, log: false, target: "#gap-row"},
  {name: "period_s", label: "sample period T (s)", minimum: 1e-4, maximum: 0.05, log: true},
  {name: "delay_samples", label: "delay (samples)", minimum: 0, maximum: 5, log: false, integer: true, default: 0},
  {name: "band", label: "settling band (fraction)", minimum: 0.005, maximum: 0.2, log: true},
  {name: "step_m", label: "reference step for u (m)", minimum: 1e-5, maximum: 0.005, log: true, default: 0.001},
  {name: "marker_w_rad_s", label: "marker frequency w (rad/s)", minimum: 0.1, maximum: 1e5, log: true, default: 70},
];

const state = {session: null, inFlight: false, dirty: false, changeTime: null, last: null, nyquistMap: null,
               latencies: [], serverTimes: [], serverCpu: [], updates: 0, errors: 0};
window.maglabDesigner = state;

async function api(method, path, body) {
  const response = await fetch(path, {method, headers: {"Content-Type": "application/json", "X-Maglab-Token": TOKEN},
                                      body: body === undefined ? undefined : JSON.stringify(body)});
  const header = response.headers.get("Server-Timing") || "";
  const timing = header.match(/app;dur=([0-9.]+)/), cpu = header.match(/cpu;dur=([0-9.]+)/);
  if (timing && path === "/api/evaluate") { state.serverTimes.push(+timing[1]); state.serverCpu.push(cpu ? +cpu[1] : null); }
  const data = unpack(await response.json());
  if (!response.ok) { const e = new Error(data.error); e.field = data.field || "request"; throw e; }
  return data;
}

// Float arrays come packed ({"f64": base64 of little-endian float64}, the request's arrays: "base64"): decoded into
// plain arrays with null for non-finite values, as the unpacked JSON has them.
function unpack(v) {
  if (Array.isArray(v)) return v.map(unpack);
  if (v === null || typeof v !== "object") return v;
  if (typeof v.f64 === "string" && Object.keys(v).length === 1) {
    const bin = atob(v.f64), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    const f = new Float64Array(bytes.buffer), out = new Array(f.length);
    for (let i = 0; i < f.length; i++) out[i] = isFinite(f[i]) ? f[i] : null;
    return out;
  }
  for (const k of Object.keys(v)) v[k] = unpack(v[k]);
  return v;
}

// --- controls ---------------------------------------------------------------------------------------------------
function toSlider(p, v) {
  if (v === null || v === "" || !isFinite(v)) return 0;
  const f = p.log ? Math.log(v / p.minimum) / Math.log(p.maximum / p.minimum) : (v - p.minimum) / (p.maximum - p.minimum);
  return Math.round(Math.min(1, Math.max(0, f)) * SLIDER_STEPS);
}
function fromSlider(p, pos) {
  const f = pos / SLIDER_STEPS;
  const v = p.log ? p.minimum * Math.pow(p.maximum / p.minimum, f) : p.minimum + f * (p.maximum - p.minimum);
  return p.integer ? Math.round(v) : +v.toPrecision(5);
}

function paramRow(p, value, container) {
  const row = document.createElement("div");
  row.className = "param"; row.dataset.paramRow = p.name;
  row.innerHTML = `<label>${p.label}</label>` +
    (p.optional ? `<input type="checkbox" data-enable="${p.name}" ${value !== null ? "checked" : ""}>` : "") +
    `<input type="range" min="0" max="${SLIDER_STEPS}" data-param="${p.name}" data-role="slider">` +
    `<input type="number" step="any" data-param="${p.name}" data-role="number">` +
    (p.name === "ks" ? `<div class="ks-range" data-ks-range="[]"></div>` : "") +
    `<div class="error" data-error-for="${p.name}"></div>`;
  container.appendChild(row);
  const slider = row.querySelector("[data-role=slider]"), box = row.querySelector("[data-role=number]");
  const enable = row.querySelector("[data-enable]");
  const initial = value !== null ? value : fromSlider(p, SLIDER_STEPS / 2);
  box.value = initial; slider.value = toSlider(p, initial);
  const setEnabled = () => { if (enable) { slider.disabled = box.disabled = !enable.checked; } };
  setEnabled();
  slider.addEventListener("input", () => { box.value = fromSlider(p, +slider.value); schedule(); });
  box.addEventListener("input", () => { slider.value = toSlider(p, parseFloat(box.value)); schedule(); });
  if (enable) enable.addEventListener("change", () => { setEnabled(); schedule(); });
  row.param = p;
}

// Specification limits (Specs' names; null = no limit), checked on the sampled loop by the server.
const SPECS = [
  ["settling_time_s", "settling time <= (s)"], ["overshoot_pct", "overshoot <= (%)"],
  ["pm_min_deg", "phase margin >= (deg)"], ["gm_min_db", "gain margins >= (dB from 0 dB)"],
  ["ms_max_db", "Ms <= (dB)"], ["cmax_db", "Cmax = ||C||inf <= (dB)"],
  ["peak_voltage_per_mm_V", "peak |u| for 1 mm <= (V)"], ["steady_state_error", "static error <= (fraction)"],
];
function buildSpecControls() {
  const table = $("#specs"); table.innerHTML = "";
  for (const [name, label] of SPECS) {
    const limit = state.session.specs[name];
    const tr = table.insertRow(); tr.dataset.specRow = name;
    tr.innerHTML = `<td><input type="checkbox" data-enable-spec="${name}" ${limit !== null ? "checked" : ""}></td>` +
      `<td>${label}</td><td><input type="number" step="any" data-spec="${name}" value="${limit === null ? "" : limit}"></td>` +
      `<td data-spec-check="${name}" data-pass=""></td>` +
      `<td class="error" data-error-for="specs.${name}"></td>`;
    const enable = tr.querySelector("[data-enable-spec]"), box = tr.querySelector("[data-spec]");
    box.disabled = !enable.checked;
    enable.addEventListener("change", () => { box.disabled = !enable.checked; schedule(); });
    box.addEventListener("input", schedule);
  }
}
function collectSpecs() {
  const out = {};
  for (const [name] of SPECS) {
    const enable = $(`[data-enable-spec="${name}"]`), box = $(`[data-spec="${name}"]`);
    out[name] = enable.checked ? numberOrText(box.value) : null;
  }
  return out;
}
function renderSpecs(r) {
  for (const [name] of SPECS) {
    const cell = $(`[data-spec-check="${name}"]`), check = r.specs.find(c => c.name === name);
    cell.className = check === undefined ? "" : (check.pass ? "pass" : "fail");
    cell.dataset.pass = check === undefined ? "" : String(check.pass);
    cell.dataset.value = check === undefined || check.value === null ? "" : String(check.value);
    cell.textContent = check === undefined ? "no limit" :
      `${check.value === null ? "undefined" : +(+check.value).toPrecision(4)} ${check.pass ? "pass" : "FAIL"}`;
  }
  const unstable = r.specs.find(c => c.name === "stable");
  $("#spec-stability").textContent = unstable ? "the sampled loop is unstable: every specification fails" : "";
}

function buildFamilyControls() {
  const family = state.session.families.find(f => f.name === $("[data-param=family]").value);
  const box = $("#params"); box.innerHTML = "";
  for (const p of family.parameters) paramRow(p, p.default, box);
}

function numberOrText(text) {
  const v = Number(text);
  return text.trim() !== "" && isFinite(v) ? v : text;
}

function collect() {
  const req = {family: $("[data-param=family]").value, params: {}, arrays: "base64"};
  for (const row of $$("#params .param")) {
    const enable = row.querySelector("[data-enable]");
    req.params[row.param.name] = enable && !enable.checked ? null : numberOrText(row.querySelector("[data-role=number]").value);
  }
  const rig = $("input[name=plant_kind]:checked").value === "rig";
  req.plant = rig ? {rig: $("[data-param=rig]").value, z0_m: numberOrText($("[data-role=number][data-param=z0_m]").value)}
                  : {expression: $("[data-param=plant_expression]").value};
  for (const p of LOOP_PARAMS) if (p.name !== "z0_m") req[p.name] = numberOrText($(`[data-role=number][data-param=${p.name}]`).value);
  req.specs = collectSpecs();
  return req;
}

// --- coalesced updates: one request in flight; changes meanwhile are merged into the next one ---------------------
function schedule() {
  if (state.changeTime === null) state.changeTime = performance.now();
  state.dirty = true;
  if (!state.inFlight) send();
}

async function send() {
  state.dirty = false; state.inFlight = true;
  const started = state.changeTime; state.changeTime = null;
  $("#status").dataset.status = "busy"; $("#status").textContent = "updating";
  try {
    const result = await api("POST", "/api/evaluate", collect());
    clearErrors();
    state.last = result;
    render(result);
    $("#status").dataset.status = "ok"; $("#status").textContent = "up to date";
  } catch (error) {
    showError(error); state.errors++;
  }
  state.latencies.push(performance.now() - started);
  state.updates++;
  state.inFlight = false;
  if (state.dirty) send();
}

function clearErrors() {
  for (const e of $$("[data-error-for]")) e.textContent = "";
  for (const e of $$(".invalid")) e.classList.remove("invalid");
}
function showError(error) {
  clearErrors();
  const box = $(`[data-error-for="${error.field}"]`) || $("#global-error");
  box.textContent = error.message;
  for (const input of $$(`[data-param="${error.field}"]`)) input.classList.add("invalid");
  if (error.field.startsWith("specs.")) for (const input of $$(`[data-spec="${error.field.slice(6)}"]`)) input.classList.add("invalid");
  $("#status").dataset.status = "error"; $("#status").textContent = "error";
}

// --- rendering ----------------------------------------------------------------------------------------------------
function show(cell, key, value, scale, unit) {
  cell.dataset.metric = key;
  cell.dataset.value = value === null || value === undefined ? "" : String(value);
  cell.textContent = value === null || value === undefined ? "none" : `${+(value * scale).toPrecision(4)} ${unit}`;
}

function render(r) {
  const table = $("#metrics"); table.innerHTML = "";
  for (const [key, label, scale, unit] of METRICS) {
    const tr = table.insertRow(); tr.insertCell().textContent = label; show(tr.insertCell(), key, r.metrics[key], scale, unit);
  }
  renderSpecs(r);
  const bar = $(".ks-range");
  if (bar && r.ks_range) {
    const p = $("[data-param-row=ks]").param;
    bar.dataset.ksRange = JSON.stringify(r.ks_range); bar.innerHTML = "";
    for (const [lo, hi] of r.ks_range) {
      const a = toSlider(p, Math.max(lo, p.minimum)) / SLIDER_STEPS, b = hi === null ? 1 : toSlider(p, Math.min(hi, p.maximum)) / SLIDER_STEPS;
      const span = document.createElement("span"); span.style.left = `${100 * a}%`; span.style.width = `${100 * (b - a)}%`;
      bar.appendChild(span);
    }
  }
  $("#notes").innerHTML = [...r.notes, r.sampled.sampling && !r.sampled.sampling.ok ? "sampling rule broken at this period (Ts < 2 pi/(5 w_max))" : null]
    .filter(Boolean).map(n => `<li>${n.replace(/</g, "&lt;")}</li>`).join("");
  drawNyquist(r); drawBode(r); drawSteps(r);
}

function drawNyquist(r) {
  const f = r.frequency, m = r.marker;
  const im = f.nyquist.im, mirror = im.map(v => v === null ? null : -v);
  state.nyquistMap = Plots.draw($("#nyquist"), {
    xlim: [-3, 1], ylim: [-2, 2],
    series: [{x: f.nyquist.re, y: im, color: "#1f5fbf", label: "J(jw), w > 0"},
             {x: f.nyquist.re, y: mirror, color: "#9bb6e0", dash: [4, 3]}],
    extras: (ctx, X, Y) => {
      const circle = (c, color) => { if (!c) return; ctx.strokeStyle = color; ctx.beginPath();
        ctx.ellipse(X(c.center_re), Y(0), Math.abs(X(c.center_re + c.radius) - X(c.center_re)),
                    Math.abs(Y(c.radius) - Y(0)), 0, 0, 2 * Math.PI); ctx.stroke(); };
      circle(r.circles.Ms, "#d33"); circle(r.circles.Mt, "#3a3");
      const lim = r.spec_limits;
      ctx.setLineDash([5, 4]);
      if (lim.ms_max_db !== null)   // the spec's Ms circle: J must stay outside it
        circle({center_re: -1, radius: Math.pow(10, -lim.ms_max_db / 20)}, specColor("ms_max_db", r));
      if (lim.pm_min_deg !== null) {   // the unit circle and the rays at -180 + PM: the crossover must lie beyond them
        circle({center_re: 0, radius: 1}, "#bbb");
        const a = Math.PI * (lim.pm_min_deg / 180 - 1);
        ctx.strokeStyle = specColor("pm_min_deg", r); ctx.lineWidth = 1.5;
        for (const sgn of [1, -1]) { ctx.beginPath(); ctx.moveTo(X(0), Y(0)); ctx.lineTo(X(Math.cos(a)), Y(sgn * Math.sin(a))); ctx.stroke(); }
      }
      ctx.setLineDash([]);
      if (lim.gm_min_db !== null) {   // real-axis crossings must stay outside [-10^(GM/20), -10^(-GM/20)]
        ctx.strokeStyle = specColor("gm_min_db", r); ctx.lineWidth = 4; ctx.beginPath();
        ctx.moveTo(X(-Math.pow(10, lim.gm_min_db / 20)), Y(0)); ctx.lineTo(X(-Math.pow(10, -lim.gm_min_db / 20)), Y(0)); ctx.stroke();
        ctx.lineWidth = 1;
      }
      ctx.fillStyle = "#000"; ctx.fillRect(X(-1) - 3, Y(0) - 3, 6, 6);
      const arrow = (x0, y0, x1, y1, color) => { ctx.strokeStyle = color; ctx.lineWidth = 2; ctx.beginPath();
        ctx.moveTo(X(x0), Y(y0)); ctx.lineTo(X(x1), Y(y1)); ctx.stroke(); };
      arrow(-1, 0, m.J.re, m.J.im, "#d33");   // 1 + J: its length is 1/|S|
      arrow(0, 0, m.J.re, m.J.im, "#3a3");    // J: |T| = |J|/|1 + J|
      ctx.fillStyle = "#000"; ctx.beginPath(); ctx.arc(X(m.J.re), Y(m.J.im), 5, 0, 2 * Math.PI); ctx.fill();
      ctx.fillText(`w = ${+m.w_rad_s.toPrecision(4)} rad/s  |S| = ${m.S_abs.toPrecision(4)}  |T| = ${m.T_abs.toPrecision(4)}`, 60, 20);
    }});
}

function drawBode(r) {
  const f = r.frequency, w = f.w_rad_s, b = f.bode;
  const colors = {J: "#1f5fbf", C: "#999", S: "#d33", T: "#3a3"};
  const series = Object.keys(colors).map(k => ({x: w, y: b[k].mag_db, color: colors[k], label: k}));
  const cmax = r.spec_limits.cmax_db, ms = r.spec_limits.ms_max_db;   // limits on |C| and |S|
  if (cmax !== null) series.push({x: [w[0], w[w.length - 1]], y: [cmax, cmax], color: specColor("cmax_db", r), dash: [6, 3], label: "Cmax limit"});
  if (ms !== null) series.push({x: [w[0], w[w.length - 1]], y: [ms, ms], color: specColor("ms_max_db", r), dash: [2, 3], label: "Ms limit"});
  Plots.draw($("#bode-mag"), {xlog: true, series});
  Plots.draw($("#bode-phase"), {xlog: true, series: Object.keys(colors).map(k => ({x: w, y: b[k].phase_deg, color: colors[k], label: k}))});
}

function drawSteps(r) {
  const s = r.step, fin = r.analysis.step.final_value, band = r.analysis.step.settling_band;
  const series = [{x: s.t_s, y: s.y, color: "#1f5fbf", label: "continuous"}];
  (state.stored || []).slice(-DRAWN_STORED).forEach((d, i) =>
    series.push({x: d.step.t_s, y: d.step.y, color: STORED_COLORS[i], dash: [2, 2], label: `stored: ${d.name}`}));
  if (s.sampled) series.push({x: s.sampled.t_s, y: s.sampled.y, color: "#d80", step: true, dots: true, label: "sampled"});
  if (fin !== null) for (const k of [1 - band, 1 + band])
    series.push({x: [s.t_s[0], s.t_s[s.t_s.length - 1]], y: [fin * k, fin * k], color: "#aaa", dash: [3, 3]});
  const spec = r.spec_limits, t = s.t_s, end = t[t.length - 1];
  if (spec.overshoot_pct !== null && fin !== null) series.push({x: [t[0], end], y: Array(2).fill(fin * (1 + spec.overshoot_pct / 100)),
    color: specColor("overshoot_pct", r), dash: [6, 3], label: "overshoot limit"});
  const yTop = Math.max(...s.y.filter(v => v !== null)), yLow = Math.min(0, ...s.y.filter(v => v !== null));
  if (spec.settling_time_s !== null && spec.settling_time_s <= end) series.push({x: [spec.settling_time_s, spec.settling_time_s],
    y: [yLow, yTop], color: specColor("settling_time_s", r), dash: [6, 3], label: "settling limit"});
  Plots.draw($("#step"), {series});
  const control = [{x: s.control_t_s, y: s.control_V, color: "#7a3", label: `u (V), step ${s.step_m} m`}];
  if (s.sampled) control.push({x: s.sampled.t_s, y: s.sampled.control_V, color: "#d80", step: true, label: "sampled u(kT)"});
  Plots.draw($("#control"), {series: control});
}

// Spec overlays: green when the limit is met on the sampled loop, red when not, grey when not checked.
function specColor(name, r) {
  const check = r.specs.find(c => c.name === name);
  return check === undefined ? "#999" : (check.pass ? "#2a2" : "#d22");
}

// --- Nyquist marker drag: the nearest locus point sets the marker frequency ---------------------------------------
function nyquistPick(event) {
  if (!state.last || !state.nyquistMap) return;
  const rect = event.target.getBoundingClientRect(), px = event.clientX - rect.left, py = event.clientY - rect.top;
  const f = state.last.frequency, {X, Y} = state.nyquistMap;
  let best = -1, dist = Infinity;
  for (let i = 0; i < f.w_rad_s.length; i++) {
    const dx = X(f.nyquist.re[i]) - px, dy = Y(f.nyquist.im[i]) - py, d = dx * dx + dy * dy;
    if (d < dist) { dist = d; best = i; }
  }
  if (best < 0) return;
  const w = +f.w_rad_s[best].toPrecision(6);
  $("[data-role=number][data-param=marker_w_rad_s]").value = w;
  $("[data-role=slider][data-param=marker_w_rad_s]").value = toSlider(LOOP_PARAMS[LOOP_PARAMS.length - 1], w);
  schedule();
}

// --- twin, store/compare, export -----------------------------------------------------------------------------------
async function runTwin() {
  $("#status").textContent = "running the twin";
  try {
    const t = await api("POST", "/api/twin", collect());
    clearErrors();
    const series = [{x: t.series.time_s, y: t.series.gap_m, color: "#1f5fbf", label: "twin gap"},
                    {x: t.series.time_s, y: t.series.reference_m, color: "#aaa", dash: [3, 3], label: "reference"}];
    if (t.linear) series.push({x: t.linear.time_s, y: t.linear.gap_m, color: "#d80", step: true, label: "sampled linear"});
    Plots.draw($("#twin-plot"), {series});
    const control = [{x: t.series.time_s, y: t.series.control_V, color: "#1f5fbf", step: true, label: "twin u (V)"}];
    if (t.linear) control.push({x: t.linear.time_s, y: t.linear.control_V, color: "#d80", step: true, label: "sampled linear u"});
    Plots.draw($("#twin-control"), {series: control});
    const table = $("#twin-metrics"); table.innerHTML = "";
    for (const [key, label, scale, unit] of [["settling_time_2pct_s", "twin settling (2 %)", 1e3, "ms"],
        ["overshoot_pct", "twin overshoot", 1, "%"], ["peak_control_V", "twin peak control", 1, "V"],
        ["driver_saturation_s", "driver saturated for", 1e3, "ms"]]) {
      const tr = table.insertRow(); tr.insertCell().textContent = label; show(tr.insertCell(), "twin_" + key, t.metrics[key], scale, unit);
    }
    $("#status").textContent = t.metrics.levitated ? "twin: levitated" : "twin: the ball was lost";
  } catch (error) { showError(error); }
}

// Tune: start the library's search from the current point, poll its progress, then load the result as parameters.
async function tune() {
  const progress = $("#tune-progress");
  try {
    let job = await api("POST", "/api/tune", collect()); clearErrors();
    progress.dataset.tune = "running";
    while (!job.done) {
      progress.textContent = job.message;
      await new Promise(resolve => setTimeout(resolve, 300));
      job = await api("POST", "/api/tune/status", {job: job.id});
    }
    if (job.error) { progress.dataset.tune = "error"; progress.textContent = job.error; return; }
    for (const row of $$("#params .param")) {
      const value = job.result.params[row.param.name], enable = row.querySelector("[data-enable]");
      if (value === undefined) continue;
      if (enable) { enable.checked = value !== null; enable.dispatchEvent(new Event("change")); }
      if (value === null) continue;
      row.querySelector("[data-role=number]").value = +(+value).toPrecision(6);
      row.querySelector("[data-role=slider]").value = toSlider(row.param, value);
    }
    progress.dataset.tune = "done";
    progress.textContent = `${job.result.meets_specs ? "meets the specs (sampled loop)" : "closest: violates " + job.result.violations.join(", ")}; ` +
                           `${job.result.evaluated} candidates searched`;
    schedule();
  } catch (error) { progress.dataset.tune = "error"; showError(error); }
}

const COMPARE = [["settling_time_s", 1e3, "ms"], ["overshoot_pct", 1, "%"], ["phase_margin_deg", 1, "deg"],
                 ["Ms_db", 1, "dB"], ["hinf", 1, "V/m"], ["sampled_settling_time_s", 1e3, "ms"], ["sampled_overshoot_pct", 1, "%"]];
const STORED_COLORS = ["#8a5", "#a5a", "#5aa", "#aa5", "#777"];
const DRAWN_STORED = 5;   // the last stored designs' steps drawn beside the current one
function renderCompare(designs) {
  state.stored = designs;
  if (state.last) drawSteps(state.last);
  const table = $("#compare"); table.innerHTML = "";
  const head = table.insertRow(); head.insertCell().textContent = "metric";
  designs.forEach((d, i) => { const c = head.insertCell(); c.textContent = d.name; c.dataset.designIndex = i; });
  for (const [key, scale, unit] of COMPARE) {
    const tr = table.insertRow(); tr.insertCell().textContent = key;
    designs.forEach((d, i) => { const c = tr.insertCell(); show(c, key, d.metrics[key], scale, unit); c.dataset.designIndex = i; });
  }
}
async function store() {
  try {
    const req = collect(); req.name = $("[data-param=name]").value || null;
    renderCompare((await api("POST", "/api/designs", req)).designs); clearErrors();
  } catch (error) { showError(error); }
}
async function exportDesign() {
  try {
    const req = collect(); req.format = $("[data-param=format]").value;
    const out = await api("POST", "/api/export", req); clearErrors();
    const box = $("#export-files"); box.innerHTML = "";
    for (const [name, text] of Object.entries(out.files)) {
      const link = document.createElement("a");
      link.href = URL.createObjectURL(new Blob([text], {type: "text/plain"})); link.download = name; link.textContent = name;
      const pre = document.createElement("pre"); pre.dataset.exportFile = name; pre.textContent = text;
      box.append(link, pre);
    }
  } catch (error) { showError(error); }
}

// --- start ----------------------------------------------------------------------------------------------------------
async function start() {
  const s = state.session = await api("GET", "/api/session");
  $("[data-param=rig]").innerHTML = s.rigs.map(n => `<option>${n}</option>`).join("");
  $("[data-param=family]").innerHTML = s.families.map(f => `<option value="${f.name}">${f.label}</option>`).join("");
  $("[data-param=format]").innerHTML = s.export_formats.map(f => `<option>${f}</option>`).join("");
  const defaults = {z0_m: s.z0_m, period_s: s.period_s, band: s.specs.settling_band};
  for (const p of LOOP_PARAMS) paramRow(p, defaults[p.name] ?? p.default, $(p.target || "#loop-params"));
  buildFamilyControls();
  buildSpecControls();
  $("[data-param=family]").addEventListener("change", () => { buildFamilyControls(); schedule(); });
  for (const e of $$("input[name=plant_kind], [data-param=rig]")) e.addEventListener("change", schedule);
  $("[data-param=plant_expression]").addEventListener("change", schedule);
  const canvas = $("#nyquist");
  let dragging = false;
  canvas.addEventListener("mousedown", e => { dragging = true; nyquistPick(e); });
  canvas.addEventListener("mousemove", e => { if (dragging) nyquistPick(e); });
  window.addEventListener("mouseup", () => { dragging = false; });
  $("#store").addEventListener("click", store);
  $("#twin").addEventListener("click", runTwin);
  $("#tune").addEventListener("click", tune);
  $("#export").addEventListener("click", exportDesign);
  renderCompare((await api("GET", "/api/designs")).designs);
  schedule();
}
start().catch(showError);
