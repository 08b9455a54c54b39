// The canvas and what is drawn on it: pictures fetched and drawn, A/B, zoom and pan, the probe,
// its pin and rectangle, the histogram of float values, the ramp's scale, the busy sign.
import {api, getJson, transport, request, send} from './api.js';
import {$, state, setText, setHidden, showError, status, node, shownNode, saveView} from './state.js';
import {readWarnings} from './panels.js';
import {isRelight, drawLights} from './lights.js';

// B's layer: the one picked for it, else A's, else (B has no layer of that name) B's first: a
// comparison of relit's beauty with a Cycles render's passes shows something, not an error.
export function layerOfB() {
  if ($('layerB').value) return $('layerB').value;
  const n = shownNode(state.b), a = $('layer').value;
  const layers = n ? n.layout.layers.map((x) => x || 'beauty') : [];
  return layers.length && !layers.includes(a) ? layers[0] : a;
}

export function displayQuery(nodeName, layer = $('layer').value) {
  const q = {
    node: nodeName, layer, channel: $('channel').value, false: $('false').checked ? '1' : '0',
    exposure: $('exposure').value, gamma: $('gamma').value, display: $('display').value, view: $('view').value,
    look: $('look').value,
  };
  // The residual over the picture, where the node has one (docs/view.md).
  if ($('overlay').checked && hasResidual(nodeName)) q.overlay = 'residual';
  // A ramp's range where both ends are given; the server takes the percentiles otherwise.
  if ($('rampLow').value !== '' && $('rampHigh').value !== '') Object.assign(q, {low: $('rampLow').value, high: $('rampHigh').value});
  return q;
}

// A drag makes a picture per frame. A new canvas for each cost a major garbage collection every
// 19 frames or so (5-11 ms of the main thread, for the canvases' native memory), and with it a
// frame without a new picture; the drag's pictures hand their canvases back here instead.
export const spareCanvases = [];

export function recycle(picture) {
  const {pictures} = state;
  if (!picture || !picture.canvas || picture === state.shown || picture === pictures.a || picture === pictures.b ||
      picture === pictures.difference) return;
  if (spareCanvases.length < 4) spareCanvases.push(picture.canvas);
  picture.canvas = null;
}

// `edit`: a parameter change to send first, answered with the picture after it (one round trip).
export async function fetchPicture(params, edit) {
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
    // The residual's magnitude that shows fully red, where the picture has the overlay.
    overlayHigh: h('X-Prism-Overlay-High') === null ? null : Number(h('X-Prism-Overlay-High')),
    timing: {fetch: t1 - t0, edit: Number(h('X-Prism-Edit-Ms') || 0), evaluate: Number(h('X-Prism-Evaluate-Ms')), display: Number(h('X-Prism-Display-Ms')),
             encode: Number(h('X-Prism-Encode-Ms')), bytes, scale: width / frameWidth, decode: performance.now() - t1},
  };
}

// Whether a node offers a residual layer to overlay (a relight given its old lights).
export function hasResidual(nodeName) {
  const n = shownNode(nodeName);
  return Boolean(n && n.layout.layers.includes('residual'));
}

export function fillLayers() {
  const n = shownNode(state.a);
  if (!n) return;
  setHidden('overlayLabel', !hasResidual(state.a));
  const layers = n.layout.layers.map((l) => l || 'beauty');
  const sel = $('layer'), keep = sel.value;
  sel.innerHTML = '';
  for (const l of layers) sel.add(new Option(l, l));
  sel.value = layers.includes(keep) ? keep : layers[0];
  fillChannels();
}

export function fillChannels() {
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

export async function refresh() {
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
export let busyTimer = null;

export function watchBusy() {
  if (!busyTimer) busyTimer = setTimeout(pollBusy, 150);
}

export async function pollBusy() {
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

export function showBusy(b) {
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

// Which picture is on screen where: the compare mode, flipped by F.
export function shownPictures() {
  let mode = $('compare').value;
  if (!state.b || !state.pictures.b) mode = 'a';
  if (state.flipped && (mode === 'a' || mode === 'b')) mode = mode === 'a' ? 'b' : 'a';
  return mode;
}

// A pointer move redraws the light's marker at the next frame, once however many moves came.
export let drawPending = false;

export function scheduleDraw() {
  if (drawPending) return;
  drawPending = true;
  requestAnimationFrame(() => { if (drawPending) draw(); });
}

export function draw() {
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
export const histogramRead = {busy: false, again: false};

export function readHistogram() {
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

export function drawHistogram(hg) {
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
export function ramp(t) {
  const stops = [[0.05, 0.03, 0.35], [0.0, 0.6, 0.9], [0.1, 0.8, 0.2], [0.98, 0.85, 0.1], [0.85, 0.05, 0.05]];
  t = Math.min(1, Math.max(0, t)) * 4;
  const i = Math.min(3, Math.floor(t)), f = t - i;
  return stops[i].map((s, c) => Math.round((s * (1 - f) + stops[i + 1][c] * f) * 255));
}

export function drawScale(p) {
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

export function fit() {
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

export function zoomAt(factor, cx, cy) {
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
export let warmTimer = null, warmedFor = '';

export function warmProxy() {
  clearTimeout(warmTimer);
  warmTimer = setTimeout(() => {
    if (state.drag || !isRelight() || state.zoom >= 1) return;
    const key = `${state.a} ${state.zoom} ${state.version}`;
    if (key === warmedFor) return;
    warmedFor = key;
    fetchPicture({...displayQuery(state.a), scale: state.zoom}).then(recycle, () => { /* the next picture shows any error */ });
  }, 100);
}

export function imagePixel(e) {
  const r = $('canvas').getBoundingClientRect();
  const sx = e.clientX - r.left, sy = e.clientY - r.top;
  return {sx, sy, x: Math.floor((sx - state.panX) / state.zoom), y: Math.floor((sy - state.panY) / state.zoom)};
}

// A's values at a pixel, or their mean over a rectangle (w by h from x, y), and B's beside them
// wherever the wipe is: a probe compares, it does not follow the screen. The layer on screen and
// what the server holds of the node already, never a recompute of every channel (a relight's
// every light's passes) for a hover.
export async function probeValues(x, y, w = 1, h = 1) {
  const area = w > 1 || h > 1 ? {w, h} : {};
  const [j, jb] = await Promise.all([getJson('/api/probe', {node: state.a, x, y, layer: $('layer').value, ...area}),
    state.b ? getJson('/api/probe', {node: state.b, x, y, layer: layerOfB(), ...area}).catch(() => null) : null]);
  return {j, jb};
}

// A probe's table: A's channels of the layer on screen, each beside B's of the same name in B's
// layer. Nine significant digits print a float exactly enough to read it back.
export function fillProbeTable(table, j, jb) {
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

export let probeSeq = 0;

export async function probe(x, y) {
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
export const marks = {busy: false, again: false};

export function readMarks() {
  // A node of a smaller frame shown since: what no longer falls in it goes.
  const a = state.pictures.a;
  if (a && state.pin && (state.pin.x >= a.frameWidth || state.pin.y >= a.frameHeight)) setPin(null);
  if (a && state.area && (state.area.x + state.area.w > a.frameWidth || state.area.y + state.area.h > a.frameHeight)) setArea(null);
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

export function setPin(pin) {
  state.pin = pin;
  state.pinned = null;
  setHidden('pinBox', !pin);
  if (!pin) $('pinned').innerHTML = '';
  draw();
  readMarks();
}

export function setArea(area) {
  state.area = area;
  state.areaMean = null;
  setHidden('areaBox', !area);
  if (!area) $('area').innerHTML = '';
  draw();
  readMarks();
}

// The pin's cross and the rectangle's outline over the image, in the frame's pixels.
export function drawMarks(ctx) {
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
export function rectOf(d) {
  const a = state.pictures.a, clamp = (v, n) => Math.min(n - 1, Math.max(0, v));
  const x0 = clamp(Math.min(d.x0, d.x1), a.frameWidth), x1 = clamp(Math.max(d.x0, d.x1), a.frameWidth);
  const y0 = clamp(Math.min(d.y0, d.y1), a.frameHeight), y1 = clamp(Math.max(d.y0, d.y1), a.frameHeight);
  return {x: x0, y: y0, w: x1 - x0 + 1, h: y1 - y0 + 1};
}

export function fillLayersOfB() {
  const sel = $('layerB'), keep = sel.value, n = shownNode(state.b);
  sel.innerHTML = '';
  sel.add(new Option('(as A)', ''));
  if (n) for (const l of n.layout.layers.map((x) => x || 'beauty')) sel.add(new Option(l, l));
  sel.value = [...sel.options].some((o) => o.value === keep) ? keep : '';
}

// A and B swap on screen; with no B there is nothing to swap to, and A stays.
export function flip() {
  if (!state.b || !state.pictures.b) {
    status('flip: no B to flip to (shift-click a node, or pick one in B)');
    return;
  }
  state.flipped = !state.flipped;
  draw();
  readHistogram();
  saveView();
}
