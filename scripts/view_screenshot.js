// The README's screenshot of prism view (docs/images/viewer.png): graphs/relight.json, the relit
// beauty with its key light drawn, the probe under the cursor. Needs a build and tests/browser's
// npm packages:  node scripts/view_screenshot.js [OUT.png]
'use strict';
const path = require('path');
const h = require('../tests/browser/harness');

(async () => {
  const out = process.argv[2] || path.join(h.sourceDir, 'docs/images/viewer.png');
  const view = await h.startView([path.join(h.sourceDir, 'graphs/relight.json'), '--set', 'passes.spp=4', '--out-dir', h.tempDir('shot')]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    await h.clickNode(page, 'relit');
    await h.waitForPicture(page, 'relit');
    await page.select('#nodeB', 'preview');
    await h.waitForPicture(page, 'relit');
    await page.select('#compare', 'difference');
    await h.waitForPicture(page, 'relit');
    await page.waitForFunction(() => window.prismView.pictures.difference, {polling: 100});
    await page.select('#compare', 'wipe');
    await page.waitForFunction(() => window.prismView.pictures.b, {polling: 100});
    await page.select('#compare', 'a');
    await page.click('#zoomOut');
    const at = await page.evaluate(() => {
      const r = document.getElementById('canvas').getBoundingClientRect(), s = window.prismView;
      return {x: r.left + s.panX + 330 * s.zoom, y: r.top + s.panY + 300 * s.zoom};
    });
    await page.mouse.move(at.x, at.y);
    await page.waitForFunction(() => window.prismView.probe, {polling: 100});
    await new Promise((r) => setTimeout(r, 300));
    await page.screenshot({path: out});
    if (errors.length) throw new Error(`page errors: ${errors.join('; ')}`);
    console.log(`wrote ${out}`);
  } finally {
    await browser.close();
    await h.stopView(view);
  }
})().catch((e) => { console.error(e); process.exit(1); });
