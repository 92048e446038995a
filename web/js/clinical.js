// clinical.js: the force range each material is packed with in the clinic, for the
// gauge's marked band and the "excessive force" warning. The exercise's own numbers win
// when the server sends them (force_range_n: [low, high] in N); these are fall-backs.

const RANGES_N = {
  // application force of composites with a 1.8 mm plugger: 0.58-2.23 N (Rosentritt 2014)
  composite: [0.6, 2.2],
  // amalgam condensation 2.2-3.7 MPa (Bern 1995) on a ~2.5 mm^2 plugger face
  amalgam: [5.5, 9.5],
  default: [0.6, 2.2],
};

/** {low, high, excessive} in N for an exercise (ExercisePublic or its details); `facts`:
 * the worker's facts of the attempt's scene (a live session's SessionState.scene, or an
 * attempt's recorded "started" event), whose force_range_n is the material's clinical
 * pressure on the scene's own tool, and whose top is the limit the worker scores as
 * excessive. */
export function forceRange(exercise, facts = null) {
  const own = facts?.force_range_n;
  const given = own ?? exercise?.force_range_n ?? exercise?.data?.force_range_n ?? exercise?.clinical_force_n;
  let low, high;
  if (Array.isArray(given) && given.length === 2) [low, high] = given;
  else {
    const m = String(exercise?.material ?? "").toLowerCase();
    const key = Object.keys(RANGES_N)
      .find((k) => k !== "default" && (m.includes(k) || m.includes(k.replace("_", " "))));
    [low, high] = RANGES_N[key ?? "default"];
  }
  const excessive = facts?.excessive_force_n ?? exercise?.excessive_force_n
    ?? (Array.isArray(own) ? high : high * 1.25);
  return { low, high, excessive };
}

/** "0.32–1.4 N": a band's ends to two significant digits, as the gauge and the HUD show it. */
export function bandText(range) {
  const n = (v) => String(Number(v.toPrecision(2)));
  return `${n(range.low)}–${n(range.high)} N`;
}
