// Live relight in prism view: drag graphs/relight.json's key light over the image, save, and
// `prism run` the saved graph: its preview equals the last image the page showed.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {pngPixels} = require('./pictures');

// Small and 1 spp: the test is about the viewer, not the render.
const sets = ['--set', 'passes.width=160', '--set', 'passes.height=120', '--set', 'passes.spp=1'];

// `live`: the drag's edits go over the page's WebSockets (viewer/live.h), or all by HTTP (?live=0).
// `transport`: the pictures as the page's default raw rows, or as PNG decoded by the browser.
async function dragSaveRun(live, transport) {
  const dir = h.tempDir('relight');
  const view = await h.startView([path.join(h.sourceDir, 'graphs/relight.json'), ...sets, '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url + (live ? '' : '&live=0') + (transport ? `&transport=${transport}` : ''));
    assert.strictEqual(await page.evaluate(() => window.prismView.transport), transport || 'rgba');
    if (live) await page.waitForFunction(() => window.prismView.live.sockets.length === 2, {polling: 50});
    await h.clickNode(page, 'relit');
    await h.waitForPicture(page, 'relit');
    await page.select('#layer', 'beauty');
    await page.waitForFunction(() => window.prismView.pictures.a.query.layer === 'beauty', {polling: 100});
    await page.click('#one');
    await page.waitForFunction(() => (window.prismView.lightMarks || []).length === 1, {polling: 100});
    const start = await page.evaluate(() => {
      const r = document.getElementById('canvas').getBoundingClientRect(), m = window.prismView.lightMarks[0];
      return {x: r.left + m.sx, y: r.top + m.sy, from: window.prismView.graph.nodes.find((n) => n.name === 'relit').params.lights[0].from};
    });
    const first = await page.evaluate(() => Array.from(window.prismView.shown.pixels));

    await page.mouse.move(start.x, start.y);
    await page.mouse.down();
    for (let k = 1; k <= 12; ++k) await page.mouse.move(start.x - 4 * k, start.y + 2 * k);
    await page.mouse.up();
    await h.waitForPicture(page, 'relit');
    const movedAtOne = await page.evaluate(() => window.prismView.graph.nodes.find((n) => n.name === 'relit').params.lights[0].from);
    assert.notDeepStrictEqual(movedAtOne, start.from, 'the drag moved the light');

    // Zoomed out, the drag's pictures are proxies at the size drawn; the release brings every pixel.
    await page.click('#zoomOut');
    await page.waitForFunction(() => window.prismView.zoom < 1 && (window.prismView.lightMarks || []).length === 1, {polling: 100});
    const again = await page.evaluate(() => {
      const r = document.getElementById('canvas').getBoundingClientRect(), m = window.prismView.lightMarks[0];
      window.prismView.frames = [];
      return {x: r.left + m.sx, y: r.top + m.sy, zoom: window.prismView.zoom};
    });
    await page.mouse.move(again.x, again.y);
    await page.mouse.down();
    for (let k = 1; k <= 8; ++k) await page.mouse.move(again.x + 3 * k, again.y + k);
    await h.waitForPicture(page, 'relit');
    const during = await page.evaluate(() => {
      const s = window.prismView;
      return {scales: s.frames.map((f) => f.scale), proxy: s.shown.proxy, width: s.shown.width, frameWidth: s.shown.frameWidth};
    });
    assert.ok(during.scales.length > 0, 'pictures were drawn during the drag');
    for (const sc of during.scales) assert.ok(Math.abs(sc - again.zoom) < 0.01, `a drag picture at ${sc} of the frame, drawn at ${again.zoom}`);
    assert.ok(during.proxy && during.width === Math.ceil(during.frameWidth * again.zoom), JSON.stringify(during));
    await page.mouse.up();
    await h.waitForPicture(page, 'relit');
    const moved = await page.evaluate(() => window.prismView.graph.nodes.find((n) => n.name === 'relit').params.lights[0].from);
    assert.notDeepStrictEqual(moved, movedAtOne, 'the zoomed-out drag moved the light');
    const last = await page.evaluate(() => {
      const s = window.prismView, p = s.shown;
      return {version: p.version, serverVersion: s.version, width: p.width, height: p.height, proxy: p.proxy,
              pixels: Array.from(p.canvas.getContext('2d').getImageData(0, 0, p.width, p.height).data)};
    });
    assert.strictEqual(last.version, last.serverVersion, 'the last picture is of the last edit');
    assert.ok(!last.proxy, 'the last picture has every pixel');
    assert.notDeepStrictEqual(last.pixels, first, 'the picture followed the light');

    const saved = path.join(dir, 'saved.json');
    await page.$eval('#savePath', (el, f) => { el.value = f; }, saved);
    await page.click('#save');
    await page.waitForFunction(() => document.getElementById('saved').textContent.startsWith('saved'), {polling: 100});
    const json = JSON.parse(fs.readFileSync(saved, 'utf8'));
    assert.deepStrictEqual(json.nodes.relit.lights[0].from, moved);

    const runDir = path.join(dir, 'run');
    h.run(['run', saved, '--out-dir', runDir, '--quiet']);
    const png = await pngPixels(page, path.join(runDir, 'relit.png'));
    assert.strictEqual(png.width, last.width);
    assert.strictEqual(png.height, last.height);
    let worst = 0;
    for (let i = 0; i < png.pixels.length; ++i) if (i % 4 !== 3) worst = Math.max(worst, Math.abs(png.pixels[i] - last.pixels[i]));
    assert.ok(worst <= 1, `largest difference ${worst}/255`);
    const requests = await page.evaluate(() => window.prismView.live.requests);
    if (live) assert.ok(requests >= 2, `the drags' edits went over the WebSocket (${requests})`);
    else assert.strictEqual(requests, 0, 'with ?live=0 nothing goes over a WebSocket');
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
}

test('drag the key light, save, prism run: the same picture within 1/255 (edits over the WebSocket, raw rows)', () => dragSaveRun(true));
test('drag the key light, save, prism run: the same picture within 1/255 (edits by HTTP, PNG)', () => dragSaveRun(false, 'png'));
