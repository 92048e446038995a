// roster.js: the tutor dashboard's "Students" card: the students of one of the tutor's
// cohorts, adding a student to it, a new password for one who forgot theirs, and
// deactivating (logins refused, every attempt kept in the reports) or reactivating,
// moving one to another cohort or taking one out of it; a new cohort. An admin sees and adds the cohort's
// tutors there too, and every account of the lab under "every account".

import { call } from "./api.js";
import { $ } from "./page.js";

/**
 * Fill the card for these cohorts. onChange(cohort?, what?) runs after a member was added,
 * (de)activated or removed, or a cohort made (what: "made"), renamed or deleted, so the
 * page's other lists can follow.
 */
export function initRoster(cohorts, role, selfId, onChange = () => {}) {
  const select = $("#roster-cohort");
  const admin = role === "admin";
  const ALL = "all"; // an admin's view of every account, in a cohort or not
  for (const c of cohorts) select.add(new Option(c.name, c.id));
  if (admin) select.add(new Option("every account", ALL));
  $("#new-role-label").hidden = !admin;
  const status = (text) => { $("#roster-status").textContent = text; };
  const everyAccount = () => select.value === ALL;
  const cohortId = () => (everyAccount() ? null : Number(select.value));
  let resetFor = null; // the student the password form is open for

  async function refresh() {
    const body = $("#students tbody");
    body.innerHTML = "";
    $("#add-student-form").hidden = !select.value;
    $("#cohort-actions").hidden = !select.value || everyAccount();
    if (!select.value) {
      $("#no-students").textContent = "No cohort yet: make one below.";
      $("#no-students").hidden = false;
      return;
    }
    $("#no-students").textContent = "No students in this cohort yet.";
    const members = everyAccount() ? await call("users", { query: { limit: 1000 } })
      : (await call("cohort", { params: { cohort_id: cohortId() } })).members;
    // a tutor manages the students; an admin every member (admins, then tutors first)
    const rank = { admin: 0, tutor: 1, student: 2 };
    const shown = members.filter((m) => m.role === "student" || admin)
      .sort((a, b) => rank[a.role] - rank[b.role]);
    $("#no-students").hidden = shown.length > 0;
    for (const s of shown) body.appendChild(row(s));
  }

  function row(s) {
    const tr = document.createElement("tr");
    tr.dataset.user = s.username;
    const state = s.is_active ? "active" : "deactivated";
    for (const v of [s.full_name || "–", s.username, s.role === "student" ? state : `${s.role} · ${state}`]) {
      tr.insertCell().textContent = v;
    }
    if (!s.is_active) tr.className = "inactive";
    const actions = tr.insertCell();
    if (s.role === "student") {
      const link = document.createElement("a");
      link.href = `/report.html?student=${s.id}`;
      link.textContent = "report";
      actions.append(link, " ");
    }
    if (s.id === selfId) return tr; // one's own password goes through the login's form
    const pw = button("New password", "reset", () => openReset(s));
    const toggle = s.is_active
      ? button("Deactivate", "deactivate danger", () => setActive(s, false))
      : button("Reactivate", "reactivate", () => setActive(s, true));
    actions.append(pw, " ", toggle);
    if (everyAccount()) return tr;
    const others = [...select.options].filter((o) => o.value !== select.value && o.value !== ALL);
    if (s.role === "student" && others.length) actions.append(" ", moveSelect(s, others));
    actions.append(" ", button("Remove", "remove danger", () => removeFromCohort(s)));
    return tr;
  }

  // A student who left the course (or was added by mistake): out of this cohort, the
  // account and every attempt kept (deactivating is what refuses the logins).
  async function removeFromCohort(s) {
    const who = s.full_name || s.username;
    const cohort = select.options[select.selectedIndex].textContent;
    if (!confirm(`Remove ${who} from ${cohort}? The account and its attempts stay; you no longer see them unless they are in another of your cohorts.`)) return;
    try {
      await call("removeMember", { params: { cohort_id: cohortId(), user_id: s.id } });
      status(`${who} removed from ${cohort}`);
      await refresh();
      onChange();
    } catch (err) { status(err.message); }
  }

  // A student changing cohort (a repeat year, a group swap): added to the other cohort,
  // then taken out of this one; their attempts follow them (reports are per student).
  function moveSelect(s, others) {
    const move = document.createElement("select");
    move.className = "move";
    move.setAttribute("aria-label", `Move ${s.username} to another cohort`);
    move.add(new Option("move to…", ""));
    for (const o of others) move.add(new Option(o.textContent, o.value));
    move.addEventListener("change", async () => {
      if (!move.value) return;
      const target = move.options[move.selectedIndex].textContent;
      const who = s.full_name || s.username;
      try {
        await call("addMember", { params: { cohort_id: Number(move.value) }, body: { user_id: s.id } });
        await call("removeMember", { params: { cohort_id: cohortId(), user_id: s.id } });
        status(`${who} moved to ${target}`);
        await refresh();
        onChange();
      } catch (err) { status(err.message); move.value = ""; }
    });
    return move;
  }

  function button(text, cls, onClick) {
    const b = document.createElement("button");
    b.type = "button"; b.textContent = text; b.className = cls;
    b.addEventListener("click", onClick);
    return b;
  }

  async function setActive(s, active) {
    const who = s.full_name || s.username;
    if (!active && !confirm(`Deactivate ${who}? They can no longer log in; their attempts stay in the reports.`)) return;
    try {
      await call("updateUser", { params: { user_id: s.id }, body: { is_active: active } });
      status(`${who} ${active ? "reactivated" : "deactivated"}`);
      await refresh();
      onChange();
    } catch (err) { status(err.message); }
  }

  function openReset(s) {
    resetFor = s;
    $("#password-for").textContent = `New password for ${s.full_name || s.username}`;
    $("#password-form").hidden = false;
    $("#reset-password").value = "";
    $("#reset-password").focus();
  }

  $("#password-cancel").addEventListener("click", () => { $("#password-form").hidden = true; resetFor = null; });
  $("#password-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    if (!resetFor) return;
    const who = resetFor.full_name || resetFor.username;
    try {
      await call("resetPassword", { params: { user_id: resetFor.id },
        body: { new_password: $("#reset-password").value } });
      $("#password-form").hidden = true;
      resetFor = null;
      status(`new password set for ${who}: their earlier logins are signed out`);
    } catch (err) { status(err.message); }
  });

  $("#add-student-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    try {
      const u = await call("createUser", { body: {
        username: $("#new-username").value.trim(), full_name: $("#new-fullname").value.trim(),
        password: $("#new-password").value, role: admin ? $("#new-role").value : "student",
        cohort_id: cohortId(),
      } });
      $("#add-student-form").reset();
      status(`added ${u.full_name || u.username}`);
      await refresh();
      onChange();
    } catch (err) { status(err.message); }
  });

  $("#new-cohort-form").addEventListener("submit", async (ev) => {
    ev.preventDefault();
    try {
      const c = await call("createCohort", { body: { name: $("#new-cohort").value.trim() } });
      select.insertBefore(new Option(c.name, c.id), select.querySelector(`option[value="${ALL}"]`));
      select.value = String(c.id);
      $("#new-cohort-form").reset();
      onChange(c, "made"); // offered for assignments at once
      status(`cohort ${c.name} made: add its students below`);
      await refresh();
    } catch (err) { status(err.message); }
  });

  // A typo in a cohort's name, a finished year: rename it, or delete it once no student
  // is left in it (the hub refuses before; attempts belong to students and stay).
  $("#rename-cohort").addEventListener("click", async () => {
    const option = select.options[select.selectedIndex];
    const name = prompt(`New name for ${option.textContent}`, option.textContent);
    if (name === null || name.trim() === option.textContent) return;
    try {
      const c = await call("renameCohort", { params: { cohort_id: cohortId() }, body: { name } });
      const before = option.textContent;
      option.textContent = c.name;
      onChange(c, "renamed"); // the page's other pickers follow at once
      status(`${before} is now ${c.name}`);
    } catch (err) { status(err.message); }
  });
  $("#delete-cohort").addEventListener("click", async () => {
    const option = select.options[select.selectedIndex];
    if (!confirm(`Delete the cohort ${option.textContent}? Its assignments go with it; its students' attempts stay.`)) return;
    try {
      await call("deleteCohort", { params: { cohort_id: cohortId() } });
      const gone = { id: Number(option.value), name: option.textContent };
      option.remove();
      onChange(gone, "deleted"); // the page's other pickers drop it at once
      status(`cohort ${gone.name} deleted`);
      await refresh();
    } catch (err) { status(err.message); }
  });

  select.addEventListener("change", () => { status(""); refresh().catch((err) => status(err.message)); });
  return refresh().catch((err) => status(err.message));
}
