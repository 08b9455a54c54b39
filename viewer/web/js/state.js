// What the page holds: one state object (the server's document, what is shown, the drag), the
// history's marks (undo, redo, unsaved edits), and the view kept in the page's URL.
import {pageQuery, api, postJson} from './api.js';
import {fillLayers, fillChannels, refresh, fillLayersOfB, flip} from './display.js';
import {markGraph, sync, showLights, select} from './panels.js';

export const $ = (id) => document.getElementById(id);

// What the page shows, and what tests and the bench read back (window.prismView).
export const state = {
  graph: null, specs: {}, version: 0, selected: null, a: null, b: '',
  pictures: {},        // 'a' | 'b' | 'difference' -> {canvas, width, height, pixels, headers}
  zoom: 1, panX: 0, panY: 0, fitted: false, flipped: false, wipe: 0.5,
  camera: null, drag: null, lightIndex: 0, stepSeq: {}, history: null, unsaved: false,
  inFlight: 0, pending: null, moves: [], updates: [], frame: 0, sent: 0, shownSeq: 0,
};
window.prismView = state;

// DOM writes only where something changed: during a drag the page draws 60 times a second, and
// each write makes the browser restyle before the next frame.
export function setText(id, text) { if ($(id).textContent !== text) $(id).textContent = text; }

export function setHidden(id, hidden) { if ($(id).hidden !== hidden) $(id).hidden = hidden; }

export function showError(message) {
  setText('error', message);
  setHidden('error', !message);
}

export function status(text) { $('status').textContent = text; }

export function node(name) { return state.graph.nodes.find((n) => n.name === name); }

// The node whose pixels a node shows: a write shows its input.
export function shownNode(name) {
  const n = node(name);
  return n && n.sink && n.inputs.length ? node(n.inputs[0].node) : n;
}

// The history is the server's (every page of it shares one); the page shows where it stands.
export function showHistory(h) {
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
export const countedSteps = new Set();

export function showEdited(step) {
  if (!state.history) return;
  const h = {...state.history, redo: 0, redo_label: '', unsaved: true};
  if (!step || !countedSteps.has(step)) h.undo += 1;
  if (step) countedSteps.add(step);
  showHistory(h);
}

export async function undoRedo(which) {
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
export let stepCount = 0;

export function newStep(kind) { return `${kind}-${Date.now().toString(36)}-${++stepCount}`; }

export const viewKeys = ['a', 'b', 'layer', 'layerB', 'channel', 'false', 'overlay', 'low', 'high', 'exposure', 'gamma', 'compare', 'metric', 'zoom', 'x', 'y', 'flip'];

export function saveView() {
  const q = new URLSearchParams(location.search);
  const v = {a: state.a || '', b: state.b || '', layer: $('layer').value, layerB: $('layerB').value, channel: $('channel').value,
             false: $('false').checked ? '1' : '', overlay: $('overlay').checked ? '1' : '', low: $('rampLow').value, high: $('rampHigh').value, exposure: $('exposure').value, gamma: $('gamma').value,
             compare: $('compare').value, metric: $('metric').value, flip: state.flipped ? '1' : ''};
  if (state.fitted) Object.assign(v, {zoom: state.zoom.toPrecision(6), x: state.panX.toFixed(1), y: state.panY.toFixed(1)});
  for (const k of viewKeys) {
    if (v[k] === undefined || v[k] === '' || (k === 'exposure' && v[k] === '0') || (k === 'gamma' && v[k] === '1')) q.delete(k);
    else q.set(k, v[k]);
  }
  history.replaceState(null, '', `${location.pathname}?${q}`);
}

// What the URL says of the view, once the graph is loaded; a node the graph no longer has is left out.
export async function restoreView() {
  const q = pageQuery, has = (n) => n && node(n);
  for (const [id, key] of [['exposure', 'exposure'], ['gamma', 'gamma']])
    if (q.has(key)) { $(id).value = q.get(key); $(id + 'Value').textContent = $(id).value; }
  for (const key of ['compare', 'metric']) if (q.has(key)) $(key).value = q.get(key);
  $('false').checked = q.get('false') === '1';
  $('overlay').checked = q.get('overlay') === '1';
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
