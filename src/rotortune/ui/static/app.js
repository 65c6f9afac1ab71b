// The live tuning page: sliders by firmware name, one WebSocket, binary frames of float64
// arrays (rotortune.ui.server.encode_run), uPlot charts (charts.js, shared with the HTML
// report: rotortune/report/static/).
"use strict";
const rt = window.rt = { charts: null, seq: 0, lastSeq: -1, marginsSeq: -1, header: null, latencies: [],
                         sent: {}, init: null, errors: 0, parts: [] };
const $ = (id) => document.getElementById(id);
let charts = null, ws = null;

function message(text, kind) {
  const m = $("message");
  m.textContent = text;
  m.className = kind || "";
}

function send(obj) { ws.send(JSON.stringify(obj)); }

function change(name, value) {
  rt.seq += 1;
  rt.sent[rt.seq] = performance.now();
  send({ type: "set", name: name, value: value, seq: rt.seq });
}

function buildControls(init) {
  const box = $("controls");
  box.innerHTML = "";
  let loop = null;
  for (const c of init.controls) {
    if (c.loop !== loop) {
      loop = c.loop;
      const h = document.createElement("h2");
      h.textContent = loop + " ";
      const tune = document.createElement("button");
      tune.id = "tune-" + loop; tune.className = "tune"; tune.textContent = "auto-tune";
      tune.title = "tune this loop from the gains shown (rate, then angle), over the robust set";
      const which = loop;
      tune.addEventListener("click", () => {
        send({ type: "autotune", loop: which, budget: Number($("budget").value) });
        $("progress").textContent = `auto-tuning ${which}...`;
        setTuning(true);
      });
      h.appendChild(tune);
      box.appendChild(h);
    }
    const row = document.createElement("div");
    row.className = "row";
    row.id = "row-" + c.name;
    const label = document.createElement("label");
    label.textContent = c.name;
    label.title = `${c.minimum} .. ${c.maximum} ${c.unit || ""}`;
    const slider = document.createElement("input");
    slider.type = "range"; slider.id = "ctl-" + c.name;
    slider.min = c.minimum; slider.max = c.maximum;
    slider.step = (c.maximum - c.minimum) / 1000; slider.value = c.start;
    const num = document.createElement("input");
    num.type = "number"; num.id = "num-" + c.name; num.step = "any"; num.value = c.start;
    slider.addEventListener("input", () => {
      num.value = Number(slider.value); change(c.name, Number(slider.value));
    });
    num.addEventListener("change", () => {
      const v = Number(num.value);
      if (num.value.trim() === "" || !Number.isFinite(v)) { message(`${c.name}: not a number`, "error"); return; }
      slider.value = v; change(c.name, v);
    });
    row.append(label, slider, num);
    box.appendChild(row);
  }
}

function trackingCharts(init, width) {
  const unit = init.axis === "vertical" ? "m" : "rad";
  const opts = { ghost: "starting gains", compare: init.compare };
  $("title").textContent = `${init.vehicle}, ${init.structure}, ${init.scenario} (${init.plant} plant)`;
  return {
    response: rtCharts.tracking($("chart-response"), init.colours, unit, width, opts),
    error: rtCharts.error($("chart-error"), init.colours, unit, width, opts),
  };
}

function setupCharts(init) {
  const width = Math.max(500, window.innerWidth - $("controls").offsetWidth - 60);
  $("export").disabled = !init.can_export;
  const sel = $("scenario");
  sel.innerHTML = "";
  const names = init.scenarios.includes(init.scenario) ? init.scenarios : [init.scenario].concat(init.scenarios);
  for (const n of names) {
    const o = document.createElement("option");
    o.value = n; o.textContent = n; o.selected = n === init.scenario;
    sel.appendChild(o);
  }
  if (!init.stand) $("plant").querySelector("option[value=stand]").disabled = true;
  return Object.assign(trackingCharts(init, width), { duty: null, width: width });
}

function changeScenario() {
  rt.seq += 1;
  rt.sent[rt.seq] = performance.now();
  send({ type: "scenario", name: $("scenario").value, plant: $("plant").value, seq: rt.seq });
}
$("scenario").addEventListener("change", changeScenario);
$("plant").addEventListener("change", changeScenario);

function onRun(buf) {
  const tRecv = performance.now();
  const dv = new DataView(buf);
  const n = dv.getUint32(0, true);
  const header = JSON.parse(new TextDecoder().decode(new Uint8Array(buf, 4, n)));
  const a = {};
  let at = 4 + n;
  for (const [name, len] of header.arrays) { a[name] = new Float64Array(buf, at, len); at += 8 * len; }
  // the longest run's time axis (a diverged run stops early); the others padded with gaps
  let x = a.time;
  for (const t of [a.ghost_time, a.compare_time]) if (t && t.length > x.length) x = t;
  const N = x.length, P = rtCharts.padTo;
  const tracks = [x, P(a.setpoint, N), P(a.response, N), P(a.ghost_response, N)];
  const errors = [x, P(a.sq_error, N), P(a.ghost_sq_error, N)];
  if (a.compare_time) { tracks.push(P(a.compare_response, N)); errors.push(P(a.compare_sq_error, N)); }
  charts.response.setData(tracks);
  charts.error.setData(errors);
  const duties = header.arrays.filter(([k]) => k.startsWith("duty")).map(([k]) => a[k]);
  if (!charts.duty) charts.duty = rtCharts.duties($("chart-duty"), duties.length, charts.width);
  charts.duty.setData(rtCharts.dutyData(a.time, duties, a.saturated, rt.init.idle_duty,
                                        rt.init.full_duty));
  const v = $("verdict");
  const bad = !header.stable || !header.verdict.stable;
  let text = header.stable ? header.verdict.status : `UNSTABLE: diverged at ${header.diverged_at_s.toFixed(2)} s`;
  if (header.verdict.reasons.length) text += " (" + header.verdict.reasons.join("; ") + ")";
  text += header.ise === null ? "" : `; ISE ${header.ise.toPrecision(3)}`;
  if (header.saturated_fraction > 0) text += `; saturated ${(100 * header.saturated_fraction).toFixed(1)} % of the run`;
  v.textContent = text;
  v.className = bad ? "bad" : "ok";
  v.dataset.status = header.stable ? header.verdict.status : "unstable";
  rt.header = header;
  const t0 = rt.sent[header.seq];
  const tSet = performance.now();
  requestAnimationFrame(() => {
    rt.lastSeq = header.seq;
    if (t0 !== undefined) {
      const now = performance.now();
      rt.latencies.push(now - t0);
      rt.parts.push([tRecv - t0, tSet - tRecv, now - tSet]);  // to the page, set, painted
      delete rt.sent[header.seq];
    }
    for (const k of Object.keys(rt.sent)) if (Number(k) < header.seq) delete rt.sent[k]; // merged
  });
}

function fmt(x, digits) { return x === null || x === undefined ? "-" : (typeof x === "string" ? x : x.toFixed(digits)); }

function onMargins(msg) {
  const t = $("margins");
  const req = rt.init.required;
  let html = `<caption>margins at hover, worst over the battery and the robust set; pass: GM &ge; ${req.gain_margin_db} dB, PM &ge; ${req.phase_margin_deg} deg and the delay margin required</caption><tr><th>loop</th><th></th><th>GM (dB)</th><th>PM (deg)</th><th>delay margin (ms)</th><th>required delay (ms)</th><th></th></tr>`;
  for (const [loop, parts] of Object.entries(msg.loops)) {
    for (const part of ["inner", "outer"]) {
      const m = parts[part];
      const ok = m.ok && m.delay_ok !== false;
      const ms = (s) => (s === null || typeof s === "string" ? fmt(s) : (1000 * s).toFixed(1));
      html += `<tr data-loop="${loop}" data-part="${part}"><td>${loop}</td><td>${part}</td>` +
        `<td>${fmt(m.gain_margin_db, 1)}</td><td>${fmt(m.phase_margin_deg, 1)}</td>` +
        `<td>${ms(m.delay_margin_s)}</td><td>${ms(m.delay_margin_required_s)}</td>` +
        `<td class="${ok ? "pass" : "fail"}">${ok ? "pass" : "FAIL"}</td></tr>`;
    }
  }
  t.innerHTML = html;
  rt.marginsSeq = msg.seq;
  rt.margins = msg.loops;
}

function onText(msg) {
  if (msg.type === "init") {
    rt.init = msg; buildControls(msg); charts = rt.charts = setupCharts(msg);
  } else if (msg.type === "margins") onMargins(msg);
  else if (msg.type === "error") {
    rt.errors += 1;
    message(msg.message, "error");
    if (msg.name && msg.value !== null) {
      $("ctl-" + msg.name).value = msg.value; $("num-" + msg.name).value = msg.value;
    }
  } else if (msg.type === "scenario") {
    Object.assign(rt.init, { scenario: msg.scenario, plant: msg.plant, axis: msg.axis });
    charts.response.destroy(); charts.error.destroy();
    Object.assign(charts, trackingCharts(rt.init, charts.width));
    rt.scenario = msg;
  } else if (msg.type === "progress") {
    const cost = msg.cost === null ? "inf" : msg.cost.toPrecision(4);
    $("progress").textContent = `auto-tuning ${msg.loop}: ${msg.stage}, generation ${msg.generation} of ${msg.budget}, best cost ${cost}`;
    rt.progress = msg;
  } else if (msg.type === "tuned") {
    setTuning(false);
    rt.tuned = msg;
    if (msg.cancelled) { $("progress").textContent = `auto-tune of ${msg.loop} cancelled: the gains are as they were`; return; }
    for (const [name, v] of Object.entries(msg.values)) {
      $("ctl-" + name).value = v; $("num-" + name).value = Number(v.toPrecision(6));
    }
    $("progress").textContent = `${msg.loop} auto-tuned in ${msg.seconds.toFixed(1)} s` +
      (msg.notes.length ? ": " + msg.notes.join("; ") : "");
  } else if (msg.type === "saved") message(`gains file written: ${msg.path}`, "info");
  else if (msg.type === "exported") message(`parameter file written: ${msg.path} (gains: ${msg.gains})`, "info");
}

function connect() {
  ws = new WebSocket(`ws://${location.host}/ws`);
  ws.binaryType = "arraybuffer";
  ws.onmessage = (ev) => (typeof ev.data === "string" ? onText(JSON.parse(ev.data)) : onRun(ev.data));
  ws.onclose = () => message("disconnected from the rotortune server", "error");
}

$("reset").addEventListener("click", () => {
  rt.seq += 1; send({ type: "reset", seq: rt.seq });
  for (const c of rt.init.controls) { $("ctl-" + c.name).value = c.start; $("num-" + c.name).value = c.start; }
  message("");
});
function setTuning(on) {
  rt.tuning = on;
  $("cancel").disabled = !on;
  for (const b of document.querySelectorAll("button.tune")) b.disabled = on;
}
$("cancel").addEventListener("click", () => send({ type: "cancel" }));
$("save").addEventListener("click", () => send({ type: "save" }));
$("export").addEventListener("click", () => send({ type: "export" }));
connect();
