// The relight's residual over the picture (issue 29, item 5; docs/relight.md, "The residual"): a
// relight given the render's own lights and direct light offers a `residual` layer, and the page
// offers to overlay it. Checked, each pixel of the picture goes toward red by 0.75 min(1, m / high),
// m the mean magnitude of the residual's R G B there (probed from the server, as floats) and high
// the value the server says it used; unchecked, the picture is as before. The choice is in the URL,
// and a node without a residual does not offer it.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');

const sets = ['--set', 'passes.width=160', '--set', 'passes.height=120', '--set', 'passes.spp=1'];

function writeGraph(dir) {
  const g = JSON.parse(fs.readFileSync(path.join(h.sourceDir, 'graphs/relight.json'), 'utf8'));
  const scene = path.join(h.sourceDir, 'graphs/scenes/lecture.json');
  g.nodes.passes.scene = scene;
  for (const k of ['relit_sss', 'preview_sss', 'exr']) delete g.nodes[k];
  // The render's own lights and their direct light: the residual is where the relight misses them.
  g.nodes.direct = {op: 'add', inputs: ['passes.diffuse', 'passes.specular']};
  g.nodes.relit.old_lights = JSON.parse(fs.readFileSync(scene, 'utf8')).lights;
  g.nodes.relit.old_direct = 'direct';
  const file = path.join(dir, 'residual.json');
  fs.writeFileSync(file, JSON.stringify(g, null, 1));
  return file;
}

const {settled} = h;
const shown = (page) => page.evaluate(() => {
  const p = window.prismView.shown;
  return {proxy: p.proxy, width: p.width, height: p.height, overlayHigh: p.overlayHigh, query: p.query,
          pixels: Array.from(p.canvas.getContext('2d').getImageData(0, 0, p.width, p.height).data)};
});
const probe = (page, x, y) => page.evaluate(async (px, py) => {
  const token = new URLSearchParams(location.search).get('token');
  const r = await fetch(`/api/probe?token=${token}&node=relit&layer=residual&x=${px}&y=${py}`);
  return (await r.json()).values;
}, x, y);

test('the residual overlaid in red where it is large, as the server probes it; off, the picture as before', async () => {
  const dir = h.tempDir('residual');
  const view = await h.startView([writeGraph(dir), ...sets, '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.showLayer(page, 'relit', 'beauty');
    assert.strictEqual(await page.$eval('#overlayLabel', (el) => el.hidden), false, 'a relight with a residual offers it');
    const before = await shown(page);
    assert.strictEqual(before.proxy, false);
    assert.strictEqual(before.overlayHigh, null);

    await page.click('#overlay');
    await page.waitForFunction(() => window.prismView.pictures.a.query.overlay === 'residual', {polling: 100, timeout: 60000});
    await settled(page);
    const after = await shown(page);
    assert.ok(after.overlayHigh > 0, `the server's high: ${after.overlayHigh}`);
    assert.deepStrictEqual([after.width, after.height], [before.width, before.height]);
    assert.match(await page.evaluate(() => location.search), /overlay=1/);

    // Every 8th pixel each way (300 of them), against the residual's floats at that pixel.
    let worst = 0, tinted = 0;
    for (let y = 3; y < after.height; y += 8)
      for (let x = 3; x < after.width; x += 8) {
        const v = await probe(page, x, y);
        const m = ['R', 'G', 'B'].reduce((s, c) => s + Math.abs(v[`residual.${c}`]) / 3, 0);
        const t = 0.75 * Math.min(1, m / after.overlayHigh);
        tinted += t > 0.1;
        const i = 4 * (y * after.width + x);
        [255, 32, 32].forEach((red, c) => {
          const expected = Math.round(before.pixels[i + c] * (1 - t) + red * t);
          worst = Math.max(worst, Math.abs(after.pixels[i + c] - expected));
        });
      }
    assert.ok(tinted >= 10, `${tinted} sampled pixels with a residual worth showing`);
    assert.ok(worst <= 1, `a pixel ${worst} levels off its expected tint`);

    // Off again: the picture of before, to the level.
    await page.click('#overlay');
    await page.waitForFunction(() => !window.prismView.pictures.a.query.overlay, {polling: 100, timeout: 60000});
    await settled(page);
    const off = await shown(page);
    assert.deepStrictEqual(off.pixels, before.pixels);

    // The passes have no residual: nothing offered.
    await h.clickNode(page, 'passes');
    await h.waitForPicture(page, 'passes');
    assert.strictEqual(await page.$eval('#overlayLabel', (el) => el.hidden), true);
  } finally {
    await browser.close();
    await h.stopView(view);
  }
});
