// Warnings shown once per change, not once per evaluation (issue 29, item 3): a fixnan under a
// grade warns of the NaNs it repaired every time it computes; the page lists the warning once
// while edits upstream recompute it word for word, and again when its text changes.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {writeExr} = require('./exr');

const W = 12, H = 8;

function makeGraph(dir) {
  const plane = (f) => Float32Array.from({length: W * H}, (_, i) => Math.fround(f(i % W, Math.floor(i / W))));
  const nan = new Set([5, 17, 40]);
  writeExr(path.join(dir, 'plate.exr'), W, H, {
    R: plane((x, y) => (nan.has(y * W + x) ? NaN : 0.1 + 0.05 * x)), G: plane(() => 0.3), B: plane(() => 0.2),
  });
  fs.writeFileSync(path.join(dir, 'graph.json'), JSON.stringify({
    prism_graph: 1,
    nodes: {
      plate: {op: 'read', file: 'plate.exr'},
      graded: {op: 'grade', input: 'plate', gain: 1},
      fixed: {op: 'fixnan', input: 'graded'},
    },
  }));
}

// An edit as a script sends it; the page follows by its poll and shows `fixed` again.
const edit = (page, node, param, value) => page.evaluate(async (body) => {
  const token = new URLSearchParams(location.search).get('token');
  const r = await fetch(`/api/param?token=${token}`, {method: 'POST', headers: {'Content-Type': 'application/json', 'X-Prism-Token': token},
                                                     body: JSON.stringify(body)});
  return (await r.json()).version;
}, {node, param, value});

const listed = (page) => page.$$eval('#warnings li', (els) => els.map((e) => e.textContent));

test('a warning repeated word for word is listed once; a changed one again', async (t) => {
  const dir = h.tempDir('warnings');
  makeGraph(dir);
  const view = await h.startView([path.join(dir, 'graph.json'), '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    assert.strictEqual(await page.$eval('#warningsBox', (e) => e.hidden), true, 'no warning before anything computed');
    await h.clickNode(page, 'fixed');
    await h.waitForPicture(page, 'fixed');
    await page.waitForFunction(() => document.querySelectorAll('#warnings li').length === 1, {timeout: 10000, polling: 100});
    assert.deepStrictEqual(await listed(page), ['fixed: repaired 3 pixels with NaN/Inf values (mode box3)']);
    assert.strictEqual(await page.$eval('#warningsBox', (e) => e.hidden), false);

    // Three edits upstream: fixnan computes again each time (the picture changes), same words.
    let previous = await page.evaluate(() => Array.from(window.prismView.shown.pixels));
    for (const gain of [2, 3, 4]) {
      const v = await edit(page, 'graded', 'gain', gain);
      await h.waitForPicture(page, 'fixed', v);
      const now = await page.evaluate(() => Array.from(window.prismView.shown.pixels));
      assert.notDeepStrictEqual(now, previous, `gain ${gain}: fixnan's picture is new`);
      previous = now;
    }
    // Longer than the page's poll (400 ms), so a late listing would be here.
    await new Promise((r) => setTimeout(r, 1200));
    assert.strictEqual((await listed(page)).length, 1, 'the same warning, not listed again');

    // Its text changes with the mode: news, listed at the top.
    const v = await edit(page, 'fixed', 'mode', 'black');
    await h.waitForPicture(page, 'fixed', v);
    await page.waitForFunction(() => document.querySelectorAll('#warnings li').length === 2, {timeout: 10000, polling: 100});
    assert.deepStrictEqual(await listed(page), ['fixed: repaired 3 pixels with NaN/Inf values (mode black)',
                                                'fixed: repaired 3 pixels with NaN/Inf values (mode box3)']);
    // The terminal printed the same two, once each.
    const printed = view.stderr().split('\n').filter((l) => l.includes('repaired 3 pixels'));
    t.diagnostic(`stderr: ${printed.length} warning lines`);
    assert.strictEqual(printed.length, 2, printed.join('\n'));
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});
