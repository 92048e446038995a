// api.test.js: the line a page shows for a refused request: the hub's detail as it is, or
// FastAPI's 422 list field by field (it used to show the list as raw JSON).

import { test } from "node:test";
import assert from "node:assert/strict";

const { ApiError } = await import("../js/api.js");
const { detailText } = await import("../js/errors.js");

test("a string detail is shown as it is", () => {
  assert.equal(new ApiError(409, "that username is taken").message, "that username is taken");
});

test("a 422 list names each field with its message", () => {
  const detail = [
    { type: "string_pattern_mismatch", loc: ["body", "username"], msg: "String should match pattern '^[A-Za-z0-9_.@-]{3,64}$'" },
    { type: "string_too_short", loc: ["body", "password"], msg: "String should have at least 8 characters" },
  ];
  assert.equal(detailText(detail),
    "username: String should match pattern '^[A-Za-z0-9_.@-]{3,64}$'; password: String should have at least 8 characters");
  assert.equal(detailText([{ loc: ["body"], msg: "Value error, name full_name or is_active" }]),
    "Value error, name full_name or is_active");
});

test("anything else is shown as JSON, never [object Object]", () => {
  assert.equal(detailText({ code: 7 }), '{"code":7}');
});
