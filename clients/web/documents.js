// "Your documents": what this browser knows of the documents it opened — the tokens, title, a
// small thumbnail and when it last saw an edit — kept in localStorage under one key. The tokens
// stay in this browser: they travel only in the websocket's hello and Authorization headers,
// never in a URL.

const KEY = "bg:documents";
const UUID = /^[0-9a-f]{8}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{4}-[0-9a-f]{12}$/;

export function isDocId(s) {
  return typeof s === "string" && UUID.test(s);
}

function readAll() {
  try {
    const all = JSON.parse(localStorage.getItem(KEY) || "{}");
    return all && typeof all === "object" && !Array.isArray(all) ? all : {};
  } catch {
    return {};
  }
}

// Whether the list was kept. Never throws: a full or refused storage must not undo what the
// caller did (a document just created on the server, an edit just applied).
function writeAll(all) {
  const put = () => {
    try {
      localStorage.setItem(KEY, JSON.stringify(all));
      return true;
    } catch {
      return false;
    }
  };
  if (put()) return true;
  // Storage full (thumbnails): keep the tokens, drop the pictures.
  for (const d of Object.values(all)) delete d.thumb;
  return put();
}

// The record of one document ({} if unknown here).
export function getDocument(docId) {
  return readAll()[docId] || {};
}

// Merge `fields` into the document's record. `token` is the one this browser opens it with;
// `edit` and `view` are the share tokens it knows.
export function saveDocument(docId, fields) {
  const all = readAll();
  all[docId] = { ...(all[docId] || {}), ...fields };
  writeAll(all);
  return all[docId];
}

export function forgetDocument(docId) {
  const all = readAll();
  delete all[docId];
  writeAll(all);
}

// Every known document, the most recently edited first.
export function listDocuments() {
  return Object.entries(readAll())
    .map(([docId, d]) => ({ docId, ...d }))
    .filter((d) => isDocId(d.docId) && d.token)
    .sort((a, b) => (b.lastEdit || b.opened || 0) - (a.lastEdit || a.opened || 0));
}

// "3 min ago" style wording for a millisecond timestamp.
export function ago(ms, now = Date.now()) {
  const s = Math.max(0, Math.round((now - ms) / 1000));
  if (s < 60) return "just now";
  const m = Math.round(s / 60);
  if (m < 60) return `${m} min ago`;
  const h = Math.round(m / 60);
  if (h < 24) return `${h} h ago`;
  return new Date(ms).toLocaleDateString();
}
