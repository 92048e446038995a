// charts.js: the report's plots on Chart.js: a score's trend over attempts with the
// pass/repair/fail bands shaded behind it, force over time of an attempt with the
// clinical range and event markers, and a histogram of a cohort's score values.

import { Chart, registerables } from "chart.js";

Chart.register(...registerables);

const BAND_COLORS = { pass: "rgba(46,158,91,0.13)", repair: "rgba(217,142,4,0.14)", fail: "rgba(200,55,45,0.12)" };

// Plugin: horizontal bands [{from, to, color}] behind the datasets (options.plugins.bands).
const bandsPlugin = {
  id: "bands",
  beforeDatasetsDraw(chart, _args, opts) {
    const bands = opts?.bands;
    const y = chart.scales.y, area = chart.chartArea;
    if (!bands || !y) return;
    const ctx = chart.ctx;
    ctx.save();
    for (const b of bands) {
      const top = y.getPixelForValue(Math.min(Math.max(b.to, y.min), y.max));
      const bottom = y.getPixelForValue(Math.min(Math.max(b.from, y.min), y.max));
      ctx.fillStyle = b.color;
      ctx.fillRect(area.left, Math.min(top, bottom), area.right - area.left, Math.abs(bottom - top));
    }
    ctx.restore();
  },
};

// Plugin: vertical lines at x values [{x, label, color}] (options.plugins.markers.markers).
const markersPlugin = {
  id: "markers",
  afterDatasetsDraw(chart, _args, opts) {
    const marks = opts?.markers;
    const x = chart.scales.x, area = chart.chartArea;
    if (!marks || !x) return;
    const ctx = chart.ctx;
    ctx.save();
    ctx.font = "10px system-ui";
    for (const m of marks) {
      const px = x.getPixelForValue(m.x);
      if (px < area.left || px > area.right) continue;
      ctx.strokeStyle = m.color ?? "#616e7c";
      ctx.setLineDash([3, 3]);
      ctx.beginPath(); ctx.moveTo(px, area.top); ctx.lineTo(px, area.bottom); ctx.stroke();
      ctx.fillStyle = m.color ?? "#616e7c";
      ctx.fillText(m.label ?? "", px + 2, area.top + 10);
    }
    ctx.restore();
  },
};
Chart.register(bandsPlugin, markersPlugin);

/** Bands for a score's limits over the y range [lo, hi] of the data. */
export function bandsFor(limits, lo, hi, factor = 1) {
  if (!limits) return [];
  const p = limits.pass_at * factor, r = limits.repair_at * factor;
  const span = Math.max(hi - lo, Math.abs(p - r), 1e-12);
  const min = Math.min(lo, p, r) - span, max = Math.max(hi, p, r) + span;
  return limits.higher_is_better
    ? [{ from: p, to: max, color: BAND_COLORS.pass }, { from: r, to: p, color: BAND_COLORS.repair },
      { from: min, to: r, color: BAND_COLORS.fail }]
    : [{ from: min, to: p, color: BAND_COLORS.pass }, { from: p, to: r, color: BAND_COLORS.repair },
      { from: r, to: max, color: BAND_COLORS.fail }];
}

const base = ({ plugins = {}, ...extra } = {}) => ({
  responsive: true, maintainAspectRatio: false, animation: false,
  ...extra,
  plugins: { legend: { display: false }, ...plugins },
});

/** Trend of one score over attempts: labels (attempt dates), values, limits for bands;
 * yRange (Chart.js y-scale options) defaults to trendRange(values). */
export function trendChart(canvas, { labels, values, bands, unit, yRange }) {
  return new Chart(canvas, {
    type: "line",
    data: { labels, datasets: [{ data: values, borderColor: "#2f6fde", backgroundColor: "#2f6fde", tension: 0, pointRadius: 4 }] },
    options: base({
      plugins: { bands: { bands }, tooltip: { callbacks: { label: (c) => `${c.parsed.y} ${unit}` } } },
      scales: { x: { offset: labels.length === 1 }, // one attempt: its point mid-plot, not on the axis
        y: { title: { display: !!unit, text: unit }, ...(unit === "count" ? { ticks: { precision: 0 } } : {}),
        ...(yRange ?? trendRange(values, { unit })) } },
    }),
  });
}

/** The y-axis of a score's trend (Chart.js scale options), in display units. Scores that
 * can't be negative (fractions, counts, volumes: every graded one) start at 0; the top
 * takes in the data and the band limits (`limits` scaled by `factor`, so one attempt's
 * point still shows where pass and fail are) with a little room, at most 100 for a
 * percentage that stays within it. Without this a single point gets Chart.js's value ± 1,
 * e.g. -1 % to 1 % for a void fraction of 0. */
export function trendRange(values, { limits = null, factor = 1, unit = "" } = {}) {
  const v = values.filter((x) => x !== null && Number.isFinite(x));
  if (!v.length) return {};
  const marks = limits ? [limits.pass_at * factor, limits.repair_at * factor].filter(Number.isFinite) : [];
  const lo = Math.min(...v, ...marks), hi = Math.max(...v, ...marks);
  if (Math.min(...v) >= 0) {
    let top = hi > 0 ? hi * 1.1 : 1;
    if (unit === "%" && Math.max(...v) <= 100) top = Math.min(top, 100);
    return { min: 0, suggestedMax: top };
  }
  const pad = hi > lo ? (hi - lo) * 0.1 : Math.abs(hi) * 0.1 || 1;
  return { suggestedMin: lo - pad, suggestedMax: hi + pad };
}

/** Force magnitude over time with the clinical range and the attempt's events. */
export function forceChart(canvas, { t, force, ghost = null, range = null, events = [] }) {
  const data = t.map((x, i) => ({ x, y: force[i] }));
  const datasets = [{ label: "this attempt", data, borderColor: "#c8372d", borderWidth: 1.2, pointRadius: 0 }];
  if (ghost) datasets.push({ label: "comparison", data: ghost.t.map((x, i) => ({ x, y: ghost.force[i] })),
    borderColor: "#4aa3c8", borderWidth: 1, pointRadius: 0, borderDash: [4, 3] });
  const bands = range ? [{ from: range.low, to: range.high, color: BAND_COLORS.pass },
    { from: range.excessive, to: range.excessive * 10, color: BAND_COLORS.fail }] : [];
  return new Chart(canvas, {
    type: "line",
    data: { datasets },
    options: base({
      parsing: false, normalized: true,
      plugins: { legend: { display: !!ghost }, bands: { bands }, decimation: { enabled: true, algorithm: "min-max" },
        markers: { markers: events.map((e) => ({ x: e.t, label: e.kind, color: e.kind === "cure" ? "#2f6fde" : "#616e7c" })) } },
      scales: { x: { type: "linear", title: { display: true, text: "s" } }, y: { title: { display: true, text: "N" }, beginAtZero: true } },
    }),
  });
}

// The first of 1, 2, 2.5, 5 (times a power of ten) not below x > 0.
function niceStep(x) {
  const p = 10 ** Math.floor(Math.log10(x));
  return p * ([1, 2, 2.5, 5, 10].find((m) => m * p >= x * (1 - 1e-9)) ?? 10);
}

// Decimals that show every multiple of a step (0.25 -> 2, 5 -> 0), at most 6.
function decimalsOf(step) {
  for (let d = 0; d < 6; d++) if (Math.abs(Math.round(step * 10 ** d) - step * 10 ** d) < 1e-6) return d;
  return 6;
}

/** Bins of a histogram: {labels, counts, edges} with a round width (1, 2, 2.5 or 5 times a
 * power of ten), at most `bins` of them; whole-number bins for integer counts; one bin
 * labelled with the value when every value is the same (no width to divide). */
export function histogramBins(values, { bins = 8, integer = false } = {}) {
  const v = values.filter(Number.isFinite);
  if (!v.length) return { labels: [], counts: [], edges: [] };
  const lo = Math.min(...v), hi = Math.max(...v);
  if (hi === lo) return { labels: [String(+lo.toPrecision(3))], counts: [v.length], edges: [lo, hi] };
  // k-th multiple of the step without float dust (3 * 0.1 is 0.30000000000000004)
  const at = (k, step) => Number((k * step).toPrecision(12));
  const layout = (step) => {
    const k0 = Math.floor(lo / step + 1e-9), start = at(k0, step);
    const n = integer ? Math.floor((hi - start) / step + 1e-9) + 1 // whole numbers [a, a+step-1]
      : Math.max(1, Math.ceil((hi - start) / step - 1e-9));
    return { k0, start, n };
  };
  const round = (x) => (integer ? Math.max(1, Math.ceil(x - 1e-9)) : x);
  let step = round(niceStep((hi - lo) / bins));
  let { k0, start, n } = layout(step);
  while (n > bins) { // a start below lo can need one bin more: take the next round width
    step = round(niceStep(step * 1.01));
    ({ k0, start, n } = layout(step));
  }
  const counts = new Array(n).fill(0);
  for (const x of v) counts[Math.min(n - 1, Math.max(0, Math.floor((x - start) / step + 1e-9)))]++;
  const edges = Array.from({ length: n + 1 }, (_, i) => at(k0 + i, step));
  const d = decimalsOf(step);
  const labels = counts.map((_, i) => {
    const a = edges[i], b = edges[i + 1];
    if (integer) return step === 1 ? String(Math.round(a)) : `${Math.round(a)}–${Math.round(b) - 1}`;
    return `${a.toFixed(d)}–${b.toFixed(d)}`;
  });
  return { labels, counts, edges };
}

/** Histogram of values (times `factor`, in `unit`) in at most `bins` round bins. */
export function histogramChart(canvas, { values, bins = 8, unit = "", factor = 1, integer = false }) {
  const { labels, counts } = histogramBins(values.map((x) => x * factor), { bins, integer });
  return new Chart(canvas, {
    type: "bar",
    data: { labels, datasets: [{ data: counts, backgroundColor: "#7fa7e6", categoryPercentage: 1, barPercentage: 0.95 }] },
    options: base({
      plugins: { tooltip: { callbacks: { title: (c) => `${c[0].label}${unit ? ` ${unit}` : ""}`, label: (c) => `${c.parsed.y} attempt${c.parsed.y === 1 ? "" : "s"}` } } },
      scales: { x: { title: { display: !!unit, text: unit } }, y: { beginAtZero: true, ticks: { precision: 0 }, title: { display: true, text: "attempts" } } },
    }),
  });
}
