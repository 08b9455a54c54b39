// prism view: latency from a pointer move to new pixels on screen while a relight light is
// dragged, in headless Chromium, from the page's own performance marks (viewer/web/js/lights.js).
//   node bench/view_latency.js [WIDTHxHEIGHT ...] [--transport rgba|png|rgb] [--inflight 1|2] [--driver page|cdp]
//                              [--live 1|0] [--settle MS] [--moves 50] [--interval 16 (cdp only)]
//   node bench/view_latency.js --graph cycles [--seed 3] [--moves 300] [...]
// --graph cycles drags the Blender key of graphs/cycles_relight.json, its recipe put on a family
// seed's 1920x1080 Cycles passes as bench/family/score.py's relight_graph() does (the seed's moved
// light, materials and camera), from $PRISM_FAMILY_DIR (default ~/.cache/prism/family-1080)/groups/
// seed-N; the size is the render's. It releases the pointer at the last move and also prints the
// drag's previews a second while the pointer was down and the time from the last move to the
// whole recipe's picture on screen (issue 28's two figures).
// Prints, per size: the median and 95th percentile latency over the moves, updates per second
// (frames presented from the drag's first move to its last picture), and the median of each part of a frame: the edit
// (the graph re-validated), evaluation, display transform and encoding as the server timed them,
// transfer (the request's time less those), decoding or putImageData, drawing until presented.
'use strict';
const fs = require('fs');
const os = require('os');
const path = require('path');
const h = require('../tests/browser/harness');

const args = process.argv.slice(2);
const option = (name, fallback) => { const i = args.indexOf(name); return i < 0 ? fallback : args.splice(i, 2)[1]; };
const transport = option('--transport', 'rgba');  // the page's default (viewer/web/js/api.js)
const inflight = option('--inflight', '2');  // edits out at a time (viewer/web/js/api.js)
const live = option('--live', '1');          // 0: the edits go by HTTP, not the page's WebSockets
// Milliseconds between zooming out and pressing on the light (0: at once; a person takes longer,
// and the page prepares the drag's proxy meanwhile, viewer/web/js/display.js warmProxy).
const settle = Number(option('--settle', 0));
const driver = option('--driver', 'page');    // page: moves at the page's frame rate; cdp: puppeteer's mouse
const interval = Number(option('--interval', 16));
const graph = option('--graph', 'relight');  // relight: graphs/relight.json rendered at each size; cycles: above
const seed = option('--seed', '3');
// 300 moves for the Cycles drag: 5 s at the display's rate, for previews that take a large part
// of a second each to be counted at all.
const moves = Number(option('--moves', graph === 'cycles' ? 300 : 50));
// When the pointer comes up: 'idle' once the drag's last picture is drawn (the table's figures),
// 'now' at the last move, as a person lets go, timing the full picture that follows.
const release = option('--release', graph === 'cycles' ? 'now' : 'idle');
const sizes = graph === 'cycles' ? ['family'] : args.length ? args : ['640x480', '1920x1080'];

const quantile = (v, q) => { const s = [...v].sort((a, b) => a - b); return s[Math.min(s.length - 1, Math.floor(q * s.length))]; };
const median = (v) => quantile(v, 0.5);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

// The family seed's folder: $PRISM_FAMILY_DIR/groups/seed-N, as bench/family/render.sh writes it.
const familyDir = () => path.join(process.env.PRISM_FAMILY_DIR || path.join(os.homedir(), '.cache/prism/family-1080'), 'groups', `seed-${seed}`);

// graphs/cycles_relight.json on a family seed, built as bench/family/score.py's relight_graph()
// builds it (the same recipe for every seed; only what camera.json says of the seed put in): the
// seed's passes, its moved light's group out and that light moved as Cycles rendered it, with the
// recipe's shadow settings; each material's Principled inputs with the recipe's model and colour
// space; the seed's camera. The writes are left out: the bench looks, it writes nothing.
function cyclesGraph(seedDir, dir) {
  const g = JSON.parse(fs.readFileSync(path.join(h.sourceDir, 'graphs/cycles_relight.json'), 'utf8'));
  const cam = JSON.parse(fs.readFileSync(path.join(seedDir, 'camera.json'), 'utf8'));
  const nodes = g.nodes, relit = nodes.relit, mover = cam.moved_light;
  nodes.passes.file = path.join(seedDir, 'passes.exr');
  relit.old_group = `passes.ViewLayer.Combined_${mover}`;
  const {name, blender, ...template} = relit.lights[0];
  relit.lights = [{...template, name: mover, blender: cam.lights_relit_move[mover]}];
  const {base_color, roughness, metallic, specular, ...setting} = Object.values(relit.materials)[0];
  relit.materials = Object.fromEntries(Object.entries(cam.materials).map(([n, m]) =>
    [n, {...setting, base_color: m.base_color, roughness: m.roughness, metallic: m.metallic}]));
  relit.camera = {blender: cam.camera};
  delete nodes.exr;
  delete nodes.preview;
  const file = path.join(dir, `cycles_relight_seed-${seed}.json`);
  fs.writeFileSync(file, JSON.stringify(g, null, 1));
  return {file, width: cam.width, height: cam.height};
}

async function measure(size) {
  const dir = h.tempDir('bench');
  let view, label = size;
  if (graph === 'cycles') {
    const c = cyclesGraph(familyDir(), dir);
    label = `${c.width}x${c.height} Cycles (seed-${seed})`;
    view = await h.startView([c.file, '--out-dir', dir]);
  } else {
    const [w, hgt] = size.split('x').map(Number);
    view = await h.startView([path.join(h.sourceDir, 'graphs/relight.json'), '--set', `passes.width=${w}`,
      '--set', `passes.height=${hgt}`, '--set', 'passes.spp=1', '--out-dir', dir]);
  }
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, `${view.url}&transport=${transport}&inflight=${inflight}&live=${live}`);
    const opened = Date.now();
    await h.clickNode(page, 'relit');
    await h.waitForPicture(page, 'relit');
    const firstMs = Date.now() - opened;
    await page.waitForFunction(() => (window.prismView.lightMarks || []).length > 0, {polling: 100});
    // The light's own marker, not a spot's aim square, nor the arrow on the canvas's edge that
    // stands for a light off the view (relight.json's key is above the frame at fit): zoom out
    // until it is on the canvas.
    const marker = () => page.evaluate(() => {
      const c = document.getElementById('canvas');
      return (window.prismView.lightMarks || []).find((m) => !m.aim && !m.edge &&
        m.sy > 10 && m.sy < c.height - 10 && m.sx > 10 && m.sx < c.width - 10) || null;
    });
    for (let k = 0; k < 4 && !(await marker()); ++k) await page.click('#zoomOut');
    if (settle > 0) {
      await sleep(settle);
      await h.waitForPicture(page, 'relit');
    }
    // Where the marker never came on the canvas (a light behind the camera), its edge arrow,
    // which drags as the marker does.
    const onEdge = !(await marker());
    const start = await page.evaluate(() => {
      const r = document.getElementById('canvas').getBoundingClientRect(), c = document.getElementById('canvas');
      const m = window.prismView.lightMarks.find((k) => !k.aim && !k.edge && k.sy > 10 && k.sy < c.height - 10 && k.sx > 10 && k.sx < c.width - 10) ||
        window.prismView.lightMarks.find((k) => !k.aim);
      return {x: r.left + m.sx, y: r.top + m.sy};
    });
    await page.mouse.move(start.x, start.y);
    await page.mouse.down();
    // Puppeteer keeps DevTools' Network domain on, and Chromium then sends it a base64 copy of
    // every WebSocket message: over a 300-move drag at 640x480 that cost the browser and this
    // process 1.5 s of CPU that a person's browser does not spend. Off for the drag.
    // (puppeteer's own session: a second CDP session's Network.disable leaves the first's on).
    if (typeof page._client !== 'function') throw new Error('puppeteer-core changed: no page._client() to turn the Network domain off');
    await page._client().send('Network.disable');
    await page.evaluate(() => {
      window.prismView.updates = [];
      window.prismView.frames = [];
      performance.clearMeasures();
      window.prismView.dragStart = performance.now();
      // The last move's time, whichever driver moved the pointer (the page's own clock).
      document.getElementById('canvas').addEventListener('pointermove', () => { window.benchLastMove = performance.now(); }, {capture: true});
    });
    const t0 = Date.now();
    // A circle around the start, so the light keeps moving over lit surfaces.
    const at = (k) => ({x: start.x + 40 * Math.sin(k / 8), y: start.y + 25 * (1 - Math.cos(k / 8))});
    let moveMs;
    if (driver === 'page') {
      // One pointermove per animation frame, as Chromium delivers a real mouse's moves to a page,
      // dispatched by the page itself: puppeteer's mouse.move waits for each event's round trip
      // through the DevTools protocol, which on this machine caps the moves near 40 a second.
      moveMs = await page.evaluate(async (points, now) => {
        const c = document.getElementById('canvas'), t = performance.now();
        for (const p of points) {
          await new Promise((r) => requestAnimationFrame(r));
          c.dispatchEvent(new PointerEvent('pointermove', {clientX: p.x, clientY: p.y, bubbles: true, pointerId: 1,
            isPrimary: true, pointerType: 'mouse', buttons: 1}));
        }
        // Let go where the last move left the pointer, in the same task.
        if (now) c.dispatchEvent(new PointerEvent('pointerup', {clientX: points[points.length - 1].x, clientY: points[points.length - 1].y,
          bubbles: true, pointerId: 1, isPrimary: true, pointerType: 'mouse', buttons: 0}));
        return performance.now() - t;
      }, Array.from({length: moves}, (_, k) => at(k + 1)), release === 'now');
    } else {
      for (let k = 1; k <= moves; ++k) {
        await page.mouse.move(at(k).x, at(k).y);
        if (k < moves || release !== 'now') await sleep(interval);
      }
      moveMs = Date.now() - t0;
      if (release === 'now') await page.mouse.up();
    }
    let full = null;
    if (release === 'now') {
      // The whole recipe's picture on screen: the page's picture of the last edit, neither a
      // preview nor a proxy, drawn (state.shown), at the start of the frame that presents it.
      full = await page.evaluate(() => new Promise((resolve) => {
        const s = window.prismView;
        const check = () => {
          const a = s.pictures.a;
          if (!s.drag && !s.inFlight && !s.pending && a && a === s.shown && !a.preview && !a.proxy && a.version === s.version)
            resolve({at: performance.now(), lastMove: window.benchLastMove, version: a.version});
          else requestAnimationFrame(check);
        };
        requestAnimationFrame(check);
      }));
      await h.waitForPicture(page, 'relit');
      if (driver === 'page') await page.mouse.up();  // puppeteer's own mouse, still down (the page has let go)
    } else {
      await h.waitForPicture(page, 'relit');
      await page.mouse.up();
    }
    const r = await page.evaluate(() => ({
      measures: performance.getEntriesByName('pointer-to-pixels').map((m) => m.duration),
      frames: window.prismView.frames,
      // From the drag's start to the last picture presented: the page's own clock, not the polling's.
      dragMs: window.prismView.frames.length ? window.prismView.frames[window.prismView.frames.length - 1].at - window.prismView.dragStart : 0,
      dragStart: window.prismView.dragStart,
      zoom: window.prismView.zoom,
    }));
    if (!r.frames.length) throw new Error(`no frame drawn during the drag (${JSON.stringify(start)})`);
    // Pictures presented in one animation frame are one update on screen: counted by the frame's
    // own time (two callbacks of one frame read different performance.now()s).
    const presentedFrames = new Set(r.frames.map((f) => f.frame)).size;
    const parts = {};
    for (const k of ['edit', 'fetch', 'evaluate', 'display', 'encode', 'decode', 'draw', 'bytes', 'scale'])
      parts[k] = median(r.frames.map((f) => f[k]));
    // Transfer: the image request's time less the server's own work on it.
    parts.transfer = median(r.frames.map((f) => f.fetch - f.edit - f.evaluate - f.display - f.encode));
    // While the pointer was down (to the release at the last move): the frames that presented a
    // new picture, a second, and how many of those pictures were previews.
    let down = null;
    if (full) {
      const held = r.frames.filter((f) => f.at <= full.lastMove);
      const seconds = (full.lastMove - r.dragStart) / 1000;
      down = {frames: new Set(held.map((f) => f.frame)).size, previews: held.filter((f) => f.preview).length, pictures: held.length, seconds,
              afterRelease: r.frames.length - held.length, fullMs: full.at - full.lastMove};
      down.perSecond = down.frames / seconds;
    }
    return {
      size: label, firstMs, onEdge, down, transport: `${transport}, ${inflight} in flight${live === '0' ? ' by HTTP' : ' by WebSocket'}${settle ? `, ${settle} ms after zooming` : ''}`, zoom: r.zoom, moves: r.measures.length,
      medianMs: median(r.measures), p95Ms: quantile(r.measures, 0.95),
      updatesPerSecond: presentedFrames / (r.dragMs / 1000), movesPerSecond: moves / (moveMs / 1000), parts,
      // The rate between the first picture and the last, without the drag's start and the last
      // picture's latency (which bound updatesPerSecond below the display's rate for any drag).
      steadyPerSecond: presentedFrames > 1 ? (presentedFrames - 1) / ((r.frames[r.frames.length - 1].at - r.frames[0].at) / 1000) : 0,
      presentedFrames,
      // The display frames from the first picture's to the last's, at the pointer's rate (the
      // page dispatches one move per frame): how many of them showed a new picture.
      displayFrames: driver !== 'page' ? NaN : Math.round((r.frames[r.frames.length - 1].frame - r.frames[0].frame) / (moveMs / moves)) + 1,
    };
  } finally {
    await browser.close();
    await h.stopView(view);
    fs.rmSync(dir, {recursive: true, force: true});
  }
}

(async () => {
  if (graph === 'cycles' && !['passes.exr', 'camera.json'].every((f) => fs.existsSync(path.join(familyDir(), f)))) {
    console.log(`${familyDir()}: no 1920x1080 family render there; make it with (Blender 3.4, about an hour here):\n` +
      `  PRISM_FAMILY_DIR=$HOME/.cache/prism/family-1080 bash bench/family/render.sh ${seed} -- --size 1920x1080 --spp 4`);
    return;
  }
  if (graph !== 'cycles' && graph !== 'relight') throw new Error(`--graph ${graph}: relight or cycles`);
  for (const size of sizes) {
    const m = await measure(size);
    const p = m.parts;
    console.log(`${m.size} ${m.transport} at zoom ${(100 * m.zoom).toFixed(0)} % (${p.scale === 1 ? 'every pixel' : `proxy at ${(100 * p.scale).toFixed(0)} %`}): ${m.moves} moves, ${m.presentedFrames} frames; pointer-to-pixels median ${m.medianMs.toFixed(1)} ms, ` +
      `p95 ${m.p95Ms.toFixed(1)} ms; ${m.updatesPerSecond.toFixed(1)} updates/s (${m.steadyPerSecond.toFixed(1)} from the first picture to the last, ` +
      (Number.isNaN(m.displayFrames) ? '' : `a new picture in ${m.presentedFrames} of its ${m.displayFrames} frames; `) + `pointer ${m.movesPerSecond.toFixed(1)} moves/s)`);
    console.log(`  per frame (medians, ms): edit ${p.edit.toFixed(1)} | evaluate ${p.evaluate.toFixed(1)} | display transform ${p.display.toFixed(1)} | ` +
      `encode ${p.encode.toFixed(1)} | transfer ${p.transfer.toFixed(1)} (${(p.bytes / 1e6).toFixed(2)} MB) | decode/put ${p.decode.toFixed(1)} | draw+present ${p.draw.toFixed(1)}`);
    const d = m.down;
    if (d) {
      console.log(`  pointer down ${d.seconds.toFixed(2)} s: ${d.perSecond.toFixed(1)} new pictures/s (${d.frames} frames presented a new picture; ` +
        `${d.previews} of its ${d.pictures} pictures previews), ${d.afterRelease} more after the release`);
      console.log(`  last move to the full picture on screen: ${(d.fullMs / 1000).toFixed(2)} s`);
    }
    console.log(`  first picture ${(m.firstMs / 1000).toFixed(2)} s after the node was clicked` + (m.onEdge ? '; dragged by its edge arrow (the marker never came on the canvas)' : ''));
  }
})().catch((e) => { console.error(e); process.exit(1); });
