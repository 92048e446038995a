// scores.test.js: reading Scores JSON items and formatting them for tables.

import { test } from "node:test";
import assert from "node:assert/strict";
import { scoreItems, overallBand, formatItem, display } from "../js/scores.js";

test("items of a Scores model, numbers of a plain dict", () => {
  const s = { overall: "repair", items: [{ name: "fill_fraction", value: 0.9, unit: "fraction", band: "repair" }] };
  assert.equal(scoreItems(s).length, 1);
  assert.equal(overallBand(s), "repair");
  assert.deepEqual(scoreItems({ fill: 80, note: "x" }).map((i) => i.name), ["fill"]);
  assert.deepEqual(scoreItems(null), []);
});

test("units: volumes in mm^3, counts as integers", () => {
  assert.equal(display({ unit: "m^3", value: 1e-9 }).unit, "mm³");
  assert.equal(formatItem({ unit: "m^3", value: 2e-9 }), "2.00 mm³");
  assert.equal(formatItem({ unit: "count", value: 2 }), "2");
});

test("fractions in % on one scale, above 100 % too", () => {
  assert.equal(formatItem({ unit: "1", value: 0.5 }), "50.0 %");
  // an overfill or overtime fraction past 1 is 120 %, not "1.20 1"
  assert.equal(formatItem({ unit: "1", value: 1.2 }), "120 %");
  assert.deepEqual(display({ unit: "1", value: 1.2 }), display({ unit: "1", value: 0.2 }));
  assert.equal(formatItem({ unit: "", value: 3.5 }), "3.50");
});
