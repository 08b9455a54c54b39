// A Blender AREA light in prism view's light panel (issue 29, item 2: "area size and shape"):
// the shape's list and the size fields edit `shape`, `size` and `size_y` of the light as one undo
// step each, the marker has the light's aim and the outline of its surface, the saved graph holds
// those keys changed and nothing else, its `prism run` is the page's picture within 1/255, and
// undo brings back the picture of before. The passes are rendered by prism (graphs/relight.json's
// lecture scene); the light is given to the relight in Blender's form, as camera.json writes one
// (an upper-case type, light_to_world beside rotation_euler_deg and direction).
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {pngPixels, worstDifference} = require('./pictures');

const sets = ['--set', 'passes.width=160', '--set', 'passes.height=120', '--set', 'passes.spp=1'];

// Blender's XYZ Euler rotation (R = Rz Ry Rx), rows; the light shines down its -Z column.
function eulerMatrix(deg) {
  const [a, b, c] = deg.map((v) => v * Math.PI / 180);
  const [ca, sa, cb, sb, cc, sc] = [Math.cos(a), Math.sin(a), Math.cos(b), Math.sin(b), Math.cos(c), Math.sin(c)];
  return [[cc * cb, cc * sb * sa - sc * ca, cc * sb * ca + sc * sa],
          [sc * cb, sc * sb * sa + cc * ca, sc * sb * ca - cc * sa],
          [-sb, cb * sa, cb * ca]];
}

// A softbox above and right of the spheres, aimed at the middle of the row.
function areaLight() {
  const location = [1.5, 4, 3.5], d = [0, 0.5, 0].map((v, k) => v - location[k]);
  const n = Math.hypot(...d), direction = d.map((v) => v / n);
  const deg = (r) => r * 180 / Math.PI;
  const rotation = [deg(Math.acos(-direction[2])), 0, deg(Math.atan2(-direction[0], direction[1]))];
  const R = eulerMatrix(rotation);
  // With a scale of 1.25 along the light's x, as an object scaled in Blender writes it.
  const scale = [1.25, 1, 1];
  const light_to_world = [0, 1, 2].map((r) => [R[r][0] * scale[0], R[r][1] * scale[1], R[r][2] * scale[2], location[r]])
    .concat([[0, 0, 0, 1]]);
  return {name: 'softbox', type: 'AREA', location, rotation_euler_deg: rotation, direction, light_to_world,
          energy: 300, color: [1, 0.9, 0.8], shape: 'RECTANGLE', size: 1, size_y: 2.5, spread_deg: 180};
}

function writeGraph(dir) {
  const g = JSON.parse(fs.readFileSync(path.join(h.sourceDir, 'graphs/relight.json'), 'utf8'));
  g.nodes.passes.scene = path.join(h.sourceDir, 'graphs/scenes/lecture.json');
  g.nodes.relit.lights = [areaLight()];
  for (const k of ['relit_sss', 'preview_sss', 'exr']) delete g.nodes[k];
  const file = path.join(dir, 'area.json');
  fs.writeFileSync(file, JSON.stringify(g, null, 1));
  // As the server holds it: read back from JSON (a -0 of the matrix is written 0).
  return {file, light: JSON.parse(JSON.stringify(g.nodes.relit.lights[0]))};
}

const serverLight = (page) => page.evaluate(async () => {
  const r = await fetch(`/api/graph?token=${new URLSearchParams(location.search).get('token')}`);
  return (await r.json()).nodes.find((n) => n.name === 'relit').written.lights[0];
});
const {settled} = h;
const shown = (page) => page.evaluate(() => {
  const p = window.prismView.shown;
  return {proxy: p.proxy, width: p.width, height: p.height,
          pixels: Array.from(p.canvas.getContext('2d').getImageData(0, 0, p.width, p.height).data)};
});
const undoSteps = (page) => page.evaluate(() => window.prismView.history.undo);
const error = (page) => page.$eval('#error', (el) => (el.hidden ? '' : el.textContent));
const changedKeys = (a, b) => [...new Set([...Object.keys(a), ...Object.keys(b)])]
  .filter((k) => JSON.stringify(a[k]) !== JSON.stringify(b[k])).sort();

// The outline the test expects: the light's sides are light_to_world's x and y columns (scale
// included) times size and size_y, about its location, projected with the camera the page was given.
function expectedCorners(camera, light) {
  const M = light.light_to_world, x = [0, 1, 2].map((r) => M[r][0] * light.size), y = [0, 1, 2].map((r) => M[r][1] * light.size_y);
  const project = (p) => {
    const d = p.map((v, k) => v - camera.position[k]), dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    const z = dot(d, camera.forward);
    return {x: (dot(d, camera.right) / (z * camera.halfWidth) + 1) * 0.5 * camera.width,
            y: (1 - dot(d, camera.up) / (z * camera.halfHeight)) * 0.5 * camera.height};
  };
  return [[-1, -1], [1, -1], [1, 1], [-1, 1]].map(([u, v]) => project(light.location.map((c, k) => c + 0.5 * (u * x[k] + v * y[k]))));
}

async function setField(page, key, value, steps) {
  await page.$eval(`#lightList [data-light=${key}]`, (el, v) => {
    el.value = String(v);
    el.dispatchEvent(new Event('change'));
  }, value);
  await page.waitForFunction((u) => window.prismView.history.undo === u, {polling: 100, timeout: 60000}, steps);
  await settled(page);
}

test('an AREA light: shape and size in the panel, its outline, saved with those keys alone, run, undone', async (t) => {
  const dir = h.tempDir('area-light');
  const {file, light} = writeGraph(dir);
  const view = await h.startView([file, ...sets, '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.showLayer(page, 'relit', 'beauty');
    await page.click('#one');
    assert.strictEqual(await error(page), '', 'the relight takes the AREA light');

    // The panel: power, the shape's list of four, size and size_y (a rectangle's two sides).
    const row = await page.$eval('#lightList .light', (el) => ({
      text: el.textContent, shape: el.querySelector('[data-light=shape]').value,
      shapes: [...el.querySelectorAll('[data-light=shape] option')].map((o) => o.value),
      size: Number(el.querySelector('[data-light=size]').value), sizeY: Number(el.querySelector('[data-light=size_y]').value),
      sizeYHidden: el.querySelector('[data-light=size_y_box]').hidden}));
    assert.match(row.text, /softbox power \(W\)/);
    assert.deepStrictEqual(row.shapes, ['SQUARE', 'RECTANGLE', 'DISK', 'ELLIPSE']);
    assert.deepStrictEqual([row.shape, row.size, row.sizeY, row.sizeYHidden], ['RECTANGLE', 1, 2.5, false]);

    // On the image: the marker, its aim (a square down its direction) and the rectangle's outline,
    // at the corners the test projects from light_to_world's sides itself.
    const drawn = await page.evaluate(() => ({marks: window.prismView.lightMarks, outlines: window.prismView.lightOutlines,
                                              camera: window.prismView.camera}));
    assert.ok(drawn.marks.some((m) => !m.aim && !m.edge), 'a marker in the frame');
    assert.ok(drawn.marks.some((m) => m.aim), 'an aim handle');
    assert.strictEqual(drawn.outlines.length, 1);
    const corners = expectedCorners(drawn.camera, light);
    const off = Math.max(...drawn.outlines[0].points.map((p, k) => Math.hypot(p.x - corners[k].x, p.y - corners[k].y)));
    t.diagnostic(`outline's corners ${off.toFixed(4)} px from the test's projection`);
    assert.strictEqual(drawn.outlines[0].points.length, 4);
    assert.ok(off < 0.01, `the outline's corners ${off} px off`);
    const start = await shown(page);
    const steps0 = await undoSteps(page);

    // size: one step, that key alone.
    await setField(page, 'size', 0.5, steps0 + 1);
    assert.strictEqual(await error(page), '');
    let now = await serverLight(page);
    assert.deepStrictEqual(changedKeys(now, light), ['size']);
    assert.strictEqual(now.size, 0.5);
    const smaller = await shown(page);
    const bySize = worstDifference(smaller.pixels, start.pixels);
    assert.ok(bySize > 2, `a smaller softbox, another picture (${bySize}/255)`);

    // shape: an ellipse, one step; size_y still shown (an ellipse has two sides), 48 points outlined.
    await page.select('#lightList [data-light=shape]', 'ELLIPSE');
    await page.waitForFunction((u) => window.prismView.history.undo === u, {polling: 100, timeout: 60000}, steps0 + 2);
    await settled(page);
    assert.strictEqual(await error(page), '');
    now = await serverLight(page);
    assert.deepStrictEqual(changedKeys(now, light), ['shape', 'size']);
    assert.strictEqual(now.shape, 'ELLIPSE');
    assert.strictEqual(await page.$eval('#lightList [data-light=size_y_box]', (el) => el.hidden), false);
    assert.strictEqual(await page.evaluate(() => window.prismView.lightOutlines[0].points.length), 48);
    const ellipse = await shown(page);
    const byShape = worstDifference(ellipse.pixels, smaller.pixels);
    assert.ok(byShape > 0, `an ellipse, another picture (${byShape}/255)`);
    t.diagnostic(`size 1 -> 0.5: ${bySize}/255; rectangle -> ellipse: ${byShape}/255`);

    // Saved: the light with exactly those two keys changed; run: the page's picture.
    const saved = path.join(dir, 'saved.json');
    await page.$eval('#savePath', (el, f) => { el.value = f; }, saved);
    await page.click('#save');
    await page.waitForFunction(() => document.getElementById('saved').textContent.startsWith('saved'), {polling: 100});
    const savedLight = JSON.parse(fs.readFileSync(saved, 'utf8')).nodes.relit.lights[0];
    assert.deepStrictEqual(changedKeys(savedLight, light), ['shape', 'size']);
    assert.deepStrictEqual({...savedLight, shape: 'RECTANGLE', size: 1}, light);
    const runDir = path.join(dir, 'run');
    h.run(['run', saved, '--out-dir', runDir, '--quiet']);
    const png = await pngPixels(page, path.join(runDir, 'relit.png'));
    assert.ok(!ellipse.proxy);
    assert.deepStrictEqual([png.width, png.height], [ellipse.width, ellipse.height]);
    const worst = worstDifference(png.pixels, ellipse.pixels);
    t.diagnostic(`prism run of the saved graph against the page's picture: largest difference ${worst}/255`);
    assert.ok(worst <= 1, `prism run of the saved graph: largest difference ${worst}/255`);

    // Undo: the rectangle again, and the very picture of before the shape's edit.
    await page.keyboard.down('Control');
    await page.keyboard.press('z');
    await page.keyboard.up('Control');
    await page.waitForFunction((u) => window.prismView.history.undo === u, {polling: 100, timeout: 60000}, steps0 + 1);
    await settled(page);
    now = await serverLight(page);
    assert.deepStrictEqual(changedKeys(now, light), ['size']);
    assert.strictEqual(await page.$eval('#lightList [data-light=shape]', (el) => el.value), 'RECTANGLE');
    assert.strictEqual(await page.evaluate(() => window.prismView.lightOutlines[0].points.length), 4);
    const undone = await shown(page);
    assert.strictEqual(worstDifference(undone.pixels, smaller.pixels), 0, 'undo: the picture of before, to the byte');

    // A square has one side: size_y hidden, and kept in the document as it was (Blender keeps it).
    await page.select('#lightList [data-light=shape]', 'SQUARE');
    await page.waitForFunction((u) => window.prismView.history.undo === u, {polling: 100, timeout: 60000}, steps0 + 2);
    await settled(page);
    assert.strictEqual(await error(page), '');
    assert.strictEqual(await page.$eval('#lightList [data-light=size_y_box]', (el) => el.hidden), true);
    now = await serverLight(page);
    assert.deepStrictEqual(changedKeys(now, light), ['shape', 'size']);
    assert.strictEqual(now.size_y, light.size_y);
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});

// A drag of an AREA light moves `location` and light_to_world's place with it, and a drag of its
// aim turns direction, rotation_euler_deg and light_to_world's sides together, so the loader,
// which refuses any two of them apart, takes each step.
test('an AREA light dragged and aimed: light_to_world follows location and direction', async (t) => {
  const dir = h.tempDir('area-drag');
  const {file, light} = writeGraph(dir);
  const view = await h.startView([file, ...sets, '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.clickNode(page, 'relit');
    await h.waitForPicture(page, 'relit');
    await settled(page);
    await page.click('#one');
    await page.waitForFunction(() => (window.prismView.lightMarks || []).some((m) => m.aim), {polling: 100});
    const at = (aim) => page.evaluate((a) => {
      const r = document.getElementById('canvas').getBoundingClientRect(), m = window.prismView.lightMarks.find((k) => !!k.aim === a && !k.edge);
      return {x: r.left + m.sx, y: r.top + m.sy};
    }, aim);
    const drag = async (from, dx, dy, steps) => {
      await page.mouse.move(from.x, from.y);
      await page.mouse.down();
      for (let k = 1; k <= 6; ++k) await page.mouse.move(from.x + dx * k, from.y + dy * k);
      await page.mouse.up();
      await page.waitForFunction((u) => window.prismView.history.undo === u, {polling: 100, timeout: 60000}, steps);
      await settled(page);
    };
    await drag(await at(false), 4, 2, 1);
    assert.strictEqual(await error(page), '');
    let now = await serverLight(page);
    assert.deepStrictEqual(changedKeys(now, light), ['light_to_world', 'location']);
    assert.deepStrictEqual(now.light_to_world.map((r) => r[3]).slice(0, 3), now.location, 'light_to_world placed where location is');
    assert.deepStrictEqual(now.light_to_world.map((r) => r.slice(0, 3)), light.light_to_world.map((r) => r.slice(0, 3)), 'its sides as they were');

    await drag(await at(true), -3, 4, 2);
    assert.strictEqual(await error(page), '', 'the loader takes the turned light');
    now = await serverLight(page);
    assert.deepStrictEqual(changedKeys(now, light), ['direction', 'light_to_world', 'location', 'rotation_euler_deg']);
    const R = eulerMatrix(now.rotation_euler_deg), M = now.light_to_world;
    const scale = [0, 1, 2].map((j) => Math.hypot(M[0][j], M[1][j], M[2][j]));
    let worst = 0;
    for (let r = 0; r < 3; ++r) {
      worst = Math.max(worst, Math.abs(-R[r][2] - now.direction[r]), Math.abs(-M[r][2] / scale[2] - now.direction[r]));
      for (let j = 0; j < 3; ++j) worst = Math.max(worst, Math.abs(R[r][j] - M[r][j] / scale[j]));
    }
    t.diagnostic(`direction, Euler angles and light_to_world agree to ${worst.toExponential(2)}`);
    assert.ok(worst < 1e-6, `direction, rotation_euler_deg and light_to_world agree (${worst})`);
    for (let j = 0; j < 3; ++j) assert.ok(Math.abs(scale[j] - [1.25, 1, 1][j]) < 1e-9, `light_to_world keeps its scale: ${scale}`);
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});
