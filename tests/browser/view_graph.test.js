// prism view on graphs/beauty.json: every node drawn by Graphviz, clicking one views it; the
// server refuses requests without the token and listens on loopback only; Ctrl-C ends it.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const http = require('http');
const os = require('os');
const path = require('path');
const h = require('./harness');

function get(port, pathAndQuery, host = '127.0.0.1') {
  return new Promise((resolve, reject) => {
    http.get({host, port, path: pathAndQuery}, (res) => {
      let body = '';
      res.on('data', (d) => { body += d; });
      res.on('end', () => resolve({status: res.statusCode, body}));
    }).on('error', reject);
  });
}

// The listening sockets of a port in /proc/net/tcp{,6}: their local addresses, as the kernel has them.
function listeners(port) {
  const hexPort = port.toString(16).toUpperCase().padStart(4, '0');
  const out = [];
  for (const f of ['/proc/net/tcp', '/proc/net/tcp6']) {
    if (!fs.existsSync(f)) continue;
    for (const line of fs.readFileSync(f, 'utf8').split('\n').slice(1)) {
      const cols = line.trim().split(/\s+/);
      if (cols.length > 3 && cols[3] === '0A' && cols[1].endsWith(`:${hexPort}`)) out.push(cols[1].split(':')[0]);
    }
  }
  return out;
}

test('beauty.json: every node drawn, 403 without the token, loopback only', async () => {
  const graph = JSON.parse(fs.readFileSync(path.join(h.sourceDir, 'graphs/beauty.json'), 'utf8'));
  const view = await h.startView(['graphs/beauty.json']);
  const browser = await h.launch();
  try {
    const page = await h.openPage(browser, view.url);
    const drawn = await page.$$eval('#graph svg g.node', (gs) => gs.map((g) => g.querySelector('title').textContent));
    assert.deepStrictEqual(drawn.sort(), Object.keys(graph.nodes).sort());
    // Each node shows its op under its name, as laid out by dot.
    const labels = await page.$$eval('#graph svg g.node', (gs) => gs.map((g) => g.textContent));
    for (const [name, body] of Object.entries(graph.nodes))
      assert.ok(labels.some((l) => l.includes(name) && l.includes(body.op)), `node ${name} shows op ${body.op}`);
    // Edges: one per reference the server resolved.
    const described = JSON.parse((await get(view.port, `/api/graph?token=${view.token}`)).body);
    const references = described.nodes.reduce((n, node) => n + node.inputs.length, 0);
    assert.ok(references > 0);
    assert.strictEqual(await page.$$eval('#graph svg g.edge', (gs) => gs.length), references);
    await h.clickNode(page, 'exr');
    assert.strictEqual(await page.$eval('#paramsTitle', (e) => e.textContent), 'exr (write)');
    assert.ok(await page.$('#params [data-param="file"]'), 'the write\'s file parameter has a widget');

    for (const p of ['/', '/app.js', '/api/graph', '/api/nodes', '/api/image?node=rebuilt', '/api/probe?node=passes&x=1&y=1'])
      assert.strictEqual((await get(view.port, p)).status, 403, `${p} without the token`);
    assert.strictEqual((await get(view.port, `/api/graph?token=${'0'.repeat(view.token.length)}`)).status, 403, 'a wrong token');
    assert.strictEqual((await get(view.port, `/api/graph?token=${view.token.slice(0, -1)}`)).status, 403, 'a prefix of the token');
    assert.strictEqual((await get(view.port, `/api/graph?token=${view.token}`)).status, 200);

    assert.deepStrictEqual(listeners(view.port), ['0100007F'], 'one listening socket, on 127.0.0.1');
    for (const addrs of Object.values(os.networkInterfaces()))
      for (const a of addrs)
        if (a.family === 'IPv4' && !a.internal)
          await assert.rejects(get(view.port, `/api/graph?token=${view.token}`, a.address), /ECONNREFUSED/, a.address);
  } finally {
    await browser.close();
    const code = await h.stopView(view);
    assert.strictEqual(code, 0, `Ctrl-C ends prism view cleanly (stderr: ${view.stderr()})`);
  }
});
