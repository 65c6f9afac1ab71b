// rotortune's time-series charts (uPlot): the method's Fig. 4 layout (setpoint against
// response, squared error below) and the motor duties with the idle and full lines, in the
// fixed colours of rotortune.core.plotting (setpoint black dashed, real blue, simulated orange).
"use strict";
window.rtCharts = (function () {
  function padTo(a, n) {
    if (a.length === n) return a;
    const out = new Array(n).fill(null);
    for (let i = 0; i < Math.min(a.length, n); i++) out[i] = a[i];
    return out;
  }
  function make(el, title, ylabel, series, width) {
    const opts = {
      title: title, width: width, height: 220, scales: { x: { time: false } },
      axes: [{ label: "time (s)" }, { label: ylabel }],
      series: [{ label: "t (s)" }].concat(series), legend: { live: false },
    };
    return new uPlot(opts, [[0]].concat(series.map(() => [null])), el);
  }
  function ghosts(colours, compare) {
    const g = [{ label: "starting gains", stroke: colours.ghost, width: 1, dash: [2, 2] }];
    if (compare) g.push({ label: compare, stroke: colours.compare, width: 1, dash: [8, 3] });
    return g;
  }
  function tracking(el, colours, unit, width, compare) {
    return make(el, "setpoint and response", unit, [
      { label: "setpoint", stroke: colours.setpoint, dash: [6, 4], width: 1.2 },
      { label: "simulated", stroke: colours.simulated, width: 1.5 },
    ].concat(ghosts(colours, compare)), width);
  }
  function error(el, colours, unit, width, compare) {
    return make(el, "squared error", unit + "\u00b2", [
      { label: "simulated", stroke: colours.simulated, width: 1.5 },
    ].concat(ghosts(colours, compare)), width);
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
    return make(el, "motor duties", "duty", s, width);
  }
  return { padTo: padTo, tracking: tracking, error: error, duties: duties };
})();
