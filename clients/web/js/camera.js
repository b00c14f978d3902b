// The orbit camera (azimuth and elevation around a target, a distance, a projection) and its
// controls on the view: mouse, touch and pen through pointer events, the wheel, and the keyboard.
import { clamp, vec } from './util.js';

const DEG = Math.PI / 180;
// The daemon's default camera (DESIGN.md 2a): position [2, 1.5, 2.5] looking at the origin.
const HOME = (() => {
  const p = [2, 1.5, 2.5];
  const d = vec.length(p);
  return { azimuth: Math.atan2(p[0], p[2]) / DEG, elevation: Math.asin(p[1] / d) / DEG, distance: d };
})();

export class OrbitCamera {
  constructor() {
    this.projection = 'perspective';
    this.fov = 30;
    this.reset();
  }

  reset() {
    this.target = [0, 0, 0];
    this.azimuth = HOME.azimuth;
    this.elevation = HOME.elevation;
    this.distance = HOME.distance;
  }

  position() {
    const a = this.azimuth * DEG, e = this.elevation * DEG;
    const offset = [Math.cos(e) * Math.sin(a), Math.sin(e), Math.cos(e) * Math.cos(a)];
    return vec.add(this.target, vec.scale(offset, this.distance));
  }

  // Unit vectors of the view: right, up (on screen) and back (from the target toward the eye).
  basis() {
    const back = vec.normalize(vec.sub(this.position(), this.target));
    const right = vec.normalize(vec.cross([0, 1, 0], back));
    const up = vec.cross(back, right);
    return { right, up, back };
  }

  // The height of the view at the target, in world units: what a drag across the view moves.
  viewHeight() {
    return 2 * this.distance * Math.tan((this.fov * DEG) / 2);
  }

  orbit(dAzimuthDeg, dElevationDeg) {
    this.azimuth = ((this.azimuth + dAzimuthDeg) % 360 + 540) % 360 - 180;
    this.elevation = clamp(this.elevation + dElevationDeg, -89, 89);
  }

  // Moves the target across the view by a fraction of the view's height.
  pan(dxFraction, dyFraction) {
    const { right, up } = this.basis();
    const h = this.viewHeight();
    const move = vec.add(vec.scale(right, -dxFraction * h), vec.scale(up, dyFraction * h));
    this.target = this.target.map((t, i) => clamp(t + move[i], -10, 10));
  }

  zoom(factor) {
    this.distance = clamp(this.distance * factor, 0.3, 40);
  }

  toScene() {
    const r = (x) => Math.round(x * 1e5) / 1e5;
    const cam = {
      projection: this.projection,
      position: this.position().map(r),
      target: this.target.map(r),
      up: [0, 1, 0],
      fov_y_deg: r(this.fov),
    };
    // The orthographic view keeps the size the perspective view has at the target, so that
    // switching projection does not jump, and zoom works in both.
    if (this.projection === 'orthographic') cam.height = r(this.viewHeight());
    return cam;
  }
}

// Pointer and keyboard controls on an element. onChange(interactive) after every move
// (interactive: more moves are likely to follow, e.g. mid-drag); onSettle() when the gesture ends.
export function attachOrbitControls(element, camera, { onChange, onSettle }) {
  const pointers = new Map();  // pointerId -> {x, y}
  let mode = null;             // 'orbit' | 'pan' | 'pinch'
  let pinch = null;            // {distance, mid}

  const size = () => {
    const r = element.getBoundingClientRect();
    return { w: r.width || 1, h: r.height || 1 };
  };
  const twoFinger = () => {
    const [a, b] = [...pointers.values()];
    return { distance: Math.hypot(a.x - b.x, a.y - b.y), mid: { x: (a.x + b.x) / 2, y: (a.y + b.y) / 2 } };
  };

  element.addEventListener('contextmenu', (e) => e.preventDefault());
  element.addEventListener('pointerdown', (e) => {
    element.focus({ preventScroll: true });
    element.setPointerCapture(e.pointerId);
    pointers.set(e.pointerId, { x: e.clientX, y: e.clientY });
    if (pointers.size === 2) {
      mode = 'pinch';
      pinch = twoFinger();
    } else if (pointers.size === 1) {
      mode = e.button === 2 || e.button === 1 || e.shiftKey ? 'pan' : 'orbit';
    }
    element.classList.add('dragging');
    e.preventDefault();
  });
  element.addEventListener('pointermove', (e) => {
    const p = pointers.get(e.pointerId);
    if (!p) return;
    const dx = e.clientX - p.x, dy = e.clientY - p.y;
    p.x = e.clientX;
    p.y = e.clientY;
    const { h } = size();
    if (mode === 'pinch' && pointers.size >= 2) {
      const now = twoFinger();
      if (now.distance > 0 && pinch.distance > 0) camera.zoom(pinch.distance / now.distance);
      camera.pan((now.mid.x - pinch.mid.x) / h, (now.mid.y - pinch.mid.y) / h);
      pinch = now;
    } else if (mode === 'pan') {
      camera.pan(dx / h, dy / h);
    } else if (mode === 'orbit') {
      camera.orbit(-dx * 0.4, dy * 0.4);
    } else {
      return;
    }
    if (dx !== 0 || dy !== 0 || mode === 'pinch') onChange(true);
  });
  const end = (e) => {
    if (!pointers.delete(e.pointerId)) return;
    if (pointers.size === 1) {
      mode = 'orbit';  // one finger left of a pinch goes on orbiting
    } else if (pointers.size === 0) {
      mode = null;
      element.classList.remove('dragging');
      onSettle();
    }
  };
  element.addEventListener('pointerup', end);
  element.addEventListener('pointercancel', end);

  let wheelTimer = 0;
  element.addEventListener('wheel', (e) => {
    e.preventDefault();
    const delta = e.deltaMode === 1 ? e.deltaY * 16 : e.deltaY;
    camera.zoom(Math.exp(clamp(delta, -200, 200) * 0.0015));
    onChange(true);
    clearTimeout(wheelTimer);
    wheelTimer = setTimeout(onSettle, 250);
  }, { passive: false });

  // Keyboard equivalents: arrows orbit (shift: pan), +/- zoom, R reset, O projection.
  let keyTimer = 0;
  element.addEventListener('keydown', (e) => {
    const step = e.altKey ? 1 : 5;
    let handled = true;
    switch (e.key) {
      case 'ArrowLeft': e.shiftKey ? camera.pan(-0.05, 0) : camera.orbit(step, 0); break;
      case 'ArrowRight': e.shiftKey ? camera.pan(0.05, 0) : camera.orbit(-step, 0); break;
      case 'ArrowUp': e.shiftKey ? camera.pan(0, -0.05) : camera.orbit(0, -step); break;
      case 'ArrowDown': e.shiftKey ? camera.pan(0, 0.05) : camera.orbit(0, step); break;
      case '+': case '=': camera.zoom(1 / 1.1); break;
      case '-': case '_': camera.zoom(1.1); break;
      case 'r': case 'R': camera.reset(); break;
      case 'o': case 'O':
        camera.projection = camera.projection === 'perspective' ? 'orthographic' : 'perspective';
        break;
      default: handled = false;
    }
    if (!handled) return;
    e.preventDefault();
    const discrete = 'rRoO'.includes(e.key);
    onChange(!discrete);
    clearTimeout(keyTimer);
    if (!discrete) keyTimer = setTimeout(onSettle, 300);
  });
}
