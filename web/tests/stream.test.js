// The frame socket's text messages (web/js/stream.js): NotesChanged (schemas/api.py)
// reaches the page; anything else is the hub refusing a receipt.
import { test } from "node:test";
import assert from "node:assert/strict";

const { FrameStream } = await import("../js/stream.js");

const stream = () => {
  const told = [];
  const s = Object.assign(Object.create(FrameStream.prototype),
    { onNotes: (n) => told.push(n), refusedReceipts: 0 });
  return { s, told };
};

test("a NotesChanged text tells the page how many changes", () => {
  const { s, told } = stream();
  s._message('{"notes": 3}');
  assert.deepEqual(told, [3]);
  assert.equal(s.refusedReceipts, 0);
});

test("any other text is a refused receipt, not a notes change", () => {
  const { s, told } = stream();
  const warn = console.warn;
  console.warn = () => {};
  try {
    s._message('{"error": "expected a FrameAck: {\\"ack\\": <FRAME seq>}"}');
    s._message("not json");
    s._message('{"notes": "3"}');
  } finally {
    console.warn = warn;
  }
  assert.deepEqual(told, []);
  assert.equal(s.refusedReceipts, 3);
});
