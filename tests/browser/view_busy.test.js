// The busy sign (issue 29, item 3): while a render of graphs/beauty.json at 96 spp is computed,
// the page says which node is evaluating, its op, and how far its tiles are (/api/busy, answered
// while the evaluation holds the session), and the sign goes once the picture is there.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');

// About 2 s of rendering on two cores: long enough to be seen working several times.
const sets = ['--set', 'passes.width=320', '--set', 'passes.height=240', '--set', 'passes.spp=96'];

test('a slow render shows the node, its op and its tiles\' progress, and the sign goes when it is done', async (t) => {
  const dir = h.tempDir('busy');
  const view = await h.startView([path.join(h.sourceDir, 'graphs/beauty.json'), ...sets, '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    // Nothing evaluates before a node is shown.
    const idle = await page.evaluate(async () => {
      const r = await fetch(`/api/busy?token=${new URLSearchParams(location.search).get('token')}`);
      return r.json();
    });
    assert.deepStrictEqual(idle, {busy: false});
    assert.strictEqual(await page.$eval('#busy', (e) => e.hidden), true);

    const started = Date.now();
    await h.clickNode(page, 'rebuilt');
    await page.waitForFunction(() => /evaluating passes \(render\): render \d+% \(\d+\/\d+\)/.test(document.getElementById('busy').textContent) &&
                                     !document.getElementById('busy').hidden, {timeout: 30000, polling: 50});
    const during = await page.$eval('#busy', (e) => e.textContent);
    await h.waitForPicture(page, 'rebuilt');
    const took = Date.now() - started;
    const seen = await page.evaluate(() => window.prismView.busySeen);
    t.diagnostic(`${took} ms to the picture; ${seen.length} busy answers; "${during}"`);
    const tiles = seen.filter((b) => b.node === 'passes' && b.op === 'render' && b.progress);
    assert.ok(tiles.length >= 2, `the render seen at work more than once (${tiles.length})`);
    const partway = tiles.filter((b) => b.progress.done > 0 && b.progress.done < b.progress.total);
    assert.ok(partway.length >= 1, `seen part way through its tiles: ${JSON.stringify(tiles.map((b) => b.progress))}`);
    // The tiles' count only goes up while the node renders.
    for (let k = 1; k < tiles.length; ++k) assert.ok(tiles[k].progress.done >= tiles[k - 1].progress.done);
    // Done: the sign is gone, and the server is idle.
    await page.waitForFunction(() => document.getElementById('busy').hidden, {timeout: 5000, polling: 50});
    const after = await page.evaluate(async () => {
      const r = await fetch(`/api/busy?token=${new URLSearchParams(location.search).get('token')}`);
      return r.json();
    });
    assert.deepStrictEqual(after, {busy: false});
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});
