// Penumbra's browser client: the page's state, the scene document built from it, and the
// panels wired to it. Every frame is a stateless POST /v1/render of the whole scene (any
// daemon replica can answer it); while the user drags, small JPEG previews at a fixed low cost,
// and the full frame once the gesture ends (frames.js keeps one request in flight and never
// draws an older frame over a newer one).
import { Api, ApiError, describeError } from './api.js';
import { OrbitCamera, attachOrbitControls } from './camera.js';
import { ClipPanel } from './clip.js';
import { ClipGizmo } from './clip_gizmo.js';
import { FrameScheduler } from './frames.js';
import { LabelPanel } from './labels.js';
import { LightGizmo, describeLight } from './light.js';
import { LightList } from './lights.js';
import { PhasePlot } from './phase.js';
import { SeriesPanel } from './series.js';
import { showStats } from './stats.js';
import { PRESETS, TransferFunctionEditor } from './tf.js';
import { VolumeUpload } from './upload.js';
import { clamp, debounce, fingerprint, hexToLinear, mib, round } from './util.js';

const $ = (id) => document.getElementById(id);
const PREVIEW_SIDE = 128;   // pixels on the longer side of a preview frame
const PREVIEW_SLICES = 96;  // and its fixed cost: no error estimate while dragging
const PREVIEW_LIGHT = 64;
const FIT_MAX_SIDE = 768;
const SETTLE_MS = 300;      // no input for this long: the full frame is asked for
const BUILTINS = [
  ['cloud', 64], ['sphere', 64], ['shell', 64], ['box', 32],
];

const params = new URLSearchParams(location.search);
const api = new Api();
const camera = new OrbitCamera();
// Clipping (clip.js): the plane "away from the camera" takes the view direction when set.
const clip = new ClipPanel($, () => camera.basis().back.map((x) => -x),
                           (interactive) => { clipGizmo.draw(); lightOrSceneChanged(interactive); });
// Label maps (labels.js): the scene's volume.labels, refilled whenever the volume changes.
const labels = new LabelPanel($, api, { onChange: (i) => lightOrSceneChanged(i), showMessage, clearMessage });
// Time series (series.js): the scene's volume {series, index} while the series is the volume.
const series = new SeriesPanel($, api, { onChange: (i) => lightOrSceneChanged(i), settle: () => settle(),
                                         select: (key) => loadVolumes(key), showMessage, clearMessage });

const state = {
  volume: null,          // {ref, info} info: {range, histogram, dims, dtype} or null (builtin)
  volumes: [],
  phaseTables: [],
  quality: { mode: 'error', maxError: 0.01, slices: 128, light: 128, precision: 'float32', multiple: 'off' },
  size: 'fit',
  exposure: 1,
  background: '#0b0d12',
  transparent: false,
};

// ---- messages -----------------------------------------------------------------------------

let messageSource = '';
function showMessage(text, { kind = 'error', source = '' } = {}) {
  $('message-text').textContent = text;
  $('message').classList.toggle('info', kind === 'info');
  $('message').dataset.kind = kind;
  $('message').hidden = false;
  messageSource = source;
}
function clearMessage(source) {
  if (source && messageSource !== source) return;
  $('message').hidden = true;
  $('message-text').textContent = '';
  messageSource = '';
}
$('message-close').addEventListener('click', () => clearMessage());

// ---- the scene document -------------------------------------------------------------------

function frameSize() {
  if (state.size !== 'fit') {
    const n = Number(state.size);
    return [n, n];
  }
  const r = $('stage').getBoundingClientRect();
  const dpr = Math.min(window.devicePixelRatio || 1, 2);
  let w = Math.max(64, r.width * dpr), h = Math.max(64, r.height * dpr);
  const s = Math.min(1, FIT_MAX_SIDE / Math.max(w, h));
  return [Math.round(w * s), Math.round(h * s)];
}

function phaseDocument() {
  const model = $('phase-model').value;
  const doc = {
    model,
    g: Number($('phase-g').value),
    normalization: $('phase-norm').value,
    g_source: $('phase-gsource').value,
  };
  if (model === 'mie') {
    const source = $('mie-source').value || 'preset:fog';
    const [kind, name] = [source.slice(0, source.indexOf(':')), source.slice(source.indexOf(':') + 1)];
    doc.mie = kind === 'table' ? { table: name } : { preset: name };
    if (mieSpectral()) doc.mie.extinction = 'spectral';
    doc.hg_weight = Number($('mie-hg-weight').value);
  }
  return doc;
}

function volumeRef() {
  if (!state.volume) return { builtin: 'cloud', size: 64 };
  return { ...(state.volume.series ? series.toScene() : state.volume.ref), labels: labels.toScene() };
}

// kind: 'preview' (JPEG, small, fixed cost), 'full' (the quality panel's settings), or a
// download ('png' | 'exr': the full frame in that format).
function buildScene(kind) {
  const [w, h] = frameSize();
  const preview = kind === 'preview';
  const scale = preview ? Math.min(1, PREVIEW_SIDE / Math.max(w, h)) : 1;
  const bg = state.transparent ? [0, 0, 0, 0] : [...hexToLinear(state.background), 1];
  const oud = Number($('tf-oud').value);
  const q = state.quality;
  let quality;
  if (preview) {
    quality = {
      slices: q.mode === 'explicit' ? Math.min(q.slices, PREVIEW_SLICES) : PREVIEW_SLICES,
      light_resolution: q.mode === 'explicit' ? Math.min(q.light, PREVIEW_LIGHT) : PREVIEW_LIGHT,
      precision: q.precision,
      // A large volume not on the device yet: its low-resolution copy now (issue 17).
      preview: true,
    };
  } else if (q.mode === 'explicit') {
    quality = { slices: q.slices, light_resolution: q.light, precision: q.precision };
  } else {
    quality = { max_error: q.maxError, precision: q.precision };
  }
  // Multiple scattering (issue 18), previews included: written only where it is not off.
  if (q.multiple !== 'off') quality.multiple_scattering = q.multiple;
  return {
    volume: volumeRef(),
    camera: camera.toScene(),
    ...lights.toScene(),
    transfer_function: tf.toScene(oud > 0 ? oud : 0, mieSpectral() ? undefined : extinctionColour()),
    phase: phaseDocument(),
    image: {
      width: Math.max(8, Math.round(w * scale)),
      height: Math.max(8, Math.round(h * scale)),
      format: preview ? 'jpeg' : kind === 'png' || kind === 'exr' ? kind : 'png',
      background: bg.map((x) => round(x, 5)),
      exposure: state.exposure,
    },
    quality,
    clip: clip.toScene(),
    surface: surfaceDocument(),
  };
}

// The gradient surface term (the scene's "surface"), undefined when it is off.
function surfaceDocument() {
  if (!$('surface-on').checked) return undefined;
  return {
    weight: Number($('surface-weight').value),
    gradient: Number($('surface-gradient').value),
    specular: Number($('surface-specular').value),
    shininess: Number($('surface-shininess').value),
  };
}
function surfaceChanged() {
  const gradient = Number($('surface-gradient').value), shininess = Number($('surface-shininess').value);
  if (!(gradient > 0 && gradient <= 100)) {
    showMessage('The surface gradient must be in (0, 100] (value range per voxel); back to 0.1.', { source: 'input' });
    $('surface-gradient').value = '0.1';
  }
  if (!(shininess >= 1 && shininess <= 10000)) {
    showMessage('The surface shininess must be in [1, 10000]; back to 32.', { source: 'input' });
    $('surface-shininess').value = '32';
  }
  for (const id of ['surface-weight', 'surface-gradient', 'surface-specular', 'surface-shininess'])
    $(id).disabled = !$('surface-on').checked;
  $('surface-weight-out').textContent = Number($('surface-weight').value).toFixed(2);
  $('surface-specular-out').textContent = Number($('surface-specular').value).toFixed(2);
}
for (const id of ['surface-weight', 'surface-specular']) {
  $(id).addEventListener('input', () => { surfaceChanged(); lightOrSceneChanged(true); });
  $(id).addEventListener('change', () => { surfaceChanged(); settle(); });
}
for (const id of ['surface-on', 'surface-gradient', 'surface-shininess']) {
  $(id).addEventListener('change', () => { surfaceChanged(); lightOrSceneChanged(false); });
}
surfaceChanged();

// ---- the view -----------------------------------------------------------------------------

const canvas = $('frame');
const scheduler = new FrameScheduler({
  render: (scene, options) => api.render(scene, options),
  draw: drawFrame,
  onError: (error) => {
    series.pause();  // playback stops at an error
    showMessage(describeError(error, 'The frame could not be rendered'), { source: 'render' });
  },
  onBusy: (busy) => canvas.classList.toggle('busy', busy),
});

function drawFrame(bitmap, wish, headers) {
  const [w, h] = [wish.scene.image.width, wish.scene.image.height];
  const full = wish.kind !== 'preview';
  const target = full ? [w, h] : frameSize();
  if (canvas.width !== target[0] || canvas.height !== target[1]) {
    canvas.width = target[0];
    canvas.height = target[1];
  }
  const ctx = canvas.getContext('2d');
  ctx.imageSmoothingEnabled = true;
  ctx.imageSmoothingQuality = 'high';
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  ctx.drawImage(bitmap, 0, 0, canvas.width, canvas.height);
  clipGizmo.draw();  // the image's place in the view may have changed with its size
  canvas.dataset.seq = String(wish.seq);
  canvas.dataset.kind = wish.kind;
  canvas.dataset.key = wish.key;
  const ms = headers.get('X-Penumbra-Render-Ms');
  const badge = $('frame-badge');
  badge.classList.toggle('preview', !full);
  badge.textContent = `${full ? 'full' : 'preview'} ${w}×${h}` + (ms ? ` · ${ms} ms` : '');
  showStats($('frame-stats'), headers, wish);
  series.drawn(wish);
  clearMessage('render');
}

let settleTimer = 0;
let holding = false;  // a pointer gesture is under way: the full frame waits for its end
function viewChanged(interactive) {
  clearTimeout(settleTimer);
  lights.cameraMoved();
  clipGizmo.draw();
  refreshLightPanel();
  syncViewControls();
  if (interactive) {
    requestFrame('preview');
    if (!holding) settleTimer = setTimeout(() => requestFrame('full'), SETTLE_MS);
  } else {
    requestFrame('full');
  }
}
function settle() {
  holding = false;
  clearTimeout(settleTimer);
  requestFrame('full');
}

let ready = false;  // a volume is chosen and the daemon answers: frames may be asked for
function requestFrame(kind) {
  if (!ready) return;
  const scene = buildScene(kind);
  const key = fingerprint(JSON.stringify(scene));
  canvas.dataset.wanted = key;
  canvas.dataset.wantedKind = kind;
  if (kind === 'full') $('scene-json').textContent = JSON.stringify(scene, null, 2);
  scheduler.want(scene, kind, key);
}

canvas.addEventListener('pointerdown', () => { holding = true; });
// The clip gizmo sees a press first: on one of its handles it drags that, elsewhere it orbits.
const clipGizmo = new ClipGizmo($('clip-overlay'), canvas, camera, clip, {
  onChange: (interactive) => lightOrSceneChanged(interactive),
  onSettle: () => settle(),
});
attachOrbitControls(canvas, camera, { onChange: viewChanged, onSettle: settle });

function syncViewControls() {
  $('projection').value = camera.projection;
  $('fov').value = String(camera.fov);
  $('fov-out').textContent = `${camera.fov}°`;
}
$('view-reset').addEventListener('click', () => {
  camera.reset();
  viewChanged(false);
});
$('projection').addEventListener('change', () => {
  camera.projection = $('projection').value;
  viewChanged(false);
});
$('fov').addEventListener('input', () => {
  camera.fov = Number($('fov').value);
  viewChanged(true);
});
$('fov').addEventListener('change', settle);

// ---- light --------------------------------------------------------------------------------

const gizmo = new LightGizmo($('light-gizmo'), {
  getBasis: () => camera.basis(),
  onChange: (dir, interactive) => {
    lights.moved();
    refreshLightPanel();
    lightOrSceneChanged(interactive);
  },
  onSettle: () => settle(),
});

const lights = new LightList(gizmo, {
  tabs: $('light-tabs'),
  add: $('light-add'),
  remove: $('light-remove'),
  controls: { color: $('light-color'), intensity: $('light-intensity'), ambient: $('light-ambient'),
              shadows: $('light-shadows'), type: $('light-type'), distance: $('light-distance'),
              cone: $('light-cone') },
  onChange: () => { refreshLightPanel(); lightOrSceneChanged(false); },
});

function refreshLightPanel() {
  gizmo.colorHex = $('light-color').value;
  gizmo.intensity = Number($('light-intensity').value);
  gizmo.ambient = Number($('light-ambient').value);
  lights.store();
  lights.render();
  $('light-where').textContent = describeLight(gizmo.viewVector());
  $('light-intensity-out').textContent = Number($('light-intensity').value).toFixed(2);
  $('light-ambient-out').textContent = Number($('light-ambient').value).toFixed(2);
  const type = $('light-type').value;
  for (const el of document.querySelectorAll('.light-positional')) el.hidden = type === 'directional';
  for (const el of document.querySelectorAll('.light-spot')) el.hidden = type !== 'spot';
  $('light-distance-out').textContent = Number($('light-distance').value).toFixed(2);
  $('light-cone-out').textContent = `${$('light-cone').value}°`;
}

// Any edit other than the camera: a preview while it goes on, the full frame after it.
function lightOrSceneChanged(interactive) {
  clearTimeout(settleTimer);
  if (interactive) {
    requestFrame('preview');
    settleTimer = setTimeout(() => requestFrame('full'), SETTLE_MS);
  } else {
    requestFrame('full');
  }
}

// Range inputs: 'input' while dragging (preview), 'change' when let go (full frame).
function liveInput(id, apply) {
  const el = $(id);
  el.addEventListener('input', () => { apply(); lightOrSceneChanged(true); });
  el.addEventListener('change', () => { apply(); settle(); });
}
liveInput('light-intensity', refreshLightPanel);
liveInput('light-ambient', refreshLightPanel);
liveInput('light-distance', refreshLightPanel);
liveInput('light-cone', refreshLightPanel);
$('light-type').addEventListener('change', () => { refreshLightPanel(); settle(); });
$('light-color').addEventListener('input', () => { refreshLightPanel(); lightOrSceneChanged(true); });
$('light-color').addEventListener('change', () => { refreshLightPanel(); settle(); });
$('light-flip').addEventListener('click', () => gizmo.flip());
$('light-shadows').addEventListener('change', () => { refreshLightPanel(); settle(); });
$('light-follow').addEventListener('change', () => lights.follow($('light-follow').checked));

// ---- transfer function --------------------------------------------------------------------

const tf = new TransferFunctionEditor($('tf-canvas'), {
  onChange: (interactive) => {
    tfChanged();
    lightOrSceneChanged(interactive);
  },
  onSelect: showPoint,
});

for (const name of Object.keys(PRESETS)) $('tf-preset').add(new Option(name, name));
$('tf-preset').value = 'white cloud';
// The opacity axis: the smallest that shows every point of a preset, with room to drag up.
function fitOpacityAxis() {
  const top = Math.max(...tf.points.map((p) => p.opacity));
  const options = [...$('tf-ymax').options].map((o) => Number(o.value)).sort((a, b) => a - b);
  tf.yMax = options.find((v) => v >= Math.min(1, top * 1.5) - 1e-9) || 1;
  $('tf-ymax').value = String(tf.yMax);
  tf.draw();
}
$('tf-preset').addEventListener('change', () => {
  tf.applyPreset($('tf-preset').value);
  fitOpacityAxis();
  tfChanged();
  lightOrSceneChanged(false);
});
$('tf-log').addEventListener('change', () => {
  tf.logScale = $('tf-log').checked;
  tf.draw();
});
$('tf-ymax').addEventListener('change', () => {
  tf.yMax = Number($('tf-ymax').value);
  tf.draw();
});
$('tf-oud').addEventListener('change', () => {
  const v = $('tf-oud').value;
  if (v !== '' && !(Number(v) > 0 && Number(v) <= 1000)) {
    showMessage('The opacity unit distance must be a number of world units in (0, 1000]; empty means one voxel.', { source: 'input' });
    $('tf-oud').value = '';
  }
  lightOrSceneChanged(false);
});

// Chromatic attenuation: the medium's extinction per channel (the scene's
// transfer_function.extinction_color), undefined for a grey one; the droplets' own instead
// where a computed Mie table's spectral extinction is chosen (the daemon takes one or the other).
const EXTINCTION_IDS = ['tf-ext-r', 'tf-ext-g', 'tf-ext-b'];
function extinctionColour() {
  const k = EXTINCTION_IDS.map((id) => Number($(id).value));
  return k.every((x) => x === 1) ? undefined : k;
}
function mieSpectral() {
  return $('phase-model').value === 'mie' && !($('mie-source').value || '').startsWith('table:') &&
    $('mie-extinction').value === 'spectral';
}
function extinctionChanged() {
  const k = EXTINCTION_IDS.map((id) => Number($(id).value));
  const ok = k.every((x) => x >= 0.001 && x <= 1000) && Math.max(...k) <= 64 * Math.min(...k);
  if (!ok) {
    showMessage('Each channel\'s extinction must be in [0.001, 1000], the largest at most 64 times the smallest; back to grey (1, 1, 1).', { source: 'input' });
    for (const id of EXTINCTION_IDS) $(id).value = '1';
  }
  showExtinction();
  lightOrSceneChanged(false);
}
function showExtinction() {
  const spectral = mieSpectral();
  for (const id of EXTINCTION_IDS) $(id).disabled = spectral;
  const table = ($('mie-source').value || '').startsWith('table:');
  $('mie-extinction').disabled = table;
  $('tf-ext-out').textContent = spectral ? 'the droplets\' own' : extinctionColour() ? 'chromatic' : 'grey';
}
for (const id of EXTINCTION_IDS) $(id).addEventListener('change', extinctionChanged);

function showPoint(p) {
  $('tf-point').disabled = !p;
  if (!p) {
    $('pt-value').value = '';
    $('pt-opacity-out').textContent = '';
    $('pt-g-out').textContent = '';
    $('pt-albedo-out').textContent = '';
    return;
  }
  $('pt-value').value = String(Number(p.value.toPrecision(5)));
  $('pt-color').value = p.hex;
  $('pt-opacity').value = String(p.opacity);
  $('pt-opacity-out').textContent = Number(p.opacity).toFixed(3);
  $('pt-g').value = String(p.g);
  $('pt-g-out').textContent = Number(p.g).toFixed(2);
  const albedo = p.albedo === undefined ? 1 : p.albedo;
  $('pt-albedo').value = String(albedo);
  $('pt-albedo-out').textContent = Number(albedo).toFixed(3);
}
$('pt-value').addEventListener('change', () => {
  const v = Number($('pt-value').value);
  if (Number.isFinite(v)) tf.updateSelected({ value: v }, false);
  showPoint(tf.points[tf.selected]);
});
$('pt-color').addEventListener('input', () => tf.updateSelected({ hex: $('pt-color').value }, true));
$('pt-color').addEventListener('change', () => tf.updateSelected({ hex: $('pt-color').value }, false));
for (const [id, field, digits] of [['pt-opacity', 'opacity', 3], ['pt-g', 'g', 2], ['pt-albedo', 'albedo', 3]]) {
  $(id).addEventListener('input', () => {
    tf.updateSelected({ [field]: Number($(id).value) }, true);
    $(id + '-out').textContent = Number($(id).value).toFixed(digits);
  });
  $(id).addEventListener('change', () => tf.updateSelected({ [field]: Number($(id).value) }, false));
}
$('pt-delete').addEventListener('click', () => tf.removeSelected());

function tfChanged() {
  // Per-point g feeds the phase plot when the g source is the transfer function.
  if ($('phase-gsource').value !== 'constant') phaseChanged(false);
}

// ---- phase --------------------------------------------------------------------------------

const plot = new PhasePlot($('phase-plot'), {
  fetchCurve: (phase) => api.json('POST', '/v1/phase', { phase, samples: 361 }),
  onError: (error) => showMessage(describeError(error, 'The phase function could not be plotted'), { source: 'phase' }),
  onCurve: (curve, key) => {
    $('phase-plot').dataset.key = key;
    clearMessage('phase');
  },
});

// The phase of the plot: where g varies per sample, a representative g with a note saying so.
function plotPhase() {
  const doc = phaseDocument();
  let note = '';
  if (doc.model !== 'isotropic' && doc.g_source === 'transfer_function') {
    doc.g = round(clamp(tf.meanG(), -0.99, 0.99), 3);
    note = `g varies with the transfer function; drawn at its opacity-weighted mean g = ${doc.g}`;
  } else if (doc.model !== 'isotropic' && doc.g_source === 'one_minus_alpha') {
    const alphas = tf.points.filter((p) => p.opacity > 0).map((p) => p.opacity);
    const mean = alphas.length ? alphas.reduce((a, b) => a + b, 0) / alphas.length : 0;
    doc.g = round(clamp(1 - mean, -0.99, 0.99), 3);
    note = `g = 1 − alpha per sample; drawn at the points' mean alpha (g = ${doc.g})`;
  }
  doc.g_source = 'constant';
  $('plot-note').textContent = note;
  return doc;
}

function phaseChanged(interactive) {
  const model = $('phase-model').value;
  $('mie-controls').hidden = model !== 'mie';
  $('phase-g-out').textContent = Number($('phase-g').value).toFixed(2);
  $('mie-hg-weight-out').textContent = Number($('mie-hg-weight').value).toFixed(2);
  showExtinction();
  $('pt-g-note').hidden = $('phase-gsource').value === 'transfer_function';
  if (ready) plot.update(plotPhase());
  return interactive;
}
for (const id of ['phase-g', 'mie-hg-weight']) {
  $(id).addEventListener('input', () => { phaseChanged(true); lightOrSceneChanged(true); });
  $(id).addEventListener('change', () => { phaseChanged(false); settle(); });
}
for (const id of ['phase-model', 'phase-norm', 'phase-gsource', 'mie-source', 'mie-extinction']) {
  $(id).addEventListener('change', () => { phaseChanged(false); lightOrSceneChanged(false); });
}
$('plot-log').addEventListener('change', () => {
  plot.log = $('plot-log').checked;
  plot.draw();
});

const meanOf = (x) => (Array.isArray(x) ? x.reduce((a, b) => a + b, 0) / (x.length || 1) : Number(x) || 0);

function fillMieSources(select) {
  const current = $('mie-source').value;
  const s = $('mie-source');
  s.replaceChildren();
  const presets = document.createElement('optgroup');
  presets.label = 'presets';
  for (const p of ['fog', 'glory', 'rainbow']) presets.append(new Option(p, 'preset:' + p));
  s.append(presets);
  if (state.phaseTables.length) {
    const tables = document.createElement('optgroup');
    tables.label = 'uploaded tables';
    for (const t of state.phaseTables)
      tables.append(new Option(`${t.id.slice(0, 10)}… (${t.kind}, g ${meanOf(t.g).toFixed(2)})`, 'table:' + t.id));
    s.append(tables);
  }
  s.value = select || current || 'preset:fog';
  if (!s.value) s.value = 'preset:fog';
}

async function loadPhaseTables(select) {
  try {
    state.phaseTables = await api.get('/v1/phase-tables');
  } catch (e) {
    state.phaseTables = [];
    if (!(e instanceof ApiError && e.code === 'unauthorized')) throw e;
  }
  fillMieSources(select);
}

$('mie-file').addEventListener('change', async () => {
  const file = $('mie-file').files[0];
  $('mie-file').value = '';
  if (!file) return;
  try {
    const response = await api.request('POST', '/v1/phase-tables', { body: file, contentType: 'text/plain' });
    const table = await response.json();
    await loadPhaseTables('table:' + table.id);
    $('phase-model').value = 'mie';
    const channels = Array.isArray(table.channels) ? table.channels.length : table.channels;
    showMessage(`Phase table ${file.name} stored (${channels} channels, resampled with at most ` +
      `${(100 * table.resampling.max_rel_error).toFixed(2)}% error).`, { kind: 'info', source: 'upload' });
    phaseChanged(false);
    lightOrSceneChanged(false);
  } catch (e) {
    showMessage(describeError(e, `The phase table ${file.name} was not accepted`), { source: 'upload' });
  }
});

// ---- quality and image --------------------------------------------------------------------

function qualityChanged(interactive) {
  const q = state.quality;
  q.mode = document.querySelector('input[name="q-mode"]:checked').value;
  q.maxError = round(Math.pow(10, Number($('q-error').value)), 4);
  q.slices = clamp(Math.round(Number($('q-slices').value) || 128), 1, 4096);
  q.light = clamp(Math.round(Number($('q-light').value) || 128), 1, 2048);
  q.precision = $('q-precision').value;
  q.multiple = $('q-multiple').value;
  state.size = $('q-size').value;
  state.exposure = round(Math.pow(2, Number($('q-exposure').value)), 4);
  state.background = $('q-bg').value;
  state.transparent = $('q-bg-clear').checked;
  $('stage').classList.toggle('transparent', state.transparent);
  // Around the frame (when its aspect is not the view's), the frame's own background.
  $('stage').style.backgroundColor = state.transparent ? '' : state.background;
  $('q-error-out').textContent = String(q.maxError);
  $('q-exposure-out').textContent = `${Number($('q-exposure').value) >= 0 ? '+' : ''}${Number($('q-exposure').value).toFixed(1)} EV`;
  $('q-error-row').hidden = q.mode !== 'error';
  $('q-explicit-row').hidden = q.mode !== 'explicit';
  lightOrSceneChanged(interactive);
}
for (const id of ['q-error', 'q-exposure']) {
  $(id).addEventListener('input', () => qualityChanged(true));
  $(id).addEventListener('change', () => { qualityChanged(false); settle(); });
}
for (const id of ['q-slices', 'q-light', 'q-precision', 'q-multiple', 'q-size', 'q-bg', 'q-bg-clear'])
  $(id).addEventListener('change', () => qualityChanged(false));
for (const radio of document.querySelectorAll('input[name="q-mode"]'))
  radio.addEventListener('change', () => qualityChanged(false));

// A panel opened again redraws its canvases at their size now.
for (const panel of document.querySelectorAll('details.panel')) {
  panel.addEventListener('toggle', () => {
    if (!panel.open) return;
    tf.draw();
    plot.draw();
    gizmo.draw();
  });
}
window.addEventListener('resize', debounce(() => {
  tf.draw();
  plot.draw();
  clipGizmo.draw();
  if (state.size === 'fit') requestFrame('full');
}, 250));

// ---- volumes ------------------------------------------------------------------------------

function describeVolume(v) {
  return `${v.dims.join('×')} ${v.dtype}`;
}

function fillVolumes(selectKey) {
  const s = $('volume-select');
  s.replaceChildren();
  if (state.volumes.length) {
    const stored = document.createElement('optgroup');
    stored.label = 'stored volumes';
    for (const v of state.volumes) stored.append(new Option(`${describeVolume(v)} · ${v.id.slice(0, 8)}`, 'id:' + v.id));
    s.append(stored);
  }
  const builtins = document.createElement('optgroup');
  builtins.label = 'builtin';
  for (const [name, size] of BUILTINS) builtins.append(new Option(`${name} ${size}³`, `builtin:${name}:${size}`));
  s.append(builtins);
  series.addOption(s, state.volumes);
  s.value = selectKey;
  if (s.value !== selectKey) s.selectedIndex = 0;
}

async function loadVolumes(selectKey) {
  state.volumes = await api.get('/v1/volumes');
  const wanted = selectKey || series.fromParams(params) || (params.get('volume') ? 'id:' + params.get('volume') : '') ||
    (state.volume && state.volume.key) || (state.volumes.length ? 'id:' + state.volumes[0].id : 'builtin:cloud:64');
  fillVolumes(wanted);
  await selectVolume($('volume-select').value);
}

async function selectVolume(key) {
  const oldRange = tf.range.slice();
  if (key.startsWith('series:')) {
    const { info, range, text } = await series.frames(state.volumes);
    state.volume = { key, ref: series.toScene(), info, series: true };
    tf.setVolume(range, info.histogram);
    $('volume-info').textContent = text;
  } else if (key.startsWith('id:')) {
    const id = key.slice(3);
    const info = await api.get('/v1/volumes/' + encodeURIComponent(id));
    state.volume = { key, ref: { id }, info };
    tf.setVolume(info.range, info.histogram);
    $('volume-info').textContent = `${describeVolume(info)}, values ${round(info.range[0], 4)} to ` +
      `${round(info.range[1], 4)}, spacing ${info.spacing.map((x) => round(x, 3)).join(' × ')}`;
  } else {
    const [, name, size] = key.split(':');
    state.volume = { key, ref: { builtin: name, size: Number(size) }, info: null };
    tf.setVolume(name === 'box' ? [1, 1] : [0, 1], null);
    $('volume-info').textContent = name === 'box' ? 'a constant 1 filling the box' : 'values 0 to 1, made on the daemon';
  }
  tf.rescale(oldRange);
  tf.select(-1);  // the point editor showed values of the old range
  labels.setVolume(state.volume, state.volumes);
  series.setVolume(state.volume, state.volumes);
  ready = true;
  lightOrSceneChanged(false);
}

$('volume-select').addEventListener('change', () => {
  selectVolume($('volume-select').value).catch((e) =>
    showMessage(describeError(e, 'The volume could not be opened'), { source: 'volume' }));
});

// The stored volume shown, with its metadata ({key, id, info}), or null (a builtin, a time
// series). selectVolume keeps GET /v1/volumes/{id}'s answer (its histogram says so) as info; the
// list's entries lack patient geometry, so anything else is asked for again.
async function shownVolume() {
  const v = state.volume;
  if (!v || v.series || !v.ref || !v.ref.id) return null;
  const info = v.info && v.info.histogram ? v.info : await api.get('/v1/volumes/' + encodeURIComponent(v.ref.id));
  return { key: v.key, id: v.ref.id, info };
}

// A label map stored on the grid of the volume `key` (a DICOM SEG uploaded onto it): listed
// with the stored volumes, the volume left shown, and the map chosen in the labels panel while
// that volume is still the one shown.
async function storedLabels(id, key) {
  state.volumes = await api.get('/v1/volumes');
  fillVolumes(state.volume.key);
  labels.setVolume(state.volume, state.volumes);
  series.setVolume(state.volume, state.volumes);
  if (state.volume.key === key) await labels.chooseMap(id);
}

// Uploads (upload.js): a file chosen or dropped on the view; the stored volume is selected.
new VolumeUpload($, api, {
  showMessage,
  clearMessage,
  stored: (id) => loadVolumes('id:' + id),
  storedSeries: (ids) => series.open(ids, 0),
  storedLabels,
  shownVolume,
});

// ---- save and copy ------------------------------------------------------------------------

async function saveFrame(format) {
  const scene = buildScene(format);
  showMessage(`Rendering a ${scene.image.width}×${scene.image.height} ${format.toUpperCase()}…`, { kind: 'info', source: 'save' });
  try {
    const { blob } = await api.render(scene);
    const url = URL.createObjectURL(blob);
    const a = document.createElement('a');
    a.href = url;
    a.download = `penumbra-${new Date().toISOString().replace(/[:.]/g, '-').slice(0, 19)}.${format}`;
    document.body.append(a);
    a.click();
    a.remove();
    setTimeout(() => URL.revokeObjectURL(url), 10000);
    showMessage(`Saved ${a.download} (${mib(blob.size)}).`, { kind: 'info', source: 'save' });
  } catch (e) {
    showMessage(describeError(e, `The ${format.toUpperCase()} frame could not be rendered`), { source: 'save' });
  }
}
$('save-png').addEventListener('click', () => saveFrame('png'));
$('save-exr').addEventListener('click', () => saveFrame('exr'));

$('copy-scene').addEventListener('click', async () => {
  const text = JSON.stringify(buildScene('full'), null, 2);
  $('scene-json').textContent = text;
  try {
    await navigator.clipboard.writeText(text);
    showMessage('The scene document is on the clipboard (POST it to /v1/render, or give it to `penumbra render`).',
                { kind: 'info', source: 'copy' });
  } catch {
    // No clipboard access (an insecure origin, or permission refused): show it to copy by hand.
    document.querySelector('.scene-json').open = true;
    getSelection().selectAllChildren($('scene-json'));
    showMessage('The clipboard is not available here; the scene document is shown below, selected.',
                { kind: 'info', source: 'copy' });
  }
});

// ---- token and start ----------------------------------------------------------------------

function setConnection(text, bad = false) {
  $('connection').textContent = text;
  $('connection').classList.toggle('bad', bad);
}

async function connect() {
  try {
    await loadVolumes();
    await loadPhaseTables();
    let device = '';
    try {
      device = (await api.get('/v1/device')).device || '';
    } catch {
      device = '';
    }
    setConnection(device ? `connected · ${device}` : 'connected');
    clearMessage('connect');
    phaseChanged(false);
  } catch (e) {
    setConnection(e.code === 'unauthorized' ? 'token needed' : 'not connected', true);
    showMessage(describeError(e, 'Cannot start'), { source: 'connect' });
    if (e.code === 'unauthorized') $('token').focus();
  }
}

// ?token= is taken once, kept for this tab only, and removed from the address bar.
const urlToken = params.get('token');
if (urlToken !== null) {
  sessionStorage.setItem('penumbra-token', urlToken);
  params.delete('token');
  const rest = params.toString();
  history.replaceState(null, '', location.pathname + (rest ? '?' + rest : '') + location.hash);
}
api.token = sessionStorage.getItem('penumbra-token') || '';
$('token').value = api.token;
$('token-form').addEventListener('submit', (e) => e.preventDefault());
$('token').addEventListener('change', () => {
  api.token = $('token').value.trim();
  sessionStorage.setItem('penumbra-token', api.token);
  connect();
});

if (['fit', '256', '512', '1024'].includes(params.get('size'))) $('q-size').value = params.get('size');
state.size = $('q-size').value;
fitOpacityAxis();
showPoint(null);
fillMieSources();
qualityChanged(false);  // sets the outputs; the first frame waits for the volume below
phaseChanged(false);
refreshLightPanel();
syncViewControls();
connect();

// For tests and the console: the page's parts (read-only use).
window.penumbra = { api, camera, clip, clipGizmo, scheduler, tf, gizmo, lights, labels, series, plot, state, buildScene };
