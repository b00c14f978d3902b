// The browser client end to end: a real penumbrad (its own data directory, --demo 1, a port it
// picks) and Debian's headless Chromium driven by playwright-core. What a person does on the
// page, and what they would see: pixels of the frame and of the phase plot, the page's
// messages, the requests it sends. Screenshots go to $PENUMBRA_BROWSER_ARTIFACTS.
//
//   PENUMBRAD=build/penumbrad node --test tests/browser/   (CTest runs it as browser_client)
import assert from 'node:assert/strict';
import { execFileSync } from 'node:child_process';
import fs from 'node:fs';
import os from 'node:os';
import path from 'node:path';
import { after, before, describe, test } from 'node:test';
import {
  ARTIFACTS, CHROMIUM, PENUMBRAD, SIZE, difference, drag, frameState, fullFrameAfter, interceptUploads,
  lastScene, launch, maxInflight, nifti4dFile, nrrdFile, openPage, plotDifference, plotState, recordTexts,
  repo, shot, startDaemon,
} from './helpers.mjs';

let browser, daemon;

// ---- the tests -----------------------------------------------------------------------------

before(async () => {
  assert.ok(fs.existsSync(PENUMBRAD), `no penumbrad at ${PENUMBRAD} (set PENUMBRAD)`);
  assert.ok(fs.existsSync(CHROMIUM), `no Chromium at ${CHROMIUM}: deploy/setup.sh installs Debian's chromium`);
  fs.rmSync(ARTIFACTS, { recursive: true, force: true });
  fs.mkdirSync(ARTIFACTS, { recursive: true });
  [daemon, browser] = await Promise.all([startDaemon(['--demo', '1']), launch()]);
  assert.ok(daemon.demoId, 'penumbrad --demo 1 printed no demo volume id');
});

after(async () => {
  if (browser) await browser.close();
  if (daemon) {
    fs.writeFileSync(path.join(ARTIFACTS, 'penumbrad.log'), daemon.log());
    await daemon.stop();
  }
});

describe('the browser client against a real daemon', () => {
  let rec, page;

  before(async () => {
    rec = await openPage(browser, daemon.url, { permissions: ['clipboard-read', 'clipboard-write'] });
    page = rec.page;
  });
  after(async () => {
    await rec.context.close();
  });

  test('loads without console errors and draws the demo volume', async () => {
    await page.goto(`${daemon.url}/?size=${SIZE}`);
    const frame = await fullFrameAfter(page, 0);
    assert.deepEqual(rec.errors, [], 'console errors while loading');
    assert.equal(frame.width, SIZE);
    assert.equal(frame.height, SIZE);
    // The demo cloud: a good part of the frame differs from the background, with structure.
    assert.ok(frame.foreground > 0.08 && frame.foreground < 0.95, `foreground fraction ${frame.foreground}`);
    assert.ok(frame.stddev > 8, `luminance std. deviation ${frame.stddev}`);
    const scene = lastScene(rec);
    assert.deepEqual(scene.volume, { id: daemon.demoId }, 'the page renders the demo volume');
    // Its histogram is under the transfer function, and the connection line names the device.
    await page.waitForFunction(() => /connected/.test(document.getElementById('connection').textContent));
    const histogram = await page.evaluate(() => window.penumbra.tf.histogram && window.penumbra.tf.histogram.length);
    assert.equal(histogram, 256);
    assert.ok(await page.locator('#frame-stats tr[data-header="X-Penumbra-Predicted-Error"]').count() === 1,
              'the predicted error of the frame is shown');
    const plot = await plotState(page);
    assert.ok(plot.key, 'the phase plot was drawn from POST /v1/phase');
    await shot(page, '01-first-frame');
    await page.locator('.panels').screenshot({ path: path.join(ARTIFACTS, '01-panels-top.png') });
  });

  test('a mouse drag orbits the camera with previews, then the full frame', async () => {
    const before = await frameState(page);
    const cameraBefore = lastScene(rec).camera;
    const count = rec.renders.length;
    // Previews answered slowly (a loaded daemon): the moves in between coalesce into the
    // newest one instead of queueing up.
    await page.route('**/v1/render', async (route) => {
      if (JSON.parse(route.request().postData()).image.format === 'jpeg') await new Promise((r) => setTimeout(r, 250));
      await route.continue().catch(() => {});
    });
    await page.mouse.move(0, 0);
    await drag(page, '#frame', [0.35, 0.5], [0.75, 0.42]);
    const after = await fullFrameAfter(page, before.seq);
    await page.unroute('**/v1/render');
    const cameraAfter = lastScene(rec).camera;
    assert.notDeepEqual(cameraAfter.position, cameraBefore.position, 'the camera moved');
    assert.deepEqual(cameraAfter.target, cameraBefore.target, 'an orbit keeps the target');
    const previews = rec.renders.slice(count).filter((r) => r.scene.image.format === 'jpeg');
    assert.ok(previews.length >= 1, 'JPEG previews while dragging');
    for (const p of previews) assert.ok(Math.max(p.scene.image.width, p.scene.image.height) <= 128);
    assert.ok(previews.length <= 6, `previews coalesce (${previews.length} for 12 moves)`);
    const d = difference(before, after);
    assert.ok(d > 0.05, `the frame changed (${d} of its pixels)`);
    assert.equal(await maxInflight(page), 1, 'one render request at a time');
    await shot(page, '02-after-drag');

    // Right-drag pans: the target moves.
    const beforePan = await frameState(page);
    await drag(page, '#frame', [0.5, 0.5], [0.6, 0.6], { button: 'right', steps: 6 });
    await fullFrameAfter(page, beforePan.seq);
    assert.notDeepEqual(lastScene(rec).camera.target, cameraAfter.target, 'a right-drag pans');
  });

  test('touch: one finger orbits, two fingers pinch-zoom', async () => {
    const before = await frameState(page);
    const camBefore = await page.evaluate(() => ({ ...window.penumbra.camera }));
    const box = await page.locator('#frame').boundingBox();
    const cdp = await rec.context.newCDPSession(page);
    const cx = box.x + box.width / 2, cy = box.y + box.height / 2;
    const touch = (type, points) => cdp.send('Input.dispatchTouchEvent', {
      type, touchPoints: points.map(([x, y], id) => ({ x, y, id })),
    });
    await touch('touchStart', [[cx - 60, cy]]);
    for (let i = 1; i <= 8; i++) {
      await touch('touchMove', [[cx - 60 + i * 15, cy]]);
      await page.waitForTimeout(30);
    }
    await touch('touchEnd', []);
    const afterOrbit = await fullFrameAfter(page, before.seq);
    const camOrbit = await page.evaluate(() => ({ ...window.penumbra.camera }));
    assert.notEqual(camOrbit.azimuth, camBefore.azimuth, 'a one-finger drag orbits');
    assert.ok(difference(before, afterOrbit) > 0.02, 'and changes the frame');

    await touch('touchStart', [[cx - 30, cy], [cx + 30, cy]]);
    for (let i = 1; i <= 8; i++) {
      await touch('touchMove', [[cx - 30 - i * 10, cy], [cx + 30 + i * 10, cy]]);
      await page.waitForTimeout(30);
    }
    await touch('touchEnd', []);
    await fullFrameAfter(page, afterOrbit.seq);
    const camPinch = await page.evaluate(() => ({ ...window.penumbra.camera }));
    assert.ok(camPinch.distance < camOrbit.distance * 0.8, `spreading two fingers zooms in (${camOrbit.distance} -> ${camPinch.distance})`);
    await cdp.detach();
  });

  test('keyboard: arrows orbit, +/- zoom, O switches projection, R resets', async () => {
    await page.locator('#frame').focus();
    const cam0 = await page.evaluate(() => ({ ...window.penumbra.camera }));
    let frame = await frameState(page);
    for (let i = 0; i < 3; i++) await page.keyboard.press('ArrowLeft');
    await page.keyboard.press('+');
    frame = await fullFrameAfter(page, frame.seq);
    const cam1 = await page.evaluate(() => ({ ...window.penumbra.camera }));
    assert.ok(Math.abs(cam1.azimuth - cam0.azimuth - 15) < 1e-6 || Math.abs(cam1.azimuth - cam0.azimuth + 345) < 1e-6,
              `three ArrowLeft presses orbit 15 degrees (${cam0.azimuth} -> ${cam1.azimuth})`);
    assert.ok(cam1.distance < cam0.distance, '+ zooms in');
    await page.keyboard.press('o');
    frame = await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).camera.projection, 'orthographic');
    assert.ok(lastScene(rec).camera.height > 0);
    assert.equal(await page.locator('#projection').inputValue(), 'orthographic');
    await shot(page, '03-orthographic');
    await page.keyboard.press('o');
    await page.keyboard.press('r');
    frame = await fullFrameAfter(page, frame.seq);
    const home = lastScene(rec).camera;
    assert.equal(home.projection, 'perspective');
    assert.deepEqual(home.position.map((x) => Math.round(x * 1000) / 1000), [2, 1.5, 2.5], 'R resets to the default camera');
  });

  test('a response that arrives late is never drawn over a newer frame', async () => {
    let frame = await frameState(page);
    // Hold the next full frame's response until released; let every other request through.
    let release;
    const released = new Promise((r) => { release = r; });
    let held = null;
    await page.route('**/v1/render', async (route) => {
      const scene = JSON.parse(route.request().postData());
      if (!held && scene.image.format === 'png') {
        held = scene;
        const response = await route.fetch();
        await released;
        await route.fulfill({ response }).catch(() => {});  // aborted by the page: nothing to do
        return;
      }
      await route.continue();
    });
    await page.locator('#frame').focus();
    await page.keyboard.press('o');  // a full frame (orthographic), held
    await page.waitForFunction(() => window.penumbra.scheduler.inflight !== null);
    await page.waitForTimeout(300);
    assert.ok(held && held.camera.projection === 'orthographic', 'the orthographic frame is held');
    // Meanwhile the user goes on: previews, then the newest full frame.
    await drag(page, '#frame', [0.4, 0.5], [0.55, 0.5], { steps: 6 });
    frame = await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).camera.projection, 'orthographic', 'the newest frame is orthographic too');
    assert.notDeepEqual(lastScene(rec).camera.position, held.camera.position);
    // Now the old response arrives: the newest frame stays.
    release();
    await page.waitForTimeout(1500);
    const later = await frameState(page);
    assert.equal(later.seq, frame.seq, 'the late response was not drawn');
    assert.equal(later.key, later.wanted, 'the frame on screen is the newest scene');
    assert.equal(difference(frame, later), 0);
    assert.equal(await maxInflight(page), 1, 'still one render request at a time');
    await page.unroute('**/v1/render');
    await page.keyboard.press('o');
    await fullFrameAfter(page, later.seq);
  });

  test('editing the transfer function changes the frame', async () => {
    const before = await frameState(page);
    const tfBefore = lastScene(rec).transfer_function;
    // Drag the control point at 30% of the range (where most of the cloud's values are) up.
    const box = await page.locator('#tf-canvas').boundingBox();
    const end = await page.evaluate(() => {
      const tf = window.penumbra.tf, g = tf.plot(), p = tf.points[2];
      return [tf.xOf(p.value, g), tf.yOf(p.opacity, g)];
    });
    await page.mouse.move(box.x + end[0], box.y + end[1]);
    await page.mouse.down();
    for (let i = 1; i <= 6; i++) {
      await page.mouse.move(box.x + end[0], box.y + end[1] - i * 15);
      await page.waitForTimeout(30);
    }
    await page.mouse.up();
    const after = await fullFrameAfter(page, before.seq);
    const tfAfter = lastScene(rec).transfer_function;
    assert.ok(tfAfter.points[2].opacity > tfBefore.points[2].opacity + 0.05,
              `opacity ${tfBefore.points[2].opacity} -> ${tfAfter.points[2].opacity}`);
    const d = difference(before, after);
    assert.ok(d > 0.02, `the frame changed (${d} of its pixels)`);
    // A click on an empty spot adds a point; a preset replaces them all.
    const n = tfAfter.points.length;
    await page.mouse.click(box.x + box.width * 0.55, box.y + box.height * 0.6);
    await fullFrameAfter(page, after.seq);
    assert.equal(lastScene(rec).transfer_function.points.length, n + 1, 'a click adds a point');
    await shot(page, '04-tf-edited');
  });

  test('the g slider and per-point g change the frame and the polar plot', async () => {
    let frame = await frameState(page);
    let plot = await plotState(page);
    await page.locator('#phase-g').fill('-0.7');
    frame = await (async () => {
      const f = await fullFrameAfter(page, frame.seq);
      assert.ok(difference(frame, f) > 0.02, `the g slider changed the frame (${difference(frame, f)} of its pixels)`);
      return f;
    })();
    assert.equal(lastScene(rec).phase.g, -0.7);
    await page.waitForFunction((k) => document.getElementById('phase-plot').dataset.key !== k, plot.key);
    let plot2 = await plotState(page);
    assert.ok(plotDifference(plot, plot2) > 0.01, 'the polar plot changed with g');
    await shot(page, '05-g-negative');

    // g from the transfer function: the selected point's g moves the plot and the frame.
    await page.locator('#phase-gsource').selectOption('transfer_function');
    frame = await fullFrameAfter(page, frame.seq);
    await page.waitForFunction((k) => document.getElementById('phase-plot').dataset.key !== k, plot2.key);
    plot = await plotState(page);
    const box = await page.locator('#tf-canvas').boundingBox();
    const [, at] = await page.evaluate(() => {
      // The densest point: its g matters most.
      const tf = window.penumbra.tf, g = tf.plot();
      let i = 0;
      tf.points.forEach((p, k) => { if (p.opacity > tf.points[i].opacity) i = k; });
      return [i, [tf.xOf(tf.points[i].value, g), tf.yOf(tf.points[i].opacity, g)]];
    });
    await page.mouse.click(box.x + at[0], box.y + at[1]);  // selects it
    const index = await page.evaluate(() => window.penumbra.tf.selected);
    assert.ok(index >= 0, 'a click on a point selects it');
    await page.locator('#pt-g').fill('0.9');
    frame = await (async () => {
      const f = await fullFrameAfter(page, frame.seq);
      assert.ok(difference(frame, f) > 0.01, `per-point g changed the frame (${difference(frame, f)} of its pixels)`);
      return f;
    })();
    assert.equal(lastScene(rec).transfer_function.points[index].g, 0.9);
    await page.waitForFunction((k) => document.getElementById('phase-plot').dataset.key !== k, plot.key);
    plot2 = await plotState(page);
    assert.ok(plotDifference(plot, plot2) > 0.01, 'the polar plot follows the transfer function g');
    // The point's albedo (issue 18): a tenth of what it removes scattered, the frame darker
    // where that point's values are; back at 1 it leaves the document, as it was.
    assert.equal(await page.locator('#pt-albedo-out').textContent(), '1.000');
    await page.locator('#pt-albedo').fill('0.1');
    frame = await (async () => {
      const f = await fullFrameAfter(page, frame.seq);
      assert.ok(difference(frame, f) > 0.005, `the albedo changed the frame (${difference(frame, f)} of its pixels)`);
      return f;
    })();
    assert.equal(lastScene(rec).transfer_function.points[index].albedo, 0.1);
    await page.locator('#pt-albedo').fill('1');
    frame = await fullFrameAfter(page, frame.seq);
    assert.ok(!('albedo' in lastScene(rec).transfer_function.points[index]), 'albedo 1 is not written');
    await page.locator('#phase-gsource').selectOption('constant');
    await page.locator('#phase-g').fill('0.6');
    await fullFrameAfter(page, frame.seq);
  });

  test('Mie presets plot one curve per colour channel', async () => {
    const frame = await frameState(page);
    await page.locator('#phase-model').selectOption('mie');
    await page.locator('#mie-source').selectOption('preset:glory');
    await page.waitForFunction(() => window.penumbra.plot.curve && window.penumbra.plot.curve.values_rgb, null, { timeout: 60000 });
    const plot = await plotState(page);
    assert.ok(plot.red > 20 && plot.green > 20 && plot.blue > 20, `R, G and B curves (${plot.red}, ${plot.green}, ${plot.blue})`);
    await fullFrameAfter(page, frame.seq, 90000);
    assert.deepEqual(lastScene(rec).phase.mie, { preset: 'glory' });
    assert.equal(await page.locator('#frame-stats tr[data-header="X-Penumbra-Phase-Path"] td:last-child').count(), 1);
    await page.locator('#panel-phase').scrollIntoViewIfNeeded();
    await shot(page, '06-mie-glory');
    await page.locator('#phase-model').selectOption('hg');
    await fullFrameAfter(page, frame.seq + 1);
  });

  test('the light gizmo moves the light, also behind the volume', async () => {
    await page.locator('#panel-light').scrollIntoViewIfNeeded();
    let frame = await frameState(page);
    const dir0 = lastScene(rec).light.direction;
    // Drag the sun from where it is to the lower left, then past the rim: behind.
    const sun = await page.evaluate(() => {
      const gz = window.penumbra.gizmo, v = gz.viewVector(), g = gz.geometry();
      return [g.cx + v[0] * g.R, g.cy - v[1] * g.R];
    });
    const box = await page.locator('#light-gizmo').boundingBox();
    await page.mouse.move(box.x + sun[0], box.y + sun[1]);
    await page.mouse.down();
    await page.mouse.move(box.x + box.width * 0.3, box.y + box.height * 0.7, { steps: 5 });
    await page.mouse.up();
    frame = await fullFrameAfter(page, frame.seq);
    const dir1 = lastScene(rec).light.direction;
    assert.notDeepEqual(dir1, dir0, 'the light moved');
    assert.match(await page.locator('#light-where').textContent(), /below, left, on your side/);
    await page.locator('#light-flip').click();
    const back = await fullFrameAfter(page, frame.seq);
    assert.match(await page.locator('#light-where').textContent(), /behind the volume/);
    assert.ok(difference(frame, back) > 0.02, 'a back light gives another frame');
    await page.locator('#light-gizmo').screenshot({ path: path.join(ARTIFACTS, '07-light-behind.png') });
    await page.locator('#light-intensity').fill('5');
    await fullFrameAfter(page, back.seq);
    assert.equal(lastScene(rec).light.intensity, 5);
  });

  test('a light list: added lights reach the scene as lights, each editable, and go again', async () => {
    await page.locator('#panel-light').scrollIntoViewIfNeeded();
    const stat = (h) => page.locator(`#frame-stats tr[data-header="${h}"] td:last-child`).textContent();
    let frame = await frameState(page);
    const one = lastScene(rec);
    assert.ok(one.light && !one.lights, 'one light is written as light');
    assert.ok(await page.locator('#light-remove').isDisabled(), 'the only light cannot go');
    await page.locator('#light-add').click();
    const two = await fullFrameAfter(page, frame.seq);
    let scene = lastScene(rec);
    assert.equal(scene.light, undefined);
    assert.equal(scene.lights.length, 2);
    assert.deepEqual(scene.lights[0], one.light, 'the first light is kept as it was');
    assert.notDeepEqual(scene.lights[1].direction, one.light.direction);
    assert.equal((await stat('X-Penumbra-Lights')).trim(), '2');
    assert.match((await stat('X-Penumbra-Light-Slices')).trim(), /^\d+,\d+$/);
    assert.ok(difference(frame, two) > 0.01, 'the second light shows in the frame');
    // The new light is the selected one: the panel edits it, not the first.
    await page.locator('#light-intensity').fill('7');
    frame = await fullFrameAfter(page, two.seq);
    scene = lastScene(rec);
    assert.equal(scene.lights[1].intensity, 7);
    assert.equal(scene.lights[0].intensity, one.light.intensity);
    // Its shadows off: a fill light, without a light pass of its own.
    await page.locator('#light-shadows').uncheck();
    frame = await fullFrameAfter(page, frame.seq);
    scene = lastScene(rec);
    assert.equal(scene.lights[1].shadows, false);
    assert.equal(scene.lights[0].shadows, undefined);
    await page.locator('#light-tabs button').first().click();
    assert.equal(await page.locator('#light-intensity').inputValue(), String(one.light.intensity));
    assert.ok(await page.locator('#light-shadows').isChecked(), 'the first light keeps its shadows');
    await page.locator('#light-add').click();
    await page.locator('#light-add').click();
    assert.ok(await page.locator('#light-add').isDisabled(), 'four lights at most');
    frame = await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).lights.length, 4);
    await page.locator('#light-gizmo').screenshot({ path: path.join(ARTIFACTS, '08-four-lights.png') });
    for (let n = 3; n >= 1; n--) {
      await page.locator('#light-tabs button').nth(n).click();
      await page.locator('#light-remove').click();
    }
    await fullFrameAfter(page, frame.seq);
    scene = lastScene(rec);
    assert.deepEqual(scene.light, one.light, 'back to the one light as it was');
    assert.equal(scene.lights, undefined);
    assert.equal((await stat('X-Penumbra-Lights')).trim(), '1');
  });

  test('a point and a spot light: the type reaches the scene with its position and cone', async () => {
    await page.locator('#panel-light').scrollIntoViewIfNeeded();
    const stat = (h) => page.locator(`#frame-stats tr[data-header="${h}"] td:last-child`).textContent();
    let frame = await frameState(page);
    const sun = lastScene(rec).light;
    assert.ok(await page.locator('#light-distance').isHidden(), 'a directional light has no distance');
    await page.locator('#light-type').selectOption('point');
    assert.ok(await page.locator('#light-distance').isVisible());
    assert.ok(await page.locator('#light-cone').isHidden(), 'a point light has no cone');
    frame = await fullFrameAfter(page, frame.seq);
    await page.locator('#light-distance').fill('2');
    const point = await fullFrameAfter(page, frame.seq);
    let light = lastScene(rec).light;
    assert.equal(light.type, 'point');
    assert.equal(light.direction, undefined);
    // At 2 units toward the sun on the gizmo.
    const norm = Math.hypot(...sun.direction);
    light.position.forEach((x, i) => assert.ok(Math.abs(x - 2 * sun.direction[i] / norm) < 1e-3, `position[${i}]`));
    assert.match((await stat('X-Penumbra-Light-Grid')).trim(), /^\d+x\d+x\d+$/);
    assert.ok(difference(frame, point) > 0.01, 'the point light gives another frame');
    await page.locator('#light-type').selectOption('spot');
    frame = await fullFrameAfter(page, point.seq);
    await page.locator('#light-cone').fill('20');
    const spot = await fullFrameAfter(page, frame.seq);
    light = lastScene(rec).light;
    assert.equal(light.type, 'spot');
    assert.equal(light.cone_angle_deg, 20);
    assert.deepEqual(light.target, [0, 0, 0]);
    assert.ok(difference(point, spot) > 0.005, 'a narrow cone lights less');
    await page.locator('#light-type').selectOption('directional');
    await fullFrameAfter(page, spot.seq);
    assert.deepEqual(lastScene(rec).light, sun, 'back to the sun as it was');
    assert.equal((await stat('X-Penumbra-Light-Grid')).trim(), 'off');
  });

  test('quality: explicit slices are what the frame reports', async () => {
    await page.locator('#panel-quality').scrollIntoViewIfNeeded();
    let frame = await frameState(page);
    await page.locator('input[name="q-mode"][value="explicit"]').check();
    await page.locator('#q-slices').fill('40');
    await page.locator('#q-slices').dispatchEvent('change');
    frame = await fullFrameAfter(page, frame.seq);
    const q = lastScene(rec).quality;
    assert.equal(q.slices, 40);
    assert.equal(q.max_error, undefined);
    // The frame reports the slices it drew: at most those asked for (slices through empty
    // parts of the box are clipped away).
    const reported = Number(await page.locator('#frame-stats tr[data-header="X-Penumbra-Slices"] td:last-child').textContent());
    assert.ok(reported >= 1 && reported <= 40, `reported slices ${reported}`);
    await shot(page, '08-explicit-quality');
    await page.locator('input[name="q-mode"][value="error"]').check();
    await fullFrameAfter(page, frame.seq);
    assert.ok(lastScene(rec).quality.max_error > 0);
  });

  test('clipping: a plane and a crop box cut the frame and reach the scene', async () => {
    await page.locator('#panel-clip summary').click();
    await page.locator('#panel-clip').scrollIntoViewIfNeeded();
    let frame = await frameState(page);
    // A plane keeping the side toward -x, through the centre: half of the volume goes.
    await page.locator('#clip-plane').check();
    await page.locator('#clip-normal').selectOption('-x');
    const cut = await fullFrameAfter(page, frame.seq);
    let clip = lastScene(rec).clip;
    assert.deepEqual(clip.planes, [{ point: [0, 0, 0], normal: [-1, 0, 0] }]);
    assert.equal(clip.shadows, 'remove');
    assert.ok(cut.foreground < frame.foreground * 0.8, `the cut frame covers less (${cut.foreground} of ${frame.foreground})`);
    await shot(page, '09-clip-plane');
    // Its shadow kept instead: the same pixels covered, lit differently.
    await page.locator('#clip-shadows').selectOption('keep');
    const kept = await fullFrameAfter(page, cut.seq);
    assert.equal(lastScene(rec).clip.shadows, 'keep');
    // A crop box on top: y above 0.1 is cut away too, in world units.
    await page.locator('#clip-box').check();
    await page.locator('#clip-y-max').fill('0.1');
    const cropped = await fullFrameAfter(page, kept.seq);
    clip = lastScene(rec).clip;
    assert.equal(clip.box.space, 'world');
    assert.equal(clip.box.max[1], 0.1);
    assert.ok(cropped.foreground < kept.foreground, 'the crop box cut more away');
    // Off again: the scene has no clip section, the frame is whole again.
    await page.locator('#clip-box').uncheck();
    await page.locator('#clip-plane').uncheck();
    const whole = await fullFrameAfter(page, cropped.seq);
    assert.equal(lastScene(rec).clip, undefined);
    assert.ok(whole.foreground > cut.foreground, 'the frame is whole again');
  });

  test('the clip gizmo: a crop-box face and the plane dragged in the view', async () => {
    await page.locator('#panel-clip').scrollIntoViewIfNeeded();
    let frame = await frameState(page);
    await page.locator('#clip-box').check();
    frame = await fullFrameAfter(page, frame.seq);
    const camera0 = lastScene(rec).camera.position;
    const box = await page.locator('#frame').boundingBox();
    // A handle and its screen direction (the way it moves for a drag along it).
    const handle = (pick) => page.evaluate((pick) => {
      const g = window.penumbra.clipGizmo;
      const h = g.handles().find((x) => x.kind === pick.kind && (pick.kind === 'plane' ||
                                                                 (x.axis === pick.axis && x.end === pick.end)));
      const b = g.project(h.point.map((v, i) => v + 0.1 * h.dir[i]));
      const len = Math.hypot(b[0] - h.at[0], b[1] - h.at[1]);
      return { at: h.at, dir: [(b[0] - h.at[0]) / len, (b[1] - h.at[1]) / len] };
    }, pick);
    const drag = async (h, pixels) => {
      await page.mouse.move(box.x + h.at[0], box.y + h.at[1]);
      await page.mouse.down();
      await page.mouse.move(box.x + h.at[0] + h.dir[0] * pixels, box.y + h.at[1] + h.dir[1] * pixels, { steps: 6 });
      await page.mouse.up();
    };
    // The +x face pulled in by 40 pixels: max x falls, the camera stays where it was.
    await drag(await handle({ kind: 'box', axis: 0, end: 'max' }), -40);
    frame = await fullFrameAfter(page, frame.seq);
    let clip = lastScene(rec).clip;
    assert.ok(clip.box.max[0] < 0.4, `crop box max x ${clip.box.max[0]}`);
    assert.deepEqual(clip.box.min, [-0.5, -0.5, -0.5]);
    assert.deepEqual(lastScene(rec).camera.position, camera0, 'dragging a handle does not orbit');
    assert.equal(Number(await page.locator('#clip-x-max').inputValue()).toFixed(4), clip.box.max[0].toFixed(4));
    // The plane (keeping +y) dragged along its normal: its offset follows.
    await page.locator('#clip-plane').check();
    await page.locator('#clip-normal').selectOption('+y');
    frame = await fullFrameAfter(page, frame.seq);
    await drag(await handle({ kind: 'plane' }), 30);
    frame = await fullFrameAfter(page, frame.seq);
    clip = lastScene(rec).clip;
    assert.equal(clip.planes[0].normal[1], 1);
    assert.ok(clip.planes[0].point[1] > 0.05, `plane point ${clip.planes[0].point}`);
    await shot(page, '09b-clip-gizmo');
    // A press away from every handle still orbits.
    await page.mouse.move(box.x + 12, box.y + box.height - 12);
    await page.mouse.down();
    await page.mouse.move(box.x + 60, box.y + box.height - 12, { steps: 4 });
    await page.mouse.up();
    frame = await fullFrameAfter(page, frame.seq);
    assert.notDeepEqual(lastScene(rec).camera.position, camera0, 'a drag elsewhere orbits');
    // Back as it was, then off (the rows hide their controls once off).
    await page.locator('#clip-normal').selectOption('view');
    await page.locator('#clip-offset').fill('0');
    await page.locator('#clip-x-max').fill('0.5');
    await page.locator('#clip-box').uncheck();
    await page.locator('#clip-plane').uncheck();
    await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).clip, undefined);
  });

  test('chromatic attenuation: the extinction per channel and the droplets\' own reach the scene', async () => {
    await page.locator('#tf-extinction').scrollIntoViewIfNeeded();
    let frame = await frameState(page);
    const stat = (h) => page.locator(`#frame-stats tr[data-header="${h}"] td:last-child`).textContent();
    await page.locator('#tf-ext-g').fill('2');
    await page.locator('#tf-ext-g').dispatchEvent('change');
    await page.locator('#tf-ext-b').fill('4');
    await page.locator('#tf-ext-b').dispatchEvent('change');
    frame = await fullFrameAfter(page, frame.seq);
    assert.deepEqual(lastScene(rec).transfer_function.extinction_color, [1, 2, 4]);
    assert.equal((await stat('X-Penumbra-Chromatic')).trim(), 'on');
    assert.equal((await page.locator('#tf-ext-out').textContent()).trim(), 'chromatic');
    await shot(page, '10-chromatic');
    // Out of range: a message, and back to grey.
    await page.locator('#tf-ext-r').fill('0');
    await page.locator('#tf-ext-r').dispatchEvent('change');
    await page.locator('#message').filter({ hasText: 'extinction' }).waitFor({ timeout: 5000 });
    frame = await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).transfer_function.extinction_color, undefined);
    assert.equal((await stat('X-Penumbra-Chromatic')).trim(), 'off');
    // The droplets' own extinction (a preset), in place of the colour, which is disabled.
    await page.locator('#tf-ext-b').fill('4');
    await page.locator('#tf-ext-b').dispatchEvent('change');
    await page.locator('#phase-model').selectOption('mie');
    await page.locator('#mie-source').selectOption('preset:fog');
    await page.locator('#mie-extinction').selectOption('spectral');
    frame = await fullFrameAfter(page, frame.seq, 90000);
    let scene = lastScene(rec);
    assert.deepEqual(scene.phase.mie, { preset: 'fog', extinction: 'spectral' });
    assert.equal(scene.transfer_function.extinction_color, undefined);
    assert.ok(await page.locator('#tf-ext-b').isDisabled());
    await page.locator('#mie-extinction').selectOption('grey');
    await page.locator('#phase-model').selectOption('hg');
    frame = await fullFrameAfter(page, frame.seq);
    scene = lastScene(rec);
    assert.deepEqual(scene.transfer_function.extinction_color, [1, 1, 4]);
    for (const id of ['#tf-ext-r', '#tf-ext-g', '#tf-ext-b']) {
      await page.locator(id).fill('1');
      await page.locator(id).dispatchEvent('change');
    }
    await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).transfer_function.extinction_color, undefined);
  });

  test('multiple scattering: the switch reaches the scene and the frame reports it', async () => {
    await page.locator('#q-multiple').scrollIntoViewIfNeeded();
    let frame = await frameState(page);
    const stat = (h) => page.locator(`#frame-stats tr[data-header="${h}"] td:last-child`).textContent();
    assert.equal((await stat('X-Penumbra-Multiple-Scattering')).trim(), 'off');
    // "on" needs a normalized phase function: with it the frame changes and says so.
    await page.locator('#phase-norm').selectOption('normalized');
    frame = await fullFrameAfter(page, frame.seq);
    await page.locator('#q-multiple').selectOption('on');
    const on = await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).quality.multiple_scattering, 'on');
    assert.equal((await stat('X-Penumbra-Multiple-Scattering')).trim(), 'on');
    assert.match(await stat('X-Penumbra-Multiple-Scattering-Reason'), /of the radiance/);
    assert.ok(difference(frame, on) > 0.005, `multiple scattering changed the frame (${difference(frame, on)} of its pixels)`);
    await shot(page, '11a-multiple-scattering');
    // "auto" decides, and says what it decided and why.
    await page.locator('#q-multiple').selectOption('auto');
    frame = await fullFrameAfter(page, on.seq);
    assert.equal(lastScene(rec).quality.multiple_scattering, 'auto');
    assert.match(await stat('X-Penumbra-Multiple-Scattering-Reason'), /scattering/);
    await page.locator('#q-multiple').selectOption('off');
    frame = await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).quality.multiple_scattering, undefined);
    await page.locator('#phase-norm').selectOption('renormalized');
    await fullFrameAfter(page, frame.seq);
  });

  test('the surface term reaches the scene and the frame reports it', async () => {
    await page.locator('#surface-term').scrollIntoViewIfNeeded();
    let frame = await frameState(page);
    const stat = (h) => page.locator(`#frame-stats tr[data-header="${h}"] td:last-child`).textContent();
    assert.ok(await page.locator('#surface-weight').isDisabled());
    await page.locator('#surface-on').check();
    await page.locator('#surface-specular').fill('0.3');
    await page.locator('#surface-specular').dispatchEvent('change');
    frame = await fullFrameAfter(page, frame.seq);
    assert.deepEqual(lastScene(rec).surface, { weight: 1, gradient: 0.1, specular: 0.3, shininess: 32 });
    assert.equal((await stat('X-Penumbra-Surface-Term')).trim(), 'on');
    await shot(page, '11-surface-term');
    await page.locator('#surface-on').uncheck();
    await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).surface, undefined);
    assert.equal((await stat('X-Penumbra-Surface-Term')).trim(), 'off');
  });

  test('save PNG and EXR, copy the scene JSON', async () => {
    const [png] = await Promise.all([page.waitForEvent('download', { timeout: 60000 }), page.locator('#save-png').click()]);
    const pngBytes = fs.readFileSync(await png.path());
    assert.deepEqual([...pngBytes.subarray(0, 8)], [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a], 'a PNG file');
    assert.match(png.suggestedFilename(), /\.png$/);
    const [exr] = await Promise.all([page.waitForEvent('download', { timeout: 60000 }), page.locator('#save-exr').click()]);
    const exrBytes = fs.readFileSync(await exr.path());
    assert.deepEqual([...exrBytes.subarray(0, 4)], [0x76, 0x2f, 0x31, 0x01], 'an OpenEXR file');
    await page.locator('#copy-scene').click();
    const text = await page.evaluate(() => navigator.clipboard.readText());
    const scene = JSON.parse(text);
    assert.deepEqual(scene.volume, { id: daemon.demoId });
    assert.deepEqual(scene.camera, lastScene(rec).camera);
    // The copied document renders as it is.
    const answer = await fetch(daemon.url + '/v1/render', { method: 'POST', body: text });
    assert.equal(answer.status, 200);
  });

  test('a bad upload shows the daemon\'s message; a good one is picked', async () => {
    const garbage = Buffer.from('this is not a volume file at all \x00\x01\x02\x03'.repeat(64));
    // What the daemon says about these bytes, asked directly.
    const direct = await fetch(daemon.url + '/v1/volumes', { method: 'POST', body: garbage });
    const expected = (await direct.json()).error.message;
    assert.ok(direct.status >= 400 && expected.length > 10);
    rec.expectedFailures.push('/v1/volumes');
    await page.locator('#panel-volume').scrollIntoViewIfNeeded();
    // Drop the file on the drop zone, as a drag from the desktop would.
    const drop = async (name, bytes) => {
      const handle = await page.evaluateHandle(({ name, bytes }) => {
        const dt = new DataTransfer();
        dt.items.add(new File([new Uint8Array(bytes)], name, { type: 'application/octet-stream' }));
        return dt;
      }, { name, bytes: [...bytes] });
      await page.locator('#dropzone').dispatchEvent('dragover', { dataTransfer: handle });
      await page.locator('#dropzone').dispatchEvent('drop', { dataTransfer: handle });
    };
    await drop('garbage.bin', garbage);
    await page.waitForFunction(() => !document.getElementById('message').hidden &&
      document.getElementById('message').dataset.kind === 'error', null, { timeout: 30000 });
    const shown = await page.locator('#message-text').textContent();
    assert.ok(shown.includes(expected), `the page shows the daemon's message: "${shown}"`);
    assert.match(shown, /garbage\.bin/);
    await shot(page, '09-bad-upload');

    // A small NRRD volume: stored, listed, selected and rendered, with its histogram.
    const frame = await frameState(page);
    const n = 24;
    const voxels = Buffer.alloc(n * n * n);
    for (let z = 0; z < n; z++) for (let y = 0; y < n; y++) for (let x = 0; x < n; x++) {
      const r = Math.hypot(x - n / 2, y - n / 2, z - n / 2);
      voxels[(z * n + y) * n + x] = r < n * 0.4 ? Math.round(255 * (1 - r / (n * 0.4))) : 0;
    }
    const nrrd = Buffer.concat([Buffer.from(`NRRD0004\ntype: uint8\ndimension: 3\nsizes: ${n} ${n} ${n}\nencoding: raw\n\n`), voxels]);
    await drop('ball.nrrd', nrrd);
    await page.waitForFunction(() => /Uploaded ball\.nrrd/.test(document.getElementById('message-text').textContent), null, { timeout: 30000 });
    const after = await fullFrameAfter(page, frame.seq);
    const id = lastScene(rec).volume.id;
    assert.ok(id && id !== daemon.demoId, 'the uploaded volume is rendered');
    assert.equal(await page.locator('#volume-select').inputValue(), 'id:' + id);
    assert.equal(await page.locator('#upload-progress').evaluate((p) => p.value), 1);
    assert.ok(after.foreground > 0.02, 'the ball is visible');
    await shot(page, '10-uploaded-volume');
  });

  test('no console errors over the whole session', async () => {
    assert.deepEqual(rec.errors, []);
    assert.equal(await maxInflight(page), 1);
  });
});

describe('label maps (volume.labels)', () => {
  let rec, page;
  before(async () => {
    rec = await openPage(browser, daemon.url);
    page = rec.page;
  });
  after(async () => {
    await rec.context.close();
  });

  // A 32³ uint8 volume and its label map, uploaded raw through the HTTP API: two balls side by
  // side, label 1 on the left (−x) and label 2 on the right, 0 (background) elsewhere.
  const n = 32;
  const upload = async (bytes) => {
    const r = await fetch(`${daemon.url}/v1/volumes?dims=${n},${n},${n}&dtype=uint8`,
                          { method: 'POST', body: bytes, headers: { 'Content-Type': 'application/octet-stream' } });
    assert.ok(r.ok, `upload: ${r.status} ${await r.clone().text()}`);
    return (await r.json()).id;
  };

  test('a label map: its labels listed, in the scene document, recoloured and hidden', async () => {
    const intensity = Buffer.alloc(n * n * n), labels = Buffer.alloc(n * n * n);
    const counts = [0, 0, 0];
    for (let z = 0; z < n; z++) for (let y = 0; y < n; y++) for (let x = 0; x < n; x++) {
      const i = (z * n + y) * n + x;
      const left = Math.hypot(x - 9, y - 16, z - 16), right = Math.hypot(x - 23, y - 16, z - 16);
      labels[i] = left < 7 ? 1 : right < 7 ? 2 : 0;
      counts[labels[i]]++;
      intensity[i] = Math.round(255 * Math.max(0, 1 - Math.min(left, right) / 12));
    }
    const [volumeId, labelId] = [await upload(intensity), await upload(labels)];
    const stored = await (await fetch(`${daemon.url}/v1/volumes`)).json();
    await page.goto(`${daemon.url}/?size=${SIZE}&volume=${volumeId}`);
    let frame = await fullFrameAfter(page, 0);
    assert.equal(lastScene(rec).volume.labels, undefined, 'no label map at first');
    assert.equal(await page.locator('#labels-map').inputValue(), '');

    // Offered: none, the volume itself, and the stored volumes of its dims only.
    const offered = await page.locator('#labels-map option:not([disabled])').evaluateAll((os) => os.map((o) => o.value));
    assert.ok(offered.includes('') && offered.includes('id:' + labelId), `offered ${offered}`);
    for (const key of offered.filter((k) => k.startsWith('id:'))) {
      const v = stored.find((x) => x.id === key.slice(3));
      assert.deepEqual(v.dims, [n, n, n], `a label map of another size is offered (${key})`);
    }
    assert.ok(!offered.includes('id:' + volumeId), 'the volume itself is offered as "self", not by id');
    assert.ok(!offered.includes('id:' + daemon.demoId), 'the 64³ demo volume does not fit');

    // Chosen: labels 0, 1 and 2 are listed with their voxel counts and a colour each; the
    // background starts hidden.
    await page.locator('#labels-map').selectOption('id:' + labelId);
    await page.locator('#labels-list .label-row[data-label="2"]').waitFor();
    frame = await fullFrameAfter(page, frame.seq);
    const rows = await page.locator('#labels-list .label-row').evaluateAll((rs) => rs.map((r) => ({
      label: Number(r.dataset.label),
      visible: r.querySelector('input[type="checkbox"]').checked,
      colour: r.querySelector('input[type="color"]').value,
      voxels: r.querySelector('.label-voxels').textContent,
    })));
    assert.deepEqual(rows.map((r) => r.label), [0, 1, 2]);
    assert.deepEqual(rows.map((r) => r.visible), [false, true, true], 'label 0 (background) starts hidden');
    rows.forEach((r) => assert.equal(r.voxels, counts[r.label].toLocaleString('en-US'), `label ${r.label}'s voxels`));
    for (const r of rows) assert.match(r.colour, /^#[0-9a-f]{6}$/);
    assert.notEqual(rows[1].colour, rows[2].colour, 'labels 1 and 2 take distinct colours');
    const linear = (hex) => page.evaluate(async (h) => (await import('/js/util.js')).hexToLinear(h), hex);

    // The scene document and the frame's answer.
    let labelsDoc = lastScene(rec).volume.labels;
    assert.equal(labelsDoc.id, labelId);
    assert.equal(lastScene(rec).volume.id, volumeId);
    assert.deepEqual(labelsDoc.table, [
      { label: 0, visible: false },
      { label: 1, visible: true, color: await linear(rows[1].colour), opacity: 1 },
      { label: 2, visible: true, color: await linear(rows[2].colour), opacity: 1 },
    ]);
    const answer = await rec.renders.filter((r) => r.scene.image.format === 'png').at(-1).request.response();
    assert.equal(answer.headers()['x-penumbra-label-slots'], '4', '1 + the table\'s 3 entries');
    const stat = () => page.locator('#frame-stats tr[data-header="X-Penumbra-Label-Slots"] td:last-child').textContent();
    assert.equal((await stat()).trim(), '4');
    assert.ok(frame.foreground > 0.02, `both labels are drawn (${frame.foreground})`);
    await page.locator('#panel-labels').screenshot({ path: path.join(ARTIFACTS, '12-labels-panel.png') });
    await shot(page, '12-labels');

    // Label 2 hidden: it leaves the frame (the right ball), the document says so.
    const both = frame;
    await page.locator('#label-2-visible').uncheck();
    frame = await fullFrameAfter(page, frame.seq);
    labelsDoc = lastScene(rec).volume.labels;
    assert.equal(labelsDoc.table.find((e) => e.label === 2).visible, false);
    assert.equal(labelsDoc.table.find((e) => e.label === 1).visible, true);
    const d = difference(both, frame);
    assert.ok(d > 0.01, `hiding label 2 changed the frame (${d} of its pixels)`);
    assert.ok(frame.foreground < both.foreground, 'less is drawn without label 2');
    await shot(page, '12b-label-2-hidden');

    // Label 1 recoloured: the colour reaches the document (linear) and the frame.
    await page.locator('#label-1-color').fill('#00ff00');
    const green = await fullFrameAfter(page, frame.seq);
    assert.deepEqual(lastScene(rec).volume.labels.table.find((e) => e.label === 1).color, [0, 1, 0]);
    assert.ok(difference(frame, green) > 0.01, 'the colour changed the frame');

    // Hide all, show all (every label but the background), then no label map at all.
    await page.locator('#labels-hide-all').click();
    frame = await fullFrameAfter(page, green.seq);
    assert.ok(lastScene(rec).volume.labels.table.every((e) => e.visible === false));
    assert.ok(frame.foreground < 0.01, `nothing is drawn with every label hidden (${frame.foreground})`);
    await page.locator('#labels-show-all').click();
    frame = await fullFrameAfter(page, frame.seq);
    assert.deepEqual(lastScene(rec).volume.labels.table.map((e) => e.visible), [false, true, true]);
    await page.locator('#labels-map').selectOption('');
    frame = await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).volume.labels, undefined);
    assert.equal(await page.locator('#frame-stats tr[data-header="X-Penumbra-Label-Slots"]').count(), 0);
    assert.equal(await page.locator('#labels-list .label-row').count(), 0);
    assert.deepEqual(rec.errors, [], 'console errors');
    assert.equal(await maxInflight(page), 1);
  });
});

describe('DICOM SEG label maps (?grid= the volume shown)', () => {
  let rec, page, fixtures;
  before(async () => {
    // A 6-slice 128×128 CT series and a SEG drawn on it (segment 1 "Tumour", 3 "Vessel").
    fixtures = fs.mkdtempSync(path.join(os.tmpdir(), 'penumbra-seg-'));
    execFileSync('/usr/bin/python3', [path.join(repo, 'tests', 'data', 'make_format_fixtures.py'), fixtures]);
    rec = await openPage(browser, daemon.url);
    page = rec.page;
  });
  after(async () => {
    await rec.context.close();
    fs.rmSync(fixtures, { recursive: true, force: true });
  });

  const seg = () => path.join(fixtures, 'ct_series_seg.dcm');
  // The page's upload of a file (POST /v1/volumes?upload=<name>): its URL and, once the page
  // says `said`, the stored volume's metadata (the daemon's record of the name has its id;
  // Chromium's own copy of the answer's body may be gone by then).
  const uploadThroughPage = async (file, said) => {
    const posted = page.waitForRequest((r) => r.method() === 'POST' && new URL(r.url()).pathname === '/v1/volumes');
    await page.locator('#volume-file').setInputFiles(file);
    const url = new URL((await posted).url());
    await message(said);
    const record = await (await fetch(`${daemon.url}/v1/volumes/${url.searchParams.get('upload')}`)).json();
    assert.equal(record.state, 'stored', JSON.stringify(record));
    const meta = await (await fetch(`${daemon.url}/v1/volumes/${record.ids[0]}`)).json();
    return { url, meta };
  };
  const message = (pattern) => page.waitForFunction((source) =>
    new RegExp(source).test(document.getElementById('message-text').textContent), pattern.source, { timeout: 60000 });
  // Linear sRGB in [0, 1] -> 8-bit sRGB, as a colour swatch holds it.
  const srgb8 = (c) => 255 * (c <= 0.0031308 ? 12.92 * c : 1.055 * Math.pow(c, 1 / 2.4) - 0.055);
  const channels = (hex) => [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16));

  test('a SEG uploaded while its CT is shown: on the CT\'s grid, the labels named and coloured', { timeout: 180000 }, async () => {
    const r = await fetch(`${daemon.url}/v1/volumes`, { method: 'POST', body: fs.readFileSync(path.join(fixtures, 'ct_series.zip')) });
    assert.ok(r.ok, `CT upload: ${r.status}`);
    const ct = await r.json();
    assert.ok(ct.patient, 'the CT has patient geometry');
    await page.goto(`${daemon.url}/?size=${SIZE}&volume=${ct.id}`);
    let frame = await fullFrameAfter(page, 0);
    assert.equal(lastScene(rec).volume.id, ct.id);
    // Explicit quality: an error target asks lavapipe for more than a test's frame may take
    // with opaque labels in this thin (6-slice) volume.
    await page.locator('input[name="q-mode"][value="explicit"]').check();
    await page.locator('#q-slices').fill('96');
    await page.locator('#q-light').fill('64');
    await page.locator('#q-light').dispatchEvent('change');
    await page.waitForFunction(() => window.penumbra.state.quality.light === 64);
    frame = await fullFrameAfter(page, frame.seq);
    assert.deepEqual([lastScene(rec).quality.slices, lastScene(rec).quality.light_resolution], [96, 64]);
    const rendersBefore = rec.renders.length;

    const { url, meta } = await uploadThroughPage(seg(),
      /Uploaded ct_series_seg\.dcm: a DICOM SEG of 2 segments, placed on the volume's grid as its label map\./);
    assert.equal(url.searchParams.get('grid'), ct.id, 'the SEG goes onto the CT shown');
    assert.ok(url.searchParams.get('upload'), 'still a named upload');
    assert.deepEqual(meta.dims, ct.dims, 'placed on the CT\'s grid');
    // The labels panel has the new map chosen, with its labels listed; the CT stays shown.
    await page.waitForFunction((id) => document.getElementById('labels-map').value === 'id:' + id &&
      document.querySelector('#labels-list .label-row[data-label="3"]'), meta.id, { timeout: 60000 });
    frame = await fullFrameAfter(page, frame.seq);
    assert.equal(await page.locator('#message').getAttribute('data-kind'), 'info');
    assert.equal(await page.locator('#volume-select').inputValue(), 'id:' + ct.id);
    assert.ok(rec.renders.slice(rendersBefore).every((x) => x.scene.volume.id === ct.id),
              'no frame of the label map as a volume');
    const volume = lastScene(rec).volume;
    assert.equal(volume.id, ct.id);
    assert.equal(volume.labels.id, meta.id);

    const segment = (label) => meta.segments.find((s) => s.label === label);
    assert.deepEqual(meta.segments.map((s) => [s.label, s.name]), [[1, 'Tumour'], [3, 'Vessel']]);
    const rows = await page.locator('#labels-list .label-row').evaluateAll((rs) => rs.map((r) => ({
      label: Number(r.dataset.label), name: r.querySelector('.label-name').textContent,
      colour: r.querySelector('input[type="color"]').value, title: r.title,
    })));
    assert.deepEqual(rows.map((x) => x.label), [0, 1, 3]);
    const row = (label) => rows.find((x) => x.label === label);
    assert.match(row(1).name, /Tumour/);
    assert.match(row(3).name, /Vessel/);
    assert.doesNotMatch(row(0).name, /Tumour|Vessel/);
    for (const label of [1, 3]) {
      const want = segment(label).color.map(srgb8), got = channels(row(label).colour);
      got.forEach((c, i) => assert.ok(Math.abs(c - want[i]) <= 1,
                                      `label ${label}'s swatch ${row(label).colour}, the segment's colour ${want}`));
    }
    // Where Tumour lies under Vessel, its row says how much of it is drawn as label 3.
    assert.ok(segment(1).hidden_voxels > 0, 'the fixture\'s segments overlap');
    assert.match(row(1).title, new RegExp(`^${segment(1).hidden_voxels.toLocaleString('en-US')} voxels shown as label 3`));
    assert.equal(row(3).title, '');

    // The scene's table: the names, and the segments' colours (linear).
    const table = volume.labels.table;
    for (const label of [1, 3]) {
      const entry = table.find((e) => e.label === label);
      assert.ok(entry, `label ${label} in the table`);
      assert.equal(entry.name, segment(label).name);
      assert.equal(entry.visible, true);
      entry.color.forEach((c, i) => assert.ok(Math.abs(c - segment(label).color[i]) < 1e-2,
                                              `label ${label}'s colour ${entry.color}, the segment's ${segment(label).color}`));
    }
    assert.equal(table.find((e) => e.label === 0).name, undefined, 'no segment, no name');
    const rendered = await rec.renders.filter((x) => x.scene.image.format === 'png').at(-1).request.response();
    assert.equal(rendered.status(), 200, 'the daemon takes the named table');
    await page.locator('#panel-labels').screenshot({ path: path.join(ARTIFACTS, '12c-seg-labels-panel.png') });
    assert.deepEqual(rec.errors, [], 'console errors');
    assert.equal(await maxInflight(page), 1);
  });

  test('a SEG uploaded while a builtin is shown: on its own grid, and the message says so', { timeout: 180000 }, async () => {
    let frame = await frameState(page);
    await page.locator('#volume-select').selectOption('builtin:sphere:64');
    frame = await fullFrameAfter(page, frame.seq);
    assert.deepEqual(lastScene(rec).volume, { builtin: 'sphere', size: 64 });

    const { url, meta } = await uploadThroughPage(seg(),
      /Uploaded ct_series_seg\.dcm: a DICOM SEG of 2 segments, 128×128×4 uint8, loaded on its own grid/);
    assert.equal(url.searchParams.has('grid'), false, 'no grid to place it on');
    assert.deepEqual(meta.dims, [128, 128, 4], 'the SEG\'s own grid: its frames stacked');
    assert.match(await page.locator('#message-text').textContent(), /may not match the dims/);
    // Stored as a volume of its own, it is shown as any upload is.
    await page.waitForFunction((id) => window.penumbra.state.volume.ref.id === id, meta.id, { timeout: 60000 });
    frame = await fullFrameAfter(page, frame.seq);
    assert.equal(lastScene(rec).volume.id, meta.id);
    assert.deepEqual(rec.errors, [], 'console errors');
  });
});

describe('time series (volume.series)', () => {
  let rec, page;
  before(async () => {
    rec = await openPage(browser, daemon.url);
    page = rec.page;
  });
  after(async () => {
    await rec.context.close();
  });

  // Six 32³ uint8 frames uploaded raw: a ball at the centre whose radius grows frame by frame
  // (3, 5, ... 13 voxels), so that every frame draws differently.
  const n = 32;
  const ball = (radius) => {
    const bytes = Buffer.alloc(n * n * n);
    for (let z = 0; z < n; z++) for (let y = 0; y < n; y++) for (let x = 0; x < n; x++) {
      const d = Math.hypot(x - 15.5, y - 15.5, z - 15.5);
      bytes[(z * n + y) * n + x] = Math.round(255 * Math.min(1, Math.max(0, 1 - (d - radius) / 4)));
    }
    return bytes;
  };
  const upload = async (bytes) => {
    const r = await fetch(`${daemon.url}/v1/volumes?dims=${n},${n},${n}&dtype=uint8`,
                          { method: 'POST', body: bytes, headers: { 'Content-Type': 'application/octet-stream' } });
    assert.ok(r.ok, `upload: ${r.status} ${await r.clone().text()}`);
    return (await r.json()).id;
  };
  const isFrame = (request) => request.url().endsWith('/v1/render') && request.method() === 'POST' &&
    JSON.parse(request.postData()).image.format === 'png';
  const idle = () => page.waitForFunction(() => {
    const p = window.penumbra;
    return p.series.idle && !p.scheduler.inflight && !p.scheduler.wanted;
  }, null, { timeout: 60000, polling: 50 });
  let ids = [];

  test('?series= opens a series: the time slider, the frame in the scene, play and pause', { timeout: 300000 }, async () => {
    for (let k = 0; k < 6; k++) ids.push(await upload(ball(3 + 2 * k)));
    await page.goto(`${daemon.url}/?size=${SIZE}&series=${ids.join(',')}`);
    let frame = await fullFrameAfter(page, 0);
    assert.deepEqual(lastScene(rec).volume, { series: ids, index: 0 });
    const slider = page.locator('#series-index');
    assert.equal(await slider.isVisible(), true, 'the time slider is shown');
    assert.deepEqual([await slider.getAttribute('min'), await slider.getAttribute('max'), await slider.inputValue()],
                     ['0', '5', '0']);
    assert.equal((await page.locator('#series-frame').textContent()).trim(), 'frame 1 / 6');
    assert.ok(frame.foreground > 0.001, `frame 0's ball is drawn (${frame.foreground})`);
    assert.equal(await page.locator('#frame-stats tr[data-header="X-Penumbra-Upload-Ms"]').count(), 1,
                 'the upload time is in the stats table');

    // The slider moved to frame 3: previews, then its full frame; the scene names the list and
    // the index, not a volume id.
    await slider.fill('3');
    const third = await fullFrameAfter(page, frame.seq);
    const volume = lastScene(rec).volume;
    assert.equal(volume.index, 3);
    assert.deepEqual(volume.series, ids);
    assert.equal('id' in volume, false, 'no volume.id with a series');
    assert.equal((await page.locator('#series-frame').textContent()).trim(), 'frame 4 / 6');
    const d = difference(frame, third);
    assert.ok(d > 0.01, `frame 3 (a larger ball) differs from frame 0 (${d} of the pixels)`);
    assert.ok(third.foreground > frame.foreground, 'the larger ball covers more of the frame');
    await page.locator('#panel-series').screenshot({ path: path.join(ARTIFACTS, '13-series-panel.png') });
    await shot(page, '13-series-frame-3');

    // Play: full frames of the next indices, looping, each asked for once the previous one is
    // drawn and no sooner than PLAY_MS after it; the daemon had prefetched each, so none
    // waited on an upload.
    await idle();
    const answered = [], asked = [];
    let enough;
    const three = new Promise((resolve) => { enough = resolve; });
    // When the browser sent each frame (its own clock, not this process's: request events reach
    // the test late by as much as a loaded machine delays them).
    const onRequest = () => {};
    const onResponse = (r) => {
      if (!isFrame(r.request())) return;
      asked.push({ at: r.request().timing().startTime, index: JSON.parse(r.request().postData()).volume.index });
      answered.push({ index: JSON.parse(r.request().postData()).volume.index, status: r.status(),
                      upload: r.headers()['x-penumbra-upload-ms'], cache: r.headers()['x-penumbra-cache'] });
      if (answered.length >= 3) enough();
    };
    page.on('request', onRequest);
    page.on('response', onResponse);
    const previews = rec.renders.filter((r) => r.scene.image.format === 'jpeg').length;
    await page.locator('#series-play').click();
    await page.locator('#series-play[data-state="playing"]').waitFor();
    assert.equal((await page.locator('#series-play').textContent()).trim(), 'pause');
    await three;
    assert.deepEqual(answered.slice(0, 3).map((a) => a.index), [4, 5, 0], 'consecutive frames, looping');
    assert.ok(answered.every((a) => a.status === 200), JSON.stringify(answered));
    // A frame the daemon's frame cache answers (frame 0 again, after the loop) waited on
    // nothing, though it repeats the headers of its first render (upload time included).
    for (const a of answered.slice(1))
      assert.ok(Number(a.upload) === 0 || a.cache === 'hit', `frame ${a.index} waited on an upload: ${JSON.stringify(answered)}`);
    for (let i = 1; i < asked.length; i++)
      assert.ok(asked[i].at - asked[i - 1].at >= 90, `frames asked for ${asked[i].at - asked[i - 1].at} ms apart`);
    assert.equal(rec.renders.filter((r) => r.scene.image.format === 'jpeg').length, previews, 'no previews while playing');

    // Pause: the frame in flight (if any) ends, and nothing more is asked for.
    await page.locator('#series-play').click();
    await page.locator('#series-play[data-state="paused"]').waitFor();
    await idle();
    frame = await fullFrameAfter(page, 0);
    const count = rec.renders.length;
    const shown = await page.evaluate(() => window.penumbra.series.index);
    assert.equal(await slider.inputValue(), String(shown), 'the slider follows playback');
    assert.equal((await page.locator('#series-frame').textContent()).trim(), `frame ${shown + 1} / 6`);
    assert.equal(lastScene(rec).volume.index, shown);
    // Nothing to wait for: no request may come. Longer than a playback step and the settle delay.
    await page.waitForTimeout(600);
    assert.equal(rec.renders.length, count, 'no frame asked for once paused');
    assert.equal(await page.evaluate(() => window.penumbra.series.idle), true);
    page.off('request', onRequest);
    page.off('response', onResponse);
    assert.deepEqual(rec.errors, [], 'console errors');
    assert.equal(await maxInflight(page), 1);
  });

  test('a series of the stored volumes with this volume\'s dims', { timeout: 120000 }, async () => {
    const before = await frameState(page);
    const stored = await (await fetch(`${daemon.url}/v1/volumes`)).json();
    const same = stored.filter((v) => v.dims.join() === [n, n, n].join()).map((v) => v.id);
    const shownId = ids[await page.evaluate(() => window.penumbra.series.index)];
    await page.locator('#series-make').click();
    await page.waitForFunction((k) => window.penumbra.series.ids.length === k, same.length);
    const frame = await fullFrameAfter(page, before.seq);
    const volume = lastScene(rec).volume;
    assert.deepEqual(volume.series, same, 'every stored 32³ volume, in the order GET /v1/volumes lists them');
    assert.equal(volume.index, same.indexOf(shownId), 'the frame shown stays shown');
    assert.equal(await page.locator('#series-index').getAttribute('max'), String(same.length - 1));
    assert.ok(difference(before, frame) < 0.01, 'the same volume is drawn');
    assert.deepEqual(rec.errors, [], 'console errors');
  });

  const example4d = '/usr/lib/python3/dist-packages/nibabel/tests/data/example4d.nii.gz';
  test('a 4-D NIfTI uploaded through the page opens as a time series', { timeout: 180000, skip: !fs.existsSync(example4d) && 'no nibabel test data' }, async () => {
    const before = await frameState(page);
    await page.locator('#volume-file').setInputFiles(example4d);
    await page.waitForFunction(() => /time series of 2 volumes/.test(document.getElementById('message-text').textContent),
                               null, { timeout: 60000 });
    const frame = await fullFrameAfter(page, before.seq, 120000);
    const volume = lastScene(rec).volume;
    assert.equal(volume.series.length, 2);
    assert.equal(volume.index, 0);
    const upload = (await rec.page.evaluate(() => window.penumbra.state.volume.info));
    assert.deepEqual(upload.dims, [128, 96, 24]);
    assert.equal(await page.locator('#series-index').getAttribute('max'), '1');
    assert.equal((await page.locator('#series-frame').textContent()).trim(), 'frame 1 / 2');
    assert.match(await page.locator('#message-text').textContent(), /nifti-1, a time series of 2 volumes of 128×96×24 /);
    assert.ok(frame.width === SIZE);
    assert.deepEqual(rec.errors, [], 'console errors');
  });
});

describe('upload progress (named uploads: GET /v1/volumes/<name> while the daemon decodes)', () => {
  let rec, page;
  before(async () => {
    rec = await openPage(browser, daemon.url);
    page = rec.page;
    await page.goto(`${daemon.url}/?size=${SIZE}`);
    await fullFrameAfter(page, 0);
  });
  after(async () => {
    await rec.context.close();
  });

  // A progress answer as the daemon writes it, for the upload `name`.
  const progress = (name, fields) => ({ upload: name, state: 'receiving', body_bytes: 0, received_bytes: 0,
                                        slices: 0, slices_written: 0, ids: [], elapsed_ms: 5, ...fields });
  const seenText = (pattern) => page.waitForFunction((source) =>
    (window.__texts['upload-text'] || []).some((t) => new RegExp(source).test(t)), pattern.source, { timeout: 30000 });
  const uploaded = (pattern) => page.waitForFunction((source) =>
    new RegExp(source).test(document.getElementById('message-text').textContent), pattern.source, { timeout: 60000 });

  test('the POST is named, the page polls the name: decoding, finishing, then stored', async () => {
    const dims = [20, 20, 24];
    const file = nrrdFile(dims, (x, y, z) => (x * 7 + y * 3 + z * 11) % 200);
    // While the POST is held (the daemon has not seen it): decoding 7 of 24 slices, then finishing.
    const up = await interceptUploads(page, (k, name) => progress(name, {
      state: k === 1 ? 'decoding' : 'finishing', body_bytes: file.length, received_bytes: file.length,
      slices: dims[2], slices_written: k === 1 ? 7 : dims[2] }));
    try {
      const texts = await recordTexts(page, 'upload-text');
      const before = await frameState(page);
      await page.locator('#volume-file').setInputFiles({ name: 'grid.nrrd', mimeType: 'application/octet-stream', buffer: file });
      await seenText(/grid\.nrrd: finishing/);
      up.release();
      await uploaded(/Uploaded grid\.nrrd/);
      const pollsAtAnswer = up.polls.length;
      await fullFrameAfter(page, before.seq);
      const id = lastScene(rec).volume.id;

      assert.equal(up.posts.length, 1);
      const name = up.posts[0].searchParams.get('upload');
      assert.match(name, /^web-[0-9a-z]+-[0-9a-z]+$/, 'the upload is named');
      assert.equal([...up.posts[0].searchParams.keys()].join(), 'upload', 'nothing else in the query');
      assert.equal(await page.locator('#upload').getAttribute('data-name'), name);
      assert.ok(up.polls.length >= 2 && up.polls.every((p) => p.name === name), `polls: ${JSON.stringify(up.polls)}`);
      const history = await texts();
      const at = (t) => history.indexOf(t);
      assert.ok(at('grid.nrrd: decoding 7 / 24 slices') >= 0, `decoding shown: ${JSON.stringify(history)}`);
      assert.ok(at('grid.nrrd: decoding 7 / 24 slices') < at('grid.nrrd: finishing'), JSON.stringify(history));
      assert.equal(history[history.length - 1], 'grid.nrrd: stored');
      assert.equal(await page.locator('#upload-progress').evaluate((p) => p.value), 1);
      // The daemon followed the same name, and still answers for it.
      const record = await (await fetch(`${daemon.url}/v1/volumes/${name}`)).json();
      assert.deepEqual({ ...record, elapsed_ms: 0 }, progress(name, {
        state: 'stored', body_bytes: file.length, received_bytes: file.length, slices: dims[2],
        slices_written: dims[2], ids: [id], elapsed_ms: 0 }));
      for (const answer of up.daemon) assert.equal(answer.upload, name);
      // No poll once the upload answered (one already under way may end), none left running.
      assert.ok(up.polls.length <= pollsAtAnswer + 1, `${up.polls.length} polls, ${pollsAtAnswer} when it answered`);
      assert.equal(await page.locator('#upload').getAttribute('data-watching'), 'false');
      assert.deepEqual(rec.errors, [], 'console errors');
    } finally {
      await up.stop();
    }
  });

  test('the name joins ?volume=all (the volume counted) and the raw fields', { timeout: 120000 }, async () => {
    const dims = [16, 16, 8, 2];
    const file = nifti4dFile(dims, (x, y, z, t) => (x + 2 * y + 5 * z + 90 * t) % 256);
    const up = await interceptUploads(page, (k, name) => progress(name, {
      state: 'decoding', body_bytes: file.length, received_bytes: file.length, slices: dims[2],
      slices_written: k === 1 ? 3 : 5, ids: k === 1 ? [] : ['a'.repeat(64)] }));
    try {
      const texts = await recordTexts(page, 'upload-text');
      await page.locator('#volume-file').setInputFiles({ name: 'pair.nii', mimeType: 'application/octet-stream', buffer: file });
      await seenText(/pair\.nii: volume 2 of 2: decoding 5 \/ 8 slices/);
      up.release();
      await uploaded(/Uploaded pair\.nii: .*a time series of 2 volumes/);
      const query = up.posts[0].searchParams;
      assert.equal(query.get('volume'), 'all');
      const name = query.get('upload');
      assert.match(name, /^web-/);
      assert.ok(up.polls.every((p) => p.name === name));
      assert.ok((await texts()).includes('pair.nii: volume 1 of 2: decoding 3 / 8 slices'), JSON.stringify(await texts()));
      const record = await (await fetch(`${daemon.url}/v1/volumes/${name}`)).json();
      assert.equal(record.state, 'stored');
      await page.waitForFunction(() => window.penumbra.series.ids.length === 2);
      assert.deepEqual(record.ids, await page.evaluate(() => window.penumbra.series.ids), 'the series is the volumes stored');
    } finally {
      await up.stop();
    }

    // Raw fields: dims and dtype, then the name (nothing held: the daemon answers as it may).
    await page.locator('details.raw summary').click();
    await page.locator('#raw-dims').fill('12, 10, 6');
    await page.locator('#raw-dtype').selectOption('uint8');
    const posted = page.waitForRequest((r) => r.method() === 'POST' && new URL(r.url()).pathname === '/v1/volumes');
    const raw = Buffer.alloc(12 * 10 * 6, 0);
    raw.forEach((_, i) => { raw[i] = (i * 13) % 251; });
    await page.locator('#volume-file').setInputFiles({ name: 'cells.raw', mimeType: 'application/octet-stream', buffer: raw });
    const query = new URL((await posted).url()).searchParams;
    await uploaded(/Uploaded cells\.raw: raw 12×10×6 uint8/);
    assert.equal(query.get('dims'), '12,10,6');
    assert.equal(query.get('dtype'), 'uint8');
    assert.match(query.get('upload'), /^web-/);
    assert.notEqual(query.get('upload'), up.posts[0].searchParams.get('upload'), 'a name per upload');
    await page.locator('#raw-dims').fill('');
    await page.locator('#raw-dtype').selectOption('');
    assert.deepEqual(rec.errors, [], 'console errors');
  });
});

describe('a daemon with a token', () => {
  let tokenDaemon, rec;
  before(async () => {
    tokenDaemon = await startDaemon(['--token', 'open-sesame']);
    rec = await openPage(browser, tokenDaemon.url);
  });
  after(async () => {
    await rec.context.close();
    await tokenDaemon.stop();
  });

  test('the page loads without the token, asks for it, and works once it is given', async () => {
    const page = rec.page;
    rec.expectedFailures.push('/v1/');
    await page.goto(`${tokenDaemon.url}/?size=${SIZE}`);
    await page.waitForFunction(() => /access token/.test(document.getElementById('message-text').textContent));
    assert.equal(await page.locator('#connection').textContent(), 'token needed');
    await shot(page, '11-token-needed');
    await page.locator('#token').fill('open-sesame');
    await page.locator('#token').press('Enter');
    const frame = await fullFrameAfter(page, 0);
    assert.ok(frame.foreground > 0.05, 'a frame of the builtin cloud');
    assert.equal(await page.locator('#message').isHidden(), true, 'the message is gone');
    assert.deepEqual(lastScene(rec).volume, { builtin: 'cloud', size: 64 });
    // ?token= works too, and leaves the address bar.
    const second = await rec.context.newPage();
    await second.goto(`${tokenDaemon.url}/?size=${SIZE}&token=open-sesame`);
    await second.waitForFunction(() => document.getElementById('frame').dataset.kind === 'full', null, { timeout: 60000 });
    assert.ok(!second.url().includes('token='), 'the token is removed from the URL');
    assert.deepEqual(rec.errors.filter((e) => !e.includes('/v1/')), []);
  });
});
