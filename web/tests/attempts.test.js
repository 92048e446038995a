// How the live view words an attempt's end (web/js/attempts.js).
import { test } from "node:test";
import assert from "node:assert/strict";
import { endedText, liveStatus, pausedText } from "../js/attempts.js";

test("an ended attempt says who or what ended it", () => {
  const a = { status: "ended", end_reason: "the exercise's time ran out" };
  assert.equal(endedText(a, true), "This attempt has ended (the exercise's time ran out).");
  assert.equal(endedText({ status: "ended", end_reason: "ended by tutor 'kim'" }, true),
    "This attempt has ended (ended by tutor 'kim').");
});

test("the student is not told that they ended it themselves; a tutor is", () => {
  const a = { status: "ended", end_reason: "ended by its student" };
  assert.equal(endedText(a, true), "This attempt has ended.");
  assert.equal(endedText(a, false), "This attempt has ended (ended by its student).");
});

test("no reason while the hub has not recorded the end", () => {
  assert.equal(endedText(null, true), "This attempt has ended.");
  assert.equal(endedText({ status: "running", end_reason: "" }, false), "This attempt has ended.");
  assert.equal(endedText({ status: "interrupted", end_reason: "" }, false), "This attempt has ended.");
});

test("a paused attempt says who paused it, once the hub knows", () => {
  assert.equal(pausedText("paused by tutor 'kim'", true),
    "This attempt was paused by tutor 'kim': its clock has stopped.");
  assert.equal(pausedText(null, true), "This attempt is paused: its clock has stopped.");
  assert.equal(pausedText("paused by its student", true), "This attempt is paused: its clock has stopped.");
  assert.equal(pausedText("paused by its student", false),
    "This attempt was paused by its student: its clock has stopped.");
});

test("a dashboard card says who or what paused the attempt", () => {
  const a = { status: "paused" };
  assert.equal(liveStatus(a, { paused: true, pause_reason: "paused by tutor 'kim'" }),
    "paused by tutor 'kim'");
  assert.equal(liveStatus(a, {
    paused: true, pause_reason: "paused without tool input (moving the tool goes on)" }),
  "paused without tool input");
  assert.equal(liveStatus(a, { paused: true, pause_reason: null }), "paused");
  assert.equal(liveStatus({ status: "running" }, { paused: false, pause_reason: null }), "running");
  assert.equal(liveStatus({ status: "running" }, null), "running");
});
