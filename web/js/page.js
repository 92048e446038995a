// page.js: small helpers every page shares: the top bar (who is logged in, log out,
// links by role), element lookup, and showing an error where the user sees it.

import { logout } from "./auth.js";

export const $ = (sel, root = document) => root.querySelector(sel);

export function initTopbar(auth) {
  const who = $("#who");
  if (who) who.textContent = `${auth.username ?? `user ${auth.userId}`} (${auth.role})`;
  $("#logout")?.addEventListener("click", logout);
  const tutorLink = $("#nav-tutor");
  if (tutorLink) tutorLink.hidden = auth.role === "student";
}

export function showError(el, err) {
  if (!el) return;
  el.textContent = err ? (err.message ?? String(err)) : "";
}

export function fmt(v, digits = 2) {
  return v === null || v === undefined || !Number.isFinite(v) ? "–" : v.toFixed(digits);
}

export function fmtDate(epochS) {
  if (!epochS) return "–";
  return new Date(epochS * 1000).toLocaleString(undefined, { dateStyle: "short", timeStyle: "short" });
}

/** A due date: the tutor picks a day, stored as its UTC midnight, so shown as a UTC day
 *  (local time would show the evening before west of Greenwich). */
export function fmtDay(epochS) {
  if (!epochS) return "–";
  return new Date(epochS * 1000).toLocaleDateString(undefined, { timeZone: "UTC", dateStyle: "medium" });
}

/** Session-id path parameters under the spellings a route may use. */
export const sidParams = (sid) => ({ session_id: sid, sid });
