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
