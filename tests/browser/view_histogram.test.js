// The histogram of float values (issue 29, item 3), on an EXR whose floats the test wrote itself:
// values past 1 (which the 8-bit picture clamps), negatives, zeros, a NaN and a sky depth of 1e10.
// The page's bins equal the test's own binning of the floats, linear and in log2 (stops), and follow
// an edit without the pointer moving.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {writeExr} = require('./exr');

const W = 32, H = 20, BINS = 256;

function makePlate(dir) {
  const plane = (f) => Float32Array.from({length: W * H}, (_, i) => Math.fround(f(i % W, Math.floor(i / W))));
  const ch = {
    // 0 to 40: most of it past 1, where the display transform clamps every value to 255.
    R: plane((x, y) => 40 * ((x + W * y) / (W * H)) ** 2),
    G: plane((x, y) => (x === 3 && y === 4 ? NaN : 0.5 + 0.3 * Math.sin(0.4 * x + 0.9 * y))),
    B: plane((x, y) => (y === 0 ? -0.25 : y === 1 ? 0 : x === 5 && y === 7 ? 1e10 : 0.01 * (x + 1) * (y + 1))),
    A: plane(() => 1),
  };
  writeExr(path.join(dir, 'plate.exr'), W, H, ch);
  fs.writeFileSync(path.join(dir, 'graph.json'), JSON.stringify({
    prism_graph: 1,
    nodes: {plate: {op: 'read', file: 'plate.exr'}, graded: {op: 'grade', input: 'plate', gain: 1}},
  }));
  return ch;
}

// The test's own histogram of the floats, by the rule docs/view.md states.
function expected(planes, log) {
  const apart = {notPositive: 0, nonFinite: 0, far: 0};
  const value = (v) => {
    if (!Number.isFinite(v)) { ++apart.nonFinite; return null; }
    if (Math.abs(v) >= 1e9) { ++apart.far; return null; }
    if (log && !(v > 0)) { ++apart.notPositive; return null; }
    return log ? Math.log2(v) : v;
  };
  const xs = planes.map((p) => Array.from(p, value));
  let low = Infinity, high = -Infinity;
  for (const x of xs) for (const v of x) if (v !== null) { low = Math.min(low, v); high = Math.max(high, v); }
  const counts = xs.map((x) => {
    const c = new Array(BINS).fill(0);
    for (const v of x) if (v !== null) c[Math.min(BINS - 1, Math.max(0, Math.floor((v - low) / (high - low) * BINS)))]++;
    return c;
  });
  return {low, high, counts, apart};
}

const histogramAt = (page, scale, version) => page.waitForFunction((s, v) => {
  const hg = window.prismView.histogram;
  return hg && hg.scale === s && hg.version >= v && !window.prismView.refreshing;
}, {timeout: 30000, polling: 100}, scale, version).then(() => page.evaluate(() => window.prismView.histogram));

const sum = (a) => a.reduce((x, y) => x + y, 0);

test('the histogram bins the float values, linear and in stops, and follows an edit', async (t) => {
  const dir = h.tempDir('histogram');
  const ch = makePlate(dir);
  const view = await h.startView([path.join(dir, 'graph.json'), '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.clickNode(page, 'graded');
    await h.waitForPicture(page, 'graded');
    let hg = await histogramAt(page, 'linear', 0);
    assert.deepStrictEqual(hg.channels, ['R', 'G', 'B']);
    let want = expected([ch.R, ch.G, ch.B], false);
    assert.strictEqual(hg.low, want.low);
    assert.strictEqual(hg.high, want.high);
    assert.ok(hg.high > 39, `the range reaches the floats' 40, past the display's 1 (${hg.high})`);
    assert.deepStrictEqual(hg.counts, want.counts);
    assert.deepStrictEqual([sum(hg.non_finite), sum(hg.far)], [1, 1], 'the NaN and the 1e10 counted apart');
    // Drawn: the tallest bin's column is lit at the bottom, an empty one is not.
    const drawn = await page.evaluate((counts) => {
      const c = document.getElementById('histogram'), ctx = c.getContext('2d');
      const total = counts[0].map((_, i) => counts[0][i] + counts[1][i] + counts[2][i]);
      const full = total.indexOf(Math.max(...total)), empty = total.indexOf(0);
      const at = (i) => Array.from(ctx.getImageData(i, c.height - 1, 1, 1).data);
      return {full: at(full), empty: empty < 0 ? null : at(empty), text: document.getElementById('histApart').textContent};
    }, hg.counts);
    assert.ok(drawn.full[3] > 0, 'the fullest bin is drawn');
    if (drawn.empty) assert.strictEqual(drawn.empty[3], 0, 'an empty bin is not');
    assert.match(drawn.text, /1 NaN or infinite, 1 of 1e9 or more/);

    // Log: log2 of the positive values; zeros and negatives counted apart.
    await page.click('#histLog');
    hg = await histogramAt(page, 'log', 0);
    want = expected([ch.R, ch.G, ch.B], true);
    assert.ok(Math.abs(hg.low - want.low) < 1e-12 && Math.abs(hg.high - want.high) < 1e-12, `${hg.low}..${hg.high}`);
    // A value on a bin's edge may fall either side of it between two log2s: at most a few.
    let moved = 0;
    hg.counts.forEach((c, k) => c.forEach((n, i) => { moved += Math.abs(n - want.counts[k][i]); }));
    t.diagnostic(`log bins: ${moved} values in another bin than the test's`);
    assert.ok(moved <= 4, `log bins: ${moved} values in another bin`);
    assert.deepStrictEqual(hg.counts.map(sum), want.counts.map(sum));
    assert.strictEqual(sum(hg.not_positive), want.apart.notPositive);
    assert.strictEqual(want.apart.notPositive, 2 * W + 1, 'R\'s zero and B\'s two rows at or below 0');
    assert.match(await page.$eval('#histLow', (e) => e.textContent), /^2\^/);

    // A gain of 4 on R: every R value is 4x, two stops up; the histogram follows at the new version.
    const v0 = await page.evaluate(() => window.prismView.pictures.a.version);
    await page.$eval('#params [data-param="gain"] input[data-component="r"]', (el) => {
      el.value = '4';
      el.dispatchEvent(new Event('change'));
    });
    await h.waitForPicture(page, 'graded', v0 + 1);
    const v1 = await page.evaluate(() => window.prismView.pictures.a.version);
    hg = await histogramAt(page, 'log', v1);
    want = expected([ch.R.map((v) => Math.fround(4 * v)), ch.G, ch.B], true);
    assert.ok(Math.abs(hg.high - want.high) < 1e-12, `after the gain: high ${hg.high}, expected ${want.high}`);
    assert.ok(Math.abs(hg.high - Math.log2(40 * 4 * ((W * H - 1) / (W * H)) ** 2)) < 1e-6);

    // One channel picked: its histogram alone.
    await page.select('#channel', 'G');
    hg = await page.waitForFunction(() => {
      const hg = window.prismView.histogram;
      return hg && hg.channels.length === 1 && !window.prismView.refreshing && hg;
    }, {polling: 100}).then((j) => j.jsonValue());
    assert.deepStrictEqual(hg.channels, ['G']);
    const g = expected([ch.G], true);
    assert.ok(Math.abs(hg.low - g.low) < 1e-12 && Math.abs(hg.high - g.high) < 1e-12, 'G\'s own range');
    assert.ok(hg.counts[0].reduce((m, n, i) => m + Math.abs(n - g.counts[0][i]), 0) <= 4, 'G\'s bins');
    assert.strictEqual(sum(hg.counts[0]), W * H - 1, 'every G but the NaN');

    const refused = await page.evaluate(async () => {
      const r = await fetch(`/api/histogram?token=${new URLSearchParams(location.search).get('token')}&node=plate&scale=cubic`);
      return {status: r.status, body: await r.json()};
    });
    assert.strictEqual(refused.status, 400);
    assert.match(refused.body.error, /query 'scale': expected linear or log/);
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});
