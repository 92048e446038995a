// assigned.js: what a student's tutors assigned to them (their cohorts' assignments) and
// where each stands: done once the student finished an attempt of that exercise after it
// was assigned, overdue when its due date passed without one. The picker lists these
// first and preselects the most pressing.

const FINISHED = new Set(["ended", "idle_ended"]);
const DAY_S = 86400;

/**
 * [{exercise, title, dueAt, done, doneAt, overdue}] for the picker, the ones still to do
 * first (soonest due first, undated last), then the done ones. One row per exercise: two
 * cohorts assigning the same exercise count once, with the earlier due date.
 */
export function assignedExercises(assignments, attempts, exercises, nowS) {
  const titles = new Map(exercises.map((e) => [e.name, e.title]));
  const byExercise = new Map();
  for (const a of assignments) {
    if (!titles.has(a.exercise)) continue; // withdrawn from the lab (not available)
    const seen = byExercise.get(a.exercise);
    const due = a.due_at ?? null;
    if (!seen) {
      byExercise.set(a.exercise, { exercise: a.exercise, since: a.created_at, dueAt: due });
    } else {
      seen.since = Math.min(seen.since, a.created_at);
      if (due !== null && (seen.dueAt === null || due < seen.dueAt)) seen.dueAt = due;
    }
  }
  const rows = [...byExercise.values()].map((r) => {
    const finished = attempts.filter((t) => t.exercise === r.exercise && FINISHED.has(t.status)
      && (t.started_at ?? 0) >= r.since);
    const doneAt = finished.length ? Math.min(...finished.map((t) => t.ended_at ?? t.started_at)) : null;
    // a due date is a day: overdue once that whole day has passed
    const overdue = doneAt === null && r.dueAt !== null && nowS > r.dueAt + DAY_S;
    return { exercise: r.exercise, title: titles.get(r.exercise), dueAt: r.dueAt,
      done: doneAt !== null, doneAt, overdue };
  });
  const dueKey = (r) => (r.dueAt === null ? Infinity : r.dueAt);
  rows.sort((a, b) => (a.done - b.done) || (dueKey(a) - dueKey(b)) || a.title.localeCompare(b.title));
  return rows;
}

/** The line the picker shows for one row; fmtDue and fmtDone format epoch seconds. */
export function assignedLine(row, fmtDue, fmtDone) {
  if (row.done) return `${row.title} · done ${fmtDone(row.doneAt)}`;
  const due = row.dueAt === null ? "no due date" : `due ${fmtDue(row.dueAt)}`;
  return `${row.title} · ${due}${row.overdue ? " · overdue" : ""}`;
}
