// The labels panel: a label map (a segmentation: a uint8/uint16 volume with the volume's dims,
// or the volume itself) and how each of its labels looks, as the scene's volume.labels. The
// labels listed are the values the map holds (GET /v1/volumes/{id} answers them as "values"
// for an integer volume spanning at most 256 values), each with a colour, an opacity and a
// visibility; or "TF": that label's voxels take the scene's transfer function (the daemon's
// default for labels not in the table, so such a label is left out of it). Label 0, the
// background, starts hidden and with the transfer function: shown, it is the volume's context.
// A DICOM SEG's label map names its labels ("segments" in its metadata): a label with a
// segment shows the segment's name, starts in its recommended colour, and keeps the name in
// the scene's table.
import { describeError } from './api.js';
import { hexToLinear, linearToHex, round } from './util.js';

// Distinct colours for labels 1, 2, ...: label n takes PALETTE[(n - 1) % PALETTE.length].
export const PALETTE = [
  '#e6194b', '#3cb44b', '#4363d8', '#ffe119', '#f58231', '#911eb4', '#42d4f4', '#f032e6',
  '#bfef45', '#fabed4', '#469990', '#dcbeff', '#9a6324', '#fffac8', '#800000', '#aaffc3',
];
const MAX_ENTRIES = 255;  // the daemon's limit on volume.labels.table
const MAX_NAME_BYTES = 128;  // and on an entry's name (UTF-8)
const LABEL_DTYPES = ['uint8', 'uint16'];

const sameDims = (a, b) => Array.isArray(a) && Array.isArray(b) && a.length === b.length && a.every((x, i) => x === b[i]);
const describe = (v) => `${v.dims.join('×')} ${v.dtype} · ${v.id.slice(0, 8)}`;

// A name cut to the scene's limit in UTF-8 bytes, never inside a character (nor with a NUL).
function sceneName(name) {
  let out = '', bytes = 0;
  for (const ch of name.replace(/\0/g, '')) {
    bytes += new TextEncoder().encode(ch).length;
    if (bytes > MAX_NAME_BYTES) break;
    out += ch;
  }
  return out;
}

export class LabelPanel {
  // $: the page's element lookup; api: its Api; on: { onChange(interactive), showMessage, clearMessage }.
  constructor($, api, on) {
    this.$ = $;
    this.api = api;
    this.on = on;
    this.key = '';       // '' (none), 'self' (the volume itself) or 'id:<label map id>'
    this.rows = [];      // {label, voxels, hex, opacity, visible, look: 'colour' | 'tf', name?, note?}
    this.volume = null;  // the page's volume ({key, ref, info}; info null for a builtin)
    this.volumes = [];
    this.ticket = 0;     // the newest choice: an older one's metadata answer is dropped
    $('labels-map').addEventListener('change', () => this.choose($('labels-map').value));
    $('labels-show-all').addEventListener('click', () => this.setAll(true));
    $('labels-hide-all').addEventListener('click', () => this.setAll(false));
    const list = $('labels-list');
    list.addEventListener('input', (e) => this.edit(e, true));
    list.addEventListener('change', (e) => this.edit(e, false));
    this.fill();
  }

  // The page's volume (or the volumes' list) changed: offer the label maps that fit it, and
  // keep the chosen one where it still fits (its rows as they were), else none.
  setVolume(volume, volumes) {
    const before = this.volume;
    this.volume = volume;
    this.volumes = volumes || [];
    const options = this.fill();
    let key = options.includes(this.key) ? this.key : '';
    if (key === 'self' && before && before.key !== volume.key) key = '';  // another volume's labels
    if (key !== this.key || !key) {
      this.ticket++;
      this.key = key;
      this.rows = [];
      this.render();
    }
    this.$('labels-map').value = this.key;
  }

  // The select's options; returns the keys offered (enabled).
  fill() {
    const $ = this.$, s = $('labels-map');
    s.replaceChildren(new Option('none', ''));
    const offered = [''];
    const info = this.volume && this.volume.info;
    if (!info) {
      s.disabled = true;
      $('labels-info').textContent = this.volume ? 'Label maps go with stored volumes (upload one).' : '';
      return offered;
    }
    s.disabled = false;
    const self = new Option('the volume itself', 'self');
    if (info.values && info.values.length) offered.push('self');
    else {
      self.disabled = true;
      self.text = 'the volume itself (not a label map)';
    }
    s.append(self);
    const fits = this.volumes.filter((v) => v.id !== this.volume.ref.id && sameDims(v.dims, info.dims) &&
                                            LABEL_DTYPES.includes(v.dtype));
    if (fits.length) {
      const group = document.createElement('optgroup');
      group.label = `stored volumes of ${info.dims.join('×')}`;
      for (const v of fits) {
        group.append(new Option(describe(v), 'id:' + v.id));
        offered.push('id:' + v.id);
      }
      s.append(group);
    }
    return offered;
  }

  // The stored label map `id` chosen as if in the select (one just uploaded onto the volume's
  // grid); the select was refilled with it by setVolume.
  chooseMap(id) {
    this.$('labels-map').value = 'id:' + id;
    return this.choose('id:' + id);
  }

  // A label map chosen in the select: its labels from its metadata, then a frame.
  async choose(key) {
    const ticket = ++this.ticket;
    this.on.clearMessage('labels');
    this.key = key;
    this.rows = [];
    if (!key) {
      this.render();
      this.on.onChange(false);
      return;
    }
    try {
      const info = key === 'self' ? this.volume.info
        : await this.api.get('/v1/volumes/' + encodeURIComponent(key.slice(3)));
      if (ticket !== this.ticket) return;
      if (key !== 'self' && !sameDims(info.dims, this.volume.info.dims))
        throw new Error(`it has ${info.dims.join('×')} voxels and the volume ${this.volume.info.dims.join('×')}; ` +
                        'a label map needs the volume\'s dims');
      if (!info.values || !info.values.length)
        throw new Error('it lists no labels: a label map is a uint8 or uint16 volume whose values span at most 256 integers');
      this.list(info.values, info.segments);
    } catch (e) {
      if (ticket !== this.ticket) return;
      this.key = '';
      this.$('labels-map').value = '';
      this.render();
      this.on.showMessage(describeError(e, 'The label map could not be used'), { source: 'labels' });
    }
    this.on.onChange(false);
  }

  // Rows for the values a label map holds ([{value, voxels}]), named and coloured by its
  // segments where it has them ([{label, name, color?, hidden_voxels?}], ascending label).
  list(values, segments = []) {
    const byLabel = new Map((Array.isArray(segments) ? segments : []).map((s) => [s.label, s]));
    this.rows = values.map(({ value, voxels }) => {
      const segment = byLabel.get(value);
      const row = {
        label: value, voxels,
        hex: value === 0 ? '#808080' : PALETTE[(value - 1) % PALETTE.length],
        opacity: 1,
        visible: value !== 0,
        look: value === 0 ? 'tf' : 'colour',
      };
      if (!segment) return row;
      if (typeof segment.name === 'string' && segment.name) row.name = segment.name;
      if (Array.isArray(segment.color) && segment.color.length === 3) row.hex = linearToHex(segment.color);
      if (segment.hidden_voxels > 0) row.note = this.overlapNote(segment, [...byLabel.values()]);
      return row;
    });
    this.render();
  }

  // Where a segment overlaps higher-numbered ones, the daemon labels those voxels with the
  // highest: how many of this segment's are shown as another label (named where only one can be).
  overlapNote(segment, segments) {
    const higher = segments.filter((s) => s.label > segment.label);
    const n = segment.hidden_voxels.toLocaleString('en-US');
    const voxels = `${n} voxel${segment.hidden_voxels === 1 ? '' : 's'}`;
    if (higher.length !== 1) return `${voxels} shown as a higher-numbered label where segments overlap`;
    const other = higher[0];
    return `${voxels} shown as label ${other.label}${other.name ? ` (${other.name})` : ''} where they overlap`;
  }

  render() {
    const $ = this.$;
    const list = $('labels-list');
    list.replaceChildren();
    $('labels-tools').hidden = !this.rows.length;
    if (this.volume && this.volume.info) {
      const n = this.rows.length;
      $('labels-info').textContent = !this.key ? 'No label map: the transfer function classifies every voxel.'
        : `${n} label${n === 1 ? '' : 's'} in ${this.key === 'self' ? 'the volume itself' : 'the label map'}` +
          (n > MAX_ENTRIES ? `; those past the first ${MAX_ENTRIES} take the transfer function` : '') + '.';
    }
    for (const r of this.rows) {
      const li = document.createElement('li');
      li.className = 'label-row';
      li.dataset.label = String(r.label);
      const id = (what) => `label-${r.label}-${what}`;
      const name = r.label === 0 ? '0 (bg)' : String(r.label);
      li.innerHTML =
        `<input type="checkbox" id="${id('visible')}" data-field="visible" aria-label="label ${r.label} visible">` +
        `<input type="color" id="${id('color')}" data-field="hex" aria-label="label ${r.label} colour">` +
        `<label class="label-name" for="${id('visible')}"></label>` +
        `<span class="label-voxels" title="voxels with this label"></span>` +
        `<input type="range" id="${id('opacity')}" data-field="opacity" min="0" max="1" step="0.01" aria-label="label ${r.label} opacity">` +
        `<select id="${id('look')}" data-field="look" aria-label="label ${r.label} look" ` +
        `title="colour: the colour and opacity here; TF: the transfer function, as if there were no label map">` +
        `<option value="colour">colour</option><option value="tf">TF</option></select>`;
      const title = (r.label === 0 ? 'label 0: the background' : `label ${r.label}`) + (r.name ? `: ${r.name}` : '');
      li.querySelector('.label-name').textContent = r.name ? `${name} ${r.name}` : name;
      li.querySelector('.label-name').title = r.note ? `${title}; ${r.note}` : title;
      if (r.note) {
        li.title = r.note;
        li.classList.add('overlapped');
      }
      li.querySelector('.label-voxels').textContent = r.voxels.toLocaleString('en-US');
      li.querySelector('[data-field="visible"]').checked = r.visible;
      li.querySelector('[data-field="hex"]').value = r.hex;
      li.querySelector('[data-field="opacity"]').value = String(r.opacity);
      li.querySelector('[data-field="look"]').value = r.look;
      this.sync(li, r);
      list.append(li);
    }
  }

  // A row's controls as its state says (colour and opacity are the "colour" look's).
  sync(li, r) {
    li.classList.toggle('hidden-label', !r.visible);
    for (const f of ['hex', 'opacity']) li.querySelector(`[data-field="${f}"]`).disabled = r.look === 'tf';
    li.querySelector('[data-field="opacity"]').title = `opacity ${r.opacity.toFixed(2)}`;
  }

  edit(e, interactive) {
    const el = e.target, li = el.closest('.label-row');
    if (!li || !el.dataset.field) return;
    const r = this.rows.find((x) => String(x.label) === li.dataset.label);
    if (!r) return;
    const field = el.dataset.field;
    if (field === 'visible' || field === 'look') {
      if (interactive) return;  // a checkbox or select: its change event
      if (field === 'visible') r.visible = el.checked;
      else r.look = el.value;
    } else if (field === 'hex') {
      r.hex = el.value;
    } else {
      r.opacity = Number(el.value);
    }
    this.sync(li, r);
    this.on.onChange(interactive);
  }

  // Show all (every label but the background) or hide all.
  setAll(visible) {
    for (const r of this.rows) if (!visible || r.label !== 0) r.visible = visible;
    this.render();
    this.on.onChange(false);
  }

  // The scene's volume.labels, or undefined without a label map.
  toScene() {
    if (!this.key || !this.rows.length) return undefined;
    const labels = {};
    if (this.key.startsWith('id:')) labels.id = this.key.slice(3);
    labels.table = this.rows
      // A shown label with the transfer function is what an unlisted one is: left out.
      .filter((r) => !(r.look === 'tf' && r.visible))
      .slice(0, MAX_ENTRIES)
      .map((r) => ({
        label: r.label,
        ...(r.name ? { name: sceneName(r.name) } : {}),
        ...(r.look === 'tf' ? { visible: false }
          : { visible: r.visible, color: hexToLinear(r.hex), opacity: round(r.opacity, 3) }),
      }));
    return labels;
  }
}
