// The phase function's polar plot (as RTVG Fig. 6.5 and 6.7 draw it): the scattering angle
// around the centre, light travelling left to right, so forward scattering points right; the
// radius is p(theta), on a log scale by default (decades as rings). Mie tables are drawn per
// colour channel. The curve comes from the daemon (POST /v1/phase), the same numbers the
// renderer uses; one request at a time, the newest phase next.
import { fitCanvas, fingerprint } from './util.js';

const CHANNELS = [
  { css: 'rgba(255,90,80,0.95)', name: 'R' },
  { css: 'rgba(90,220,110,0.95)', name: 'G' },
  { css: 'rgba(90,150,255,0.95)', name: 'B' },
];

export class PhasePlot {
  constructor(canvas, { fetchCurve, onError, onCurve = () => {} }) {
    this.canvas = canvas;
    this.fetchCurve = fetchCurve;
    this.onError = onError;
    this.onCurve = onCurve;
    this.curve = null;
    this.log = true;
    this.wanted = null;
    this.busy = false;
    this.shownKey = '';
  }

  // Asks for the curve of this phase document (coalesced: only the newest waits).
  update(phase) {
    const key = fingerprint(JSON.stringify(phase));
    if (key === this.shownKey && !this.busy) return;
    this.wanted = { phase, key };
    this.pump();
  }

  async pump() {
    if (this.busy || !this.wanted) return;
    const w = this.wanted;
    this.wanted = null;
    this.busy = true;
    try {
      const curve = await this.fetchCurve(w.phase);
      if (!this.wanted) {
        this.curve = curve;
        this.shownKey = w.key;
        this.draw();
        this.onCurve(curve, w.key);
      }
    } catch (e) {
      if (!this.wanted) this.onError(e);
    } finally {
      this.busy = false;
      this.pump();
    }
  }

  draw() {
    const { ctx, w, h } = fitCanvas(this.canvas);
    ctx.clearRect(0, 0, w, h);
    const cx = w / 2, cy = h / 2 + 4, R = Math.min(w / 2, h / 2) - 18;
    const curve = this.curve;
    if (!curve) return;
    const series = curve.values_rgb
      ? [0, 1, 2].map((c) => curve.values_rgb.map((v) => v[c]))
      : [curve.values];
    let peak = 0;
    for (const s of series) for (const v of s) if (v > peak) peak = v;
    if (!(peak > 0)) peak = 1;

    // Radius of a value: log: decades below the peak's decade, as many as the curve spans
    // (2 to 6: Mie tables span several); linear: v / peak.
    let low = peak;
    for (const s of series) for (const v of s) if (v > 0 && v < low) low = v;
    const top = Math.ceil(Math.log10(peak) - 1e-9);
    const decades = Math.min(6, Math.max(2, Math.ceil(top - Math.log10(low) - 1e-9)));
    const radius = this.log
      ? (v) => Math.max(0, (Math.log10(Math.max(v, 1e-30)) - (top - decades)) / decades) * R
      : (v) => (Math.max(0, v) / peak) * R;

    // Grid: rings (decades or quarters), spokes every 30 degrees.
    ctx.strokeStyle = 'rgba(255,255,255,0.14)';
    ctx.fillStyle = 'rgba(200,205,215,0.6)';
    ctx.font = '9px system-ui, sans-serif';
    ctx.lineWidth = 1;
    const rings = this.log
      ? Array.from({ length: decades }, (_, k) => ({ r: ((k + 1) / decades) * R, label: '1e' + (top - decades + k + 1) }))
      : [0.25, 0.5, 0.75, 1].map((f) => ({ r: f * R, label: (f * peak).toPrecision(2) }));
    for (const ring of rings) {
      ctx.beginPath();
      ctx.arc(cx, cy, ring.r, 0, 2 * Math.PI);
      ctx.stroke();
      ctx.textAlign = 'left';
      ctx.fillText(ring.label, cx + 2, cy - ring.r + 9);
    }
    for (let a = 0; a < 360; a += 30) {
      const t = (a * Math.PI) / 180;
      ctx.beginPath();
      ctx.moveTo(cx, cy);
      ctx.lineTo(cx + R * Math.cos(t), cy - R * Math.sin(t));
      ctx.stroke();
    }
    ctx.textAlign = 'center';
    ctx.fillText('0°', cx + R + 9, cy + 3);
    ctx.fillText('180°', cx - R - 10, cy + 3);
    ctx.fillText('90°', cx, cy - R - 4);
    // The incoming light.
    ctx.strokeStyle = 'rgba(242,184,75,0.8)';
    ctx.beginPath();
    ctx.moveTo(cx - R - 2, cy + R * 0.9);
    ctx.lineTo(cx - R * 0.55, cy + R * 0.9);
    ctx.lineTo(cx - R * 0.62, cy + R * 0.9 - 4);
    ctx.moveTo(cx - R * 0.55, cy + R * 0.9);
    ctx.lineTo(cx - R * 0.62, cy + R * 0.9 + 4);
    ctx.stroke();
    ctx.fillStyle = 'rgba(242,184,75,0.8)';
    ctx.textAlign = 'left';
    ctx.fillText('light', cx - R - 2, cy + R * 0.9 - 5);

    // Each curve, mirrored: the phase function depends only on the angle.
    const angles = curve.angles_deg;
    series.forEach((values, c) => {
      ctx.strokeStyle = series.length === 1 ? '#f4f1e8' : CHANNELS[c].css;
      ctx.lineWidth = 1.6;
      for (const sign of [1, -1]) {
        ctx.beginPath();
        values.forEach((v, i) => {
          const t = (angles[i] * Math.PI) / 180;
          const r = radius(v);
          const x = cx + r * Math.cos(t), y = cy - sign * r * Math.sin(t);
          i ? ctx.lineTo(x, y) : ctx.moveTo(x, y);
        });
        ctx.stroke();
      }
    });
    ctx.textAlign = 'right';
    ctx.fillStyle = 'rgba(220,225,232,0.85)';
    ctx.font = '10px system-ui, sans-serif';
    const what = curve.model === 'mie' ? 'Mie' + (curve.values_rgb ? ' (R, G, B)' : '') : curve.model === 'hg' ? `HG g = ${Number(curve.g).toFixed(2)}` : 'isotropic';
    ctx.fillText(what, w - 4, 11);
    ctx.fillText(curve.normalization + (this.log ? ', log' : ', linear'), w - 4, 23);
  }
}
