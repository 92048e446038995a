// hud.js: the heads-up display over the student view: force gauge, fill %, voids,
// overfill, time left, connection state and the warnings (excessive force, disconnect,
// server lag). It only writes to the DOM when a shown value changes.

import { ForceGauge } from "./gauge.js";
import { bandText } from "./clinical.js";

const MM3 = 1e9; // m^3 -> mm^3

export function formatTime(s) {
  if (!Number.isFinite(s) || s < 0) return "–";
  const m = Math.floor(s / 60), r = Math.floor(s % 60);
  return `${m}:${String(r).padStart(2, "0")}`;
}

export class Hud {
  constructor(root) {
    this.root = root;
    this.gauge = new ForceGauge(root.querySelector("[data-hud=gauge]"));
    this.fields = {};
    for (const e of root.querySelectorAll("[data-hud]")) this.fields[e.dataset.hud] = e;
    this.warnings = new Map();
    this.force = 0;
  }

  setRange(range) { this.gauge.setRange(range); }

  _text(name, value) {
    const e = this.fields[name];
    if (e && e.textContent !== value) e.textContent = value;
  }

  /** Values of the latest FRAME. */
  showFrame(f) {
    const tf = f.tool_force;
    this.force = Math.hypot(tf[0], tf[1], tf[2]);
    this.gauge.set(this.force);
    this._text("fill", `${(f.fill * 100).toFixed(1)} %`);
    this._text("voids", `${(f.void_volume * MM3).toFixed(2)} mm³`);
    this._text("overfill", `${(f.overfill_volume * MM3).toFixed(2)} mm³`);
    this._text("time", formatTime(f.time_left));
    this._text("simtime", `${f.sim_time.toFixed(1)} s`);
    this.warn("force", this.force >= this.gauge.range.excessive
      ? `Excessive force: ${this.force.toFixed(1)} N (clinical ${bandText(this.gauge.range)})` : null);
  }

  showStats({ fps, frameRate, particles }) {
    this._text("fps", `${fps.toFixed(0)} fps · ${frameRate.toFixed(0)} frames/s · ${particles} particles`);
  }

  showConnection(status, detail) {
    this._text("connection", detail ? `${status} (${detail})` : status);
    if (this.fields.connection) this.fields.connection.dataset.status = status;
    // Only a drop retries; a refusal is final and is explained by showRefused().
    this.warn("disconnect", status === "reconnecting"
      ? `Disconnected from the server${detail ? ` (${detail})` : ""}; reconnecting by itself` : null);
    this.warn("lag", status === "lagging" ? `Server lag: ${detail}` : null);
  }

  /** The server refused the stream for good (the stream no longer retries). */
  showRefused(reason, { loginExpired = false } = {}) {
    this.warn("refused", loginExpired ? "Your login expired: log in again."
      : `You can't view this session${reason ? ` (${reason})` : ""}.`);
  }

  /** Set (or clear with null) a warning by key; `link` ({href, text}) follows the text. */
  warn(key, message, link = null) {
    const box = this.fields.warnings;
    if (!box) return;
    const had = this.warnings.get(key);
    if (message === null || message === undefined) {
      if (had) { had.remove(); this.warnings.delete(key); }
      return;
    }
    const sig = JSON.stringify([message, link?.href, link?.text]);
    if (had?.dataset.sig === sig) return; // unchanged: no DOM write
    const li = had ?? document.createElement("li");
    li.className = `warning warning-${key}`;
    li.dataset.sig = sig;
    li.textContent = link ? `${message} ` : message;
    if (link) {
      const a = document.createElement("a");
      a.href = link.href;
      a.textContent = link.text;
      li.appendChild(a);
    }
    if (!had) { box.appendChild(li); this.warnings.set(key, li); }
  }
}
