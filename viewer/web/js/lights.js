// Live relight: a relight's lights as the document has them, their markers over the image, and
// their edits (a drag, the panel), sent two at a time as the pointer moves.
import {api, getJson, maxInFlight} from './api.js';
import {$, state, showError, status, shownNode, showEdited} from './state.js';
import {displayQuery, recycle, fetchPicture, refresh, watchBusy, shownPictures, draw, readHistogram, probe, readMarks} from './display.js';
import {sync} from './panels.js';

export function isRelight() { const n = shownNode(state.a); return !!n && n.op === 'relight'; }

// A relight's lights as the document has them: an array, or an object by name (docs/relight.md).
// Each entry: {key (index or name), name, light}.
export function lightEntries() {
  const v = lightsOf(shownNode(state.a));
  if (isPointer(v)) return [];
  if (Array.isArray(v)) return v.map((light, i) => ({key: i, name: (light && light.name) || `light ${i}`, light}));
  if (v && typeof v === 'object') return Object.entries(v).map(([name, light]) => ({key: name, name, light}));
  return [];
}

// The lights as the document has them (not as the loader resolved a pointer in them).
export function lightsOf(n) { return n.written && 'lights' in n.written ? n.written.lights : n.params.lights; }

export const isPointer = (v) => !!v && typeof v === 'object' && typeof v.file === 'string' && typeof v.pointer === 'string';

// Where a light keeps what the panel and the marker edit. A prism light: `from`, `intensity`,
// `color`. Blender's, wrapped ({"blender": {...}}) or as camera.json writes it (an upper-case
// type): `location`, `energy` (watts; a sun's strength in W/m^2), `color`. A Blender light read
// from a file by pointer is that file's to change: null.
export function lightModel(light) {
  if (!light || typeof light !== 'object' || isPointer(light)) return null;
  const blender = (body) => ({
    body, blender: true, position: 'location', intensity: 'energy', colour: 'color',
    units: body.type === 'SUN' ? 'strength (W/m\u00b2)' : 'power (W)',
    aims: body.type === 'SPOT' || body.type === 'SUN' || body.type === 'AREA',
    // Blender's area light (docs/relight.md): its shape, and its sides in metres along the light's
    // own x and y (size_y for RECTANGLE and ELLIPSE only).
    area: body.type === 'AREA',
    // Blender's spot: the cone's whole angle and its blend.
    cone: body.type === 'SPOT' ? [{key: 'spot_size_deg', label: 'size\u00b0', value: 45, min: 1, max: 180},
                                  {key: 'spot_blend', label: 'blend', value: 0.15, min: 0, max: 1, step: 0.05}] : [],
  });
  if (light.blender && typeof light.blender === 'object') return isPointer(light.blender) ? null : blender(light.blender);
  if (typeof light.type === 'string' && /^[A-Z]+$/.test(light.type)) return blender(light);
  return {
    body: light, blender: false, area: false, position: 'from', intensity: 'intensity', colour: 'color', units: 'intensity',
    aims: light.type === 'spot' || light.type === 'distant',
    // prism's (RenderMan's) spot: the cone's half angle and the soft edge inside it, in degrees.
    cone: light.type === 'spot' ? [{key: 'coneangle', label: 'cone\u00b0', value: 30, min: 1, max: 90},
                                   {key: 'conedeltaangle', label: 'edge\u00b0', value: 5, min: 0, max: 90}] : [],
  };
}

// The point a spot or a sun aims at, for its handle on the image: a prism light's `to`; for a
// Blender light (a direction, no target) one unit down its direction.
export function aimPoint(light) {
  const m = lightModel(light), at = lightPosition(light);
  if (!m || !m.aims || !at) return null;
  if (!m.blender) return Array.isArray(m.body.to) && m.body.to.length === 3 ? m.body.to : null;
  let d = m.body.direction;
  if (m.area && (!Array.isArray(d) || d.length !== 3)) {
    const b = m.body;
    if (isMatrix4(b.light_to_world)) d = [0, 1, 2].map((r) => -b.light_to_world[r][2]);
    else if (Array.isArray(b.rotation_euler_deg) && b.rotation_euler_deg.length === 3) d = eulerMatrix(b.rotation_euler_deg).map((row) => -row[2]);
    else d = [0, 0, -1];
  }
  if (!Array.isArray(d) || d.length !== 3) return null;
  const n = Math.hypot(...d);
  return n > 0 ? at.map((v, k) => v + d[k] / n) : null;
}

// Blender's XYZ Euler angles of a light shining down `d` (its -Z): X tilts -Z off straight down,
// Z turns it about the world's up; Y, a roll about the light's own axis, is 0 (a round cone).
export function eulerOfDirection(d) {
  const n = Math.hypot(...d), [x, y, z] = d.map((v) => v / n);
  const deg = (r) => r * 180 / Math.PI;
  return [deg(Math.acos(Math.max(-1, Math.min(1, -z)))), 0, deg(Math.atan2(-x, y))];
}

export const areaShapes = ['SQUARE', 'RECTANGLE', 'DISK', 'ELLIPSE'];
export const sidedShape = (shape) => shape === 'RECTANGLE' || shape === 'ELLIPSE';

// Blender's XYZ Euler rotation (R = Rz Ry Rx, angles in degrees) as rows.
export function eulerMatrix(deg) {
  const [a, b, c] = deg.map((v) => v * Math.PI / 180);
  const [ca, sa, cb, sb, cc, sc] = [Math.cos(a), Math.sin(a), Math.cos(b), Math.sin(b), Math.cos(c), Math.sin(c)];
  return [[cc * cb, cc * sb * sa - sc * ca, cc * sb * ca + sc * sa],
          [sc * cb, sc * sb * sa + cc * ca, sc * sb * ca - cc * sa],
          [-sb, cb * sa, cb * ca]];
}

// The XYZ Euler angles (degrees) of a rotation given as rows; eulerMatrix inverted.
export function eulerOfMatrix(R) {
  const deg = (r) => r * 180 / Math.PI;
  const b = Math.asin(Math.max(-1, Math.min(1, -R[2][0])));
  if (Math.abs(R[2][0]) > 1 - 1e-9) return [deg(Math.atan2(-R[1][2], R[1][1])), deg(b), 0];  // gimbal lock
  return [deg(Math.atan2(R[2][1], R[2][2])), deg(b), deg(Math.atan2(R[1][0], R[0][0]))];
}

const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const dot3 = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const unit = (a) => { const n = Math.hypot(...a); return a.map((v) => v / n); };
const isMatrix4 = (m) => Array.isArray(m) && m.length === 4 && m.every((r) => Array.isArray(r) && r.length === 4 && r.every((v) => typeof v === 'number'));

// An area light's sides as the relight takes them (core/blender.cpp, parseBlenderArea): the
// columns of light_to_world (with the object's scale), else rotation_euler_deg's, else, for a
// square or a disc, any two at right angles to its direction. Each times its size: whole sides.
export function areaSides(body) {
  const sided = sidedShape(body.shape), size = Number(body.size), sizeY = sided ? Number(body.size_y) : size;
  if (!(size > 0) || !(sizeY > 0)) return null;
  let x, y;
  if (isMatrix4(body.light_to_world)) {
    const M = body.light_to_world;
    x = [M[0][0], M[1][0], M[2][0]];
    y = [M[0][1], M[1][1], M[2][1]];
  } else if (Array.isArray(body.rotation_euler_deg) && body.rotation_euler_deg.length === 3) {
    const R = eulerMatrix(body.rotation_euler_deg);
    x = [R[0][0], R[1][0], R[2][0]];
    y = [R[0][1], R[1][1], R[2][1]];
  } else if (!sided) {
    const d = unit(Array.isArray(body.direction) && body.direction.length === 3 ? body.direction : [0, 0, -1]);
    x = unit(Math.abs(d[0]) < 0.9 ? cross(d, [1, 0, 0]) : cross(d, [0, 1, 0]));
    y = cross(d, x);
  } else return null;
  return {x: x.map((v) => v * size), y: y.map((v) => v * sizeY), round: body.shape === 'DISK' || body.shape === 'ELLIPSE'};
}

// An area light's outline in the world: the rectangle's four corners, or 48 points of the ellipse.
export function areaOutline(light) {
  const m = lightModel(light), at = lightPosition(light);
  if (!m || !m.area || !at) return null;
  const s = areaSides(m.body);
  if (!s) return null;
  const point = (u, v) => at.map((c, k) => c + 0.5 * u * s.x[k] + 0.5 * v * s.y[k]);
  if (!s.round) return [point(-1, -1), point(1, -1), point(1, 1), point(-1, 1)];
  return Array.from({length: 48}, (_, i) => point(Math.cos(i * Math.PI / 24), Math.sin(i * Math.PI / 24)));
}

// Turns an area light to shine down `d`, by the least rotation from where it shone: its sides turn
// with it (a rectangle keeps its roll), and each key it has that says its rotation agrees
// (direction, rotation_euler_deg, light_to_world with its scale and its place).
export function turnArea(body, d) {
  const at = body.location;
  let R;  // the light's rotation, as rows
  if (isMatrix4(body.light_to_world)) {
    const M = body.light_to_world, cols = [0, 1, 2].map((j) => unit([M[0][j], M[1][j], M[2][j]]));
    R = [0, 1, 2].map((r) => cols.map((c) => c[r]));
  } else if (Array.isArray(body.rotation_euler_deg) && body.rotation_euler_deg.length === 3) {
    R = eulerMatrix(body.rotation_euler_deg);
  } else {
    R = eulerMatrix(eulerOfDirection(Array.isArray(body.direction) && body.direction.length === 3 ? body.direction : [0, 0, -1]));
  }
  const u = unit([-R[0][2], -R[1][2], -R[2][2]]), v = unit(d);
  const k = cross(u, v), c = dot3(u, v);
  // Rodrigues with k = u x v unnormalised: Q x = c x + k x x + (k . x) k / (1 + c); half a turn
  // about any axis at right angles to u where v is -u.
  let turn;
  if (c > -1 + 1e-9) turn = (x) => { const kx = cross(k, x), f = dot3(k, x) / (1 + c); return x.map((xi, i) => c * xi + kx[i] + f * k[i]); };
  else {
    const a = unit(Math.abs(u[0]) < 0.9 ? cross(u, [1, 0, 0]) : cross(u, [0, 1, 0]));
    turn = (x) => x.map((xi, i) => 2 * dot3(a, x) * a[i] - xi);
  }
  const cols = [0, 1, 2].map((j) => turn([R[0][j], R[1][j], R[2][j]]));
  const R2 = [0, 1, 2].map((r) => cols.map((col) => col[r]));
  if (Array.isArray(body.direction) || !(('rotation_euler_deg' in body) || ('light_to_world' in body))) body.direction = v;
  if ('rotation_euler_deg' in body) body.rotation_euler_deg = eulerOfMatrix(R2);
  if (isMatrix4(body.light_to_world)) {
    const M = body.light_to_world;
    for (let j = 0; j < 3; ++j) {
      const n = Math.hypot(M[0][j], M[1][j], M[2][j]), col = turn([M[0][j], M[1][j], M[2][j]]);
      const scaled = unit(col).map((x) => x * n);
      for (let r = 0; r < 3; ++r) M[r][j] = scaled[r];
    }
    for (let r = 0; r < 3; ++r) M[r][3] = at[r];
  }
}

export function lightPosition(light) {
  const m = lightModel(light), p = m && m.body[m.position];
  return Array.isArray(p) && p.length === 3 ? p : null;
}

export function project(p) {
  const c = state.camera;
  const d = [p[0] - c.position[0], p[1] - c.position[1], p[2] - c.position[2]];
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const z = dot(d, c.forward);
  return {x: (dot(d, c.right) / (z * c.halfWidth) + 1) * 0.5 * c.width,
          y: (1 - dot(d, c.up) / (z * c.halfHeight)) * 0.5 * c.height, z};
}

// The world point at film position (px, py) and depth z: CameraFrame::project inverted.
export function unproject(px, py, z) {
  const c = state.camera;
  const sx = (2 * px / c.width - 1) * c.halfWidth, sy = (1 - 2 * py / c.height) * c.halfHeight;
  return [0, 1, 2].map((k) => c.position[k] + z * (c.forward[k] + sx * c.right[k] + sy * c.up[k]));
}

export function drawLights(ctx) {
  state.lightMarks = [];
  state.lightOutlines = [];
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
    // An area light's outline, the rectangle or ellipse projected, where all of it is in front.
    const outline = areaOutline(light), flat = outline && outline.map(project);
    if (flat && flat.every((o) => o.z > 0)) {
      ctx.save();
      ctx.lineWidth = 1;
      ctx.beginPath();
      flat.forEach((o, k) => (k ? ctx.lineTo : ctx.moveTo).call(ctx, state.panX + o.x * state.zoom, state.panY + o.y * state.zoom));
      ctx.closePath();
      ctx.stroke();
      ctx.restore();
      state.lightOutlines.push({i, points: flat.map((o) => ({x: o.x, y: o.y}))});
    }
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

// On/off and solo are the relight's own keys on a light's entry (`enabled`, `solo`; docs/relight.md),
// beside a Blender light's keys or its {"blender": ...}, so a light read by pointer has them too.
// An entry that is itself a pointer is the file's.
export const switchable = (light) => !!light && typeof light === 'object' && !Array.isArray(light) && !isPointer(light);

// Whether the relight lights with it: on, and soloed where any light is (as nodes/relight/parse.cpp).
export function lightIsLit(light, soloing) {
  if (!switchable(light)) return true;
  return light.enabled !== false && (!soloing || light.solo === true);
}

// `change`: {position, intensity, colour}, put where the light's own format keeps them (lightModel).
// `step`: the gesture it is part of (a drag, a colour picker), or none: a step of its own.
export function editLight(i, change, moveTime, step) {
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
  if (change.position) {
    m.body[m.position] = change.position;
    // camera.json's light_to_world places the light too; the loader refuses the two apart.
    if (m.blender && isMatrix4(m.body.light_to_world)) for (let r = 0; r < 3; ++r) m.body.light_to_world[r][3] = change.position[r];
  }
  if (change.intensity !== undefined) m.body[m.intensity] = change.intensity;
  if (change.colour) m.body[m.colour] = change.colour;
  if (change.aim) {
    // A prism light aims at `to`; a Blender light's `direction` (and its Euler angles, which must
    // agree with it where given) turns toward the point.
    if (!m.blender) m.body.to = change.aim;
    else if (m.area) {
      const d = change.aim.map((v, k) => v - m.body[m.position][k]);
      if (!(Math.hypot(...d) > 0)) return;
      turnArea(m.body, d);
    } else {
      const at = m.body[m.position], d = change.aim.map((v, k) => v - at[k]);
      if (!(Math.hypot(...d) > 0)) return;
      const n = Math.hypot(...d);
      m.body.direction = d.map((v) => v / n);
      if ('rotation_euler_deg' in m.body) m.body.rotation_euler_deg = eulerOfDirection(d);
    }
  }
  for (const c of m.cone) if (change[c.key] !== undefined) m.body[c.key] = change[c.key];
  if (m.area) {
    if (change.size !== undefined) m.body.size = change.size;
    if (change.size_y !== undefined) m.body.size_y = change.size_y;
    if (change.shape !== undefined) {
      m.body.shape = change.shape;
      // A rectangle or an ellipse has two sides, and needs its rotation to place them: a square's
      // side and its direction's angles (no roll) where the light had neither.
      if (sidedShape(change.shape) && !(Number(m.body.size_y) > 0)) m.body.size_y = m.body.size;
      if (sidedShape(change.shape) && !('rotation_euler_deg' in m.body) && !('light_to_world' in m.body))
        m.body.rotation_euler_deg = eulerOfDirection(Array.isArray(m.body.direction) ? m.body.direction : [0, 0, -1]);
    }
  }
  n.written.lights = ls;  // drawn at once; the server's answer follows
  if (moveTime !== undefined) state.moves.push(moveTime);
  const edit = {node: n.name, param: 'lights', value: ls};
  if (step) Object.assign(edit, {step, seq: (state.stepSeq[step] = (state.stepSeq[step] ?? -1) + 1)});
  state.pending = edit;
  pump();
}

export async function pump() {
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
    // So does the histogram, which evaluates the node's full result at the server's version: a
    // preview or proxy landing after the release, or a picture later edits overtake, would have
    // the server run the whole recipe for a picture nobody sees before the last edit's (a
    // 1080p Cycles relight's second and a half, docs/view.md); settle() reads them then.
    const last = !state.pending && state.inFlight === 1 && !p.preview && !p.proxy;
    if (!(state.drag && state.drag.light !== undefined) && last) { readMarks(); readHistogram(); }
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

export async function settle() {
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

// Shift-click: the light goes to the surface's P, d along its N (read from the relight's inputs).
export async function placeLight(x, y) {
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
