// The scene's lights, up to four (the daemon's `lights`): the light panel edits the selected
// one (the gizmo's sun and the colour, intensity and ambient controls); the gizmo shows the
// others as small numbered suns. Each light costs about one frame more (the daemon renders
// each light's half-angle slicing and sums them), which the add button says. A light is
// directional, or a point or spot light at a distance from the volume's centre in the gizmo's
// direction (a spot aimed at the centre, within its cone).
import { hexToLinear, round, vec } from './util.js';
import { fromView, toView } from './light.js';

export const MAX_LIGHTS = 4;

export class LightList {
  // gizmo: the LightGizmo; controls: {color, intensity, ambient, shadows, type, distance, cone}
  // inputs; tabs: the element the
  // light buttons go in; onChange(): a light was added, removed or selected.
  constructor(gizmo, { tabs, add, remove, controls, onChange }) {
    this.gizmo = gizmo;
    this.tabs = tabs;
    this.addButton = add;
    this.removeButton = remove;
    this.controls = controls;
    this.onChange = onChange;
    this.lights = [this.current()];
    this.selected = 0;
    this.views = null;  // following the camera: each light's direction in the camera's frame
    add.addEventListener('click', () => this.add());
    remove.addEventListener('click', () => this.remove());
    this.render();
  }

  // The selected light as the panel has it now.
  current() {
    return {
      dir: this.gizmo.dir.slice(),
      colorHex: this.controls.color.value,
      intensity: Number(this.controls.intensity.value),
      ambient: Number(this.controls.ambient.value),
      shadows: this.controls.shadows.checked,
      type: this.controls.type.value,
      distance: Number(this.controls.distance.value),
      cone: Number(this.controls.cone.value),
    };
  }

  store() { this.lights[this.selected] = this.current(); }

  select(i) {
    this.store();
    this.load(i);
  }

  // Light i into the panel (what the panel had is stored or gone).
  load(i) {
    this.selected = i;
    const l = this.lights[i];
    this.gizmo.dir = l.dir.slice();
    this.controls.color.value = l.colorHex;
    this.controls.intensity.value = String(l.intensity);
    this.controls.ambient.value = String(l.ambient);
    this.controls.shadows.checked = l.shadows;
    this.controls.type.value = l.type;
    this.controls.distance.value = String(l.distance);
    this.controls.cone.value = String(l.cone);
    this.render();
    this.onChange();
  }

  // A new light where the others are not: of a fill light on either side, a rim light behind
  // the volume and a light from below (as the camera sees them), the one farthest from every
  // light there is; dimmer than the selected one and without ambient (ambient terms add up).
  add() {
    if (this.lights.length >= MAX_LIGHTS) return;
    this.store();
    const s = this.lights[this.selected];
    const basis = this.gizmo.getBasis();
    const places = [[-0.7, 0.3, 0.65], [0.7, 0.3, 0.65], [0.0, 0.45, -0.89], [0.0, -0.8, 0.6]];
    const nearest = (v) => Math.max(...this.lights.map((l) => vec.dot(toView(l.dir, basis), v)));
    const place = places.map((p) => vec.normalize(p))
      .reduce((best, p) => (nearest(p) < nearest(best) ? p : best));
    const dir = fromView(place, basis);
    this.lights.push({ dir, colorHex: s.colorHex, intensity: Math.max(0.5, s.intensity / 2), ambient: 0,
                       shadows: true, type: 'directional', distance: s.distance, cone: s.cone });
    if (this.views) this.views.push(toView(dir, basis));
    this.select(this.lights.length - 1);
  }

  remove() {
    if (this.lights.length <= 1) return;
    this.lights.splice(this.selected, 1);
    if (this.views) this.views.splice(this.selected, 1);
    this.load(Math.min(this.selected, this.lights.length - 1));
  }

  // "follows the camera": every light keeps its direction as the camera sees it.
  follow(on) {
    this.store();
    const basis = this.gizmo.getBasis();
    this.views = on ? this.lights.map((l) => toView(l.dir, basis)) : null;
  }

  // The camera moved: following lights turn with it.
  cameraMoved() {
    if (!this.views) return;
    const basis = this.gizmo.getBasis();
    this.lights.forEach((l, i) => { l.dir = fromView(this.views[i], basis); });
    this.gizmo.dir = this.lights[this.selected].dir.slice();
  }

  // The gizmo was dragged: a following light keeps its new place in the view.
  moved() {
    if (this.views) this.views[this.selected] = toView(this.gizmo.dir, this.gizmo.getBasis());
    this.store();
    this.gizmo.others = this.others();
  }

  others() {
    return this.lights.map((l, i) => ({ index: i, dir: l.dir, colorHex: l.colorHex }))
      .filter((l) => l.index !== this.selected);
  }

  render() {
    this.tabs.replaceChildren(...this.lights.map((l, i) => {
      const b = document.createElement('button');
      b.type = 'button';
      b.className = 'light-tab';
      b.textContent = String(i + 1);
      b.style.borderColor = l.colorHex;
      b.setAttribute('aria-pressed', String(i === this.selected));
      b.title = `Edit light ${i + 1}`;
      b.addEventListener('click', () => { if (i !== this.selected) this.select(i); });
      return b;
    }));
    this.addButton.disabled = this.lights.length >= MAX_LIGHTS;
    this.removeButton.disabled = this.lights.length <= 1;
    this.gizmo.others = this.others();
    this.gizmo.draw();
  }

  // The scene's part: {light} for one light, {lights} for several.
  toScene() {
    this.store();
    const docs = this.lights.map((l) => {
      const doc = { type: l.type, color: hexToLinear(l.colorHex), intensity: l.intensity, ambient: l.ambient };
      if (l.type === 'directional') {
        doc.direction = l.dir.map((x) => round(x, 5));
      } else {
        doc.position = l.dir.map((x) => round(x * l.distance, 5));
      }
      if (l.type === 'spot') {
        doc.target = [0, 0, 0];
        doc.cone_angle_deg = l.cone;
        doc.cone_softness = 0.2;
      }
      if (!l.shadows) doc.shadows = false;  // a fill light: no light pass
      return doc;
    });
    return docs.length === 1 ? { light: docs[0] } : { lights: docs };
  }
}
