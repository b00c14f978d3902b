// Volume uploads from the page: a file chosen in the drop zone or dropped onto the view goes to
// POST /v1/volumes (with the raw-volume fields where the user gave them), its progress shown
// while it is sent and read; once stored, `stored(id)` selects it, and what the daemon made of
// it (format, dims, a box-average) is said in a message. A 4-D NIfTI (its header read here,
// gzipped or not) goes with ?volume=all where the time-series box is ticked: every volume is
// stored and `storedSeries(ids)` opens them as a time series. Each upload is named
// (?upload=web-...): while its request is outstanding the daemon is asked how far it has got
// (upload_progress.js), and the status says it (decoding 120 / 512 slices, finishing).
import { describeError } from './api.js';
import { niftiVolumes } from './series.js';
import { describeProgress, uploadName, watchUpload, withParam } from './upload_progress.js';
import { mib } from './util.js';

export class VolumeUpload {
  // $: the page's element lookup; api: its Api; on: { showMessage, clearMessage, stored, storedSeries }.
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
      const volumes = !raw && $('upload-series').checked ? await niftiVolumes(file) : 0;
      const all = volumes > 1;
      const query = withParam(all ? '?volume=all' : raw, 'upload', name);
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
