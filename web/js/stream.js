// stream.js: the live WebSocket of one session (/api/sessions/{sid}/frames?token=<jwt>):
// binary messages (one STATIC, then FRAMEs), decoded with wire.js. It reconnects by
// itself with a growing back-off when the socket drops or the server restarts, and says
// what state it is in (connecting, live, lagging, reconnecting, closed) for the HUD.

import { wsUrl } from "./api.js";

const BACKOFF_MS = [250, 500, 1000, 2000, 4000, 5000];
const LAG_MS = 750; // no frame for this long while the session runs: warn "server lag"
// Close codes after which retrying cannot help: no valid token, not yours, no such session,
// not live (ended). 4503 (worker unavailable) and drops retry.
const FINAL_CODES = new Set([1008, 4401, 4403, 4404, 4409]);

export class FrameStream {
  /**
   * @param {import('./wire.js').Wire} wire
   * @param {string} sessionId
   * @param {{onStatic?:Function,onFrame?:Function,onStatus?:Function,onNotes?:Function,path?:string,query?:object}} opts
   */
  constructor(wire, sessionId, opts = {}) {
    this.wire = wire;
    this.sessionId = sessionId;
    this.path = opts.path ?? `/api/sessions/${encodeURIComponent(sessionId)}/frames`;
    this.query = opts.query ?? {};
    this.onStatic = opts.onStatic ?? (() => {});
    this.onFrame = opts.onFrame ?? (() => {});
    this.onStatus = opts.onStatus ?? (() => {});
    // NotesChanged (schemas/api.py): the attempt's notes changed; ask for them again
    this.onNotes = opts.onNotes ?? (() => {});
    this.status = "connecting";
    this.attempt = 0;
    this.framesReceived = 0;
    this.bytesReceived = 0;
    this.decodeErrors = 0;
    this.acksSent = 0;
    this.refusedReceipts = 0;
    this.lastFrameAt = 0;
    this.lastSeq = null;
    this.paused = false;
    this.ended = false;
    this.closed = false;
    this._lagTimer = setInterval(() => this._checkLag(), 250);
    this._connect();
  }

  _setStatus(status, detail = "") {
    if (status === this.status && !detail) return;
    this.status = status;
    this.onStatus(status, detail);
  }

  _connect() {
    if (this.closed) return;
    this._setStatus(this.attempt ? "reconnecting" : "connecting");
    const ws = new WebSocket(wsUrl(this.path, this.query));
    ws.binaryType = "arraybuffer";
    this.ws = ws;
    ws.onopen = () => { this.attempt = 0; };
    ws.onmessage = (ev) => this._message(ev.data);
    ws.onclose = (ev) => {
      if (this.ws !== ws) return;
      this.ws = null;
      if (this.closed) return;
      if (ev.code === 4409) { this.ended = true; this._setStatus("ended", ev.reason); return; }
      if (FINAL_CODES.has(ev.code)) {
        this._setStatus("refused", ev.reason || `closed with code ${ev.code}`);
        return;
      }
      if (this.ended) { this._setStatus("ended"); return; }
      const delay = BACKOFF_MS[Math.min(this.attempt, BACKOFF_MS.length - 1)];
      this.attempt++;
      this._setStatus("reconnecting", `retry in ${(delay / 1000).toFixed(1)} s`);
      this._retry = setTimeout(() => this._connect(), delay);
    };
    ws.onerror = () => { /* onclose follows and retries */ };
  }

  _message(data) {
    if (typeof data === "string") { // NotesChanged, or why the hub refused a receipt
      let text = null;
      try { text = JSON.parse(data); } catch { /* not JSON: told as it came */ }
      if (text && Number.isInteger(text.notes)) { this.onNotes(text.notes); return; }
      this.refusedReceipts++;
      console.warn("FillSim: the frame stream says:", data);
      return;
    }
    this.bytesReceived += data.byteLength;
    let type;
    try {
      type = this.wire.peekType(data);
      if (type === "STATIC") {
        this.onStatic(this.wire.decodeStatic(data));
        this._setStatus("live");
      } else if (type === "FRAME") {
        const frame = this.wire.decodeFrame(data);
        this.framesReceived++;
        this.lastFrameAt = performance.now();
        this.lastSeq = frame.seq;
        this.paused = (frame.flags & (this.wire.flags.FRAME_PAUSED ?? 2)) !== 0;
        this.ended = (frame.flags & (this.wire.flags.FRAME_ENDED ?? 4)) !== 0;
        if (this.status !== "live") this._setStatus(this.ended ? "ended" : "live");
        try {
          this.onFrame(frame);
        } finally { // a page that fails on one frame still takes the next ones
          this._acknowledge(frame.seq);
        }
      }
    } catch (err) {
      this.decodeErrors++;
      console.warn(`FillSim: dropped a ${type ?? "bad"} message:`, err.message);
    }
  }

  // A FrameAck (schemas/api.py) once the frame is applied: the hub then keeps only a
  // couple of frames in flight, so when this page falls behind, the states it missed fold
  // into the next frame on the hub instead of queueing here and showing seconds-old paste.
  _acknowledge(seq) {
    if (this.ws && this.ws.readyState === WebSocket.OPEN) {
      this.ws.send(JSON.stringify({ ack: seq }));
      this.acksSent++;
    }
  }

  _checkLag() {
    if (this.status === "live" && !this.paused && !this.ended && this.lastFrameAt &&
        performance.now() - this.lastFrameAt > LAG_MS) {
      this._setStatus("lagging", `no frame for ${((performance.now() - this.lastFrameAt) / 1000).toFixed(1)} s`);
    } else if (this.status === "lagging" && performance.now() - this.lastFrameAt <= LAG_MS) {
      this._setStatus("live");
    }
  }

  close() {
    this.closed = true;
    clearInterval(this._lagTimer);
    clearTimeout(this._retry);
    if (this.ws) this.ws.close(1000);
    this._setStatus("closed");
  }
}
