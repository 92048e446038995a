// report.js: the progress report page: one student's attempts (table, score trends with
// bands, force over time and 3D replay of a chosen attempt with an optional ghost, and
// tutors' written feedback on it), the cohort view for tutors (who needs attention by
// pass/repair/fail band, distributions of the graded scores), CSV and print. A report
// the user may not see says so plainly.

import { requireLogin } from "./auth.js";
import { call, resolve } from "./api.js";
import { trendChart, trendRange, forceChart, histogramChart, bandsFor } from "./charts.js";
import { scoreItems, overallBand, display, formatItem, bandClass } from "./scores.js";
import { toCsv, download, downloadFromHub } from "./csv.js";
import { Replay } from "./replay.js";
import { Resim } from "./resim.js";
import { forceRange } from "./clinical.js";
import { hasWebGL2, requireWebGL } from "./webgl.js";
import { $, initTopbar, fmtDate } from "./page.js";
import { FINAL } from "./attempts.js";
import { FeedbackPanel, attemptNotes } from "./feedback.js";

// events drawn on the force plot (excessive force shows in the plot's red band already)
const MARKED_EVENTS = new Set(["dispense", "cure", "reset", "paused", "resumed", "disconnect"]);
const charts = [];
const state = { attempts: [], exercises: [], replay: null, series: new Map(), selected: null, range: null, charts };

const auth = requireLogin();
if (auth) main().catch((err) => { console.error(err); $("#report-status").textContent = err.message; });

async function main() {
  initTopbar(auth);
  $("#nav-live").hidden = auth.role !== "student";
  const params = new URLSearchParams(location.search);
  state.exercises = await call("exercises").catch(() => []);
  window.__fillsim = state;
  let studentId = Number(params.get("student")) || (auth.role === "student" ? auth.userId : null);
  if (auth.role !== "student") {
    const users = await call("users").catch(() => []);
    const students = users.filter((u) => u.role === "student");
    const sel = $("#student");
    for (const u of students) sel.add(new Option(u.full_name || u.username, u.id));
    $("#student-pick").hidden = false;
    studentId = studentId ?? students[0]?.id ?? null;
    if (studentId) sel.value = String(studentId);
    sel.addEventListener("change", () => { location.search = `?student=${sel.value}`; });
    await setupCohort(params);
  }
  $("#print").addEventListener("click", () => window.print());
  if (studentId) await showStudent(studentId, params.get("session"), params.get("exercise"));
}

/** The student's report is not this user's to see (403) or not there (404): say so where
 * the report would be, and leave nothing to export or print of it. */
function refuseStudent(err) {
  const own = auth.role === "student";
  const text = err.status === 404 ? "There is no such student."
    : own ? "You can only see your own reports."
      : "This student is not in one of your cohorts, so you cannot see their reports.";
  $("#denied-text").textContent = text;
  $("#denied-own").hidden = !own;
  $("#report-denied").hidden = false;
  for (const id of ["#student-section", "#trends-section", "#attempt-section"]) $(id).hidden = true;
  for (const id of ["#export-student", "#export-series"]) { $(id).disabled = true; $(id).hidden = true; }
  // a student has nothing else on the page; a tutor may still print the cohort below
  if (own) { $("#print").disabled = true; $("#print").hidden = true; $("#pickers").hidden = true; }
  $("#print-heading").textContent = "";
}

// ------------------------------------------------------------------ student

async function showStudent(studentId, sessionId, exercise) {
  let progress;
  try { progress = await call("studentProgress", { params: { student_id: studentId } }); } catch (err) {
    if (err.status === 403 || err.status === 404) { refuseStudent(err); return; }
    throw err;
  }
  const name = progress.student.full_name || progress.student.username;
  $("#student-name").textContent = `Attempts of ${name}`;
  $("#print-heading").textContent = `FillSim progress report: ${name}, printed ${new Date().toLocaleString()}`;
  state.attempts = progress.attempts.filter((a) => FINAL.has(a.status));
  state.student = progress.student;
  renderAttemptTable(state.attempts);
  setupTrendPicker(state.attempts, exercise);
  $("#export-student").onclick = () => exportStudent(studentId, progress.student.username);
  $("#export-student").disabled = false;
  const ghost = $("#rp-ghost");
  for (const a of state.attempts) ghost.add(new Option(`${fmtDate(a.started_at)} ${a.exercise}`, a.session_id));
  const pick = state.attempts.find((a) => a.session_id === sessionId) ?? state.attempts[state.attempts.length - 1];
  if (pick) await selectAttempt(pick);
}

function scoreNames(attempts) {
  const names = [];
  for (const a of attempts) for (const it of scoreItems(a.scores)) if (!names.includes(it.name)) names.push(it.name);
  return names;
}

function renderAttemptTable(attempts) {
  const names = scoreNames(attempts);
  const head = $("#attempts thead");
  head.innerHTML = "";
  const hr = head.insertRow();
  for (const h of ["Date", "Exercise", "Status", "Overall", ...names, "Feedback"]) {
    const th = document.createElement("th");
    th.textContent = h;
    hr.appendChild(th);
  }
  const body = $("#attempts tbody");
  body.innerHTML = "";
  $("#no-attempts").hidden = attempts.length > 0;
  for (const a of attempts) {
    const tr = body.insertRow();
    tr.className = "clickable";
    tr.dataset.session = a.session_id;
    tr.insertCell().textContent = fmtDate(a.started_at);
    tr.insertCell().textContent = a.exercise;
    const st = tr.insertCell();
    st.textContent = a.status;
    st.title = a.end_reason;
    const band = overallBand(a.scores);
    const ob = tr.insertCell();
    ob.textContent = band ?? "–";
    ob.className = bandClass(band);
    const items = new Map(scoreItems(a.scores).map((i) => [i.name, i]));
    for (const n of names) {
      const td = tr.insertCell();
      const it = items.get(n);
      td.textContent = it ? formatItem(it) : "–";
      td.className = `num ${bandClass(it?.band)}`;
    }
    const fb = tr.insertCell();
    fb.className = "feedback-count";
    fb.textContent = attemptNotes(a, auth.role === "student");
    tr.addEventListener("click", () => selectAttempt(a));
  }
}

/** Destroy the charts drawn inside root and empty it, before drawing it anew. */
function clearCharts(root) {
  for (const c of charts.filter((x) => root.contains(x.canvas))) { c.destroy(); charts.splice(charts.indexOf(c), 1); }
  root.innerHTML = "";
}

function chartBox(parent, title) {
  const box = document.createElement("div");
  box.className = "chart-box";
  box.innerHTML = `<h3></h3><div class="plot"><canvas></canvas></div>`;
  box.querySelector("h3").textContent = title;
  parent.appendChild(box);
  return box.querySelector("canvas");
}

/** Trends of one exercise at a time when there are several (their band limits and
 * difficulty differ): the one the address names (a tutor's cohort pick), else the latest
 * attempt's; "all exercises" pools them. */
function setupTrendPicker(attempts, preferred) {
  const counts = new Map();
  for (const a of attempts) counts.set(a.exercise, (counts.get(a.exercise) ?? 0) + 1);
  const sel = $("#trend-exercise");
  sel.innerHTML = "";
  $("#trend-exercise-pick").hidden = counts.size < 2;
  $("#trends-title").textContent = "Score trends";
  if (counts.size < 2) { renderTrends(attempts); return; }
  const titles = new Map(state.exercises.map((e) => [e.name, e.title]));
  for (const [name, n] of counts) sel.add(new Option(`${titles.get(name) ?? name} (${n})`, name));
  sel.add(new Option("all exercises", ""));
  sel.value = counts.has(preferred) ? preferred : attempts[attempts.length - 1].exercise;
  const show = () => {
    // the heading says which, in print too (the picker is not printed)
    $("#trends-title").textContent = sel.value ? `Score trends: ${titles.get(sel.value) ?? sel.value}` : "Score trends (all exercises)";
    renderTrends(sel.value ? attempts.filter((a) => a.exercise === sel.value) : attempts);
  };
  sel.onchange = show;
  show();
}

function renderTrends(attempts) {
  const root = $("#trends");
  clearCharts(root);
  for (const name of scoreNames(attempts)) {
    const points = attempts.map((a) => scoreItems(a.scores).find((i) => i.name === name) ?? null);
    const last = [...points].reverse().find(Boolean);
    const d = display(last);
    const values = points.map((p) => (p ? +(p.value * d.factor).toPrecision(4) : null));
    const finite = values.filter((v) => v !== null);
    const canvas = chartBox(root, `${name}${d.unit ? ` (${d.unit})` : ""}`);
    canvas.dataset.score = name;
    charts.push(trendChart(canvas, {
      labels: attempts.map((a) => fmtDate(a.started_at)), values, unit: d.unit,
      bands: bandsFor(last?.limits, Math.min(...finite), Math.max(...finite), d.factor),
      yRange: trendRange(finite, { limits: last?.limits, factor: d.factor, unit: d.unit }),
    }));
  }
}

async function seriesOf(sessionId) {
  if (!state.series.has(sessionId)) state.series.set(sessionId, call("series", { params: { session_id: sessionId } }));
  return state.series.get(sessionId);
}

async function selectAttempt(a) {
  state.selected = a;
  for (const tr of document.querySelectorAll("#attempts tbody tr")) tr.classList.toggle("selected", tr.dataset.session === a.session_id);
  $("#attempt-section").hidden = false;
  $("#attempt-title").textContent = `Attempt of ${fmtDate(a.started_at)}: ${a.exercise} (${a.status}${a.end_reason ? `: ${a.end_reason}` : ""})`;
  const exercise = state.exercises.find((e) => e.name === a.exercise);
  const series = await seriesOf(a.session_id);
  // the band of the attempt's own scene, recorded when it started (older attempts: the
  // material's)
  const started = series.events?.find((e) => e.kind === "started");
  const range = state.range = forceRange(exercise, started?.data);
  state.current = series;
  drawForce(series, null, range);
  state.feedback ??= new FeedbackPanel($("#feedback-box"), auth, noteCount);
  state.feedback.show(a.session_id, a.student_id).catch((err) => { $("#feedback-status").textContent = err.message; });
  $("#export-series").disabled = false;
  $("#export-series").onclick = () => exportSeries(a);
  if (!state.replay) {
    if (!hasWebGL2()) { requireWebGL($("#replay-view")); return; }
    setupReplay(range);
  }
  if (state.resim?.active) await leaveResim();
  state.replay.range = range;
  state.replay.load(series);
  const g = $("#rp-ghost").value;
  state.replay.setGhost(g && g !== a.session_id ? await seriesOf(g) : null);
}

/** A note came or went, or the student read them: the attempt's cell in the table follows. */
function noteCount(sessionId, n, unread) {
  const a = state.attempts.find((x) => x.session_id === sessionId) ?? {};
  Object.assign(a, { feedback_count: n, feedback_unread: unread });
  const cell = document.querySelector(`#attempts tbody tr[data-session="${CSS.escape(sessionId)}"] .feedback-count`);
  if (cell) cell.textContent = attemptNotes(a, auth.role === "student");
}

function drawForce(series, ghost, range) {
  if (state.forceChart) state.forceChart.destroy();
  const s = series.samples;
  const t0 = s.t[0] ?? 0;
  state.forceChart = forceChart($("#force-chart"), {
    t: s.t.map((x) => x - t0), force: s.force_magnitude, range,
    ghost: ghost ? { t: ghost.samples.t.map((x) => x - (ghost.samples.t[0] ?? 0)), force: ghost.samples.force_magnitude } : null,
    events: series.events.filter((e) => MARKED_EVENTS.has(e.kind)).map((e) => ({ ...e, t: e.t - t0 })),
  });
}

function setupReplay(range) {
  const rp = new Replay($("#replay-view"), { range });
  state.replay = rp;
  const scrub = $("#rp-scrub"), time = $("#rp-time"), play = $("#rp-play");
  rp.onTime = (t, f) => {
    time.textContent = `${t.toFixed(2)} s / ${rp.duration.toFixed(1)} s · ${f.toFixed(2)} N`;
    if (!scrub.matches(":active")) scrub.value = String(Math.round((t / Math.max(rp.duration, 1e-9)) * 1000));
    play.textContent = rp.playing ? "Pause" : "Play";
  };
  const resim = new Resim(rp, {
    onTime: (t, duration, r) => {
      time.textContent = `${t.toFixed(2)} s / ${duration.toFixed(1)} s · re-simulated`;
      if (!scrub.matches(":active")) scrub.value = String(Math.round((t / Math.max(duration, 1e-9)) * 1000));
      play.textContent = r.paused || r.ended ? "Play" : "Pause";
    },
    onStatus: (s, d, r) => {
      $("#rp-mode").textContent = `re-simulation: ${r.ended ? "ended" : s}${d ? ` (${d})` : ""}`;
      if (r.ended) play.textContent = "Play";
    },
  });
  state.resim = resim;
  const report = (err) => { $("#rp-mode").textContent = `re-simulation: ${err.message}`; };
  play.addEventListener("click", () => {
    if (resim.active) { resim.toggle().then(() => { play.textContent = resim.paused ? "Play" : "Pause"; }, report); return; }
    if (rp.playing) rp.pause(); else rp.play();
    play.textContent = rp.playing ? "Pause" : "Play";
  });
  scrub.addEventListener("input", () => {
    if (resim.active) { time.textContent = `seek to ${((Number(scrub.value) / 1000) * resim.duration).toFixed(2)} s…`; return; }
    rp.pause(); rp.seek((Number(scrub.value) / 1000) * rp.duration);
  });
  // Re-simulation seeks once the slider is let go: each seek restarts the server's replay.
  scrub.addEventListener("change", () => { if (resim.active) resim.seek((Number(scrub.value) / 1000) * resim.duration).catch(report); });
  $("#rp-resim").addEventListener("click", async () => {
    const button = $("#rp-resim");
    button.disabled = true;
    try {
      if (resim.active) { await leaveResim(); return; }
      rp.pause();
      $("#rp-mode").textContent = "re-simulation: starting…";
      await resim.start(state.selected.session_id, Math.max(0, rp.t), false);
      button.textContent = "Show recorded path";
    } catch (err) {
      report(err);
      await resim.stop();
    } finally { button.disabled = false; }
  });
  $("#rp-speed").addEventListener("change", (e) => { rp.speed = Number(e.target.value); });
  $("#rp-ghost").addEventListener("change", async (e) => {
    const sid = e.target.value;
    const ghost = sid ? await seriesOf(sid) : null;
    rp.setGhost(ghost);
    if (resim.active) resim._ghostAt(resim.t);
    drawForce(state.current, ghost, state.range);
  });
}

/** Back from the re-simulation to the recorded path of the selected attempt. */
async function leaveResim() {
  await state.resim.stop();
  $("#rp-resim").textContent = "Re-simulate in 3D";
  $("#rp-mode").textContent = "";
  if (state.current) state.replay.load(state.current);
  state.replay.view.requestRender();
}

async function exportStudent(studentId, username) {
  const op = await resolve("studentCsv");
  try {
    if (op) await downloadFromHub(op.path.replace("{student_id}", studentId), `progress-${username}.csv`);
    else throw new Error("no server export");
  } catch {
    const names = scoreNames(state.attempts);
    const rows = [["session_id", "exercise", "status", "end_reason", "started_at", "ended_at", "overall", ...names]];
    for (const a of state.attempts) {
      const items = new Map(scoreItems(a.scores).map((i) => [i.name, i.value]));
      rows.push([a.session_id, a.exercise, a.status, a.end_reason, a.started_at, a.ended_at, overallBand(a.scores) ?? "", ...names.map((n) => items.get(n) ?? "")]);
    }
    download(`progress-${username}.csv`, toCsv(rows));
  }
}

async function exportSeries(a) {
  const s = (await seriesOf(a.session_id)).samples;
  const cols = ["t", "px", "py", "pz", "qx", "qy", "qz", "qw", "fx", "fy", "fz", "force_magnitude"];
  const rows = [cols, ...s.t.map((_, i) => cols.map((c) => s[c][i]))];
  download(`series-${a.session_id}.csv`, toCsv(rows));
}

// ------------------------------------------------------------------ cohort

async function setupCohort(params) {
  const cohorts = await call("cohorts").catch(() => []);
  if (!cohorts.length) return;
  const sel = $("#cohort");
  for (const c of cohorts) sel.add(new Option(c.name, c.id));
  $("#cohort-pick").hidden = false;
  const id = Number(params.get("cohort")) || cohorts[0].id;
  sel.value = String(id);
  const exerciseSel = $("#cohort-exercise");
  // another cohort may not have attempted the exercise picked for this one: all of them
  sel.addEventListener("change", () => showCohort(Number(sel.value), ""));
  exerciseSel.addEventListener("change", () => showCohort(Number(sel.value), exerciseSel.value));
  await showCohort(id, params.get("exercise") ?? "");
}

/** The exercise picker: all exercises, then each one the cohort attempted (title, count). */
function fillExercisePicker(report) {
  const sel = $("#cohort-exercise");
  sel.innerHTML = "";
  sel.add(new Option("all exercises", ""));
  const attempted = [...(report.exercises ?? [])];
  // an exercise from the address that this cohort has not attempted yet
  if (report.exercise && !attempted.some((e) => e.name === report.exercise)) {
    const known = state.exercises.find((e) => e.name === report.exercise);
    attempted.push({ name: report.exercise, title: known?.title ?? report.exercise, attempts: 0 });
  }
  for (const e of attempted) {
    sel.add(new Option(`${e.title} (${e.attempts} attempt${e.attempts === 1 ? "" : "s"})`, e.name));
  }
  sel.value = report.exercise ?? "";
  $("#cohort-exercise-pick").hidden = !(report.exercises?.length > 1 || report.exercise);
  const pooled = !report.exercise && report.exercises?.length > 1;
  $("#pooled-exercises").hidden = !pooled;
  $("#pooled-exercises").textContent = pooled
    ? `These distributions pool ${report.exercises.length} exercises; pick one above to compare like with like.`
    : "";
  const title = attempted.find((e) => e.name === report.exercise)?.title;
  $("#distributions-title").textContent = title
    ? `Distribution of each graded score: ${title}` : "Distribution of each graded score";
}

let cohortShown = 0; // the latest showCohort call: an older answer arriving later is dropped

async function showCohort(cohortId, exercise) {
  let report;
  const query = exercise ? { exercise } : {};
  const mine = ++cohortShown;
  try { report = await call("cohortReport", { params: { cohort_id: cohortId }, query }); } catch (err) {
    if (mine === cohortShown) $("#report-status").textContent = `cohort report: ${err.message}`;
    return;
  }
  if (mine !== cohortShown) return;
  $("#cohort-section").hidden = false;
  $("#cohort-name").textContent = `Cohort ${report.cohort.name}`;
  fillExercisePicker(report);
  const here = new URLSearchParams(location.search);
  if (exercise) here.set("exercise", exercise); else here.delete("exercise");
  here.set("cohort", String(cohortId));
  history.replaceState(null, "", `?${here}`);
  const body = $("#cohort-students tbody");
  body.innerHTML = "";
  for (const s of report.students) {
    const tr = body.insertRow();
    tr.className = "clickable";
    tr.dataset.student = String(s.student.id);
    tr.insertCell().textContent = s.student.full_name || s.student.username;
    for (const n of [s.attempts, s.finished]) {
      const td = tr.insertCell();
      td.textContent = n;
      td.className = "num";
    }
    const last = tr.insertCell();
    last.textContent = s.last_band ?? "–";
    last.className = bandClass(s.last_band);
    const common = tr.insertCell();
    const scored = Object.values(s.bands ?? {}).reduce((x, y) => x + y, 0);
    common.textContent = s.common_band ? `${s.common_band} (${s.bands[s.common_band]} of ${scored})` : "–";
    common.className = bandClass(s.common_band);
    const attention = tr.insertCell();
    attention.textContent = needsAttention(s);
    attention.className = attention.textContent ? "attention" : "";
    const narrowed = exercise ? `&exercise=${encodeURIComponent(exercise)}` : "";
    tr.addEventListener("click", () => { location.search = `?student=${s.student.id}&cohort=${cohortId}${narrowed}`; });
  }
  const root = $("#distributions");
  clearCharts(root);
  $("#no-distributions").hidden = report.scores.some((d) => d.values?.length);
  $("#no-distributions").textContent = exercise
    ? "No scored attempts of this exercise in this cohort yet." : "No scored attempts in this cohort yet.";
  for (const d of report.scores) {
    if (!d.values?.length) continue;
    const shown = display({ unit: d.unit ?? "" });  // one display scale for the whole set
    const graded = Object.values(d.bands ?? {}).reduce((x, y) => x + y, 0);
    const passed = graded ? ` · ${d.bands.pass ?? 0} of ${graded} pass` : "";
    const canvas = chartBox(root, `${d.name}: median ${formatShown(d.median, shown)} (n=${d.count})${passed}`);
    canvas.dataset.score = d.name;
    charts.push(histogramChart(canvas, { values: d.values, unit: shown.unit, factor: shown.factor, integer: d.unit === "count" }));
  }
  $("#export-cohort").hidden = false;
  $("#export-cohort").onclick = async () => {
    const op = await resolve("cohortCsv");
    if (!op) return;
    const narrowed = exercise ? `?exercise=${encodeURIComponent(exercise)}` : "";
    downloadFromHub(op.path.replace("{cohort_id}", cohortId) + narrowed,
      `cohort-${report.cohort.name}${exercise ? `-${exercise}` : ""}.csv`);
  };
}

// A value in a display scale of scores.js's display(), digits as formatItem has them.
function formatShown(value, shown) {
  const v = value * shown.factor;
  const digits = Number.isInteger(v) ? 0 : Math.abs(v) >= 100 ? 0 : Math.abs(v) >= 10 ? 1 : 2;
  return `${v.toFixed(digits)}${shown.unit && shown.unit !== "count" ? ` ${shown.unit}` : ""}`;
}

/** Why a student needs attention ("" when not), by the bands of their scored attempts:
 * none yet, none finished or scored, the latest one failed, most of them failed, the
 * latest one needs repair. */
export function needsAttention(s) {
  if (s.attempts === 0) return "no attempts yet";
  if (s.finished === 0) return "no finished attempt";
  if (!s.last_band) return "no scored attempt";
  if (s.last_band === "fail") return "failing: last attempt failed";
  if (s.common_band === "fail") return "fails most attempts";
  if (s.last_band === "repair") return "last attempt needs repair";
  return "";
}
