// docs/view.md's screenshot of the light panel: graphs/cycles_relight.json, the Blender key light
// being dragged (the pointer still down), its panel first in the column. Needs a build and
// tests/browser's npm packages:  node scripts/view_screenshot_lights.js [OUT.png]
'use strict';
const path = require('path');
const h = require('../tests/browser/harness');

(async () => {
  const out = process.argv[2] || path.join(h.sourceDir, 'docs/images/viewer_cycles_light.png');
  const view = await h.startView([path.join(h.sourceDir, 'graphs/cycles_relight.json'), '--out-dir', h.tempDir('shot')]);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    const errors = [];
    page.on('pageerror', (e) => errors.push(e.message));
    await h.clickNode(page, 'relit');
    await h.waitForPicture(page, 'relit');
    await page.select('#layer', 'beauty');
    await h.waitForPicture(page, 'relit');
    // 2:1, the frame's top left corner a little in from the canvas's, so the key (above and left of
    // the frame) is on the canvas with the picture.
    await page.evaluate(() => {
      const s = window.prismView;
      s.zoom = 2;
      s.panX = 330;
      s.panY = 300;
    });
    await page.click('#zoomIn');
    await page.click('#zoomOut');
    await page.waitForFunction(() => (window.prismView.lightMarks || []).some((m) => !m.aim && !m.edge), {polling: 100});
    const start = await page.evaluate(() => {
      const r = document.getElementById('canvas').getBoundingClientRect(), m = window.prismView.lightMarks.find((k) => !k.aim);
      return {x: r.left + m.sx, y: r.top + m.sy};
    });
    await page.mouse.move(start.x, start.y);
    await page.mouse.down();
    for (let k = 1; k <= 20; ++k) await page.mouse.move(start.x + 9 * k, start.y + 7 * k);
    await h.waitForPicture(page, 'relit');
    await new Promise((r) => setTimeout(r, 300));
    await page.screenshot({path: out});
    await page.mouse.up();
    if (errors.length) throw new Error(`page errors: ${errors.join('; ')}`);
    console.log(`wrote ${out}`);
  } finally {
    await browser.close();
    await h.stopView(view);
  }
})().catch((e) => { console.error(e); process.exit(1); });
