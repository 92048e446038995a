// The force band of the gauge and the report's force plot (web/js/clinical.js).
import { test } from "node:test";
import assert from "node:assert/strict";
import { bandText, forceRange } from "../js/clinical.js";

const composite = { name: "class1_molar", material: "conventional_composite" };

test("the scene's own band wins, its top the excessive limit the worker scores", () => {
  // 0.2-0.9 MPa (Rosentritt 2014) on a 1.59 mm^2 condenser face
  const facts = { force_range_n: [0.318, 1.431], excessive_force_n: 1.431 };
  assert.deepEqual(forceRange(composite, facts), { low: 0.318, high: 1.431, excessive: 1.431 });
  assert.deepEqual(forceRange(composite, { force_range_n: [0.3, 1.4] }),
    { low: 0.3, high: 1.4, excessive: 1.4 });
});

test("without the scene's facts, the material's clinical band (Rosentritt 2014, Bern 1995)", () => {
  assert.deepEqual(forceRange(composite), { low: 0.6, high: 2.2, excessive: 2.75 });
  assert.deepEqual(forceRange(composite, { scale: 1 }), { low: 0.6, high: 2.2, excessive: 2.75 });
  assert.equal(forceRange({ material: "amalgam" }).low, 5.5);
});

test("a band reads to two significant digits", () => {
  assert.equal(bandText({ low: 0.3167676573875785, high: 1.4254544582441033 }), "0.32–1.4 N");
  assert.equal(bandText({ low: 0.6, high: 2.2 }), "0.6–2.2 N");
  assert.equal(bandText({ low: 5.5, high: 9.5 }), "5.5–9.5 N");
});
