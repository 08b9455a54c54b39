// prism view's page. Everything it shows comes from the HTTP API of docs/view.md; pixels are made
// on the server (the preview's display transform), so the page only places and draws them.
'use strict';

// The page's own query: the token, and ?transport, ?live and ?inflight (docs/view.md).
const pageQuery = new URLSearchParams(location.search);
const token = pageQuery.get('token') || '';
const $ = (id) => document.getElementById(id);

// What the page shows, and what tests and the bench read back (window.prismView).
const state = {
  graph: null, specs: {}, version: 0, selected: null, a: null, b: '',
  pictures: {},        // 'a' | 'b' | 'difference' -> {canvas, width, height, pixels, headers}
  zoom: 1, panX: 0, panY: 0, fitted: false, flipped: false, wipe: 0.5,
  camera: null, drag: null, lightIndex: 0, stepSeq: {}, history: null, unsaved: false,
  inFlight: 0, pending: null, moves: [], updates: [], frame: 0, sent: 0, shownSeq: 0,
};
window.prismView = state;
// For the tests: a probe at a pixel of the frame, as a hover asks for it.
window.prismViewProbe = (x, y) => probe(x, y);

function api(path, params = {}) {
  const q = new URLSearchParams(params);
  q.set('token', token);
  return `${path}?${q}`;
}

async function getJson(path, params) {
  const r = await fetch(api(path, params));
  const j = await r.json();
  if (!r.ok) throw new Error(j.error || r.statusText);
  return j;
}

async function postJson(path, body) {
  const r = await fetch(api(path), {method: 'POST', headers: {'Content-Type': 'application/json', 'X-Prism-Token': token},
                                    body: JSON.stringify(body)});
  const j = await r.json();
  if (!r.ok) throw new Error(j.error || r.statusText);
  return j;
}

// DOM writes only where something changed: during a drag the page draws 60 times a second, and
// each write makes the browser restyle before the next frame.
function setText(id, text) { if ($(id).textContent !== text) $(id).textContent = text; }
function setHidden(id, hidden) { if ($(id).hidden !== hidden) $(id).hidden = hidden; }

function showError(message) {
  setText('error', message);
  setHidden('error', !message);
}

function status(text) { $('status').textContent = text; }

function node(name) { return state.graph.nodes.find((n) => n.name === name); }

// The node whose pixels a node shows: a write shows its input.
function shownNode(name) {
  const n = node(name);
  return n && n.sink && n.inputs.length ? node(n.inputs[0].node) : n;
}

// ---- the graph -------------------------------------------------------------------------------

// Graphviz's SVG as inert drawing: parsed as XML (no script runs while parsing), then only the
// elements and attributes a laid-out graph has are kept. Node names come from the graph and layer
// names from EXR files, so a link, a script or an event handler in the drawing is someone's input,
// never the page's (docs/view.md, threat model).
const drawingElements = new Set(['svg', 'g', 'title', 'polygon', 'polyline', 'path', 'ellipse', 'text', 'defs']);
const drawingAttributes = new Set(['width', 'height', 'viewBox', 'transform', 'class', 'id', 'points', 'd', 'fill',
  'stroke', 'stroke-width', 'stroke-dasharray', 'cx', 'cy', 'rx', 'ry', 'x', 'y', 'text-anchor', 'font-family',
  'font-size', 'font-weight', 'font-style', 'preserveAspectRatio']);
function graphDrawing(text) {
  const doc = new DOMParser().parseFromString(text, 'image/svg+xml');
  const root = doc.documentElement;
  if (root.nodeName !== 'svg') throw new Error('the graph drawing is not SVG');
  const clean = (el) => {
    for (const child of [...el.children]) {
      if (!drawingElements.has(child.nodeName)) child.remove();
      else clean(child);
    }
    for (const a of [...el.attributes])
      if (!drawingAttributes.has(a.name) || /^\s*(javascript|data):/i.test(a.value)) el.removeAttribute(a.name);
  };
  clean(root);
  return document.importNode(root, true);
}

// The page's one state is the server's document: every widget, marker and JSON box is drawn from
// what /api/graph answers, after every edit, undo and redo, the page's own or another's.
async function loadGraph() {
  state.graph = await getJson('/api/graph');
  state.version = state.graph.version;
  showHistory(state.graph.history);
  $('file').textContent = state.graph.file;
  // Graphviz runs again only where a node, an op or a reference changed, not for a light's move.
  const structure = JSON.stringify(state.graph.nodes.map((n) => [n.name, n.op, n.inputs.map((i) => i.ref)]));
  if (structure === state.structure) return;
  state.structure = structure;
  const svg = await (await fetch(api('/api/graph.svg'))).text();
  $('graph').replaceChildren(graphDrawing(svg));
  for (const g of $('graph').querySelectorAll('g.node')) {
    const name = g.querySelector('title').textContent;
    g.dataset.node = name;
    g.addEventListener('click', (e) => {
      if (e.shiftKey) setB(name);
      else { select(name); setA(name); }
    });
  }
  for (const id of ['nodeA', 'nodeB']) {
    const sel = $(id), keep = sel.value;
    sel.querySelectorAll('option[data-node]').forEach((o) => o.remove());
    for (const n of state.graph.nodes) {
      const o = new Option(`${n.name} (${n.op})`, n.name);
      o.dataset.node = '1';
      sel.add(o);
    }
    sel.value = keep;
  }
  markGraph();
}

function markGraph() {
  for (const g of $('graph').querySelectorAll('g.node')) {
    g.classList.toggle('selected', g.dataset.node === state.a);
    g.classList.toggle('b', g.dataset.node === state.b);
  }
}

// ---- parameters: widgets from the op's declared types -----------------------------------------

// Each widget has setValue, so that the document can be shown in it again without rebuilding it
// (which would take the focus from a field being typed in).
function widgetFor(spec, value, onChange) {
  const t = spec.type;
  let el;
  const send = (v) => onChange(v);
  let setValue;
  if (t === 'number' || t === 'integer' || t === 'number (optional)') {
    el = document.createElement('input');
    el.type = 'number';
    el.step = t === 'integer' ? '1' : 'any';
    setValue = (v) => { el.value = v === null || v === undefined ? '' : v; };
    el.addEventListener('change', () => send(el.value === '' ? null : Number(el.value)));
  } else if (t === 'boolean') {
    el = document.createElement('input');
    el.type = 'checkbox';
    setValue = (v) => { el.checked = !!v; };
    el.addEventListener('change', () => send(el.checked));
  } else if (t === 'choice') {
    el = document.createElement('select');
    for (const c of spec.choices) el.add(new Option(c, c));
    setValue = (v) => { el.value = v; };
    el.addEventListener('change', () => send(el.value));
  } else if (t === 'color') {
    el = document.createElement('span');
    const inputs = [0, 1, 2].map((i) => {
      const input = document.createElement('input');
      input.type = 'number';
      input.step = 'any';
      input.dataset.component = 'rgb'[i];
      input.addEventListener('change', () => send(inputs.map((x) => Number(x.value))));
      el.append(input);
      return input;
    });
    setValue = (v) => {
      const rgb = Array.isArray(v) ? v : [v, v, v];
      inputs.forEach((input, i) => { if (input !== document.activeElement) input.value = rgb[i]; });
    };
  } else if (t === 'string' || t === 'input file' || t === 'output file') {
    el = document.createElement('input');
    setValue = (v) => { el.value = v === null || v === undefined ? '' : v; };
    el.addEventListener('change', () => send(el.value));
  } else {
    // numbers, strings, string map and JSON (lights, materials, a camera): JSON text.
    el = document.createElement('textarea');
    setValue = (v) => {
      const text = JSON.stringify(v, null, 1);
      if (el.value !== text) el.value = text;
    };
    el.addEventListener('change', () => {
      let v;
      try { v = JSON.parse(el.value); } catch (e) { showError(`${spec.name}: not JSON: ${e.message}`); return; }
      send(v);
    });
  }
  el.dataset.param = spec.name;
  el.setValue = setValue;
  setValue(value);
  return el;
}

// What a widget shows of a parameter: a JSON box the document as written (a light read from a
// file by pointer stays a pointer, and an edit of another light does not paste it in), every
// other widget the value with its default.
const jsonBox = (spec) => !['number', 'integer', 'number (optional)', 'boolean', 'choice', 'color', 'string', 'input file', 'output file'].includes(spec.type);
function shownValue(n, spec) {
  return jsonBox(spec) && n.written && spec.name in n.written ? n.written[spec.name] : n.params[spec.name];
}

function showParams() {
  const form = $('params');
  const n = node(state.selected);
  if (!n) { form.innerHTML = ''; form.dataset.node = ''; return; }
  const spec = state.specs[n.op];
  const key = `${n.name} ${n.op} ${n.inputs.map((i) => i.ref).join(' ')}`;
  if (form.dataset.node === key) {
    // The same node: its widgets show the document again, all but the one being typed in.
    for (const el of form.querySelectorAll('[data-param]'))
      if (!el.contains(document.activeElement)) el.setValue(shownValue(n, state.specs[n.op].params.find((p) => p.name === el.dataset.param)));
    showLights();
    return;
  }
  form.innerHTML = '';
  form.dataset.node = key;
  $('paramsTitle').textContent = `${n.name} (${n.op})`;
  for (const i of n.inputs) {
    const l = document.createElement('label');
    l.innerHTML = `<span class="name"></span><code></code>`;
    l.querySelector('.name').textContent = i.slot;
    l.querySelector('code').textContent = i.ref;
    form.append(l);
  }
  for (const p of spec.params) {
    const l = document.createElement('label');
    const name = document.createElement('span');
    name.className = 'name';
    name.textContent = p.name;
    l.append(name, widgetFor(p, shownValue(n, p), (v) => setParam(n.name, p.name, v)));
    const doc = document.createElement('span');
    doc.className = 'doc';
    doc.textContent = `${p.type}: ${p.doc}`;
    l.append(doc);
    form.append(l);
  }
  showLights();
}

async function setParam(nodeName, param, value) {
  try {
    const r = await postJson('/api/param', {node: nodeName, param, value});
    showError('');
    state.version = r.version;
    await sync();
    await refresh();
  } catch (e) {
    // The server kept its last good graph; so does the page, image included.
    showError(e.message);
  }
}

// The document again from the server, and every view of it: the parameters' widgets and JSON
// boxes, the light panel and the markers, the title.
async function sync() {
  await loadGraph();
  showParams();
  draw();
}

// ---- undo, redo, unsaved edits -----------------------------------------------------------------

// The history is the server's (every page of it shares one); the page shows where it stands.
function showHistory(h) {
  if (!h) return;
  state.history = h;
  state.unsaved = !!h.unsaved;
  const title = `prism view: ${(state.graph && state.graph.file) || ''}`;
  document.title = (state.unsaved ? '\u25cf ' : '') + title;
  $('undo').disabled = !h.undo;
  $('redo').disabled = !h.redo;
  $('undo').title = h.undo ? `undo ${h.undo_label} (Ctrl+Z)` : 'nothing to undo';
  $('redo').title = h.redo ? `redo ${h.redo_label} (Ctrl+Shift+Z)` : 'nothing to redo';
}

// An edit the server took, before the history is asked for again: one step more, unless it joined
// the step of an edit already counted (a drag's later moves), and nothing to redo.
const countedSteps = new Set();
function showEdited(step) {
  if (!state.history) return;
  const h = {...state.history, redo: 0, redo_label: '', unsaved: true};
  if (!step || !countedSteps.has(step)) h.undo += 1;
  if (step) countedSteps.add(step);
  showHistory(h);
}

async function undoRedo(which) {
  // A drag's edits still going out would land after the undo and redo it in part.
  if (state.drag || state.inFlight || state.pending) return status(`${which}: wait for the edit in flight`);
  try {
    const r = await postJson(`/api/${which}`, {});
    showError('');
    state.version = r.version;
    await sync();
    await refresh();
  } catch (e) {
    showError(e.message);
  }
}

// Every edit of one gesture (a drag's moves, a colour picker's inputs) carries one id, so that the
// server makes one undo step of it, and its order, so that a move delivered late is not applied.
let stepCount = 0;
function newStep(kind) { return `${kind}-${Date.now().toString(36)}-${++stepCount}`; }

// ---- the image -------------------------------------------------------------------------------

// B's layer: the one picked for it, else A's, else (B has no layer of that name) B's first: a
// comparison of relit's beauty with a Cycles render's passes shows something, not an error.
function layerOfB() {
  if ($('layerB').value) return $('layerB').value;
  const n = shownNode(state.b), a = $('layer').value;
  const layers = n ? n.layout.layers.map((x) => x || 'beauty') : [];
  return layers.length && !layers.includes(a) ? layers[0] : a;
}

function displayQuery(nodeName, layer = $('layer').value) {
  const q = {
    node: nodeName, layer, channel: $('channel').value, false: $('false').checked ? '1' : '0',
    exposure: $('exposure').value, gamma: $('gamma').value, display: $('display').value, view: $('view').value,
    look: $('look').value,
  };
  // A ramp's range where both ends are given; the server takes the percentiles otherwise.
  if ($('rampLow').value !== '' && $('rampHigh').value !== '') Object.assign(q, {low: $('rampLow').value, high: $('rampHigh').value});
  return q;
}

// The transport (docs/view.md has the measurements): raw 8-bit RGBA rows by default. The server
// is on this machine, so bytes are cheap and decoding is not: a 768x432 PNG took the page 15 ms
// to decode, its rows 7 ms to arrive. ?transport=png or rgb asks for those instead.
const transport = pageQuery.get('transport') || 'rgba';
state.transport = transport;  // for the tests

// A binary answer by XMLHttpRequest: Chromium hands its body over in one piece, where fetch()'s
// stream took 1.4-2.8x as long for the same bytes from the same server (docs/view.md).
function request(method, url, body) {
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
const live = {sockets: [], requests: 0, wanted: pageQuery.get('live') !== '0'};
state.live = live;  // for the tests: how many are open, how many requests they took

async function openLive() {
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
function liveAnswer(data) {
  const n = new DataView(data).getUint32(0, true);
  const head = JSON.parse(new TextDecoder().decode(new Uint8Array(data, 4, n)));
  const headers = {};
  for (const [k, v] of Object.entries(head.headers)) headers[k.toLowerCase()] = v;
  // A view, not a copy: 50 KB to 8 MB per picture that the garbage collector need not see.
  return {status: head.status, response: new Uint8Array(data, 4 + n), getResponseHeader: (k) => headers[k.toLowerCase()] ?? null};
}

// On the least busy open socket, or by HTTP where none is open.
function send(method, path, query, body) {
  const ws = live.sockets.reduce((best, s) => (!best || s.waiting.length < best.waiting.length ? s : best), null);
  if (!ws) return request(method, api(path, query), body);
  ++live.requests;
  return new Promise((resolve, reject) => {
    ws.waiting.push({resolve, reject});
    ws.send(JSON.stringify({method, path, query, body}));
  });
}

// A drag makes a picture per frame. A new canvas for each cost a major garbage collection every
// 19 frames or so (5-11 ms of the main thread, for the canvases' native memory), and with it a
// frame without a new picture; the drag's pictures hand their canvases back here instead.
const spareCanvases = [];
function recycle(picture) {
  const {pictures} = state;
  if (!picture || !picture.canvas || picture === state.shown || picture === pictures.a || picture === pictures.b ||
      picture === pictures.difference) return;
  if (spareCanvases.length < 4) spareCanvases.push(picture.canvas);
  picture.canvas = null;
}

// `edit`: a parameter change to send first, answered with the picture after it (one round trip).
async function fetchPicture(params, edit) {
  const t0 = performance.now();
  const r = edit
    ? await send('POST', '/api/param', {...params, format: transport, image: '1'}, JSON.stringify(edit))
    : await request('GET', api('/api/image', {...params, format: transport}));
  if (r.status !== 200) {
    const text = new TextDecoder().decode(r.response);
    let message = text;
    try { message = JSON.parse(text).error || text; } catch (e) { /* a plain-text answer (403) */ }
    throw new Error(message);
  }
  const h = (k) => r.getResponseHeader(k);
  const width = Number(h('X-Prism-Width')), height = Number(h('X-Prism-Height'));
  // The frame the picture stands for: larger than the picture where it is a proxy (?scale).
  const frameWidth = Number(h('X-Prism-Frame-Width')), frameHeight = Number(h('X-Prism-Frame-Height'));
  const canvas = spareCanvases.pop() || document.createElement('canvas');
  if (canvas.width !== width) canvas.width = width;
  if (canvas.height !== height) canvas.height = height;
  const ctx = canvas.getContext('2d', {willReadFrequently: transport === 'png'});
  ctx.globalCompositeOperation = 'copy';  // a reused canvas: the picture replaces what was there
  let pixels = null;
  // XMLHttpRequest answers an ArrayBuffer, the live socket a view into its message.
  const buffer = r.response instanceof ArrayBuffer ? new Uint8Array(r.response) : r.response;
  const bytes = buffer.byteLength;
  const t1 = performance.now();
  if (transport === 'png' && typeof ImageDecoder !== 'undefined') {
    // WebCodecs decodes straight from the answer's bytes. A Blob around them (the path below, for
    // browsers without ImageDecoder) cost 1.4 ms of the main thread per picture, and registering
    // it with the browser process 1.3 ms more (docs/view.md).
    const decoder = new ImageDecoder({data: buffer, type: 'image/png', colorSpaceConversion: 'none', premultiplyAlpha: 'none'});
    try {
      const {image} = await decoder.decode();
      ctx.drawImage(image, 0, 0);
      image.close();
    } finally {
      decoder.close();
    }
  } else if (transport === 'png') {
    const blob = new Blob([buffer], {type: 'image/png'});
    ctx.drawImage(await createImageBitmap(blob, {colorSpaceConversion: 'none', premultiplyAlpha: 'none'}), 0, 0);
  } else if (transport === 'rgb') {
    const image = ctx.createImageData(width, height), src = buffer;
    const out = new Uint32Array(image.data.buffer);  // little-endian: 0xAABBGGRR
    for (let i = 0, j = 0; i < out.length; ++i, j += 3) out[i] = 0xff000000 | (src[j + 2] << 16) | (src[j + 1] << 8) | src[j];
    pixels = image.data;
    ctx.putImageData(image, 0, 0);
  } else {
    pixels = new Uint8ClampedArray(buffer.buffer, buffer.byteOffset, buffer.byteLength);
    ctx.putImageData(new ImageData(pixels, width, height), 0, 0);
  }
  return {
    canvas, width, height, frameWidth, frameHeight, proxy: width < frameWidth || height < frameHeight,
    preview: h('X-Prism-Quality') === 'preview',
    node: params.node, query: params, version: Number(h('X-Prism-Version')), applied: h('X-Prism-Applied') !== '0',
    // What the page shows, byte for byte (read back from the canvas where the browser decoded it).
    get pixels() {
      if (!pixels && !this.canvas) throw new Error('a recycled picture has no pixels');
      return pixels || (pixels = ctx.getImageData(0, 0, width, height).data);
    },
    mode: h('X-Prism-Mode'), low: Number(h('X-Prism-Low')), high: Number(h('X-Prism-High')), mean: Number(h('X-Prism-Mean')),
    timing: {fetch: t1 - t0, edit: Number(h('X-Prism-Edit-Ms') || 0), evaluate: Number(h('X-Prism-Evaluate-Ms')), display: Number(h('X-Prism-Display-Ms')),
             encode: Number(h('X-Prism-Encode-Ms')), bytes, scale: width / frameWidth, decode: performance.now() - t1},
  };
}

function fillLayers() {
  const n = shownNode(state.a);
  if (!n) return;
  const layers = n.layout.layers.map((l) => l || 'beauty');
  const sel = $('layer'), keep = sel.value;
  sel.innerHTML = '';
  for (const l of layers) sel.add(new Option(l, l));
  sel.value = layers.includes(keep) ? keep : layers[0];
  fillChannels();
}

function fillChannels() {
  const n = shownNode(state.a);
  const layer = $('layer').value === 'beauty' ? '' : $('layer').value;
  const sel = $('channel'), keep = sel.value;
  sel.innerHTML = '';
  sel.add(new Option('(all)', ''));
  for (const c of n.layout.channels) {
    const dot = c.lastIndexOf('.');
    const l = dot < 0 ? '' : c.slice(0, dot), ch = dot < 0 ? c : c.slice(dot + 1);
    if (l === layer) sel.add(new Option(ch, ch));
  }
  sel.value = [...sel.options].some((o) => o.value === keep) ? keep : '';
}

async function refresh() {
  if (!state.a) return;
  saveView();
  state.refreshing = (state.refreshing || 0) + 1;
  watchBusy();
  try {
    const started = performance.now();
    const jobs = [fetchPicture(displayQuery(state.a)).then((p) => { state.pictures.a = p; })];
    if (state.b) jobs.push(fetchPicture(displayQuery(state.b, layerOfB())).then((p) => { state.pictures.b = p; }));
    if (state.b && $('compare').value === 'difference')
      jobs.push(fetchPicture({...displayQuery(state.a), b: state.b, blayer: layerOfB(), metric: $('metric').value})
        .then((p) => { state.pictures.difference = p; }));
    await Promise.all(jobs);
    showError('');
    if (!state.fitted) { fit(); state.fitted = true; }
    if (isRelight()) state.camera = await getJson('/api/camera', {node: state.a, layer: $('layer').value});
    draw();
    readMarks();
    readHistogram();
    warmProxy();
    status(`${state.a}: ${state.pictures.a.width}x${state.pictures.a.height}, ${(performance.now() - started).toFixed(1)} ms`);
    readWarnings();
  } catch (e) {
    showError(e.message);
  } finally {
    --state.refreshing;
  }
}

// The busy sign: while the page waits for a picture, what the server is evaluating and how far
// it is (/api/busy, which never waits for the evaluation's lock): a 64-spp render showed a blank
// pane for seconds with no sign of work. Not while a light is dragged: its pictures come at once.
let busyTimer = null;
function watchBusy() {
  if (!busyTimer) busyTimer = setTimeout(pollBusy, 150);
}

async function pollBusy() {
  if (!(state.refreshing || state.inFlight) || (state.drag && state.drag.light !== undefined)) {
    busyTimer = null;
    showBusy(null);
    return;
  }
  try {
    showBusy(await getJson('/api/busy'));
  } catch (e) { /* the next poll, or the picture's own error, says more */ }
  busyTimer = setTimeout(pollBusy, 250);
}

function showBusy(b) {
  let text = '';
  if (b && b.busy) {
    const seen = state.busySeen || (state.busySeen = []);
    seen.push(b);
    if (seen.length > 400) seen.splice(0, 200);
    const seconds = ((b.node_ms ?? b.ms) / 1000).toFixed(1);
    text = b.node ? `evaluating ${b.node} (${b.op})` : 'evaluating';
    const p = b.progress;
    if (p) text += `: ${p.label} ${Math.floor(100 * p.done / p.total)}% (${p.done}/${p.total})`;
    text += `, ${seconds} s`;
  }
  setText('busy', text);
  setHidden('busy', !text);
}

// The warnings the server printed, listed once each: a warning repeated word for word on every
// evaluation (a relight's "pixels left unlit" on every move of a drag) is printed the first time
// only, one whose text changed is news (core/graph/op.h). Asked for when /api/version counts
// more than the page has, and after each picture.
state.warningsSeen = 0;
let warningsBusy = false;
async function readWarnings(count) {
  if (warningsBusy || (count !== undefined && count <= state.warningsSeen)) return;
  warningsBusy = true;
  try {
    const j = await getJson('/api/warnings', {since: state.warningsSeen});
    const list = $('warnings');
    for (const w of j.warnings) {
      const li = document.createElement('li');
      li.dataset.seq = String(w.seq);
      li.textContent = `${w.node}: ${w.message}`;
      list.prepend(li);
      state.warningsSeen = Math.max(state.warningsSeen, w.seq);
    }
    state.warningsSeen = Math.max(state.warningsSeen, j.count);
    while (list.children.length > 50) list.lastChild.remove();
    setHidden('warningsBox', !list.children.length);
  } catch (e) { /* the next poll asks again */ } finally {
    warningsBusy = false;
  }
}

// Which picture is on screen where: the compare mode, flipped by F.
function shownPictures() {
  let mode = $('compare').value;
  if (!state.b || !state.pictures.b) mode = 'a';
  if (state.flipped && (mode === 'a' || mode === 'b')) mode = mode === 'a' ? 'b' : 'a';
  return mode;
}

// A pointer move redraws the light's marker at the next frame, once however many moves came.
let drawPending = false;
function scheduleDraw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(() => { if (drawPending) draw(); });
}

function draw() {
  drawPending = false;
  // Which picture is on screen: a drag's preview is not the graph's whole result.
  const shown = state.pictures.a;
  $('quality').textContent = shown && shown.preview ? 'drag preview: one shadow march, the last bounce' : '';
  const canvas = $('canvas'), box = $('viewer').getBoundingClientRect();
  if (canvas.width !== Math.floor(box.width) || canvas.height !== Math.floor(box.height)) {
    canvas.width = Math.floor(box.width);
    canvas.height = Math.floor(box.height);
  }
  const ctx = canvas.getContext('2d');
  ctx.imageSmoothingEnabled = false;
  ctx.fillStyle = '#111';
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  const mode = shownPictures();
  const main = mode === 'b' ? state.pictures.b : mode === 'difference' ? state.pictures.difference : state.pictures.a;
  if (!main) return;
  const w = main.frameWidth * state.zoom, h = main.frameHeight * state.zoom;
  ctx.drawImage(main.canvas, state.panX, state.panY, w, h);
  if (mode === 'wipe') {
    const x = state.panX + w * state.wipe;
    ctx.save();
    ctx.beginPath();
    ctx.rect(x, state.panY, w - (x - state.panX), h);
    ctx.clip();
    ctx.drawImage(state.pictures.b.canvas, state.panX, state.panY, w, h);
    ctx.restore();
    ctx.strokeStyle = '#fff';
    ctx.beginPath();
    ctx.moveTo(x, state.panY);
    ctx.lineTo(x, state.panY + h);
    ctx.stroke();
  }
  state.shown = main;
  drawLights(ctx);
  drawMarks(ctx);
  drawScale(main);
  setText('zoomValue', `${Math.round(state.zoom * 100)}%`);
}

// The histogram of the float values on screen (/api/histogram: A's layer, or B's where B is
// shown), not of the 8-bit picture, which the display transform clamps to [0, 1]: a highlight of 40
// and one of 1.2 are both 255 there. With *log* its axis is log2 of the value (stops), the values
// at or below 0 counted apart. Read after each evaluation, as the pinned probe is; one request at
// a time.
const histogramRead = {busy: false, again: false};
function readHistogram() {
  if (!state.a) return;
  if (histogramRead.busy) { histogramRead.again = true; return; }
  histogramRead.busy = true;
  const b = shownPictures() === 'b';
  const q = {node: b ? state.b : state.a, layer: b ? layerOfB() : $('layer').value, channel: b ? '' : $('channel').value,
             scale: $('histLog').checked ? 'log' : 'linear', bins: 256};
  const version = state.pictures.a ? state.pictures.a.version : state.version;
  getJson('/api/histogram', q)
    .then((j) => { state.histogram = {...j, version, query: q}; drawHistogram(state.histogram); })
    .catch((e) => showError(e.message))
    .finally(() => {
      histogramRead.busy = false;
      if (histogramRead.again) { histogramRead.again = false; readHistogram(); }
    });
}

function drawHistogram(hg) {
  const c = $('histogram'), ctx = c.getContext('2d');
  ctx.clearRect(0, 0, c.width, c.height);
  const colours = hg.channels.length === 1 ? ['#ccc'] : ['#f44', '#4f4', '#48f'];
  let peak = 1;
  for (const counts of hg.counts) for (const n of counts) peak = Math.max(peak, n);
  ctx.globalCompositeOperation = 'lighter';
  const w = c.width / hg.counts[0].length;
  hg.counts.forEach((counts, k) => {
    ctx.fillStyle = colours[k % colours.length];
    counts.forEach((n, i) => {
      const hgt = n / peak * c.height;
      ctx.fillRect(i * w, c.height - hgt, Math.max(1, w), hgt);
    });
  });
  ctx.globalCompositeOperation = 'source-over';
  const value = (v) => (hg.scale === 'log' ? `2^${v.toPrecision(3)} = ${(2 ** v).toPrecision(4)}` : v.toPrecision(4));
  setText('histLow', value(hg.low));
  setText('histHigh', value(hg.high));
  const apart = [];
  const sum = (a) => a.reduce((x, y) => x + y, 0);
  if (hg.scale === 'log' && sum(hg.not_positive)) apart.push(`${sum(hg.not_positive)} at or below 0`);
  if (sum(hg.non_finite)) apart.push(`${sum(hg.non_finite)} NaN or infinite`);
  if (sum(hg.far)) apart.push(`${sum(hg.far)} of 1e9 or more`);
  setText('histApart', apart.length ? `not shown: ${apart.join(', ')}` : '');
}

// The same ramp as viewer/display.cpp's rampColour.
function ramp(t) {
  const stops = [[0.05, 0.03, 0.35], [0.0, 0.6, 0.9], [0.1, 0.8, 0.2], [0.98, 0.85, 0.1], [0.85, 0.05, 0.05]];
  t = Math.min(1, Math.max(0, t)) * 4;
  const i = Math.min(3, Math.floor(t)), f = t - i;
  return stops[i].map((s, c) => Math.round((s * (1 - f) + stops[i + 1][c] * f) * 255));
}

function drawScale(p) {
  const ramped = p.mode === 'false' || p.mode === 'error';
  setHidden('scale', !ramped);
  if (!ramped) return;
  const c = $('scaleBar'), ctx = c.getContext('2d');
  for (let x = 0; x < c.width; ++x) {
    const [r, g, b] = ramp(x / (c.width - 1));
    ctx.fillStyle = `rgb(${r},${g},${b})`;
    ctx.fillRect(x, 0, 1, c.height);
  }
  $('scaleLow').textContent = p.low.toPrecision(4);
  $('scaleHigh').textContent = p.high.toPrecision(4);
  $('scaleMean').textContent = p.mode === 'error' ? `${$('metric').value} error: mean ${p.mean.toPrecision(6)}, max ${p.high.toPrecision(6)}` : '';
}

// ---- zoom, pan, probe ------------------------------------------------------------------------

function fit() {
  const p = state.pictures.a;
  if (!p) return;
  const box = $('viewer').getBoundingClientRect();
  state.zoom = Math.min(box.width / p.frameWidth, box.height / p.frameHeight);
  state.panX = (box.width - p.frameWidth * state.zoom) / 2;
  state.panY = (box.height - p.frameHeight * state.zoom) / 2;
  draw();
  warmProxy();
  saveView();
}

function zoomAt(factor, cx, cy) {
  state.panX = cx - (cx - state.panX) * factor;
  state.panY = cy - (cy - state.panY) * factor;
  state.zoom *= factor;
  draw();
  warmProxy();
  saveView();
}

// Before a drag can start: once the zoom has settled under 1:1 on a relight, the picture at that
// zoom is asked for and not drawn. The server makes the relight's inputs at the proxy's size
// then (Session::evaluate), so that the drag's first edit computes the relight alone instead of
// waiting 15-51 ms for them (docs/view.md).
let warmTimer = null, warmedFor = '';
function warmProxy() {
  clearTimeout(warmTimer);
  warmTimer = setTimeout(() => {
    if (state.drag || !isRelight() || state.zoom >= 1) return;
    const key = `${state.a} ${state.zoom} ${state.version}`;
    if (key === warmedFor) return;
    warmedFor = key;
    fetchPicture({...displayQuery(state.a), scale: state.zoom}).then(recycle, () => { /* the next picture shows any error */ });
  }, 100);
}

function imagePixel(e) {
  const r = $('canvas').getBoundingClientRect();
  const sx = e.clientX - r.left, sy = e.clientY - r.top;
  return {sx, sy, x: Math.floor((sx - state.panX) / state.zoom), y: Math.floor((sy - state.panY) / state.zoom)};
}

// A's values at a pixel, or their mean over a rectangle (w by h from x, y), and B's beside them
// wherever the wipe is: a probe compares, it does not follow the screen. The layer on screen and
// what the server holds of the node already, never a recompute of every channel (a relight's
// every light's passes) for a hover.
async function probeValues(x, y, w = 1, h = 1) {
  const area = w > 1 || h > 1 ? {w, h} : {};
  const [j, jb] = await Promise.all([getJson('/api/probe', {node: state.a, x, y, layer: $('layer').value, ...area}),
    state.b ? getJson('/api/probe', {node: state.b, x, y, layer: layerOfB(), ...area}).catch(() => null) : null]);
  return {j, jb};
}

// A probe's table: A's channels of the layer on screen, each beside B's of the same name in B's
// layer. Nine significant digits print a float exactly enough to read it back.
function fillProbeTable(table, j, jb) {
  table.innerHTML = '';
  const value = (v) => (v === undefined ? '' : v === null ? 'NaN' : v.toPrecision(9));
  if (jb) {
    const head = table.insertRow();
    for (const t of ['', `A ${state.a}`, `B ${state.b}`]) head.insertCell().textContent = t;
  }
  const layerA = $('layer').value === 'beauty' ? '' : $('layer').value, layerB = layerOfB() === 'beauty' ? '' : layerOfB();
  const inLayer = (c, l) => (l ? c.startsWith(l + '.') : !c.includes('.'));
  const bName = (c) => { const short = layerA ? c.slice(layerA.length + 1) : c; return layerB ? `${layerB}.${short}` : short; };
  for (const c of j.channels) {
    const tr = table.insertRow();
    tr.dataset.channel = c;
    tr.insertCell().textContent = c;
    tr.insertCell().textContent = value(j.values[c]);
    if (jb) tr.insertCell().textContent = inLayer(c, layerA) ? value(jb.values[bName(c)]) : '';
  }
  // A rectangle's NaNs and infinities are left out of its mean; say how many.
  const bad = Object.entries(j.non_finite || {}).map(([c, n]) => `${c}: ${n}`);
  if (bad.length) table.insertRow().insertCell().textContent = `left out, not finite: ${bad.join(', ')}`;
}

let probeSeq = 0;
async function probe(x, y) {
  const seq = ++probeSeq;
  const {j, jb} = await probeValues(x, y);
  if (seq !== probeSeq) return;
  $('probeAt').textContent = `${x}, ${y}`;
  fillProbeTable($('probe'), j, jb);
  state.probe = j;
  state.probeB = jb;
}

// The pinned probe and the dragged rectangle stay where they were put and are read again after
// every evaluation (an edit, a drag's picture, an undo): one request at a time, the last asked
// for once the one in flight answers. Each answer records the picture's version it was read at.
const marks = {busy: false, again: false};
function readMarks() {
  if (!state.pin && !state.area) return;
  if (marks.busy) { marks.again = true; return; }
  marks.busy = true;
  const version = state.pictures.a ? state.pictures.a.version : state.version;
  const pin = state.pin, area = state.area;
  Promise.all([pin ? probeValues(pin.x, pin.y) : null, area ? probeValues(area.x, area.y, area.w, area.h) : null])
    .then(([p, r]) => {
      if (p && pin === state.pin) {
        $('pinAt').textContent = `${pin.x}, ${pin.y}`;
        fillProbeTable($('pinned'), p.j, p.jb);
        state.pinned = {...pin, version, a: p.j, b: p.jb};
      }
      if (r && area === state.area) {
        $('areaAt').textContent = `${area.w}\u00d7${area.h} from ${area.x}, ${area.y}`;
        fillProbeTable($('area'), r.j, r.jb);
        state.areaMean = {...area, version, a: r.j, b: r.jb};
      }
    })
    .catch((e) => showError(e.message))
    .finally(() => {
      marks.busy = false;
      if (marks.again) { marks.again = false; readMarks(); }
    });
}

function setPin(pin) {
  state.pin = pin;
  state.pinned = null;
  setHidden('pinBox', !pin);
  if (!pin) $('pinned').innerHTML = '';
  draw();
  readMarks();
}

function setArea(area) {
  state.area = area;
  state.areaMean = null;
  setHidden('areaBox', !area);
  if (!area) $('area').innerHTML = '';
  draw();
  readMarks();
}

// The pin's cross and the rectangle's outline over the image, in the frame's pixels.
function drawMarks(ctx) {
  const z = state.zoom;
  ctx.save();
  ctx.lineWidth = 1;
  const r = state.drag && state.drag.rect ? rectOf(state.drag) : state.area;
  if (r) {
    ctx.strokeStyle = '#7df';
    ctx.setLineDash([4, 3]);
    ctx.strokeRect(state.panX + r.x * z + 0.5, state.panY + r.y * z + 0.5, r.w * z, r.h * z);
    ctx.setLineDash([]);
  }
  if (state.pin) {
    const cx = state.panX + (state.pin.x + 0.5) * z, cy = state.panY + (state.pin.y + 0.5) * z;
    ctx.strokeStyle = '#f7d';
    ctx.beginPath();
    ctx.moveTo(cx - 7, cy); ctx.lineTo(cx - 2, cy); ctx.moveTo(cx + 2, cy); ctx.lineTo(cx + 7, cy);
    ctx.moveTo(cx, cy - 7); ctx.lineTo(cx, cy - 2); ctx.moveTo(cx, cy + 2); ctx.lineTo(cx, cy + 7);
    ctx.stroke();
  }
  ctx.restore();
}

// A dragged rectangle in whole pixels of the frame, both corners in it.
function rectOf(d) {
  const a = state.pictures.a, clamp = (v, n) => Math.min(n - 1, Math.max(0, v));
  const x0 = clamp(Math.min(d.x0, d.x1), a.frameWidth), x1 = clamp(Math.max(d.x0, d.x1), a.frameWidth);
  const y0 = clamp(Math.min(d.y0, d.y1), a.frameHeight), y1 = clamp(Math.max(d.y0, d.y1), a.frameHeight);
  return {x: x0, y: y0, w: x1 - x0 + 1, h: y1 - y0 + 1};
}

// ---- live relight: lights over the image -----------------------------------------------------

function isRelight() { const n = shownNode(state.a); return !!n && n.op === 'relight'; }

// A relight's lights as the document has them: an array, or an object by name (docs/relight.md).
// Each entry: {key (index or name), name, light}.
function lightEntries() {
  const v = lightsOf(shownNode(state.a));
  if (isPointer(v)) return [];
  if (Array.isArray(v)) return v.map((light, i) => ({key: i, name: (light && light.name) || `light ${i}`, light}));
  if (v && typeof v === 'object') return Object.entries(v).map(([name, light]) => ({key: name, name, light}));
  return [];
}

// The lights as the document has them (not as the loader resolved a pointer in them).
function lightsOf(n) { return n.written && 'lights' in n.written ? n.written.lights : n.params.lights; }
const isPointer = (v) => !!v && typeof v === 'object' && typeof v.file === 'string' && typeof v.pointer === 'string';

// Where a light keeps what the panel and the marker edit. A prism light: `from`, `intensity`,
// `color`. Blender's, wrapped ({"blender": {...}}) or as camera.json writes it (an upper-case
// type): `location`, `energy` (watts; a sun's strength in W/m^2), `color`. A Blender light read
// from a file by pointer is that file's to change: null.
function lightModel(light) {
  if (!light || typeof light !== 'object' || isPointer(light)) return null;
  const blender = (body) => ({
    body, blender: true, position: 'location', intensity: 'energy', colour: 'color',
    units: body.type === 'SUN' ? 'strength (W/m\u00b2)' : 'power (W)',
    aims: body.type === 'SPOT' || body.type === 'SUN',
    // Blender's spot: the cone's whole angle and its blend.
    cone: body.type === 'SPOT' ? [{key: 'spot_size_deg', label: 'size\u00b0', value: 45, min: 1, max: 180},
                                  {key: 'spot_blend', label: 'blend', value: 0.15, min: 0, max: 1, step: 0.05}] : [],
  });
  if (light.blender && typeof light.blender === 'object') return isPointer(light.blender) ? null : blender(light.blender);
  if (typeof light.type === 'string' && /^[A-Z]+$/.test(light.type)) return blender(light);
  return {
    body: light, blender: false, position: 'from', intensity: 'intensity', colour: 'color', units: 'intensity',
    aims: light.type === 'spot' || light.type === 'distant',
    // prism's (RenderMan's) spot: the cone's half angle and the soft edge inside it, in degrees.
    cone: light.type === 'spot' ? [{key: 'coneangle', label: 'cone\u00b0', value: 30, min: 1, max: 90},
                                   {key: 'conedeltaangle', label: 'edge\u00b0', value: 5, min: 0, max: 90}] : [],
  };
}

// The point a spot or a sun aims at, for its handle on the image: a prism light's `to`; for a
// Blender light (a direction, no target) one unit down its direction.
function aimPoint(light) {
  const m = lightModel(light), at = lightPosition(light);
  if (!m || !m.aims || !at) return null;
  if (!m.blender) return Array.isArray(m.body.to) && m.body.to.length === 3 ? m.body.to : null;
  const d = m.body.direction;
  if (!Array.isArray(d) || d.length !== 3) return null;
  const n = Math.hypot(...d);
  return n > 0 ? at.map((v, k) => v + d[k] / n) : null;
}

// Blender's XYZ Euler angles of a light shining down `d` (its -Z): X tilts -Z off straight down,
// Z turns it about the world's up; Y, a roll about the light's own axis, is 0 (a round cone).
function eulerOfDirection(d) {
  const n = Math.hypot(...d), [x, y, z] = d.map((v) => v / n);
  const deg = (r) => r * 180 / Math.PI;
  return [deg(Math.acos(Math.max(-1, Math.min(1, -z)))), 0, deg(Math.atan2(-x, y))];
}

function lightPosition(light) {
  const m = lightModel(light), p = m && m.body[m.position];
  return Array.isArray(p) && p.length === 3 ? p : null;
}

function project(p) {
  const c = state.camera;
  const d = [p[0] - c.position[0], p[1] - c.position[1], p[2] - c.position[2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const z = dot(d, c.forward);
  return {x: (dot(d, c.right) / (z * c.halfWidth) + 1) * 0.5 * c.width,
          y: (1 - dot(d, c.up) / (z * c.halfHeight)) * 0.5 * c.height, z};
}

// The world point at film position (px, py) and depth z: CameraFrame::project inverted.
function unproject(px, py, z) {
  const c = state.camera;
  const sx = (2 * px / c.width - 1) * c.halfWidth, sy = (1 - 2 * py / c.height) * c.halfHeight;
  return [0, 1, 2].map((k) => c.position[k] + z * (c.forward[k] + sx * c.right[k] + sy * c.up[k]));
}

function drawLights(ctx) {
  state.lightMarks = [];
  if (!isRelight() || !state.camera || shownPictures() !== 'a') return;
  const W = ctx.canvas.width, H = ctx.canvas.height, margin = 14;
  const onCanvas = (sx, sy) => sx >= 0 && sy >= 0 && sx <= W && sy <= H;
  const entries = lightEntries(), soloing = entries.some((e) => switchable(e.light) && e.light.solo === true);
  entries.forEach(({name, light}, i) => {
    const at = lightPosition(light);
    if (!at) return;
    const p = project(at);
    if (!(p.z > 0)) return;
    // sx, sy on the canvas; x, y in the frame's pixels (the tests compare them with the camera's).
    const sx = state.panX + p.x * state.zoom, sy = state.panY + p.y * state.zoom;
    // A light that lights nothing (off, or another soloed) is drawn grey, still there to drag.
    const lit = lightIsLit(light, soloing);
    const colour = !lit ? '#777' : i === state.lightIndex ? '#ffd27a' : '#fff';
    ctx.strokeStyle = colour;
    ctx.fillStyle = colour;
    ctx.lineWidth = 2;
    const aim = aimPoint(light), q = aim && project(aim);
    if (q && q.z > 0) {
      const ax = state.panX + q.x * state.zoom, ay = state.panY + q.y * state.zoom;
      if (onCanvas(ax, ay)) {
        ctx.beginPath();
        ctx.moveTo(sx, sy);
        ctx.lineTo(ax, ay);
        ctx.stroke();
        ctx.fillRect(ax - 4, ay - 4, 8, 8);
        state.lightMarks.push({i, lit, aim: true, sx: ax, sy: ay, x: q.x, y: q.y, z: q.z});
      }
    }
    if (onCanvas(sx, sy)) {
      state.lightMarks.push({i, lit, sx, sy, x: p.x, y: p.y, z: p.z});
      ctx.beginPath();
      ctx.arc(sx, sy, 8, 0, 2 * Math.PI);
      ctx.stroke();
      ctx.fillText(name, sx + 11, sy + 4);
      return;
    }
    // Off the canvas: an arrow on its edge, on the line from the centre to the light, pointing
    // to it; it drags as the marker does.
    const cx = W / 2, cy = H / 2, dx = sx - cx, dy = sy - cy;
    const t = Math.min(dx ? (dx > 0 ? W - margin - cx : margin - cx) / dx : Infinity,
                       dy ? (dy > 0 ? H - margin - cy : margin - cy) / dy : Infinity);
    const ex = cx + dx * t, ey = cy + dy * t, a = Math.atan2(dy, dx);
    state.lightMarks.push({i, lit, edge: true, sx: ex, sy: ey, x: p.x, y: p.y, z: p.z});
    ctx.beginPath();
    ctx.moveTo(ex + 10 * Math.cos(a), ey + 10 * Math.sin(a));
    ctx.lineTo(ex + 8 * Math.cos(a + 2.5), ey + 8 * Math.sin(a + 2.5));
    ctx.lineTo(ex + 8 * Math.cos(a - 2.5), ey + 8 * Math.sin(a - 2.5));
    ctx.closePath();
    ctx.fill();
    ctx.fillText(name, ex + (Math.cos(a) > 0 ? -11 - ctx.measureText(name).width : 11), ey + (Math.sin(a) > 0 ? -8 : 16));
  });
}

const hex = (c) => '#' + c.map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255).toString(16).padStart(2, '0')).join('');

// The light panel: one row per light, drawn from the document; rebuilt when the lights' number or
// names change, otherwise its fields set again in place (all but the one being edited).
function showLights() {
  const box = $('relight');
  box.hidden = !(isRelight() && node(state.selected) === shownNode(state.a));
  if (box.hidden) return;
  const list = $('lightList'), entries = lightEntries(), all = lightsOf(shownNode(state.a));
  if (isPointer(all)) {
    list.dataset.lights = '';
    list.textContent = `the lights are read from ${all.file}; edit them there, or paste them into lights`;
    return;
  }
  const key = JSON.stringify(entries.map((e) => { const m = lightModel(e.light); return [e.name, switchable(e.light), m && [m.units, m.cone.length]]; }));
  if (list.dataset.lights !== key) {
    list.dataset.lights = key;
    list.innerHTML = '';
    entries.forEach(({name, light}, i) => list.append(lightRow(name, light, i)));
  }
  const soloing = entries.some((e) => switchable(e.light) && e.light.solo === true);
  entries.forEach(({light}, i) => {
    const div = list.querySelector(`div[data-light="${i}"]`), m = lightModel(light);
    div.querySelector('input[type=radio]').checked = i === state.lightIndex;
    if (switchable(light)) {
      div.querySelector('[data-light=on]').checked = light.enabled !== false;
      div.querySelector('[data-light=solo]').checked = light.solo === true;
    }
    div.classList.toggle('dark', !lightIsLit(light, soloing));
    if (!m) return;
    const put = (el, value) => { if (el && el !== document.activeElement && el.value !== String(value)) el.value = value; };
    put(div.querySelector('[data-light=intensity]'), m.body[m.intensity] ?? (m.blender ? '' : 1));
    put(div.querySelector('[data-light=colour]'), hex(Array.isArray(m.body[m.colour]) ? m.body[m.colour] : [1, 1, 1]));
    for (const c of m.cone) put(div.querySelector(`[data-light="${c.key}"]`), m.body[c.key] ?? c.value);
  });
}

// On/off and solo are the relight's own keys on a light's entry (`enabled`, `solo`; docs/relight.md),
// beside a Blender light's keys or its {"blender": ...}, so a light read by pointer has them too.
// An entry that is itself a pointer is the file's.
const switchable = (light) => !!light && typeof light === 'object' && !Array.isArray(light) && !isPointer(light);

// Whether the relight lights with it: on, and soloed where any light is (as nodes/relight/parse.cpp).
function lightIsLit(light, soloing) {
  if (!switchable(light)) return true;
  return light.enabled !== false && (!soloing || light.solo === true);
}

// One light's row: on and solo, its intensity in its own units with a slider in stops, its
// colour, a spot's cone. A slider's or a picker's inputs while it is held are one step.
function lightRow(name, light, i) {
  const div = document.createElement('div');
  div.className = 'light';
  div.dataset.light = String(i);
  const pick = document.createElement('input');
  pick.type = 'radio';
  pick.name = 'light';
  pick.addEventListener('change', () => { state.lightIndex = i; draw(); });
  div.append(pick);
  // At the row's end, after the name and the fields, where they line up from row to row.
  const switches = [];
  if (switchable(light)) {
    const toggle = (dataKey, label, title, onChange) => {
      const el = document.createElement('input');
      el.type = 'checkbox';
      el.dataset.light = dataKey;
      el.addEventListener('change', () => onChange(el.checked));
      const l = document.createElement('label');
      l.title = title;
      l.append(el, label);
      return l;
    };
    switches.push(' ', toggle('on', 'on', 'the light on or off (its enabled key)', (on) => editLight(i, {enabled: on})),
                  toggle('solo', 'solo', 'this light alone, with any other soloed one (its solo key)', (solo) => editLight(i, {solo})));
  }
  const m = lightModel(light);
  if (!m) {
    const from = isPointer(light) ? light : light.blender;
    div.append(` ${name}: read from ${from.file} (edit it there, or paste it into lights)`, ...switches);
    return div;
  }
  const number = (dataKey, value, onChange, extra = {}) => {
    const el = document.createElement('input');
    Object.assign(el, {type: 'number', step: 'any', ...extra});
    el.dataset.light = dataKey;
    el.value = value;
    el.addEventListener('change', () => onChange(Number(el.value)));
    return el;
  };
  const intensity = number('intensity', '', (v) => editLight(i, {intensity: v}));
  // Stops: the slider's 0 is the intensity when it was taken; each input sets 2^stops times that.
  const stops = document.createElement('input');
  Object.assign(stops, {type: 'range', min: -4, max: 4, step: 0.1, value: 0, title: 'stops'});
  stops.dataset.light = 'stops';
  let base = null, stopsStep = null;
  stops.addEventListener('input', () => {
    if (base === null) {
      base = Number(intensity.value) || 0;
      stopsStep = newStep('stops');
    }
    const v = base * 2 ** Number(stops.value);
    intensity.value = v;
    editLight(i, {intensity: v}, undefined, stopsStep);
  });
  stops.addEventListener('change', () => { stops.value = 0; base = null; stopsStep = null; });
  const colour = document.createElement('input');
  colour.type = 'color';
  colour.dataset.light = 'colour';
  let colourStep = null;
  colour.addEventListener('input', () => {
    colourStep = colourStep || newStep('colour');
    const h = colour.value;
    editLight(i, {colour: [1, 3, 5].map((k) => parseInt(h.slice(k, k + 2), 16) / 255)}, undefined, colourStep);
  });
  colour.addEventListener('change', () => { colourStep = null; });
  div.append(` ${name} ${m.units} `, intensity, stops, ' colour ', colour);
  for (const c of m.cone)
    div.append(` ${c.label} `, number(c.key, '', (v) => editLight(i, {[c.key]: v}), {min: c.min, max: c.max, step: c.step || 1}));
  div.append(...switches);
  return div;
}

// Live edits: a newer edit replaces a waiting one, so the image follows the pointer without a
// queue building up behind it. Two go out at a time: the server evaluates the next edit while
// the page receives and draws the last one (docs/view.md measures one against two).
const maxInFlight = Number(pageQuery.get('inflight') || 2);

// `change`: {position, intensity, colour}, put where the light's own format keeps them (lightModel).
// `step`: the gesture it is part of (a drag, a colour picker), or none: a step of its own.
function editLight(i, change, moveTime, step) {
  const n = shownNode(state.a);
  const ls = JSON.parse(JSON.stringify(lightsOf(n)));
  const entry = lightEntries()[i], light = ls[entry.key];
  const switching = change.enabled !== undefined || change.solo !== undefined;
  if (switching) {
    if (!switchable(light)) return status(`${entry.name}: read from a file; the viewer does not change it`);
    // Off is `enabled: false`; on takes the key away, as a light is written without it.
    if (change.enabled === false) light.enabled = false;
    else if (change.enabled === true) delete light.enabled;
    // A light soloed is lit, so soloing one that was off turns it on in the same step.
    if (change.solo === true) { light.solo = true; delete light.enabled; }
    else if (change.solo === false) delete light.solo;
  }
  const m = lightModel(light);
  if (!m && !switching) return status(`${entry.name}: read from a file; the viewer does not change it`);
  if (!m) {
    n.written.lights = ls;
    state.pending = {node: n.name, param: 'lights', value: ls};
    pump();
    return;
  }
  if (change.position) m.body[m.position] = change.position;
  if (change.intensity !== undefined) m.body[m.intensity] = change.intensity;
  if (change.colour) m.body[m.colour] = change.colour;
  if (change.aim) {
    // A prism light aims at `to`; a Blender light's `direction` (and its Euler angles, which must
    // agree with it where given) turns toward the point.
    if (!m.blender) m.body.to = change.aim;
    else {
      const at = m.body[m.position], d = change.aim.map((v, k) => v - at[k]);
      if (!(Math.hypot(...d) > 0)) return;
      const n = Math.hypot(...d);
      m.body.direction = d.map((v) => v / n);
      if ('rotation_euler_deg' in m.body) m.body.rotation_euler_deg = eulerOfDirection(d);
    }
  }
  for (const c of m.cone) if (change[c.key] !== undefined) m.body[c.key] = change[c.key];
  n.written.lights = ls;  // drawn at once; the server's answer follows
  if (moveTime !== undefined) state.moves.push(moveTime);
  const edit = {node: n.name, param: 'lights', value: ls};
  if (step) Object.assign(edit, {step, seq: (state.stepSeq[step] = (state.stepSeq[step] ?? -1) + 1)});
  state.pending = edit;
  pump();
}

async function pump() {
  if (state.inFlight >= maxInFlight || !state.pending) return;
  const job = state.pending;
  state.pending = null;
  ++state.inFlight;
  watchBusy();
  const seq = ++state.sent;
  const covered = state.moves.splice(0);
  try {
    const t1 = performance.now();
    // While dragging at a zoom under 1:1 the picture is asked at the size it is drawn (a proxy).
    const scale = state.drag && state.zoom < 1 ? state.zoom : 1;
    // While dragging, the graph's preview where it has one (a relight's one shadow march and last
    // bounce); the drag's end asks the whole result (settle).
    const p = await fetchPicture({...displayQuery(state.a), ...(scale < 1 ? {scale} : {}),
                                  ...(state.drag ? {quality: 'preview'} : {})}, job);
    // A drag shows its step at once (the title's mark, undo); the release brings the server's count.
    if (p.applied && p.version > state.version) showEdited(job.step);
    state.version = Math.max(state.version, p.version);
    // An answer overtaken by a later edit's is not drawn (the later picture, on screen already,
    // covers its moves, which go unmeasured).
    if (seq < state.shownSeq) { recycle(p); return; }
    state.shownSeq = seq;
    const previous = state.pictures.a;
    state.pictures.a = p;
    const t2 = performance.now();
    draw();
    // A drag's pictures come 60 a second and a probe reads the full result: the release reads.
    if (!(state.drag && state.drag.light !== undefined)) { readMarks(); readHistogram(); }
    recycle(previous);
    // The pixels are on screen once the frame they were drawn in is presented; the next edit goes
    // out meanwhile. `frame` is that frame's own time, the same for every callback of the frame
    // (the bench counts frames by it: two callbacks of one frame read different performance.now()s).
    requestAnimationFrame((frame) => {
      const done = performance.now();
      const n = ++state.frame;
      performance.mark(`drawn-${n}`);
      for (const t of covered) {
        performance.measure('pointer-to-pixels', {start: t, end: done});
        state.updates.push({latency: done - t, image: t2 - t1, draw: done - t2, ...p.timing});
      }
      // preview: the bench counts a drag's previews apart from its full pictures (docs/view.md).
      (state.frames = state.frames || []).push({at: done, frame, preview: p.preview, image: t2 - t1, draw: done - t2, ...p.timing});
    });
    showError('');
  } catch (e) {
    showError(e.message);
  } finally {
    --state.inFlight;
    if (state.pending) pump();
    // The edits are over: every view shows the server's document (the JSON box the drag's
    // light), and the picture has every pixel, once.
    else if (!state.drag && !state.inFlight) settle();
  }
}

async function settle() {
  // Busy until the full picture is asked for: a test (or the bench) waiting for the page to be
  // idle must not take the drag's last proxy for its final picture.
  state.refreshing = (state.refreshing || 0) + 1;
  try {
    await sync();
    const a = state.pictures.a;
    if (!state.drag && !state.inFlight && !state.pending && a && (a.proxy || a.preview)) await refresh();
    else { readMarks(); readHistogram(); }
  } catch (e) {
    showError(e.message);
  } finally {
    --state.refreshing;
  }
}

// ---- events ----------------------------------------------------------------------------------

function select(name) { state.selected = name; showParams(); }

function setA(name) {
  state.a = name;
  $('nodeA').value = name;
  markGraph();
  fillLayers();
  showLights();
  refresh();
}

function setB(name) {
  state.b = name;
  $('nodeB').value = name;
  fillLayersOfB();
  markGraph();
  refresh();
}

function fillLayersOfB() {
  const sel = $('layerB'), keep = sel.value, n = shownNode(state.b);
  sel.innerHTML = '';
  sel.add(new Option('(as A)', ''));
  if (n) for (const l of n.layout.layers.map((x) => x || 'beauty')) sel.add(new Option(l, l));
  sel.value = [...sel.options].some((o) => o.value === keep) ? keep : '';
}

// A and B swap on screen; with no B there is nothing to swap to, and A stays.
function flip() {
  if (!state.b || !state.pictures.b) {
    status('flip: no B to flip to (shift-click a node, or pick one in B)');
    return;
  }
  state.flipped = !state.flipped;
  draw();
  readHistogram();
  saveView();
}

// Nuke's viewer keys: F fits, R G B A show that channel (the same key again: all of them), + and -
// zoom, X flips A and B. Not while typing, nor with Ctrl, Alt or Meta (the browser's own keys).
function viewerKey(e) {
  // Ctrl+Z undoes, Ctrl+Shift+Z (or Ctrl+Y) redoes the graph's last step; in a text field they
  // are the field's own.
  const typing = e.target.tagName === 'TEXTAREA' || (e.target.tagName === 'INPUT' && ['text', 'number', 'search', ''].includes(e.target.type));
  if ((e.ctrlKey || e.metaKey) && !e.altKey && !typing && ['z', 'y'].includes(e.key.toLowerCase())) {
    e.preventDefault();
    undoRedo(e.key.toLowerCase() === 'y' || e.shiftKey ? 'redo' : 'undo');
    return;
  }
  if (['INPUT', 'TEXTAREA', 'SELECT'].includes(e.target.tagName) || e.ctrlKey || e.altKey || e.metaKey) return;
  const box = $('viewer').getBoundingClientRect();
  const key = e.key.toLowerCase();
  if (key === 'f') fit();
  else if (key === 'x') flip();
  else if (key === '+' || key === '=') zoomAt(2, box.width / 2, box.height / 2);
  else if (key === '-') zoomAt(0.5, box.width / 2, box.height / 2);
  else if (['r', 'g', 'b', 'a'].includes(key)) {
    const sel = $('channel'), want = key.toUpperCase();
    if (![...sel.options].some((o) => o.value === want)) return status(`no channel ${want} in layer ${$('layer').value}`);
    sel.value = sel.value === want ? '' : want;
    refresh();
  } else return;
  e.preventDefault();
}

// ---- the view in the URL: a reload or a shared link shows the same ----------------------------

const viewKeys = ['a', 'b', 'layer', 'layerB', 'channel', 'false', 'low', 'high', 'exposure', 'gamma', 'compare', 'metric', 'zoom', 'x', 'y', 'flip'];

function saveView() {
  const q = new URLSearchParams(location.search);
  const v = {a: state.a || '', b: state.b || '', layer: $('layer').value, layerB: $('layerB').value, channel: $('channel').value,
             false: $('false').checked ? '1' : '', low: $('rampLow').value, high: $('rampHigh').value, exposure: $('exposure').value, gamma: $('gamma').value,
             compare: $('compare').value, metric: $('metric').value, flip: state.flipped ? '1' : ''};
  if (state.fitted) Object.assign(v, {zoom: state.zoom.toPrecision(6), x: state.panX.toFixed(1), y: state.panY.toFixed(1)});
  for (const k of viewKeys) {
    if (v[k] === undefined || v[k] === '' || (k === 'exposure' && v[k] === '0') || (k === 'gamma' && v[k] === '1')) q.delete(k);
    else q.set(k, v[k]);
  }
  history.replaceState(null, '', `${location.pathname}?${q}`);
}

// What the URL says of the view, once the graph is loaded; a node the graph no longer has is left out.
async function restoreView() {
  const q = pageQuery, has = (n) => n && node(n);
  for (const [id, key] of [['exposure', 'exposure'], ['gamma', 'gamma']])
    if (q.has(key)) { $(id).value = q.get(key); $(id + 'Value').textContent = $(id).value; }
  for (const key of ['compare', 'metric']) if (q.has(key)) $(key).value = q.get(key);
  $('false').checked = q.get('false') === '1';
  if (q.has('low') && q.has('high')) { $('rampLow').value = q.get('low'); $('rampHigh').value = q.get('high'); }
  state.flipped = q.get('flip') === '1';
  if (q.has('zoom')) {
    state.zoom = Number(q.get('zoom')) || 1;
    state.panX = Number(q.get('x')) || 0;
    state.panY = Number(q.get('y')) || 0;
    state.fitted = true;
  }
  if (has(q.get('b'))) {
    state.b = q.get('b');
    $('nodeB').value = state.b;
    fillLayersOfB();
    if (q.has('layerB') && [...$('layerB').options].some((o) => o.value === q.get('layerB'))) $('layerB').value = q.get('layerB');
  }
  if (has(q.get('a'))) {
    select(q.get('a'));
    state.a = q.get('a');
    $('nodeA').value = state.a;
    markGraph();
    fillLayers();
    if (q.has('layer') && [...$('layer').options].some((o) => o.value === q.get('layer'))) $('layer').value = q.get('layer');
    fillChannels();
    if (q.has('channel') && [...$('channel').options].some((o) => o.value === q.get('channel'))) $('channel').value = q.get('channel');
    showLights();
    await refresh();
  }
}

function bind() {
  $('nodeA').addEventListener('change', () => { select($('nodeA').value); setA($('nodeA').value); });
  $('nodeB').addEventListener('change', () => setB($('nodeB').value));
  $('layer').addEventListener('change', () => { fillChannels(); refresh(); });
  $('layerB').addEventListener('change', refresh);
  for (const id of ['rampLow', 'rampHigh']) $(id).addEventListener('change', refresh);
  $('rampAuto').addEventListener('click', () => { $('rampLow').value = ''; $('rampHigh').value = ''; refresh(); });
  for (const id of ['channel', 'false', 'display', 'view', 'look', 'compare', 'metric']) $(id).addEventListener('change', refresh);
  for (const id of ['exposure', 'gamma']) {
    $(id).addEventListener('input', () => { $(id + 'Value').textContent = $(id).value; });
    $(id).addEventListener('change', refresh);
  }
  $('display').addEventListener('change', fillViews);
  $('flip').addEventListener('click', flip);
  $('histLog').addEventListener('change', readHistogram);
  $('unpin').addEventListener('click', () => setPin(null));
  $('areaClear').addEventListener('click', () => setArea(null));
  $('undo').addEventListener('click', () => undoRedo('undo'));
  $('redo').addEventListener('click', () => undoRedo('redo'));
  // Leaving with edits that no file holds asks first.
  window.addEventListener('beforeunload', (e) => {
    if (!state.unsaved) return;
    e.preventDefault();
    e.returnValue = '';
  });
  document.addEventListener('keydown', viewerKey);
  $('fit').addEventListener('click', fit);
  $('one').addEventListener('click', () => {
    const p = state.pictures.a, box = $('viewer').getBoundingClientRect();
    state.zoom = 1;
    state.panX = Math.round((box.width - p.frameWidth) / 2);
    state.panY = Math.round((box.height - p.frameHeight) / 2);
    draw();
  });
  $('zoomIn').addEventListener('click', () => zoomAt(2, $('canvas').width / 2, $('canvas').height / 2));
  $('zoomOut').addEventListener('click', () => zoomAt(0.5, $('canvas').width / 2, $('canvas').height / 2));
  $('canvas').addEventListener('wheel', (e) => { e.preventDefault(); const p = imagePixel(e); zoomAt(e.deltaY < 0 ? 1.25 : 0.8, p.sx, p.sy); });
  $('save').addEventListener('click', async () => {
    try {
      const r = await postJson('/api/save', {file: $('savePath').value});
      $('saved').textContent = `saved ${r.file}`;
      showHistory(r.history);
      showError('');
    } catch (e) { showError(e.message); }
  });
  const canvas = $('canvas');
  // A press that does not move is a click: it pins the probe (a pan that went nowhere), or with
  // shift on a relight places the selected light. Shift-drag draws a rectangle to average over.
  canvas.addEventListener('pointerdown', (e) => {
    const p = imagePixel(e);
    const pan = () => ({pan: true, x: e.clientX, y: e.clientY, x0: e.clientX, y0: e.clientY, at: p});
    if (shownPictures() === 'wipe' && !e.shiftKey) { state.drag = {wipe: true}; return; }
    // A light's marker before an aim handle where both are under the pointer, then the nearest.
    const relight = isRelight() && state.camera;
    const hit = !relight ? null : (state.lightMarks || []).filter((m) => Math.hypot(m.sx - p.sx, m.sy - p.sy) < 10)
      .sort((a, b) => (a.aim - b.aim) || Math.hypot(a.sx - p.sx, a.sy - p.sy) - Math.hypot(b.sx - p.sx, b.sy - p.sy))[0];
    if (hit) {
      state.lightIndex = hit.i;
      state.drag = {light: hit.i, aim: !!hit.aim, z: hit.z, step: newStep(hit.aim ? 'aim' : 'drag')};
      canvas.setPointerCapture(e.pointerId);
    } else if (e.shiftKey && state.pictures.a) {
      state.drag = {rect: true, x0: p.x, y0: p.y, x1: p.x, y1: p.y, sx: e.clientX, sy: e.clientY, place: !!relight};
      canvas.setPointerCapture(e.pointerId);
    } else {
      state.drag = pan();
    }
  });
  canvas.addEventListener('pointermove', (e) => {
    const p = imagePixel(e);
    const d = state.drag;
    if (d && d.light !== undefined) {
      const t = performance.now();
      performance.mark(`move-${state.moves.length}`);
      const at = unproject((p.sx - state.panX) / state.zoom, (p.sy - state.panY) / state.zoom, d.z);
      editLight(d.light, d.aim ? {aim: at} : {position: at}, t, d.step);
      scheduleDraw();
      return;
    }
    if (d && d.pan) {
      state.panX += e.clientX - d.x;
      state.panY += e.clientY - d.y;
      d.x = e.clientX;
      d.y = e.clientY;
      draw();
      return;
    }
    if (d && d.rect) {
      d.x1 = p.x;
      d.y1 = p.y;
      scheduleDraw();
      return;
    }
    if (d && d.wipe) {
      state.wipe = Math.min(1, Math.max(0, (p.sx - state.panX) / (state.pictures.a.frameWidth * state.zoom)));
      draw();
      return;
    }
    const a = state.pictures.a;
    if (a && p.x >= 0 && p.y >= 0 && p.x < a.frameWidth && p.y < a.frameHeight) probe(p.x, p.y).catch((err) => showError(err.message));
  });
  const inFrame = (q) => { const a = state.pictures.a; return a && q.x >= 0 && q.y >= 0 && q.x < a.frameWidth && q.y < a.frameHeight; };
  const end = (e) => {
    const d = state.drag, wasLight = d && d.light !== undefined;
    const still = (x0, y0) => e.type === 'pointerup' && Math.hypot(e.clientX - x0, e.clientY - y0) < 3;
    if (d && d.pan && still(d.x0, d.y0) && inFrame(d.at)) setPin({x: d.at.x, y: d.at.y});
    else if (d && d.pan) saveView();
    state.drag = null;
    if (d && d.rect && e.type === 'pointerup') {
      if (still(d.sx, d.sy) && d.place) placeLight(d.x0, d.y0).catch((err) => showError(err.message));
      else if (!still(d.sx, d.sy)) setArea(rectOf(d));
      else draw();
    } else if (d && d.rect) draw();
    if (wasLight) {
      draw();
      if (!state.inFlight && !state.pending) settle();
    }
  };
  canvas.addEventListener('pointerup', end);
  canvas.addEventListener('pointercancel', end);
  window.addEventListener('resize', draw);
}

// Shift-click: the light goes to the surface's P, d along its N (read from the relight's inputs).
async function placeLight(x, y) {
  const n = shownNode(state.a);
  const ref = (slot) => n.inputs.find((i) => i.slot === slot);
  const P = ref('P'), N = ref('N');
  if (!P || !N) return;
  const read = async (r) => {
    const j = await getJson('/api/probe', {node: r.node, x, y});
    const prefix = r.layer ? r.layer + '.' : '';
    return ['X', 'Y', 'Z'].map((c) => j.values[prefix + c]);
  };
  const [p, nn] = await Promise.all([read(P), read(N)]);
  const d = Number($('placeDistance').value);
  editLight(state.lightIndex, {position: p.map((v, k) => v + nn[k] * d)});
}

async function fillDisplays() {
  const d = await getJson('/api/display');
  state.displays = d;
  for (const name of d.displays) $('display').add(new Option(name, name));
  $('display').value = d.default;
  $('look').add(new Option('(none)', ''));
  for (const l of d.looks) $('look').add(new Option(l, l));
  fillViews();
}

function fillViews() {
  const sel = $('view');
  sel.innerHTML = '';
  for (const v of state.displays.views[$('display').value] || []) sel.add(new Option(v, v));
}

// Another page (or a script) may edit the graph: follow the server's version.
async function follow() {
  // A drag's own edits are the news; the poll waits for the release (it would not act before).
  if (state.drag) { setTimeout(follow, 400); return; }
  try {
    const v = await getJson('/api/version');
    // Another page's save clears the mark here too.
    if (!state.inFlight && !state.drag) showHistory(v.history);
    readWarnings(v.warnings);
    if (v.version !== state.version && !state.inFlight && !state.drag) {
      state.version = v.version;
      await sync();
      await refresh();
    }
  } catch (e) { /* the server is gone; keep what is shown */ }
  setTimeout(follow, 400);
}

async function main() {
  bind();
  // Enter in a parameter field sends its change, not the form (the page has no inline handlers:
  // its Content-Security-Policy runs script from app.js alone).
  $('params').addEventListener('submit', (e) => e.preventDefault());
  const specs = await getJson('/api/nodes');
  for (const s of specs) state.specs[s.name] = s;
  await fillDisplays();
  await loadGraph();
  await restoreView();
  await openLive().catch(() => { /* HTTP serves every request */ });
  document.body.dataset.ready = '1';
  follow();
}

main().catch((e) => showError(e.message));
