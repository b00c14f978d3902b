// Volume uploads from the page: a file chosen in the drop zone or dropped onto the view goes to
// POST /v1/volumes (with the raw-volume fields where the user gave them), its progress shown
// while it is sent and read; once stored, `stored(id)` selects it, and what the daemon made of
// it (format, dims, a box-average) is said in a message. A 4-D NIfTI (its header read here,
// gzipped or not) goes with ?volume=all where the time-series box is ticked: every volume is
// stored and `storedSeries(ids)` opens them as a time series. Each upload is named
// (?upload=web-...): while its request is outstanding the daemon is asked how far it has got
// (upload_progress.js), and the status says it (decoding 120 / 512 slices, finishing).
// A DICOM SEG (a segmentation drawn on a CT or MR series) goes with ?grid=<the shown volume>
// where that volume has patient geometry: the daemon places it on that volume's voxels, and
// `storedLabels(id, key)` makes it the shown volume's label map instead of a volume of its own.
import { describeError } from './api.js';
import { niftiVolumes } from './series.js';
import { describeProgress, uploadName, watchUpload, withParam } from './upload_progress.js';
import { mib } from './util.js';

// The SOP class UID of DICOM Segmentation Storage, not followed by more of a longer UID.
const SEG_UID = /1\.2\.840\.10008\.5\.1\.4\.1\.1\.66\.4(?![0-9.])/;
const SEG_HEAD = 4096;  // the file meta (with the SOP class) lies well inside this

// Whether the file is a DICOM SEG: "DICM" at 128 (a DICOM part-10 file) and the SEG's SOP
// class UID in its first bytes (the file meta's media storage SOP class: ASCII whatever the
// transfer syntax, as the file meta is always explicit little-endian).
export async function isDicomSeg(file) {
  try {
    const head = new Uint8Array(await file.slice(0, SEG_HEAD).arrayBuffer());
    if (head.length < 132 || String.fromCharCode(...head.subarray(128, 132)) !== 'DICM') return false;
    return SEG_UID.test(String.fromCharCode(...head));
  } catch {
    return false;
  }
}

export class VolumeUpload {
  // $: the page's element lookup; api: its Api; on: { showMessage, clearMessage, stored,
  // storedSeries, storedLabels, shownVolume } (shownVolume(): the stored volume shown, as
  // {key, id, info} with its metadata, or null for a builtin or a time series).
  constructor($, api, on) {
    this.$ = $;
    this.api = api;
    this.on = on;
    $('volume-file').addEventListener('change', () => {
      const file = $('volume-file').files[0];
      $('volume-file').value = '';
      if (file) this.upload(file);
    });
    $('dropzone').addEventListener('keydown', (e) => {
      if (e.key === 'Enter' || e.key === ' ') {
        e.preventDefault();
        $('volume-file').click();
      }
    });
    // Drag and drop onto the view or the drop zone.
    for (const target of [$('stage'), $('dropzone')]) {
      target.addEventListener('dragover', (e) => {
        if (!e.dataTransfer || ![...e.dataTransfer.types].includes('Files')) return;
        e.preventDefault();
        target.classList.add('dragover');
        if (target === $('stage')) $('drop-hint').hidden = false;
      });
      target.addEventListener('dragleave', () => {
        target.classList.remove('dragover');
        $('drop-hint').hidden = true;
      });
      target.addEventListener('drop', (e) => {
        e.preventDefault();
        target.classList.remove('dragover');
        $('drop-hint').hidden = true;
        const file = e.dataTransfer && e.dataTransfer.files[0];
        if (file) this.upload(file);
      });
    }
  }

  // The raw-volume fields as the upload's query ('' when none is given: the daemon detects
  // the format from the content).
  rawQuery() {
    const $ = this.$;
    const dims = $('raw-dims').value.trim(), dtype = $('raw-dtype').value;
    if (!dtype && !dims) return '';
    const q = new URLSearchParams();
    if (dims) q.set('dims', dims.replace(/\s+/g, ''));
    if (dtype) q.set('dtype', dtype);
    const spacing = $('raw-spacing').value.trim();
    if (spacing) q.set('spacing', spacing.replace(/\s+/g, ''));
    return '?' + q.toString();
  }

  // Sends the file under a name of its own and, while the daemon answers, follows what it does
  // with it (upload_progress.js): the bytes sent, then the slices decoded, then finishing.
  async upload(file) {
    const { $, on } = this;
    const name = uploadName();
    this.current = name;
    $('upload').hidden = false;
    $('upload').dataset.name = name;
    $('upload-progress').value = 0;
    $('upload-text').textContent = `${file.name}: starting`;
    on.clearMessage('upload');
    // What the status says, while this is the page's latest upload: the bytes sent until the
    // daemon reports a later phase, then that phase.
    let daemonPhase = false;
    const show = (fraction, text) => {
      if (this.current !== name) return;
      $('upload-progress').value = fraction;
      const line = `${file.name}: ${text}`;
      if ($('upload-text').textContent !== line) $('upload-text').textContent = line;
    };
    let stopWatch = () => {};
    const unwatch = () => {
      stopWatch();
      if (this.current === name) $('upload').dataset.watching = 'false';
    };
    try {
      const raw = this.rawQuery();
      // A SEG goes onto the shown volume's grid where it has one (patient geometry: a DICOM
      // series); else on its own grid, which need not match the shown volume's dims.
      const seg = !raw && await isDicomSeg(file);
      const shown = seg ? await on.shownVolume() : null;
      const grid = shown && shown.info && shown.info.patient ? shown : null;
      const volumes = !raw && !seg && $('upload-series').checked ? await niftiVolumes(file) : 0;
      const all = volumes > 1;
      let query = withParam(all ? '?volume=all' : raw, 'upload', name);
      if (grid) query = withParam(query, 'grid', grid.id);
      stopWatch = watchUpload(this.api, name, (progress) => {
        const said = describeProgress(progress, { all, volumes });
        if (!said) return;
        daemonPhase = true;
        show(said.fraction, said.text);
      });
      $('upload').dataset.watching = 'true';
      const answer = await this.api.upload('/v1/volumes' + query, file, (loaded, total) => {
        if (daemonPhase) return;
        const sent = loaded >= total;
        show(total ? loaded / total : 0, sent ? `${mib(total)} sent, the daemon is reading it`
          : `sending ${Math.floor(100 * (total ? loaded / total : 0))}% (${mib(loaded)} of ${mib(total)})`);
      });
      unwatch();
      $('upload-progress').value = 1;
      $('upload-text').textContent = `${file.name}: stored`;
      if (Array.isArray(answer.series)) {
        const v = answer.volumes[0];
        on.showMessage(`Uploaded ${file.name}: ${answer.format}, a time series of ${answer.series.length} volumes of ` +
                       `${v.dims.join('×')} ${v.dtype}.`, { kind: 'info', source: 'upload' });
        await on.storedSeries(answer.series);
        return;
      }
      if (answer.format === 'dicom-seg') {
        const n = Array.isArray(answer.segments) ? answer.segments.length : 0;
        const segments = `a DICOM SEG of ${n} segment${n === 1 ? '' : 's'}`;
        if (grid) {
          on.showMessage(`Uploaded ${file.name}: ${segments}, placed on the volume's grid as its label map.`,
                         { kind: 'info', source: 'upload' });
          await on.storedLabels(answer.id, grid.key);
          return;
        }
        on.showMessage(`Uploaded ${file.name}: ${segments}, ${answer.dims.join('×')} ${answer.dtype}, loaded on ` +
                       'its own grid: the volume shown has no DICOM patient geometry to place it on, so it may ' +
                       'not match the dims of the volume it was drawn on (upload that series and show it first).',
                       { kind: 'info', source: 'upload' });
        await on.stored(answer.id);
        return;
      }
      const shrunk = answer.downsample && answer.downsample.some((f) => f > 1)
        ? `, box-averaged by ${answer.downsample.join('×')} from ${answer.source_dims.join('×')}` : '';
      on.showMessage(`Uploaded ${file.name}: ${answer.format} ${answer.dims.join('×')} ${answer.dtype}${shrunk}.`,
                     { kind: 'info', source: 'upload' });
      await on.stored(answer.id);
    } catch (e) {
      $('upload-text').textContent = `${file.name}: refused`;
      on.showMessage(describeError(e, `The upload of ${file.name} failed`), { source: 'upload' });
    } finally {
      unwatch();
    }
  }
}
