// The page's code as ES modules by concern (issue 29, item 4), with no build step: app.js imports
// js/api.js, js/state.js, js/display.js, js/panels.js and js/lights.js, all from the page's own
// origin, which the page's Content-Security-Policy still alone allows.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const http = require('http');
const path = require('path');
const h = require('./harness');

const modules = ['api', 'state', 'display', 'panels', 'lights'];

function get(port, pathAndQuery) {
  return new Promise((resolve, reject) => {
    http.get({host: '127.0.0.1', port, path: pathAndQuery}, (res) => {
      let body = '';
      res.on('data', (d) => { body += d; });
      res.on('end', () => resolve({status: res.statusCode, headers: res.headers, body}));
    }).on('error', reject);
  });
}

test('the modules load from the page\'s origin under its policy; script from anywhere else is refused', async () => {
  const view = await h.startView([path.join(h.sourceDir, 'graphs/beauty.json'), '--set', 'passes.width=64', '--set', 'passes.height=48',
                                  '--set', 'passes.spp=1']);
  // A server of another origin with a script the page must not run.
  const other = http.createServer((req, res) => { res.setHeader('Content-Type', 'text/javascript'); res.end('window.ranForeign = true;'); });
  await new Promise((r) => other.listen(0, '127.0.0.1', r));
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    const violations = [];
    await page.exposeFunction('reportViolation', (v) => violations.push(v));
    await page.evaluate(() => document.addEventListener('securitypolicyviolation', (e) => window.reportViolation(`${e.violatedDirective} ${e.blockedURI}`)));

    // Every module was fetched from the page's origin, and the page works (a node shown).
    const loaded = await page.evaluate(() => performance.getEntriesByType('resource').map((e) => e.name).filter((n) => n.endsWith('.js')));
    for (const m of modules) assert.ok(loaded.includes(`http://127.0.0.1:${view.port}/js/${m}.js`), `js/${m}.js loaded: ${loaded.join(' ')}`);
    assert.ok(loaded.every((n) => n.startsWith(`http://127.0.0.1:${view.port}/`)), loaded.join(' '));
    await h.clickNode(page, 'rebuilt');
    await h.waitForPicture(page, 'rebuilt');
    assert.strictEqual(await page.evaluate(() => typeof window.prismView.graph.nodes), 'object');

    // A script of another origin and an inline one are refused by the policy, and neither runs.
    await page.evaluate((port) => {
      const s = document.createElement('script');
      s.type = 'module';
      s.src = `http://127.0.0.1:${port}/foreign.js`;
      document.body.append(s);
      const inline = document.createElement('script');
      inline.textContent = 'window.ranInline = true;';
      document.body.append(inline);
    }, other.address().port);
    await new Promise((r) => setTimeout(r, 500));
    assert.deepStrictEqual(await page.evaluate(() => [window.ranForeign === true, window.ranInline === true]), [false, false]);
    assert.ok(violations.some((v) => v.startsWith('script-src') && v.includes(`127.0.0.1:${other.address().port}`)), violations.join('; '));
    assert.ok(violations.some((v) => v.startsWith('script-src') && v.endsWith('inline')), violations.join('; '));

    // The modules hold nothing of the session: served without the token, as JavaScript, under the
    // same policy; names outside js/'s own pattern are not.
    for (const m of modules) {
      const r = await get(view.port, `/js/${m}.js`);
      assert.strictEqual(r.status, 200, m);
      assert.match(r.headers['content-type'], /^text\/javascript/);
      assert.match(r.headers['content-security-policy'], /script-src 'self';/);
    }
    for (const bad of ['/js/../graph.json', '/js/%2e%2e/app.js', '/js/State.js', '/js/api.js.map', '/js/a/b.js'])
      assert.strictEqual((await get(view.port, bad)).status, 403, `${bad} needs the token`);
    const missing = await get(view.port, `/js/nothere.js?token=${view.token}`);
    assert.notStrictEqual(missing.status, 200);
  } finally {
    await browser.close();
    await h.stopView(view);
    other.close();
  }
});
