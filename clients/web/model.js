// The client's mirror of a document: the Base's edge geometry (sent once per base id) and the
// State after some seq, updated from the hub's diffs. Formats: docs/protocol.md.

function b64bytes(s) {
  const bin = atob(s);
  const out = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) out[i] = bin.charCodeAt(i);
  return out;
}

// Edge geometry of a Base. Points are pixel corners in area coordinates (0..W, 0..H);
// edge k is points[offsets[k] .. offsets[k+1]) as (x, y) pairs.
export class BaseGeometry {
  constructor(msg) {
    this.baseId = msg.base_id;
    this.width = msg.width;
    this.height = msg.height;
    this.nEdges = msg.n_edges;
    this.points = new Uint16Array(b64bytes(msg.points).buffer);
    this.offsets = new Int32Array(b64bytes(msg.offsets).buffer);
    this.strength = new Float32Array(b64bytes(msg.strength).buffer);
    this.curves = curvePoints(this.points, this.offsets);
  }
}

// The fitting polyline of each edge, built as the SVG export's is from the midpoints of its
// unit crack steps with its two ends kept exact, then smoothed by a 5-point moving average (a
// staircase becomes the slope it stands for; points stay within about half a pixel) and
// stripped of collinear points. Returns {pts: Float32Array of x, y, offsets: Int32Array}.
export function curvePoints(points, offsets) {
  const n = offsets.length - 1;
  const outOffsets = new Int32Array(n + 1);
  const out = [];
  const mx = [];
  const my = [];
  for (let k = 0; k < n; k++) {
    const a = offsets[k];
    const b = offsets[k + 1];
    mx.length = 0;
    my.length = 0;
    mx.push(points[2 * a]);
    my.push(points[2 * a + 1]);
    for (let i = a; i < b - 1; i++) {
      const x0 = points[2 * i];
      const y0 = points[2 * i + 1];
      const dx = points[2 * i + 2] - x0;
      const dy = points[2 * i + 3] - y0;
      const steps = Math.max(Math.abs(dx), Math.abs(dy));
      for (let t = 0; t < steps; t++) {
        mx.push(x0 + (dx * (t + 0.5)) / steps);
        my.push(y0 + (dy * (t + 0.5)) / steps);
      }
    }
    mx.push(points[2 * (b - 1)]);
    my.push(points[2 * (b - 1) + 1]);
    smoothInto(mx, my, out);
    outOffsets[k + 1] = out.length / 2;
  }
  return { pts: Float32Array.from(out), offsets: outOffsets };
}

// Append the moving average of (xs, ys) (ends pinned, the window shrinking near them) to `out`,
// reduced by Douglas-Peucker to the points that matter at 0.15 px (fewer segments to draw).
function smoothInto(xs, ys, out) {
  const m = xs.length;
  const sx = new Float64Array(m);
  const sy = new Float64Array(m);
  for (let i = 0; i < m; i++) {
    const h = Math.min(2, i, m - 1 - i);
    let x = 0;
    let y = 0;
    for (let j = i - h; j <= i + h; j++) {
      x += xs[j];
      y += ys[j];
    }
    sx[i] = x / (2 * h + 1);
    sy[i] = y / (2 * h + 1);
  }
  const keep = new Uint8Array(m);
  keep[0] = 1;
  keep[m - 1] = 1;
  const stack = [0, m - 1];
  while (stack.length) {
    const j = stack.pop();
    const i = stack.pop();
    const dx = sx[j] - sx[i];
    const dy = sy[j] - sy[i];
    const len = Math.hypot(dx, dy);
    let worst = -1;
    let far = 0.15;
    for (let k = i + 1; k < j; k++) {
      // Distance to the chord, or to its one point when the piece is closed (a loop).
      const d =
        len > 1e-9
          ? Math.abs((sx[k] - sx[i]) * dy - (sy[k] - sy[i]) * dx) / len
          : Math.hypot(sx[k] - sx[i], sy[k] - sy[i]);
      if (d > far) {
        far = d;
        worst = k;
      }
    }
    if (worst < 0) continue;
    keep[worst] = 1;
    stack.push(i, worst, worst, j);
  }
  for (let i = 0; i < m; i++) if (keep[i]) out.push(sx[i], sy[i]);
}

// Append the curve through q[a .. b) (flat x, y pairs) to `path`.
function curveTo(path, q, a, b) {
  path.moveTo(q[2 * a], q[2 * a + 1]);
  if (b - a <= 2) {
    path.lineTo(q[2 * b - 2], q[2 * b - 1]);
    return;
  }
  for (let i = a + 1; i < b - 2; i++) {
    const x = q[2 * i];
    const y = q[2 * i + 1];
    path.quadraticCurveTo(x, y, (x + q[2 * i + 2]) / 2, (y + q[2 * i + 3]) / 2);
  }
  path.quadraticCurveTo(q[2 * b - 4], q[2 * b - 3], q[2 * b - 2], q[2 * b - 1]);
}

// The State after `seq`: lambda, visible (Uint8Array 0/1 per edge), forced marks, geometry.
export class Mirror {
  constructor(base, s) {
    this.base = base;
    this.seq = s.seq;
    this.stateHash = s.state_hash;
    this.lambda = s.lambda;
    this.regions = s.regions;
    this.undo = s.undo;
    this.redo = s.redo;
    const n = s.n_edges ?? base.nEdges;
    const bits = b64bytes(s.visible);
    this.visible = new Uint8Array(n);
    for (let k = 0; k < n; k++) this.visible[k] = (bits[k >> 3] >> (k & 7)) & 1;
    this.forced = new Int8Array(n);
    for (const [k, m] of s.forced) this.forced[k] = m;
    this.geometry = new Map(Object.entries(s.geometry).map(([k, v]) => [Number(k), v]));
    this.added = decodeAdded(s.added);
  }

  get nEdges() {
    return this.visible.length;
  }

  // Freehand insertions change how many edges the map has (undo can shrink it again).
  resize(n) {
    if (n === this.visible.length) return;
    const v = new Uint8Array(n);
    const f = new Int8Array(n);
    v.set(this.visible.subarray(0, Math.min(n, this.visible.length)));
    f.set(this.forced.subarray(0, Math.min(n, this.forced.length)));
    this.visible = v;
    this.forced = f;
  }

  // Counted once per seq (the page reads it after every event and frame).
  get nVisible() {
    if (this.counted === this.seq) return this.visibleCount;
    let n = 0;
    for (let k = 0; k < this.visible.length; k++) n += this.visible[k];
    this.counted = this.seq;
    this.visibleCount = n;
    return n;
  }

  // Fold one `event` broadcast in. Returns false (and changes nothing) if it is not seq + 1.
  apply(msg) {
    const ev = msg.event;
    if (ev.seq !== this.seq + 1) return false;
    const d = msg.diff;
    if (d) {
      this.lambda = d.lambda;
      if (d.n_edges !== undefined) this.resize(d.n_edges);
      if ("added" in d) this.added = decodeAdded(d.added);
      for (const k of d.shown) this.visible[k] = 1;
      for (const k of d.hidden) this.visible[k] = 0;
      for (const [k, m] of d.forced) this.forced[k] = m;
      for (const [k, g] of Object.entries(d.geometry)) {
        if (g === null) this.geometry.delete(Number(k));
        else this.geometry.set(Number(k), g);
      }
      this.regions = d.regions_after;
      this.undo = d.undo;
      this.redo = d.redo;
    }
    this.stateHash = ev.state_hash;
    this.seq = ev.seq;
    return true;
  }

  // A local preview of a threshold: the edges the hub will show there (engine/regions.py):
  // forced visible, or following λ with strength above it, less the orphans, an edge with one
  // region on both sides. In the map those edges draw (with the frame, which always parts the
  // picture from the outside) that is an edge no cycle passes through: a bridge.
  previewVisible(lambda) {
    const v = new Uint8Array(this.nEdges);
    const s = this.base.strength;
    const a = this.added;
    // strengths are float32 and the engine compares them with λ in float32 (numpy casts the
    // Python float): in double, a strength rounded up from the level λ sits at would show
    const lam = Math.fround(lambda);
    for (let k = 0; k < v.length; k++) {
      const f = this.forced[k];
      const st = k < s.length ? s[k] : a ? a.strength[k - a.first] : 0;
      v[k] = f === 1 || (f === 0 && st > lam) ? 1 : 0;
    }
    const g = this.graph();
    const drawn = Uint8Array.from(v, (x, k) => x | g.frame[k]);
    const bridge = bridges(g, drawn);
    for (let k = 0; k < v.length; k++) if (bridge[k] && !g.frame[k]) v[k] = 0;
    return v;
  }

  // The edge graph of this State's edges (the Base's and Freehand's), built once per set.
  graph() {
    if (!this.edgeGraph || this.edgeGraph.added !== this.added || this.edgeGraph.n !== this.nEdges) {
      this.edgeGraph = edgeGraph(this.base, this.added, this.nEdges);
    }
    return this.edgeGraph;
  }
}

// The graph `n` edges make: each edge's two end vertices (ids 0 .. nVertices - 1, -1 for an
// edge with no geometry) in `ends` (2n), and `frame` (n, 0/1): the edge runs along the image
// frame (every point on one side of the picture).
function edgeGraph(base, added, n) {
  const ends = new Int32Array(2 * n).fill(-1);
  const frame = new Uint8Array(n);
  const ids = new Map(); // end point key -> vertex id
  const addeds = [added];
  const two = [0, 0];
  for (let k = 0; k < n; k++) {
    if (!edgeEnds(base, addeds, k, two)) continue;
    for (let e = 0; e < 2; e++) {
      let id = ids.get(two[e]);
      if (id === undefined) ids.set(two[e], (id = ids.size));
      ends[2 * k + e] = id;
    }
    frame[k] = onFrame(edgePoints(base, addeds, k), base.width, base.height) ? 1 : 0;
  }
  return { ends, frame, nVertices: ids.size, added, n };
}

// Whether every point of `p` (flat x, y) lies on one side of the w × h frame.
function onFrame(p, w, h) {
  const all = (i0, value) => {
    for (let i = i0; i < p.length; i += 2) if (p[i] !== value) return false;
    return true;
  };
  return p.length > 0 && (all(0, 0) || all(0, w) || all(1, 0) || all(1, h));
}

// The bridges among the edges flagged in `present` (Uint8Array 0/1 per edge) of graph `g`
// (edgeGraph): the edges on no cycle, whose removal parts their ends (Tarjan's low-link, by
// edge so that parallel edges make a cycle; iterative, as a map has thousands of edges).
// Returns a Uint8Array, 1 for a bridge.
export function bridges(g, present) {
  const n = present.length;
  const nv = g.nVertices;
  const start = new Int32Array(nv + 1);
  const uses = (k) => present[k] && g.ends[2 * k] >= 0 && g.ends[2 * k] !== g.ends[2 * k + 1];
  for (let k = 0; k < n; k++) if (uses(k)) start[g.ends[2 * k] + 1]++, start[g.ends[2 * k + 1] + 1]++;
  for (let i = 0; i < nv; i++) start[i + 1] += start[i];
  const fill = start.slice(0, nv);
  const to = new Int32Array(start[nv]);
  const via = new Int32Array(start[nv]);
  for (let k = 0; k < n; k++) {
    if (!uses(k)) continue;
    const [a, b] = [g.ends[2 * k], g.ends[2 * k + 1]];
    to[fill[a]] = b;
    via[fill[a]++] = k;
    to[fill[b]] = a;
    via[fill[b]++] = k;
  }
  const out = new Uint8Array(n);
  const disc = new Int32Array(nv).fill(-1);
  const low = new Int32Array(nv);
  const up = new Int32Array(nv).fill(-1); // the edge a vertex was reached by
  const next = new Int32Array(nv); // its next adjacency slot to look at
  const stack = new Int32Array(nv);
  let time = 0;
  for (let root = 0; root < nv; root++) {
    if (disc[root] >= 0) continue;
    let top = 0;
    stack[0] = root;
    disc[root] = low[root] = time++;
    next[root] = start[root];
    while (top >= 0) {
      const v = stack[top];
      if (next[v] < start[v + 1]) {
        const i = next[v]++;
        if (via[i] === up[v]) continue;
        const w = to[i];
        if (disc[w] < 0) {
          disc[w] = low[w] = time++;
          up[w] = via[i];
          next[w] = start[w];
          stack[++top] = w;
        } else if (disc[w] < low[v]) low[v] = disc[w];
        continue;
      }
      top -= 1;
      if (top < 0) break;
      const u = stack[top];
      if (low[v] < low[u]) low[u] = low[v];
      if (low[v] > disc[u]) out[up[v]] = 1;
    }
  }
  return out;
}

// Edges appended by Freehand insertions: ids first .. first + n - 1, offsets relative.
function decodeAdded(a) {
  if (!a) return null;
  return {
    first: a.first,
    n: a.n,
    points: new Uint16Array(b64bytes(a.points).buffer),
    offsets: new Int32Array(b64bytes(a.offsets).buffer),
    strength: new Float32Array(b64bytes(a.strength).buffer),
    get curves() {
      // Computed when first drawn: most states never have added edges drawn at all.
      const value = curvePoints(this.points, this.offsets);
      Object.defineProperty(this, "curves", { value });
      return value;
    },
  };
}

// A Path2D of the edges whose flag is set (or of the ids in `only`), in image pixel units, as
// fitted curves (smoothing overrides as they are); `mirror` gives the overrides and the edges
// Freehand added.
export function edgesPath(base, flags, mirror, only = null) {
  const path = new Path2D();
  const geometry = mirror && mirror.geometry;
  const added = mirror && mirror.added;
  const add = (k) => {
    const g = geometry && geometry.size && geometry.get(k);
    if (g) {
      path.moveTo(g[0], g[1]);
      for (let i = 2; i < g.length; i += 2) path.lineTo(g[i], g[i + 1]);
      return;
    }
    if (k < base.nEdges) return curveTo(path, base.curves.pts, base.curves.offsets[k], base.curves.offsets[k + 1]);
    const j = k - (added ? added.first : 0);
    if (!added || j >= added.n) return;
    const c = added.curves;
    curveTo(path, c.pts, c.offsets[j], c.offsets[j + 1]);
  };
  if (only) {
    for (const k of only) add(k);
  } else {
    for (let k = 0; k < flags.length; k++) if (flags[k]) add(k);
  }
  return path;
}

// The Base's edges sorted by strength into bands, each one Path2D built once per Base, so that
// drawing a set of visible edges (a λ preview frame, or the State after an edit) strokes the
// bands it shows whole and builds a path only of the rest: the band a threshold falls in, the
// edges a brush marked, smoothed or added. A threshold shows a prefix of the bands.
export class EdgeBands {
  constructor(base, count = 64) {
    this.base = base;
    const n = base.nEdges;
    const s = base.strength;
    const ids = Array.from({ length: n }, (_, k) => k).sort((a, b) => s[b] - s[a] || a - b);
    this.bandOf = new Int32Array(n);
    this.bands = [];
    const size = Math.max(1, Math.ceil(n / count));
    for (let i = 0; i < n; i += size) {
      const band = Int32Array.from(ids.slice(i, i + size));
      for (const k of band) this.bandOf[k] = this.bands.length;
      this.bands.push({ ids: band, path: edgesPath(base, null, null, band) });
    }
  }

  // The edges flagged in `visible` (a flag per edge of `mirror`, Freehand's included), as
  // {whole: the bands shown whole, some: the other edges shown}.
  split(visible, mirror) {
    const n = this.base.nEdges;
    const smoothed = new Uint8Array(this.bands.length);
    for (const k of mirror.geometry.keys()) if (k < n) smoothed[this.bandOf[k]] = 1;
    const whole = [];
    const some = [];
    for (let i = 0; i < this.bands.length; i++) {
      const ids = this.bands[i].ids;
      let shown = 0;
      for (let j = 0; j < ids.length; j++) shown += visible[ids[j]];
      if (shown === ids.length && !smoothed[i]) whole.push(i);
      else if (shown) for (const k of ids) if (visible[k]) some.push(k);
    }
    for (let k = n; k < visible.length; k++) if (visible[k]) some.push(k);
    return { whole, some };
  }

  // Path2Ds drawing exactly the edges flagged in `visible`, as `edgesPath` would.
  paths(visible, mirror) {
    const { whole, some } = this.split(visible, mirror);
    const out = whole.map((i) => this.bands[i].path);
    if (some.length) out.push(edgesPath(this.base, null, mirror, some));
    return out;
  }
}

// The box [x0, y0, x1, y1] (image pixels) around `edges`, smoothing overrides included.
export function edgesBox(base, mirror, edges) {
  let x0 = Infinity;
  let y0 = Infinity;
  let x1 = -Infinity;
  let y1 = -Infinity;
  const take = (p) => {
    for (let i = 0; i < p.length; i += 2) {
      x0 = Math.min(x0, p[i]);
      x1 = Math.max(x1, p[i]);
      y0 = Math.min(y0, p[i + 1]);
      y1 = Math.max(y1, p[i + 1]);
    }
  };
  const addeds = [mirror && mirror.added];
  for (const k of edges) {
    const p = edgePoints(base, addeds, k);
    if (p) take(p);
    const g = mirror && mirror.geometry.get(k);
    if (g) take(g);
  }
  return x0 <= x1 ? [x0, y0, x1, y1] : [0, 0, 0, 0];
}

// The keys (x * 65536 + y) of edge `k`'s two end points into `out`; false if it is unknown.
function edgeEnds(base, addeds, k, out) {
  let pts = base.points;
  let a;
  let b;
  if (k < base.nEdges) {
    a = base.offsets[k];
    b = base.offsets[k + 1] - 1;
  } else {
    const add = addeds.find((x) => x && k - x.first >= 0 && k - x.first < x.n);
    if (!add) return false;
    pts = add.points;
    a = add.offsets[k - add.first];
    b = add.offsets[k - add.first + 1] - 1;
  }
  out[0] = pts[2 * a] * 65536 + pts[2 * a + 1];
  out[1] = pts[2 * b] * 65536 + pts[2 * b + 1];
  return true;
}

// The corner points of edge `k` as [x0, y0, x1, y1, ...]: the Base's, else those of the edges
// Freehand added in one of `addeds` (the State's after an event, then before it).
function edgePoints(base, addeds, k) {
  if (k < base.nEdges) return base.points.subarray(2 * base.offsets[k], 2 * base.offsets[k + 1]);
  for (const a of addeds) {
    const j = a ? k - a.first : -1;
    if (a && j >= 0 && j < a.n) return a.points.subarray(2 * a.offsets[j], 2 * a.offsets[j + 1]);
  }
  return null;
}

// How many outlines `edges` make: runs of edges joined end to end (an outline the user sees is
// often several edges of the graph, split at junctions).
function countOutlines(edges, endsOf) {
  const m = edges.length;
  const parent = new Int32Array(m);
  for (let i = 0; i < m; i++) parent[i] = i;
  const find = (a) => {
    while (parent[a] !== a) {
      parent[a] = parent[parent[a]];
      a = parent[a];
    }
    return a;
  };
  const ends = new Map(); // end point key -> the index of an edge ending there
  let n = m;
  const join = (key, i) => {
    const other = ends.get(key);
    if (other === undefined) return ends.set(key, i);
    const a = find(other);
    const b = find(i);
    if (a !== b) {
      parent[a] = b;
      n -= 1;
    }
  };
  const two = [0, 0];
  for (let i = 0; i < m; i++) {
    if (!endsOf(edges[i], two)) continue;
    join(two[0], i);
    join(two[1], i);
  }
  return n;
}

/** How far (px) a cut piece's point may lie from the smoothed curve it was cut from. */
const ON_CURVE_PX = 0.05;

/** Whether (x, y) lies within ``eps`` px of the polyline ``c`` (flat [x0, y0, x1, y1, ...]). */
function nearPolyline(x, y, c, eps) {
  for (let i = 0; i + 3 < c.length; i += 2) {
    const ax = c[i], ay = c[i + 1], dx = c[i + 2] - ax, dy = c[i + 3] - ay;
    const len2 = dx * dx + dy * dy;
    const t = len2 > 0 ? Math.max(0, Math.min(1, ((x - ax) * dx + (y - ay) * dy) / len2)) : 0;
    if (Math.hypot(ax + t * dx - x, ay + t * dy - y) <= eps) return true;
  }
  return false;
}

// A diff as the user sees it: outlines added, removed and reshaped. An edge hidden because
// pieces over the same pixels replaced it (a Freehand line cutting it), and those pieces, are
// neither added nor removed; a piece whose curve lies on the smoothed curve of the edge it
// replaced is not reshaped either. `before` / `after`: the Freehand-added edges around the
// event; `curvesBefore`: the State's geometry overrides before it (edge id -> flat x, y list).
export function outlineChanges(base, diff, before, after, curvesBefore = new Map()) {
  const addeds = [after, before];
  const pointsOf = (k) => edgePoints(base, addeds, k);
  const endsOf = (k, out) => edgeEnds(base, addeds, k, out);
  const keys = (ids) => {
    const s = new Set();
    for (const k of ids) {
      const p = pointsOf(k);
      if (p) for (let i = 0; i < p.length; i += 2) s.add(p[i] * 65536 + p[i + 1]);
    }
    return s;
  };
  const covered = (k, s) => {
    const p = pointsOf(k);
    if (!p || !s.size) return false;
    for (let i = 0; i < p.length; i += 2) if (!s.has(p[i] * 65536 + p[i + 1])) return false;
    return true;
  };
  let added = diff.shown;
  let removed = diff.hidden;
  if (diff.topology_changed) {
    // only an insertion (or its undo) replaces edges by pieces
    const shownKeys = keys(diff.shown);
    const hiddenKeys = keys(diff.hidden);
    added = diff.shown.filter((k) => !covered(k, hiddenKeys));
    removed = diff.hidden.filter((k) => !covered(k, shownKeys));
  }
  let reshaped = Object.keys(diff.geometry).map(Number);
  if (diff.topology_changed) {
    // a smoothed edge the line cut: its curve dropped, pieces on the same curve put in
    const pointsIn = (curves) => {
      const s = new Set();
      for (const g of curves) if (g) for (let i = 0; i < g.length; i += 2) s.add(`${g[i]},${g[i + 1]}`);
      return s;
    };
    // A piece lies on the dropped curve when each of its points is one of the curve's or on
    // one of its segments: the cut adds a junction between two of the curve's points. Its undo
    // is the same seen backwards: the pieces' curves dropped lie on the whole curve put back.
    const onCurves = (g, curves) => {
      if (!g || !curves.length) return false;
      const vertices = pointsIn(curves);
      for (let i = 0; i < g.length; i += 2) {
        if (vertices.has(`${g[i]},${g[i + 1]}`)) continue;
        if (!curves.some((c) => nearPolyline(g[i], g[i + 1], c, ON_CURVE_PX))) return false;
      }
      return true;
    };
    const put = reshaped.filter((k) => diff.geometry[k] !== null);
    const oldCurves = reshaped
      .filter((k) => diff.geometry[k] === null)
      .map((k) => curvesBefore.get(k))
      .filter(Boolean);
    const newCurves = put.map((k) => diff.geometry[k]);
    reshaped = reshaped.filter((k) =>
      diff.geometry[k] === null
        ? !onCurves(curvesBefore.get(k), newCurves)
        : !onCurves(diff.geometry[k], oldCurves),
    );
  }
  return {
    added: countOutlines(added, endsOf),
    removed: countOutlines(removed, endsOf),
    reshaped: countOutlines(reshaped, endsOf),
  };
}
