// attempts.js: an attempt's status as the hub records it (fillsim.schemas.control
// SessionStatus) and the words for how it ended.

/** Statuses of an attempt that is over (the rest are live: running, paused). */
export const FINAL = new Set(["ended", "idle_ended", "interrupted", "failed"]);

/** "This attempt has ended (why)." for the live view; `own`: the student reads it. */
export function endedText(attempt, own) {
  const why = attempt && FINAL.has(attempt.status) ? attempt.end_reason : "";
  if (!why || (own && why === "ended by its student")) return "This attempt has ended.";
  return `This attempt has ended (${why}).`;
}

/** "This attempt was paused by …: its clock has stopped." for the live view; `reason`: the
 * hub's live pause_reason (null while unknown); `own`: the student reads it. */
export function pausedText(reason, own) {
  if (!reason || (own && reason === "paused by its student")) {
    return "This attempt is paused: its clock has stopped.";
  }
  return `This attempt was ${reason}: its clock has stopped.`;
}

/** A live attempt's status for the dashboard's cards: who or what paused it, when the hub
 * knows (without the parenthetical advice meant for the student). */
export function liveStatus(attempt, live) {
  if (live?.paused && live.pause_reason) return live.pause_reason.replace(/ \(.*\)$/, "");
  return attempt.status;
}
