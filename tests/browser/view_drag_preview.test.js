// prism view's drag preview (issue 28, item 4) on graphs/cycles_relight.json as shipped: with the
// pointer still down mid-drag of the key light, the picture on screen is the relight's preview (one
// shadow march, the last full bounce), the page says so, and it is not the whole recipe's picture
// of the same document; after the release the page asks for the full picture, says nothing, and
// that picture is `prism run`'s of the saved graph within 1/255.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {pngPixels, worstDifference} = require('./pictures');

// Idle: the picture on screen is of the server's latest document and nothing is out or waiting.
// With the pointer down this holds once the last move's preview is drawn (the page settles, and
// asks for the full picture, only after the release).
const idle = (page) => page.waitForFunction(() => {
  const s = window.prismView, a = s.pictures.a;
  return a && a.version === s.version && !s.inFlight && !s.pending && !s.refreshing;
}, {timeout: 60000, polling: 100});
// Where the key light's mark is, in the page's coordinates.
const keyOnScreen = (page) => page.evaluate(() => {
  const r = document.getElementById('canvas').getBoundingClientRect(), m = window.prismView.lightMarks.find((k) => !k.aim && !k.edge);
  return {x: r.left + m.sx, y: r.top + m.sy};
});
// What is on screen, read back from the canvas it was drawn into (not the page's bookkeeping).
const onScreen = (page) => page.evaluate(() => {
  const s = window.prismView, p = s.shown;
  return {version: p.version, preview: p.preview, proxy: p.proxy, same: p === s.pictures.a, width: p.width, height: p.height,
          quality: document.getElementById('quality').textContent, dragging: !!s.drag,
          pixels: Array.from(p.canvas.getContext('2d').getImageData(0, 0, p.width, p.height).data)};
});

test('mid-drag the Cycles key shows the drag preview, not the full picture; released, the full picture is prism run\'s', async (t) => {
  const dir = h.tempDir('drag-preview');
  const view = await h.startView([path.join(h.sourceDir, 'graphs/cycles_relight.json'), '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.clickNode(page, 'relit');
    await h.waitForPicture(page, 'relit');
    await page.select('#layer', 'beauty');
    await page.waitForFunction(() => window.prismView.pictures.a.query.layer === 'beauty', {polling: 100});
    // 1:1, so that no drag picture is a proxy: what differs below is the preview alone.
    await h.showLightsAtOneToOne(page, 'relit', true);
    await idle(page);
    const before = await onScreen(page);
    assert.ok(!before.preview && !before.proxy && before.quality === '', `opened: the full picture (${JSON.stringify({...before, pixels: undefined})})`);

    const start = await keyOnScreen(page);
    await page.mouse.move(start.x, start.y);
    await page.mouse.down();
    for (let k = 1; k <= 10; ++k) await page.mouse.move(start.x + 12 * k, start.y + 11 * k);
    // The pointer stays down: the last move's picture, drawn, is the drag's preview.
    await idle(page);
    const held = await onScreen(page);
    assert.ok(held.dragging, 'the pointer is still down');
    assert.ok(held.version > before.version, 'the drag changed the document');
    assert.ok(held.same && held.preview, 'the server answered a preview (X-Prism-Quality: preview) and it is on screen');
    assert.ok(!held.proxy, 'at 1:1, no proxy');
    assert.match(held.quality, /^drag preview/, 'the page says the picture is the drag preview');

    await page.mouse.up();
    await idle(page);
    const released = await onScreen(page);
    // No edit since the held preview: the same document, so what differs is the preview's
    // approximations (one shadow march, the bounce of the light before the drag).
    assert.strictEqual(released.version, held.version, 'the release made no edit');
    assert.ok(released.same && !released.preview && !released.proxy, 'released: the full picture, every pixel');
    assert.strictEqual(released.quality, '', 'and the page says nothing of a preview');
    const apart = worstDifference(held.pixels, released.pixels);
    const differing = held.pixels.filter((v, i) => i % 4 !== 3 && Math.abs(v - released.pixels[i]) > 1).length;
    t.diagnostic(`the held preview against the full picture of the same document: largest difference ${apart}/255, ` +
      `${differing} channel values of ${held.pixels.length / 4 * 3} more than 1/255 apart`);
    // More than the 1/255 the equality below allows: the preview is not the full picture.
    assert.ok(apart > 1, `the preview differs from the full picture (largest difference ${apart}/255)`);

    const saved = path.join(dir, 'saved.json');
    await page.$eval('#savePath', (el, f) => { el.value = f; }, saved);
    await page.click('#save');
    await page.waitForFunction(() => document.getElementById('saved').textContent.startsWith('saved'), {polling: 100});
    const runDir = path.join(dir, 'run');
    h.run(['run', saved, '--out-dir', runDir, '--quiet']);
    const png = await pngPixels(page, path.join(runDir, 'cycles_relight.png'));
    assert.strictEqual(png.width, released.width);
    assert.strictEqual(png.height, released.height);
    const worst = worstDifference(png.pixels, released.pixels);
    t.diagnostic(`prism run of the saved graph against the released picture: largest difference ${worst}/255`);
    assert.ok(worst <= 1, `prism run of the saved graph: largest difference ${worst}/255`);
    // And prism run is the full recipe, not the preview: the held picture is not it.
    assert.ok(worstDifference(png.pixels, held.pixels) > 1, 'prism run differs from the preview');
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});

// A drag's previews that land after the release are not read for the histogram or the marks: the
// histogram evaluates the node's full result at the server's version, which for a picture about to
// be overtaken is the whole recipe run for nobody (docs/view.md). Released at once, with previews
// in flight, every histogram asked after the release is asked with the full picture on screen.
test('previews landing after the release ask no histogram; the full picture does', async () => {
  const dir = h.tempDir('drag-histogram');
  const view = await h.startView([path.join(h.sourceDir, 'graphs/cycles_relight.json'), '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.showLightsAtOneToOne(page, 'relit', true);
    await idle(page);
    // Each histogram request, with what the page had on screen when it asked.
    await page.evaluate(() => {
      const original = window.fetch;
      window.histogramAsks = [];
      window.fetch = (url, options) => {
        if (String(url).includes('/api/histogram')) {
          const a = window.prismView.pictures.a;
          window.histogramAsks.push({dragging: !!window.prismView.drag, preview: !!(a && (a.preview || a.proxy))});
        }
        return original(url, options);
      };
    });
    const start = await keyOnScreen(page);
    await page.mouse.move(start.x, start.y);
    await page.mouse.down();
    for (let k = 1; k <= 10; ++k) await page.mouse.move(start.x + 12 * k, start.y + 11 * k);
    // Released while a preview is out: one more move and the release in one task of the page, so
    // the move's preview is asked (or waiting for one in flight) when the pointer comes up.
    const inFlightAtRelease = await page.evaluate((at) => {
      const canvas = document.getElementById('canvas');
      canvas.dispatchEvent(new PointerEvent('pointermove', {clientX: at.x, clientY: at.y, buttons: 1, bubbles: true}));
      const out = window.prismView.inFlight + (window.prismView.pending ? 1 : 0);
      canvas.dispatchEvent(new PointerEvent('pointerup', {clientX: at.x, clientY: at.y, bubbles: true}));
      return out;
    }, {x: start.x + 132, y: start.y + 121});
    assert.ok(inFlightAtRelease > 0, 'a preview was out at the release');
    await page.mouse.up();
    await idle(page);
    const asks = await page.evaluate(() => window.histogramAsks);
    const afterRelease = asks.filter((a) => !a.dragging);
    assert.ok(afterRelease.length >= 1, `the full picture reads the histogram (${JSON.stringify(asks)})`);
    assert.ok(afterRelease.every((a) => !a.preview),
      `no histogram is asked with a preview on screen (${inFlightAtRelease} in flight at the release: ${JSON.stringify(asks)})`);
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});
