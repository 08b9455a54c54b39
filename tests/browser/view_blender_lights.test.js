// Blender lights in prism view's light panel (issue 29, item 2), on graphs/cycles_relight.json:
// the key ({"blender": {...}}) has a marker where Blender's camera sees its `location`, a drag
// moves `location`, the panel's power and colour fields edit `energy` and `color`, and the saved
// graph's `prism run` is the last picture within 1/255.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const path = require('path');
const h = require('./harness');
const {pngPixels, worstDifference} = require('./pictures');

// A point through Blender's camera as Blender defines it, not through the page's or the server's
// camera: camera_to_world's columns are right, up and back (it looks down -Z), and under AUTO fit
// the sensor width spans the longer side of the frame.
function blenderProject(camera, p, width, height) {
  const M = camera.camera_to_world, col = (j) => [M[0][j], M[1][j], M[2][j]];
  const [right, up, back, at] = [col(0), col(1), col(2), col(3)];
  const d = p.map((v, k) => v - at[k]), dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const x = dot(d, right), y = dot(d, up), z = -dot(d, back);
  const t = camera.sensor_width_mm / (2 * camera.lens_mm);  // tan of half the field along the longer side
  const tx = width >= height ? t : t * width / height, ty = width >= height ? t * height / width : t;
  return {x: (x / z / tx + 1) * 0.5 * width, y: (1 - y / z / ty) * 0.5 * height};
}

const serverRelit = (page) => page.evaluate(async () => {
  const r = await fetch(`/api/graph?token=${new URLSearchParams(location.search).get('token')}`);
  return (await r.json()).nodes.find((n) => n.name === 'relit').written;
});
const {settled} = h;
const shown = (page) => page.evaluate(() => {
  const p = window.prismView.shown;
  return {version: p.version, proxy: p.proxy, width: p.width, height: p.height,
          pixels: Array.from(p.canvas.getContext('2d').getImageData(0, 0, p.width, p.height).data)};
});

test('a Blender light: its marker, a drag of its location, its power and colour, saved and run', async (t) => {
  const dir = h.tempDir('blender-lights');
  const view = await h.startView([path.join(h.sourceDir, 'graphs/cycles_relight.json'), '--out-dir', dir]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.showLayer(page, 'relit', 'beauty');
    const relit = await serverRelit(page);
    const camera = relit.camera.blender, key = relit.lights[0].blender;
    const frame = await page.evaluate(() => ({w: window.prismView.pictures.a.frameWidth, h: window.prismView.pictures.a.frameHeight}));
    const expected = blenderProject(camera, key.location, frame.w, frame.h);

    // At fit the key is off the view (above and left of the frame): an arrow on the canvas's edge
    // points to where it is.
    await page.waitForFunction(() => (window.prismView.lightMarks || []).some((m) => m.edge), {polling: 100});
    const edge = await page.evaluate(() => {
      const s = window.prismView, c = document.getElementById('canvas');
      return {mark: s.lightMarks.find((m) => !m.aim), zoom: s.zoom, panX: s.panX, panY: s.panY, w: c.width, h: c.height};
    });
    assert.ok(edge.mark.edge, 'off the view: an edge mark');
    const toLight = {x: edge.panX + expected.x * edge.zoom - edge.w / 2, y: edge.panY + expected.y * edge.zoom - edge.h / 2};
    const toMark = {x: edge.mark.sx - edge.w / 2, y: edge.mark.sy - edge.h / 2};
    const angle = Math.abs(Math.atan2(toLight.y, toLight.x) - Math.atan2(toMark.y, toMark.x)) * 180 / Math.PI;
    t.diagnostic(`at fit: an edge mark ${angle.toFixed(4)} degrees off the direction to the light`);
    assert.ok(angle < 0.5, `the edge mark points to the light (${angle.toFixed(3)} degrees off)`);
    const border = Math.min(edge.mark.sx, edge.mark.sy, edge.w - edge.mark.sx, edge.h - edge.mark.sy);
    assert.ok(Math.abs(border - 14) < 0.5, `on the canvas's edge: ${border.toFixed(2)} px in`);

    await page.click('#one');
    await page.waitForFunction(() => (window.prismView.lightMarks || []).some((m) => !m.aim && !m.edge), {polling: 100});
    const mark = await page.evaluate(() => window.prismView.lightMarks.find((m) => !m.aim));
    assert.ok(Math.hypot(mark.x - expected.x, mark.y - expected.y) <= 2,
      `marker at ${mark.x.toFixed(2)}, ${mark.y.toFixed(2)}; Blender's camera sees the light at ${expected.x.toFixed(2)}, ${expected.y.toFixed(2)}`);
    t.diagnostic(`marker ${Math.hypot(mark.x - expected.x, mark.y - expected.y).toFixed(4)} px from Blender's projection`);
    const first = await shown(page);

    // Drag the marker into the frame.
    const start = await page.evaluate(() => {
      const r = document.getElementById('canvas').getBoundingClientRect(), m = window.prismView.lightMarks.find((k) => !k.aim);
      return {x: r.left + m.sx, y: r.top + m.sy, left: r.left, top: r.top};
    });
    await page.mouse.move(start.x, start.y);
    await page.mouse.down();
    for (let k = 1; k <= 10; ++k) await page.mouse.move(start.x + 12 * k, start.y + 11 * k);
    await page.mouse.up();
    await settled(page);
    const dragged = (await serverRelit(page)).lights[0];
    assert.ok(!('from' in dragged), 'a Blender light stays in Blender\'s terms');
    assert.notDeepStrictEqual(dragged.blender.location, key.location, 'the drag moved location');
    assert.deepStrictEqual(dragged.blender.direction, key.direction, 'and left the aim alone');
    // The light is where the pointer let go, as Blender's camera sees it.
    const {zoom, panX, panY} = await page.evaluate(() => ({zoom: window.prismView.zoom, panX: window.prismView.panX, panY: window.prismView.panY}));
    const let_go = {x: (start.x + 120 - start.left - panX) / zoom, y: (start.y + 110 - start.top - panY) / zoom};
    const seen = blenderProject(camera, dragged.blender.location, frame.w, frame.h);
    assert.ok(Math.hypot(seen.x - let_go.x, seen.y - let_go.y) <= 2,
      `the moved light is seen at ${seen.x.toFixed(2)}, ${seen.y.toFixed(2)}, the pointer let go at ${let_go.x.toFixed(2)}, ${let_go.y.toFixed(2)}`);
    t.diagnostic(`moved light ${Math.hypot(seen.x - let_go.x, seen.y - let_go.y).toFixed(4)} px from the pointer's release`);
    const afterDrag = await shown(page);
    assert.ok(worstDifference(afterDrag.pixels, first.pixels) > 8, 'the picture followed the light');
    assert.strictEqual(await page.evaluate(() => window.prismView.history.undo), 1, 'the drag is one step');

    // The panel: power in watts, and the colour.
    const units = await page.$eval('#lightList .light', (el) => el.textContent);
    assert.match(units, /power \(W\)/);
    assert.strictEqual(await page.$eval('#lightList [data-light=intensity]', (el) => Number(el.value)), key.energy);
    await page.$eval('#lightList [data-light=intensity]', (el) => {
      el.value = '1200';
      el.dispatchEvent(new Event('change'));
    });
    await page.waitForFunction(() => window.prismView.history.undo === 2, {polling: 100});
    await settled(page);
    const dimmer = await shown(page);
    assert.ok(worstDifference(dimmer.pixels, afterDrag.pixels) > 8, 'less power, another picture');
    await page.$eval('#lightList [data-light=colour]', (el) => {
      el.value = '#99ccff';
      el.dispatchEvent(new Event('input'));
      el.dispatchEvent(new Event('change'));
    });
    await page.waitForFunction(() => window.prismView.history.undo === 3, {polling: 100});
    await settled(page);
    let edited = (await serverRelit(page)).lights[0].blender;
    assert.strictEqual(edited.energy, 1200);
    assert.deepStrictEqual(edited.color, [0x99 / 255, 0xcc / 255, 1]);
    assert.deepStrictEqual(edited.location, dragged.blender.location, 'the panel\'s edits kept the drag');
    const bluer = await shown(page);
    assert.ok(worstDifference(bluer.pixels, dimmer.pixels) > 8, 'a bluer light, another picture');

    // The stops slider: two inputs while it is held, one step, -1 stop at the end: half the power.
    await page.$eval('#lightList [data-light=stops]', (el) => {
      for (const v of ['-0.5', '-1']) {
        el.value = v;
        el.dispatchEvent(new Event('input'));
      }
      el.dispatchEvent(new Event('change'));
    });
    await page.waitForFunction(() => window.prismView.history.undo === 4, {polling: 100});
    await settled(page);
    assert.strictEqual((await serverRelit(page)).lights[0].blender.energy, 600);
    assert.strictEqual(await page.$eval('#lightList [data-light=stops]', (el) => Number(el.value)), 0, 'the slider back at 0 stops');
    // The spot's cone.
    assert.strictEqual(await page.$eval('#lightList [data-light=spot_size_deg]', (el) => Number(el.value)), key.spot_size_deg);
    await page.$eval('#lightList [data-light=spot_size_deg]', (el) => {
      el.value = '35';
      el.dispatchEvent(new Event('change'));
    });
    await page.waitForFunction(() => window.prismView.history.undo === 5, {polling: 100});
    await settled(page);
    assert.strictEqual((await serverRelit(page)).lights[0].blender.spot_size_deg, 35);
    const narrower = await shown(page);
    assert.ok(worstDifference(narrower.pixels, bluer.pixels) > 8, 'a narrower cone, another picture');

    // The aim: drag the spot's handle. direction turns, and rotation_euler_deg with it (the loader
    // refuses the two disagreeing); the handle stays on the line from the light to the pointer.
    const handle = await page.evaluate(() => {
      const r = document.getElementById('canvas').getBoundingClientRect(), s = window.prismView;
      const a = s.lightMarks.find((m) => m.aim), m = s.lightMarks.find((k) => !k.aim);
      return {x: r.left + a.sx, y: r.top + a.sy, lx: r.left + m.sx, ly: r.top + m.sy};
    });
    await page.mouse.move(handle.x, handle.y);
    await page.mouse.down();
    for (let k = 1; k <= 6; ++k) await page.mouse.move(handle.x + 5 * k, handle.y - 3 * k);
    await page.mouse.up();
    await page.waitForFunction(() => window.prismView.history.undo === 6, {polling: 100});
    await settled(page);
    edited = (await serverRelit(page)).lights[0].blender;
    assert.deepStrictEqual(edited.location, dragged.blender.location, 'aiming left the light where it was');
    assert.notDeepStrictEqual(edited.direction, key.direction);
    const [a, b, c] = edited.rotation_euler_deg.map((v) => v * Math.PI / 180);
    // Blender's XYZ Euler: R = Rz(c) Ry(b) Rx(a), the light shining down its -Z.
    const down = [-(Math.cos(c) * Math.sin(b) * Math.cos(a) + Math.sin(c) * Math.sin(a)),
                  -(Math.sin(c) * Math.sin(b) * Math.cos(a) - Math.cos(c) * Math.sin(a)), -Math.cos(b) * Math.cos(a)];
    for (let k = 0; k < 3; ++k) assert.ok(Math.abs(down[k] - edited.direction[k]) < 1e-6, `euler angles agree with direction: ${down} ${edited.direction}`);
    const after = await page.evaluate(() => {
      const r = document.getElementById('canvas').getBoundingClientRect(), a = window.prismView.lightMarks.find((m) => m.aim);
      return {x: r.left + a.sx, y: r.top + a.sy};
    });
    const released = {x: handle.x + 30, y: handle.y - 18};
    const cross = ((released.x - handle.lx) * (after.y - handle.ly) - (released.y - handle.ly) * (after.x - handle.lx)) /
                  Math.hypot(released.x - handle.lx, released.y - handle.ly);
    t.diagnostic(`aim handle ${Math.abs(cross).toFixed(4)} px off the line from the light to the pointer`);
    assert.ok(Math.abs(cross) < 1, `the handle ${cross.toFixed(3)} px off the line from the light to the pointer`);
    const last = await shown(page);
    assert.ok(!last.proxy);
    assert.ok(worstDifference(last.pixels, narrower.pixels) > 8, 'the spot turned: another picture');

    // Saved, and run: the same picture.
    const saved = path.join(dir, 'saved.json');
    await page.$eval('#savePath', (el, f) => { el.value = f; }, saved);
    await page.click('#save');
    await page.waitForFunction(() => document.getElementById('saved').textContent.startsWith('saved'), {polling: 100});
    assert.deepStrictEqual(JSON.parse(fs.readFileSync(saved, 'utf8')).nodes.relit.lights[0].blender, edited);
    const runDir = path.join(dir, 'run');
    h.run(['run', saved, '--out-dir', runDir, '--quiet']);
    const png = await pngPixels(page, path.join(runDir, 'cycles_relight.png'));
    assert.strictEqual(png.width, last.width);
    assert.strictEqual(png.height, last.height);
    const worst = worstDifference(png.pixels, last.pixels);
    t.diagnostic(`prism run of the saved graph against the last picture: largest difference ${worst}/255`);
    assert.ok(worst <= 1, `prism run of the saved graph: largest difference ${worst}/255`);
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});

// Lights by name, in each of Blender's forms: camera.json's own keys (an upper-case type), wrapped
// in {"blender": ...}, and read from camera.json by pointer, which is the file's to change.
test('Blender lights by name: bare keys and wrapped ones are edited where they are; one read by pointer is left alone', async (t) => {
  const dir = h.tempDir('blender-forms');
  const set = path.join(h.sourceDir, 'tests/data/cycles-set');
  const cameraJson = JSON.parse(fs.readFileSync(path.join(set, 'camera.json'), 'utf8'));
  const graph = JSON.parse(fs.readFileSync(path.join(h.sourceDir, 'graphs/cycles_relight.json'), 'utf8'));
  graph.nodes.passes.file = path.join(set, 'passes.exr');
  const relit = graph.nodes.relit;
  // The bounce and its settings are not what this is about, and cost time.
  for (const k of Object.keys(relit)) if (k.startsWith('bounce') || k.startsWith('ground')) delete relit[k];
  relit.lights = {
    fill: cameraJson.lights_passes.fill,
    sky: {blender: cameraJson.lights_passes.sky},
    key: {blender: {file: 'camera.json', pointer: '/lights_relit_move/key'}},  // a pointer reads beside the graph
  };
  fs.copyFileSync(path.join(set, 'camera.json'), path.join(dir, 'camera.json'));
  fs.writeFileSync(path.join(dir, 'graph.json'), JSON.stringify(graph));
  const view = await h.startView([path.join(dir, 'graph.json'), '--out-dir', dir], {cwd: dir});
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.showLightsAtOneToOne(page, 'relit');
    await settled(page);
    // The rows in the document's order of names (the server writes an object's keys sorted).
    const rows = await page.$$eval('#lightList .light', (els) => els.map((el) => el.textContent));
    assert.strictEqual(rows.length, 3);
    const row = (name) => rows.findIndex((r) => r.startsWith(` ${name}`));
    assert.match(rows[row('fill')], /fill power \(W\)/);
    assert.match(rows[row('sky')], /sky strength \(W\/m²\)/);
    assert.match(rows[row('key')], /key: read from camera\.json/);
    assert.strictEqual(await page.$$eval('#lightList [data-light=intensity]', (els) => els.length), 2, 'no field for the key');
    // fill's marker, where Blender's camera sees it; none for the key, whose place is in the file.
    const frame = await page.evaluate(() => ({w: window.prismView.pictures.a.frameWidth, h: window.prismView.pictures.a.frameHeight}));
    const marks = await page.evaluate(() => window.prismView.lightMarks);
    assert.ok(!marks.some((m) => m.i === row('key')), 'no marker for a light read by pointer');
    const fillMark = marks.find((m) => m.i === row('fill'));
    const expected = blenderProject(relit.camera.blender, cameraJson.lights_passes.fill.location, frame.w, frame.h);
    const off = Math.hypot(fillMark.x - expected.x, fillMark.y - expected.y);
    t.diagnostic(`fill's marker ${off.toFixed(4)} px from Blender's projection`);
    assert.ok(off <= 2, `fill's marker ${off} px from its projection`);
    const setPower = async (name, value, steps) => {
      await page.$eval(`#lightList div[data-light="${row(name)}"] [data-light=intensity]`, (el, v) => {
        el.value = String(v);
        el.dispatchEvent(new Event('change'));
      }, value);
      await page.waitForFunction((u) => window.prismView.history.undo === u, {polling: 100}, steps);
      await settled(page);
    };
    await setPower('fill', 250, 1);
    await setPower('sky', 2.5, 2);
    const lights = (await serverRelit(page)).lights;
    assert.strictEqual(lights.fill.energy, 250);
    assert.ok(!('blender' in lights.fill), 'camera.json\'s keys stay as they were given');
    assert.strictEqual(lights.sky.blender.energy, 2.5);
    assert.deepStrictEqual(lights.key, relit.lights.key);
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
});
