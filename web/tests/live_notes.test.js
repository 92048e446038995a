// Which of a live attempt's notes the HUD shows, and how long one stays marked new
// (web/js/live_notes.js).
import { test } from "node:test";
import assert from "node:assert/strict";

const { LiveNotes, NEW_FOR_MS, latestNotes } = await import("../js/live_notes.js");

const view = (student) => Object.assign(Object.create(LiveNotes.prototype),
  { student, firstShown: new Map() });

test("the HUD shows the latest three notes, oldest first", () => {
  const notes = [1, 2, 3, 4, 5].map((id) => ({ id }));
  assert.deepEqual(latestNotes(notes).map((n) => n.id), [3, 4, 5]);
  assert.deepEqual(latestNotes(notes.slice(0, 2)).map((n) => n.id), [1, 2]);
  assert.deepEqual(latestNotes([]), []);
});

test("a note stays new to the student for a while after it first showed, though read", () => {
  const v = view(true);
  const note = { id: 7, read_at: null };
  assert.equal(v.isNew(note, 1000), true);
  const read = { ...note, read_at: 1.8e9 }; // the hub has it read from the first showing
  assert.equal(v.isNew(read, 1000 + NEW_FOR_MS - 1), true);
  assert.equal(v.isNew(read, 1000 + NEW_FOR_MS), false);
});

test("a note read before this view opened is not new; nothing is new to a tutor", () => {
  assert.equal(view(true).isNew({ id: 8, read_at: 1.8e9 }, 5), false);
  assert.equal(view(false).isNew({ id: 9, read_at: null }, 5), false);
});

test("a note shown on a hidden page stays new until the page shows, then for a while", () => {
  const v = view(true);
  const note = { id: 10, read_at: null };
  assert.equal(v.isNew(note, 1000, false), true);
  assert.equal(v.isNew(note, 1000 + 10 * NEW_FOR_MS, false), true); // still unseen
  assert.equal(v.isNew(note, 2000 + 10 * NEW_FOR_MS, true), true); // seen: its clock starts
  assert.equal(v.isNew({ ...note, read_at: 1.8e9 }, 2000 + 11 * NEW_FOR_MS, true), false);
});
