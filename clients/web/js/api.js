// The daemon's HTTP API as the page uses it: JSON requests, frames, uploads with progress, and
// errors turned into plain words. Every request carries the token (Authorization: Bearer) when
// one is set; the page itself loads without one.

// An error the daemon answered ({"error": {"code", "message", "field"}}) or a failure to reach it.
export class ApiError extends Error {
  constructor(status, code, message, field = null) {
    super(message);
    this.name = 'ApiError';
    this.status = status;
    this.code = code;
    this.field = field;
  }
}

// Reads the daemon's error body; anything else (a proxy's HTML page, an empty body) becomes an
// error that still says what the status was.
async function errorFrom(response) {
  let body = null;
  try {
    body = await response.json();
  } catch {
    body = null;
  }
  const e = body && typeof body === 'object' ? body.error : null;
  if (e && typeof e.message === 'string')
    return new ApiError(response.status, String(e.code || 'error'), e.message, e.field ?? null);
  return new ApiError(response.status, 'http_' + response.status,
                      `the daemon answered ${response.status} ${response.statusText || ''}`.trim());
}

function networkError(cause) {
  const e = new ApiError(0, 'network', 'the daemon could not be reached (is penumbrad running?)');
  e.cause = cause;
  return e;
}

// The sentence shown to a person for an error, with what to do about it where that is known.
export function describeError(error, doing = '') {
  const lead = doing ? doing + ': ' : '';
  if (!(error instanceof ApiError)) return lead + String(error && error.message ? error.message : error);
  let text = error.message;
  if (text && !/[.!?)]$/.test(text)) text += '.';
  if (error.field) text += ` (field: ${error.field})`;
  switch (error.code) {
    case 'unauthorized':
      return lead + 'the daemon needs an access token. Enter the token it was started with ' +
             '(--token) in the Token field at the top.';
    case 'forbidden':
      return lead + 'the token was not accepted: ' + text;
    case 'network':
      return lead + text;
    case 'queue_full':
    case 'deadline_exceeded':
    case 'shutting_down':
    case 'device_unavailable':
      return lead + text + ' The daemon is busy; the frame is asked for again shortly.';
    case 'body_too_large':
      return lead + 'the file is larger than the daemon accepts (--max-body-mib).';
    default:
      return lead + text;
  }
}

export class Api {
  constructor(base = '') {
    this.base = base;
    this.token = '';
  }

  headers(extra = {}) {
    const h = { ...extra };
    if (this.token) h.Authorization = 'Bearer ' + this.token;
    return h;
  }

  async request(method, path, { body, contentType, signal, headers } = {}) {
    let response;
    const h = this.headers(headers || {});
    if (contentType) h['Content-Type'] = contentType;
    try {
      response = await fetch(this.base + path, { method, headers: h, body, signal, cache: 'no-store' });
    } catch (cause) {
      if (cause && cause.name === 'AbortError') throw cause;
      throw networkError(cause);
    }
    if (!response.ok) throw await errorFrom(response);
    return response;
  }

  async json(method, path, value, options = {}) {
    const body = value === undefined ? undefined : JSON.stringify(value);
    const response = await this.request(method, path, {
      ...options, body, contentType: body === undefined ? undefined : 'application/json',
    });
    return response.json();
  }

  get(path, options) { return this.json('GET', path, undefined, options); }

  // POST /v1/render: the frame's bytes and the headers that say what it modelled and cost.
  async render(scene, { signal, deadlineMs } = {}) {
    const headers = {};
    if (deadlineMs) headers['X-Penumbra-Deadline-Ms'] = String(Math.round(deadlineMs));
    const response = await this.request('POST', '/v1/render', {
      body: JSON.stringify(scene), contentType: 'application/json', signal, headers,
    });
    const blob = await response.blob();
    return { blob, headers: response.headers };
  }

  // Uploads a file body with progress (fetch has no upload progress; XMLHttpRequest does).
  // onProgress(loaded, total) while the bytes go out; resolves to the answer's JSON.
  upload(path, file, onProgress) {
    return new Promise((resolve, reject) => {
      const xhr = new XMLHttpRequest();
      xhr.open('POST', this.base + path);
      xhr.responseType = 'text';
      xhr.setRequestHeader('Content-Type', 'application/octet-stream');
      if (this.token) xhr.setRequestHeader('Authorization', 'Bearer ' + this.token);
      xhr.upload.onprogress = (e) => onProgress && onProgress(e.loaded, e.lengthComputable ? e.total : file.size);
      xhr.onerror = () => reject(networkError(null));
      xhr.onabort = () => reject(new ApiError(0, 'aborted', 'the upload was cancelled'));
      xhr.onload = () => {
        let body = null;
        try {
          body = JSON.parse(xhr.responseText);
        } catch {
          body = null;
        }
        if (xhr.status >= 200 && xhr.status < 300 && body) return resolve(body);
        const e = body && body.error;
        if (e && typeof e.message === 'string')
          return reject(new ApiError(xhr.status, String(e.code || 'error'), e.message, e.field ?? null));
        reject(new ApiError(xhr.status, 'http_' + xhr.status, `the daemon answered ${xhr.status}`));
      };
      xhr.send(file);
    });
  }
}
