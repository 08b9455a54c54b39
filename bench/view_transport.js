// prism view: how long headless Chromium takes to receive one picture, by fetch() and by
// XMLHttpRequest, at several sizes, with the server's own work (evaluation, display transform)
// taken out. The node is cached, so the server only transforms and sends.
//   node bench/view_transport.js [--size 1920x1080] [--runs 15] [--scales 0.2,0.4,1]
// Prints, per scale: the bytes, and the median milliseconds of each way (docs/view.md).
'use strict';
const path = require('path');
const h = require('../tests/browser/harness');

const args = process.argv.slice(2);
const option = (name, fallback) => { const i = args.indexOf(name); return i < 0 ? fallback : args[i + 1]; };
const [width, height] = option('--size', '1920x1080').split('x').map(Number);
const runs = Number(option('--runs', 15));
const scales = option('--scales', '0.2,0.4,1').split(',').map(Number);

(async () => {
  const view = await h.startView([path.join(h.sourceDir, 'graphs/relight.json'), '--set', `passes.width=${width}`,
    '--set', `passes.height=${height}`, '--set', 'passes.spp=1', '--out-dir', h.tempDir('transport')]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    await h.clickNode(page, 'relit');
    await h.waitForPicture(page, 'relit');
    const rows = await page.evaluate(async (scales, runs) => {
      const token = new URLSearchParams(location.search).get('token');
      const server = (get) => Number(get('X-Prism-Evaluate-Ms')) + Number(get('X-Prism-Display-Ms'));
      const viaFetch = async (url) => {
        const t = performance.now(), r = await fetch(url), b = await r.arrayBuffer();
        return {ms: performance.now() - t - server((k) => r.headers.get(k)), bytes: b.byteLength};
      };
      const viaXhr = (url) => new Promise((resolve) => {
        const t = performance.now(), x = new XMLHttpRequest();
        x.open('GET', url);
        x.responseType = 'arraybuffer';
        x.onload = () => resolve({ms: performance.now() - t - server((k) => x.getResponseHeader(k)), bytes: x.response.byteLength});
        x.send();
      });
      const median = (v) => [...v].sort((a, b) => a - b)[Math.floor(v.length / 2)];
      const out = [];
      for (const scale of scales) {
        const url = `/api/image?node=relit&layer=beauty&format=rgba&scale=${scale}&token=${token}`;
        await viaFetch(url);  // the proxy's first sampling of the inputs
        const f = [], x = [];
        let bytes = 0;
        for (let i = 0; i < runs; ++i) {
          const a = await viaFetch(url), b = await viaXhr(url);
          f.push(a.ms);
          x.push(b.ms);
          bytes = a.bytes;
        }
        out.push({scale, bytes, fetch: median(f), xhr: median(x)});
      }
      return out;
    }, scales, runs);
    console.log(`${width}x${height}, medians of ${runs}, ms less the server's evaluation and display transform`);
    for (const r of rows)
      console.log(`scale ${r.scale}: ${(r.bytes / 1e6).toFixed(2)} MB  fetch ${r.fetch.toFixed(1)} ms  XMLHttpRequest ${r.xhr.toFixed(1)} ms  (${(r.fetch / r.xhr).toFixed(2)}x)`);
  } finally {
    await browser.close();
    await h.stopView(view);
  }
})().catch((e) => { console.error(e); process.exit(1); });
