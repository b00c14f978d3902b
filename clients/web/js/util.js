// Small shared helpers: colour conversion (the scene's colours are linear, pickers are sRGB),
// vectors, and canvas setup for sharp drawing on high-density screens.

export const clamp = (x, lo, hi) => Math.min(hi, Math.max(lo, x));

function toLinear(c) {
  return c <= 0.04045 ? c / 12.92 : Math.pow((c + 0.055) / 1.055, 2.4);
}
function toSrgb(c) {
  c = clamp(c, 0, 1);
  return c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055;
}

// '#rrggbb' (sRGB, as <input type=color> gives it) -> linear [r, g, b] in [0, 1].
export function hexToLinear(hex) {
  const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(hex || '');
  if (!m) return [1, 1, 1];
  return [m[1], m[2], m[3]].map((h) => round(toLinear(parseInt(h, 16) / 255), 5));
}

// Linear [r, g, b] -> '#rrggbb'.
export function linearToHex(rgb) {
  return '#' + rgb.map((c) => Math.round(toSrgb(c) * 255).toString(16).padStart(2, '0')).join('');
}

// '#rrggbb' -> 'rgba(r, g, b, a)' for canvas drawing.
export function hexToCss(hex, alpha = 1) {
  const m = /^#?([0-9a-f]{2})([0-9a-f]{2})([0-9a-f]{2})$/i.exec(hex || '') || [0, 'ff', 'ff', 'ff'];
  return `rgba(${parseInt(m[1], 16)}, ${parseInt(m[2], 16)}, ${parseInt(m[3], 16)}, ${alpha})`;
}

export function mixHex(a, b, t) {
  const pa = hexToLinear(a), pb = hexToLinear(b);
  return linearToHex(pa.map((x, i) => x + (pb[i] - x) * t));
}

export function round(x, digits = 4) {
  const f = Math.pow(10, digits);
  return Math.round(x * f) / f;
}

export const vec = {
  add: (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]],
  sub: (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]],
  scale: (a, s) => [a[0] * s, a[1] * s, a[2] * s],
  dot: (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2],
  cross: (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]],
  length: (a) => Math.hypot(a[0], a[1], a[2]),
  normalize: (a) => {
    const l = Math.hypot(a[0], a[1], a[2]) || 1;
    return [a[0] / l, a[1] / l, a[2] / l];
  },
};

// Sizes a canvas's backing store to its CSS box times the device pixel ratio and returns a 2D
// context drawing in CSS pixels, with the box's width and height.
export function fitCanvas(canvas) {
  const rect = canvas.getBoundingClientRect();
  const dpr = Math.min(window.devicePixelRatio || 1, 3);
  const w = Math.max(1, Math.round(rect.width || canvas.width));
  const h = Math.max(1, Math.round(rect.height || canvas.height));
  if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) {
    canvas.width = Math.round(w * dpr);
    canvas.height = Math.round(h * dpr);
  }
  const ctx = canvas.getContext('2d');
  ctx.setTransform(dpr, 0, 0, dpr, 0, 0);
  return { ctx, w, h };
}

export function debounce(fn, ms) {
  let t = 0;
  const f = (...args) => {
    clearTimeout(t);
    t = setTimeout(() => fn(...args), ms);
  };
  f.cancel = () => clearTimeout(t);
  return f;
}

// A short, stable fingerprint of a string (FNV-1a, hex): tags frames with the scene they show.
export function fingerprint(text) {
  let h = 0x811c9dc5;
  for (let i = 0; i < text.length; i++) {
    h ^= text.charCodeAt(i);
    h = Math.imul(h, 0x01000193) >>> 0;
  }
  return h.toString(16).padStart(8, '0');
}

// Bytes as MiB for messages: two decimals below 10 MiB, one above.
export function mib(n) {
  return (n / (1 << 20)).toFixed(n < 10 << 20 ? 2 : 1) + ' MiB';
}
