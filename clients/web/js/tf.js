// The transfer-function editor: control points (value, colour, opacity, g) over the volume's
// histogram, the piecewise-linear opacity curve through them, and presets. Values are in the
// volume's own units, over its value range.
import { clamp, fitCanvas, hexToCss, hexToLinear, mixHex, round } from './util.js';

// Presets as fractions of the value range; opacities as the scene document has them.
export const PRESETS = {
  'soft ramp': [
    { t: 0, hex: '#ffffff', opacity: 0 },
    { t: 1, hex: '#ffffff', opacity: 0.15 },
  ],
  'white cloud': [
    { t: 0, hex: '#ffffff', opacity: 0 },
    { t: 0.05, hex: '#ffffff', opacity: 0 },
    { t: 0.3, hex: '#f4f6fa', opacity: 0.04 },
    { t: 1, hex: '#ffffff', opacity: 0.1 },
  ],
  'dense core': [
    { t: 0, hex: '#203050', opacity: 0 },
    { t: 0.35, hex: '#4a78b8', opacity: 0.01 },
    { t: 0.7, hex: '#e8c070', opacity: 0.3 },
    { t: 1, hex: '#fff4e0', opacity: 0.9 },
  ],
  'iso band': [
    { t: 0, hex: '#ffffff', opacity: 0 },
    { t: 0.42, hex: '#d0e4ff', opacity: 0 },
    { t: 0.5, hex: '#d0e4ff', opacity: 0.8 },
    { t: 0.58, hex: '#d0e4ff', opacity: 0 },
    { t: 1, hex: '#ffffff', opacity: 0 },
  ],
  'fire': [
    { t: 0, hex: '#000000', opacity: 0 },
    { t: 0.25, hex: '#5a0d00', opacity: 0.02 },
    { t: 0.55, hex: '#e0441a', opacity: 0.12 },
    { t: 0.8, hex: '#ffb030', opacity: 0.3 },
    { t: 1, hex: '#fff8d0', opacity: 0.5 },
  ],
  'tissue': [
    { t: 0, hex: '#000000', opacity: 0 },
    { t: 0.12, hex: '#000000', opacity: 0 },
    { t: 0.25, hex: '#c06050', opacity: 0.03 },
    { t: 0.5, hex: '#e8b0a0', opacity: 0.08 },
    { t: 0.75, hex: '#f8f0e0', opacity: 0.5 },
    { t: 1, hex: '#ffffff', opacity: 0.9 },
  ],
};

const PAD = { left: 26, right: 8, top: 8, bottom: 18 };

export class TransferFunctionEditor {
  // onChange(interactive) after every edit; onSelect(point|null) when the selection changes.
  constructor(canvas, { onChange, onSelect }) {
    this.canvas = canvas;
    this.onChange = onChange;
    this.onSelect = onSelect;
    this.range = [0, 1];
    this.histogram = null;
    this.logScale = true;
    this.yMax = 1;
    this.points = [];
    this.selected = -1;
    this.applyPreset('white cloud');
    this.attach();
  }

  setVolume(range, histogram) {
    const [lo, hi] = range;
    // A constant volume (the builtin box) still needs an axis to put points on.
    this.range = hi > lo ? [lo, hi] : [Math.min(lo, 0), Math.max(hi, lo + 1)];
    this.histogram = histogram && histogram.length ? histogram : null;
  }

  applyPreset(name) {
    const preset = PRESETS[name];
    if (!preset) return;
    const [lo, hi] = this.range;
    this.points = preset.map((p) => ({ value: round(lo + p.t * (hi - lo), 6), hex: p.hex, opacity: p.opacity, g: 0, albedo: 1 }));
    this.select(-1);
  }

  // Keeps the points' values inside a new range by the same fractions.
  rescale(oldRange) {
    const [a, b] = oldRange, [lo, hi] = this.range;
    if (a === lo && b === hi) return;
    this.points = this.points.map((p) => ({ ...p, value: round(lo + ((p.value - a) / (b - a || 1)) * (hi - lo), 6) }));
  }

  toScene(unitDistance, extinctionColour) {
    const tf = {
      // The albedo is written only where it is not 1 (the service's default: the colour is
      // the albedo), so today's scenes keep their documents.
      points: this.points.map((p) => ({
        value: p.value, color: hexToLinear(p.hex), opacity: round(p.opacity, 4), g: round(p.g, 3),
        ...(p.albedo !== undefined && p.albedo !== 1 ? { albedo: round(p.albedo, 3) } : {}),
      })),
    };
    if (unitDistance > 0) tf.opacity_unit_distance = unitDistance;
    if (extinctionColour) tf.extinction_color = extinctionColour;
    return tf;
  }

  // Opacity-weighted mean g of the points (what the phase plot shows for g from the TF).
  meanG() {
    let s = 0, w = 0;
    for (const p of this.points) {
      s += p.g * (p.opacity + 1e-6);
      w += p.opacity + 1e-6;
    }
    return w > 0 ? s / w : 0;
  }

  select(i) {
    this.selected = i;
    this.onSelect && this.onSelect(i >= 0 ? this.points[i] : null);
    this.draw();
  }

  // Sets fields of the selected point (from the point editor). Returns false if no point.
  updateSelected(fields, interactive) {
    const p = this.points[this.selected];
    if (!p) return false;
    if ('value' in fields) p.value = this.clampValue(this.selected, fields.value);
    if ('opacity' in fields) p.opacity = clamp(fields.opacity, 0, 1);
    if ('hex' in fields) p.hex = fields.hex;
    if ('g' in fields) p.g = clamp(fields.g, -0.99, 0.99);
    if ('albedo' in fields) p.albedo = clamp(fields.albedo, 0, 1);
    this.draw();
    this.onChange(interactive);
    return true;
  }

  removeSelected() {
    if (this.selected < 0 || this.points.length <= 1) return;
    this.points.splice(this.selected, 1);
    this.select(-1);
    this.onChange(false);
  }

  // A point's value stays strictly between its neighbours' (the document needs distinct,
  // sorted values) and inside the range.
  clampValue(i, value) {
    const [lo, hi] = this.range;
    const eps = (hi - lo) * 1e-4;
    const min = i > 0 ? this.points[i - 1].value + eps : lo;
    const max = i < this.points.length - 1 ? this.points[i + 1].value - eps : hi;
    return round(clamp(value, min, Math.max(min, max)), 6);
  }

  plot() {
    const r = this.canvas.getBoundingClientRect();
    const w = r.width || 300, h = r.height || 170;
    return { x0: PAD.left, x1: w - PAD.right, y0: PAD.top, y1: h - PAD.bottom, w, h, left: r.left, top: r.top };
  }
  xOf(value, g) { return g.x0 + ((value - this.range[0]) / (this.range[1] - this.range[0])) * (g.x1 - g.x0); }
  yOf(opacity, g) { return g.y1 - (clamp(opacity, 0, this.yMax) / this.yMax) * (g.y1 - g.y0); }
  valueAt(x, g) { return this.range[0] + ((x - g.x0) / (g.x1 - g.x0)) * (this.range[1] - this.range[0]); }
  opacityAt(y, g) { return ((g.y1 - y) / (g.y1 - g.y0)) * this.yMax; }

  hit(x, y, g) {
    let best = -1, bestD = 10;
    this.points.forEach((p, i) => {
      const d = Math.hypot(this.xOf(p.value, g) - x, this.yOf(p.opacity, g) - y);
      if (d < bestD) { bestD = d; best = i; }
    });
    return best;
  }

  // The colour, g and albedo between points, for a new point.
  sample(value) {
    const pts = this.points;
    const albedo = (p) => (p.albedo === undefined ? 1 : p.albedo);
    if (!pts.length) return { hex: '#ffffff', g: 0, albedo: 1 };
    if (value <= pts[0].value) return { hex: pts[0].hex, g: pts[0].g, albedo: albedo(pts[0]) };
    for (let i = 1; i < pts.length; i++) {
      if (value <= pts[i].value) {
        const a = pts[i - 1], b = pts[i];
        const t = (value - a.value) / (b.value - a.value);
        return { hex: mixHex(a.hex, b.hex, t), g: a.g + (b.g - a.g) * t, albedo: albedo(a) + (albedo(b) - albedo(a)) * t };
      }
    }
    const last = pts[pts.length - 1];
    return { hex: last.hex, g: last.g, albedo: albedo(last) };
  }

  attach() {
    const c = this.canvas;
    let drag = -1;
    const pos = (e) => {
      const g = this.plot();
      return { x: e.clientX - g.left, y: e.clientY - g.top, g };
    };
    c.addEventListener('pointerdown', (e) => {
      c.focus({ preventScroll: true });
      const { x, y, g } = pos(e);
      let i = this.hit(x, y, g);
      if (i < 0) {
        if (this.points.length >= 256) return;
        const value = clamp(this.valueAt(x, g), this.range[0], this.range[1]);
        if (this.points.some((p) => Math.abs(p.value - value) < (this.range[1] - this.range[0]) * 1e-4)) return;
        const s = this.sample(value);
        this.points.push({ value: round(value, 6), hex: s.hex, opacity: clamp(this.opacityAt(y, g), 0, 1), g: round(s.g, 3), albedo: round(s.albedo, 3) });
        this.points.sort((a, b) => a.value - b.value);
        i = this.points.findIndex((p) => p.value === round(value, 6));
        this.onChange(true);
      }
      this.select(i);
      drag = i;
      c.setPointerCapture(e.pointerId);
      e.preventDefault();
    });
    c.addEventListener('pointermove', (e) => {
      if (drag < 0) return;
      const { x, y, g } = pos(e);
      const p = this.points[drag];
      p.value = this.clampValue(drag, this.valueAt(x, g));
      p.opacity = round(clamp(this.opacityAt(y, g), 0, 1), 4);
      this.select(drag);
      this.onChange(true);
    });
    const end = () => {
      if (drag < 0) return;
      drag = -1;
      this.onChange(false);
    };
    c.addEventListener('pointerup', end);
    c.addEventListener('pointercancel', end);
    c.addEventListener('dblclick', (e) => {
      const { x, y, g } = pos(e);
      const i = this.hit(x, y, g);
      if (i >= 0) {
        this.selected = i;
        this.removeSelected();
      }
    });
    let keyTimer = 0;
    c.addEventListener('keydown', (e) => {
      const n = this.points.length;
      if (e.key === '[' || e.key === ']') {
        e.preventDefault();
        return this.select(((this.selected < 0 ? 0 : this.selected + (e.key === ']' ? 1 : -1)) + n) % n);
      }
      if (this.selected < 0) return;
      if (e.key === 'Delete' || e.key === 'Backspace') {
        e.preventDefault();
        return this.removeSelected();
      }
      const p = this.points[this.selected];
      const dv = (this.range[1] - this.range[0]) * (e.shiftKey ? 0.05 : 0.01);
      const da = this.yMax * (e.shiftKey ? 0.05 : 0.01);
      const moves = { ArrowLeft: [-dv, 0], ArrowRight: [dv, 0], ArrowUp: [0, da], ArrowDown: [0, -da] };
      const m = moves[e.key];
      if (!m) return;
      e.preventDefault();
      this.updateSelected({ value: p.value + m[0], opacity: p.opacity + m[1] }, true);
      this.onSelect && this.onSelect(p);
      clearTimeout(keyTimer);
      keyTimer = setTimeout(() => this.onChange(false), 300);
    });
  }

  draw() {
    const { ctx, w, h } = fitCanvas(this.canvas);
    const g = this.plot();
    ctx.clearRect(0, 0, w, h);

    // The histogram: counts per bin over the value range, linear or log(1 + count).
    if (this.histogram) {
      const bins = this.histogram.length;
      const f = (n) => (this.logScale ? Math.log1p(n) : n);
      const peak = Math.max(...this.histogram.map(f), 1e-9);
      ctx.fillStyle = 'rgba(140,150,170,0.35)';
      const bw = (g.x1 - g.x0) / bins;
      for (let i = 0; i < bins; i++) {
        const bh = (f(this.histogram[i]) / peak) * (g.y1 - g.y0);
        if (bh > 0) ctx.fillRect(g.x0 + i * bw, g.y1 - bh, Math.max(1, bw - 0.3), bh);
      }
    } else {
      ctx.fillStyle = 'rgba(140,150,170,0.5)';
      ctx.font = '11px system-ui, sans-serif';
      ctx.textAlign = 'left';
      ctx.fillText('no histogram for this volume', g.x0 + 6, g.y0 + 14);
    }

    // Axes and labels.
    ctx.strokeStyle = 'rgba(255,255,255,0.25)';
    ctx.lineWidth = 1;
    ctx.strokeRect(g.x0 + 0.5, g.y0 + 0.5, g.x1 - g.x0, g.y1 - g.y0);
    ctx.fillStyle = 'rgba(200,205,215,0.7)';
    ctx.font = '10px system-ui, sans-serif';
    ctx.textAlign = 'left';
    ctx.fillText(fmt(this.range[0]), g.x0, h - 5);
    ctx.textAlign = 'right';
    ctx.fillText(fmt(this.range[1]), g.x1, h - 5);
    ctx.fillText(String(this.yMax), g.x0 - 3, g.y0 + 8);
    ctx.fillText('0', g.x0 - 3, g.y1);
    ctx.textAlign = 'center';
    ctx.fillText('value', (g.x0 + g.x1) / 2, h - 5);

    if (!this.points.length) return;
    // The area under the opacity curve, coloured as the points are.
    const grad = ctx.createLinearGradient(g.x0, 0, g.x1, 0);
    for (const p of this.points) {
      const t = clamp((p.value - this.range[0]) / (this.range[1] - this.range[0]), 0, 1);
      grad.addColorStop(t, hexToCss(p.hex, 0.45));
    }
    const first = this.points[0], last = this.points[this.points.length - 1];
    ctx.beginPath();
    ctx.moveTo(g.x0, g.y1);
    ctx.lineTo(g.x0, this.yOf(first.opacity, g));
    for (const p of this.points) ctx.lineTo(this.xOf(p.value, g), this.yOf(p.opacity, g));
    ctx.lineTo(g.x1, this.yOf(last.opacity, g));
    ctx.lineTo(g.x1, g.y1);
    ctx.closePath();
    ctx.fillStyle = grad;
    ctx.fill();
    ctx.beginPath();
    ctx.moveTo(g.x0, this.yOf(first.opacity, g));
    for (const p of this.points) ctx.lineTo(this.xOf(p.value, g), this.yOf(p.opacity, g));
    ctx.lineTo(g.x1, this.yOf(last.opacity, g));
    ctx.strokeStyle = '#f2b84b';
    ctx.lineWidth = 1.5;
    ctx.stroke();

    this.points.forEach((p, i) => {
      const x = this.xOf(p.value, g), y = this.yOf(p.opacity, g);
      ctx.beginPath();
      ctx.arc(x, y, i === this.selected ? 6 : 4.5, 0, 2 * Math.PI);
      ctx.fillStyle = p.hex;
      ctx.fill();
      ctx.lineWidth = i === this.selected ? 2 : 1;
      ctx.strokeStyle = i === this.selected ? '#f2b84b' : 'rgba(0,0,0,0.8)';
      ctx.stroke();
      if (p.opacity > this.yMax) {  // above the axis: an arrow says so
        ctx.fillStyle = '#f2b84b';
        ctx.fillText('▲', x, g.y0 + 8);
      }
    });
  }
}

function fmt(v) {
  const a = Math.abs(v);
  if (a !== 0 && (a >= 1e5 || a < 1e-2)) return v.toExponential(1);
  return String(round(v, 2));
}
