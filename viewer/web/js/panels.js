// The panels beside the image: the graph's drawing, the parameters' widgets, the light panel, the
// displays and views, the warnings.
import {api, getJson, postJson, send} from './api.js';
import {$, state, setHidden, showError, node, shownNode, showHistory, newStep} from './state.js';
import {fillLayers, refresh, draw, fillLayersOfB} from './display.js';
import {isRelight, lightEntries, lightsOf, isPointer, lightModel, switchable, lightIsLit, editLight, areaShapes, sidedShape} from './lights.js';

// Graphviz's SVG as inert drawing: parsed as XML (no script runs while parsing), then only the
// elements and attributes a laid-out graph has are kept. Node names come from the graph and layer
// names from EXR files, so a link, a script or an event handler in the drawing is someone's input,
// never the page's (docs/view.md, threat model).
export const drawingElements = new Set(['svg', 'g', 'title', 'polygon', 'polyline', 'path', 'ellipse', 'text', 'defs']);

export const drawingAttributes = new Set(['width', 'height', 'viewBox', 'transform', 'class', 'id', 'points', 'd', 'fill',
  'stroke', 'stroke-width', 'stroke-dasharray', 'cx', 'cy', 'rx', 'ry', 'x', 'y', 'text-anchor', 'font-family',
  'font-size', 'font-weight', 'font-style', 'preserveAspectRatio']);

export function graphDrawing(text) {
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
export async function loadGraph() {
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

export function markGraph() {
  for (const g of $('graph').querySelectorAll('g.node')) {
    g.classList.toggle('selected', g.dataset.node === state.a);
    g.classList.toggle('b', g.dataset.node === state.b);
  }
}

// Each widget has setValue, so that the document can be shown in it again without rebuilding it
// (which would take the focus from a field being typed in).
export function widgetFor(spec, value, onChange) {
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
export const jsonBox = (spec) => !['number', 'integer', 'number (optional)', 'boolean', 'choice', 'color', 'string', 'input file', 'output file'].includes(spec.type);

export function shownValue(n, spec) {
  return jsonBox(spec) && n.written && spec.name in n.written ? n.written[spec.name] : n.params[spec.name];
}

export function showParams() {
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

export async function setParam(nodeName, param, value) {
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
export async function sync() {
  await loadGraph();
  showParams();
  draw();
}

// The warnings the server printed, listed once each: a warning repeated word for word on every
// evaluation (a relight's "pixels left unlit" on every move of a drag) is printed the first time
// only, one whose text changed is news (core/graph/op.h). Asked for when /api/version counts
// more than the page has, and after each picture.
let warningsBusy = false;

export async function readWarnings(count) {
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

export const hex = (c) => '#' + c.map((v) => Math.round(Math.min(1, Math.max(0, v)) * 255).toString(16).padStart(2, '0')).join('');

// The light panel: one row per light, drawn from the document; rebuilt when the lights' number or
// names change, otherwise its fields set again in place (all but the one being edited).
export function showLights() {
  const box = $('relight');
  box.hidden = !(isRelight() && node(state.selected) === shownNode(state.a));
  if (box.hidden) return;
  const list = $('lightList'), entries = lightEntries(), all = lightsOf(shownNode(state.a));
  if (isPointer(all)) {
    list.dataset.lights = '';
    list.textContent = `the lights are read from ${all.file}; edit them there, or paste them into lights`;
    return;
  }
  const key = JSON.stringify(entries.map((e) => { const m = lightModel(e.light); return [e.name, switchable(e.light), m && [m.units, m.cone.length, m.area]]; }));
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
    if (m.area) {
      const shape = m.body.shape ?? 'SQUARE';
      put(div.querySelector('[data-light=shape]'), shape);
      put(div.querySelector('[data-light=size]'), m.body.size ?? '');
      put(div.querySelector('[data-light=size_y]'), m.body.size_y ?? '');
      // size_y is a side of a rectangle's or an ellipse's only.
      const box = div.querySelector('[data-light=size_y_box]'), hide = !sidedShape(shape);
      if (box.hidden !== hide) box.hidden = hide;
    }
  });
}

// One light's row: on and solo, its intensity in its own units with a slider in stops, its
// colour, a spot's cone. A slider's or a picker's inputs while it is held are one step.
export function lightRow(name, light, i) {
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
  if (m.area) {
    // Blender's area light: its shape, and its sides (m) along the light's own x and y.
    const shape = document.createElement('select');
    shape.dataset.light = 'shape';
    for (const v of areaShapes) shape.add(new Option(v.toLowerCase(), v));
    shape.addEventListener('change', () => editLight(i, {shape: shape.value}));
    const sizeY = document.createElement('span');
    sizeY.dataset.light = 'size_y_box';
    sizeY.append(' \u00d7 ', number('size_y', '', (v) => editLight(i, {size_y: v}), {min: 0, step: 0.05, title: 'size_y (m)'}));
    div.append(' ', shape, ' size ', number('size', '', (v) => editLight(i, {size: v}), {min: 0, step: 0.05, title: 'size (m)'}), sizeY, ' m');
  }
  div.append(...switches);
  return div;
}

export function select(name) { state.selected = name; showParams(); }

export function setA(name) {
  state.a = name;
  $('nodeA').value = name;
  markGraph();
  fillLayers();
  showLights();
  refresh();
}

export function setB(name) {
  state.b = name;
  $('nodeB').value = name;
  fillLayersOfB();
  markGraph();
  refresh();
}

export async function fillDisplays() {
  const d = await getJson('/api/display');
  state.displays = d;
  for (const name of d.displays) $('display').add(new Option(name, name));
  $('display').value = d.default;
  $('look').add(new Option('(none)', ''));
  for (const l of d.looks) $('look').add(new Option(l, l));
  fillViews();
}

export function fillViews() {
  const sel = $('view');
  sel.innerHTML = '';
  for (const v of state.displays.views[$('display').value] || []) sel.add(new Option(v, v));
}
