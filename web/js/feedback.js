// feedback.js: tutors' written feedback on an attempt, in the progress report: the notes
// (who wrote them, when, what), and for tutors and admins a box to add one, correct their
// own, and delete their own (an admin: any); the student's picker links the attempts that
// have some, new ones first. Opening the report marks its notes read for the student (they
// are marked "new" that time); tutors see whether and when the student read each note.
// Text is shown as text, never as HTML.

import { call } from "./api.js";
import { $, fmtDate, sidParams } from "./page.js";

export const MAX_FEEDBACK = 4000; // FeedbackText in schemas/api.py

export const canWrite = (role) => role === "tutor" || role === "admin";

export const canDelete = (note, auth) => auth.role === "admin" || note.author_id === auth.userId;

/** Only its author corrects a note (an admin deletes instead: the words stay the author's). */
export const canEdit = (note, auth) => canWrite(auth.role) && note.author_id === auth.userId;

/** "tutor Kim Lee, 20/12/2026 14:05" (and "(edited)" once corrected); an author whose
 *  account is gone stays anonymous. */
export function authorLine(note, date = fmtDate) {
  const who = note.author_id === null ? "a former member of the lab"
    : `${note.author_role ?? ""} ${note.author}`.trim();
  return `${who}, ${date(note.created_at)}${note.edited_at ? " (edited)" : ""}`;
}

/** The attempts table's cell: how many notes an attempt has. */
export const countText = (n) => (n > 0 ? `${n} note${n === 1 ? "" : "s"}` : "–");

/** An attempt's notes and how many of them its student has not read: "2 notes (1 new)" to
 *  the student, "2 notes (1 unread)" to their tutors. */
export function attemptNotes(a, student = true) {
  const unread = a.feedback_unread ?? 0;
  const all = countText(a.feedback_count);
  return unread > 0 ? `${all} (${unread} ${student ? "new" : "unread"})` : all;
}

/** For tutors: whether the student has read the note (since it was written or corrected). */
export const readLine = (note, date = fmtDate) =>
  (note.read_at ? `read by the student ${date(note.read_at)}` : "not read by the student yet");

/** The student's attempts their tutors wrote feedback on, those with new notes first, then
 *  latest first (the picker's notice links the first few to the report). */
export function attemptsWithFeedback(attempts, n = 3) {
  const fresh = (a) => ((a.feedback_unread ?? 0) > 0 ? 1 : 0);
  return attempts.filter((a) => a.feedback_count > 0)
    .sort((a, b) => fresh(b) - fresh(a) || b.started_at - a.started_at).slice(0, n);
}

/** A note as a list item: who and when (a "New" badge when fresh; when showRead, whether
 *  the student read it), then its text as text. The report and the live view list them. */
export function noteItem(note, { fresh = false, showRead = false } = {}) {
  const li = document.createElement("li");
  li.dataset.id = String(note.id);
  const head = document.createElement("p");
  head.className = "hint";
  head.textContent = authorLine(note);
  if (fresh) {
    li.classList.add("unread");
    const badge = document.createElement("strong");
    badge.className = "new-note";
    badge.textContent = "New";
    head.prepend(badge, " ");
  } else if (showRead) {
    head.append(` · ${readLine(note)}`);
  }
  const body = document.createElement("p");
  body.className = "feedback-text";
  body.textContent = note.text;
  li.append(head, body);
  return li;
}

export class FeedbackPanel {
  /** root: the #feedback-box section; onCount(sessionId, n, unread) after a note comes or
   *  goes, or the student read them. */
  constructor(root, auth, onCount = () => {}) {
    this.root = root;
    this.auth = auth;
    this.onCount = onCount;
    this.sessionId = null;
    this.editing = null; // the note the box corrects, or null: the box adds one
    this.form = $("#feedback-form", root);
    this.text = $("#feedback-text", root);
    this.status = $("#feedback-status", root);
    this.submit = $("#feedback-add", root);
    this.cancel = $("#feedback-cancel", root);
    this.form.hidden = !canWrite(auth.role);
    this.text.maxLength = MAX_FEEDBACK;
    this.form.addEventListener("submit", (ev) => { ev.preventDefault(); this.save(); });
    this.cancel.addEventListener("click", () => this.startEdit(null));
  }

  /** The notes of an attempt of student studentId; the student opening them reads them. */
  async show(sessionId, studentId) {
    this.sessionId = sessionId;
    this.ownAttempt = studentId === this.auth.userId;
    this.startEdit(null);
    this.status.textContent = "";
    const notes = await call("feedback", { params: sidParams(sessionId) });
    if (sessionId !== this.sessionId) return; // another attempt was picked meanwhile
    this.render(notes); // marked new as they were before this visit
    if (this.ownAttempt && notes.some((n) => n.read_at === null)) {
      await call("readFeedback", { params: sidParams(sessionId) });
      if (sessionId === this.sessionId) this.onCount(sessionId, notes.length, 0);
    }
  }

  render(notes) {
    this.notes = notes;
    const list = $("#feedback-list", this.root);
    list.replaceChildren(...notes.map((n) => this.item(n)));
    $("#no-feedback", this.root).hidden = notes.length > 0;
    this.onCount(this.sessionId, notes.length, notes.filter((n) => n.read_at === null).length);
  }

  item(note) {
    const li = noteItem(note, {
      fresh: this.ownAttempt && note.read_at === null, showRead: canWrite(this.auth.role),
    });
    const head = li.querySelector(".hint");
    const action = (label, className, onClick) => {
      const button = document.createElement("button");
      button.className = `link no-print ${className}`;
      button.textContent = label;
      button.addEventListener("click", onClick);
      head.append(" ", button);
    };
    if (canEdit(note, this.auth)) action("Edit", "", () => this.startEdit(note));
    if (canDelete(note, this.auth)) action("Delete", "danger", () => this.remove(note));
    return li;
  }

  /** The box corrects `note` (its text in the box), or adds a new one (note null). */
  startEdit(note) {
    this.editing = note;
    this.text.value = note ? note.text : "";
    this.submit.textContent = note ? "Save changes" : "Add feedback";
    this.cancel.hidden = !note;
    if (note) this.text.focus();
  }

  async save() {
    const text = this.text.value.trim();
    if (!text) { this.status.textContent = "Write the feedback first."; return; }
    const sid = this.sessionId;
    const editing = this.editing;
    this.status.textContent = "Saving…";
    try {
      const note = editing
        ? await call("editFeedback", { params: { ...sidParams(sid), feedback_id: editing.id }, body: { text } })
        : await call("addFeedback", { params: sidParams(sid), body: { text } });
      if (sid !== this.sessionId) return; // another attempt was picked meanwhile
      this.startEdit(null);
      this.render(editing ? this.notes.map((n) => (n.id === note.id ? note : n)) : [...this.notes, note]);
      this.status.textContent = "Feedback saved: the student sees it in their report.";
    } catch (err) {
      this.status.textContent = `Not saved: ${err.message}`; // the text stays in the box
    }
  }

  async remove(note) {
    if (!window.confirm("Delete this feedback? The student will no longer see it.")) return;
    const sid = this.sessionId;
    try {
      await call("deleteFeedback", { params: { ...sidParams(sid), feedback_id: note.id } });
      if (sid !== this.sessionId) return;
      if (this.editing?.id === note.id) this.startEdit(null);
      this.render(this.notes.filter((n) => n.id !== note.id));
      this.status.textContent = "Feedback deleted.";
    } catch (err) {
      this.status.textContent = `Not deleted: ${err.message}`;
    }
  }
}
