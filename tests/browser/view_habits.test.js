// prism view's viewer habits (issue 29, part of item 3): Nuke's keys (F fits, R G B A pick a
// channel, + and - zoom, X flips A and B, and with no B flipping keeps A on screen), and the view
// in the URL, so that a reload shows the same A, B, layer, channel, zoom and exposure.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {writeExr} = require('./exr');

const W = 24, H = 16;

function makeGraph(dir) {
  const plane = (f) => Float32Array.from({length: W * H}, (_, i) => f(i % W, Math.floor(i / W)));
  writeExr(path.join(dir, 'plate.exr'), W, H, {
    R: plane((x) => x / W), G: plane((x, y) => y / H), B: plane(() => 0.25), A: plane(() => 1),
    'diffuse.R': plane(() => 0.5), 'diffuse.G': plane(() => 0.5), 'diffuse.B': plane(() => 0.5),
  });
  fs.writeFileSync(path.join(dir, 'graph.json'), JSON.stringify({prism_graph: 1, nodes: {
    plate: {op: 'read', file: 'plate.exr'},
    graded: {op: 'grade', input: 'plate', gain: 2},
  }}));
}

const view = (page) => page.evaluate(() => {
  const s = window.prismView;
  return {a: s.a, b: s.b, zoom: s.zoom, panX: s.panX, panY: s.panY, flipped: s.flipped,
          layer: document.getElementById('layer').value, channel: document.getElementById('channel').value,
          exposure: document.getElementById('exposure').value, mode: s.pictures.a && s.pictures.a.mode,
          shownA: !!s.pictures.a, url: location.search};
});

// The centre pixel of the canvas as drawn, [r, g, b].
const centre = (page) => page.evaluate(() => {
  const c = document.getElementById('canvas');
  return Array.from(c.getContext('2d').getImageData(Math.floor(c.width / 2), Math.floor(c.height / 2), 1, 1).data.slice(0, 3));
});

test('keys as in Nuke, and the view restored from the URL', async () => {
  const dir = h.tempDir('habits');
  makeGraph(dir);
  const v = await h.startView([path.join(dir, 'graph.json'), '--out-dir', dir], {cwd: dir});
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, v.url);
    await h.clickNode(page, 'graded');
    await h.waitForPicture(page, 'graded');
    const fitted = await view(page);
    // X with no B: nothing to flip to, A stays on screen (it went blank).
    const before = await centre(page);
    await page.keyboard.press('x');
    assert.strictEqual((await view(page)).flipped, false);
    assert.deepStrictEqual(await centre(page), before, 'A still shown after X with no B');
    // + zooms in twice as far, - back, F fits again.
    await page.keyboard.press('+');
    assert.ok(Math.abs((await view(page)).zoom - 2 * fitted.zoom) < 1e-9);
    await page.keyboard.press('-');
    await page.keyboard.press('+');
    await page.keyboard.press('+');
    await page.keyboard.press('f');
    const refit = await view(page);
    assert.ok(Math.abs(refit.zoom - fitted.zoom) < 1e-9 && Math.abs(refit.panX - fitted.panX) < 1e-6, 'F fits');
    // R shows the red channel alone, R again all of them.
    await page.keyboard.press('r');
    await h.waitForPicture(page, 'graded');
    assert.strictEqual((await view(page)).channel, 'R');
    assert.strictEqual((await view(page)).mode, 'grey');
    await page.keyboard.press('r');
    await h.waitForPicture(page, 'graded');
    assert.strictEqual((await view(page)).channel, '');
    // With B set, X flips to it and back.
    await page.select('#nodeB', 'plate');
    await page.waitForFunction(() => window.prismView.pictures.b && !window.prismView.refreshing, {timeout: 30000});
    await page.keyboard.press('x');
    assert.strictEqual((await view(page)).flipped, true);
    const bCentre = await centre(page);
    assert.notDeepStrictEqual(bCentre, before, 'B (the plate, half as bright) on screen');
    await page.keyboard.press('x');
    assert.deepStrictEqual(await centre(page), before);

    // The view in the URL: a layer, a channel, an exposure and a zoom, then a reload.
    await page.select('#layer', 'diffuse');
    await page.evaluate(() => {
      const e = document.getElementById('exposure');
      e.value = '1.5';
      e.dispatchEvent(new Event('change'));
    });
    await h.waitForPicture(page, 'graded');
    await page.keyboard.press('+');
    const kept = await view(page);
    assert.match(kept.url, /a=graded/);
    await page.reload();
    await page.waitForSelector('body[data-ready="1"]', {timeout: 30000});
    await h.waitForPicture(page, 'graded');
    const restored = await view(page);
    for (const k of ['a', 'b', 'layer', 'channel', 'exposure'])
      assert.strictEqual(restored[k], kept[k], `${k} after a reload`);
    for (const k of ['zoom', 'panX', 'panY']) assert.ok(Math.abs(restored[k] - kept[k]) < 0.06, `${k} after a reload`);
    assert.ok(restored.url.includes(`token=${v.token}`), 'the token stays in the URL');

    // B with a layer of its own: A graded's beauty against B plate's diffuse (0.5 everywhere).
    await page.select('#layer', 'beauty');
    await page.select('#layerB', 'diffuse');
    await page.select('#compare', 'difference');
    await page.waitForFunction(() => {
      const s = window.prismView;
      return s.pictures.difference && !s.refreshing && !s.inFlight;
    }, {timeout: 30000});
    const mean = await page.evaluate(() => window.prismView.pictures.difference.mean);
    // |2 (R, G, B) - 0.5| averaged over the channels and the frame of the ramps written above.
    let expected = 0;
    for (let y = 0; y < H; ++y)
      for (let x = 0; x < W; ++x)
        expected += (Math.abs(2 * Math.fround(x / W) - 0.5) + Math.abs(2 * Math.fround(y / H) - 0.5) + Math.abs(2 * 0.25 - 0.5)) / 3;
    expected /= W * H;
    assert.ok(Math.abs(mean - expected) < 1e-6, `difference mean ${mean}, expected ${expected}`);
    // The probe shows A's value and B's side by side.
    const probed = await page.evaluate(async () => {
      await window.prismViewProbe(5, 3);
      const rows = [...document.querySelectorAll('#probe tr')].map((r) => [...r.cells].map((c) => c.textContent));
      return rows;
    });
    const red = probed.find((r) => r[0] === 'R');
    assert.ok(red, JSON.stringify(probed));
    assert.strictEqual(red[1], Math.fround(2 * Math.fround(5 / W)).toPrecision(9));
    assert.strictEqual(red[2], (0.5).toPrecision(9), 'B diffuse.R beside A R');
  } finally {
    await browser.close();
    await h.stopView(v);
  }
});
