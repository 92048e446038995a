// gauge.js: the tool-force gauge of the HUD, an SVG dial from 0 to twice the excessive
// force with the material's clinical range marked in green and the excessive zone in red.

import { bandText } from "./clinical.js";

const NS = "http://www.w3.org/2000/svg";
const A0 = Math.PI * 0.8, A1 = Math.PI * 2.2; // dial sweep (radians, clockwise from +x)

function el(name, attrs) {
  const e = document.createElementNS(NS, name);
  for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
  return e;
}

function arc(cx, cy, r, a, b) {
  const p = (t) => [cx + r * Math.cos(t), cy + r * Math.sin(t)];
  const [x0, y0] = p(a), [x1, y1] = p(b);
  return `M ${x0} ${y0} A ${r} ${r} 0 ${b - a > Math.PI ? 1 : 0} 1 ${x1} ${y1}`;
}

export class ForceGauge {
  constructor(container) {
    this.svg = el("svg", { viewBox: "0 0 120 100", class: "gauge", role: "img", "aria-label": "tool force" });
    container.appendChild(this.svg);
    this.value = 0;
    this.setRange({ low: 2, high: 8, excessive: 10 });
  }

  setRange(range) {
    this.range = range;
    this.max = range.excessive * 1.6;
    const s = this.svg;
    s.innerHTML = "";
    const ang = (v) => A0 + (A1 - A0) * Math.min(Math.max(v / this.max, 0), 1);
    s.appendChild(el("path", { d: arc(60, 58, 44, A0, A1), class: "gauge-track" }));
    s.appendChild(el("path", { d: arc(60, 58, 44, ang(range.low), ang(range.high)), class: "gauge-ok" }));
    s.appendChild(el("path", { d: arc(60, 58, 44, ang(range.excessive), A1), class: "gauge-bad" }));
    this.needle = el("line", { x1: 60, y1: 58, x2: 60, y2: 20, class: "gauge-needle" });
    s.appendChild(this.needle);
    s.appendChild(el("circle", { cx: 60, cy: 58, r: 4, class: "gauge-hub" }));
    this.text = el("text", { x: 60, y: 86, "text-anchor": "middle", class: "gauge-value" });
    s.appendChild(this.text);
    const label = el("text", { x: 60, y: 97, "text-anchor": "middle", class: "gauge-label" });
    label.textContent = `clinical ${bandText(range)}`;
    s.appendChild(label);
    this._ang = ang;
    this.set(this.value);
  }

  /** Show a force magnitude in N. */
  set(newtons) {
    this.value = newtons;
    const a = this._ang(newtons);
    this.needle.setAttribute("x2", 60 + 38 * Math.cos(a));
    this.needle.setAttribute("y2", 58 + 38 * Math.sin(a));
    this.text.textContent = `${newtons.toFixed(2)} N`;
    const zone = newtons >= this.range.excessive ? "bad" : newtons >= this.range.low && newtons <= this.range.high ? "ok" : "off";
    this.svg.dataset.zone = zone;
    this.svg.dataset.value = newtons.toFixed(4);
  }
}
