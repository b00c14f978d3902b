// The clipping gizmo on the view (issue 16): the crop box's edges and the clip plane's outline
// drawn over the frame as the camera sees them, with a handle on each face of the box and one
// on the plane. Dragging a handle moves that face (or the plane along its normal) and the clip
// panel's controls with it; a press anywhere else orbits the camera as before.
import { clamp, vec } from './util.js';

const DEG = Math.PI / 180;
const AXES = ['x', 'y', 'z'];
const HIT_PX = 10;  // how near a press must be to a handle to take it

export class ClipGizmo {
  // overlay: a canvas over the frame (pointer-events: none); frame: the frame's canvas, whose
  // presses the gizmo sees first; clip: the ClipPanel; onChange(interactive), onSettle().
  constructor(overlay, frame, camera, clip, { onChange, onSettle }) {
    this.overlay = overlay;
    this.frame = frame;
    this.camera = camera;
    this.clip = clip;
    this.onChange = onChange;
    this.onSettle = onSettle;
    this.drag = null;  // {handle, pointerId, last: [x, y]}
    this.attach();
  }

  // The frame's image within its element (object-fit: contain), in CSS pixels.
  imageRect() {
    const r = this.frame.getBoundingClientRect();
    const cw = this.frame.width || 1, ch = this.frame.height || 1;
    const s = Math.min(r.width / cw, r.height / ch);
    return { left: r.left, top: r.top, x0: (r.width - cw * s) / 2, y0: (r.height - ch * s) / 2,
             w: cw * s, h: ch * s, width: r.width, height: r.height };
  }

  // A world point -> CSS pixels over the frame's element (null behind the eye), as the daemon's
  // camera projects it (camera.toScene: perspective with fov_y, or orthographic of viewHeight).
  project(p, rect = this.imageRect()) {
    const { right, up, back } = this.camera.basis();
    const d = vec.sub(p, this.camera.position());
    const x = vec.dot(d, right), y = vec.dot(d, up), z = -vec.dot(d, back);
    const aspect = rect.w / rect.h;
    let nx, ny;
    if (this.camera.projection === 'orthographic') {
      const half = this.camera.viewHeight() / 2;
      nx = x / (half * aspect);
      ny = y / half;
    } else {
      if (z <= 1e-6) return null;
      const t = Math.tan((this.camera.fov * DEG) / 2);
      nx = x / (z * t * aspect);
      ny = y / (z * t);
    }
    return [rect.x0 + (nx + 1) / 2 * rect.w, rect.y0 + (1 - ny) / 2 * rect.h];
  }

  // The handles the panel's state has: each crop-box face's centre, the plane's point.
  handles() {
    const c = this.clip, out = [];
    if (c.box) {
      const mid = c.min.map((lo, i) => (lo + c.max[i]) / 2);
      AXES.forEach((_, a) => {
        for (const end of ['min', 'max']) {
          const p = mid.slice();
          p[a] = end === 'min' ? c.min[a] : c.max[a];
          const dir = AXES.map((__, i) => (i === a ? 1 : 0));
          out.push({ kind: 'box', axis: a, end, point: p, dir });
        }
      });
    }
    if (c.plane) {
      const n = c.planeNormal();
      out.push({ kind: 'plane', point: n.map((x) => x * c.offset), dir: n });
    }
    return out.map((h) => ({ ...h, at: this.project(h.point) }));
  }

  attach() {
    const f = this.frame;
    // Registered before the orbit controls (main.js), so a press on a handle stops there.
    f.addEventListener('pointerdown', (e) => {
      const r = f.getBoundingClientRect();
      const x = e.clientX - r.left, y = e.clientY - r.top;
      let best = null, bestDistance = HIT_PX;
      for (const h of this.handles()) {
        if (!h.at) continue;
        const dist = Math.hypot(h.at[0] - x, h.at[1] - y);
        if (dist <= bestDistance) { best = h; bestDistance = dist; }
      }
      if (!best) return;
      e.stopImmediatePropagation();
      e.preventDefault();
      f.setPointerCapture(e.pointerId);
      this.drag = { handle: best, pointerId: e.pointerId, last: [x, y] };
    });
    f.addEventListener('pointermove', (e) => {
      if (!this.drag || e.pointerId !== this.drag.pointerId) return;
      e.stopImmediatePropagation();
      const r = f.getBoundingClientRect();
      const x = e.clientX - r.left, y = e.clientY - r.top;
      const [lx, ly] = this.drag.last;
      this.drag.last = [x, y];
      this.move(this.drag.handle, x - lx, y - ly);
    });
    const end = (e) => {
      if (!this.drag || e.pointerId !== this.drag.pointerId) return;
      e.stopImmediatePropagation();
      this.drag = null;
      this.onSettle();
    };
    f.addEventListener('pointerup', end);
    f.addEventListener('pointercancel', end);
  }

  // Moves a handle by a drag of (dx, dy) CSS pixels: the drag's part along the handle's
  // direction on screen, in world units.
  move(handle, dx, dy) {
    const a = this.project(handle.point);
    const b = this.project(vec.add(handle.point, vec.scale(handle.dir, 0.1)));
    if (!a || !b) return;
    const sx = b[0] - a[0], sy = b[1] - a[1];
    const s2 = sx * sx + sy * sy;
    if (s2 < 1) return;  // the direction points at the eye: no drag along it
    const world = ((dx * sx + dy * sy) / s2) * 0.1;
    const $ = this.clip.$;
    if (handle.kind === 'box') {
      const id = `clip-${AXES[handle.axis]}-${handle.end}`;
      const lo = this.clip.min[handle.axis], hi = this.clip.max[handle.axis];
      const now = (handle.end === 'min' ? lo : hi) + world;
      const v = handle.end === 'min' ? clamp(now, -0.5, hi - 0.01) : clamp(now, lo + 0.01, 0.5);
      $(id).value = String(v);
      handle.point[handle.axis] = v;
    } else {
      const v = clamp(this.clip.offset + world, -0.5, 0.5);
      $('clip-offset').value = String(v);
      handle.point = handle.dir.map((x) => x * v);
    }
    this.clip.read();
    this.draw();
    this.onChange(true);
  }

  draw() {
    const o = this.overlay;
    const rect = this.imageRect();
    const dpr = Math.min(window.devicePixelRatio || 1, 3);
    o.width = Math.round(rect.width * dpr);
    o.height = Math.round(rect.height * dpr);
    const ctx = o.getContext('2d');
    ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
    ctx.clearRect(0, 0, rect.width, rect.height);
    const c = this.clip;
    const line = (p, q) => {
      const a = this.project(p, rect), b = this.project(q, rect);
      if (!a || !b) return;
      ctx.moveTo(a[0], a[1]);
      ctx.lineTo(b[0], b[1]);
    };
    if (c.box) {  // the crop box's twelve edges
      ctx.beginPath();
      for (let a = 0; a < 3; a++)
        for (const i of [0, 1]) for (const j of [0, 1]) {
          const u = (a + 1) % 3, w = (a + 2) % 3;
          const p = [0, 0, 0], q = [0, 0, 0];
          p[a] = c.min[a]; q[a] = c.max[a];
          p[u] = q[u] = i ? c.max[u] : c.min[u];
          p[w] = q[w] = j ? c.max[w] : c.min[w];
          line(p, q);
        }
      ctx.strokeStyle = 'rgba(120, 200, 255, 0.8)';
      ctx.lineWidth = 1;
      ctx.stroke();
    }
    if (c.plane) {  // the plane's outline within the [-0.5, 0.5] cube
      const poly = planeInCube(c.planeNormal(), c.offset).map((p) => this.project(p, rect));
      if (poly.length >= 3 && poly.every(Boolean)) {
        ctx.beginPath();
        ctx.moveTo(poly[0][0], poly[0][1]);
        for (const p of poly.slice(1)) ctx.lineTo(p[0], p[1]);
        ctx.closePath();
        ctx.setLineDash([5, 4]);
        ctx.strokeStyle = 'rgba(255, 160, 90, 0.9)';
        ctx.stroke();
        ctx.setLineDash([]);
      }
    }
    for (const h of this.handles()) {
      if (!h.at) continue;
      ctx.beginPath();
      ctx.arc(h.at[0], h.at[1], 5, 0, 2 * Math.PI);
      ctx.fillStyle = h.kind === 'box' ? 'rgba(120, 200, 255, 0.9)' : 'rgba(255, 160, 90, 0.9)';
      ctx.fill();
    }
  }
}

// The polygon where the plane {x : n.x = offset} (n unit) cuts the cube [-0.5, 0.5]^3, its
// corners in order around the plane; empty where it misses the cube.
export function planeInCube(n, offset) {
  const points = [];
  for (let a = 0; a < 3; a++)
    for (const i of [-0.5, 0.5]) for (const j of [-0.5, 0.5]) {
      const u = (a + 1) % 3, w = (a + 2) % 3;
      if (Math.abs(n[a]) < 1e-9) continue;
      const p = [0, 0, 0];
      p[u] = i;
      p[w] = j;
      p[a] = (offset - n[u] * i - n[w] * j) / n[a];
      if (p[a] >= -0.5 - 1e-9 && p[a] <= 0.5 + 1e-9) points.push(p);
    }
  if (points.length < 3) return [];
  const centre = points.reduce((s, p) => vec.add(s, p), [0, 0, 0]).map((x) => x / points.length);
  const e1 = vec.normalize(Math.abs(n[0]) < 0.9 ? vec.cross(n, [1, 0, 0]) : vec.cross(n, [0, 1, 0]));
  const e2 = vec.cross(n, e1);
  const angle = (p) => { const d = vec.sub(p, centre); return Math.atan2(vec.dot(d, e2), vec.dot(d, e1)); };
  return points.sort((p, q) => angle(p) - angle(q));
}
