// On/off and solo in prism view's light panel (issue 29, item 2): each writes the relight's own
// key (`enabled: false`, `solo: true`) into the document as one undoable step, for a prism light,
// a Blender light in camera.json's keys and a wrapped one; the saved graph's `prism run` shows what
// the page showed, and undo brings back the very pixels of before.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {pngPixels, worstDifference} = require('./pictures');

const sets = ['--set', 'passes.width=160', '--set', 'passes.height=120', '--set', 'passes.spp=1'];

// graphs/relight.json with three lights in the three forms a relight takes.
function writeGraph(dir) {
  const g = JSON.parse(fs.readFileSync(path.join(h.sourceDir, 'graphs/relight.json'), 'utf8'));
  g.nodes.passes.scene = path.join(h.sourceDir, 'graphs/scenes/lecture.json');
  g.nodes.relit.lights = [
    {type: 'point', name: 'key', from: [3, 5, 5], intensity: 32, color: [1.0, 0.75, 0.55]},
    {name: 'fill', type: 'POINT', location: [-4, 4, 6], energy: 3000, color: [0.6, 0.7, 1.0]},
    {name: 'rim', blender: {type: 'POINT', location: [0, 3, -3], energy: 2000}},
  ];
  for (const k of ['relit_sss', 'preview_sss', 'exr']) delete g.nodes[k];
  const file = path.join(dir, 'lights.json');
  fs.writeFileSync(file, JSON.stringify(g, null, 1));
  return {file, lights: g.nodes.relit.lights};
}

const serverLights = (page) => page.evaluate(async () => {
  const r = await fetch(`/api/graph?token=${new URLSearchParams(location.search).get('token')}`);
  return (await r.json()).nodes.find((n) => n.name === 'relit').written.lights;
});
const {settled} = h;
const shown = (page) => page.evaluate(() => {
  const p = window.prismView.shown;
  return Array.from(p.canvas.getContext('2d').getImageData(0, 0, p.width, p.height).data);
});
const panel = (page) => page.evaluate(() => [...document.querySelectorAll('#lightList div.light')].map((d) => ({
  on: d.querySelector('[data-light=on]').checked, solo: d.querySelector('[data-light=solo]').checked,
  dark: d.classList.contains('dark')})));

test('on/off and solo: the relight\'s keys in the document, one step each, saved and run, undone to the pixel', async (t) => {
  const dir = h.tempDir('switches');
  const {file, lights} = writeGraph(dir);
  const view = await h.startView([file, ...sets, '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.showLayer(page, 'relit', 'beauty');
    await page.click('#one');
    assert.deepStrictEqual(await panel(page), lights.map(() => ({on: true, solo: false, dark: false})));
    const before = await shown(page);
    const undoSteps = () => page.evaluate(() => window.prismView.history.undo);
    const steps0 = await undoSteps();

    // The fill (camera.json's keys) off.
    await page.click('#lightList div[data-light="1"] [data-light=on]');
    await page.waitForFunction(() => window.prismView.history.undo > 0, {polling: 100});
    await settled(page);
    let now = await serverLights(page);
    assert.strictEqual(now[1].enabled, false, 'off is enabled: false on the light');
    assert.deepStrictEqual({...now[1], enabled: undefined}, {...lights[1], enabled: undefined}, 'and nothing else of it changed');
    assert.deepStrictEqual([now[0], now[2]], [lights[0], lights[2]]);
    assert.strictEqual(await undoSteps(), steps0 + 1, 'one step');
    assert.deepStrictEqual((await panel(page)).map((r) => r.dark), [false, true, false]);
    const fillOff = await shown(page);
    const offBy = worstDifference(fillOff, before);
    assert.ok(offBy > 2, `the fill off changes the picture (${offBy}/255)`);
    assert.ok(await page.evaluate(() => document.title.startsWith('\u25cf ')), 'the title marks the edit');

    // The key (prism's) soloed: the wrapped rim goes dark too, the fill stays off underneath.
    await page.click('#lightList div[data-light="0"] [data-light=solo]');
    await page.waitForFunction((n) => window.prismView.history.undo === n, {polling: 100}, steps0 + 2);
    await settled(page);
    now = await serverLights(page);
    assert.strictEqual(now[0].solo, true);
    assert.strictEqual(now[1].enabled, false);
    assert.ok(!('solo' in now[2]) && !('enabled' in now[2]) && !('enabled' in now[2].blender), JSON.stringify(now[2]));
    assert.deepStrictEqual(await panel(page), [{on: true, solo: true, dark: false}, {on: false, solo: false, dark: true},
                                              {on: true, solo: false, dark: true}]);
    const marks = await page.evaluate(() => window.prismView.lightMarks.filter((m) => !m.aim).map((m) => [m.i, m.lit]));
    assert.deepStrictEqual(marks.sort(), [[0, true], [1, false], [2, false]], 'dark lights are drawn as such');
    const soloed = await shown(page);
    assert.ok(worstDifference(soloed, fillOff) > 2, 'solo changes the picture');

    // prism run of the saved graph honours both keys.
    const saved = path.join(dir, 'saved.json');
    await page.$eval('#savePath', (el, f) => { el.value = f; }, saved);
    await page.click('#save');
    await page.waitForFunction(() => document.getElementById('saved').textContent.startsWith('saved'), {polling: 100});
    const json = JSON.parse(fs.readFileSync(saved, 'utf8'));
    assert.strictEqual(json.nodes.relit.lights[0].solo, true);
    assert.strictEqual(json.nodes.relit.lights[1].enabled, false);
    h.run(['run', saved, '--out-dir', path.join(dir, 'run'), '--quiet']);
    const png = await pngPixels(page, path.join(dir, 'run', 'relit.png'));
    const runBy = worstDifference(png.pixels, soloed);
    t.diagnostic(`prism run of the saved graph against the page: ${runBy}/255`);
    assert.ok(runBy <= 1, `prism run of the saved graph: ${runBy}/255 from the page's picture`);

    // Undo: the solo goes, the fill's off stays; again: the lights as they were, to the byte.
    await page.click('#undo');
    await page.waitForFunction((n) => window.prismView.history.undo === n, {polling: 100}, steps0 + 1);
    await settled(page);
    now = await serverLights(page);
    assert.ok(!('solo' in now[0]), JSON.stringify(now[0]));
    assert.strictEqual(now[1].enabled, false);
    assert.strictEqual(worstDifference(await shown(page), fillOff), 0, 'undo of the solo: the picture with the fill off');
    await page.click('#undo');
    await page.waitForFunction((n) => window.prismView.history.undo === n, {polling: 100}, steps0);
    await settled(page);
    assert.deepStrictEqual(await serverLights(page), lights);
    assert.strictEqual(worstDifference(await shown(page), before), 0, 'undo of the off: the picture of before');
    assert.deepStrictEqual((await panel(page)).map((r) => r.on), [true, true, true]);

    // Soloing a light that is off turns it on in the same step: a soloed light is lit.
    await page.click('#lightList div[data-light="2"] [data-light=on]');
    await page.waitForFunction((n) => window.prismView.history.undo === n, {polling: 100}, steps0 + 1);
    await settled(page);
    await page.click('#lightList div[data-light="2"] [data-light=solo]');
    await page.waitForFunction((n) => window.prismView.history.undo === n, {polling: 100}, steps0 + 2);
    await settled(page);
    now = await serverLights(page);
    assert.ok(now[2].solo === true && !('enabled' in now[2]), JSON.stringify(now[2]));
    assert.deepStrictEqual((await panel(page)).map((r) => r.dark), [true, true, false]);
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});
