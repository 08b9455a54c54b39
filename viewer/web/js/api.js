// The server's HTTP API and the drag's WebSockets (docs/view.md): the token, JSON requests, binary
// pictures by XMLHttpRequest, and the live channel that carries them without an HTTP request each.

// The page's own query: the token, and ?transport, ?live and ?inflight (docs/view.md).
export const pageQuery = new URLSearchParams(location.search);

export const token = pageQuery.get('token') || '';

export function api(path, params = {}) {
  const q = new URLSearchParams(params);
  q.set('token', token);
  return `${path}?${q}`;
}

export async function getJson(path, params) {
  const r = await fetch(api(path, params));
  const j = await r.json();
  if (!r.ok) throw new Error(j.error || r.statusText);
  return j;
}

export async function postJson(path, body) {
  const r = await fetch(api(path), {method: 'POST', headers: {'Content-Type': 'application/json', 'X-Prism-Token': token},
                                    body: JSON.stringify(body)});
  const j = await r.json();
  if (!r.ok) throw new Error(j.error || r.statusText);
  return j;
}

// The transport (docs/view.md has the measurements): raw 8-bit RGBA rows by default. The server
// is on this machine, so bytes are cheap and decoding is not: a 768x432 PNG took the page 15 ms
// to decode, its rows 7 ms to arrive. ?transport=png or rgb asks for those instead.
export const transport = pageQuery.get('transport') || 'rgba';

// A binary answer by XMLHttpRequest: Chromium hands its body over in one piece, where fetch()'s
// stream took 1.4-2.8x as long for the same bytes from the same server (docs/view.md).
export function request(method, url, body) {
  return new Promise((resolve, reject) => {
    const x = new XMLHttpRequest();
    x.open(method, url);
    x.responseType = 'arraybuffer';
    // A request that changes something carries the token here; the server takes no other for it.
    x.setRequestHeader('X-Prism-Token', token);
    if (body !== undefined) x.setRequestHeader('Content-Type', 'application/json');
    x.onload = () => resolve(x);
    x.onerror = () => reject(new Error(`${method} ${url.split('?')[0]}: no answer from the server`));
    x.send(body);
  });
}

// The drag's channel (viewer/live.h): WebSockets that carry the API's requests without an HTTP
// request each, one per edit kept in flight. ?live=0 keeps every request on HTTP.
export const live = {sockets: [], requests: 0, wanted: pageQuery.get('live') !== '0'};

export async function openLive() {
  if (!live.wanted || typeof WebSocket === 'undefined') return;
  const {port} = await getJson('/api/live');
  for (let i = 0; i < maxInFlight; ++i) {
    const ws = new WebSocket(`ws://127.0.0.1:${port}/live?token=${token}`);
    ws.binaryType = 'arraybuffer';
    ws.waiting = [];  // answers come in the order asked
    ws.onmessage = (m) => ws.waiting.shift().resolve(liveAnswer(m.data));
    ws.onclose = () => {
      live.sockets = live.sockets.filter((s) => s !== ws);
      for (const w of ws.waiting.splice(0)) w.reject(new Error('the live connection to the server closed'));
    };
    ws.onopen = () => live.sockets.push(ws);
  }
}

// An answer as XMLHttpRequest gives it: status, body, headers by name (any case).
export function liveAnswer(data) {
  const n = new DataView(data).getUint32(0, true);
  const head = JSON.parse(new TextDecoder().decode(new Uint8Array(data, 4, n)));
  const headers = {};
  for (const [k, v] of Object.entries(head.headers)) headers[k.toLowerCase()] = v;
  // A view, not a copy: 50 KB to 8 MB per picture that the garbage collector need not see.
  return {status: head.status, response: new Uint8Array(data, 4 + n), getResponseHeader: (k) => headers[k.toLowerCase()] ?? null};
}

// On the least busy open socket, or by HTTP where none is open.
export function send(method, path, query, body) {
  const ws = live.sockets.reduce((best, s) => (!best || s.waiting.length < best.waiting.length ? s : best), null);
  if (!ws) return request(method, api(path, query), body);
  ++live.requests;
  return new Promise((resolve, reject) => {
    ws.waiting.push({resolve, reject});
    ws.send(JSON.stringify({method, path, query, body}));
  });
}

// Live edits: a newer edit replaces a waiting one, so the image follows the pointer without a
// queue building up behind it. Two go out at a time: the server evaluates the next edit while
// the page receives and draws the last one (docs/view.md measures one against two).
export const maxInFlight = Number(pageQuery.get('inflight') || 2);
