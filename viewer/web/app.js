// prism view's page. Everything it shows comes from the HTTP API of docs/view.md; pixels are made
// on the server (the preview's display transform), so the page only places and draws them.
import {api, getJson, postJson, request, openLive, transport, live} from './js/api.js';
import {$, state, showError, status, showHistory, undoRedo, newStep, saveView, restoreView} from './js/state.js';
import {fillChannels, refresh, shownPictures, scheduleDraw, draw, readHistogram, fit, zoomAt, imagePixel, probe, setPin, setArea, rectOf, flip} from './js/display.js';
import {loadGraph, sync, readWarnings, select, setA, setB, fillDisplays, fillViews} from './js/panels.js';
import {isRelight, unproject, editLight, settle, placeLight} from './js/lights.js';

// The page's code is ES modules by concern, loaded from this origin alone (the page's policy):
// js/api.js the server's API and the live sockets, js/state.js the state, the history's marks and
// the URL, js/display.js the canvas, js/panels.js the graph, the parameters and the light panel,
// js/lights.js a relight's lights and their edits; this file binds the events and starts.

// For the tests and the bench: what the page shows (window.prismView, set in js/state.js), the
// transport and the live sockets, and a probe at a pixel of the frame, as a hover asks for it.
state.transport = transport;
state.live = live;
state.warningsSeen = 0;
window.prismViewProbe = (x, y) => probe(x, y);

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

function bind() {
  $('nodeA').addEventListener('change', () => { select($('nodeA').value); setA($('nodeA').value); });
  $('nodeB').addEventListener('change', () => setB($('nodeB').value));
  $('layer').addEventListener('change', () => { fillChannels(); refresh(); });
  $('layerB').addEventListener('change', refresh);
  for (const id of ['rampLow', 'rampHigh']) $(id).addEventListener('change', refresh);
  $('rampAuto').addEventListener('click', () => { $('rampLow').value = ''; $('rampHigh').value = ''; refresh(); });
  for (const id of ['channel', 'false', 'overlay', 'display', 'view', 'look', 'compare', 'metric']) $(id).addEventListener('change', refresh);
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
