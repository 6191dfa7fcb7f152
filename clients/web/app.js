// brushgraph's browser client: wires the page to the hub. Plain ES modules, no build step.
// Protocol: docs/protocol.md. Event payloads are checked against the server's exported schema.

import { Channel } from "./connection.js";
import { DetailScale } from "./detail.js";
import { ago, forgetDocument, getDocument, isDocId, listDocuments, saveDocument } from "./documents.js";
import { BaseGeometry, Mirror, outlineChanges } from "./model.js";
import { EventSchema } from "./schema.js";
import { Timeline } from "./timeline.js";
import { View } from "./view.js";

const $ = (id) => document.getElementById(id);

// The brushes as the seed's users asked them to be named.
const BRUSHES = {
  "split.stroke": { name: "Add edges", colour: "#2e9d44", keys: ["a", "s"] },
  "merge.stroke": { name: "Remove edges", colour: "#d0342c", keys: ["r", "m"] },
  "smooth.stroke": { name: "Smooth", colour: "#2f6fd6", keys: ["o"] },
};
const NOTHING_HINT = {
  "split.stroke": "no outline under the stroke stood out; hold Shift to draw one freehand",
  "merge.stroke": "no outline under the stroke could be removed",
  "smooth.stroke": "no outline under the stroke matched it; draw along one",
  "threshold.set": "λ was already at that value",
  undo: "nothing to undo",
  redo: "nothing to redo",
};

// How long the λ slider's arrow keys must rest before the run of presses is committed.
const LAMBDA_KEYS_REST_MS = 600;

const app = {
  schema: null,
  channel: null,
  view: null,
  base: null,
  live: null, // Mirror of the live State
  timeline: new Timeline(), // the History slider's entries: the seqs that changed the drawing
  shown: null, // what is drawn: the live Mirror or a historical one
  scale: null, // the Detail slider's DetailScale, once the hub sent it
  presetChosen: false, // the user picked a drawing: the document's own no longer overrides it
  mode: "live",
  historySeq: null,
  docId: null,
  token: null,
  tokens: {},
  access: null,
  me: null,
  peers: new Map(),
  brush: "split.stroke",
  radius: 6,
  pending: new Map(), // event_id -> envelope of our intents not yet broadcast (or refused)
  welcomed: false,
  strays: [],
  strayIndex: -1,
  lastReport: null,
  lastError: null,
  feedback: [],
};
window.brushgraph = app; // for the browser tests and for curious users
// Image pixel (x, y) to page coordinates (to drive the brushes from tests or scripts).
app.toScreen = (x, y) => {
  const r = app.view.canvas.getBoundingClientRect();
  return [r.left + app.view.panX + x * app.view.zoom, r.top + app.view.panY + y * app.view.zoom];
};

function expose() {
  const b = document.body.dataset;
  b.ready = app.live ? "1" : "0";
  b.mode = app.mode;
  b.seq = app.live ? String(app.live.seq) : "0";
  b.shownSeq = app.shown ? String(app.shown.seq) : "0";
  b.visible = app.shown ? String(app.shown.nVisible) : "0";
  b.lambda = app.shown ? String(app.shown.lambda) : "";
  b.scale = app.scale ? "1" : "0";
  b.preset = $("svg-preset").value;
  b.hash = app.live ? app.live.stateHash : "";
  b.peers = String(app.peers.size);
}

function toast(text, kind = "info", colour = null) {
  const el = document.createElement("div");
  el.className = `toast ${kind}`;
  el.textContent = text;
  if (colour) el.style.borderLeftColor = colour;
  $("toasts").appendChild(el);
  app.feedback.push({ text, kind });
  setTimeout(() => el.remove(), kind === "info" || kind === "peer" ? 3500 : 6000);
  return el;
}

// The name others see: chosen in the header, kept in this browser.
function myName() {
  let name = localStorage.getItem("bg:name");
  if (!name) {
    name = `guest-${Math.random().toString(36).slice(2, 6)}`;
    localStorage.setItem("bg:name", name);
  }
  return name;
}

function setMyName(name) {
  name = name.trim().slice(0, 40);
  if (!name || name === myName()) return;
  localStorage.setItem("bg:name", name);
  if (app.channel) {
    // The hub takes the name from hello: rejoin (with the last seq, so nothing is missed).
    app.channel.name = name;
    if (app.channel.ws) app.channel.ws.close();
  }
  toast(`Others now see you as ${name}`);
}

// -- start: a share link, or the create form ------------------------------------------------

function readHash() {
  const h = new URLSearchParams(location.hash.slice(1));
  return { doc: h.get("doc"), token: h.get("token"), name: h.get("name") };
}

async function main() {
  app.schema = await EventSchema.load();
  // A link pasted into this tab changes only the part after #: open what it names.
  window.addEventListener("hashchange", () => location.reload());
  const { doc, token, name } = readHash();
  if (name) localStorage.setItem("bg:name", name);
  $("my-name").value = myName();
  $("my-name").addEventListener("change", (e) => setMyName(e.target.value));
  if (!doc) {
    $("create-form").addEventListener("submit", createDocument);
    renderDocumentList();
    return;
  }
  if (!isDocId(doc)) {
    return showProblem(
      "This link does not name a document",
      "A brushgraph link looks like …/#doc=<document id>&token=<token>. Ask for the link again.",
    );
  }
  if (token) {
    saveDocument(doc, { token, opened: Date.now() });
    history.replaceState(null, "", `#doc=${doc}`); // the token leaves the address bar
  }
  const stored = getDocument(doc);
  if (!stored.token) {
    return showProblem(
      "This browser has no key for this document",
      "Open the full share link (it ends in &token=…) once in this browser, then this address works too.",
    );
  }
  openDocument(doc, stored);
}

// The start page's list of the documents this browser has opened.
function renderDocumentList() {
  const docs = listDocuments();
  $("my-docs").hidden = docs.length === 0;
  const list = $("doc-list");
  list.replaceChildren();
  for (const d of docs) {
    const li = document.createElement("li");
    li.className = "doc";
    li.dataset.doc = d.docId;
    const a = document.createElement("a");
    a.href = `#doc=${d.docId}`; // the id only: the key stays in localStorage
    const img = document.createElement("img");
    img.alt = "";
    if (d.thumb) img.src = d.thumb;
    const title = document.createElement("span");
    title.className = "doc-title";
    title.textContent = d.title || "untitled";
    const meta = document.createElement("span");
    meta.className = "doc-meta";
    const when = d.lastEdit ? `edited ${ago(d.lastEdit)}` : `opened ${ago(d.opened || Date.now())}`;
    meta.textContent = `${when}${d.seq ? ` · ${d.seq} events` : ""}${d.access === "view" ? " · view only" : ""}`;
    a.append(img, title, meta);
    const forget = document.createElement("button");
    forget.className = "forget";
    forget.textContent = "Forget";
    forget.title = "Remove from this list (the document stays on the server)";
    forget.addEventListener("click", () => {
      forgetDocument(d.docId);
      renderDocumentList();
    });
    li.append(a, forget);
    list.appendChild(li);
  }
}

// Remember what the list shows: title, access, head seq, the last edit, a thumbnail. Written
// a second after the edits rest (localStorage's write of the list, thumbnails and all, costs
// milliseconds: not on every event), and when the page goes away.
let rememberTimer = null;
let remembered = null;
function rememberDocument(edited) {
  remembered = { ...(remembered || {}), title: app.title, access: app.access, seq: app.live.seq };
  if (edited) remembered.lastEdit = Date.now();
  clearTimeout(rememberTimer);
  rememberTimer = setTimeout(() => flushRemembered(true), 1000);
}

function flushRemembered(withThumb) {
  clearTimeout(rememberTimer);
  if (!remembered) return;
  const fields = remembered;
  remembered = null;
  if (withThumb) fields.thumb = app.view.thumbnail(120);
  saveDocument(app.docId, fields);
}
window.addEventListener("pagehide", () => flushRemembered(false));

// An unknown document or an unusable link: say so, and no editor at all.
function showProblem(title, text) {
  $("start").hidden = true;
  $("editor").hidden = true;
  $("timeline-bar").hidden = true;
  $("problem").hidden = false;
  $("problem-title").textContent = title;
  $("problem-text").textContent = text;
  document.title = "brushgraph: link not opened";
  document.body.dataset.problem = title;
  if (app.channel) app.channel.close();
}

async function createDocument(e) {
  e.preventDefault();
  const file = $("upload").files[0];
  if (!file) return;
  $("create").disabled = true;
  $("start-error").textContent = "";
  $("start-status").textContent = "Preparing the contour graph… (a few seconds for a large photo)";
  const q = new URLSearchParams({
    title: $("new-title").value || file.name,
    max_side: $("max-side").value,
    author: myName(),
    preset: $("new-preset").value,
  });
  try {
    const r = await fetch(`/api/documents?${q}`, {
      method: "POST",
      body: file,
      headers: { "Content-Type": file.type || "application/octet-stream" },
    });
    const d = await r.json();
    // the hub calls the bytes it was sent "image"; the user knows them by the file's name
    if (!r.ok) throw new Error((d.message || d.error).replace(/^image: /, `${file.name}: `));
    const tokens = { token: d.edit_token, edit: d.edit_token, view: d.view_token };
    saveDocument(d.doc_id, { ...tokens, title: d.title, opened: Date.now() });
    history.replaceState(null, "", `#doc=${d.doc_id}`);
    openDocument(d.doc_id, tokens);
  } catch (err) {
    $("start-status").textContent = "";
    $("start-error").textContent = `Could not create the document: ${err.message}`;
    $("create").disabled = false;
  }
}

function openDocument(docId, tokens) {
  app.docId = docId;
  app.token = tokens.token;
  app.tokens = tokens;
  $("start").hidden = true;
  $("editor").hidden = false;
  $("timeline-bar").hidden = false;
  app.view = new View($("view"), $("minimap"), $("views"));
  setEditable();
  wireUi();
  const name = myName();
  app.channel = new Channel({
    docId,
    token: app.token,
    name,
    onMessage,
    onStatus: (s) => {
      $("status").textContent = s;
      document.body.dataset.status = s;
    },
    onRefused: (code, reason) => {
      if (code === 4409) {
        return showProblem("This document cannot be opened here", reason || "its log does not replay on this server");
      }
      if (code === 4404) {
        forgetDocument(docId);
        return showProblem(
          "Unknown document",
          "This server has no document with that id: it may live on another server, or the link was cut short.",
        );
      }
      showProblem(
        "This link's key does not open the document",
        "The token in the link is not valid for this document. Ask for a fresh share link.",
      );
    },
  });
  app.channel.open();
}

// -- messages from the hub ----------------------------------------------------------------------

function onMessage(msg) {
  switch (msg.type) {
    case "welcome":
      return onWelcome(msg);
    case "event":
      return onEvent(msg);
    case "resync":
      app.live = new Mirror(app.base, msg.state);
      app.channel.lastSeq = app.live.seq;
      loadTimeline();
      toast("Caught up with the document (resynced)", "warn");
      return refresh();
    case "history_state":
      if (app.mode === "history" && msg.seq === app.historySeq) {
        app.shown = new Mirror(app.base, msg.state);
        showLambda(app.shown.lambda, ` at ${msg.seq}`);
        const ev = msg.event;
        const quiet = app.timeline.folded(app.timeline.position(msg.seq));
        const also = quiet ? ` (+${quiet} that changed nothing)` : "";
        $("timeline-out").textContent = `${msg.seq}/${msg.head} · ${eventLabel(ev)}${also}`;
        $("timeline-out").title = $("timeline-out").textContent;
        draw();
      }
      return;
    case "presence":
      return onPresence(msg);
    case "regions":
      return onRegions(msg);
    case "error":
      return onError(msg);
    default:
      return;
  }
}

function onWelcome(msg) {
  app.access = msg.access;
  app.me = msg.you;
  app.title = msg.title || "";
  $("title").textContent = app.title;
  document.title = `${app.title || "untitled"} · brushgraph`;
  $("access").textContent = msg.access === "view" ? "view only" : "";
  document.body.dataset.access = msg.access;
  if (msg.base) {
    app.base = new BaseGeometry(msg.base);
    app.channel.baseId = app.base.baseId;
    app.view.setBase(app.base);
    loadImage();
    loadScale();
  }
  if (!app.welcomed) loadPreset();
  if (msg.state) {
    app.live = new Mirror(app.base, msg.state);
    loadTimeline();
  }
  if (app.welcomed) {
    // Reconnected: intents in flight when the connection dropped may or may not be stored;
    // resending is safe (the hub stores an event id once and answers a retry as a duplicate).
    for (const env of app.pending.values()) app.channel.send({ type: "intent", event: env });
  }
  app.welcomed = true;
  app.channel.lastSeq = app.live.seq;
  app.peers = new Map(msg.peers.filter((p) => p.peer !== msg.you.peer).map((p) => [p.peer, p]));
  setEditable();
  const r = app.schema.field("split.stroke", "radius");
  $("radius").min = String(Math.max(1, r.minimum));
  $("radius").max = String(Math.min(64, r.maximum));
  selectBrush(app.brush);
  renderPeers();
  refresh();
  rememberDocument(false);
  // The first time this browser opens an editable document: what the idea is.
  if (app.access === "edit" && !localStorage.getItem("bg:intro-seen")) $("intro").hidden = false;
}

// The Detail slider's scale of this Base; until it is here the slider waits (disabled).
async function loadScale() {
  const baseId = app.base.baseId;
  try {
    const scale = await DetailScale.load(app.docId, app.token);
    if (!app.base || app.base.baseId !== baseId) return;
    app.scale = scale;
  } catch (err) {
    return toast(`Could not load the Detail scale: ${err.message}`, "error");
  }
  setEditable();
  if (app.shown) showLambda(app.shown.lambda);
  expose();
}

// The drawing the document was created with: what the Result view and the SVG export start
// at (a view choice of this browser's; choosing another changes no one else's).
async function loadPreset() {
  const r = await fetch(`/api/documents/${app.docId}`, {
    headers: { Authorization: `Bearer ${app.token}` },
  });
  if (!r.ok) return;
  const meta = await r.json();
  if (meta.preset && !app.presetChosen) {
    $("svg-preset").value = meta.preset;
    if (app.scale) describeDetail(Number($("lambda").value));
    draw();
  }
}

// The slider at the position of λ `lam` (right: more detail), its readout, and how many
// regions that is about; `suffix` follows the λ in the readout.
function showLambda(lam, suffix = "") {
  $("lambda-out").textContent = `${lam.toFixed(3)}${suffix}`;
  if (!app.scale) return;
  const pos = app.scale.positionOf(lam);
  $("lambda").value = String(pos);
  describeDetail(Number($("lambda").value));
}

function describeDetail(pos) {
  const factor = app.scale.factorPerTenth();
  const preset = $("svg-preset").value;
  // a compact preset's Result and SVG follow the slider: as many paths as it names, merged
  // by fit from the leaves (events/live/exports.py)
  const paths = app.scale.pathsAt(pos);
  const how = paths < app.scale.nLeaves ? "merged by fit" : "every leaf region";
  const drawn = app.scale.compact.includes(preset) ? ` The ${preset} drawing: about ${paths} paths, ${how}.` : "";
  $("lambda-hint").textContent =
    `About ${app.scale.regionsAt(pos)} regions; each tenth of the slider about ×${factor.toFixed(1)}.` +
    `${drawn} Edges a brush set keep their mark.`;
}

async function loadImage() {
  const r = await fetch(`/api/documents/${app.docId}/image`, {
    headers: { Authorization: `Bearer ${app.token}` },
  });
  if (!r.ok) return toast("Could not load the image", "error");
  app.view.image = await createImageBitmap(await r.blob());
  app.view.dirty = true;
  rememberDocument(false);
}

function onEvent(msg) {
  const ev = msg.event;
  if (msg.duplicate) {
    // A resent intent that had been stored already: its broadcast came (or comes) as an event.
    app.pending.delete(ev.event_id);
    app.view.trail = null;
    return;
  }
  if (ev.seq <= app.live.seq) return;
  const lambdaBefore = app.live.lambda;
  const addedBefore = app.live.added;
  const hashBefore = app.live.stateHash;
  const curvesBefore = new Map(app.live.geometry);
  if (!app.live.apply(msg)) {
    // A gap: reconnect with the last seq we have; the hub sends what we missed.
    app.channel.ws.close();
    return;
  }
  app.channel.lastSeq = app.live.seq;
  app.timeline.add(ev.seq, ev.type, ev.author, ev.state_hash !== hashBefore);
  rememberDocument(true);
  const d = msg.diff;
  if (d && app.mode === "live") {
    app.view.flash(d.shown, "#2e9d44", app.live);
    app.view.flash(d.hidden, "#d0342c", app.live, true);
    const reshaped = Object.keys(d.geometry).map(Number);
    app.view.flash(reshaped, "#2f6fd6", app.live);
  }
  if (app.pending.has(ev.event_id)) {
    app.pending.delete(ev.event_id);
    app.view.trail = null;
    app.lastReport = { event: ev, diff: d, report: msg.report };
    describe(ev.type, d, msg.report, lambdaBefore, addedBefore, curvesBefore);
  } else if (app.welcomed) {
    describePeer(ev, d, addedBefore, curvesBefore);
  }
  refresh();
}

const EVENT_NAMES = {
  "threshold.set": "Detail (λ)",
  undo: "Undo",
  redo: "Redo",
  "freehand.stroke": "Freehand",
  "document.created": "Document created",
  "paint.configured": "Painting settings",
  "paint.enhanced": "Painting enhanced",
};

function eventName(type) {
  return (BRUSHES[type] && BRUSHES[type].name) || EVENT_NAMES[type] || type;
}

// "Detail (λ) 0.300 by bob": one timeline entry in the user's words.
function eventLabel(ev) {
  let what = eventName(ev.type);
  if (ev.type === "threshold.set" && ev.payload) what += ` ${Number(ev.payload.lambda).toFixed(3)}`;
  if (ev.type === "split.stroke" && ev.payload && ev.payload.shift) what = "Freehand edge";
  return ev.author ? `${what} by ${ev.author}` : what;
}

// What an edit did, in the user's words ("Add edges: 1 outline added, regions 3 → 4"), or null
// if nothing: outlines as one sees them, not the graph's edges they are made of. `before`: the
// Freehand-added edges before the event (what its hidden ids may name).
function summary(type, d, before, curvesBefore) {
  const name = eventName(type);
  const parts = [];
  const c = outlineChanges(app.base, d, before, app.live.added, curvesBefore);
  const n = (k, what) => `${k} outline${k > 1 ? "s" : ""} ${what}`;
  if (c.added) parts.push(n(c.added, "added"));
  if (c.removed) parts.push(n(c.removed, "removed"));
  if (c.reshaped) parts.push(n(c.reshaped, type === "smooth.stroke" ? "smoothed" : "reshaped"));
  if (d.regions_before !== d.regions_after) parts.push(`regions ${d.regions_before} → ${d.regions_after}`);
  return parts.length ? `${name}: ${parts.join(", ")}` : null;
}

function describe(type, d, report, lambdaBefore, before, curvesBefore) {
  const said = summary(type, d, before, curvesBefore);
  if (said) return toast(said);
  if (type === "threshold.set" && d && d.lambda !== lambdaBefore) {
    const [a, b] = [lambdaBefore, d.lambda].map((x) => x.toFixed(3));
    return toast(`Detail (λ) ${b}: the same edges (none lies between ${a} and ${b})`);
  }
  const why = (report && report.reason) || NOTHING_HINT[type] || "";
  toast(`${eventName(type)} changed nothing${why ? `: ${why}` : ""}`, "warn");
}

// Someone else's edit: who did what, in their colour.
function describePeer(ev, d, before, curvesBefore) {
  const said = d && summary(ev.type, d, before, curvesBefore);
  if (!said) return;
  const peer = [...app.peers.values()].find((p) => p.name === ev.author);
  toast(`${ev.author || "Someone"} · ${said}`, "peer", peer && peer.colour);
}

// The fields of a brush payload in the user's words (events/payloads.py names them).
const FIELD_WORDS = {
  radius: { name: "the brush size", unit: " px" },
  points: { name: "the stroke", unit: "", items: "points" },
  shift: { name: "the Shift (freehand) setting", unit: "" },
};

// A schema problem in words: field is a payload path ("payload.radius", "payload.points[3][0]"),
// message the hub's (pydantic: "Input should be less than or equal to 512") or this page's
// (schema.js: "must be ≤ 512"). Null when the field or the wording is not one known here.
function fieldProblem(field, message) {
  // the hub's text leads with the event and the field ("split.stroke v1: payload.radius: …")
  const lead = `${field}: `;
  if (message.includes(lead)) message = message.slice(message.indexOf(lead) + lead.length);
  const m = /^payload\.(\w+)(\[\d+\])?/.exec(field || "");
  const words = m && FIELD_WORDS[m[1]];
  if (!words) return null;
  const what = m[2] ? `a point of ${words.name}` : words.name;
  const unit = m[2] ? " px" : words.unit;
  const n = /(-?\d+(?:\.\d+)?)/.exec(message);
  const rules = [
    [/less than or equal to|≤/, "must be at most"],
    [/greater than or equal to|≥/, "must be at least"],
    [/greater than/, "must be more than"],
    [/less than/, "must be less than"],
  ];
  if (/items/.test(message) && words.items && n) {
    const bound = /at most|≤/.test(message) ? "at most" : "at least";
    return `${what} may have ${bound} ${Number(n[1])} ${words.items}`;
  }
  for (const [re, said] of rules) if (re.test(message) && n) return `${what} ${said} ${Number(n[1])}${unit}`;
  if (/number/.test(message)) return `${what} must be a number`;
  if (/bool|true or false/.test(message)) return `${what} must be on or off`;
  if (/missing|required/i.test(message)) return `${what} is missing`;
  return null;
}

// "Add edges was not applied: the brush size must be at most 512 px"; the schema's own text
// goes to the console for whoever debugs it.
function brushRefusal(type, field, message) {
  console.warn(`${type} refused: ${field}: ${message}`);
  const said = fieldProblem(field, message) || "it does not fit the event schema (see the console)";
  return `${eventName(type)} was not applied: ${said}`;
}

function isBrush(type) {
  return Boolean(BRUSHES[type]) || type === "freehand.stroke";
}

function onError(msg) {
  app.lastError = msg;
  if (msg.event_id && app.pending.has(msg.event_id)) {
    const type = app.pending.get(msg.event_id).type;
    app.pending.delete(msg.event_id);
    app.view.trail = null;
    app.view.dirty = true;
    if (msg.code === "invalid_event" && isBrush(type)) {
      return toast(brushRefusal(type, msg.field, msg.message), "error");
    }
    const name = (BRUSHES[type] && BRUSHES[type].name) || type;
    return toast(`${name} was not applied (${msg.code}): ${msg.message}`, "error");
  }
  toast(`${msg.code}: ${msg.message}`, "error");
}

function onPresence(msg) {
  if (app.me && msg.peer === app.me.peer) return;
  if (msg.state === "left") {
    app.peers.delete(msg.peer);
    app.view.cursors.delete(msg.peer);
  } else {
    app.peers.set(msg.peer, msg);
    if (msg.cursor) {
      app.view.cursors.set(msg.peer, { x: msg.cursor[0], y: msg.cursor[1], name: msg.name, colour: msg.colour });
    } else {
      app.view.cursors.delete(msg.peer);
    }
  }
  app.view.dirty = true;
  renderPeers();
  expose();
}

function renderPeers() {
  const el = $("peers");
  el.replaceChildren();
  for (const p of app.peers.values()) {
    const s = document.createElement("span");
    s.className = "peer";
    s.style.background = p.colour;
    s.textContent = p.name + (p.access === "view" ? " (viewing)" : "");
    el.appendChild(s);
  }
}

function onRegions(msg) {
  app.strays = msg.regions;
  app.strayIndex = -1;
  app.view.minimapBoxes = msg.regions.map((r) => r.bbox);
  app.view.dirty = true;
  const tiny = msg.regions.filter((r) => r.tiny).length;
  const iso = msg.regions.filter((r) => r.isolated).length;
  $("strays-out").textContent = msg.regions.length
    ? `${msg.regions.length} found (${tiny} tiny, ${iso} isolated)`
    : "none found";
  if (msg.regions.length >= 50) $("strays-out").textContent += "; the 50 smallest are listed";
  $("next-stray").disabled = msg.regions.length === 0;
  if (msg.regions.length) nextStray();
}

function nextStray() {
  if (!app.strays.length) return;
  app.strayIndex = (app.strayIndex + 1) % app.strays.length;
  const r = app.strays[app.strayIndex];
  app.view.showBox(r.bbox);
  app.view.highlight(r.bbox);
  const capped = app.strays.length >= 50 ? " (the 50 smallest)" : "";
  $("strays-out").textContent = `${app.strayIndex + 1}/${app.strays.length}${capped}: ${r.area} px${r.isolated ? ", isolated" : ""}`;
}

// -- drawing and state ------------------------------------------------------------------------

function refresh() {
  const tl = $("timeline");
  app.timeline.update(app.live.seq);
  tl.max = String(app.timeline.length);
  if (app.mode === "live") {
    app.shown = app.live;
    tl.value = tl.max;
    $("timeline-out").textContent = `seq ${app.live.seq} (live)`;
    showLambda(app.live.lambda);
  } else {
    tl.value = String(app.timeline.position(app.historySeq));
  }
  const editing = app.access === "edit" && app.mode === "live";
  $("find-strays").title =
    app.mode === "live" ? "Tiny or isolated regions, often stray outlines (N: next)" : "Stray regions are found in the live drawing";
  $("undo").disabled = !editing || app.live.undo === 0;
  $("redo").disabled = !editing || app.live.redo === 0;
  draw();
}

function draw() {
  app.view.setVisible(app.shown, app.shown.visible);
  if (app.view.mode === "result") refreshResult();
  if (app.view.mode === "plotted") refreshPlotted();
  expose();
}

// -- the Result and As-plotted views: the server's own renderings of the shown seq ----------

const VIEW_MODES = ["outlines", "result", "plotted"];

function setViewMode(mode) {
  app.view.mode = mode;
  for (const b of document.querySelectorAll("button.viewmode")) {
    b.setAttribute("aria-pressed", String(b.dataset.view === mode));
  }
  $("plot-profile").hidden = mode !== "plotted";
  $("svg-preset").hidden = mode === "plotted"; // the plot draws for its profile, not a preset
  $("view-note").textContent = "";
  document.body.dataset.view = mode;
  app.view.dirty = true;
  draw();
}

// Fetch a rendering of the shown seq; `show(blob, response)` is called only if it is still
// the one wanted when it arrives.
async function fetchRendering(path, key, slot) {
  if (app[slot] === key) return null;
  app[slot] = key;
  const t0 = performance.now();
  const note = () => {
    if (app[slot] !== key || !$("view-note").textContent.startsWith("updating")) return clearInterval(tick);
    $("view-note").textContent = `updating… ${Math.round((performance.now() - t0) / 1000)} s`;
  };
  const tick = setInterval(note, 1000);
  $("view-note").textContent = "updating…";
  try {
    const r = await fetch(path, { headers: { Authorization: `Bearer ${app.token}` } });
    if (app[slot] !== key) return null;
    if (!r.ok) {
      let message = `HTTP ${r.status}`;
      try {
        message = (await r.json()).message;
      } catch {}
      $("view-note").textContent = `not available: ${message}`;
      return null;
    }
    const blob = await r.blob();
    const img = new Image();
    img.src = URL.createObjectURL(blob);
    await img.decode();
    if (app[slot] !== key) return null;
    $("view-note").textContent = "";
    return { img, r };
  } catch (err) {
    if (app[slot] === key) $("view-note").textContent = `not available: ${err.message}`;
    app[slot] = null;
    return null;
  }
}

async function refreshResult() {
  const seq = app.shown.seq;
  const preset = $("svg-preset").value;
  const q = new URLSearchParams({ seq: String(seq), preset });
  const got = await fetchRendering(`/api/documents/${app.docId}/svg?${q}`, `${seq}:${preset}`, "resultSeq");
  if (!got) return;
  if (app.view.result) URL.revokeObjectURL(app.view.result.src);
  app.view.result = got.img;
  app.view.dirty = true;
  document.body.dataset.resultSeq = String(seq);
  document.body.dataset.resultPreset = preset;
}

async function refreshPlotted() {
  const seq = app.shown.seq;
  const profile = $("plot-profile").value;
  const key = `${seq}:${profile}`;
  const q = new URLSearchParams({ profile, seq: String(seq) });
  const got = await fetchRendering(`/api/documents/${app.docId}/preview.png?${q}`, key, "plottedKey");
  if (!got) return;
  if (app.view.plotted) URL.revokeObjectURL(app.view.plotted.src);
  app.view.plotted = got.img;
  app.view.dirty = true;
  $("view-note").textContent = plotSummary(got.r.headers);
  document.body.dataset.plottedSeq = String(seq);
}

// The plan's figures the preview's response carries (X-Plot-*, docs/protocol.md), in words.
function plotSummary(h) {
  const num = (k) => Number(h.get(`X-Plot-${k}`) || 0);
  const t = num("Seconds");
  const parts = [`about ${t >= 90 ? `${Math.round(t / 60)} min` : `${Math.round(t)} s`} to plot`];
  parts.push(`${(num("Drawn-Mm") / 1000).toFixed(2)} m drawn`);
  const reloads = num("Reloads");
  if (reloads) parts.push(`${reloads} reload${reloads === 1 ? "" : "s"}`);
  const changes = num("Pen-Changes");
  if (changes) parts.push(`${changes} pen change${changes === 1 ? "" : "s"}`);
  return parts.join(" · ");
}

function sendEvent(type, payload) {
  if (app.access !== "edit") return toast("This link is view-only", "warn");
  if (app.mode !== "live") return toast("Go back to live to edit", "warn");
  const problems = app.schema.check(type, payload);
  if (problems.length && isBrush(type)) {
    const [, field, message] = /^([^:]*): (.*)$/.exec(problems[0]) || [null, "", problems[0]];
    return toast(brushRefusal(type, field, message), "error");
  }
  let env;
  try {
    env = app.schema.envelope(type, payload);
  } catch (err) {
    return toast(err.message, "error");
  }
  app.pending.set(env.event_id, env);
  app.channel.send({ type: "intent", event: env });
  return env.event_id;
}

function setEditable() {
  const on = app.access === "edit" && app.mode === "live";
  for (const el of document.querySelectorAll("#tools button.brush, #lambda")) el.disabled = !on;
  if (!app.scale) $("lambda").disabled = true;
  // Until the hub has welcomed us nothing in the tools can work.
  for (const el of document.querySelectorAll("#tools button, #tools input")) {
    if (!app.access) el.disabled = true;
    else if (!el.matches("button.brush, #lambda, #next-stray, #undo, #redo")) el.disabled = false;
  }
  $("find-strays").disabled = !app.access || app.mode !== "live";
  $("undo").disabled = !on || !app.live || app.live.undo === 0;
  $("redo").disabled = !on || !app.live || app.live.redo === 0;
}

app.sendEvent = sendEvent;

// Undo or redo, unless the stack is known to be empty: an intent that cannot change anything
// is not sent (it would be a log entry and a History step for nothing).
function undoRedo(kind) {
  if (app.live && app.mode === "live" && app.access === "edit" && app.live[kind] === 0) {
    // our own edits still on their way change the stack once the hub confirms them
    const waiting = app.pending.size;
    if (waiting) {
      return toast(`Wait: ${waiting} edit${waiting === 1 ? "" : "s"} not yet confirmed`, "warn");
    }
    return toast(`Nothing to ${kind}`, "warn");
  }
  return sendEvent(kind, {});
}

// Stray regions belong to the live drawing: the list is dropped when the shown seq changes
// mode, and the search is for live only.
function clearStrays() {
  app.strays = [];
  app.strayIndex = -1;
  app.view.minimapBoxes = [];
  $("strays-out").textContent = "";
  $("next-stray").disabled = true;
}

function goLive() {
  if (app.mode === "history") clearStrays();
  app.mode = "live";
  app.historySeq = null;
  $("live").disabled = true;
  $("banner").hidden = true;
  setEditable();
  refresh();
}

// The log's events, each marked with whether it changed the State (so the slider can skip
// those that did not), from the hub; until it answers, every seq is an entry.
async function loadTimeline() {
  try {
    const r = await fetch(`/api/documents/${app.docId}/history`, {
      headers: { Authorization: `Bearer ${app.token}` },
    });
    if (!r.ok) return;
    app.timeline.load((await r.json()).events);
    refresh();
  } catch {}
}

let historyTimer = null;
// Show the drawing at the History slider's `position` (1-based: one per entry).
function scrubTo(position) {
  if (position >= app.timeline.length) return goLive();
  const seq = app.timeline.seqAt(position);
  if (app.mode === "live") clearStrays();
  app.mode = "history";
  app.historySeq = seq;
  $("live").disabled = false;
  $("banner").hidden = false;
  $("banner").textContent = `Viewing the drawing at seq ${seq} — edits are off`;
  $("timeline-out").textContent = `seq ${seq}…`;
  setEditable();
  expose();
  clearTimeout(historyTimer);
  historyTimer = setTimeout(() => app.channel.send({ type: "history", seq, ref: `h${seq}` }), 60);
}

// -- input ------------------------------------------------------------------------------------

function selectBrush(type) {
  app.brush = type;
  for (const b of document.querySelectorAll("button.brush")) {
    b.setAttribute("aria-pressed", String(b.dataset.brush === type));
  }
  document.body.dataset.brush = type;
}

function setRadius(r) {
  const el = $("radius");
  app.radius = Math.min(Number(el.max), Math.max(Number(el.min), r));
  el.value = String(app.radius);
  $("radius-out").textContent = String(app.radius);
  if (app.view.pointer) app.view.pointer.radius = app.radius;
  app.view.dirty = true;
}

// The distance (px) from point (x, y) to the rectangle [0, w] x [0, h]; 0 inside it.
function distanceToPicture(x, y, w, h) {
  const dx = Math.max(0 - x, 0, x - w);
  const dy = Math.max(0 - y, 0, y - h);
  return Math.hypot(dx, dy);
}

// Whether a brush of radius r (px) dragged along points (image px) reaches the w x h picture:
// some point, or some part of a segment between two points (a fast drag leaves few points),
// within r of it. Clamping a stroke wholly outside would draw it along the frame.
function touchesPicture(points, r, w, h) {
  if (points.some(([x, y]) => distanceToPicture(x, y, w, h) <= r)) return true;
  for (let i = 1; i < points.length; i++) {
    const [x0, y0] = points[i - 1];
    const [x1, y1] = points[i];
    // the distance to a convex set is convex along a line: a ternary search finds its least
    const at = (t) => distanceToPicture(x0 + (x1 - x0) * t, y0 + (y1 - y0) * t, w, h);
    let lo = 0;
    let hi = 1;
    for (let k = 0; k < 40; k++) {
      const a = lo + (hi - lo) / 3;
      const b = hi - (hi - lo) / 3;
      if (at(a) <= at(b)) hi = b;
      else lo = a;
    }
    if (at((lo + hi) / 2) <= r) return true;
  }
  return false;
}

function decimate(points, max) {
  if (points.length <= max) return points;
  const out = [];
  for (let i = 0; i < max; i++) out.push(points[Math.round((i * (points.length - 1)) / (max - 1))]);
  return out;
}

function wireUi() {
  const canvas = $("view");
  const view = app.view;
  let drag = null; // {kind: "pan"|"stroke", ...}
  let spaceDown = false;
  let lastCursor = 0;

  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("pointerdown", (e) => {
    canvas.setPointerCapture(e.pointerId);
    if (e.button === 1 || e.button === 2 || spaceDown) {
      drag = { kind: "pan", x: e.clientX, y: e.clientY };
      return;
    }
    if (e.button !== 0 || !app.base) return;
    if (view.mode === "plotted") return toast("Switch to Outlines or Result to edit", "warn");
    if (app.access !== "edit") return toast("This link is view-only", "warn");
    if (app.mode !== "live") return toast("Go back to live to edit", "warn");
    const [x, y] = view.toImage(e.clientX, e.clientY);
    drag = { kind: "stroke", shift: e.shiftKey, points: [[x, y]] };
    view.trail = { points: drag.points, radius: app.radius, colour: BRUSHES[app.brush].colour };
    view.dirty = true;
  });
  canvas.addEventListener("pointermove", (e) => {
    if (!app.base) return;
    const [x, y] = view.toImage(e.clientX, e.clientY);
    view.pointer = { x, y, radius: app.radius };
    view.dirty = true;
    const now = performance.now();
    if (now - lastCursor > 50 && app.channel) {
      lastCursor = now;
      app.channel.send({ type: "cursor", x: Math.round(x * 10) / 10, y: Math.round(y * 10) / 10 });
    }
    if (!drag) return;
    if (drag.kind === "pan") {
      view.panBy(e.clientX - drag.x, e.clientY - drag.y);
      drag.x = e.clientX;
      drag.y = e.clientY;
    } else {
      const last = drag.points[drag.points.length - 1];
      if (Math.hypot(x - last[0], y - last[1]) >= 0.75) drag.points.push([x, y]);
      drag.shift = drag.shift || e.shiftKey;
    }
  });
  const finish = () => {
    if (!drag) return;
    const d = drag;
    drag = null;
    if (d.kind !== "stroke") return;
    const type = app.brush;
    if (!touchesPicture(d.points, app.radius, app.base.width, app.base.height)) {
      view.trail = null;
      view.dirty = true;
      return toast("The stroke is outside the picture", "warn");
    }
    const max = app.schema.maxPoints(type);
    const points = decimate(d.points, max).map(([x, y]) => [
      Math.round(Math.min(app.base.width, Math.max(0, x)) * 100) / 100,
      Math.round(Math.min(app.base.height, Math.max(0, y)) * 100) / 100,
    ]);
    const payload = { points, radius: app.radius };
    if (type === "split.stroke") payload.shift = d.shift;
    if (!sendEvent(type, payload)) view.trail = null;
  };
  canvas.addEventListener("pointerup", finish);
  canvas.addEventListener("pointercancel", finish);
  canvas.addEventListener("pointerleave", () => {
    view.pointer = null;
    view.dirty = true;
    if (app.channel) app.channel.send({ type: "cursor", x: null, y: null });
  });
  canvas.addEventListener(
    "wheel",
    (e) => {
      e.preventDefault();
      view.zoomAt(e.clientX, e.clientY, Math.exp(-e.deltaY * 0.0015));
    },
    { passive: false },
  );

  window.addEventListener("keydown", (e) => {
    if (e.target instanceof HTMLInputElement && e.target.type === "text") return;
    const k = e.key.toLowerCase();
    if (k === " ") {
      spaceDown = true;
      e.preventDefault();
      return;
    }
    if ((e.ctrlKey || e.metaKey) && k === "z") {
      e.preventDefault();
      return undoRedo(e.shiftKey ? "redo" : "undo");
    }
    if ((e.ctrlKey || e.metaKey) && k === "y") {
      e.preventDefault();
      return undoRedo("redo");
    }
    if (e.ctrlKey || e.metaKey || e.altKey) return;
    for (const [type, b] of Object.entries(BRUSHES)) if (b.keys.includes(k)) return selectBrush(type);
    if (k === "[") return setRadius(app.radius - (app.radius > 8 ? 2 : 0.5));
    if (k === "]") return setRadius(app.radius + (app.radius >= 8 ? 2 : 0.5));
    if (k === "f" || k === "0") return view.fit();
    if (k === "+" || k === "=") return view.zoomAt(innerWidth / 2, innerHeight / 2, 1.25);
    if (k === "-") return view.zoomAt(innerWidth / 2, innerHeight / 2, 0.8);
    if (k === "n") return nextStray();
    if (k === "v") return setViewMode(VIEW_MODES[(VIEW_MODES.indexOf(app.view.mode) + 1) % 3]);
  });
  window.addEventListener("keyup", (e) => {
    if (e.key === " ") spaceDown = false;
  });

  for (const b of document.querySelectorAll("button.brush")) {
    b.addEventListener("click", () => selectBrush(b.dataset.brush));
  }
  for (const b of document.querySelectorAll("button.viewmode")) {
    b.addEventListener("click", () => setViewMode(b.dataset.view));
  }
  $("plot-profile").addEventListener("change", () => draw());
  // Choosing how the drawing is drawn shows it: the Result view at that preset.
  $("svg-preset").addEventListener("change", () => {
    app.presetChosen = true;
    if (app.scale) describeDetail(Number($("lambda").value));
    if (app.view.mode === "result") draw();
    else setViewMode("result");
  });
  $("radius").addEventListener("input", (e) => setRadius(Number(e.target.value)));
  $("undo").addEventListener("click", () => undoRedo("undo"));
  $("redo").addEventListener("click", () => undoRedo("redo"));

  $("lambda").addEventListener("input", (e) => {
    if (app.mode !== "live" || !app.live || !app.scale) return;
    const lam = app.scale.lambdaAt(Number(e.target.value));
    $("lambda-out").textContent = `${lam.toFixed(3)} preview`;
    describeDetail(Number(e.target.value));
    view.setVisible(app.live, app.live.previewVisible(lam));
    // the Result is the server's drawing of a committed State: it is redrawn on release
    if (app.view.mode === "result") $("view-note").textContent = "redrawn at this Detail on release";
  });
  // Arrow keys step the slider a press at a time: a run of presses is one intent, sent once
  // the keys rest; a pointer release commits at once. A λ equal to the State's is not sent.
  let lambdaKeyed = false;
  let lambdaTimer = null;
  const commitLambda = () => {
    clearTimeout(lambdaTimer);
    lambdaTimer = null;
    if ($("view-note").textContent.startsWith("redrawn at this Detail")) $("view-note").textContent = "";
    if (app.mode !== "live" || !app.live || !app.scale) return;
    const lam = app.scale.lambdaAt(Number($("lambda").value));
    const inFlight = [...app.pending.values()].some((env) => env.type === "threshold.set");
    // the same λ: the slider goes back to the step the State is drawn at (a run of steps
    // may share one λ, and the photo SVG is drawn at the first of them)
    if (lam === app.live.lambda && !inFlight) return showLambda(app.live.lambda);
    sendEvent("threshold.set", { lambda: lam });
  };
  $("lambda").addEventListener("keydown", () => {
    lambdaKeyed = true;
  });
  $("lambda").addEventListener("pointerdown", () => {
    lambdaKeyed = false;
  });
  $("lambda").addEventListener("change", () => {
    if (!lambdaKeyed) return commitLambda();
    clearTimeout(lambdaTimer);
    lambdaTimer = setTimeout(commitLambda, LAMBDA_KEYS_REST_MS);
  });
  $("lambda").addEventListener("blur", () => {
    if (lambdaTimer) commitLambda();
  });
  $("opacity").addEventListener("input", (e) => {
    view.opacity = Number(e.target.value);
    view.dirty = true;
  });

  $("timeline").addEventListener("input", (e) => scrubTo(Number(e.target.value)));
  // Released at the right end: live, even if the last input event said otherwise.
  $("timeline").addEventListener("change", (e) => {
    if (Number(e.target.value) >= Number(e.target.max)) goLive();
  });
  $("live").addEventListener("click", goLive);
  $("intro-ok").addEventListener("click", () => {
    $("intro").hidden = true;
    localStorage.setItem("bg:intro-seen", "1");
  });

  $("find-strays").addEventListener("click", () => app.channel.send({ type: "regions", ref: "strays" }));
  $("next-stray").addEventListener("click", nextStray);
  const minimapJump = (e) => {
    if (!app.base) return;
    const [x, y] = view.minimapToImage(e);
    view.centreOn(x, y);
  };
  $("minimap").addEventListener("pointerdown", (e) => {
    minimapJump(e);
    $("minimap").setPointerCapture(e.pointerId);
  });
  $("minimap").addEventListener("pointermove", (e) => {
    if (e.buttons) minimapJump(e);
  });

  for (const b of document.querySelectorAll("button.export")) {
    b.addEventListener("click", () => exportFile(b.dataset.what, b));
  }
  const share = (token, label) => {
    if (!token) return toast(`No ${label} token is known in this browser`, "warn");
    const link = `${location.origin}/#doc=${app.docId}&token=${encodeURIComponent(token)}`;
    $("share-out").value = link;
    if (navigator.clipboard) navigator.clipboard.writeText(link).catch(() => {});
    toast(`${label} link ready (the token rides after #, never sent to the server in a URL)`);
  };
  $("share-edit").addEventListener("click", () => share(app.tokens.edit, "Edit"));
  // Never hand out the edit token as a "view" link: only a view token known here is shared.
  $("share-view").addEventListener("click", () =>
    share(app.tokens.view || (app.access === "view" ? app.token : null), "View"),
  );
}

const EXPORT_NAMES = { svg: "SVG", "strokes.json": "Strokes JSON", gcode: "G-code" };

// A toast that stays while something runs, counting the seconds; returns {done(text, kind)}.
function progress(text) {
  const el = toast(`${text}…`, "progress");
  el.classList.add("busy");
  const t0 = performance.now();
  const tick = setInterval(() => {
    el.textContent = `${text}… ${Math.round((performance.now() - t0) / 1000)} s`;
  }, 1000);
  return {
    done(result, kind = "info") {
      clearInterval(tick);
      el.remove();
      if (result) toast(result, kind);
    },
  };
}

async function exportFile(what, button) {
  if (button.getAttribute("aria-busy") === "true") return;
  const name = EXPORT_NAMES[what] || what;
  const seq = app.mode === "history" ? app.historySeq : app.live.seq;
  const work = progress(`Preparing ${name} of seq ${seq}`);
  button.setAttribute("aria-busy", "true");
  try {
    // the SVG at a preset (events/live/exports.py: photo at the slider's level, the others
    // the document's own cut), with its edits; the same request as the Result view's
    const preset = what === "svg" ? $("svg-preset").value : "";
    // the G-code for the profile the As plotted view previews, so the file is the plot shown
    const profile = what === "gcode" ? $("plot-profile").value : "";
    const extra =
      (preset ? `&preset=${encodeURIComponent(preset)}` : "") +
      (profile ? `&profile=${encodeURIComponent(profile)}` : "");
    const r = await fetch(`/api/documents/${app.docId}/${what}?seq=${seq}${extra}`, {
      headers: { Authorization: `Bearer ${app.token}` },
    });
    if (!r.ok) {
      let message = `HTTP ${r.status}`;
      try {
        message = (await r.json()).message;
      } catch {}
      return work.done(`Export ${name} failed: ${message}`, "error");
    }
    const cd = r.headers.get("Content-Disposition") || "";
    const m = cd.match(/filename="([^"]+)"/);
    const a = document.createElement("a");
    a.href = URL.createObjectURL(await r.blob());
    a.download = m ? m[1] : `brushgraph.${what}`;
    document.body.appendChild(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(a.href), 10000);
    work.done(`Exported ${a.download}`);
  } catch (err) {
    work.done(`Export ${name} failed: ${err.message}`, "error");
  } finally {
    button.removeAttribute("aria-busy");
  }
}

main().catch((err) => {
  $("start-error").textContent = `Startup failed: ${err.message}`;
  console.error(err);
});
