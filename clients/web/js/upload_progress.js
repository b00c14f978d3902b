// What a named upload (POST /v1/volumes?upload=<name>) is doing on the daemon's side, asked
// with GET /v1/volumes/<name> while the upload's own request is outstanding: the body being
// received, its z-slices decoded into the store, the volume finished (histogram, fsync,
// rename), volume after volume for ?volume=all. upload.js shows it next to the bytes sent.

const POLL_MS = 250;
let uploads = 0;
// Per page: a random base36 part (never 64 hex digits, a volume id's form: the name starts
// with "web-"), and a counter after it.
const pageTag = (() => {
  const bytes = new Uint8Array(6);
  if (globalThis.crypto && crypto.getRandomValues) crypto.getRandomValues(bytes);
  else for (let i = 0; i < bytes.length; i++) bytes[i] = Math.floor(Math.random() * 256);
  return [...bytes].map((b) => b.toString(36).padStart(2, '0')).join('');
})();

// A name for the next upload from this page: web-<random>-<n> (of A-Z a-z 0-9 . _ -, at most
// 64 characters, as the daemon asks).
export function uploadName() {
  return `web-${pageTag}-${(++uploads).toString(36)}`;
}

// `query` ('' or '?a=b&...') with key=value added.
export function withParam(query, key, value) {
  return `${query}${query ? '&' : '?'}${encodeURIComponent(key)}=${encodeURIComponent(value)}`;
}

// Polls GET /v1/volumes/<name> every POLL_MS, one request at a time, calling onProgress(p)
// with each answer, until the returned stop() is called or the upload is stored or failed.
// Any failure of a poll is ignored: a 404 before the daemon has read the upload's headers is
// expected, and the upload's own answer says what went wrong.
export function watchUpload(api, name, onProgress, { intervalMs = POLL_MS } = {}) {
  const path = '/v1/volumes/' + encodeURIComponent(name);
  let stopped = false;
  let timer = 0;
  const stop = () => {
    stopped = true;
    clearTimeout(timer);
    timer = 0;
  };
  const poll = async () => {
    timer = 0;
    let progress = null;
    try {
      progress = await api.get(path);
    } catch {
      progress = null;
    }
    if (stopped) return;
    if (progress && typeof progress === 'object' && progress.upload === name) {
      try {
        onProgress(progress);
      } catch (e) {
        stop();
        throw e;
      }
      if (progress.state === 'stored' || progress.state === 'failed') return stop();
    }
    timer = setTimeout(poll, intervalMs);
  };
  timer = setTimeout(poll, intervalMs);
  return stop;
}

// What the page says of a progress answer: { text, fraction } (fraction in [0, 1], of the
// whole upload's decoding where `volumes` volumes are stored), or null where the answer adds
// nothing to the bytes sent (receiving) or the upload's own answer is about to say it
// (stored, failed).
export function describeProgress(p, { all = false, volumes = 1 } = {}) {
  let text, part;
  if (p.state === 'decoding') {
    const slices = Number(p.slices) || 0, written = Math.min(Number(p.slices_written) || 0, slices);
    text = slices > 0 ? `decoding ${written} / ${slices} slices` : 'decoding';
    part = slices > 0 ? written / slices : 0;
  } else if (p.state === 'finishing') {
    text = 'finishing';
    part = 1;
  } else {
    return null;
  }
  if (!all) return { text, fraction: part };
  // The volume under way: the next after those stored (held at the last one known, as it is
  // finished after being counted stored).
  const done = Array.isArray(p.ids) ? p.ids.length : 0;
  const known = volumes > 1;
  const index = known ? Math.min(done + 1, volumes) : done + 1;
  return {
    text: `volume ${index}${known ? ` of ${volumes}` : ''}: ${text}`,
    fraction: known ? Math.min(1, (index - 1 + part) / volumes) : part,
  };
}
