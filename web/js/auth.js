// auth.js: the OAuth2 password flow against the hub (POST /api/auth/token, form-encoded)
// and the JWT kept in sessionStorage for this tab only. Pages call requireLogin() first;
// it sends a visitor without a valid token back to the login page, and sends an open page
// there (saying the login expired) when the token runs out or the hub refuses it.

import { detailText } from "./errors.js";

const KEY = "fillsim.auth";
// The login page shows its "your login expired" notice when its URL ends in this anchor.
export const EXPIRED_ANCHOR = "login-expired";

export function saveAuth(tokenReply) {
  const expiresAt = Date.now() + (tokenReply.expires_in ?? 3600) * 1000;
  const auth = {
    token: tokenReply.access_token, role: tokenReply.role, userId: tokenReply.user_id,
    username: tokenReply.username ?? null, expiresAt,
  };
  sessionStorage.setItem(KEY, JSON.stringify(auth));
  return auth;
}

function storedAuth() {
  try {
    const auth = JSON.parse(sessionStorage.getItem(KEY) ?? "null");
    return auth && auth.token ? auth : null;
  } catch {
    return null;
  }
}

export function loadAuth() {
  const auth = storedAuth();
  return auth && auth.expiresAt > Date.now() ? auth : null;
}

/** Log out: the hub revokes this token (so a copy of it is useless from now on), then
 *  the tab forgets it. A hub that cannot be reached still gets the tab logged out. */
export async function logout() {
  const auth = storedAuth();
  sessionStorage.removeItem(KEY);
  if (auth) {
    try {
      await fetch("/api/auth/logout", {
        method: "POST", headers: { Authorization: `Bearer ${auth.token}` }, keepalive: true,
      });
    } catch { /* offline: the token still runs out by itself */ }
  }
  location.href = "/index.html";
}

function loginUrl(expired) {
  const back = encodeURIComponent(location.pathname + location.search);
  return `/index.html?next=${back}${expired ? `#${EXPIRED_ANCHOR}` : ""}`;
}

let expiring = false;

/** The login ran out or the hub refused it: off to the login page, which says so and
 *  brings the user back here afterwards. Safe to call more than once. */
export function loginExpired() {
  if (expiring) return;
  expiring = true;
  sessionStorage.removeItem(KEY);
  location.href = loginUrl(true);
}

/** Exchange username and password for a JWT; throws an Error with the hub's detail. */
export async function login(username, password) {
  const body = new URLSearchParams({ grant_type: "password", username, password });
  const res = await fetch("/api/auth/token", {
    method: "POST", body,
    headers: { "Content-Type": "application/x-www-form-urlencoded" },
  });
  if (!res.ok) {
    let detail = `HTTP ${res.status}`;
    try { detail = (await res.json()).detail ?? detail; } catch { /* not JSON */ }
    if (res.status === 401 || res.status === 400) detail = "Wrong username or password.";
    throw new Error(detailText(detail));
  }
  const auth = saveAuth(await res.json());
  auth.username = username;
  sessionStorage.setItem(KEY, JSON.stringify(auth));
  return auth;
}

/** The page a role lands on after logging in. */
export function homeFor(role) {
  return role === "student" ? "/student.html" : "/tutor.html";
}

// setTimeout's delay is a signed 32-bit count of ms (~24.8 days); longer ones fire at once.
const MAX_TIMER_MS = 2 ** 31 - 1;

function expireWhenDue(auth) {
  const left = auth.expiresAt - Date.now();
  if (left <= 0) { loginExpired(); return; }
  setTimeout(() => expireWhenDue(auth), Math.min(left, MAX_TIMER_MS));
}

/** The stored login, or a redirect to the login page (returns null then). An open page
 *  goes to the login page by itself when the token's lifetime is over. */
export function requireLogin(roles = null) {
  const auth = loadAuth();
  if (!auth) {
    if (storedAuth()) loginExpired(); // a login this tab had, run out
    else location.href = loginUrl(false);
    return null;
  }
  if (roles && !roles.includes(auth.role)) {
    location.href = homeFor(auth.role);
    return null;
  }
  expireWhenDue(auth);
  return auth;
}
