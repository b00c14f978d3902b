// The clipping panel (issue 16): a crop box (each axis's range, in world units over the
// [-0.5, 0.5] cube that holds every volume's box), one clip plane (a normal along an axis or
// the view, and its offset from the centre), and whether what is cut away still casts its
// shadow. toScene() is the scene document's "clip" section, or undefined when nothing is cut.
import { round } from './util.js';

const AXES = ['x', 'y', 'z'];

export class ClipPanel {
  // $: the page's element lookup; getViewDirection() -> the camera's view direction (world,
  // from the eye toward the target); onChange(interactive).
  constructor($, getViewDirection, onChange) {
    this.$ = $;
    this.view = getViewDirection;
    this.onChange = onChange;
    const changed = (interactive) => { this.read(); this.onChange(interactive); };
    for (const id of ['clip-box', 'clip-plane', 'clip-normal', 'clip-shadows'])
      $(id).addEventListener('change', () => changed(false));
    for (const a of AXES) for (const end of ['min', 'max']) this.live(`clip-${a}-${end}`, changed);
    this.live('clip-offset', changed);
    this.read();
  }

  live(id, changed) {
    const el = this.$(id);
    el.addEventListener('input', () => changed(true));
    el.addEventListener('change', () => changed(false));
  }

  // The panel's state from its controls (a min above its max is clamped to it).
  read() {
    const $ = this.$;
    this.box = $('clip-box').checked;
    this.min = AXES.map((a) => Number($(`clip-${a}-min`).value));
    this.max = AXES.map((a, i) => Math.max(Number($(`clip-${a}-max`).value), this.min[i] + 0.01));
    this.plane = $('clip-plane').checked;
    this.normal = $('clip-normal').value;
    this.offset = Number($('clip-offset').value);
    this.shadows = $('clip-shadows').value;
    AXES.forEach((a, i) => {
      $(`clip-${a}-out`).textContent = `${this.min[i].toFixed(2)} .. ${this.max[i].toFixed(2)}`;
    });
    $('clip-offset-out').textContent = this.offset.toFixed(2);
    $('clip-box-rows').hidden = !this.box;
    $('clip-plane-rows').hidden = !this.plane;
  }

  // The plane's normal: an axis (+x ... -z: the side it points to is kept) or the view
  // direction (the half facing away from the camera is kept: a cut that opens the volume
  // toward the viewer).
  planeNormal() {
    if (this.normal === 'view') return this.view().map((x) => round(x, 6));
    const sign = this.normal[0] === '-' ? -1 : 1;
    const axis = AXES.indexOf(this.normal[1]);
    return AXES.map((_, i) => (i === axis ? sign : 0));
  }

  toScene() {
    if (!this.box && !this.plane) return undefined;
    const clip = { shadows: this.shadows };
    if (this.box) clip.box = { min: this.min.map((x) => round(x, 4)), max: this.max.map((x) => round(x, 4)), space: 'world' };
    if (this.plane) {
      const n = this.planeNormal();
      clip.planes = [{ point: n.map((x) => round(x * this.offset, 6)), normal: n }];
    }
    return clip;
  }
}
