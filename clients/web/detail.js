// The Detail slider's scale (GET /api/documents/<id>/detail, events/live/detail.py): the
// slider's position p in [0, 1] names the λ whose cut has about n_leaves ** p regions, so
// equal steps of the slider multiply the regions by about equal factors (λ itself is uneven:
// most of a photo's boundaries lie in a narrow band of it). Right is more detail. The photo
// drawing (Result view and SVG export, events/live/exports.py) keeps about as many paths as
// the position names, merged by fit from the leaves: `vectorize --detail` at that position.

export class DetailScale {
  constructor(table) {
    this.steps = table.steps;
    this.nLeaves = table.n_leaves;
    this.lambdas = Float64Array.from(table.lambda); // non-increasing in the position
    this.regions = Int32Array.from(table.regions);
    this.paths = Int32Array.from(table.paths); // the compact drawing's allowed paths
    this.compact = table.compact; // the presets drawn at `paths` (photo)
  }

  static async load(docId, token) {
    const r = await fetch(`/api/documents/${docId}/detail`, {
      headers: { Authorization: `Bearer ${token}` },
    });
    if (!r.ok) throw new Error(`the Detail scale: HTTP ${r.status}`);
    return new DetailScale(await r.json());
  }

  index(position) {
    return Math.min(this.steps, Math.max(0, Math.round(position * this.steps)));
  }

  // The λ at slider position `position` (snapped to the slider's steps).
  lambdaAt(position) {
    return this.lambdas[this.index(position)];
  }

  // About how many regions the Base's cut has at `position`.
  regionsAt(position) {
    return this.regions[this.index(position)];
  }

  // About how many paths the photo drawing has at `position` (it is allowed that many).
  pathsAt(position) {
    return this.paths[this.index(position)];
  }

  // The slider position that shows λ `lam`: the coarsest step whose λ is at most `lam` (its
  // cut has at least `lam`'s regions). The hub draws the photo SVG at the same step
  // (events/live/detail.py, position_index), so a λ set elsewhere (another client, the
  // History) is shown where its download is drawn.
  positionOf(lam) {
    const l = this.lambdas;
    for (let i = 0; i <= this.steps; i++) if (l[i] <= lam) return i / this.steps;
    return 1;
  }

  // The factor the regions change by per tenth of the slider.
  factorPerTenth() {
    return this.nLeaves ** 0.1;
  }
}
