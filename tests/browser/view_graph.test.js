// prism view on graphs/beauty.json: every node drawn by Graphviz, clicking one views it; the
// server refuses requests without the token and listens on loopback only, and so does its
// WebSocket, which also refuses a page of another origin; Ctrl-C ends it.
'use strict';
const test = require('node:test');
const assert = require('node:assert');
const fs = require('fs');
const http = require('http');
const net = require('net');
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

// The status code a WebSocket handshake gets (101: accepted), sent by hand so that its Origin can
// be any (a browser sends its page's own).
function upgrade(port, query, origin, host = '127.0.0.1') {
  return new Promise((resolve, reject) => {
    const socket = net.connect({host, port}, () => {
      socket.write(`GET /live${query} HTTP/1.1\r\nHost: 127.0.0.1:${port}\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n` +
        `Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\nOrigin: ${origin}\r\n\r\n`);
    });
    let head = '';
    socket.on('data', (d) => {
      head += d;
      const line = head.split('\r\n')[0];
      if (head.includes('\r\n')) { socket.destroy(); resolve(Number(line.split(' ')[1])); }
    });
    socket.on('error', reject);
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

    for (const p of ['/', '/api/graph', '/api/nodes', '/api/image?node=rebuilt', '/api/probe?node=passes&x=1&y=1'])
      assert.strictEqual((await get(view.port, p)).status, 403, `${p} without the token`);
    // The page's script holds nothing of the session: it loads without the token.
    assert.strictEqual((await get(view.port, '/app.js')).status, 200);
    assert.strictEqual((await get(view.port, `/api/graph?token=${'0'.repeat(view.token.length)}`)).status, 403, 'a wrong token');
    assert.strictEqual((await get(view.port, `/api/graph?token=${view.token.slice(0, -1)}`)).status, 403, 'a prefix of the token');
    assert.strictEqual((await get(view.port, `/api/graph?token=${view.token}`)).status, 200);

    // The drag's WebSocket: the token in its query and the page's own origin, or 403.
    const live = JSON.parse((await get(view.port, `/api/live?token=${view.token}`)).body).port;
    const origin = `http://127.0.0.1:${view.port}`;
    assert.strictEqual(await upgrade(live, `?token=${view.token}`, origin), 101, 'the page\'s handshake');
    assert.strictEqual(await upgrade(live, '', origin), 403, 'a handshake without the token');
    const wrong = view.token.slice(0, -1) + (view.token.endsWith('0') ? '1' : '0');
    assert.strictEqual(await upgrade(live, `?token=${wrong}`, origin), 403, 'a wrong token');
    assert.strictEqual(await upgrade(live, `?token=${view.token}`, 'http://example.com'), 403, 'a page of another origin');
    assert.deepStrictEqual(listeners(live), ['0100007F'], 'the WebSocket listens on 127.0.0.1 only');
    // What is not a request of a drag is answered with an error, and the connection stays up.
    const answers = await page.evaluate(async (port, token) => {
      const ws = new WebSocket(`ws://127.0.0.1:${port}/live?token=${token}`);
      ws.binaryType = 'arraybuffer';
      await new Promise((resolve) => { ws.onopen = resolve; });
      const ask = (text) => new Promise((resolve) => {
        ws.onmessage = (m) => {
          const n = new DataView(m.data).getUint32(0, true);
          const head = JSON.parse(new TextDecoder().decode(new Uint8Array(m.data, 4, n)));
          resolve({status: head.status, body: new TextDecoder().decode(new Uint8Array(m.data, 4 + n)),
            signature: Array.from(new Uint8Array(m.data, 4 + n, Math.min(4, m.data.byteLength - 4 - n)))});
        };
        ws.send(text);
      });
      const out = [];
      // A message nested 100k deep (issue 32, case 5: it crashed the server) is refused as the graph
      // loader refuses one.
      const deep = '{"method": "GET", "path": "/api/image", "query": ' + '['.repeat(100000) + ']'.repeat(100000) + '}';
      for (const text of ['not json', deep, JSON.stringify({method: 'POST', path: '/api/save'}),
        JSON.stringify({method: 'POST', path: '/api/param', body: JSON.stringify({node: 'nope', param: 'gain', value: 1})}),
        JSON.stringify({method: 'GET', path: '/api/image', query: {node: 'rebuilt', format: 'png'}})])
        out.push(await ask(text));
      ws.close();
      return out;
    }, live, view.token);
    assert.strictEqual(answers[0].status, 400);
    assert.match(answers[0].body, /not valid JSON/, 'a message that is not JSON');
    assert.strictEqual(answers[1].status, 400);
    assert.match(answers[1].body, /nested at most 128 levels deep/, 'a message nested 100k deep');
    assert.strictEqual(answers[2].status, 400);
    assert.match(answers[2].body, /expected GET \/api\/image or POST \/api\/param/, 'a route a drag does not take (save)');
    assert.strictEqual(answers[3].status, 400);
    assert.match(answers[3].body, /nope/, 'an edit of a node the graph does not have names it');
    assert.strictEqual(answers[4].status, 200, 'and then a picture, on the same connection');
    assert.deepStrictEqual(answers[4].signature, [0x89, 0x50, 0x4e, 0x47], 'a PNG');
    // Handshakes left hanging hold at most 32 connections (viewer/live.cpp); the rest are closed at
    // once, and once the hanging ones go, handshakes are answered again.
    const hanging = await Promise.all(Array.from({length: 40}, () => new Promise((resolve, reject) => {
      const c = net.connect({host: '127.0.0.1', port: live}, () => resolve(c));
      c.on('error', reject);
    })));
    const closedByServer = await Promise.all(hanging.map((c) => new Promise((resolve) => {
      const timer = setTimeout(() => resolve(false), 1500);
      c.on('close', () => { clearTimeout(timer); resolve(true); });
    })));
    const closedCount = closedByServer.filter(Boolean).length;
    // The page's own two sockets count too.
    assert.ok(closedCount >= 8 && closedCount <= 12, `${closedCount} of 40 hanging connections closed by the server`);
    for (const c of hanging) c.destroy();
    await new Promise((r) => setTimeout(r, 200));
    assert.strictEqual(await upgrade(live, `?token=${view.token}`, origin), 101, 'a handshake after the hanging ones went');

    assert.deepStrictEqual(listeners(view.port), ['0100007F'], 'one listening socket, on 127.0.0.1');
    for (const addrs of Object.values(os.networkInterfaces()))
      for (const a of addrs)
        if (a.family === 'IPv4' && !a.internal)
          for (const port of [view.port, live])
            await assert.rejects(get(port, `/api/graph?token=${view.token}`, a.address), /ECONNREFUSED/, a.address);
  } finally {
    await browser.close();
    const code = await h.stopView(view);
    assert.strictEqual(code, 0, `Ctrl-C ends prism view cleanly (stderr: ${view.stderr()})`);
  }
});
