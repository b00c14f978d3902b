// The time series panel: a series of stored volumes of equal dims (a 4-D NIfTI uploaded with
// ?volume=all, the stored volumes of the volume's dims, or ?series=id0,id1,...&index=k), shown
// one frame at a time as the scene's volume {"series": [...ids], "index": k}. The whole list
// travels in every scene (requests are stateless); the daemon prefetches the next two frames
// onto the device after each one, so playback does not wait on uploads.
//
// The time slider works as the other sliders do (previews while dragged, the full frame when
// let go). Playback asks for the next frame only once the previous full frame is drawn, and at
// most one frame per PLAY_MS, through the page's one FrameScheduler: never two requests at once.
import { fingerprint, round } from './util.js';

export const PLAY_MS = 100;     // playback: at most one frame per this long
export const MAX_FRAMES = 1024;  // the daemon's limit on volume.series

const sameDims = (a, b) => Array.isArray(a) && Array.isArray(b) && a.length === b.length && a.every((x, i) => x === b[i]);

// How many volumes a NIfTI file holds (dim[4] where dim[0] >= 4; 1 for a 3-D one), gzipped or
// not; 0 where the file is not NIfTI (or its header cannot be read here).
export async function niftiVolumes(file) {
  try {
    let head = new Uint8Array(await file.slice(0, 540).arrayBuffer());
    if (head[0] === 0x1f && head[1] === 0x8b) head = await gunzipHead(file, 540);
    if (head.length < 348) return 0;
    const view = new DataView(head.buffer, head.byteOffset, head.byteLength);
    for (const little of [true, false]) {
      const size = view.getInt32(0, little);
      // NIfTI-1: int16 dim[8] at byte 40; NIfTI-2: int64 dim[8] at byte 16.
      const dim = size === 348 ? (i) => view.getInt16(40 + 2 * i, little)
        : size === 540 && head.length >= 540 ? (i) => Number(view.getBigInt64(16 + 8 * i, little)) : null;
      if (!dim) continue;
      const rank = dim(0);
      if (rank < 1 || rank > 7) return 0;
      return rank >= 4 ? Math.max(1, dim(4)) : 1;
    }
    return 0;
  } catch {
    return 0;
  }
}

// The first n bytes of a gzipped file, decompressed (the browser's DecompressionStream).
async function gunzipHead(file, n) {
  if (typeof DecompressionStream === 'undefined') return new Uint8Array(0);
  const reader = file.stream().pipeThrough(new DecompressionStream('gzip')).getReader();
  const out = new Uint8Array(n);
  let got = 0;
  try {
    while (got < n) {
      const { done, value } = await reader.read();
      if (done) break;
      const take = Math.min(value.length, n - got);
      out.set(value.subarray(0, take), got);
      got += take;
    }
  } finally {
    reader.cancel().catch(() => {});
  }
  return out.subarray(0, got);
}

export class SeriesPanel {
  // $: the page's element lookup; api: its Api; on: { onChange(interactive), settle(),
  // select(key) (the page's volume becomes this key's, after the volumes' list is read again),
  // showMessage, clearMessage }.
  constructor($, api, on) {
    this.$ = $;
    this.api = api;
    this.on = on;
    this.ids = [];        // the series' volume ids, frame 0 first ([]: no series)
    this.index = 0;       // the frame shown
    this.shown = false;   // the page's volume is the series
    this.playing = false;
    this.timer = 0;       // the next playback step, waiting out PLAY_MS
    this.stepped = 0;     // when playback last stepped (performance.now())
    this.volume = null;   // the page's volume ({key, ref, info}) and the stored volumes
    this.volumes = [];
    this.fromUrl = true;  // ?series= is taken once, when the page opens
    const slider = $('series-index');
    slider.addEventListener('input', () => { this.pause(); this.seek(Number(slider.value), true); });
    slider.addEventListener('change', () => { this.seek(Number(slider.value), false); });
    $('series-play').addEventListener('click', () => (this.playing ? this.pause() : this.play()));
    $('series-make').addEventListener('click', () => this.makeFromStored());
    this.render();
  }

  // The key of the page's volume select for this series ('' without one).
  key() {
    return this.ids.length ? 'series:' + fingerprint(this.ids.join(',')) : '';
  }

  // ?series=id0,id1,...&index=k, once: the series' key to open the page on, else ''.
  fromParams(params) {
    const taken = this.fromUrl;
    this.fromUrl = false;
    const list = (params.get('series') || '').split(',').map((s) => s.trim()).filter(Boolean);
    if (!taken || !list.length) return '';
    this.ids = list.slice(0, MAX_FRAMES);
    const k = Math.round(Number(params.get('index') || 0));
    this.index = Number.isFinite(k) ? Math.min(Math.max(k, 0), this.ids.length - 1) : 0;
    return this.key();
  }

  // A series to show (from an upload or the stored volumes): the page's volume becomes it.
  async open(ids, index = 0) {
    this.pause();
    this.ids = ids.slice(0, MAX_FRAMES);
    this.index = Math.min(Math.max(index, 0), this.ids.length - 1);
    this.on.clearMessage('series');
    await this.on.select(this.key());
  }

  // The volume select's option for the series (while there is one).
  addOption(select, volumes) {
    if (!this.ids.length) return;
    const group = document.createElement('optgroup');
    group.label = 'time series';
    const first = volumes.find((v) => v.id === this.ids[0]);
    group.append(new Option(`${this.ids.length} frames` + (first ? ` of ${first.dims.join('×')} ${first.dtype}` : '') +
                            ` · ${this.ids[0].slice(0, 8)}…`, this.key()));
    select.append(group);
  }

  // The page selects the series: the shown frame's metadata (its dims and histogram: the
  // labels panel and the transfer function's), the value range over every frame (one transfer
  // function for the whole series), and the volume panel's line.
  async frames(volumes) {
    const missing = this.ids.findIndex((id) => !volumes.some((v) => v.id === id));
    if (missing >= 0)
      throw new Error(`frame ${missing + 1} of the series (${this.ids[missing].slice(0, 12)}…) is not a stored volume`);
    const info = await this.api.get('/v1/volumes/' + encodeURIComponent(this.ids[this.index]));
    const frames = this.ids.map((id) => volumes.find((v) => v.id === id));
    const odd = frames.findIndex((v) => !sameDims(v.dims, info.dims));
    if (odd >= 0)
      throw new Error(`frame ${odd + 1} of the series has ${frames[odd].dims.join('×')} voxels and frame ` +
                      `${this.index + 1} ${info.dims.join('×')}: a series' frames need equal dims`);
    const range = [Math.min(...frames.map((v) => v.range[0])), Math.max(...frames.map((v) => v.range[1]))];
    const text = `a time series of ${this.ids.length} volumes of ${info.dims.join('×')} ${info.dtype}, values ` +
      `${round(range[0], 4)} to ${round(range[1], 4)} over the series`;
    return { info, range, text };
  }

  // The page's volume (or the volumes' list) changed: the series' controls where it is shown.
  setVolume(volume, volumes) {
    this.volume = volume;
    this.volumes = volumes || [];
    this.shown = !!(volume && volume.series && volume.key === this.key());
    if (!this.shown) this.pause();
    this.render();
  }

  render() {
    const $ = this.$, n = this.ids.length;
    $('series-controls').hidden = !this.shown;
    const info = this.volume && this.volume.info;
    $('series-make').disabled = !info;
    if (this.shown) {
      $('series-index').max = String(n - 1);
      $('series-index').value = String(this.index);
      $('series-frame').textContent = `frame ${this.index + 1} / ${n}`;
      $('series-play').disabled = n < 2;
      $('series-info').textContent = `${n} frames; frame ${this.index + 1} is ${this.ids[this.index].slice(0, 12)}…`;
    } else {
      $('series-info').textContent = n ? 'A series is in the volume list (time series).'
        : 'No time series: upload a 4-D NIfTI, or make one of the stored volumes of this volume\'s dims.';
    }
    $('series-play').textContent = this.playing ? 'pause' : 'play';
    $('series-play').setAttribute('aria-pressed', String(this.playing));
    $('series-play').dataset.state = this.playing ? 'playing' : 'paused';
  }

  // The frame shown: k (the slider's value); interactive while the slider is dragged.
  seek(k, interactive) {
    if (!this.shown) return;
    const index = Math.min(Math.max(Math.round(k), 0), this.ids.length - 1);
    const moved = index !== this.index;
    this.index = index;
    this.render();
    if (interactive) {
      if (moved) this.on.onChange(true);
    } else {
      this.on.settle();
    }
  }

  play() {
    if (!this.shown || this.ids.length < 2 || this.playing) return;
    this.playing = true;
    this.render();
    this.step();
  }

  pause() {
    clearTimeout(this.timer);
    this.timer = 0;
    if (!this.playing) return;
    this.playing = false;
    this.render();
  }

  // Playback's next frame (looping): the full frame of the next index.
  step() {
    this.timer = 0;
    if (!this.playing) return;
    this.stepped = performance.now();
    this.index = (this.index + 1) % this.ids.length;
    this.render();
    this.on.onChange(false);
  }

  // A frame was drawn: while playing, the full frame of the index shown lets the next step go,
  // PLAY_MS after the previous one at the soonest.
  drawn(wish) {
    const v = wish.scene.volume;
    if (!this.playing || this.timer || wish.kind !== 'full' || !v.series || v.index !== this.index) return;
    this.timer = setTimeout(() => this.step(), Math.max(0, PLAY_MS - (performance.now() - this.stepped)));
  }

  // Idle: not playing and no step waiting (tests and the console read it).
  get idle() {
    return !this.playing && !this.timer;
  }

  // Every stored volume with the page's volume's dims, in the order GET /v1/volumes lists them.
  async makeFromStored() {
    const info = this.volume && this.volume.info;
    if (!info) return;
    const ids = this.volumes.filter((v) => sameDims(v.dims, info.dims)).map((v) => v.id);
    if (ids.length < 2) {
      this.on.showMessage(`Only one stored volume has ${info.dims.join('×')} voxels: a series needs two or more ` +
                          '(upload more of these dims, or a 4-D NIfTI).', { kind: 'info', source: 'series' });
      return;
    }
    const current = this.shown ? this.ids[this.index] : this.volume.ref && this.volume.ref.id;
    try {
      await this.open(ids, Math.max(0, ids.indexOf(current)));
    } catch (e) {
      this.on.showMessage('The series could not be opened: ' + (e && e.message ? e.message : e), { source: 'series' });
    }
  }

  // The scene's volume: {series, index}.
  toScene() {
    return { series: this.ids.slice(), index: this.index };
  }
}
