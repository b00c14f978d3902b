// What the browser tests share (browser.test.mjs): a penumbrad on a port of its own, headless
// Chromium, a page with everything it says and sends recorded, and the frame's pixels and
// state as the page draws them.
import assert from 'node:assert/strict';
import { spawn } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { after, before, describe, test } from 'node:test';
import { fileURLToPath } from 'node:url';
import { chromium } from 'playwright-core';

export const here = path.dirname(fileURLToPath(import.meta.url));
export const repo = path.resolve(here, '..', '..');
export const PENUMBRAD = process.env.PENUMBRAD || path.join(repo, 'build', 'penumbrad');
export const WEB_ROOT = process.env.PENUMBRA_WEB_ROOT || path.join(repo, 'clients', 'web');
export const ARTIFACTS = process.env.PENUMBRA_BROWSER_ARTIFACTS || path.join(repo, 'build', 'browser-artifacts');
export const CHROMIUM = process.env.CHROMIUM || '/usr/bin/chromium';
export const SIZE = 256;  // frames of the tests: small, so that lavapipe renders them quickly

// ---- the daemon ----------------------------------------------------------------------------

// Starts penumbrad on --port 0 and reads the port (and the demo volume's id) it prints.
export async function startDaemon(extra = []) {
  const dir = fs.mkdtempSync(path.join(os.tmpdir(), 'penumbra-browser-'));
  const child = spawn(PENUMBRAD, ['--port', '0', '--data-dir', path.join(dir, 'data'),
                                  '--web-root', WEB_ROOT, '--access-log', '0', ...extra],
                      { stdio: ['ignore', 'pipe', 'pipe'] });
  let out = '', err = '';
  child.stdout.on('data', (d) => { out += d; });
  child.stderr.on('data', (d) => { err += d; });
  const port = await new Promise((resolve, reject) => {
    const timer = setTimeout(() => reject(new Error('penumbrad printed no port in 60 s:\n' + out + err)), 60000);
    const check = () => {
      const m = /listening on http:\/\/[0-9.]+:([0-9]+)\//.exec(out);
      if (m) {
        clearTimeout(timer);
        resolve(Number(m[1]));
      }
    };
    child.stdout.on('data', check);
    child.on('exit', (code) => reject(new Error(`penumbrad exited (${code}):\n${out}${err}`)));
  });
  const demo = /demo volume: ([0-9a-f]{64})/.exec(out);
  return {
    port, dir, child, demoId: demo ? demo[1] : null, url: `http://127.0.0.1:${port}`,
    log: () => out + err,
    async stop() {
      if (child.exitCode === null) {
        const exited = new Promise((resolve) => child.on('exit', resolve));
        child.kill('SIGTERM');
        await Promise.race([exited, new Promise((r) => setTimeout(r, 10000))]);
        if (child.exitCode === null) child.kill('SIGKILL');
      }
      fs.rmSync(dir, { recursive: true, force: true });
    },
  };
}

// ---- the page ------------------------------------------------------------------------------

export async function launch() {
  return chromium.launch({
    executablePath: CHROMIUM,
    headless: true,
    args: ['--headless', '--no-sandbox', '--disable-gpu', '--disable-quic', '--no-first-run',
           '--disable-background-networking', '--disable-component-update', '--disable-sync'],
  });
}

// A page with everything it says and sends recorded: console errors, uncaught exceptions,
// render requests (with their scene), and the most render requests ever in flight at once.
export async function openPage(browser, url, { permissions = [] } = {}) {
  const context = await browser.newContext({ viewport: { width: 1280, height: 860 }, acceptDownloads: true });
  if (permissions.length) await context.grantPermissions(permissions, { origin: url });
  const page = await context.newPage();
  // Render requests outstanding on the page's side (a fetch ends when it settles or is
  // aborted), counted where the page makes them: at most one is the rule.
  await context.addInitScript(() => {
    const fetch = window.fetch.bind(window);
    const count = { inflight: 0, max: 0 };
    window.__renderFetches = count;
    window.fetch = (input, init = {}) => {
      const url = typeof input === 'string' ? input : input.url;
      if (!url.endsWith('/v1/render')) return fetch(input, init);
      count.inflight++;
      count.max = Math.max(count.max, count.inflight);
      const done = () => { count.inflight--; };
      const p = fetch(input, init);
      p.then(done, done);
      return p;
    };
  });
  // An upload's progress polled before the daemon has read the upload's headers is a 404 the
  // page expects and ignores (upload_progress.js); Chromium still logs it.
  const rec = { errors: [], expectedFailures: ['/v1/volumes/web-'], renders: [], page, context };
  page.on('console', (m) => {
    if (m.type() !== 'error') return;
    const where = m.location() && m.location().url ? m.location().url : '';
    // A request the test makes fail on purpose logs "Failed to load resource" for its URL.
    if (rec.expectedFailures.some((p) => where.includes(p))) return;
    rec.errors.push(`${m.text()} (${where})`);
  });
  page.on('pageerror', (e) => rec.errors.push('uncaught: ' + e.message));
  page.on('request', (r) => {
    if (!r.url().endsWith('/v1/render') || r.method() !== 'POST') return;
    const scene = JSON.parse(r.postData());
    if (scene.image.format === 'exr') return;  // a download, not a view frame
    rec.renders.push({ scene, request: r });
  });
  return rec;
}

// The frame on screen: the canvas's dataset and pixel statistics against its corner colour
// (the background).
export async function frameState(page) {
  return page.evaluate(() => {
    const c = document.getElementById('frame');
    const { data } = c.getContext('2d').getImageData(0, 0, c.width, c.height);
    const bg = [data[0], data[1], data[2]];
    let differ = 0, sum = 0, sum2 = 0;
    const n = data.length / 4;
    for (let i = 0; i < data.length; i += 4) {
      const y = 0.2126 * data[i] + 0.7152 * data[i + 1] + 0.0722 * data[i + 2];
      sum += y;
      sum2 += y * y;
      if (Math.abs(data[i] - bg[0]) + Math.abs(data[i + 1] - bg[1]) + Math.abs(data[i + 2] - bg[2]) > 24) differ++;
    }
    const mean = sum / n;
    return {
      seq: Number(c.dataset.seq || 0), kind: c.dataset.kind || '', key: c.dataset.key || '',
      wanted: c.dataset.wanted || '', width: c.width, height: c.height,
      foreground: differ / n, stddev: Math.sqrt(Math.max(0, sum2 / n - mean * mean)),
      pixels: Array.from(data.filter((_, i) => i % 4 !== 3)),
    };
  });
}

export const maxInflight = (page) => page.evaluate(() => window.__renderFetches.max);

// The fraction of pixels whose colour differs between two frames by more than noise
// (|dR| + |dG| + |dB| > 12 of 765): how much of the picture changed.
export function difference(a, b) {
  assert.equal(a.pixels.length, b.pixels.length, 'frames of different sizes');
  let changed = 0;
  for (let i = 0; i < a.pixels.length; i += 3) {
    const d = Math.abs(a.pixels[i] - b.pixels[i]) + Math.abs(a.pixels[i + 1] - b.pixels[i + 1]) +
              Math.abs(a.pixels[i + 2] - b.pixels[i + 2]);
    if (d > 12) changed++;
  }
  return changed / (a.pixels.length / 3);
}

// Waits until a full frame newer than `after` is on screen and it is the newest scene the page
// wants (nothing newer pending).
export async function fullFrameAfter(page, after = 0, timeout = 60000) {
  await page.waitForFunction((seq) => {
    const c = document.getElementById('frame');
    return c.dataset.kind === 'full' && Number(c.dataset.seq) > seq && c.dataset.key === c.dataset.wanted;
  }, after, { timeout, polling: 50 });
  return frameState(page);
}

export async function plotState(page) {
  return page.evaluate(() => {
    const c = document.getElementById('phase-plot');
    const { data } = c.getContext('2d').getImageData(0, 0, c.width, c.height);
    // Pixels by dominant hue: the three Mie channels draw in red, green and blue.
    let red = 0, green = 0, blue = 0;
    for (let i = 0; i < data.length; i += 4) {
      const [r, g, b, a] = [data[i], data[i + 1], data[i + 2], data[i + 3]];
      if (a < 128) continue;
      if (r > 180 && g < 140 && b < 140) red++;
      if (g > 180 && r < 140 && b < 160) green++;
      if (b > 200 && r < 140 && g < 190) blue++;
    }
    return { key: c.dataset.key || '', pixels: Array.from(data), red, green, blue };
  });
}

export function plotDifference(a, b) {
  let n = 0;
  for (let i = 0; i < a.pixels.length; i++) if (a.pixels[i] !== b.pixels[i]) n++;
  return n / a.pixels.length;
}

export async function shot(page, name) {
  fs.mkdirSync(ARTIFACTS, { recursive: true });
  await page.screenshot({ path: path.join(ARTIFACTS, name + '.png') });
}

export function lastScene(rec, kind = 'full') {
  const list = rec.renders.filter((r) => (kind === 'full' ? r.scene.image.format === 'png' : r.scene.image.format === 'jpeg'));
  return list.length ? list[list.length - 1].scene : null;
}

// Drags with the mouse from (x0, y0) to (x1, y1) in steps, inside an element's box.
export async function drag(page, selector, from, to, { steps = 12, button = 'left' } = {}) {
  const box = await page.locator(selector).boundingBox();
  const at = (p) => [box.x + p[0] * box.width, box.y + p[1] * box.height];
  await page.mouse.move(...at(from));
  await page.mouse.down({ button });
  for (let i = 1; i <= steps; i++) {
    const t = i / steps;
    await page.mouse.move(...at([from[0] + (to[0] - from[0]) * t, from[1] + (to[1] - from[1]) * t]));
    await page.waitForTimeout(30);
  }
  await page.mouse.up({ button });
}


// ---- uploads -------------------------------------------------------------------------------

// An NRRD file of uint8 voxels value(x, y, z), x fastest.
export function nrrdFile([nx, ny, nz], value) {
  const voxels = Buffer.alloc(nx * ny * nz);
  for (let z = 0, i = 0; z < nz; z++) for (let y = 0; y < ny; y++) for (let x = 0; x < nx; x++) voxels[i++] = value(x, y, z);
  return Buffer.concat([Buffer.from(`NRRD0004\ntype: uint8\ndimension: 3\nsizes: ${nx} ${ny} ${nz}\nencoding: raw\n\n`), voxels]);
}

// A single-file 4-D NIfTI-1 (.nii, little-endian) of uint8 voxels value(x, y, z, t).
export function nifti4dFile([nx, ny, nz, nt], value) {
  const header = Buffer.alloc(352);
  header.writeInt32LE(348, 0);  // sizeof_hdr
  [4, nx, ny, nz, nt, 1, 1, 1].forEach((d, i) => header.writeInt16LE(d, 40 + 2 * i));  // dim
  header.writeInt16LE(2, 70);  // datatype: DT_UINT8
  header.writeInt16LE(8, 72);  // bitpix
  [1, 1, 1, 1, 1, 1, 1, 1].forEach((d, i) => header.writeFloatLE(d, 76 + 4 * i));  // pixdim
  header.writeFloatLE(352, 108);  // vox_offset
  header.writeFloatLE(1, 112);  // scl_slope
  header.write('n+1\0', 344, 'latin1');  // magic; bytes 348..351: no extension
  const voxels = Buffer.alloc(nx * ny * nz * nt);
  let i = 0;
  for (let t = 0; t < nt; t++) for (let z = 0; z < nz; z++) for (let y = 0; y < ny; y++) for (let x = 0; x < nx; x++)
    voxels[i++] = value(x, y, z, t);
  return Buffer.concat([header, voxels]);
}

// Records every text the element `id` shows from now on; returns a function that reads the
// list (in the page: window.__texts[id]).
export async function recordTexts(page, id) {
  await page.evaluate((id) => {
    const el = document.getElementById(id);
    const list = [];
    window.__texts = { ...(window.__texts || {}), [id]: list };
    window.__observers = window.__observers || {};
    if (window.__observers[id]) window.__observers[id].disconnect();
    window.__observers[id] = new MutationObserver((records) => {
      for (const r of records)
        list.push(r.addedNodes.length ? [...r.addedNodes].map((n) => n.textContent).join('') : el.textContent);
    });
    window.__observers[id].observe(el, { childList: true, characterData: true, subtree: true });
  }, id);
  return () => page.evaluate((id) => window.__texts[id], id);
}

// The page's named uploads (POST /v1/volumes?upload=<name>) made deterministic: each POST is
// held until release(); its polls (GET /v1/volumes/<name>) are answered with fabricate(k, name)
// (k: the poll's number, from 1) while it is held, and after it with the daemon's own answer
// once the daemon has the name (until then fabricate's: the page never gets the 404 that the
// console would report). Records the POSTs' URLs, the polls (name, whether released) and the
// daemon's answers passed on; stop() removes the routes.
export async function interceptUploads(page, fabricate) {
  const seen = { posts: [], polls: [], daemon: [] };
  let released = false, open;
  const gate = new Promise((resolve) => { open = resolve; });
  const match = (url) => (url.pathname === '/v1/volumes' && url.searchParams.has('upload')) ||
    url.pathname.startsWith('/v1/volumes/web-');
  const handler = async (route) => {
    const request = route.request();
    const url = new URL(request.url());
    if (request.method() === 'POST') {
      seen.posts.push(url);
      await gate;
      return route.continue();
    }
    if (request.method() !== 'GET') return route.continue();
    const name = decodeURIComponent(url.pathname.slice('/v1/volumes/'.length));
    seen.polls.push({ name, released });
    if (released) {
      const response = await route.fetch();
      if (response.status() === 200) {
        seen.daemon.push(await response.json());
        return route.fulfill({ response });
      }
    }
    return route.fulfill({ status: 200, contentType: 'application/json', body: JSON.stringify(fabricate(seen.polls.length, name)) });
  };
  await page.route(match, handler);
  return {
    ...seen,
    release() {
      released = true;
      open();
    },
    stop: () => page.unroute(match, handler),
  };
}
