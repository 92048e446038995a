// How the report words a tutor's feedback note and who may delete it (web/js/feedback.js).
import { test } from "node:test";
import assert from "node:assert/strict";

const { attemptNotes, attemptsWithFeedback, authorLine, canDelete, canEdit, canWrite, countText, readLine } =
  await import("../js/feedback.js");

const note = { id: 7, author_id: 3, author: "Kim Lee", author_role: "tutor", created_at: 1.8e9, text: "x" };
const day = () => "15/01/2027 08:00";

test("a note names its author's role and name, and when", () => {
  assert.equal(authorLine(note, day), "tutor Kim Lee, 15/01/2027 08:00");
});

test("a note whose author's account is gone stays, anonymous", () => {
  assert.equal(authorLine({ ...note, author_id: null, author: "", author_role: null }, day),
    "a former member of the lab, 15/01/2027 08:00");
});

test("its author and any admin may delete a note; nobody else", () => {
  assert.equal(canDelete(note, { role: "tutor", userId: 3 }), true);
  assert.equal(canDelete(note, { role: "tutor", userId: 4 }), false);
  assert.equal(canDelete(note, { role: "admin", userId: 1 }), true);
  assert.equal(canDelete(note, { role: "student", userId: 9 }), false);
});

test("tutors and admins write feedback, students read it", () => {
  assert.deepEqual(["student", "tutor", "admin"].map(canWrite), [false, true, true]);
});

test("the attempts table counts an attempt's notes", () => {
  assert.deepEqual([0, 1, 3, undefined].map(countText), ["–", "1 note", "3 notes", "–"]);
});

test("the picker links the latest attempts with feedback, and only those", () => {
  const attempts = [
    { session_id: "a", started_at: 10, feedback_count: 1 },
    { session_id: "b", started_at: 30, feedback_count: 0 },
    { session_id: "c", started_at: 20, feedback_count: 2 },
    { session_id: "d", started_at: 5, feedback_count: 1 },
    { session_id: "e", started_at: 40, feedback_count: 1 },
  ];
  assert.deepEqual(attemptsWithFeedback(attempts).map((a) => a.session_id), ["e", "c", "a"]);
  assert.deepEqual(attemptsWithFeedback([{ session_id: "x", started_at: 1, feedback_count: 0 }]), []);
});

test("a corrected note says so; only its author corrects it", () => {
  assert.equal(authorLine({ ...note, edited_at: 1.8e9 + 60 }, day), "tutor Kim Lee, 15/01/2027 08:00 (edited)");
  assert.equal(canEdit(note, { role: "tutor", userId: 3 }), true);
  assert.equal(canEdit(note, { role: "admin", userId: 1 }), false);
  assert.equal(canEdit(note, { role: "tutor", userId: 4 }), false);
});

test("an attempt's cell says how many of its notes are new to the student", () => {
  assert.equal(attemptNotes({ feedback_count: 3, feedback_unread: 1 }), "3 notes (1 new)");
  assert.equal(attemptNotes({ feedback_count: 2, feedback_unread: 0 }), "2 notes");
  assert.equal(attemptNotes({ feedback_count: 1 }), "1 note"); // an older hub: no read state
  assert.equal(attemptNotes({ feedback_count: 0, feedback_unread: 0 }), "–");
  // to the student's tutors: not yet read
  assert.equal(attemptNotes({ feedback_count: 3, feedback_unread: 1 }, false), "3 notes (1 unread)");
});

test("tutors see whether and when the student read a note", () => {
  assert.equal(readLine({ ...note, read_at: 1.8e9 + 3600 }, day), "read by the student 15/01/2027 08:00");
  assert.equal(readLine({ ...note, read_at: null }, day), "not read by the student yet");
});

test("the picker links attempts with new feedback first, then the latest", () => {
  const attempts = [
    { session_id: "old-new", started_at: 10, feedback_count: 1, feedback_unread: 1 },
    { session_id: "latest", started_at: 40, feedback_count: 2, feedback_unread: 0 },
    { session_id: "mid", started_at: 20, feedback_count: 1, feedback_unread: 0 },
    { session_id: "older-new", started_at: 5, feedback_count: 2, feedback_unread: 2 },
  ];
  assert.deepEqual(attemptsWithFeedback(attempts).map((a) => a.session_id), ["old-new", "older-new", "latest"]);
});
