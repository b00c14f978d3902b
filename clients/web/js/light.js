// The light gizmo: a sphere as the camera sees it, lit by the scene's light, with a sun where
// the light is. A sun drawn solid is on the viewer's side of the volume (front light); a hollow,
// dashed one is behind it (back light, shining toward the viewer). Dragging the sun moves the
// light; dragging past the rim carries it round to the other side, so every direction is a
// drag away. Arrow keys move it, B flips front and back.
import { clamp, hexToLinear, vec } from './util.js';

const DEG = Math.PI / 180;

// The light direction (world, toward the light) in the camera's frame: x right, y up,
// z toward the viewer.
export function toView(dir, basis) {
  return [vec.dot(dir, basis.right), vec.dot(dir, basis.up), vec.dot(dir, basis.back)];
}
export function fromView(v, basis) {
  return vec.normalize(vec.add(vec.add(vec.scale(basis.right, v[0]), vec.scale(basis.up, v[1])),
                               vec.scale(basis.back, v[2])));
}

// Words for where the light is, seen from the camera.
export function describeLight(v) {
  const [x, y, z] = v;
  const parts = [];
  if (y > 0.38) parts.push('above');
  else if (y < -0.38) parts.push('below');
  if (x > 0.38) parts.push('right');
  else if (x < -0.38) parts.push('left');
  const side = parts.length ? parts.join(', ') : 'centre';
  let depth;
  if (z > 0.92) depth = 'behind you (the volume is lit from the front)';
  else if (z > 0.25) depth = 'on your side of the volume (front light)';
  else if (z >= 0) depth = 'to the side, a little toward you (grazing light)';
  else if (z > -0.25) depth = 'to the side, a little behind the volume (grazing light)';
  else if (z > -0.92) depth = 'behind the volume (back light, toward you)';
  else depth = 'straight behind the volume, shining at you';
  return `Light from ${side}, ${depth}.`;
}

export class LightGizmo {
  // getBasis() -> the camera's {right, up, back}; onChange(dirWorld, interactive).
  constructor(canvas, { getBasis, onChange, onSettle }) {
    this.canvas = canvas;
    this.getBasis = getBasis;
    this.onChange = onChange;
    this.onSettle = onSettle;
    // Upper left and a little behind, as the default camera sees it: a grazing light that
    // shows the volume's shape.
    this.dir = vec.normalize([-0.8173, 0.5759, -0.0151]);
    this.colorHex = '#ffffff';
    this.ambient = 0.06;
    this.intensity = 4;
    this.dragSide = 1;
    this.others = [];  // the scene's other lights, {index, dir, colorHex} (lights.js)
    this.attach();
  }

  viewVector() { return toView(this.dir, this.getBasis()); }

  setView(v, interactive) {
    this.dir = fromView(v, this.getBasis());
    this.draw();
    this.onChange(this.dir, interactive);
  }

  geometry() {
    const r = this.canvas.getBoundingClientRect();
    const w = r.width || 150, h = r.height || 150;
    return { left: r.left, top: r.top, cx: w / 2, cy: h / 2, R: Math.min(w, h) / 2 - 14, w, h };
  }

  // A point in the canvas (CSS pixels) -> a view-space direction on the side `side` (+1
  // front, -1 back); beyond the rim the point continues round the far side.
  pointToView(px, py, side) {
    const { cx, cy, R } = this.geometry();
    let x = (px - cx) / R, y = -(py - cy) / R;
    let r = Math.hypot(x, y);
    let z;
    if (r <= 1) {
      z = side * Math.sqrt(Math.max(0, 1 - r * r));
    } else {
      const back = Math.max(0, 2 - Math.min(r, 2));  // 1 at the rim, 0 at the far pole
      x = (x / r) * back;
      y = (y / r) * back;
      r = back;
      z = -side * Math.sqrt(Math.max(0, 1 - r * r));
    }
    return [x, y, z];
  }

  attach() {
    const c = this.canvas;
    let dragging = false;
    const at = (e) => {
      const g = this.geometry();
      return [e.clientX - g.left, e.clientY - g.top];
    };
    c.addEventListener('pointerdown', (e) => {
      c.setPointerCapture(e.pointerId);
      c.focus({ preventScroll: true });
      dragging = true;
      // The side stays the one the light is on when the drag starts (the sun's side).
      this.dragSide = this.viewVector()[2] >= 0 ? 1 : -1;
      this.setView(this.pointToView(...at(e), this.dragSide), true);
      e.preventDefault();
    });
    c.addEventListener('pointermove', (e) => {
      if (dragging) this.setView(this.pointToView(...at(e), this.dragSide), true);
    });
    const end = () => {
      if (!dragging) return;
      dragging = false;
      this.onSettle();
    };
    c.addEventListener('pointerup', end);
    c.addEventListener('pointercancel', end);
    c.addEventListener('dblclick', () => this.flip());
    c.addEventListener('keydown', (e) => {
      const v = this.viewVector();
      // Turn about the view's up axis (left/right) or right axis (up/down) by 5 degrees.
      const a = 5 * DEG * (e.shiftKey ? 3 : 1);
      let w = null;
      if (e.key === 'ArrowLeft' || e.key === 'ArrowRight') {
        const s = e.key === 'ArrowLeft' ? -a : a;
        w = [v[0] * Math.cos(s) + v[2] * Math.sin(s), v[1], -v[0] * Math.sin(s) + v[2] * Math.cos(s)];
      } else if (e.key === 'ArrowUp' || e.key === 'ArrowDown') {
        const s = e.key === 'ArrowUp' ? a : -a;
        w = [v[0], v[1] * Math.cos(s) + v[2] * Math.sin(s), -v[1] * Math.sin(s) + v[2] * Math.cos(s)];
      } else if (e.key === 'b' || e.key === 'B') {
        e.preventDefault();
        return this.flip();
      }
      if (!w) return;
      e.preventDefault();
      this.setView(w, true);
      clearTimeout(this.keyTimer);
      this.keyTimer = setTimeout(() => this.onSettle(), 300);
    });
  }

  flip() {
    const v = this.viewVector();
    this.setView([v[0], v[1], -v[2]], false);
  }

  draw() {
    const c = this.canvas;
    const dpr = Math.min(window.devicePixelRatio || 1, 3);
    const { cx, cy, R, w, h } = this.geometry();
    c.width = Math.round(w * dpr);
    c.height = Math.round(h * dpr);
    const ctx = c.getContext('2d');
    const v = this.viewVector();
    const L = vec.normalize(v);
    const rgb = hexToLinear(this.colorHex);
    const peak = Math.max(...rgb, 1e-6);

    // The sphere as the volume would be lit: ambient plus Lambert from the light, in sRGB.
    const n = Math.round(2 * R * dpr);
    const img = ctx.createImageData(n, n);
    const lit = Math.min(1, this.intensity / 3);
    for (let j = 0; j < n; j++) {
      for (let i = 0; i < n; i++) {
        const x = (i + 0.5) / n * 2 - 1, y = 1 - (j + 0.5) / n * 2;
        const rr = x * x + y * y;
        const k = 4 * (j * n + i);
        if (rr > 1) continue;
        const z = Math.sqrt(1 - rr);
        const diffuse = Math.max(0, x * L[0] + y * L[1] + z * L[2]);
        for (let ch = 0; ch < 3; ch++) {
          const lin = 0.03 + 0.35 * this.ambient + diffuse * lit * (rgb[ch] / peak) * 0.85;
          img.data[k + ch] = Math.round(255 * Math.pow(clamp(lin, 0, 1), 1 / 2.2));
        }
        img.data[k + 3] = 255;
      }
    }
    ctx.putImageData(img, Math.round((cx - R) * dpr), Math.round((cy - R) * dpr));

    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    // Rim and the equator seen from the side: the boundary between front and back.
    ctx.strokeStyle = 'rgba(255,255,255,0.35)';
    ctx.lineWidth = 1;
    ctx.beginPath();
    ctx.arc(cx, cy, R, 0, 2 * Math.PI);
    ctx.stroke();
    ctx.setLineDash([3, 3]);
    ctx.beginPath();
    ctx.moveTo(cx - R, cy);
    ctx.lineTo(cx + R, cy);
    ctx.moveTo(cx, cy - R);
    ctx.lineTo(cx, cy + R);
    ctx.strokeStyle = 'rgba(255,255,255,0.12)';
    ctx.stroke();
    ctx.setLineDash([]);

    // The other lights: small numbered suns in their colour, dashed behind the volume.
    const basis = this.getBasis();
    for (const o of this.others) {
      const u = toView(o.dir, basis);
      const ox = cx + u[0] * R, oy = cy - u[1] * R;
      ctx.beginPath();
      ctx.arc(ox, oy, 6, 0, 2 * Math.PI);
      ctx.setLineDash(u[2] >= 0 ? [] : [2, 2]);
      ctx.strokeStyle = o.colorHex;
      ctx.lineWidth = 1.5;
      ctx.stroke();
      ctx.setLineDash([]);
      ctx.fillStyle = 'rgba(255,255,255,0.7)';
      ctx.font = '9px system-ui, sans-serif';
      ctx.textAlign = 'center';
      ctx.fillText(String(o.index + 1), ox, oy + 3);
    }

    // The sun, and a line from it to the centre: the way the light travels.
    const sx = cx + v[0] * R, sy = cy - v[1] * R;
    const front = v[2] >= 0;
    ctx.strokeStyle = front ? 'rgba(242,184,75,0.9)' : 'rgba(242,184,75,0.55)';
    ctx.lineWidth = 1.5;
    if (!front) ctx.setLineDash([4, 3]);
    ctx.beginPath();
    ctx.moveTo(sx, sy);
    ctx.lineTo(cx, cy);
    ctx.stroke();
    ctx.beginPath();
    ctx.arc(sx, sy, 8, 0, 2 * Math.PI);
    if (front) {
      ctx.fillStyle = '#f2b84b';
      ctx.fill();
      for (let k = 0; k < 8; k++) {
        const a = (k * Math.PI) / 4;
        ctx.moveTo(sx + 10 * Math.cos(a), sy + 10 * Math.sin(a));
        ctx.lineTo(sx + 13 * Math.cos(a), sy + 13 * Math.sin(a));
      }
      ctx.stroke();
    } else {
      ctx.fillStyle = 'rgba(20,20,24,0.8)';
      ctx.fill();
      ctx.stroke();
    }
    ctx.setLineDash([]);
    ctx.fillStyle = 'rgba(255,255,255,0.55)';
    ctx.font = '10px system-ui, sans-serif';
    ctx.textAlign = 'center';
    ctx.fillText(front ? 'front' : 'behind', sx, sy + (sy > cy ? -16 : 24));
  }
}
