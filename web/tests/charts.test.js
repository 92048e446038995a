// charts.test.js: the report's histogram bins and the trend's y-axis (the drawing itself
// needs a canvas; tests/web/test_report_cohort.py looks at it in Chromium).

import { test } from "node:test";
import assert from "node:assert/strict";

// charts.js imports Chart.js by its bare name, which node resolves from node_modules.
const { histogramBins, trendRange } = await import("../js/charts.js");

test("equal values: one bin with the value, not a width of 1 in raw units", () => {
  assert.deepEqual(histogramBins([22.8]).labels, ["22.8"]);
  assert.deepEqual(histogramBins([276000, 276000, 276000]), { labels: ["276000"], counts: [3], edges: [276000, 276000] });
  assert.deepEqual(histogramBins([0, 0], { integer: true }).labels, ["0"]);
});

test("round bin widths over the data, every value counted once", () => {
  const v = [72.3, 80, 88.1, 95.1, 95.1];
  const { labels, counts, edges } = histogramBins(v);
  assert.deepEqual(labels, ["70–75", "75–80", "80–85", "85–90", "90–95", "95–100"]);
  assert.deepEqual(counts, [1, 0, 1, 1, 0, 2]);
  assert.ok(edges[0] <= 72.3 && edges.at(-1) >= 95.1);
  for (const bins of [3, 5, 8, 12]) {
    for (const values of [[0.35, 1.15], [0, 0.2777], [0.3, 0.5, 1.1], [-4, 7, 1e-3], [1e-9, 3e-9]]) {
      const h = histogramBins(values, { bins });
      assert.ok(h.counts.length <= bins, `${values} in ${bins}: ${h.labels}`);
      assert.equal(h.counts.reduce((a, b) => a + b, 0), values.length);
      assert.equal(h.labels.length, h.counts.length);
      assert.ok(h.edges[0] <= Math.min(...values) && h.edges.at(-1) >= Math.max(...values));
    }
  }
  // a value on an inner edge goes to the bin above it, the top value into the last bin
  assert.deepEqual(histogramBins([0.3, 0.5, 1.1]).counts, [1, 0, 1, 0, 0, 0, 0, 1]);
});

test("integer counts: whole-number bins", () => {
  assert.deepEqual(histogramBins([0, 0, 1, 3], { integer: true }), {
    labels: ["0", "1", "2", "3"], counts: [2, 1, 0, 1], edges: [0, 1, 2, 3, 4],
  });
  const wide = histogramBins([0, 0, 1, 30], { integer: true });
  assert.equal(wide.labels[0], "0–4");
  assert.equal(wide.labels.at(-1), "30–34");
  assert.deepEqual(wide.counts, [3, 0, 0, 0, 0, 0, 1]);
});

test("trend of a fraction starts at 0 and takes in the band limits, one point too", () => {
  // void fraction 0 % in one attempt, passes up to 0.5 %, fails beyond 2 %
  const voids = trendRange([0], { limits: { pass_at: 0.005, repair_at: 0.02, higher_is_better: false }, factor: 100, unit: "%" });
  assert.equal(voids.min, 0);
  assert.ok(voids.suggestedMax > 2 && voids.suggestedMax < 3);
  // fill fraction 40 %: up to the pass limit (95 %), never past 100 %
  const fill = trendRange([40], { limits: { pass_at: 0.95, repair_at: 0.85 }, factor: 100, unit: "%" });
  assert.deepEqual(fill, { min: 0, suggestedMax: 100 });
  assert.deepEqual(trendRange([0], { unit: "%" }), { min: 0, suggestedMax: 1 });
  assert.deepEqual(trendRange([0, 0, 2], { unit: "count" }), { min: 0, suggestedMax: 2.2 });
  assert.equal(trendRange([130], { unit: "%" }).suggestedMax, 143); // over 100 % stays visible
});

test("trend of a value that can be negative: a range around it", () => {
  const r = trendRange([-2]);
  assert.ok(r.suggestedMin < -2 && r.suggestedMax > -2 && r.min === undefined);
  assert.deepEqual(trendRange([]), {});
  assert.deepEqual(trendRange([null, 3], { unit: "count" }), { min: 0, suggestedMax: 3.3000000000000003 });
});
