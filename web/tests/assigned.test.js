// assigned.test.js: where a student's assignments stand in the picker: done only by an
// attempt finished after the assignment, overdue only once the due day has passed, the
// most pressing first, one row per exercise.

import { test } from "node:test";
import assert from "node:assert/strict";

const { assignedExercises, assignedLine } = await import("../js/assigned.js");

const DAY = 86400;
const T0 = 1_800_000_000; // an assignment's creation
const EXERCISES = [
  { name: "class1", title: "Class I" }, { name: "class2", title: "Class II" },
  { name: "box", title: "Box" },
];
const assign = (exercise, due, created = T0) => ({ exercise, due_at: due, created_at: created });
const attempt = (exercise, status, started, ended = started + 600) =>
  ({ exercise, status, started_at: started, ended_at: ended });

test("done needs a finished attempt begun after the assignment", () => {
  const rows = assignedExercises([assign("class1", T0 + 7 * DAY)], [
    attempt("class1", "ended", T0 - DAY), // before it was assigned
    attempt("class1", "interrupted", T0 + DAY), // not finished
  ], EXERCISES, T0 + 2 * DAY);
  assert.equal(rows[0].done, false);
  const done = assignedExercises([assign("class1", T0 + 7 * DAY)],
    [attempt("class1", "idle_ended", T0 + 3 * DAY)], EXERCISES, T0 + 4 * DAY);
  assert.equal(done[0].done, true);
  assert.equal(done[0].doneAt, T0 + 3 * DAY + 600);
});

test("overdue only after the whole due day", () => {
  const due = T0 + 5 * DAY; // the day's UTC midnight
  const at = (now) => assignedExercises([assign("class1", due)], [], EXERCISES, now)[0].overdue;
  assert.equal(at(due + DAY / 2), false);
  assert.equal(at(due + DAY + 1), true);
  assert.equal(assignedExercises([assign("class1", null)], [], EXERCISES, due * 2)[0].overdue, false);
});

test("to-do first by due date, undated last, done at the end", () => {
  const rows = assignedExercises([
    assign("box", null), assign("class2", T0 + 9 * DAY), assign("class1", T0 + 3 * DAY),
  ], [attempt("class1", "ended", T0 + DAY)], EXERCISES, T0 + 2 * DAY);
  assert.deepEqual(rows.map((r) => r.exercise), ["class2", "box", "class1"]);
});

test("one row per exercise, with the earlier due date; unknown exercises left out", () => {
  const rows = assignedExercises([
    assign("class1", T0 + 9 * DAY), assign("class1", T0 + 4 * DAY, T0 + DAY), assign("gone", T0),
  ], [], EXERCISES, T0);
  assert.equal(rows.length, 1);
  assert.equal(rows[0].dueAt, T0 + 4 * DAY);
});

test("the picker's line", () => {
  const fmt = (s) => `D${(s - T0) / DAY}`;
  assert.equal(assignedLine({ title: "Class I", done: false, dueAt: T0 + 2 * DAY, overdue: true }, fmt, fmt),
    "Class I · due D2 · overdue");
  assert.equal(assignedLine({ title: "Box", done: false, dueAt: null, overdue: false }, fmt, fmt),
    "Box · no due date");
  assert.equal(assignedLine({ title: "Box", done: true, doneAt: T0 + DAY }, fmt, fmt), "Box · done D1");
});
