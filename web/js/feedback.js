// feedback.js: tutors' written feedback on an attempt, in the progress report: the notes
// (who wrote them, when, what), and for tutors and admins a box to add one, correct their
// own, and delete their own (an admin: any); the student's picker links the attempts that
// have some. Text is shown as text, never as HTML.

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

/** The student's attempts their tutors wrote feedback on, latest first (the picker's
 *  notice links the first few to the report). */
export function attemptsWithFeedback(attempts, n = 3) {
  return attempts.filter((a) => a.feedback_count > 0)
    .sort((a, b) => b.started_at - a.started_at).slice(0, n);
}

export class FeedbackPanel {
  /** root: the #feedback-box section; onCount(sessionId, n) after a note comes or goes. */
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

  async show(sessionId) {
    this.sessionId = sessionId;
    this.startEdit(null);
    this.status.textContent = "";
    this.render(await call("feedback", { params: sidParams(sessionId) }));
  }

  render(notes) {
    this.notes = notes;
    const list = $("#feedback-list", this.root);
    list.replaceChildren(...notes.map((n) => this.item(n)));
    $("#no-feedback", this.root).hidden = notes.length > 0;
    this.onCount(this.sessionId, notes.length);
  }

  item(note) {
    const li = document.createElement("li");
    li.dataset.id = String(note.id);
    const head = document.createElement("p");
    head.className = "hint";
    head.textContent = authorLine(note);
    const body = document.createElement("p");
    body.className = "feedback-text";
    body.textContent = note.text;
    li.append(head, body);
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
