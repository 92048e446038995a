// scores.js: reading the Scores JSON of an attempt (fillsim.schemas.scores: items with a
// value, unit, band and band limits; overall band) for tables, plots and CSV; tolerant of
// attempts that carry only plain numbers.

export const BANDS = ["pass", "repair", "fail"];

/** [{name, value, unit, band, limits}] of an attempt's scores (empty when none). */
export function scoreItems(scores) {
  if (!scores) return [];
  if (Array.isArray(scores.items)) return scores.items;
  return Object.entries(scores)
    .filter(([, v]) => typeof v === "number" && Number.isFinite(v))
    .map(([name, value]) => ({ name, value, unit: "", band: null, limits: null }));
}

export function overallBand(scores) {
  const o = scores?.overall;
  return typeof o === "string" ? o : null;
}

/** Display scale of a unit: m^3 in mm^3, m in mm, fractions in % (also past 100 %: an
 * overfill or overtime fraction above 1 shows as 120 %, on the same scale as the rest of
 * its table, trend or histogram). */
export function display(item) {
  const u = item?.unit ?? "";
  if (u === "m^3" || u === "m3") return { factor: 1e9, unit: "mm³" };
  if (u === "m") return { factor: 1e3, unit: "mm" };
  if (u === "1" || u === "fraction") return { factor: 100, unit: "%" };
  return { factor: 1, unit: u };
}

export function formatItem(item) {
  const d = display(item);
  if (d.unit === "count" || Number.isInteger(item.value) && d.factor === 1) return String(item.value);
  const v = item.value * d.factor;
  const digits = Math.abs(v) >= 100 ? 0 : Math.abs(v) >= 10 ? 1 : 2;
  return `${v.toFixed(digits)}${d.unit ? ` ${d.unit}` : ""}`;
}

export function bandClass(band) {
  return band ? `grade-${band}` : "";
}
