// student.js: the student live view page. Starts or re-attaches to the student's own
// session (or, for a tutor, watches ?session=<id>), streams its frames into the 3D view,
// keeps the HUD current, sends the mouse/keyboard tool pose and the actions to the hub.

import { requireLogin } from "./auth.js";
import { call, loginHolds } from "./api.js";
import { FINAL, endedText, pausedText } from "./attempts.js";
import { loadWire } from "./wire.js";
import { ParticleStore } from "./particles.js";
import { LiveScene } from "./live_scene.js";
import { LiveView } from "./live_view.js";
import { FrameStream } from "./stream.js";
import { Hud } from "./hud.js";
import { ToolDrive, PoseSender } from "./tool_drive.js";
import { DriveSocket } from "./drive_socket.js";
import { forceRange } from "./clinical.js";
import { requireWebGL } from "./webgl.js";
import { defaultLightPose } from "./light_pose.js";
import { COLOR_BY_CURE, COLOR_BY_INCREMENT } from "./paste_material.js";
import { $, initTopbar, showError, sidParams, fmtDate, fmtDay } from "./page.js";
import { assignedExercises, assignedLine } from "./assigned.js";
import { attemptNotes, attemptsWithFeedback } from "./feedback.js";
import { LiveNotes } from "./live_notes.js";

const LIVE_STATUSES = new Set(["running", "paused"]);
const CURE_SHOW_S = 3;
const DISPENSE_SHOW_S = 1;

const auth = requireLogin();
if (auth) main().catch((err) => {
  console.error(err);
  showError($("#picker-error"), err);
  $("#picker").hidden = false;
});

async function main() {
  initTopbar(auth);
  const wire = await loadWire();
  const params = new URLSearchParams(location.search);
  let sid = params.get("session");
  const watching = auth.role !== "student";
  if (!sid && watching) { location.href = "/tutor.html"; return; }
  if (!sid) sid = await findOwnLiveSession();
  if (!sid) sid = await pickAndStart();
  history.replaceState(null, "", `?session=${encodeURIComponent(sid)}`);
  await runSession(wire, sid, watching);
}

async function findOwnLiveSession() {
  try {
    const list = await call("sessions", { query: { live: true } });
    const mine = (list ?? []).map((s) => s.attempt ?? s)
      .filter((a) => a.student_id === auth.userId && LIVE_STATUSES.has(a.status));
    return mine.length ? mine[0].session_id : null; // newest first
  } catch {
    return null;
  }
}

async function pickAndStart() {
  const exercises = (await call("exercises")).filter((e) => e.available !== false);
  const select = $("#exercise");
  select.innerHTML = "";
  for (const e of exercises) {
    const o = document.createElement("option");
    o.value = e.name;
    o.textContent = `${e.title} (${e.material})`;
    select.appendChild(o);
  }
  await showAssigned(exercises, select);
  $("#picker").hidden = false;
  return new Promise((resolve) => {
    $("#start-form").addEventListener("submit", async (ev) => {
      ev.preventDefault();
      showError($("#picker-error"), null);
      try {
        const started = await call("startSession", { body: { exercise: select.value } });
        $("#picker").hidden = true;
        resolve(started.session_id);
      } catch (err) {
        showError($("#picker-error"), err);
      }
    });
  });
}

// The tutors' assignments above the picker; the most pressing one preselected, a click
// on one picks it. Without any (or when they cannot be read) the picker is as before.
async function showAssigned(exercises, select) {
  let rows = [];
  try {
    const [assignments, attempts] = await Promise.all([
      call("assignments"), call("sessions", { query: { limit: 500 } })]);
    const own = (attempts ?? []).filter((a) => a.student_id === auth.userId);
    rows = assignedExercises(assignments ?? [], own, exercises, Date.now() / 1000);
    showFeedbackNotice(own);
  } catch (err) {
    console.warn("FillSim: no assignments", err);
  }
  const list = $("#assigned-list");
  list.innerHTML = "";
  $("#assigned").hidden = rows.length === 0;
  for (const r of rows) {
    const li = document.createElement("li");
    li.dataset.exercise = r.exercise;
    li.className = r.done ? "done" : r.overdue ? "overdue" : "todo";
    li.textContent = assignedLine(r, fmtDay, fmtDate);
    li.addEventListener("click", () => { select.value = r.exercise; });
    list.appendChild(li);
  }
  const next = rows.find((r) => !r.done);
  if (next) select.value = next.exercise;
}

// The attempts the student's tutors wrote feedback on, each a link to it in the report.
function showFeedbackNotice(own) {
  const rows = attemptsWithFeedback(own);
  const list = $("#feedback-attempts");
  list.replaceChildren(...rows.map((a) => {
    const li = document.createElement("li");
    const link = document.createElement("a");
    link.href = `/report.html?session=${encodeURIComponent(a.session_id)}`;
    link.textContent = `${fmtDate(a.started_at)} ${a.exercise}: ${attemptNotes(a)}`;
    li.appendChild(link);
    return li;
  }));
  $("#feedback-notice").hidden = rows.length === 0;
  $("#feedback-notice-title").textContent = rows.some((a) => a.feedback_unread > 0)
    ? "New feedback from your tutors" : "Feedback from your tutors";
}

/** Ask the hub for the session's state until `handled(state)` is true, waiting each of
 * `gaps` (ms) in turn between asks; gives up when they run out or the hub does not answer. */
async function pollSession(sid, handled, gaps) {
  for (const gap of gaps) {
    const st = await call("session", { params: { session_id: sid } }).catch(() => null);
    if (!st || handled(st)) return;
    await new Promise((r) => setTimeout(r, gap));
  }
}

/** Waits from `first` ms growing by half each time up to `most` ms, `totalMs` in all. */
function* backoff(first, most, totalMs) {
  for (let waited = 0, gap = first; waited < totalMs; waited += gap, gap = Math.min(gap * 1.5, most)) {
    yield gap;
  }
}

async function runSession(wire, sid, watching) {
  $("#live").hidden = false;
  let state = null, exercise = null;
  try {
    state = await call("session", { params: sidParams(sid) });
    const exercises = await call("exercises");
    exercise = exercises.find((e) => e.name === state.attempt?.exercise) ?? null;
  } catch (err) {
    console.warn("FillSim: no session details", err);
  }
  const a = state?.attempt;
  $("#title").textContent = a ? `${exercise?.title ?? a.exercise} · ${a.student_username}${watching ? " (watching)" : ""}` : sid;
  const hud = new Hud($("#hud"));
  // a watching tutor's notes to the student, and the student's view of them
  const notes = new LiveNotes($("#live-notes"), auth, sid, { student: !watching });
  notes.start();
  // the band of this session's material on its tool, as the worker scores it
  hud.setRange(forceRange(exercise, state?.scene));
  // A tutor watching supervises: pause or resume the attempt, or end it; the material
  // and the tool stay the student's.
  if (watching) {
    for (const id of ["#act-dispense", "#act-cure", "#act-reset"]) $(id).hidden = true;
    $("#tg-drive").closest("label").hidden = true; // nothing to drive
    $("#act-pause").hidden = false;
  }

  // Without WebGL 2 the 3D view says why; the stream, the HUD and the actions still run.
  const gl = requireWebGL($("#view"));
  const store = new ParticleStore(wire);
  const live = gl ? new LiveScene() : null;
  live?.setStore(store);
  const view = gl ? new LiveView($("#view"), live) : null;
  const driveSocket = watching ? null : new DriveSocket(sid);
  const sender = watching ? null : new PoseSender(
    (pose) => driveSocket.send(pose),
    {
      onForce: (f) => { hud.gauge.set(Math.hypot(...f.force)); },
      onError: (err) => hud.warn("pose", `Tool pose not accepted: ${err.message}`),
    });
  const drive = gl ? new ToolDrive(view, (p, q) => { sender?.push(p, q); hud.warn("pose", null); }) : null;
  if (drive) drive.enabled = !watching;

  // Where the scores of this attempt are shown: the student's own report, or for a tutor
  // the report of the student watched.
  const studentId = a?.student_id ?? (watching ? null : auth.userId);
  const reportHref = `/report.html?${studentId ? `student=${studentId}&` : ""}session=${encodeURIComponent(sid)}`;
  const endedLink = {
    href: reportHref,
    text: watching ? `See ${a?.student_username ?? "the student"}'s progress report` : "See your progress report",
  };
  // Then why, once the hub has recorded it (the worker's end event trails its last frame).
  let endedMessage = null; // null: not ended (yet)
  const showEnded = async () => {
    if (endedMessage !== null) { hud.warn("ended", endedMessage, endedLink); return; }
    for (const b of $("#actions").querySelectorAll("button")) b.disabled = true; // all over
    notes.stop();
    endedMessage = endedText(null, !watching);
    hud.warn("ended", endedMessage, endedLink);
    await pollSession(sid, (st) => {
      if (!FINAL.has(st.attempt.status)) return false;
      endedMessage = endedText(st.attempt, !watching);
      hud.warn("ended", endedMessage, endedLink);
      return true;
    }, backoff(500, 5000, 120_000)); // every 0.5 s, then less often, for two minutes
  };

  // A refused stream (not yours, no such session, login gone) never comes back: the
  // actions stop too, and the HUD says why instead of promising a reconnect.
  let refused = false;
  const closeForGood = async (reason) => {
    if (refused) return;
    refused = true;
    for (const b of $("#actions").querySelectorAll("button")) b.disabled = true;
    notes.stop();
    if (drive) drive.enabled = false;
    sender?.stop();
    driveSocket?.close();
    // The stream does not pass its close code on; whether the hub still takes the login
    // tells 4401 (call() then sends the page to the login itself) from the others.
    hud.showRefused(reason, { loginExpired: !(await loginHolds()) });
  };

  const probe = { frames: 0, statics: 0, lastFrame: null, sessionId: sid, webgl: gl, store, view, live, drive, hud, sender, notes };
  window.__fillsim = probe;
  let bounds = null; // the scene's [lo, hi] from its STATIC message
  let needSync = true, lastFrames = 0, lastT = performance.now(), frameRate = 0;
  let shownPaused = false; // what the pause button and the HUD say now
  // Who or what paused it comes from the hub (the frame has only the flag), which notes it
  // when the worker's reply or event arrives: the paused frame can come first.
  const showPauseReason = () => pollSession(sid, (st) => {
    if (!shownPaused || !st.live?.paused) return true; // resumed meanwhile
    if (!st.live.pause_reason) return false;
    hud.warn("paused", pausedText(st.live.pause_reason, !watching));
    return true;
  }, Array(10).fill(300));

  const stream = new FrameStream(wire, sid, {
    onStatic: (st) => {
      bounds = [st.bounds_lo, st.bounds_hi];
      live?.setStatic(st);
      store.reset();
      live?.setStore(store);
      view?.resize();
      view?.frameScene();
      needSync = true;
      probe.statics++;
    },
    onFrame: (f) => {
      store.apply(f);
      live?.setToolPose(f.tool_position, f.tool_quaternion);
      if (needSync && drive && !drive.dragging) { drive.syncTo(f.tool_position); needSync = false; }
      hud.showFrame(f);
      view?.requestRender();
      probe.frames++;
      probe.lastFrame = f;
      const paused = stream.paused && !stream.ended;
      if (paused !== shownPaused) { // on a change only: this runs for every frame
        shownPaused = paused;
        if (watching) $("#act-pause").textContent = paused ? "Resume" : "Pause";
        hud.warn("paused", paused ? pausedText(null, !watching) : null);
        if (paused) showPauseReason();
      }
      if (f.flags & wire.flags.FRAME_ENDED) showEnded();
    },
    onNotes: () => notes.changed(),
    onStatus: (s, d) => {
      hud.showConnection(s, d);
      if (s === "refused") closeForGood(d);
      else if (s === "ended") showEnded();
    },
  });
  probe.stream = stream;

  setInterval(() => {
    const now = performance.now();
    frameRate = ((stream.framesReceived - lastFrames) * 1000) / (now - lastT);
    lastFrames = stream.framesReceived; lastT = now;
    hud.showStats({ fps: view?.fps ?? 0, frameRate, particles: store.summary().present });
  }, 1000);

  // toggles
  document.querySelector(".toggles").hidden = !gl; // view options: nothing to toggle without it
  if (gl) {
    $("#tg-cure").addEventListener("change", (e) => { live.setColorMode(e.target.checked ? COLOR_BY_CURE : COLOR_BY_INCREMENT); view.requestRender(); });
    $("#tg-wall").addEventListener("change", (e) => { live.setWallVisible(e.target.checked); view.requestRender(); });
    $("#tg-tooth").addEventListener("change", (e) => { live.setToothVisible(e.target.checked); view.requestRender(); });
    $("#tg-drive").addEventListener("change", (e) => { drive.driveMode = e.target.checked; });
  }

  const status = $("#action-status");
  const act = async (label, name, body, after) => {
    if (refused) return; // the keys still come here; the buttons are disabled
    status.textContent = `${label}…`;
    try {
      const r = await call(name, { params: sidParams(sid), body });
      status.textContent = r?.ok === false ? `${label}: ${r.data?.error ?? "refused"}` : `${label}: done`;
      after?.(r);
    } catch (err) {
      status.textContent = `${label}: ${err.message}`;
    }
  };
  $("#act-end").addEventListener("click", () => {
    const whose = watching ? `${a?.student_username ?? "the student"}'s attempt` : "this attempt";
    if (!confirm(`End ${whose}? It will be scored as it stands.`)) return;
    act("End", "end", undefined, () => { sender?.stop(); showEnded(); });
  });
  if (watching) {
    $("#act-pause").addEventListener("click", () => {
      if (stream.paused) act("Resume", "resume");
      else act("Pause", "pause");
    });
    return;
  }
  const flash = (on, off, seconds) => {
    if (!gl) return; // nothing to show without the 3D view
    on(); view.requestRender(); setTimeout(() => { off(); view.requestRender(); }, seconds * 1000);
  };
  const dispense = () => act("Dispense", "dispense", {}, () =>
    flash(() => live.setDispensing(true), () => live.setDispensing(false), DISPENSE_SHOW_S));
  const cure = () => {
    const light = live ? live.defaultLightPose()
      : defaultLightPose(...(bounds ?? [[0, 0, 0], [0, 0, 0]]));
    act("Cure", "cure", { light_position: light.position, light_direction: light.direction }, (r) =>
      flash(() => live.setCuring(light.position, light.direction), () => live.setCuring(null),
        r?.data?.duration_s ?? CURE_SHOW_S));
  };
  $("#act-dispense").addEventListener("click", dispense);
  $("#act-cure").addEventListener("click", cure);
  $("#act-reset").addEventListener("click", () => act("Reset", "reset", undefined, () => { needSync = true; }));
  window.addEventListener("keydown", (e) => {
    const t = e.target;
    if (t instanceof HTMLInputElement || t instanceof HTMLSelectElement || t instanceof HTMLTextAreaElement) return;
    if (e.key === "d") dispense();
    else if (e.key === "c") cure();
  });
}
