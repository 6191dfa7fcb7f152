// The Detail slider's scale (GET /api/documents/<id>/detail, events/live/detail.py): the
// slider's position p in [0, 1] names the λ whose cut has about n_leaves ** p regions, so
// equal steps of the slider multiply the regions by about equal factors (λ itself is uneven:
// most of a photo's boundaries lie in a narrow band of it). Right is more detail.

export class DetailScale {
  constructor(table) {
    this.steps = table.steps;
    this.nLeaves = table.n_leaves;
    this.lambdas = Float64Array.from(table.lambda); // non-increasing in the position
    this.regions = Int32Array.from(table.regions);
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

  // The slider position that shows λ `lam`: between the two steps whose λ bracket it,
  // interpolated (a λ set elsewhere, e.g. by another client or the History, need not be one
  // of the scale's).
  positionOf(lam) {
    const l = this.lambdas;
    if (lam >= l[0]) return 0;
    for (let i = 0; i < this.steps; i++) {
      if (lam >= l[i + 1]) {
        const t = l[i] > l[i + 1] ? (l[i] - lam) / (l[i] - l[i + 1]) : 1;
        return (i + t) / this.steps;
      }
    }
    return 1;
  }

  // The factor the regions change by per tenth of the slider.
  factorPerTenth() {
    return this.nLeaves ** 0.1;
  }
}
