// prism view against the browser as an attacker uses it (issue 32, cases 1 and 2): a page served
// from another port of 127.0.0.1, opened after the viewer was, tries to change a parameter and to
// save the graph; and an EXR whose channel name carries a DOT node with a javascript: URL is
// drawn in the graph, whose every node is then clicked. Neither may change or run anything.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const http = require('http');
const path = require('path');
const h = require('./harness');
const {writeExr} = require('./exr');

const hostile = `x"]; "s" [URL="javascript:document.title='XSS '+location.search"]; "zz" [label="y`;

function request(port, method, pathAndQuery, headers = {}, body = '') {
  return new Promise((resolve, reject) => {
    const r = http.request({host: '127.0.0.1', port, method, path: pathAndQuery, headers}, (res) => {
      let data = '';
      res.on('data', (d) => { data += d; });
      res.on('end', () => resolve({status: res.statusCode, body: data}));
    });
    r.on('error', reject);
    r.end(body);
  });
}

test('a page of another local port can neither edit nor save; a hostile layer name runs no script', async () => {
  const dir = h.tempDir('security');
  const n = 4 * 3;
  writeExr(path.join(dir, 'plate.exr'), 4, 3, {[`${hostile}.R`]: new Float32Array(n).fill(0.25),
    R: new Float32Array(n).fill(0.5), G: new Float32Array(n).fill(0.5), B: new Float32Array(n).fill(0.5)});
  const graphFile = path.join(dir, 'graph.json');
  fs.writeFileSync(graphFile, JSON.stringify({prism_graph: 1, nodes: {
    plate: {op: 'read', file: 'plate.exr'},
    g: {op: 'grade', input: 'plate', gain: 2},
    odd: {op: 'grade', input: `plate.${hostile}`, gain: 3},
  }}));
  const view = await h.startView([graphFile, '--out-dir', dir], {cwd: dir});
  const browser = await h.launch();
  // The attacker's page, on a port of its own.
  const attacker = http.createServer((req, res) => {
    res.setHeader('Content-Type', 'text/html');
    res.end(`<!doctype html><body><iframe name="sink"></iframe><form id="f" method="POST" enctype="text/plain" target="sink"
        action="http://127.0.0.1:${view.port}/api/save"><input name='{"file": "${dir}/fake_bashrc.json", "x": "' value='"}'></form>
      <script>
        const edit = JSON.stringify({node: 'g', param: 'gain', value: 99});
        const at = (p) => 'http://127.0.0.1:${view.port}' + p;
        (async () => {
          const tries = [
            fetch(at('/api/param'), {method: 'POST', mode: 'no-cors', credentials: 'include', body: edit}),
            fetch(at('/api/param'), {method: 'POST', mode: 'no-cors', credentials: 'include', body: edit,
                                     headers: {'Content-Type': 'text/plain'}}),
            // A custom header needs a preflight, which the viewer never grants.
            fetch(at('/api/param'), {method: 'POST', credentials: 'include', body: edit,
                                     headers: {'X-Prism-Token': 'guess'}}).catch(() => 'refused'),
            fetch(at('/api/graph'), {credentials: 'include'}).then((r) => r.text()).catch(() => 'unreadable'),
          ];
          const answers = await Promise.allSettled(tries);
          window.readGraph = answers[3].value;
          document.getElementById('f').submit();
          window.done = true;
        })();
      </script></body>`);
  });
  await new Promise((resolve) => attacker.listen(0, '127.0.0.1', resolve));
  const attackerPort = attacker.address().port;
  try {
    // The user opens the viewer first (a cookie, were there one, would be set now) and looks.
    const page = await h.openPage(browser, view.url);
    const title = await page.title();
    // Every node of the drawing clicked, the hostile one's among them.
    const drawn = await page.evaluate(() => [...document.querySelectorAll('#graph g.node')].map((g) => g.dataset.node));
    assert.deepStrictEqual(drawn.sort(), ['g', 'odd', 'plate'], 'no node added by the layer name');
    assert.strictEqual(await page.evaluate(() => document.querySelectorAll('#graph a, #graph [href], #graph script').length), 0);
    for (const node of drawn) await h.clickNode(page, node);
    for (const el of await page.$$('#graph text')) await el.click().catch(() => {});
    await new Promise((r) => setTimeout(r, 300));
    assert.strictEqual(await page.title(), title, 'the page title, which the injected URL would set');
    assert.ok(!page.url().startsWith('javascript'), page.url());

    // Then a page of another port, in the same browser.
    const evil = await browser.newPage();
    evil.on('console', (m) => console.error('attacker page:', m.text()));
    evil.on('pageerror', (e) => console.error('attacker page error:', e.message));
    await evil.goto(`http://127.0.0.1:${attackerPort}/`);
    await evil.waitForFunction(() => window.done === true, {timeout: 10000});
    assert.ok(!String(await evil.evaluate(() => window.readGraph)).includes(view.token), 'the token read across origins');
    await new Promise((r) => setTimeout(r, 1000));  // the form's POST has landed
    const graph = JSON.parse((await request(view.port, 'GET', '/api/graph', {'X-Prism-Token': view.token})).body);
    assert.strictEqual(graph.nodes.find((x) => x.name === 'g').written.gain, 2, 'the gain the attacker set');
    assert.ok(!fs.existsSync(path.join(dir, 'fake_bashrc.json')), 'a file saved by the attacker');
    assert.ok(!fs.readdirSync(dir).some((f) => f.includes('bashrc')));
    // The viewer's own page still edits.
    const edited = await page.evaluate(async () => {
      const token = new URLSearchParams(location.search).get('token');
      const r = await fetch(`/api/param?token=${token}`, {method: 'POST', headers: {'X-Prism-Token': token},
        body: JSON.stringify({node: 'g', param: 'gain', value: 4})});
      return r.status;
    });
    assert.strictEqual(edited, 200);
  } finally {
    attacker.close();
    await browser.close();
    await h.stopView(view);
  }
});
