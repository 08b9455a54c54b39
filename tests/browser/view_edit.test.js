// prism view on a read + grade graph of an EXR whose floats the test wrote itself: a layer's
// pixels and probe, a grade edit, an invalid value, and two pages on one server.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {writeExr} = require('./exr');

const W = 24, H = 16;

// sRGB's encoding, which the shipped OCIO config's display transform is (data/ocio/config.ocio).
function srgb8(v) {
  v = Math.min(1, Math.max(0, v));
  const e = v <= 0.0031308 ? 12.92 * v : 1.055 * Math.pow(v, 1 / 2.4) - 0.055;
  return Math.round(e * 255);
}

function makePlate(dir) {
  const ch = {};
  const plane = (f) => Float32Array.from({length: W * H}, (_, i) => Math.fround(f(i % W, Math.floor(i / W))));
  ch.R = plane((x, y) => 0.5);
  ch.G = plane((x, y) => 0.25);
  ch.B = plane((x, y) => 0.125);
  ch.A = plane(() => 1);
  // Values with all of a float's digits, different in every pixel and channel.
  ch['diffuse.R'] = plane((x, y) => 0.013 + 0.0371 * x + 0.00731 * y + 1e-7 * Math.sin(x * y));
  ch['diffuse.G'] = plane((x, y) => 0.77 - 0.0213 * x + 0.0117 * y);
  ch['diffuse.B'] = plane((x, y) => 0.3 + 0.2 * Math.sin(0.7 * x + 0.3 * y));
  ch['depth.Z'] = plane((x, y) => 2 + 0.1 * x + 0.05 * y);
  writeExr(path.join(dir, 'plate.exr'), W, H, ch);
  fs.writeFileSync(path.join(dir, 'graph.json'), JSON.stringify({
    prism_graph: 1,
    nodes: {
      plate: {op: 'read', file: 'plate.exr'},
      graded: {op: 'grade', input: 'plate', gain: 1},
      out: {op: 'write', input: 'graded', file: 'graded.exr'},
    },
  }));
  return ch;
}

// The screen position of pixel (x, y)'s centre, and the probe at it once the page has it.
async function hover(page, x, y) {
  const at = await page.evaluate((x, y) => {
    const r = document.getElementById('canvas').getBoundingClientRect(), s = window.prismView;
    return {x: r.left + s.panX + (x + 0.5) * s.zoom, y: r.top + s.panY + (y + 0.5) * s.zoom};
  }, x, y);
  // From outside the image, so that the move to the pixel is a move and its probe is new.
  await page.evaluate(() => { window.prismView.probe = null; });
  await page.mouse.move(1, 1);
  await page.mouse.move(at.x, at.y);
  await page.waitForFunction((x, y) => { const p = window.prismView.probe; return p && p.x === x && p.y === y; }, {}, x, y);
}

function probeValue(page, channel) {
  return page.$eval(`#probe tr[data-channel="${channel}"] td:last-child`, (td) => Number(td.textContent));
}

async function shown(page) {
  return page.evaluate(() => {
    const p = window.prismView.shown;
    return {version: p.version, node: p.node, pixels: Array.from(p.pixels), width: p.width, height: p.height};
  });
}

async function setColour(page, param, component, value) {
  await page.$eval(`#params [data-param="${param}"] input[data-component="${component}"]`, (el, v) => {
    el.value = String(v);
    el.dispatchEvent(new Event('change'));
  }, value);
}

test('layer pixels and probe, a grade edit, an invalid value, two pages', async () => {
  const dir = h.tempDir('edit');
  const ch = makePlate(dir);
  const view = await h.startView([path.join(dir, 'graph.json'), '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.clickNode(page, 'plate');
    await h.waitForPicture(page, 'plate');
    assert.deepStrictEqual((await page.$$eval('#layer option', (os) => os.map((o) => o.value))).sort(), ['beauty', 'depth', 'diffuse']);
    await page.select('#layer', 'diffuse');
    await page.waitForFunction(() => window.prismView.pictures.a.query.layer === 'diffuse');
    await page.click('#one');

    // Every pixel on screen is the layer's floats through the display transform.
    const before = await shown(page);
    assert.strictEqual(before.width, W);
    for (let i = 0; i < W * H; ++i)
      ['diffuse.R', 'diffuse.G', 'diffuse.B'].forEach((c, k) => {
        assert.ok(Math.abs(before.pixels[4 * i + k] - srgb8(ch[c][i])) <= 1, `pixel ${i} ${c}`);
      });
    // ... and what the visible canvas holds at 1:1 is that picture.
    const onScreen = await page.evaluate((x, y) => {
      const s = window.prismView;
      return Array.from(document.getElementById('canvas').getContext('2d').getImageData(s.panX + x, s.panY + y, 1, 1).data);
    }, 7, 5);
    assert.deepStrictEqual(onScreen.slice(0, 3), before.pixels.slice(4 * (5 * W + 7), 4 * (5 * W + 7) + 3));

    const x = 13, y = 9, i = y * W + x;
    await hover(page, x, y);
    for (const c of ['diffuse.R', 'diffuse.G', 'diffuse.B', 'depth.Z', 'R', 'A'])
      assert.ok(Math.abs(await probeValue(page, c) - ch[c][i]) <= 1e-6, `probe ${c}`);

    // A grade's gain: the image and the probe follow.
    await h.clickNode(page, 'graded');
    await h.waitForPicture(page, 'graded');
    const v0 = (await shown(page)).version;
    await setColour(page, 'gain', 'r', 2);
    await h.waitForPicture(page, 'graded', v0 + 1);
    await hover(page, x, y);
    const graded = await probeValue(page, 'diffuse.R');
    assert.ok(Math.abs(graded - Math.fround(2 * ch['diffuse.R'][i])) <= 1e-6, `graded probe ${graded}`);
    assert.ok(Math.abs(graded - ch['diffuse.R'][i]) > 1e-3, 'the probe changed');
    const after = await shown(page);
    assert.ok(Math.abs(after.pixels[4 * i] - srgb8(2 * ch['diffuse.R'][i])) <= 1);
    assert.notStrictEqual(after.pixels[4 * i], before.pixels[4 * i], 'the pixel changed');
    assert.strictEqual(after.pixels[4 * i + 1], before.pixels[4 * i + 1], 'green kept its gain of 1');

    // An invalid value: the validator's message in the page, the last good image kept.
    await page.$eval('#params [data-param="gamma"] input[data-component="r"]', (el) => {
      el.value = '-1';
      el.dispatchEvent(new Event('change'));
    });
    await page.waitForSelector('#error:not([hidden])');
    const message = await page.$eval('#error', (e) => e.textContent);
    assert.match(message, /node 'graded'/);
    assert.match(message, /gamma/);
    const kept = await shown(page);
    assert.strictEqual(kept.version, after.version);
    assert.deepStrictEqual(kept.pixels, after.pixels);

    // Two pages on one server see one graph: an edit in either shows in the other.
    const page2 = await h.openPage(browser, view.url);
    await h.clickNode(page2, 'graded');
    await h.waitForPicture(page2, 'graded');
    await page2.select('#layer', 'diffuse');
    await page2.waitForFunction(() => window.prismView.pictures.a.query.layer === 'diffuse');
    const gainIn = (p) => p.$eval('#params [data-param="gain"] input[data-component="r"]', (el) => Number(el.value));
    assert.strictEqual(await gainIn(page2), 2);
    assert.deepStrictEqual((await shown(page2)).pixels, after.pixels);
    await setColour(page2, 'gain', 'r', 3);
    // The first page is a background tab now, where requestAnimationFrame never fires: poll.
    await page.waitForFunction(() => {
      const el = document.querySelector('#params [data-param="gain"] input[data-component="r"]');
      return el && Number(el.value) === 3;
    }, {timeout: 20000, polling: 100});
    await page.waitForFunction(() => window.prismView.shown.version === window.prismView.version, {polling: 100});
    const v1 = await page.evaluate(() => window.prismView.version), v2 = await page2.evaluate(() => window.prismView.version);
    assert.strictEqual(v1, v2);
    assert.deepStrictEqual((await shown(page)).pixels, (await shown(page2)).pixels);

    // A/B: flip shows B's picture at once, and the difference's mean is that of the floats.
    await page2.select('#nodeB', 'plate');
    await page2.waitForFunction(() => window.prismView.pictures.b && window.prismView.pictures.b.node === 'plate' &&
                                      !window.prismView.refreshing, {polling: 100});
    const graded3 = await shown(page2);
    await page2.click('#flip');
    assert.deepStrictEqual((await shown(page2)).pixels, before.pixels, 'flipped: the plate');
    await page2.click('#flip');
    assert.deepStrictEqual((await shown(page2)).pixels, graded3.pixels, 'flipped back');
    // Wipe: left of the line the screen shows A's picture, right of it B's.
    await page2.select('#compare', 'wipe');
    await page2.waitForFunction(() => !window.prismView.refreshing && window.prismView.pictures.b, {polling: 100});
    const wiped = await page2.evaluate(() => {
      const s = window.prismView, ctx = document.getElementById('canvas').getContext('2d');
      const at = (fx) => {  // the pixel at fx of the frame's width, on its middle row
        const x = Math.floor(fx * s.pictures.a.frameWidth), y = Math.floor(s.pictures.a.frameHeight / 2);
        const sx = Math.floor(s.panX + (x + 0.5) * s.zoom), sy = Math.floor(s.panY + (y + 0.5) * s.zoom);
        const i = 4 * (y * s.pictures.a.width + x);
        return {screen: Array.from(ctx.getImageData(sx, sy, 1, 1).data),
                a: Array.from(s.pictures.a.pixels.slice(i, i + 4)), b: Array.from(s.pictures.b.pixels.slice(i, i + 4))};
      };
      return {wipe: s.wipe, left: at(0.25), right: at(0.75)};
    });
    assert.strictEqual(wiped.wipe, 0.5);
    assert.notDeepStrictEqual(wiped.left.a, wiped.left.b, 'A and B differ there');
    assert.deepStrictEqual(wiped.left.screen, wiped.left.a, 'left of the wipe: A');
    assert.deepStrictEqual(wiped.right.screen, wiped.right.b, 'right of the wipe: B');
    for (const [metric, f] of [['abs', (d) => Math.abs(d)], ['squared', (d) => d * d],
                               ['relative', (d, b) => Math.abs(d) / (Math.abs(b) + 0.01)]]) {
      await page2.select('#metric', metric);
      await page2.select('#compare', 'difference');
      await page2.waitForFunction((m) => {
        const s = window.prismView, d = s.pictures.difference;
        return d && d.query.metric === m && !s.refreshing && s.shown === d;
      }, {polling: 100}, metric);
      const text = await page2.$eval('#scaleMean', (e) => e.textContent);
      const mean = Number(text.match(/mean ([-0-9.e+]+)/)[1]);
      let expected = 0;
      for (let i = 0; i < W * H; ++i) {
        const r = ch['diffuse.R'][i];
        expected += f(Math.fround(3 * r) - r, r) / 3 / (W * H);  // G and B are equal in A and B
      }
      assert.ok(Math.abs(mean - expected) <= 1e-5 * Math.max(1, expected), `${metric}: mean ${mean}, expected ${expected}`);
      assert.ok(expected > 0);
      assert.strictEqual(await page2.$eval('#scale', (e) => e.hidden), false, 'the error scale is shown');
    }
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});
