// One state and undo in prism view (issue 29, item 1): after a light drag the `lights` JSON box
// shows the dragged light, so an edit there keeps the drag; the drag is one undo step; undo
// brings back the picture of before, equal within 1/255 to `prism run` of the graph as it was;
// the history is the server's, so a second page undoes too; the title marks unsaved edits.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {pngPixels, worstDifference} = require('./pictures');

const sets = ['--set', 'passes.width=160', '--set', 'passes.height=120', '--set', 'passes.spp=1'];

const serverLights = (page) => page.evaluate(async () => {
  const r = await fetch(`/api/graph?token=${new URLSearchParams(location.search).get('token')}`);
  return (await r.json()).nodes.find((n) => n.name === 'relit').written.lights;
});
const lightsBox = (page) => page.$eval('#params textarea[data-param="lights"]', (el) => JSON.parse(el.value));
const shown = (page) => page.evaluate(() => {
  const p = window.prismView.shown;
  return {version: p.version, proxy: p.proxy, width: p.width, height: p.height,
          pixels: Array.from(p.canvas.getContext('2d').getImageData(0, 0, p.width, p.height).data)};
});
const {settled} = h;

test('a drag, then a JSON-box edit, keeps the drag; undo of both is the picture of before', async () => {
  const dir = h.tempDir('history');
  const view = await h.startView([path.join(h.sourceDir, 'graphs/relight.json'), ...sets, '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    assert.ok(!(await page.title()).startsWith('\u25cf'), 'nothing to save yet');
    await h.clickNode(page, 'relit');
    await h.waitForPicture(page, 'relit');
    await page.select('#layer', 'beauty');
    await page.waitForFunction(() => window.prismView.pictures.a.query.layer === 'beauty', {polling: 100});
    await page.click('#one');
    await page.waitForFunction(() => (window.prismView.lightMarks || []).length === 1, {polling: 100});
    await settled(page);
    const original = await serverLights(page);
    const before = await shown(page);
    // The graph as it was, for prism run.
    const beforeFile = path.join(dir, 'before.json');
    await page.evaluate(async (file) => {
      const token = new URLSearchParams(location.search).get('token');
      await fetch(`/api/save?token=${token}`, {method: 'POST', headers: {'X-Prism-Token': token}, body: JSON.stringify({file})});
    }, beforeFile);

    // The drag: twelve moves, one step.
    const start = await page.evaluate(() => {
      const r = document.getElementById('canvas').getBoundingClientRect(), m = window.prismView.lightMarks[0];
      return {x: r.left + m.sx, y: r.top + m.sy};
    });
    await page.mouse.move(start.x, start.y);
    await page.mouse.down();
    for (let k = 1; k <= 12; ++k) await page.mouse.move(start.x - 4 * k, start.y + 2 * k);
    // Before the release the title marks the edit and undo is there, the step counted once.
    await page.waitForFunction(() => document.title.startsWith('\u25cf '), {polling: 50, timeout: 10000});
    assert.strictEqual(await page.evaluate(() => window.prismView.history.undo), 1);
    assert.strictEqual(await page.$eval('#undo', (el) => el.disabled), false);
    await page.mouse.up();
    await settled(page);
    const dragged = await serverLights(page);
    assert.notDeepStrictEqual(dragged[0].from, original[0].from, 'the drag moved the light');
    assert.deepStrictEqual((await lightsBox(page))[0].from, dragged[0].from, 'the JSON box shows the dragged light');
    assert.ok((await page.title()).startsWith('\u25cf '), `the title marks the unsaved edit: ${await page.title()}`);
    const afterDrag = await shown(page);
    assert.notDeepStrictEqual(afterDrag.pixels, before.pixels, 'the picture followed the light');

    // An edit in the JSON box: a colour, on the box as it shows now.
    await page.$eval('#params textarea[data-param="lights"]', (el) => {
      const ls = JSON.parse(el.value);
      ls[0].color = [0.5, 0.7, 1];
      el.value = JSON.stringify(ls);
      el.dispatchEvent(new Event('change'));
    });
    await page.waitForFunction((v) => window.prismView.version > v, {polling: 100}, afterDrag.version);
    await settled(page);
    const edited = await serverLights(page);
    assert.deepStrictEqual(edited[0].from, dragged[0].from, 'the JSON-box edit kept the drag');
    assert.deepStrictEqual(edited[0].color, [0.5, 0.7, 1]);
    const history = await page.evaluate(() => window.prismView.history);
    assert.strictEqual(history.undo, 2, `the drag is one step, the JSON edit another: ${JSON.stringify(history)}`);

    // A second page, and its undo takes back the JSON edit: the history is the server's.
    const other = await h.openPage(browser, view.url);
    await other.waitForFunction(() => document.title.startsWith('\u25cf ') && window.prismView.history.undo === 2,
      {polling: 100, timeout: 10000});
    await other.keyboard.down('Control');
    await other.keyboard.press('z');
    await other.keyboard.up('Control');
    await page.waitForFunction(() => window.prismView.history && window.prismView.history.undo === 1, {polling: 100, timeout: 10000});
    assert.deepStrictEqual(await serverLights(page), dragged, 'the other page undid the colour');
    await settled(page);
    assert.deepStrictEqual((await lightsBox(page))[0], dragged[0], 'this page shows the other page\'s undo');

    // Undo the drag here: the picture of before, and prism run of the graph as it was.
    await page.bringToFront();
    await page.evaluate(() => document.activeElement && document.activeElement.blur());
    await page.keyboard.down('Control');
    await page.keyboard.press('z');
    await page.keyboard.up('Control');
    await page.waitForFunction(() => window.prismView.history.undo === 0, {polling: 100, timeout: 10000});
    await settled(page);
    assert.deepStrictEqual(await serverLights(page), original);
    assert.deepStrictEqual((await lightsBox(page))[0].from, original[0].from);
    assert.ok(!(await page.title()).startsWith('\u25cf'), 'back to the saved graph: no mark');
    const undone = await shown(page);
    assert.ok(!undone.proxy);
    assert.ok(worstDifference(undone.pixels, before.pixels) <= 1, 'the picture of before the drag');
    const runDir = path.join(dir, 'run');
    h.run(['run', beforeFile, '--out-dir', runDir, '--quiet']);
    const png = await pngPixels(page, path.join(runDir, 'relit.png'));
    assert.strictEqual(png.width, undone.width);
    assert.strictEqual(png.height, undone.height);
    const worst = worstDifference(png.pixels, undone.pixels);
    assert.ok(worst <= 1, `prism run of the graph as it was: largest difference ${worst}/255`);

    // Redo brings the drag back, and a save clears the mark.
    await page.keyboard.down('Control');
    await page.keyboard.down('Shift');
    await page.keyboard.press('z');
    await page.keyboard.up('Shift');
    await page.keyboard.up('Control');
    await page.waitForFunction(() => window.prismView.history.undo === 1, {polling: 100, timeout: 10000});
    await settled(page);
    assert.deepStrictEqual(await serverLights(page), dragged);
    assert.ok(worstDifference((await shown(page)).pixels, afterDrag.pixels) <= 1, 'redo: the dragged picture');
    assert.ok((await page.title()).startsWith('\u25cf '));
    await page.$eval('#savePath', (el, f) => { el.value = f; }, path.join(dir, 'after.json'));
    await page.click('#save');
    await page.waitForFunction(() => !document.title.startsWith('\u25cf'), {polling: 100, timeout: 10000});
    assert.deepStrictEqual(JSON.parse(fs.readFileSync(path.join(dir, 'after.json'), 'utf8')).nodes.relit.lights, dragged);
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});
