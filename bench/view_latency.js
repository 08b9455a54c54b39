// prism view: latency from a pointer move to new pixels on screen while a relight light is
// dragged, in headless Chromium, from the page's own performance marks (viewer/web/app.js).
//   node bench/view_latency.js [WIDTHxHEIGHT ...] [--transport rgba|png|rgb] [--inflight 1|2] [--driver page|cdp]
//                              [--live 1|0] [--settle MS] [--moves 50] [--interval 16 (cdp only)]
// Prints, per size: the median and 95th percentile latency over the moves, updates per second
// (frames presented from the drag's first move to its last picture), and the median of each part of a frame: the edit
// (the graph re-validated), evaluation, display transform and encoding as the server timed them,
// transfer (the request's time less those), decoding or putImageData, drawing until presented.
'use strict';
const path = require('path');
const h = require('../tests/browser/harness');

const args = process.argv.slice(2);
const option = (name, fallback) => { const i = args.indexOf(name); return i < 0 ? fallback : args.splice(i, 2)[1]; };
const transport = option('--transport', 'rgba');  // the page's default (viewer/web/app.js)
const inflight = option('--inflight', '2');  // edits out at a time (viewer/web/app.js)
const live = option('--live', '1');          // 0: the edits go by HTTP, not the page's WebSockets
// Milliseconds between zooming out and pressing on the light (0: at once; a person takes longer,
// and the page prepares the drag's proxy meanwhile, viewer/web/app.js warmProxy).
const settle = Number(option('--settle', 0));
const driver = option('--driver', 'page');    // page: moves at the page's frame rate; cdp: puppeteer's mouse
const moves = Number(option('--moves', 50));
const interval = Number(option('--interval', 16));
const sizes = args.length ? args : ['640x480', '1920x1080'];

const quantile = (v, q) => { const s = [...v].sort((a, b) => a - b); return s[Math.min(s.length - 1, Math.floor(q * s.length))]; };
const median = (v) => quantile(v, 0.5);
const sleep = (ms) => new Promise((r) => setTimeout(r, ms));

async function measure(size) {
  const [w, hgt] = size.split('x').map(Number);
  const view = await h.startView([path.join(h.sourceDir, 'graphs/relight.json'), '--set', `passes.width=${w}`,
    '--set', `passes.height=${hgt}`, '--set', 'passes.spp=1', '--out-dir', h.tempDir('bench')]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, `${view.url}&transport=${transport}&inflight=${inflight}&live=${live}`);
    await h.clickNode(page, 'relit');
    await h.waitForPicture(page, 'relit');
    await page.waitForFunction(() => (window.prismView.lightMarks || []).length > 0, {polling: 100});
    // The key light sits above the frame: zoom out until its marker is on the canvas.
    for (let k = 0; k < 4; ++k) {
      const inside = await page.evaluate(() => {
        const m = window.prismView.lightMarks[0], c = document.getElementById('canvas');
        return m.sy > 10 && m.sy < c.height - 10 && m.sx > 10 && m.sx < c.width - 10;
      });
      if (inside) break;
      await page.click('#zoomOut');
    }
    if (settle > 0) {
      await sleep(settle);
      await h.waitForPicture(page, 'relit');
    }
    const start = await page.evaluate(() => {
      const r = document.getElementById('canvas').getBoundingClientRect(), m = window.prismView.lightMarks[0];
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
    });
    const t0 = Date.now();
    // A circle around the start, so the light keeps moving over lit surfaces.
    const at = (k) => ({x: start.x + 40 * Math.sin(k / 8), y: start.y + 25 * (1 - Math.cos(k / 8))});
    let moveMs;
    if (driver === 'page') {
      // One pointermove per animation frame, as Chromium delivers a real mouse's moves to a page,
      // dispatched by the page itself: puppeteer's mouse.move waits for each event's round trip
      // through the DevTools protocol, which on this machine caps the moves near 40 a second.
      moveMs = await page.evaluate(async (points) => {
        const c = document.getElementById('canvas'), t = performance.now();
        for (const p of points) {
          await new Promise((r) => requestAnimationFrame(r));
          c.dispatchEvent(new PointerEvent('pointermove', {clientX: p.x, clientY: p.y, bubbles: true, pointerId: 1,
            isPrimary: true, pointerType: 'mouse', buttons: 1}));
        }
        return performance.now() - t;
      }, Array.from({length: moves}, (_, k) => at(k + 1)));
    } else {
      for (let k = 1; k <= moves; ++k) {
        await page.mouse.move(at(k).x, at(k).y);
        await sleep(interval);
      }
      moveMs = Date.now() - t0;
    }
    await h.waitForPicture(page, 'relit');
    await page.mouse.up();
    const r = await page.evaluate(() => ({
      measures: performance.getEntriesByName('pointer-to-pixels').map((m) => m.duration),
      frames: window.prismView.frames,
      // From the drag's start to the last picture presented: the page's own clock, not the polling's.
      dragMs: window.prismView.frames.length ? window.prismView.frames[window.prismView.frames.length - 1].at - window.prismView.dragStart : 0,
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
    return {
      size, transport: `${transport}, ${inflight} in flight${live === '0' ? ' by HTTP' : ' by WebSocket'}${settle ? `, ${settle} ms after zooming` : ''}`, zoom: r.zoom, moves: r.measures.length,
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
  }
}

(async () => {
  for (const size of sizes) {
    const m = await measure(size);
    const p = m.parts;
    console.log(`${m.size} ${m.transport} at zoom ${(100 * m.zoom).toFixed(0)} % (${p.scale === 1 ? 'every pixel' : `proxy at ${(100 * p.scale).toFixed(0)} %`}): ${m.moves} moves, ${m.presentedFrames} frames; pointer-to-pixels median ${m.medianMs.toFixed(1)} ms, ` +
      `p95 ${m.p95Ms.toFixed(1)} ms; ${m.updatesPerSecond.toFixed(1)} updates/s (${m.steadyPerSecond.toFixed(1)} from the first picture to the last, ` +
      (Number.isNaN(m.displayFrames) ? '' : `a new picture in ${m.presentedFrames} of its ${m.displayFrames} frames; `) + `pointer ${m.movesPerSecond.toFixed(1)} moves/s)`);
    console.log(`  per frame (medians, ms): edit ${p.edit.toFixed(1)} | evaluate ${p.evaluate.toFixed(1)} | display transform ${p.display.toFixed(1)} | ` +
      `encode ${p.encode.toFixed(1)} | transfer ${p.transfer.toFixed(1)} (${(p.bytes / 1e6).toFixed(2)} MB) | decode/put ${p.decode.toFixed(1)} | draw+present ${p.draw.toFixed(1)}`);
  }
})().catch((e) => { console.error(e); process.exit(1); });
