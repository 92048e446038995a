// live_view.js: one interactive canvas showing a LiveScene: WebGLRenderer, OrbitControls
// (orbit, pan, zoom), resize handling, and a render loop that draws only when something
// changed (new particles, tool moved, camera moved, toggles). Counts rendered frames for
// the HUD's fps and for the browser tests.

import * as THREE from "three";
import { OrbitControls } from "three/addons/controls/OrbitControls.js";
import { updatePixelScale } from "./paste_material.js";

export class LiveView {
  /** @param {HTMLElement} container  @param {import('./live_scene.js').LiveScene} live */
  constructor(container, live, { preserveDrawingBuffer = Boolean(window.__fillsimCapture) } = {}) {
    this.container = container;
    this.live = live;
    // A drawing buffer kept after compositing costs a copy per frame on some GPUs, so it is
    // kept only for what reads the canvas back after a render (the browser tests set
    // window.__fillsimCapture before the page loads).
    this.renderer = new THREE.WebGLRenderer({ antialias: true, preserveDrawingBuffer });
    this.renderer.setPixelRatio(Math.min(window.devicePixelRatio, 2));
    this.renderer.domElement.className = "view-canvas";
    container.appendChild(this.renderer.domElement);
    this.controls = new OrbitControls(live.camera, this.renderer.domElement);
    this.controls.enableDamping = false;
    this.controls.addEventListener("change", () => this.requestRender());
    this.dirty = true;
    this.renders = 0;
    this.fps = 0;
    this._fpsCount = 0;
    this._fpsT0 = performance.now();
    this._beforeRender = [];
    this._resize = () => this.resize();
    window.addEventListener("resize", this._resize);
    new ResizeObserver(this._resize).observe(container);
    this.resize();
    this._loop = this._loop.bind(this);
    this._raf = requestAnimationFrame(this._loop);
  }

  /** Aim the orbit at the scene after its STATIC arrived. */
  frameScene() {
    this.controls.target.copy(this.live.center);
    this.live.resetCamera();
    this.controls.update();
    this.requestRender();
  }

  /** A callback run before each render that may return true to keep rendering. */
  onBeforeRender(fn) { this._beforeRender.push(fn); }

  requestRender() { this.dirty = true; }

  resize() {
    const w = Math.max(this.container.clientWidth, 1), h = Math.max(this.container.clientHeight, 1);
    this.renderer.setSize(w, h, false);
    this.live.camera.aspect = w / h;
    this.live.camera.updateProjectionMatrix();
    const px = h * this.renderer.getPixelRatio();
    for (const m of this.live.materials()) updatePixelScale(m, this.live.camera, px);
    this.requestRender();
  }

  _loop(now) {
    this._raf = requestAnimationFrame(this._loop);
    for (const fn of this._beforeRender) if (fn(now)) this.dirty = true;
    if (this.live.syncParticles()) this.dirty = true;
    if (!this.dirty) return;
    this.dirty = false;
    const px = this.renderer.domElement.height;
    for (const m of this.live.materials()) updatePixelScale(m, this.live.camera, px);
    this.renderer.render(this.live.scene, this.live.camera);
    this.renders++;
    this._fpsCount++;
    if (now - this._fpsT0 >= 1000) {
      this.fps = (this._fpsCount * 1000) / (now - this._fpsT0);
      this._fpsCount = 0;
      this._fpsT0 = now;
    }
  }

  /** Screen position (CSS px, relative to the canvas) of a world point. */
  toScreen(v) {
    const p = v.clone().project(this.live.camera);
    const r = this.renderer.domElement.getBoundingClientRect();
    return { x: r.left + ((p.x + 1) / 2) * r.width, y: r.top + ((1 - p.y) / 2) * r.height };
  }

  dispose() {
    cancelAnimationFrame(this._raf);
    window.removeEventListener("resize", this._resize);
    this.controls.dispose();
    this.renderer.dispose();
    this.renderer.domElement.remove();
  }
}
