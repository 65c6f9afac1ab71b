// rotortune's time-series charts (uPlot), one implementation for the live page (rotortune ui
// serves this file) and the HTML report (rotortune report inlines it): the method's Fig. 4
// layout (setpoint against response, squared error below) and the motor duties with the idle
// and full lines and where the mixer saturated, in the fixed colours of
// rotortune.core.plotting (setpoint black dashed, real blue, simulated orange). The data stay
// in SI (rad, m): an angle's axis is labelled in degrees, its ticks at whole degrees.
"use strict";
window.rtCharts = (function () {
  const DEG = 180 / Math.PI;
  // an axis in degrees (power 2: squared) over data in radians: about five ticks, each a
  // whole multiple of 1, 2 or 5 x 10^n degrees
  function degreeAxis(label, power) {
    const k = Math.pow(DEG, power);
    function splits(u, axisIdx, min, max) {
      const span = (max - min) * k;
      if (!(span > 0)) return [min];
      const raw = span / 5, p = Math.pow(10, Math.floor(Math.log10(raw))), m = raw / p;
      const step = (m <= 1 ? 1 : m <= 2 ? 2 : m <= 5 ? 5 : 10) * p;
      const out = [];
      for (let i = Math.ceil(min * k / step); i * step <= max * k; i++) out.push(i * step / k);
      return out;
    }
    return { label: label, splits: splits,
             values: (u, ticks) => ticks.map((v) => +(v * k).toPrecision(6)) };
  }
  function valueAxis(unit, power) {
    const sq = power === 2 ? "\u00b2" : "";
    if (unit === "rad") return degreeAxis("deg" + sq, power);
    if (unit === "rad/s") return degreeAxis(power === 2 ? "(deg/s)\u00b2" : "deg/s", power);
    if (unit === "m/s" && power === 2) return { label: "(m/s)\u00b2" };
    return { label: unit + sq };
  }
  function padTo(a, n) {
    if (a.length === n) return a;
    const out = new Array(n).fill(null);
    for (let i = 0; i < Math.min(a.length, n); i++) out[i] = a[i];
    return out;
  }
  function make(el, title, yaxis, series, width) {
    const opts = {
      title: title, width: width, height: 220, scales: { x: { time: false } },
      axes: [{ label: "time (s)" }, yaxis],
      series: [{ label: "t (s)" }].concat(series), legend: { live: false },
    };
    return new uPlot(opts, [[0]].concat(series.map(() => [null])), el);
  }
  // opts: ghost (label of the starting gains' trace), compare (label of other gains'),
  // sensed (the noisy signal the simulated controller saw, drawn first), axis (in the title)
  function ghosts(colours, opts) {
    const g = [];
    if (opts.ghost) g.push({ label: opts.ghost, stroke: colours.ghost, width: 1, dash: [2, 2] });
    if (opts.compare) g.push({ label: opts.compare, stroke: colours.compare, width: 1, dash: [8, 3] });
    return g;
  }
  function titled(opts, what) { return opts.axis ? opts.axis + ": " + what : what; }
  function tracking(el, colours, unit, width, opts) {
    opts = opts || {};
    const s = opts.sensed ? [{ label: "simulated sensor (with noise)", stroke: colours.sensed,
                               width: 0.7 }] : [];
    return make(el, titled(opts, "setpoint and response"), valueAxis(unit, 1), s.concat([
      { label: "setpoint", stroke: colours.setpoint, dash: [6, 4], width: 1.2 },
      { label: "simulated", stroke: colours.simulated, width: 1.5 },
    ], ghosts(colours, opts)), width);
  }
  function error(el, colours, unit, width, opts) {
    opts = opts || {};
    return make(el, titled(opts, "squared error"), valueAxis(unit, 2), [
      { label: "simulated", stroke: colours.simulated, width: 1.5 },
    ].concat(ghosts(colours, opts)), width);
  }
  function duties(el, nMotors, width) {
    const palette = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02",
                     "#a6761d", "#666666"];
    const s = [];
    for (let m = 0; m < nMotors; m++) s.push({ label: "motor " + (m + 1),
                                               stroke: palette[m % palette.length] });
    s.push({ label: "idle", stroke: "#888", dash: [4, 4] });
    s.push({ label: "full", stroke: "#888", dash: [4, 4] });
    s.push({ label: "saturated", stroke: "#c00", width: 3, paths: uPlot.paths.stepped({ align: 1 }) });
    return make(el, "motor duties", { label: "duty" }, s, width);
  }
  // the duties chart's data: time, each motor, the idle and full lines, saturation marks
  function dutyData(time, motors, saturated, idle, full) {
    const n = time.length;
    const line = (v) => (v === null || v === undefined ? new Array(n).fill(null)
                                                        : new Float64Array(n).fill(v));
    const sat = Array.from(saturated, (s) => (s > 0 ? 1.02 : null));
    return [time].concat(motors, [line(idle), line(full), sat]);
  }
  function sqError(setpoint, response) {
    return Array.from(response, (y, i) => (y === null || setpoint[i] === null ? null
                                           : (setpoint[i] - y) * (setpoint[i] - y)));
  }
  function div(parent, cls) {
    const d = document.createElement("div");
    if (cls) d.className = cls;
    parent.appendChild(d);
    return d;
  }
  // a recorded run (rotortune.report.charts.chart_data) drawn into el: per axis the
  // tracking chart with its squared error below, then the duties; the charts are kept in
  // rtCharts.drawn as {id, axis, kind, chart}
  const drawn = [];
  function report(el, d) {
    const full = Math.max(400, el.clientWidth || 1080);
    const w = d.axes.length > 1 ? Math.floor((full - 16) / 2) : full;
    const grid = div(el, "rt-axes");
    for (const a of d.axes) {
      const cell = div(grid, "rt-axis");
      const t = tracking(div(cell), d.colours, a.unit, w, { sensed: !!a.sensed, axis: a.axis });
      t.setData([d.time].concat(a.sensed ? [a.sensed] : [], [a.setpoint, a.response]));
      const e = error(div(cell), d.colours, a.unit, w, { axis: a.axis });
      e.setData([d.time, sqError(a.setpoint, a.response)]);
      drawn.push({ id: el.id, axis: a.axis, kind: "tracking", chart: t },
                 { id: el.id, axis: a.axis, kind: "error", chart: e });
    }
    if (d.duties && d.duties.length) {
      const u = duties(div(el), d.duties.length, full);
      u.setData(dutyData(d.time, d.duties, d.saturated, d.idle_duty, d.full_duty));
      drawn.push({ id: el.id, axis: null, kind: "duty", chart: u });
    }
  }
  // every chart of a report: <script type="application/json" class="rt-chart-data"
  // data-target="ID"> holds the data of the element ID
  function drawAll() {
    for (const s of document.querySelectorAll("script.rt-chart-data")) {
      report(document.getElementById(s.dataset.target), JSON.parse(s.textContent));
    }
  }
  return { padTo: padTo, tracking: tracking, error: error, duties: duties, dutyData: dutyData,
           sqError: sqError, report: report, drawAll: drawAll, drawn: drawn };
})();
