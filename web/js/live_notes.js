// live_notes.js: tutors' notes during a live attempt, in the live view's HUD. A tutor
// watching the attempt writes a short note ("condense the distal corner first"); the
// student's view shows it at once (the frame socket's NotesChanged), marked new until
// seen there, and the tutor's view says when the student read it. The notes are the
// attempt's feedback (feedback.js, /api/sessions/{id}/feedback): they stay in its
// progress report.

import { call } from "./api.js";
import { loadAuth } from "./auth.js";
import { $, sidParams } from "./page.js";
import { MAX_FEEDBACK, canWrite, noteItem } from "./feedback.js";

// Asked for again when the frame socket says they changed; this poll covers a socket
// that is down (it reconnects by itself).
export const POLL_MS = 15_000;
export const SHOWN = 3; // the latest notes in the HUD (all of them in the report)
// A note stays marked new this long after it first showed (its student is busy with the
// tool; the hub has it read from the first showing).
export const NEW_FOR_MS = 30_000;

/** The latest `n` notes, oldest first (as the report lists them). */
export const latestNotes = (notes, n = SHOWN) => notes.slice(Math.max(0, notes.length - n));

export class LiveNotes {
  /** root: the #live-notes section; student: the viewer is the attempt's student. */
  constructor(root, auth, sessionId, { student }) {
    this.root = root;
    this.sid = sessionId;
    this.student = student;
    this.list = $("#live-note-list", root);
    this.form = $("#live-note-form", root);
    this.text = $("#live-note-text", root);
    this.status = $("#live-note-status", root);
    this.form.hidden = student || !canWrite(auth.role);
    this.text.maxLength = MAX_FEEDBACK;
    this.form.addEventListener("submit", (ev) => { ev.preventDefault(); this.send(); });
    this.root.hidden = this.form.hidden; // a student's: once a note comes
    this.sig = null;
    this.timer = null;
    this.firstShown = new Map(); // note id -> when this view first showed it unread
    this.told = 0; // NotesChanged messages of the frame socket
  }

  /** Marked new: unread and not yet seen on a visible page here, or first seen so less
   *  than NEW_FOR_MS ago. */
  isNew(note, now = Date.now(), visible = true) {
    if (!this.student) return false;
    if (!this.firstShown.has(note.id)) {
      if (note.read_at !== null) return false; // read before this view opened
      if (!visible) return true; // not seen yet: its clock starts once the page shows
      this.firstShown.set(note.id, now);
    }
    return now - this.firstShown.get(note.id) < NEW_FOR_MS;
  }

  start() {
    this.refresh();
    this.timer = setInterval(() => this.refresh(), POLL_MS);
  }

  /** The frame socket's NotesChanged: ask now (unless stopped). */
  changed() {
    this.told++;
    if (this.timer !== null) this.refresh();
  }

  /** The attempt ended: the notes stay on screen, no more are asked for or sent. */
  stop() {
    clearInterval(this.timer);
    this.timer = null;
    this.form.hidden = true;
  }

  async refresh() {
    // A login that ran out is the page's to handle (its timer sends the user to log in
    // again, or the next action does): a background round asks nothing without one.
    if (!loadAuth()) return;
    let notes;
    try {
      notes = await call("feedback", { params: sidParams(this.sid) });
    } catch {
      return; // the HUD's connection line tells of a lost server; next round again
    }
    this.render(notes);
    // shown on a visible page: read (still marked new here for NEW_FOR_MS)
    if (this.student && document.visibilityState === "visible" && notes.some((n) => n.read_at === null)) {
      await call("readFeedback", { params: sidParams(this.sid) }).catch(() => {});
    }
  }

  render(notes) {
    const shown = latestNotes(notes);
    const now = Date.now();
    const visible = document.visibilityState === "visible";
    const fresh = new Set(shown.filter((n) => this.isNew(n, now, visible)).map((n) => n.id));
    const sig = JSON.stringify(shown.map((n) => [n.id, n.text, n.edited_at, n.read_at, fresh.has(n.id)]));
    if (sig === this.sig) return; // unchanged: no DOM write every round
    this.sig = sig;
    this.list.replaceChildren(...shown.map((n) => noteItem(n, { fresh: fresh.has(n.id), showRead: !this.student })));
    this.root.hidden = shown.length === 0 && this.form.hidden;
  }

  async send() {
    const text = this.text.value.trim();
    if (!text) { this.status.textContent = "Write the note first."; return; }
    this.status.textContent = "Sending…";
    try {
      await call("addFeedback", { params: sidParams(this.sid), body: { text } });
      this.text.value = "";
      this.status.textContent = "Sent: the student sees it beside their view.";
      await this.refresh();
    } catch (err) {
      this.status.textContent = `Not sent: ${err.message}`; // the text stays in the box
    }
  }
}
