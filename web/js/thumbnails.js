// thumbnails.js: small live pictures of many sessions for the tutor dashboard with one
// WebGL renderer: each session has its own LiveScene, ParticleStore and low-rate
// FrameStream (?rate=<Hz>); a timer renders the scenes that changed and copies each
// into its card's 2D canvas. Browsers allow only a few WebGL contexts per page, so the
// cards never make their own.

import * as THREE from "three";
import { ParticleStore } from "./particles.js";
import { LiveScene } from "./live_scene.js";
import { FrameStream } from "./stream.js";
import { updatePixelScale } from "./paste_material.js";

const THUMB_W = 320, THUMB_H = 240;
const THUMB_RATE_HZ = 4;

export class ThumbnailGrid {
  constructor(wire) {
    this.wire = wire;
    // Each scene is copied out right after its render, in the same task, while the drawing
    // buffer is still valid: no need to keep it (a copy per frame on some GPUs).
    this.renderer = new THREE.WebGLRenderer({ antialias: true });
    this.renderer.setSize(THUMB_W, THUMB_H, false);
    this.entries = new Map(); // sid -> {live, store, stream, canvas, version, dirty, onStatus}
    this._timer = setInterval(() => this.renderChanged(), 1000 / THUMB_RATE_HZ);
  }

  /** Start showing session `sid` in `canvas` (a 2D canvas); onFrame(frame) for the card. */
  add(sid, canvas, { onFrame = () => {}, onStatus = () => {} } = {}) {
    if (this.entries.has(sid)) return;
    const store = new ParticleStore(this.wire);
    const live = new LiveScene();
    live.setStore(store);
    live.camera.aspect = THUMB_W / THUMB_H;
    live.camera.updateProjectionMatrix();
    const entry = { live, store, canvas, dirty: true, frames: 0, lastFrame: null };
    entry.stream = new FrameStream(this.wire, sid, {
      query: { rate: THUMB_RATE_HZ },
      onStatic: (st) => { live.setStatic(st); store.reset(); live.setStore(store); entry.dirty = true; },
      onFrame: (f) => {
        store.apply(f);
        live.setToolPose(f.tool_position, f.tool_quaternion);
        entry.dirty = true;
        entry.frames++;
        entry.lastFrame = f;
        onFrame(f);
      },
      onStatus,
    });
    this.entries.set(sid, entry);
  }

  remove(sid) {
    const e = this.entries.get(sid);
    if (!e) return;
    e.stream.close();
    this.entries.delete(sid);
  }

  has(sid) { return this.entries.has(sid); }

  renderChanged() {
    for (const e of this.entries.values()) {
      const synced = e.live.syncParticles();
      if (!e.dirty && !synced) continue;
      if (!e.live.hasStatic) continue;
      e.dirty = false;
      for (const m of e.live.materials()) updatePixelScale(m, e.live.camera, THUMB_H);
      this.renderer.render(e.live.scene, e.live.camera);
      const ctx = e.canvas.getContext("2d");
      if (e.canvas.width !== THUMB_W) { e.canvas.width = THUMB_W; e.canvas.height = THUMB_H; }
      ctx.drawImage(this.renderer.domElement, 0, 0);
    }
  }

  dispose() {
    clearInterval(this._timer);
    for (const sid of [...this.entries.keys()]) this.remove(sid);
    this.renderer.dispose();
  }
}
