// tutor.js: the tutor dashboard. Polls the lab's live sessions, keeps one card per
// session (live thumbnail, student, exercise, elapsed time, fill/voids/force so far,
// connection health), opens a session full size on click, assigns exercises to cohorts,
// starts attempts for students, manages a cohort's students (roster.js) and lists
// finished attempts with links to their reports (and how many feedback notes each has).

import { requireLogin } from "./auth.js";
import { call } from "./api.js";
import { loadWire } from "./wire.js";
import { ThumbnailGrid } from "./thumbnails.js";
import { hasWebGL2 } from "./webgl.js";
import { formatTime } from "./hud.js";
import { overallBand, bandClass } from "./scores.js";
import { $, initTopbar, fmtDate, fmtDay } from "./page.js";
import { initRoster } from "./roster.js";
import { FINAL, liveStatus } from "./attempts.js";
import { attemptNotes } from "./feedback.js";

const POLL_MS = 2000;

const auth = requireLogin(["tutor", "admin"]);
if (auth) main().catch((err) => { console.error(err); $("#live-count").textContent = err.message; });

async function main() {
  initTopbar(auth);
  const wire = await loadWire();
  const thumbs = hasWebGL2() ? new ThumbnailGrid(wire) : null;
  const cards = new Map();
  window.__fillsim = { cards, thumbs };
  await Promise.all([fillForms(), refreshAssignments()]);
  const poll = async () => {
    try { await refreshSessions(thumbs, cards); } catch (err) { $("#live-count").textContent = `(${err.message})`; }
    setTimeout(poll, POLL_MS);
  };
  poll();
}

async function fillForms() {
  const [cohorts, exercises, users] = await Promise.all([
    call("cohorts"), call("exercises"), call("users").catch(() => []),
  ]);
  for (const c of cohorts) $("#assign-cohort").add(new Option(c.name, c.id));
  for (const e of exercises.filter((x) => x.available !== false)) {
    $("#assign-exercise").add(new Option(e.title, e.name));
    $("#start-exercise").add(new Option(e.title, e.name));
  }
  fillStudents(users);
  window.__fillsim.cohorts = cohorts;
  initRoster(cohorts, auth.role, auth.userId, async (cohort, what) => {
    const picker = $("#assign-cohort");
    const option = cohort && [...picker.options].find((o) => o.value === String(cohort.id));
    if (what === "made") picker.add(new Option(cohort.name, cohort.id));
    if (what === "renamed" && option) option.textContent = cohort.name;
    if (what === "deleted" && option) option.remove();
    if (what === "renamed" || what === "deleted") refreshAssignments();
    fillStudents(await call("users").catch(() => []));
  });
  $("#assign-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    const due = $("#assign-due").value;
    try {
      await call("assign", { body: {
        exercise: $("#assign-exercise").value, cohort_id: Number($("#assign-cohort").value),
        due_at: due ? new Date(due).getTime() / 1000 : null,
      } });
      $("#assign-status").textContent = "assigned";
      refreshAssignments();
    } catch (err) { $("#assign-status").textContent = err.message; }
  });
  $("#start-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    try {
      const s = await call("startSession", { body: {
        exercise: $("#start-exercise").value, student_id: Number($("#start-student").value) } });
      $("#start-status").textContent = `started ${s.session_id}`;
    } catch (err) { $("#start-status").textContent = err.message; }
  });
}

// the students an attempt can be started for: active ones only (a deactivated account
// cannot log in to its session)
function fillStudents(users) {
  const select = $("#start-student");
  const keep = select.value;
  select.innerHTML = "";
  for (const u of users.filter((x) => x.role === "student" && x.is_active !== false)) {
    select.add(new Option(u.full_name || u.username, u.id));
  }
  if ([...select.options].some((o) => o.value === keep)) select.value = keep;
}

async function refreshAssignments() {
  const [list, cohorts] = await Promise.all([call("assignments"), call("cohorts")]);
  const names = new Map(cohorts.map((c) => [c.id, c.name]));
  const body = $("#assignments tbody");
  body.innerHTML = "";
  for (const a of list) {
    const tr = body.insertRow();
    for (const v of [a.exercise, names.get(a.cohort_id) ?? a.cohort_id, fmtDate(a.created_at), fmtDay(a.due_at)]) {
      tr.insertCell().textContent = v;
    }
    tr.dataset.assignment = a.id;
    const withdraw = document.createElement("button");
    withdraw.type = "button"; withdraw.className = "link withdraw"; withdraw.textContent = "withdraw";
    withdraw.addEventListener("click", async () => {
      try {
        await call("unassign", { params: { assignment_id: a.id } });
        $("#assign-status").textContent = `withdrew ${a.exercise}`;
        refreshAssignments();
      } catch (err) { $("#assign-status").textContent = err.message; }
    });
    tr.insertCell().appendChild(withdraw);
  }
}

// The rate spans at least this much wall-clock time: over a single poll interval the
// page's clock (when a reply arrived) and the worker's count (when it was taken) disagree
// by the reply's delay, and one late reply doubled the figure.
const RATE_WINDOW_MS = 4000;

/**
 * Poses per second of wall-clock time over the last RATE_WINDOW_MS or more of this card's
 * polls. The worker counts poses but its clock is simulated time, which runs slower than
 * real time on a slow worker (a CPU): dividing by it overstated the client's rate several
 * times. `samples` keeps [{poses, at}] between calls; null until they span a second.
 */
function poseRate(samples, posesReceived, nowMs) {
  if (!Number.isFinite(posesReceived)) return null;
  const newest = samples[samples.length - 1];
  if (newest && (posesReceived < newest.poses || nowMs <= newest.at)) samples.length = 0;
  samples.push({ poses: posesReceived, at: nowMs });
  // keep one sample at least the window old as the base, none older
  while (samples.length > 2 && nowMs - samples[1].at >= RATE_WINDOW_MS) samples.shift();
  const base = samples[0];
  if (nowMs - base.at < 1000) return null;
  return ((posesReceived - base.poses) * 1000) / (nowMs - base.at);
}

function health(state, frameAge, rate) {
  const st = state?.stats ?? {};
  const rtt = st.client_rtt_ms, age = st.last_pose_age_s;
  const bits = [];
  if (Number.isFinite(rtt)) bits.push(`RTT ${rtt.toFixed(1)} ms`);
  if (Number.isFinite(age)) bits.push(`pose ${age.toFixed(1)} s ago`);
  if (rate !== null) bits.push(`${rate.toFixed(0)} poses/s`);
  let level = "ok";
  if ((Number.isFinite(age) && age > 2) || frameAge > 3) level = "warn";
  if ((Number.isFinite(age) && age > 10) || frameAge > 10) level = "bad";
  if (frameAge > 3) bits.push(`no frame for ${frameAge.toFixed(0)} s`);
  return { level, text: bits.join(" · ") || "no client data" };
}

function makeCard(a) {
  const card = document.createElement("article");
  card.className = "session-card";
  card.dataset.session = a.session_id;
  card.innerHTML = `<canvas width="320" height="240"></canvas>
    <div class="meta">
      <b class="student"></b>
      <span class="exercise"></span>
      <span class="numbers"></span>
      <span class="health"></span>
    </div>`;
  card.querySelector(".student").textContent = a.student_username;
  card.querySelector(".exercise").textContent = a.exercise;
  card.addEventListener("click", () => { location.href = `/student.html?session=${encodeURIComponent(a.session_id)}`; });
  return card;
}

async function refreshSessions(thumbs, cards) {
  const live = (await call("sessions", { query: { live: true } })).filter((a) => !FINAL.has(a.status));
  $("#live-count").textContent = `(${live.length})`;
  $("#no-sessions").hidden = live.length > 0;
  const seen = new Set();
  for (const a of live) {
    seen.add(a.session_id);
    let c = cards.get(a.session_id);
    if (!c) {
      const el = makeCard(a);
      $("#sessions").appendChild(el);
      c = { el, attempt: a, lastFrameAt: performance.now(), frame: null, poses: [] };
      cards.set(a.session_id, c);
      thumbs?.add(a.session_id, el.querySelector("canvas"), {
        onFrame: (f) => { c.frame = f; c.lastFrameAt = performance.now(); },
      });
    }
    c.attempt = a;
    let state = null;
    try { state = await call("session", { params: { session_id: a.session_id } }); } catch { /* gone */ }
    const lv = state?.live ?? c.frame;
    const f = c.frame;
    const force = f ? Math.hypot(...f.tool_force) : lv?.tool_force ? Math.hypot(...lv.tool_force) : 0;
    const elapsed = Date.now() / 1000 - a.started_at;
    c.el.querySelector(".numbers").textContent = lv
      ? `${formatTime(elapsed)} · fill ${(lv.fill * 100).toFixed(0)} % · voids ${(lv.void_volume * 1e9).toFixed(2)} mm³ · ${force.toFixed(1)} N · left ${formatTime(lv.time_left)}`
      : `${formatTime(elapsed)} · ${a.status}`;
    const rate = poseRate(c.poses, state?.stats?.poses_received, performance.now());
    const h = health(state, (performance.now() - c.lastFrameAt) / 1000, rate);
    const he = c.el.querySelector(".health");
    he.textContent = `${liveStatus(a, state?.live)} · ${h.text}`;
    he.className = `health health-${h.level}`;
  }
  for (const [sid, c] of cards) {
    if (seen.has(sid)) continue;
    thumbs?.remove(sid);
    c.el.remove();
    cards.delete(sid);
  }
  await refreshFinished();
}

async function refreshFinished() {
  const all = await call("sessions", { query: { limit: 100 } });
  const body = $("#finished tbody");
  const done = all.filter((a) => FINAL.has(a.status));
  $("#no-finished").hidden = done.length > 0;
  const key = done.map((a) => `${a.session_id}:${a.status}:${a.scores ? 1 : 0}:${a.feedback_count}:${a.feedback_unread}`).join(",");
  if (body.dataset.key === key) return;
  body.dataset.key = key;
  body.innerHTML = "";
  for (const a of done) {
    const tr = body.insertRow();
    tr.className = "clickable";
    tr.dataset.session = a.session_id;
    const band = overallBand(a.scores);
    const cells = [a.student_username, a.exercise, a.status, fmtDate(a.ended_at),
      a.ended_at ? formatTime(a.ended_at - a.started_at) : "–", band ?? (a.scores ? "scored" : "–"),
      attemptNotes(a, false)];
    cells.forEach((v, i) => {
      const td = tr.insertCell();
      td.textContent = v;
      if (i === 2) td.title = a.end_reason; // who or what ended it
      if (i === 4) td.className = "num";
      if (i === 5) td.className = bandClass(band);
    });
    const link = document.createElement("a");
    link.href = `/report.html?student=${a.student_id}&session=${encodeURIComponent(a.session_id)}`;
    link.textContent = "report";
    tr.insertCell().appendChild(link);
    tr.addEventListener("click", (ev) => { if (ev.target !== link) location.href = link.href; });
  }
}
