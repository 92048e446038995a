// errors.js: the line a page shows for a hub's refusal (api.js for every call, auth.js for
// the login), so a 422 reads field by field wherever it comes from.

/** A readable line of an error detail: FastAPI's 422 lists what is wrong field by field. */
export function detailText(detail) {
  if (typeof detail === "string") return detail;
  if (Array.isArray(detail)) {
    return detail.map((d) => {
      const where = (d?.loc ?? []).filter((k) => k !== "body").join(".");
      return where ? `${where}: ${d?.msg}` : String(d?.msg ?? JSON.stringify(d));
    }).join("; ");
  }
  return JSON.stringify(detail);
}
