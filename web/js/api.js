// api.js: the hub's REST API as seen by the pages. Operations are found by their stable
// OpenAPI operation ids in /api/openapi.json (method and path come from the server, not
// from this file); the table OPS names the ones the pages use. Adds the JWT, decodes JSON,
// turns errors into ApiError with the hub's detail, and sends an expired or refused login
// (no token left, or a 401) to the login page.

import { loadAuth, loginExpired } from "./auth.js";
import { detailText } from "./errors.js";

// page's name -> candidate operation ids (first one the server has wins).
export const OPS = {
  me: ["read_user_me"],
  exercises: ["list_exercises"],
  exercise: ["read_exercise"],
  cohorts: ["list_cohorts"],
  cohort: ["read_cohort"],
  createCohort: ["create_cohort"],
  renameCohort: ["update_cohort"],
  deleteCohort: ["delete_cohort"],
  addMember: ["add_cohort_member"],
  removeMember: ["remove_cohort_member"],
  assign: ["create_assignment"],
  assignments: ["list_assignments"],
  unassign: ["delete_assignment"],
  startSession: ["start_session"],
  sessions: ["list_sessions"], // AttemptPublic[]; ?live=true for running/paused only
  session: ["read_session"], // SessionState
  pose: ["drive_session"],
  dispense: ["dispense_session"],
  cure: ["cure_session"],
  reset: ["reset_session"],
  end: ["end_session"],
  pause: ["pause_session"],
  resume: ["resume_session"],
  scores: ["read_scores"],
  series: ["read_series"], // AttemptSeries of a session id
  seriesCsv: ["export_series_csv"],
  feedback: ["list_feedback"], // FeedbackPublic[] of a session id, oldest first
  addFeedback: ["add_feedback"],
  editFeedback: ["edit_feedback"],
  deleteFeedback: ["delete_feedback"],
  readFeedback: ["read_feedback"], // the attempt's student opened its notes
  studentProgress: ["student_progress"],
  studentCsv: ["export_student_csv"],
  cohortReport: ["cohort_report"],
  cohortCsv: ["export_cohort_csv"],
  users: ["list_users"],
  createUser: ["create_user"],
  updateUser: ["update_user"], // rename, deactivate, reactivate
  resetPassword: ["reset_user_password"],
  startReplay: ["start_replay"], // ReplayStarted: re-simulate a recorded attempt
  replay: ["read_replay"],
  pauseReplay: ["pause_replay"],
  resumeReplay: ["resume_replay"],
  seekReplay: ["seek_replay"],
  endReplay: ["end_replay"],
};

export class ApiError extends Error {
  constructor(status, detail) {
    super(detailText(detail));
    this.status = status;
    this.detail = detail;
  }
}

let specPromise = null;

async function operations() {
  if (!specPromise) {
    specPromise = fetch("/api/openapi.json").then(async (res) => {
      if (!res.ok) throw new ApiError(res.status, "cannot read /api/openapi.json");
      const spec = await res.json();
      const ops = new Map();
      for (const [path, item] of Object.entries(spec.paths ?? {})) {
        for (const [method, op] of Object.entries(item)) {
          if (op && op.operationId) ops.set(op.operationId, { method: method.toUpperCase(), path, op });
        }
      }
      return ops;
    }).catch((err) => { specPromise = null; throw err; });
  }
  return specPromise;
}

/** The {method, path} of a page operation name, or null when the server lacks it. */
export async function resolve(name) {
  const ops = await operations();
  for (const id of OPS[name] ?? [name]) if (ops.has(id)) return ops.get(id);
  return null;
}

export async function has(name) {
  try { return (await resolve(name)) !== null; } catch { return false; }
}

// Path parameters by name; params not in the path are ignored (pass several spellings).
function fillPath(path, params, query) {
  const url = path.replace(/\{(\w+)\}/g, (_, k) => {
    if (params[k] === undefined) throw new Error(`missing path parameter ${k} for ${path}`);
    return encodeURIComponent(params[k]);
  });
  const q = new URLSearchParams();
  for (const [k, v] of Object.entries(query)) {
    if (v !== undefined && v !== null) q.append(k, v);
  }
  const qs = q.toString();
  return qs ? `${url}?${qs}` : url;
}

function expired() {
  loginExpired();
  return new ApiError(401, "Your login expired: log in again.");
}

/** Call an operation: params fill the path, query the query string, body is JSON. */
export async function call(name, { params = {}, query = {}, body = undefined, signal } = {}) {
  const op = await resolve(name);
  if (!op) throw new ApiError(404, `this server has no ${name} operation (${(OPS[name] ?? [name]).join(", ")})`);
  const auth = loadAuth();
  // Every page that calls the API has logged in (requireLogin), so no token here means it
  // ran out while the page was open: asking without one could only be refused.
  if (!auth) throw expired();
  const headers = { Authorization: `Bearer ${auth.token}` };
  if (body !== undefined) headers["Content-Type"] = "application/json";
  const res = await fetch(fillPath(op.path, params, query), {
    method: op.method, headers, signal, body: body === undefined ? undefined : JSON.stringify(body),
  });
  if (res.status === 401) throw expired(); // run out on the hub's clock, or revoked
  const text = await res.text();
  let data = null;
  if (text) { try { data = JSON.parse(text); } catch { data = text; } }
  if (!res.ok) throw new ApiError(res.status, data?.detail ?? data ?? `HTTP ${res.status}`);
  return data;
}

/** Whether the hub still takes this tab's login; when it does not, call() has already
 *  sent the page to the login. Other failures (the hub unreachable) count as holding. */
export async function loginHolds() {
  try { await call("me"); return true; } catch (err) { return err.status !== 401; }
}

/** Absolute ws:// or wss:// URL of a WebSocket path on this origin with the JWT added. */
export function wsUrl(path, extra = {}) {
  const auth = loadAuth();
  const u = new URL(path, location.href);
  u.protocol = location.protocol === "https:" ? "wss:" : "ws:";
  if (auth) u.searchParams.set("token", auth.token);
  for (const [k, v] of Object.entries(extra)) u.searchParams.set(k, v);
  return u.toString();
}
