// Drawing, in one of three views: "outlines" (the faded photo under the visible edges, drawn as
// fitted curves a constant width in screen pixels), "result" (the server's SVG export itself,
// so what is shown is what is exported) and "plotted" (the server's as-plotted preview). Pan and
// zoom, brush trails, flashes of what an edit changed, other people's cursors, and a minimap of
// the whole drawing with the viewport on it.

import { EdgeBands, edgesBox, edgesPath } from "./model.js";

// A flash fades in this many steps: the overlay is redrawn at each, not at every frame.
const FADE_STEPS = 6;

export class View {
  // toolbar: the element over the top of the stage (the view buttons and note), kept clear of
  // the picture at the fit zoom.
  constructor(canvas, minimap, toolbar = null) {
    this.canvas = canvas;
    this.toolbar = toolbar;
    this.topInset = 0;
    // Opaque: copying the photo layer into it is a plain copy, not a blend.
    this.ctx = canvas.getContext("2d", { alpha: false });
    // What moves every frame (flashes fading, the brush outline, trails, cursors) is drawn on a
    // transparent canvas over it, so that a frame of those redraws neither photo nor edges,
    // and a new set of edges (a λ frame) is one photo copy and one stroke.
    this.overlay = document.createElement("canvas");
    this.overlay.className = "overlay";
    this.overlay.setAttribute("aria-hidden", "true");
    canvas.after(this.overlay);
    this.octx = this.overlay.getContext("2d");
    this.minimap = minimap;
    this.mctx = minimap.getContext("2d");
    this.base = null;
    this.image = null;
    this.opacity = 0.35;
    this.mode = "outlines";
    this.result = null; // an <img> of the SVG export of what is shown
    this.plotted = null; // an <img> of the as-plotted preview
    this.zoom = 1;
    this.panX = 0;
    this.panY = 0;
    this.paths = []; // the Path2Ds of the visible edges (EdgeBands.paths)
    this.shownEdges = null; // [mirror, visible flags] they draw
    this.flashes = []; // {path, colour, until, dash}
    this.boxes = []; // {bbox, colour, until} highlighted regions
    this.trail = null; // {points, radius, colour}
    this.cursors = new Map(); // peer -> {x, y, name, colour}
    this.pointer = null; // {x, y, radius} the own brush outline
    // A frame is asked for only when something changed or a flash is fading: an idle page
    // asks for none (a frame loop that never stops costs the browser CPU for nothing).
    this.frameAsked = false;
    this.frame = () => {
      this.frameAsked = false;
      if (this.dirty || this.animationStepped()) this.draw();
      if (this.flashes.length || this.boxes.length) this.askFrame();
    };
    this.dirty = true;
    new ResizeObserver(() => this.resize()).observe(canvas.parentElement);
  }

  get dirty() {
    return this.isDirty;
  }

  // Setting it asks for a frame, in which the view is redrawn.
  set dirty(value) {
    this.isDirty = value;
    if (value) this.askFrame();
  }

  askFrame() {
    if (this.frameAsked) return;
    this.frameAsked = true;
    requestAnimationFrame(this.frame);
  }

  resize() {
    const dpr = window.devicePixelRatio || 1;
    const r = this.canvas.parentElement.getBoundingClientRect();
    this.canvas.width = Math.max(1, Math.round(r.width * dpr));
    this.canvas.height = Math.max(1, Math.round(r.height * dpr));
    this.canvas.style.width = `${r.width}px`;
    this.canvas.style.height = `${r.height}px`;
    this.overlay.width = this.canvas.width;
    this.overlay.height = this.canvas.height;
    this.overlay.style.width = `${r.width}px`;
    this.overlay.style.height = `${r.height}px`;
    this.cssSize = [r.width, r.height];
    this.measureToolbar();
    this.dirty = true;
  }

  // The stage's top band the toolbar covers, in CSS px (its bottom edge plus a gap), cached:
  // fitZoom runs while drawing, which must not force a layout.
  measureToolbar() {
    const t = this.toolbar;
    if (!t || t.hidden) return void (this.topInset = 0);
    const bottom = t.getBoundingClientRect().bottom - this.canvas.getBoundingClientRect().top;
    this.topInset = bottom > 0 ? bottom + 4 : 0;
  }

  setBase(base) {
    this.base = base;
    this.bands = new EdgeBands(base);
    this.fit();
  }

  // Draw the edges flagged in `visible` (a flag per edge of `mirror`).
  setVisible(mirror, visible) {
    this.paths = this.bands.paths(visible, mirror);
    this.shownEdges = [mirror, visible];
    this.onePath = null;
    this.pathVersion = (this.pathVersion || 0) + 1;
    this.dirty = true;
  }

  // The visible edges as one Path2D (built when first asked for: hit tests, not drawing).
  get path() {
    if (!this.shownEdges) return null;
    if (!this.onePath) this.onePath = edgesPath(this.base, this.shownEdges[1], this.shownEdges[0]);
    return this.onePath;
  }

  // Flash the edges an edit changed. A change of hundreds of edges (a λ step) is the whole
  // picture changing: seen without a flash, which would cost a slow wide stroke of them all.
  flash(edges, colour, mirror, dash = false) {
    if (!edges.length || edges.length > 300) return;
    const path = edgesPath(this.base, null, mirror, edges);
    const box = edgesBox(this.base, mirror, edges);
    this.flashes.push({ path, box, colour, dash, until: performance.now() + 1600 });
    this.dirty = true;
  }

  highlight(bbox, colour = "#ff3b30") {
    this.boxes.push({ bbox, colour, until: performance.now() + 2500 });
    this.dirty = true;
  }

  // -- coordinates

  toImage(clientX, clientY) {
    const r = this.canvas.getBoundingClientRect();
    return [(clientX - r.left - this.panX) / this.zoom, (clientY - r.top - this.panY) / this.zoom];
  }

  fit() {
    if (!this.base) return;
    const r = this.canvas.getBoundingClientRect();
    this.measureToolbar();
    this.zoom = this.fitZoom();
    const top = this.topInset;
    this.panX = (r.width - this.base.width * this.zoom) / 2;
    this.panY = top + (r.height - top - this.base.height * this.zoom) / 2;
    this.dirty = true;
  }

  zoomAt(clientX, clientY, factor) {
    const r = this.canvas.getBoundingClientRect();
    const sx = clientX - r.left;
    const sy = clientY - r.top;
    const z = Math.min(64, Math.max(0.05, this.zoom * factor));
    this.panX = sx - ((sx - this.panX) * z) / this.zoom;
    this.panY = sy - ((sy - this.panY) * z) / this.zoom;
    this.zoom = z;
    this.dirty = true;
  }

  panBy(dx, dy) {
    this.panX += dx;
    this.panY += dy;
    this.dirty = true;
  }

  // The canvas's size in CSS pixels, known without a layout (drawing must not force one).
  size() {
    if (this.cssSize) return { width: this.cssSize[0], height: this.cssSize[1] };
    return this.canvas.getBoundingClientRect();
  }

  // The zoom at which the whole image fits the stage below the toolbar's band.
  fitZoom() {
    const r = this.size();
    const height = Math.max(1, r.height - this.topInset);
    return Math.min(r.width / this.base.width, height / this.base.height) * 0.95 || 1;
  }

  // Centre the view on an image-space box, zoomed so that it fills about a third of the stage
  // but never more than 4x the fit zoom (2x at least): a tiny region keeps its surroundings.
  showBox([x0, y0, x1, y1]) {
    const r = this.canvas.getBoundingClientRect();
    const w = Math.max(8, x1 - x0);
    const h = Math.max(8, y1 - y0);
    const cap = Math.max(4 * this.fitZoom(), 2);
    this.zoom = Math.min(cap, Math.min(r.width / w, r.height / h) / 3);
    this.panX = r.width / 2 - ((x0 + x1) / 2) * this.zoom;
    this.panY = r.height / 2 - ((y0 + y1) / 2) * this.zoom;
    this.dirty = true;
  }

  centreOn(x, y) {
    const r = this.canvas.getBoundingClientRect();
    this.panX = r.width / 2 - x * this.zoom;
    this.panY = r.height / 2 - y * this.zoom;
    this.dirty = true;
  }

  // -- drawing

  draw() {
    this.dirty = false;
    const { ctx, canvas } = this;
    const dpr = window.devicePixelRatio || 1;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    if (!this.base) {
      ctx.fillStyle = "#f4f4f2";
      ctx.fillRect(0, 0, canvas.width, canvas.height);
      return;
    }
    if (this.mode === "plotted") {
      this.layerKey = null;
      this.clearOverlay();
      return this.drawPlotted();
    }
    // The photo, the result and the edges change far less often than the overlays: they are
    // redrawn only when their key changes.
    // (an image joins as "[object …]": the result is keyed by its blob URL, one per rendering)
    const key = [this.pathVersion, this.zoom, this.panX, this.panY, this.opacity, this.mode,
      this.result && this.result.src, this.image, canvas.width, canvas.height].join();
    if (key !== this.layerKey) this.drawLayer(key, dpr);
    this.drawOverlay(dpr);
    this.drawMinimap();
  }

  // Whether a flash reached its next fade step or a flash or highlight ended since the last
  // frame drawn.
  animationStepped() {
    if (!this.flashes.length && !this.boxes.length) return false;
    const now = performance.now();
    const flashes = this.flashes.map((f) => this.fade(f, now));
    const key = [...flashes, ...this.boxes.map((b) => b.until > now)].join();
    if (key === this.animationKey) return false;
    this.animationKey = key;
    return true;
  }

  fade(f, now) {
    return Math.ceil(Math.max(0, Math.min(1, (f.until - now) / 600)) * FADE_STEPS) / FADE_STEPS;
  }

  clearOverlay() {
    if (this.overlayEmpty) return;
    this.octx.setTransform(1, 0, 0, 1, 0, 0);
    this.octx.clearRect(0, 0, this.overlay.width, this.overlay.height);
    this.overlayEmpty = true;
  }

  // Flashes, highlighted regions, the brush trail and outline, peer cursors.
  drawOverlay(dpr) {
    this.clearOverlay();
    const ctx = this.octx;
    const now = performance.now();
    this.flashes = this.flashes.filter((f) => f.until > now);
    this.boxes = this.boxes.filter((b) => b.until > now);
    const trail = this.trail && this.trail.points.length;
    if (!this.flashes.length && !this.boxes.length && !trail && !this.pointer && !this.cursors.size) {
      this.tagBoxes = [];
      return;
    }
    this.overlayEmpty = false;
    // A flash is stroked once into its own layer (wide strokes are slow to rasterize) and
    // faded by copying that layer with less and less alpha.
    for (const f of this.flashes) {
      if (f.key !== this.layerKey) this.drawFlash(f, dpr);
      if (!f.layer.width || !f.layer.height) continue; // out of view
      ctx.globalAlpha = this.fade(f, now);
      ctx.drawImage(f.layer, f.x, f.y);
    }
    ctx.globalAlpha = 1;
    const z = this.zoom * dpr;
    ctx.setTransform(z, 0, 0, z, this.panX * dpr, this.panY * dpr);
    const px = 1 / this.zoom; // one CSS pixel in image units
    ctx.lineJoin = "round";
    ctx.lineCap = "round";
    for (const b of this.boxes) {
      const [x0, y0, x1, y1] = b.bbox;
      ctx.strokeStyle = b.colour;
      ctx.lineWidth = 2 * px;
      // At least 24 screen pixels across, so a 1-px region is seen at a modest zoom.
      const cx = (x0 + x1) / 2;
      const cy = (y0 + y1) / 2;
      const hw = Math.max((x1 - x0) / 2 + 3 * px, 12 * px);
      const hh = Math.max((y1 - y0) / 2 + 3 * px, 12 * px);
      ctx.strokeRect(cx - hw, cy - hh, 2 * hw, 2 * hh);
    }
    if (trail) {
      ctx.strokeStyle = this.trail.colour;
      ctx.globalAlpha = 0.35;
      ctx.lineWidth = this.trail.radius * 2;
      ctx.beginPath();
      const p = this.trail.points;
      ctx.moveTo(p[0][0], p[0][1]);
      for (const q of p) ctx.lineTo(q[0], q[1]);
      if (p.length === 1) ctx.lineTo(p[0][0] + 0.01, p[0][1]);
      ctx.stroke();
      ctx.globalAlpha = 1;
    }
    if (this.pointer) {
      ctx.strokeStyle = "#555";
      ctx.lineWidth = px;
      ctx.beginPath();
      ctx.arc(this.pointer.x, this.pointer.y, this.pointer.radius, 0, 2 * Math.PI);
      ctx.stroke();
    }
    this.drawCursors(px);
  }

  // The photo (or the result) and the edges at the current pan and zoom, on the view's canvas:
  // the edges over a copy of this.photoLayer, which is redrawn only when the view moves.
  drawLayer(key, dpr) {
    const ctx = this.ctx;
    this.layerKey = key;
    const outlines = this.mode === "outlines" || !this.result;
    const photoKey = [this.zoom, this.panX, this.panY, this.opacity, outlines,
      this.result && this.result.src, this.image, this.canvas.width, this.canvas.height].join();
    if (photoKey !== this.photoKey) this.drawPhoto(photoKey, dpr, outlines);
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.drawImage(this.photoLayer, 0, 0);
    if (this.paths.length && outlines) {
      const z = this.zoom * dpr;
      ctx.setTransform(z, 0, 0, z, this.panX * dpr, this.panY * dpr);
      ctx.strokeStyle = "#1b1f3b";
      // One device pixel: the rasterizer's hairline path, ~50x faster than 1.3 px here.
      ctx.lineWidth = 1 / z;
      for (const p of this.paths) ctx.stroke(p);
    }
  }

  drawPhoto(key, dpr, outlines) {
    const ctx = this.sized("photoLayer").getContext("2d", { alpha: false });
    this.photoKey = key;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#f4f4f2";
    ctx.fillRect(0, 0, this.canvas.width, this.canvas.height);
    const z = this.zoom * dpr;
    ctx.setTransform(z, 0, 0, z, this.panX * dpr, this.panY * dpr);
    ctx.fillStyle = "#ffffff";
    ctx.fillRect(0, 0, this.base.width, this.base.height);
    if (outlines && this.image && this.opacity > 0) {
      ctx.globalAlpha = this.opacity;
      // Smooth at the fit zoom and up to 4x (a photo, not a grid); far beyond both, the pixels
      // are what one zoomed in to see.
      ctx.imageSmoothingEnabled = this.zoom < Math.max(4, 2 * this.fitZoom());
      ctx.imageSmoothingQuality = "low";
      ctx.drawImage(this.image, 0, 0, this.base.width, this.base.height);
      ctx.globalAlpha = 1;
    }
    this.photoSmoothed = ctx.imageSmoothingEnabled;
    if (!outlines) ctx.drawImage(this.result, 0, 0, this.base.width, this.base.height);
  }

  // The flash's edges stroked into a layer the size of their box on screen (device pixels).
  drawFlash(f, dpr) {
    if (!f.layer) f.layer = document.createElement("canvas");
    const z = this.zoom * dpr;
    const [bx0, by0, bx1, by1] = f.box;
    const pad = 4 * dpr;
    const x0 = Math.max(0, Math.floor(bx0 * z + this.panX * dpr - pad));
    const y0 = Math.max(0, Math.floor(by0 * z + this.panY * dpr - pad));
    const x1 = Math.min(this.canvas.width, Math.ceil(bx1 * z + this.panX * dpr + pad));
    const y1 = Math.min(this.canvas.height, Math.ceil(by1 * z + this.panY * dpr + pad));
    f.x = x0;
    f.y = y0;
    f.layer.width = Math.max(0, x1 - x0);
    f.layer.height = Math.max(0, y1 - y0);
    f.key = this.layerKey;
    if (!f.layer.width || !f.layer.height) return;
    const ctx = f.layer.getContext("2d");
    const px = 1 / this.zoom;
    ctx.setTransform(z, 0, 0, z, this.panX * dpr - x0, this.panY * dpr - y0);
    ctx.lineJoin = "round";
    ctx.lineCap = "round";
    ctx.strokeStyle = f.colour;
    ctx.lineWidth = 3 * px;
    ctx.setLineDash(f.dash ? [4 * px, 3 * px] : []);
    ctx.stroke(f.path);
  }

  // this[name], an offscreen canvas the size of the view's.
  sized(name) {
    if (!this[name]) this[name] = document.createElement("canvas");
    const c = this[name];
    if (c.width !== this.canvas.width || c.height !== this.canvas.height) {
      c.width = this.canvas.width;
      c.height = this.canvas.height;
    }
    return c;
  }

  // Other people's pointers with a name tag, kept inside the canvas.
  drawCursors(px) {
    this.tagBoxes = []; // the name tags drawn, in CSS pixels of the canvas
    if (!this.cursors.size) return;
    const ctx = this.octx;
    const r = this.size();
    ctx.font = `600 ${12 * px}px system-ui, sans-serif`;
    ctx.textBaseline = "middle";
    for (const c of this.cursors.values()) {
      ctx.fillStyle = c.colour;
      ctx.beginPath();
      ctx.arc(c.x, c.y, 4 * px, 0, 2 * Math.PI);
      ctx.fill();
      const w = ctx.measureText(c.name).width + 10 * px;
      const h = 18 * px;
      // The tag sits up-right of the pointer, flipped to the other side near an edge.
      const left = (r.width - this.panX) / this.zoom - w - 2 * px;
      const top = -this.panY / this.zoom + 2 * px;
      let x = c.x + 8 * px;
      if (x > left) x = c.x - 8 * px - w;
      let y = c.y - 8 * px - h;
      if (y < top) y = c.y + 8 * px;
      ctx.beginPath();
      ctx.roundRect(x, y, w, h, 4 * px);
      ctx.fill();
      ctx.fillStyle = "#fff";
      ctx.fillText(c.name, x + 5 * px, y + h / 2);
      const z = this.zoom;
      this.tagBoxes.push([this.panX + x * z, this.panY + y * z, w * z, h * z]);
    }
    ctx.textBaseline = "alphabetic";
  }

  // The as-plotted preview fit to the stage (paper, not image, coordinates: no pan or zoom).
  drawPlotted() {
    const { ctx, canvas } = this;
    ctx.setTransform(1, 0, 0, 1, 0, 0);
    ctx.fillStyle = "#e9e7e1";
    ctx.fillRect(0, 0, canvas.width, canvas.height);
    const img = this.plotted;
    if (!img) return;
    const s = Math.min(canvas.width / img.naturalWidth, canvas.height / img.naturalHeight) * 0.94;
    const w = img.naturalWidth * s;
    const h = img.naturalHeight * s;
    ctx.imageSmoothingEnabled = true;
    ctx.imageSmoothingQuality = "high";
    ctx.shadowColor = "rgba(0,0,0,.18)";
    ctx.shadowBlur = 12;
    ctx.drawImage(img, (canvas.width - w) / 2, (canvas.height - h) / 2, w, h);
    ctx.shadowBlur = 0;
  }

  // Redrawn only when what it shows changed. Its photo and edges are a layer of their own,
  // rebuilt a moment after the edges stop changing (a λ drag or a burst of edits costs no
  // second stroke of every edge per frame); the boxes and the viewport go over it each time.
  drawMinimap() {
    const m = this.minimap;
    const c = this.mctx;
    const key = [this.layerKey, (this.minimapBoxes || []).length, this.minimapEdgesAt].join();
    if (key === this.minimapKey) return;
    this.minimapKey = key;
    const s = Math.min(m.width / this.base.width, m.height / this.base.height);
    const stale = this.minimapEdgesOf !== this.pathVersion || this.minimapPhotoOf !== this.image;
    if (stale && !this.minimapTimer) {
      const rebuild = () => {
        this.minimapTimer = null;
        this.drawMinimapEdges(s);
        this.drawMinimap();
      };
      // the first one at once (an empty minimap would look broken), later ones when idle
      if (this.minimapEdges) this.minimapTimer = setTimeout(rebuild, 200);
      else rebuild();
    }
    c.setTransform(1, 0, 0, 1, 0, 0);
    c.drawImage(this.minimapEdges, 0, 0);
    c.setTransform(s, 0, 0, s, 0, 0);
    for (const b of this.minimapBoxes || []) {
      c.strokeStyle = "#ff3b30";
      c.lineWidth = 2 / s;
      const [x0, y0, x1, y1] = b;
      c.strokeRect(x0 - 2 / s, y0 - 2 / s, x1 - x0 + 4 / s, y1 - y0 + 4 / s);
    }
    const r = this.size();
    c.strokeStyle = "#0a84ff";
    c.lineWidth = 2 / s;
    // The part of the image in view (clamped to the image, so it stays on the minimap).
    const x0 = Math.max(0, -this.panX / this.zoom);
    const y0 = Math.max(0, -this.panY / this.zoom);
    const x1 = Math.min(this.base.width, (r.width - this.panX) / this.zoom);
    const y1 = Math.min(this.base.height, (r.height - this.panY) / this.zoom);
    if (x1 > x0 && y1 > y0) c.strokeRect(x0, y0, x1 - x0, y1 - y0);
  }

  // The minimap's photo (scaled down once) and edges, at scale `s`, into this.minimapEdges.
  drawMinimapEdges(s) {
    const m = this.minimap;
    if (this.minimapPhotoOf !== this.image || !this.minimapPhoto) {
      this.minimapPhotoOf = this.image;
      this.minimapPhoto = document.createElement("canvas");
      this.minimapPhoto.width = m.width;
      this.minimapPhoto.height = m.height;
      const g = this.minimapPhoto.getContext("2d");
      g.fillStyle = "#e8e8e4";
      g.fillRect(0, 0, m.width, m.height);
      g.setTransform(s, 0, 0, s, 0, 0);
      g.fillStyle = "#fff";
      g.fillRect(0, 0, this.base.width, this.base.height);
      if (this.image) {
        g.globalAlpha = 0.5;
        g.drawImage(this.image, 0, 0, this.base.width, this.base.height);
      }
    }
    if (!this.minimapEdges) this.minimapEdges = document.createElement("canvas");
    const e = this.minimapEdges;
    e.width = m.width;
    e.height = m.height;
    const g = e.getContext("2d");
    g.drawImage(this.minimapPhoto, 0, 0);
    g.setTransform(s, 0, 0, s, 0, 0);
    g.strokeStyle = "#1b1f3b";
    g.lineWidth = 1 / s;
    for (const p of this.paths) g.stroke(p);
    this.minimapEdgesOf = this.pathVersion;
    this.minimapEdgesAt = (this.minimapEdgesAt || 0) + 1;
  }

  // A small JPEG data URL of the photo and the edges (the start page's list).
  thumbnail(width) {
    if (!this.base) return null;
    const s = width / this.base.width;
    const c = document.createElement("canvas");
    c.width = width;
    c.height = Math.max(1, Math.round(this.base.height * s));
    const g = c.getContext("2d");
    g.fillStyle = "#fff";
    g.fillRect(0, 0, c.width, c.height);
    g.scale(s, s);
    if (this.image) {
      g.globalAlpha = 0.55;
      g.drawImage(this.image, 0, 0, this.base.width, this.base.height);
      g.globalAlpha = 1;
    }
    g.strokeStyle = "#1b1f3b";
    g.lineWidth = 1 / s;
    for (const p of this.paths) g.stroke(p);
    return c.toDataURL("image/jpeg", 0.7);
  }

  minimapToImage(e) {
    const r = this.minimap.getBoundingClientRect();
    const s = Math.min(this.minimap.width / this.base.width, this.minimap.height / this.base.height);
    const scale = this.minimap.width / r.width;
    return [((e.clientX - r.left) * scale) / s, ((e.clientY - r.top) * scale) / s];
  }
}
