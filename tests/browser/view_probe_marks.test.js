// The pinned probe and a dragged rectangle's mean (issue 29, item 3), on a read + grade graph of an
// EXR whose floats the test wrote itself: a click pins A's and B's values at a pixel, shift-drag
// averages them over a rectangle, and both are read again after each edit without the pointer
// moving.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {writeExr} = require('./exr');

const W = 24, H = 16;

function makePlate(dir) {
  const plane = (f) => Float32Array.from({length: W * H}, (_, i) => Math.fround(f(i % W, Math.floor(i / W))));
  const ch = {
    R: plane(() => 0.5), G: plane(() => 0.25), B: plane(() => 0.125), A: plane(() => 1),
    'diffuse.R': plane((x, y) => 0.013 + 0.0371 * x + 0.00731 * y + 1e-7 * Math.sin(x * y)),
    'diffuse.G': plane((x, y) => 0.77 - 0.0213 * x + 0.0117 * y),
    'diffuse.B': plane((x, y) => 0.3 + 0.2 * Math.sin(0.7 * x + 0.3 * y)),
  };
  writeExr(path.join(dir, 'plate.exr'), W, H, ch);
  fs.writeFileSync(path.join(dir, 'graph.json'), JSON.stringify({
    prism_graph: 1,
    nodes: {plate: {op: 'read', file: 'plate.exr'}, graded: {op: 'grade', input: 'plate', gain: 1},
            corner: {op: 'crop', input: 'plate', width: 8, height: 8, cut: true}},
  }));
  return ch;
}

// The screen position of pixel (x, y)'s centre.
const screenOf = (page, x, y) => page.evaluate((x, y) => {
  const r = document.getElementById('canvas').getBoundingClientRect(), s = window.prismView;
  return {x: r.left + s.panX + (x + 0.5) * s.zoom, y: r.top + s.panY + (y + 0.5) * s.zoom};
}, x, y);

const setGain = (page, v) => page.$eval('#params [data-param="gain"] input[data-component="r"]', (el, v) => {
  el.value = String(v);
  el.dispatchEvent(new Event('change'));
}, v);

// The table's A and B cells of a channel, as the page prints them.
const row = (page, table, channel) => page.$eval(`#${table} tr[data-channel="${channel}"]`,
  (tr) => [...tr.cells].slice(1).map((td) => Number(td.textContent)));

// Pinned and area values read at the picture of version `v` or later.
const readAt = (page, key, v) => page.waitForFunction((k, v) => {
  const m = window.prismView[k];
  return m && m.version >= v && !window.prismView.refreshing;
}, {timeout: 30000, polling: 100}, key, v);

function mean(values, r) {
  let sum = 0;
  for (let y = r.y; y < r.y + r.h; ++y) for (let x = r.x; x < r.x + r.w; ++x) sum += values[y * W + x];
  return sum / (r.w * r.h);
}

test('a pinned probe and a rectangle\'s mean, of A and B, read again after each edit', async () => {
  const dir = h.tempDir('marks');
  const ch = makePlate(dir);
  const view = await h.startView([path.join(dir, 'graph.json'), '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.clickNode(page, 'graded');
    await h.waitForPicture(page, 'graded');
    await page.select('#layer', 'diffuse');
    await page.waitForFunction(() => window.prismView.pictures.a.query.layer === 'diffuse', {polling: 100});
    await page.click('#one');
    for (let k = 0; k < 3; ++k) await page.keyboard.press('+');  // 8:1, a pixel is 8 px on screen
    assert.strictEqual(await page.evaluate(() => window.prismView.zoom), 8);
    assert.strictEqual(await page.$eval('#pinBox', (e) => e.hidden), true, 'nothing pinned yet');

    // A click pins pixel (13, 9).
    const px = 13, py = 9, i = py * W + px;
    const at = await screenOf(page, px, py);
    await page.mouse.click(at.x, at.y);
    await readAt(page, 'pinned', 0);
    let pinned = await page.evaluate(() => window.prismView.pinned);
    assert.deepStrictEqual([pinned.x, pinned.y], [px, py]);
    for (const c of ['diffuse.R', 'diffuse.G', 'diffuse.B'])
      assert.ok(Math.abs(pinned.a.values[c] - ch[c][i]) <= 1e-6, `pinned ${c}: ${pinned.a.values[c]} against ${ch[c][i]}`);
    assert.strictEqual(await page.$eval('#pinBox', (e) => e.hidden), false);
    assert.strictEqual(await page.$eval('#pinAt', (e) => e.textContent), `${px}, ${py}`);

    // B: the plate, beside A in the pinned table.
    await page.select('#nodeB', 'plate');
    await page.waitForFunction(() => { const p = window.prismView.pinned; return p && p.b && !window.prismView.refreshing; }, {polling: 100});

    // Shift-drag from pixel (2, 3) to (9, 7): the mean over those 8 x 5 pixels.
    const from = await screenOf(page, 2, 3), to = await screenOf(page, 9, 7);
    await page.keyboard.down('Shift');
    await page.mouse.move(from.x, from.y);
    await page.mouse.down();
    for (let k = 1; k <= 5; ++k) await page.mouse.move(from.x + (to.x - from.x) * k / 5, from.y + (to.y - from.y) * k / 5);
    await page.mouse.up();
    await page.keyboard.up('Shift');
    await readAt(page, 'areaMean', 0);
    const area = {x: 2, y: 3, w: 8, h: 5};
    let got = await page.evaluate(() => window.prismView.areaMean);
    assert.deepStrictEqual({x: got.x, y: got.y, w: got.w, h: got.h}, area);
    for (const c of ['diffuse.R', 'diffuse.G', 'diffuse.B']) {
      const want = mean(ch[c], area);
      assert.ok(Math.abs(got.a.values[c] - want) <= 1e-6, `mean ${c}: ${got.a.values[c]} against ${want}`);
      assert.ok(Math.abs(got.b.values[c] - want) <= 1e-6, `B's mean ${c}`);
    }
    // Not the pinned pixel's value nor one corner's: a mean.
    assert.ok(Math.abs(got.a.values['diffuse.R'] - ch['diffuse.R'][3 * W + 2]) > 1e-3);
    // The pin stayed where it was.
    assert.deepStrictEqual(await page.evaluate(() => [window.prismView.pin.x, window.prismView.pin.y]), [px, py]);

    // A grade edit: both are read again at the new picture, the pointer not moved; B keeps the plate's.
    const v0 = await page.evaluate(() => window.prismView.pictures.a.version);
    await setGain(page, 2);
    await h.waitForPicture(page, 'graded', v0 + 1);
    const v1 = await page.evaluate(() => window.prismView.pictures.a.version);
    await readAt(page, 'pinned', v1);
    await readAt(page, 'areaMean', v1);
    pinned = await page.evaluate(() => window.prismView.pinned);
    const r2 = Math.fround(2 * ch['diffuse.R'][i]);
    assert.ok(Math.abs(pinned.a.values['diffuse.R'] - r2) <= 1e-6, `pinned after the edit: ${pinned.a.values['diffuse.R']} against ${r2}`);
    assert.ok(Math.abs(pinned.b.values['diffuse.R'] - ch['diffuse.R'][i]) <= 1e-6, 'B as it was');
    const [shownA, shownB] = await row(page, 'pinned', 'diffuse.R');
    assert.ok(Math.abs(shownA - r2) <= 1e-6 && Math.abs(shownB - ch['diffuse.R'][i]) <= 1e-6, `the pinned table: ${shownA}, ${shownB}`);
    got = await page.evaluate(() => window.prismView.areaMean);
    const want2 = mean(ch['diffuse.R'].map((v) => Math.fround(2 * v)), area);
    assert.ok(Math.abs(got.a.values['diffuse.R'] - want2) <= 1e-6, `the mean after the edit: ${got.a.values['diffuse.R']} against ${want2}`);
    const [areaA] = await row(page, 'area', 'diffuse.R');
    assert.ok(Math.abs(areaA - want2) <= 1e-6, `the area table: ${areaA}`);

    // Undo is an evaluation too.
    await page.click('#undo');
    await page.waitForFunction((v) => window.prismView.pictures.a.version > v && !window.prismView.refreshing, {polling: 100}, v1);
    const v2 = await page.evaluate(() => window.prismView.pictures.a.version);
    await readAt(page, 'pinned', v2);
    pinned = await page.evaluate(() => window.prismView.pinned);
    assert.ok(Math.abs(pinned.a.values['diffuse.R'] - ch['diffuse.R'][i]) <= 1e-6, 'undone: the file\'s value again');

    // The server refuses a rectangle past the frame's edge, naming what it expected.
    const refused = await page.evaluate(async (W) => {
      const r = await fetch(`/api/probe?token=${new URLSearchParams(location.search).get('token')}&node=plate&x=20&y=0&w=${W}&h=1`);
      return {status: r.status, body: await r.json()};
    }, W);
    assert.strictEqual(refused.status, 400);
    assert.match(refused.body.error, /query 'w': expected a whole number of pixels from 1 to 4/);

    await page.click('#unpin');
    assert.strictEqual(await page.$eval('#pinBox', (e) => e.hidden), true);

    // A pin inside an 8 x 8 crop stays and reads the crop; shown a node whose frame is smaller than
    // where the rectangle reaches, the rectangle goes, not an error over the image.
    const near = await screenOf(page, 3, 2);
    await page.mouse.click(near.x, near.y);
    await readAt(page, 'pinned', 0);
    await h.clickNode(page, 'corner');
    await h.waitForPicture(page, 'corner');
    await page.waitForFunction(() => window.prismView.area === null && window.prismView.pinned && !window.prismView.refreshing, {polling: 100});
    pinned = await page.evaluate(() => window.prismView.pinned);
    assert.deepStrictEqual([pinned.x, pinned.y], [3, 2]);
    assert.ok(Math.abs(pinned.a.values['diffuse.R'] - ch['diffuse.R'][2 * W + 3]) <= 1e-6, 'the crop\'s pixel (3, 2) is the plate\'s');
    assert.strictEqual(await page.$eval('#areaBox', (e) => e.hidden), true);
    assert.strictEqual(await page.$eval('#error', (e) => e.hidden), true, await page.$eval('#error', (e) => e.textContent));
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});
