// gonio explorer: state (mirrored in the URL), the views, and their updates.
import { post, send, fetchRetry, answerOf, cached, getJSON, el, channel, fmt, fmt3, download, csvBlob, svgToPng, canvasesToPng, toast, toSRGB, b64f32 } from './util.js';
import { setContext, buildEditor, freshDict, modelByName } from './controls.js';
import { polarPlot, lineChart, lobe3d, imageToCanvas, toneRGB, gammaTone, diverging } from './plots.js';

const PALETTE = ['#d1495b', '#2e6fd8', '#3f9b45', '#9b4fb0', '#e08e0b', '#1aa3a3', '#6b5a3e', '#555'];
const VIEWS = [
  { id: 'polar', title: 'Plane of incidence', hint: 'f(ωi, ωo) in sr⁻¹ for viewers ωo in the plane of the light and the normal (0° = overhead). δ: the share of the arriving energy an ideal mirror reflection or refraction carries (the radiance-mode weight T/η² of a refraction is given beside it, labelled).' },
  { id: 'lobe', title: '3D lobe', hint: 'f for every viewing direction: distance from the centre = value. Drag to rotate, wheel to zoom.' },
  { id: 'sphere', title: 'Lit sphere', hint: 'Each material on a sphere. Drag on a sphere to move the light. Ideal mirrors and glass reflect a point light in one direction only: choose the environment to see them.' },
  { id: 'object', title: 'Lit object', hint: 'The edited material on a mesh (an OBJ of yours, or the torus knot), rendered by gonio.render (direct lighting under the point light, path tracing under the environment) and refined while the page is idle. Point light: the light direction above, in the camera\'s frame; environment: the studio or your envmap, seen behind the object too (ideal mirrors and glass show nothing under a point light).' },
  { id: 'albedo', title: 'Albedo', hint: 'Share of the energy arriving from angle θ that leaves reflected or transmitted (energy, not radiance: refraction carries T, not T/η²); the readout gives ± two standard errors of the estimate.' },
  { id: 'slice', title: '(θh, θd) slice', hint: 'f over the half-vector angle θh (across) and the difference angle θd (down), as in MERL data: highlights sit at the left.' },
  { id: 'fresnel', title: 'Fresnel', hint: 'Reflectance of a smooth interface against the angle of incidence.' },
  { id: 'diff', title: 'Difference', hint: 'Material A − material B: in the plane of incidence, and over (θh, θd) (red: A larger, blue: B larger).' },
  { id: 'check', title: 'Checks', hint: '`gonio check` of the edited material: reciprocity, energy conservation, sampling.' },
];

let INFO = null;        // /api/models
let FILES = [];         // data folder files and uploads
let state = null;
let gen = 0;            // bumps on every change; stale answers are dropped
let checkNow = false;   // the checks run on request (they take seconds)
const data = {};        // what each view last plotted (CSV export, tests)
const picks = {};       // per view: readout handlers
const errors = new Map();
window.gonioExplorer = { get state() { return state; }, data, errors, idle: false };

// ---------------------------------------------------------------- state
function defaultState() {
  const rc = INFO.models.find((m) => m.name === 'roughconductor');
  const dist = rc && rc.params.find((p) => p.name === 'distribution');
  let mats;
  if (dist && dist.options.includes('beckmann') && dist.options.includes('ggx')) {
    const a = rc.params.find((p) => p.name === 'alpha') ? { alpha: 0.2 } : {};
    mats = [{ bsdf: { type: 'roughconductor', distribution: 'beckmann', ...a } }, { bsdf: { type: 'roughconductor', distribution: 'ggx', ...a } }];
  } else {
    mats = [{ bsdf: { type: 'diffuse', reflectance: [0.5, 0.5, 0.5] } }];
  }
  mats.forEach((m, i) => Object.assign(m, { color: PALETTE[i], visible: true, solo: false }));
  return {
    mats, sel: 0, theta_i: 45, phi_i: 0,
    // the lit object is a path-traced render: off until asked for (its passes share the server's two cores with every view)
    views: { polar: true, lobe: true, sphere: true, object: false, albedo: true, slice: true, fresnel: true, diff: mats.length > 1, check: false },
    opts: { log: false, cos: false, channel: 'lum', norm: false },
    lobe: { yaw: -35, pitch: 70, zoom: 1 },
    sphere: { mode: 'point', exposure: 1 },
    object: { mesh: null, mode: 'point', exposure: 1 },
    envmap: null,  // the environment of the sphere and the object: null = the studio, else a file reference
    slice: { phi_d: 90, tone: 'log', exposure: 0, gamma: 2.2, theta_d: 30 },
    fresnel: { src: 'auto', eta: 1.5, inside: false },
    diff: [0, 1],
  };
}

function readHash() {
  if (location.hash.length < 2) return null;
  try {
    const s = JSON.parse(decodeURIComponent(location.hash.slice(1)));
    if (!Array.isArray(s.mats) || !s.mats.length) return null;
    s.mats = s.mats.filter((m) => m && m.bsdf && modelByName(m.bsdf.type));
    if (!s.mats.length) return null;
    const d = defaultState();
    return { ...d, ...s, views: { ...d.views, ...s.views }, opts: { ...d.opts, ...s.opts }, lobe: { ...d.lobe, ...s.lobe }, sphere: { ...d.sphere, ...s.sphere }, object: { ...d.object, ...s.object }, slice: { ...d.slice, ...s.slice }, fresnel: { ...d.fresnel, ...s.fresnel } };
  } catch (e) {
    console.warn('ignoring a URL state that does not parse', e);
    return null;
  }
}

function writeHash() {
  history.replaceState(null, '', '#' + encodeURIComponent(JSON.stringify(state)));
}

const shown = () => {
  const solo = state.mats.filter((m) => m.solo);
  return (solo.length ? solo : state.mats.filter((m) => m.visible));
};
const edited = () => state.mats[Math.min(state.sel, state.mats.length - 1)];

function label(m) {
  const d = m.bsdf, decl = modelByName(d.type);
  const parts = [d.type];
  for (const p of decl.params) {
    const v = d[p.name];
    if (v === undefined || p.kind === 'bsdf') continue;
    if (p.kind === 'file') parts.push(fileName(String(v)));
    else if (p.kind === 'enum' || p.kind === 'ior' || p.kind === 'string') parts.push(String(v));
    else if (typeof v === 'number') parts.push(`${p.name} ${fmt(v, 3)}`);
  }
  return parts.join(' · ');
}

/** The name a file reference is shown by: an upload by the name it was uploaded with. */
function fileName(ref) {
  const f = FILES.find((x) => x.ref === ref);
  return f ? f.name : ref.replace(/^(data|upload):/, '').replace(/^.*\//, '');
}

// ---------------------------------------------------------------- sidebar
function renderMatList() {
  const ul = document.getElementById('mat-list');
  ul.replaceChildren();
  state.mats.forEach((m, i) => {
    const color = el('input', { type: 'color', value: m.color, title: 'curve colour' });
    color.addEventListener('input', () => { m.color = color.value; changed(); });
    const vis = el('input', { type: 'checkbox', title: 'visible', 'aria-label': 'visible' });
    vis.checked = m.visible;
    vis.addEventListener('change', () => { m.visible = vis.checked; changed(); renderMatList(); });
    const solo = el('button', { class: m.solo ? 'on' : '', title: 'show only this one (solo)' }, 'solo');
    solo.addEventListener('click', (e) => { e.stopPropagation(); m.solo = !m.solo; changed(); renderMatList(); });
    const rm = el('button', { title: 'remove', disabled: state.mats.length < 2 }, '×');
    rm.addEventListener('click', (e) => {
      e.stopPropagation();
      state.mats.splice(i, 1);
      state.sel = Math.min(state.sel, state.mats.length - 1);
      state.diff = state.diff.map((k) => Math.min(k, state.mats.length - 1));
      renderAll();
    });
    const err = errors.get(m);
    const li = el('li', { class: (i === state.sel ? 'sel ' : '') + (err ? 'bad ' : '') + (shown().includes(m) ? '' : 'hidden'), title: err || 'click to edit', 'data-index': i },
      color, el('span', { class: 'label' }, label(m)), vis, solo, rm);
    li.addEventListener('click', (e) => { if (e.target === li || e.target.classList.contains('label')) { state.sel = i; renderAll(); } });
    ul.append(li);
  });
}

function renderEditor() {
  const m = edited();
  document.getElementById('edit-name').replaceChildren(el('span', { style: `color:${m.color}` }, '●'), ' ' + label(m));
  const sel = document.getElementById('model-select');
  sel.replaceChildren(...INFO.models.map((d) => el('option', { value: d.name, selected: d.name === m.bsdf.type }, `${d.name} — ${d.summary}`)));
  const decl = modelByName(m.bsdf.type);
  document.getElementById('model-summary').textContent = `${decl.summary}. ${decl.paper}${decl.plausible ? '' : ' (not physically plausible)'}`;
  buildEditor(document.getElementById('params'), m.bsdf, (_, final) => {
    renderLabels();
    changed(final);
  });
  showError();
}

function renderLabels() {
  document.querySelectorAll('#mat-list li').forEach((li, i) => { li.querySelector('.label').textContent = label(state.mats[i]); });
  if (panels.diff && panels.diff.sync) panels.diff.sync();  // the A/B menus name the materials as they are now
  const m = edited();
  document.getElementById('edit-name').replaceChildren(el('span', { style: `color:${m.color}` }, '●'), ' ' + label(m));
}

function showError() {
  const p = document.getElementById('mat-error');
  const e = errors.get(edited());
  p.hidden = !e; p.textContent = e || '';
}

function syncLight() {
  const t = document.getElementById('theta-i'), p = document.getElementById('phi-i');
  t.value = state.theta_i; p.value = state.phi_i;
  document.getElementById('theta-i-out').textContent = `${(+state.theta_i).toFixed(1)}°`;
  document.getElementById('phi-i-out').textContent = `${(+state.phi_i).toFixed(0)}°`;
  drawLightPad();
}

function drawLightPad() {
  const c = document.getElementById('light-pad'), g = c.getContext('2d'), R = c.width / 2 - 4, o = c.width / 2;
  g.clearRect(0, 0, c.width, c.height);
  const grd = g.createRadialGradient(o, o, 2, o, o, R);
  grd.addColorStop(0, '#f4f6fa'); grd.addColorStop(1, '#d9dee8');
  g.fillStyle = grd; g.beginPath(); g.arc(o, o, R, 0, 2 * Math.PI); g.fill();
  g.strokeStyle = '#bbb';
  for (const a of [30, 60]) { g.beginPath(); g.arc(o, o, R * Math.sin((a * Math.PI) / 180), 0, 2 * Math.PI); g.stroke(); }
  g.beginPath(); g.moveTo(o - R, o); g.lineTo(o + R, o); g.moveTo(o, o - R); g.lineTo(o, o + R); g.stroke();
  const t = (state.theta_i * Math.PI) / 180, p = (state.phi_i * Math.PI) / 180;
  const x = Math.sin(t) * Math.cos(p), y = Math.sin(t) * Math.sin(p);
  g.strokeStyle = '#999'; g.beginPath(); g.arc(o - R * x, o + R * y, 5, 0, 2 * Math.PI); g.stroke();
  g.fillStyle = '#e0a100'; g.beginPath(); g.arc(o + R * x, o - R * y, 7, 0, 2 * Math.PI); g.fill();
  g.fillStyle = '#777'; g.font = '10px sans-serif'; g.fillText('x', o + R - 8, o - 3);
}

/** Drag handler setting the light from a point of a disc (the hemisphere seen from above). */
function lightDrag(canvas, toDisc) {
  const go = (e, final) => {
    const q = toDisc(e);
    if (!q) return;
    let [x, y] = q;
    const r = Math.hypot(x, y);
    if (r > 1) { x /= r; y /= r; }
    state.theta_i = +Math.min(89, (Math.asin(Math.min(1, Math.hypot(x, y))) * 180) / Math.PI).toFixed(1);
    state.phi_i = +(((Math.atan2(y, x) * 180) / Math.PI + 360) % 360).toFixed(0);
    syncLight(); changed(final);
  };
  canvas.addEventListener('pointerdown', (e) => { canvas.setPointerCapture(e.pointerId); canvas._drag = true; go(e, false); });
  canvas.addEventListener('pointermove', (e) => { if (canvas._drag) go(e, false); });
  canvas.addEventListener('pointerup', (e) => { canvas._drag = false; go(e, true); });
}

const discOf = (c, margin = 0) => (e) => {
  const r = c.getBoundingClientRect(), R = r.width / 2 - margin;
  return [(e.clientX - r.left - r.width / 2) / R, -(e.clientY - r.top - r.height / 2) / R];
};

// ---------------------------------------------------------------- panels
const panels = {};
function buildPanels() {
  const root = document.getElementById('views'), toggles = document.getElementById('view-toggles');
  for (const v of VIEWS) {
    const png = el('button', { title: 'download this plot as PNG', 'data-export': 'png' }, 'PNG');
    const csv = el('button', { title: 'download the plotted numbers as CSV', 'data-export': 'csv' }, 'CSV');
    png.addEventListener('click', () => exportPng(v.id));
    csv.addEventListener('click', () => exportCsv(v.id));
    const body = el('div', { class: 'body' });
    const tools = el('div', { class: 'tools' });
    const readout = el('div', { class: 'readout' });
    const legend = el('div', { class: 'legend' });
    const p = el('section', { class: 'panel', id: `view-${v.id}` },
      el('div', { class: 'ph' }, el('h3', {}, v.title), el('span', { class: 'sp' }), png, csv),
      el('p', { class: 'hint' }, v.hint), tools, body, legend, readout);
    root.append(p);
    panels[v.id] = { root: p, body, tools, readout, legend };
    const t = el('input', { type: 'checkbox', id: `toggle-${v.id}` });
    t.addEventListener('change', () => { state.views[v.id] = t.checked; p.hidden = !t.checked; changed(); });
    toggles.append(el('label', {}, t, ' ' + v.title));
  }
  buildTools();
}

// The rendered views' files: OBJ meshes and latitude-longitude environment maps, from the data
// folder or uploaded (the server reads an upload with the core's parsers before it keeps it).
const SCENE_EXT = { mesh: ['.obj'], envmap: ['.exr', '.hdr', '.png'] };
const SCENE_DEFAULT = { mesh: 'torus knot (default)', envmap: 'studio (default)' };

/** A menu of the files of `kind` (the default first), an Upload… button, and a status line for a refused upload. */
function scenePicker(kind, what, get, set) {
  const sel = el('select', { 'aria-label': what });
  const input = el('input', { type: 'file', hidden: true, accept: SCENE_EXT[kind].join(','), 'aria-label': `upload ${what}`, 'data-upload': kind });
  const up = el('button', { type: 'button', title: kind === 'mesh' ? 'upload an OBJ mesh' : 'upload an environment map (latitude-longitude EXR, Radiance HDR or PNG)' }, 'Upload…');
  const status = el('p', { class: 'error', hidden: true, 'data-status': kind });
  const fill = () => {
    const fs = FILES.filter((f) => SCENE_EXT[kind].some((e) => f.name.toLowerCase().endsWith(e)));
    sel.replaceChildren(el('option', { value: '' }, SCENE_DEFAULT[kind]), ...fs.map((f) => el('option', { value: f.ref }, f.name + (f.ref.startsWith('upload:') ? ' (uploaded)' : ''))));
    sel.value = get() || '';
  };
  sel.addEventListener('change', () => { status.hidden = true; set(sel.value || null); });
  up.addEventListener('click', () => input.click());
  input.addEventListener('change', async () => {
    const f = input.files[0];
    if (!f) return;
    up.textContent = 'uploading…'; up.disabled = true;
    try {
      const ref = await uploadFile(f, null, null, kind);
      status.hidden = true;
      set(ref);
      panels.sphere.sync(); panels.object.sync();  // every menu lists the new file
    } catch (e) { status.hidden = false; status.textContent = e.message; }  // the default stays
    up.textContent = 'Upload…'; up.disabled = false; input.value = '';
  });
  return { root: el('span', { class: 'pick' }, `${what} `, sel, ' ', up, input), status, sync: fill };
}

function buildTools() {
  // sphere: light mode and exposure
  const mode = el('select', { 'aria-label': 'sphere lighting' }, el('option', { value: 'point' }, 'point light'), el('option', { value: 'env' }, 'environment'));
  mode.addEventListener('change', () => { state.sphere.mode = mode.value; panels.sphere.sync(); changed(); });
  const expo = el('input', { type: 'range', min: -4, max: 4, step: 0.25, 'aria-label': 'exposure' });
  expo.addEventListener('input', () => { state.sphere.exposure = 2 ** +expo.value; drawSpheres(); writeHash(); });
  const envPick = scenePicker('envmap', 'environment map', () => state.envmap, (ref) => { state.envmap = ref; changed(); });
  panels.sphere.tools.append(el('label', {}, 'lighting ', mode), envPick.root, el('label', {}, 'exposure ', expo), envPick.status);
  panels.sphere.sync = () => { mode.value = state.sphere.mode; expo.value = Math.log2(state.sphere.exposure); envPick.sync(); envPick.root.hidden = state.sphere.mode !== 'env'; };
  // lit object: mesh, lighting, environment, exposure
  const meshPick = scenePicker('mesh', 'mesh', () => state.object.mesh, (ref) => { state.object.mesh = ref; changed(); });
  const omode = el('select', { 'aria-label': 'object lighting' }, el('option', { value: 'point' }, 'point light'), el('option', { value: 'env' }, 'environment'));
  omode.addEventListener('change', () => { state.object.mode = omode.value; panels.object.sync(); changed(); });
  const oenv = scenePicker('envmap', 'environment map', () => state.envmap, (ref) => { state.envmap = ref; changed(); });
  const oexpo = el('input', { type: 'range', min: -4, max: 4, step: 0.25, 'aria-label': 'object exposure' });
  oexpo.addEventListener('input', () => { state.object.exposure = 2 ** +oexpo.value; drawObject(); writeHash(); });
  panels.object.tools.append(meshPick.root, el('label', {}, 'lighting ', omode), oenv.root, el('label', {}, 'exposure ', oexpo), meshPick.status, oenv.status);
  panels.object.sync = () => { meshPick.sync(); oenv.sync(); omode.value = state.object.mode; oenv.root.hidden = state.object.mode !== 'env'; oexpo.value = Math.log2(state.object.exposure); };
  const oc = el('canvas', { width: 320, height: 240, class: 'plot object', title: 'drag to move the light' });
  panels.object.body.append(el('figure', { class: 'object-fig' }, oc, el('figcaption')));
  lightDrag(oc, discOf(oc));
  // slice: phi_d
  const pd = el('input', { type: 'range', min: 0, max: 180, step: 1, 'aria-label': 'phi_d' });
  const pdo = el('output');
  pd.addEventListener('input', () => { state.slice.phi_d = +pd.value; pdo.textContent = `${pd.value}°`; changed(false); });
  pd.addEventListener('change', () => changed());
  // the image's tone: log (3 decades) or linear with exposure and display gamma; θd of the θh line plot
  const tone = el('select', { 'aria-label': 'slice tone' }, el('option', { value: 'log' }, 'log'), el('option', { value: 'linear' }, 'linear + gamma'));
  const sx = el('input', { type: 'range', min: -6, max: 6, step: 0.25, 'aria-label': 'slice exposure' });
  const sg = el('input', { type: 'number', min: 0.2, max: 5, step: 0.1, 'aria-label': 'slice gamma', class: 'num' });
  const td = el('input', { type: 'range', min: 0, max: 89, step: 1, 'aria-label': 'theta_d' });
  const tdo = el('output');
  const redraw = () => { if (data.slice) UPDATERS.slice(gen, data.slice.map((d) => ({ m: d.mat, d }))); writeHash(); };
  tone.addEventListener('change', () => { state.slice.tone = tone.value; redraw(); });
  sx.addEventListener('input', () => { state.slice.exposure = +sx.value; redraw(); });
  sg.addEventListener('change', () => {
    const v = +sg.value;
    if (sg.value === '' || !Number.isFinite(v) || v < 0.2 || v > 5) { sg.setCustomValidity('gamma must be a number in [0.2, 5]'); sg.reportValidity(); return; }
    sg.setCustomValidity(''); state.slice.gamma = v; redraw();
  });
  td.addEventListener('input', () => { state.slice.theta_d = +td.value; tdo.textContent = `${td.value}°`; if (data.slice) drawHalfDiff(data.slice.map((d) => ({ m: d.mat, d }))); writeHash(); });
  panels.slice.tools.append(el('label', {}, 'φd ', pd, pdo), el('label', {}, 'tone ', tone), el('label', {}, 'exposure ', sx), el('label', {}, 'gamma ', sg),
    el('label', {}, 'θd of the θh plot ', td, tdo));
  panels.slice.sync = () => {
    pd.value = state.slice.phi_d; pdo.textContent = `${state.slice.phi_d}°`; tone.value = state.slice.tone; sx.value = state.slice.exposure;
    sg.value = state.slice.gamma; td.value = state.slice.theta_d; tdo.textContent = `${state.slice.theta_d}°`;
  };
  // fresnel: interface
  const src = el('select', { 'aria-label': 'interface' },
    el('option', { value: 'auto' }, 'from the edited material'),
    ...['bk7', 'water', 'diamond'].map((n) => el('option', { value: 'ior:' + n }, `dielectric: ${n} (${+INFO.materials.ior[n].toPrecision(5)})`)),
    el('option', { value: 'eta' }, 'dielectric: η of my choice'),
    ...INFO.materials.metals.map((n) => el('option', { value: 'metal:' + n }, `metal: ${n}`)));
  const eta = el('input', { type: 'number', min: 1.001, max: 4, step: 0.01, 'aria-label': 'eta' });
  const inside = el('input', { type: 'checkbox' });
  src.addEventListener('change', () => { state.fresnel.src = src.value; eta.hidden = src.value !== 'eta'; changed(); });
  eta.addEventListener('change', () => { state.fresnel.eta = +eta.value; changed(); });
  inside.addEventListener('change', () => { state.fresnel.inside = inside.checked; changed(); });
  panels.fresnel.tools.append(el('label', {}, 'interface ', src), eta, el('label', {}, inside, ' light from inside'));
  panels.fresnel.sync = () => { src.value = state.fresnel.src; eta.value = state.fresnel.eta; eta.hidden = state.fresnel.src !== 'eta'; inside.checked = state.fresnel.inside; };
  // diff: A and B
  const a = el('select', { 'aria-label': 'A' }), b = el('select', { 'aria-label': 'B' });
  const fill = () => {
    for (const [s, k] of [[a, 0], [b, 1]]) {
      s.replaceChildren(...state.mats.map((m, i) => el('option', { value: i, selected: i === state.diff[k] }, `${i + 1}: ${label(m)}`)));
    }
  };
  a.addEventListener('change', () => { state.diff[0] = +a.value; changed(); });
  b.addEventListener('change', () => { state.diff[1] = +b.value; changed(); });
  panels.diff.tools.append(el('label', {}, 'A ', a), el('label', {}, 'B ', b));
  panels.diff.sync = fill;
  // check
  panels.check.sync = () => {};
  // lobe
  const c = el('canvas', { width: 440, height: 330, class: 'plot' });
  panels.lobe.body.append(c);
  let drag = null;
  c.addEventListener('pointerdown', (e) => { drag = [e.clientX, e.clientY, state.lobe.yaw, state.lobe.pitch]; c.setPointerCapture(e.pointerId); });
  c.addEventListener('pointermove', (e) => {
    if (!drag) return;
    state.lobe.yaw = drag[2] + (e.clientX - drag[0]) * 0.5;
    state.lobe.pitch = Math.max(0, Math.min(90, drag[3] + (e.clientY - drag[1]) * 0.4));
    drawLobe();
  });
  c.addEventListener('pointerup', () => { drag = null; writeHash(); });
  c.addEventListener('wheel', (e) => { e.preventDefault(); state.lobe.zoom = Math.max(0.3, Math.min(6, state.lobe.zoom * Math.exp(-e.deltaY * 0.001))); drawLobe(); writeHash(); }, { passive: false });
}

function renderAll() {
  renderMatList(); renderEditor(); syncLight();
  for (const v of VIEWS) {
    document.getElementById(`toggle-${v.id}`).checked = !!state.views[v.id];
    panels[v.id].root.hidden = !state.views[v.id];
    panels[v.id].sync && panels[v.id].sync();
  }
  document.getElementById('opt-log').checked = state.opts.log;
  document.getElementById('opt-cos').checked = state.opts.cos;
  document.getElementById('opt-channel').value = state.opts.channel;
  document.getElementById('opt-norm').checked = !!state.opts.norm;
  changed();
}

// ---------------------------------------------------------------- updates
// One cycle at a time: an input while a cycle runs only marks it stale, and the cycle that follows
// computes the newest state (a drag is coalesced). Each material's light-dependent views come in one
// /api/state request ("preview" grids first); once the page is idle they are refined ("full" grids,
// then the rendered sphere), and a new input aborts the refinement (AbortController; the server skips
// the superseded state's remaining views by its seq). document.body.dataset.busy is "1" from an input
// until every view shows the current state, data-refining "1" while the refinement runs.
const CLIENT = Math.random().toString(36).slice(2, 12);
let running = false;
let refining = null;   // AbortController of the refinement in progress
const stateCache = new Map();  // view key -> answer (LRU)
window.gonioExplorer.timing = [];  // [ms from input to current] per cycle (benchmarks/explore_latency.py)
let inputAt = null;

function setBusy(on) { document.body.dataset.busy = on ? '1' : '0'; }
function setRefining(on) { document.body.dataset.refining = on ? '1' : '0'; }

/** Something changed: write the URL and recompute the views. */
function changed(final = true) {
  gen++;
  if (inputAt === null) inputAt = performance.now();
  window.gonioExplorer.idle = false;
  setBusy(true);
  writeHash();
  if (refining) { refining.abort(); refining = null; setRefining(false); }
  if (!running) { running = true; queueMicrotask(cycle); }
}

async function cycle() {
  for (;;) {
    const g = gen;
    await update(g, 'preview');
    if (g !== gen) continue;  // inputs came meanwhile: compute the newest state now
    running = false;
    if (inputAt !== null) { window.gonioExplorer.timing.push(performance.now() - inputAt); inputAt = null; }
    window.gonioExplorer.idle = true;
    setBusy(false);
    refine(g);
    return;
  }
}

async function refine(g) {
  const ctrl = new AbortController();
  refining = ctrl;
  setRefining(true);
  try {
    await update(g, 'full', ctrl.signal);
    if (g === gen && !ctrl.signal.aborted) {
      await Promise.all([state.views.sphere && UPDATERS.sphereRefine(g, ctrl.signal), state.views.object && UPDATERS.objectRefine(g, ctrl.signal)]);
    }
  } catch (e) { if (e.name !== 'AbortError') console.error(e); }
  if (refining === ctrl) { refining = null; setRefining(false); }
}

function legend(view, mats, extra = []) {
  const L = panels[view].legend;
  L.replaceChildren(...mats.map((m) => el('span', {}, el('i', { style: `background:${m.color}` }), label(m))), ...extra);
}

async function fetchAll(url, mats, body) {
  return Promise.all(mats.map((m) => post(url, { bsdf: m.bsdf, ...body(m) }).then((d) => ({ m, d }), (e) => ({ m, e: e.message }))));
}

function noteErrors(res) {
  let any = false;
  for (const r of res) {
    if (r.e && errors.get(r.m) !== r.e) { errors.set(r.m, r.e); any = true; }
    if (!r.e && r.d && errors.has(r.m)) { errors.delete(r.m); any = true; }
  }
  if (any) { renderMatList(); showError(); }
  return res.filter((r) => !r.e);
}

// What each view last drew: its answers (by identity) and the options it drew them with.
const drawn = {};
function unchanged(v, rs) {
  const sig = JSON.stringify([state.opts, state.slice, state.sphere.mode, state.envmap, rs.map((r) => [r.e || '', r.m.color, label(r.m)])]);
  const refs = rs.map((r) => r.d);
  const last = drawn[v];
  drawn[v] = { sig, refs };
  return !!last && last.sig === sig && last.refs.length === refs.length && last.refs.every((d, i) => d === refs[i]);
}

/** The key of one view's answer: what it depends on. */
function viewKey(m, v, q) {
  const b = JSON.stringify(m.bsdf);
  if (v === 'slice') return `${q} slice ${state.slice.phi_d} ${b}`;
  if (v === 'albedo') return `${q} albedo ${b}`;
  return `${q} ${v} ${state.theta_i} ${state.phi_i} ${b}`;
}

/** Per material, the answers of `vs` at quality q: one /api/state request for the views not cached.
 *  A material is missing from the map when its request was superseded (409) or aborted: a newer state follows. */
async function fetchStates(g, mats, vs, q, signal) {
  const out = new Map();
  const t0 = performance.now();
  await Promise.all([...new Set(mats)].map(async (m) => {
    // keys and body of this state, taken now: the dictionary (edited in place) and the light may change while
    // the answer is on its way, and an answer kept under the newer state's key would be drawn as current
    const keys = Object.fromEntries(vs.map((v) => [v, viewKey(m, v, q)]));
    const S = {};
    for (const v of vs) if (stateCache.has(keys[v])) S[v] = stateCache.get(keys[v]);
    const need = vs.filter((v) => !(v in S));
    if (need.length) {
      const body = { bsdf: m.bsdf, theta_i: state.theta_i, phi_i: state.phi_i, phi_d: state.slice.phi_d, views: need, quality: q, client: CLIENT, seq: g };
      let d;
      try {
        const r = await fetchRetry('/api/state', { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body), signal });
        if (r.status === 409) return;  // superseded: a newer cycle follows
        d = await answerOf(r);  // an abort while the body arrives rejects here: nothing is kept
      } catch (e) {
        if (e.name === 'AbortError') return;
        out.set(m, { e: e.message });
        return;
      }
      for (const v of need) {
        S[v] = d[v];
        stateCache.set(keys[v], d[v]);
        while (stateCache.size > 600) stateCache.delete(stateCache.keys().next().value);
      }
    }
    out.set(m, S);
  }));
  window.gonioExplorer.fetchMs = performance.now() - t0;
  return out;
}

async function update(g, q, signal) {
  const want = ['polar', 'lobe', 'sphere', 'albedo', 'slice'].filter((v) => state.views[v]);
  const diffMats = state.views.diff ? state.diff.map((k) => state.mats[Math.min(k, state.mats.length - 1)]) : [];
  const stateViews = [...new Set([...want, ...(diffMats.length ? ['polar', 'slice'] : [])])];
  const mats = [...new Set([...shown(), ...diffMats])];
  const jobs = [];
  if (stateViews.length) {
    jobs.push(fetchStates(g, mats, stateViews, q, signal).then((S) => {
      if (g !== gen || !S.size && mats.length) return;
      const res = (m, v) => { const x = S.get(m); return !x ? null : x.e ? { m, e: x.e } : x[v] ? { m, d: x[v] } : null; };
      noteErrors(mats.map((m) => res(m, stateViews[0])).filter(Boolean));
      const t0 = performance.now();
      for (const v of want) {
        const t1 = performance.now();
        const rs = shown().map((m) => res(m, v)).filter(Boolean);
        if (unchanged(v, rs)) continue;  // e.g. the albedo and the slice while the light moves
        try { UPDATERS[v](g, rs, q); } catch (e) { console.error(e); panels[v].readout.textContent = 'error: ' + e.message; }
        (window.gonioExplorer.drawBy ||= {})[v] = performance.now() - t1;
      }
      window.gonioExplorer.drawMs = performance.now() - t0;  // the page's own share of a cycle (benchmarks)
      if (diffMats.length) UPDATERS.diff(g, diffMats.map((m) => [res(m, 'polar'), res(m, 'slice')]));
    }));
  }
  if (q === 'preview') for (const v of ['fresnel', 'check']) if (state.views[v]) jobs.push(UPDATERS[v](g).catch((e) => { console.error(e); panels[v].readout.textContent = 'error: ' + e.message; }));
  await Promise.all(jobs);
}

const cosOf = (deg) => Math.abs(Math.cos((deg * Math.PI) / 180));
const val = (f, deg) => channel(f, state.opts.channel) * (state.opts.cos ? cosOf(deg) : 1);

/** The value that maps to a plot's full radius for each material: one shared maximum, or each its own (normalized). */
const peakOf = (vals) => vals.reduce((a, v) => (Number.isFinite(v) && v > a ? v : a), 0);

const UPDATERS = {
  polar(g, all) {
    const res = all.filter((r) => !r.e);
    data.polar = res.map(({ m, d }) => ({ label: label(m), color: m.color, ...d }));
    const full = res.some((r) => r.d.full);
    let series = res.map(({ m, d }) => ({
      id: state.mats.indexOf(m), color: m.color, angle: d.angle, val: d.f.map((f, i) => val(f, d.angle[i])),
      deltas: d.deltas.map((x) => ({ angle: x.angle, e: channel(x.energy, state.opts.channel), rad: x.radiance && channel(x.radiance, state.opts.channel), enters: x.enters })),
    }));
    if (state.opts.norm) series = series.map((se) => { const k = peakOf(se.val); return { ...se, val: k > 0 ? se.val.map((v) => v / k) : se.val, scale: k }; });
    const svg = panels.polar.body.querySelector('svg') || panels.polar.body.appendChild(document.createElementNS('http://www.w3.org/2000/svg', 'svg'));
    const plot = polarPlot(svg, series, { full, thetaI: state.theta_i, log: state.opts.log, note: `φi = ${state.phi_i}°, ${state.opts.cos ? 'f·cos θo' : 'f'}${state.opts.norm ? ' / its peak (each material its own scale)' : ' [sr⁻¹]'}` });
    legend('polar', res.map((r) => r.m), state.opts.norm ? series.map((se) => el('span', {}, `peak ${fmt(se.scale)} sr⁻¹`)) : []);
    svg.onmousemove = (e) => {
      const q = plot.pick(e);
      if (!q) return;
      const lines = [`θo = ${Math.abs(q.angle).toFixed(1)}° on the ${q.angle < 0 ? 'light' : 'mirror'} side${Math.abs(q.angle) > 90 ? ' (below: transmission)' : ''}`];
      for (const { m, d } of res) {
        const i = nearest(d.angle, q.angle);
        lines.push(`● ${label(m)}: f = ${fmt3(d.f[i])}`);
      }
      panels.polar.readout.textContent = lines.join('\n');
    };
  },

  lobe(g, all) {
    const res = all.filter((r) => !r.e);
    data.lobe = res.map(({ m, d }) => ({ label: label(m), color: m.color, ...d }));
    legend('lobe', res.map((r) => r.m));
    drawLobe();
  },

  sphereFigs() {
    const mats = shown();
    const body = panels.sphere.body;
    let box = body.querySelector('.images');
    if (!box) { box = el('div', { class: 'images' }); body.append(box); }
    const figs = mats.map((m, k) => {
      let f = box.children[k];
      if (!f) {
        const c = el('canvas', { width: 192, height: 192, title: 'drag to move the light' });
        c.style.width = '192px'; c.style.height = '192px';
        f = el('figure', { class: 'sphere-fig' }, c, el('figcaption'));
        box.append(f);
        lightDrag(c, discOf(c));
        c.addEventListener('mousemove', (e) => sphereReadout(k, e));
      }
      return f;
    });
    while (box.children.length > mats.length) box.lastChild.remove();
    return figs;
  },

  sphere(g, all) {
    const mats = shown();
    const figs = UPDATERS.sphereFigs();
    const env = state.sphere.mode === 'env';
    data.sphere = mats.map((m) => ({ label: label(m), res: 0, sum: null, passes: 0, mat: m }));
    legend('sphere', []);
    mats.forEach((m, k) => {
      const r = all.find((x) => x.m === m);
      const cap = figs[k].querySelector('figcaption'), c = figs[k].querySelector('canvas');
      if (!r || r.e) {
        // a material that fails: no stale picture of another one, and why
        c.getContext('2d').clearRect(0, 0, c.width, c.height);
        cap.replaceChildren(el('span', { style: `color:${m.color}` }, '● '), label(m), el('br'), el('span', { class: 'error' }, r ? r.e : 'no answer'));
        return;
      }
      cap.replaceChildren(el('span', { style: `color:${m.color}` }, '● '), label(m));
      if (env) return;  // the environment sphere comes from the refinement's passes
      const S = data.sphere[k];
      S.sum = b64f32(r.d.rgb); S.res = r.d.res; S.passes = 1;
      drawSphere(c, S);
    });
    panels.sphere.readout.textContent = env ? 'environment: refining…' : 'point light · BSDF evaluation per pixel';
  },

  async sphereRefine(g, signal) {
    const mats = shown();
    const figs = UPDATERS.sphereFigs();
    const env = state.sphere.mode === 'env';
    // point light: the "full" state's 192-pixel image is final (exact per-pixel evaluation, no noise);
    // gonio.render's antialiased image is not waited for: a render cannot be stopped once started
    if (!env) return;
    const plan = Array.from({ length: 16 }, (_, i) => ({ res: 128, spp: 4, seed: i, acc: true }));
    await Promise.all(mats.map(async (m, k) => {
      if (errors.has(m)) return;
      for (const step of plan) {
        if (g !== gen || signal.aborted) return;
        let d;
        try {
          d = await post('/api/sphere', { bsdf: m.bsdf, theta_i: env ? 0 : state.theta_i, phi_i: env ? 0 : state.phi_i, mode: state.sphere.mode, res: step.res, spp: step.spp, seed: step.seed, envmap: state.envmap }, signal);
        } catch (e) {
          if (e.name === 'AbortError') return;
          if (state.envmap) { const st = panels.sphere.tools.querySelector('[data-status=envmap]'); st.hidden = false; st.textContent = e.message; }
          else noteErrors([{ m, e: e.message }]);
          return;
        }
        if (g !== gen || signal.aborted) return;
        const img = b64f32(d.rgb);
        const S = data.sphere[k];
        if (!S) return;
        if (step.acc && S.sum && S.res === d.res) { for (let i = 0; i < img.length; i++) S.sum[i] += img[i]; S.passes++; }
        else { S.sum = img; S.passes = 1; S.res = d.res; }
        drawSphere(figs[k].querySelector('canvas'), S);
        panels.sphere.readout.textContent = (env ? `environment${state.envmap ? ' ' + fileName(state.envmap) : ' (studio)'}: ${S.passes * 4} samples per pixel` : 'point light') + (d.engine ? ` · ${d.engine}` : '');
      }
    }));
  },

  async objectRefine(g, signal) {
    const m = edited();
    const cap = panels.object.body.querySelector('figcaption');
    const mode = state.object.mode;
    // what the picture depends on: an unchanged one that is complete is not rendered again
    const key = JSON.stringify([m.bsdf, mode, state.object.mesh, mode === 'env' ? state.envmap : [state.theta_i, state.phi_i]]);
    if (data.object && data.object.key === key && data.object.passes === OBJECT_PLAN.length) return;
    const O = data.object = { key, label: label(m), color: m.color, mode, w: 0, h: 0, sum: null, n: 0, passes: 0, spp: 0, engine: '' };
    if (errors.has(m)) { cap.replaceChildren(el('span', { class: 'error' }, `${label(m)}: ${errors.get(m)}`)); drawObject(); return; }
    for (const [i, step] of OBJECT_PLAN.entries()) {
      if (g !== gen || signal.aborted) return;
      let d;
      try {
        d = await send('/api/object', { bsdf: m.bsdf, theta_i: state.theta_i, phi_i: state.phi_i, mode, mesh: state.object.mesh, envmap: state.envmap,
          width: step.w, height: step.h, spp: step.spp, seed: i, client: CLIENT, seq: g }, signal);
      } catch (e) {
        if (e.name === 'AbortError' || e.status === 409) return;  // a newer state follows
        O.error = e.message;
        cap.replaceChildren(el('span', { style: `color:${m.color}` }, '● '), label(m), el('br'), el('span', { class: 'error' }, e.message));
        return;
      }
      if (g !== gen || signal.aborted || data.object !== O) return;
      const img = b64f32(d.rgb);
      // passes of one size are averaged (n of them); the coarse first image is replaced, not averaged in
      if (O.sum && O.w === d.width && O.h === d.height) { for (let k = 0; k < img.length; k++) O.sum[k] += img[k]; O.n++; O.spp += d.spp; }
      else { O.sum = img; O.w = d.width; O.h = d.height; O.n = 1; O.spp = d.spp; }
      O.passes = i + 1; O.engine = d.engine;
      drawObject();
      const mesh = state.object.mesh ? fileName(state.object.mesh) : 'torus knot';
      const light = mode === 'env' ? `environment ${state.envmap ? fileName(state.envmap) : 'studio'}` : `point light θi ${state.theta_i}°, φi ${state.phi_i}°`;
      cap.replaceChildren(el('span', { style: `color:${m.color}` }, '● '), `${label(m)} · ${mesh} · ${light} · ${O.spp} spp`);
    }
  },

  albedo(g, all) {
    const res = all.filter((r) => !r.e);
    data.albedo = res.map(({ m, d }) => ({ label: label(m), color: m.color, ...d }));
    const series = [];
    for (const { m, d } of res) {
      series.push({ id: state.mats.indexOf(m), color: m.color, x: d.theta, y: d.total.map((v) => channel(v, state.opts.channel)) });
      if (d.transmission.some((v) => channel(v, 'lum') > 1e-4)) {
        series.push({ color: m.color, dash: '5 4', x: d.theta, y: d.transmission.map((v) => channel(v, state.opts.channel)) });
        series.push({ color: m.color, dash: '1 3', x: d.theta, y: d.reflection.map((v) => channel(v, state.opts.channel)) });
      }
    }
    const svg = svgIn('albedo');
    const plot = lineChart(svg, series, { xlabel: 'angle θ of the arriving light from the normal', ylabel: 'share of the energy', ymax: Math.max(1, ...series.flatMap((x) => x.y.filter(Number.isFinite))) });
    legend('albedo', res.map((r) => r.m), [el('span', {}, '— total  - - transmitted  ··· reflected (when it transmits)')]);
    svg.onmousemove = (e) => {
      const q = plot.pick(e); if (!q) return;
      panels.albedo.readout.textContent = [`θ = ${q.x.toFixed(1)}°`, ...res.map(({ m, d }) => { const i = nearest(d.theta, q.x); return `● ${label(m)}: total ${fmt3(d.total[i])}${d.err ? ` ± ${fmt(d.err[i], 2)}` : ''}, transmitted ${fmt3(d.transmission[i])}`; })].join('\n');
    };
  },

  slice(g, all) {
    const res = all.filter((r) => !r.e);
    data.slice = res.map(({ m, d }) => ({ label: label(m), color: m.color, mat: m, ...d }));
    const ex = state.slice.exposure, gam = state.slice.gamma;
    // each image on its own scale: its 99th percentile is white before exposure (one sharp peak would hide the rest)
    const tops = res.map(({ d }) => {
      const l = d.f.flat().map((v) => channel(v, 'lum')).filter((x) => Number.isFinite(x) && x > 0).sort((p, q) => p - q);
      return l.length ? l[Math.min(l.length - 1, Math.floor(0.99 * l.length))] : 1;
    });
    const box = imagesBox('slice', res.length);
    res.forEach(({ m, d }, k) => {
      const fig = box.children[k], c = fig.querySelector('canvas');
      const n = d.f.length;
      imageToCanvas(c, n, n, (x, y) => d.f[x][y], state.slice.tone === 'log' ? toneRGB((tops[k] > 0 ? 1 / tops[k] : 1) * 2 ** ex, true) : gammaTone((tops[k] > 0 ? 1 / tops[k] : 1) * 2 ** ex, gam));
      c.title = state.slice.tone === 'log' ? `white: ${fmt(tops[k] / 2 ** ex)} sr⁻¹ and above; black: 1000 times less` : `white: ${fmt(tops[k] / 2 ** ex)} sr⁻¹; display gamma ${gam}`;
      fig.querySelector('figcaption').replaceChildren(el('span', { style: `color:${m.color}` }, '● '), label(m));
      c.onmousemove = (e) => {
        const r = c.getBoundingClientRect(), x = Math.floor(((e.clientX - r.left) / r.width) * n), y = Math.floor(((e.clientY - r.top) / r.height) * n);
        if (x < 0 || y < 0 || x >= n || y >= n) return;
        panels.slice.readout.textContent = `θh = ${d.theta_h[x].toFixed(1)}°, θd = ${d.theta_d[y].toFixed(1)}°, φd = ${state.slice.phi_d}°\n● ${label(m)}: f = ${fmt3(d.f[x][y])}`;
      };
    });
    legend('slice', [], [el('span', {}, state.slice.tone === 'log'
      ? `θh → across 0–90°, θd ↓ down 0–90°; brightness: log, each image from its 99th percentile × 2^${ex} (white) down 3 decades (black); grey checks: below the horizon`
      : `θh → across 0–90°, θd ↓ down 0–90°; brightness: linear × 2^${ex} of each image's 99th percentile, display gamma ${gam}; grey checks: below the horizon`)]);
    drawHalfDiff(res);
  },

  async fresnel(g) {
    const f = state.fresnel;
    let body;
    if (f.src === 'auto') body = { bsdf: edited().bsdf };
    else if (f.src === 'eta') body = { interface: { kind: 'dielectric', eta: f.eta } };
    else if (f.src.startsWith('ior:')) body = { interface: { kind: 'dielectric', eta: f.src.slice(4) } };
    else body = { interface: { kind: 'conductor', material: f.src.slice(6) } };
    let d;
    try { d = await post('/api/fresnel', { ...body, inside: f.inside, n: 181 }); } catch (e) { d = { available: false, message: e.message }; }
    if (!d.available && f.src === 'auto') {
      // the material has no interface of its own: show glass, and say so
      const why = d.message;
      try { d = { ...(await post("/api/fresnel", { interface: { kind: "dielectric", eta: "bk7" }, inside: f.inside, n: 181 })), why: `${why}: showing glass (bk7) instead` }; } catch (e) { d = { available: false, message: why }; }
    }
    if (g !== gen) return;
    if (data.fresnel === d && !d.why) return;  // the same (cached) answer is on screen
    data.fresnel = d;
    const svg = svgIn('fresnel');
    if (!d.available) {
      svg.replaceChildren(); svg.setAttribute('viewBox', '0 0 440 60');
      panels.fresnel.legend.replaceChildren(el('span', { class: 'note' }, `${d.message}.`));
      panels.fresnel.readout.textContent = '';
      return;
    }
    const COLORS = { 'Rs (s-polarized)': '#d1495b', 'Rp (p-polarized)': '#2e6fd8', 'R (unpolarized)': '#222', 'R red': '#d62728', 'R green': '#2ca02c', 'R blue': '#1f77b4' };
    const series = Object.entries(d.curves).map(([k, y]) => ({ color: COLORS[k] || '#444', x: d.theta, y, dash: k.startsWith('R (') ? null : null }));
    const plot = lineChart(svg, series, { xlabel: 'angle of incidence θ', ylabel: 'reflectance', ymax: 1, marks: d.marks.map((m) => ({ x: m.theta, label: m.label })) });
    const it = d.interface;
    panels.fresnel.legend.replaceChildren(...Object.keys(d.curves).map((k) => el('span', {}, el('i', { style: `background:${COLORS[k]}` }), k)),
      ...(d.why ? [el('span', { class: 'doc' }, d.why)] : []),
      el('span', {}, it.kind === 'dielectric' ? `η = ${fmt(it.eta)} ${it.inside ? '(light from inside)' : ''}, F(0) = ${fmt(d.f0)}` : `${it.name || 'conductor'}: F(0) = ${fmt3(d.f0)}`));
    svg.onmousemove = (e) => {
      const q = plot.pick(e); if (!q) return;
      const i = nearest(d.theta, q.x);
      panels.fresnel.readout.textContent = `θ = ${d.theta[i].toFixed(1)}°  ` + Object.entries(d.curves).map(([k, y]) => `${k}: ${fmt(y[i])}`).join('  ');
    };
  },

  diff(g, pairs) {
    const [ia, ib] = state.diff.map((k) => Math.min(k, state.mats.length - 1));
    const A = state.mats[ia], B = state.mats[ib];
    const bad = pairs.flat().filter((r) => !r || r.e);
    if (bad.length) {
      const why = bad.filter(Boolean).map((r) => `${label(r.m)}: ${r.e}`);
      panels.diff.readout.textContent = why.length ? `cannot compare: ${why.join('; ')}` : 'waiting for both materials';
      return;
    }
    const [[pa, sa], [pb, sb]] = pairs.map(([p, s]) => [p.d, s.d]);
    const full = pa.full || pb.full;
    // same angle grid only when both are full or both half
    const grid = full ? (pa.full ? pa : pb).angle : pa.angle;
    const at = (d, a) => { const i = nearest(d.angle, a); return Math.abs(d.angle[i] - a) < 1.1 ? val(d.f[i], a) : 0; };
    const dA = grid.map((a) => at(pa, a)), dB = grid.map((a) => at(pb, a));
    const dd = grid.map((a, i) => dA[i] - dB[i]);
    let se = 0, sw = 0;
    grid.forEach((a, i) => { const w = 1; se += w * (dd[i] * cosOf(a)) ** 2; sw += w; });
    const rms = Math.sqrt(se / sw);
    data.diff = { angle: grid, a: dA, b: dB, diff: dd, rms, labels: [label(A), label(B)] };
    const lo = Math.min(0, ...dd, ...dA, ...dB), hi = Math.max(...dd, ...dA, ...dB, 1e-6);
    const svg = svgIn('diff');
    const x0 = full ? 180 : 90;
    const plot = lineChart(svg, [
      { color: A.color, x: grid, y: dA, dash: '4 3' },
      { color: B.color, x: grid, y: dB, dash: '1 3' },
      { color: '#111', x: grid, y: dd },
    ], { xlabel: `θo in the plane of incidence (mirror at +${state.theta_i}°, light at −${state.theta_i}°)`, ylabel: 'f  and  A − B', xmin: -x0, xmax: x0, ymin: niceFloor(lo), ymax: hi * 1.05 });
    // slice difference image
    const box = imagesBox('diff', 1);
    const fa = sa.f, fb = sb.f, n = fa.length;
    const D = fa.map((row, x) => row.map((v, y) => channel(v, state.opts.channel) - channel(fb[x][y], state.opts.channel)));
    // colour scale: the 98th percentile of |A − B|, so that one sharp peak does not wash out the rest
    const mags = D.flat().filter(Number.isFinite).map(Math.abs).sort((p, q) => p - q);
    const mx = mags.length ? mags[Math.min(mags.length - 1, Math.floor(0.98 * mags.length))] || mags[mags.length - 1] : 0;
    const c = box.children[0].querySelector('canvas');
    imageToCanvas(c, n, n, (x, y) => (Number.isFinite(D[x][y]) ? [D[x][y]] : null), diverging(mx > 0 ? 1 / mx : 1));
    box.children[0].querySelector('figcaption').textContent = `(θh, θd) slice: A − B, full colour at ±${fmt(mx)} sr⁻¹`;
    panels.diff.legend.replaceChildren(el('span', {}, el('i', { style: `background:${A.color}` }), `A (dashed): ${label(A)}`), el('span', {}, el('i', { style: `background:${B.color}` }), `B (dotted): ${label(B)}`), el('span', {}, el('i', { style: 'background:#111' }), 'A − B'), el('span', {}, `RMS of (A − B)·cos θo in the plane: ${fmt(rms)} sr⁻¹`));
    panels.diff.readout.textContent = '';
    svg.onmousemove = (e) => {
      const q = plot.pick(e); if (!q) return;
      const i = nearest(grid, q.x);
      panels.diff.readout.textContent = `θo = ${grid[i].toFixed(1)}°  A = ${fmt(dA[i])}  B = ${fmt(dB[i])}  A − B = ${fmt(dd[i])}`;
    };
    c.onmousemove = (e) => {
      const r = c.getBoundingClientRect(), x = Math.floor(((e.clientX - r.left) / r.width) * n), y = Math.floor(((e.clientY - r.top) / r.height) * n);
      if (x >= 0 && y >= 0 && x < n && y < n) panels.diff.readout.textContent = `θh = ${sa.theta_h[x].toFixed(1)}°, θd = ${sa.theta_d[y].toFixed(1)}°: A − B = ${fmt(D[x][y])}`;
    };
  },

  async check(g) {
    const m = edited();
    const req = { bsdf: m.bsdf };
    if (!cached('/api/check', req) && !checkNow) {
      const go = el('button', {}, `Run the checks on ${label(m)}`);
      go.addEventListener('click', () => { checkNow = true; changed(); });
      panels.check.body.replaceChildren(el('p', {}, go, el('span', { class: 'doc' }, '  (several seconds: χ² sampling tests with 250,000 samples per direction)')));
      return;
    }
    checkNow = false;
    panels.check.body.replaceChildren(el('p', {}, `checking ${label(m)}… (several seconds)`));
    let d;
    try { d = await post('/api/check', req); } catch (e) { d = { available: false, message: e.message }; }
    if (g !== gen) return;
    data.check = d;
    if (!d.available) { panels.check.body.replaceChildren(el('p', { class: 'note' }, d.message)); return; }
    const t = el('table', { class: 'check' }, el('tr', {}, el('th', {}, 'check'), el('th', {}, 'verdict'), el('th', {}, 'figure'), el('th', {}, 'details')));
    for (const r of d.rows) {
      const v = r.verdict.toLowerCase();
      t.append(el('tr', {}, el('td', { title: r.name }, r.title || r.name), el('td', { class: v === 'pass' ? 'pass' : v === 'fail' ? 'fail' : '' }, r.verdict), el('td', {}, r.figure), el('td', {}, r.details)));
    }
    panels.check.body.replaceChildren(el('p', {}, el('span', { style: `color:${m.color}` }, '● '), label(m)), t);
  },
};

function niceFloor(x) { return x >= 0 ? 0 : -Math.pow(10, Math.ceil(Math.log10(-x))) * (Math.ceil(-x / Math.pow(10, Math.ceil(Math.log10(-x))) * 10) / 10); }

function nearest(arr, x) {
  let best = 0, bd = Infinity;
  for (let i = 0; i < arr.length; i++) { const d = Math.abs(arr[i] - x); if (d < bd) { bd = d; best = i; } }
  return best;
}

function svgIn(view) {
  return panels[view].body.querySelector('svg') || panels[view].body.appendChild(document.createElementNS('http://www.w3.org/2000/svg', 'svg'));
}

function imagesBox(view, k) {
  const body = panels[view].body;
  let box = body.querySelector('.images');
  if (!box) { box = el('div', { class: 'images' }); body.append(box); }
  while (box.children.length < k) {
    const c = el('canvas', { width: 64, height: 64 });
    c.style.width = '176px'; c.style.height = '176px';
    box.append(el('figure', {}, c, el('figcaption')));
  }
  while (box.children.length > k) box.lastChild.remove();
  return box;
}

/** θh and θd line plots (BRDF Explorer's): f against θh at the chosen θd, and against θd at θh = 0, from the slice. */
function drawHalfDiff(res) {
  let box = panels.slice.body.querySelector('.hd-plots');
  if (!box) {
    box = el('div', { class: 'hd-plots' });
    box.append(document.createElementNS('http://www.w3.org/2000/svg', 'svg'), document.createElementNS('http://www.w3.org/2000/svg', 'svg'));
    panels.slice.body.append(box);
  }
  const [sh, sd] = box.children;
  if (!res.length) { sh.replaceChildren(); sd.replaceChildren(); return; }
  const td = state.slice.theta_d;
  const curves = res.map(({ m, d }) => {
    const j = nearest(d.theta_d, td);
    return { m, d, j, h: d.f.map((row) => channel(row[j], state.opts.channel)), dd: d.f[0].map((v) => channel(v, state.opts.channel)) };
  });
  const fit = (ys) => (state.opts.log ? ys.map((v) => (v > 0 ? Math.log10(v) : NaN)) : ys);
  const yl = state.opts.log ? 'log₁₀ f' : 'f [sr⁻¹]';
  const lo = (arr) => { if (!state.opts.log) return 0; const v = Math.min(...arr.flat().filter(Number.isFinite)); return Number.isFinite(v) ? Math.floor(v) : 0; };
  const hs = curves.map((c) => fit(c.h)), ds = curves.map((c) => fit(c.dd));
  lineChart(sh, curves.map((c, k) => ({ color: c.m.color, x: c.d.theta_h, y: hs[k] })), { xlabel: `θh at θd = ${curves[0].d.theta_d[curves[0].j].toFixed(1)}°, φd = ${state.slice.phi_d}°`, ylabel: yl, ymin: lo(hs) });
  lineChart(sd, curves.map((c, k) => ({ color: c.m.color, x: c.d.theta_d, y: ds[k] })), { xlabel: `θd at θh = ${curves[0].d.theta_h[0].toFixed(1)}° (Fresnel and shadowing)`, ylabel: yl, ymin: lo(ds) });
  data.halfdiff = curves.map((c) => ({ label: label(c.m), theta_d: c.d.theta_d[c.j], theta_h: c.d.theta_h, f_of_theta_h: c.h, theta_d_axis: c.d.theta_d, f_of_theta_d: c.dd }));
}

function drawLobe() {
  const c = panels.lobe.body.querySelector('canvas');
  const L = data.lobe || [];
  let meshes = L.map((d) => ({ color: d.color, theta: d.theta, phi: d.phi, val: d.f.map((row, i) => row.map((f) => val(f, d.theta[i]))), deltas: (d.deltas || []).map((x) => ({ wi: x.wi, e: channel(x.energy, state.opts.channel), enters: x.enters })) }));
  if (state.opts.norm) meshes = meshes.map((me) => { const k = peakOf(me.val.flat()); return { ...me, val: k > 0 ? me.val.map((row) => row.map((v) => v / k)) : me.val }; });
  const plot = lobe3d(c, meshes, state.lobe, { thetaI: state.theta_i, phiI: state.phi_i, log: state.opts.log, full: L.some((d) => d.full) });
  c.onmousemove = (e) => {
    if (e.buttons) return;
    const q = plot.pick(e);
    if (!q) return;
    const d = L[meshes.indexOf(q.mesh)];
    panels.lobe.readout.textContent = `● ${d.label}\nviewer θo = ${d.theta[q.i].toFixed(1)}°, φo = ${d.phi[q.j].toFixed(1)}°: f = ${fmt3(d.f[q.i][q.j])}`;
  };
}

function drawSphere(c, S) {
  if (!S.sum) return;
  const n = S.res, k = state.sphere.exposure / S.passes;
  const off = document.createElement('canvas');
  imageToCanvas(off, n, n, (x, y) => { const o = 3 * (y * n + x); return Number.isFinite(S.sum[o]) ? [S.sum[o] * k, S.sum[o + 1] * k, S.sum[o + 2] * k] : null; },
    (v) => v.map((x) => Math.round(255 * toSRGB(Math.min(1, Math.max(0, x))))));
  const g = c.getContext('2d');
  g.imageSmoothingEnabled = true;
  g.drawImage(off, 0, 0, c.width, c.height);
}

function drawSpheres() {
  const box = panels.sphere.body.querySelector('.images');
  if (!box || !data.sphere) return;
  data.sphere.forEach((S, k) => box.children[k] && drawSphere(box.children[k].querySelector('canvas'), S));
}

// The lit object's passes: a coarse first image, then passes accumulated at the full size.
const OBJECT_PLAN = [{ w: 80, h: 60, spp: 1 }, ...Array.from({ length: 12 }, () => ({ w: 240, h: 180, spp: 2 }))];

function drawObject() {
  const c = panels.object.body.querySelector('canvas'), O = data.object;
  const g = c.getContext('2d');
  if (!O || !O.sum) { g.clearRect(0, 0, c.width, c.height); return; }
  const k = state.object.exposure / O.n;
  const off = document.createElement('canvas');
  imageToCanvas(off, O.w, O.h, (x, y) => { const o = 3 * (y * O.w + x); return [O.sum[o] * k, O.sum[o + 1] * k, O.sum[o + 2] * k]; },
    (v) => v.map((x) => Math.round(255 * toSRGB(Math.min(1, Math.max(0, x))))));
  g.imageSmoothingEnabled = true;
  g.drawImage(off, 0, 0, c.width, c.height);
}

function sphereReadout(k, e) {
  const S = data.sphere && data.sphere[k];
  if (!S || !S.sum) return;
  const c = e.target, r = c.getBoundingClientRect();
  const x = Math.floor(((e.clientX - r.left) / r.width) * S.res), y = Math.floor(((e.clientY - r.top) / r.height) * S.res);
  if (x < 0 || y < 0 || x >= S.res || y >= S.res) return;
  const o = 3 * (y * S.res + x);
  const px = ((x + 0.5) / S.res) * 2 - 1, py = 1 - ((y + 0.5) / S.res) * 2;
  if (!Number.isFinite(S.sum[o])) { panels.sphere.readout.textContent = ''; return; }
  const nz = Math.sqrt(Math.max(0, 1 - px * px - py * py));
  panels.sphere.readout.textContent = `● ${S.label}\nnormal (${px.toFixed(2)}, ${py.toFixed(2)}, ${nz.toFixed(2)}), view angle ${((Math.acos(nz) * 180) / Math.PI).toFixed(1)}°: radiance ${fmt3([0, 1, 2].map((i) => S.sum[o + i] / S.passes))}`;
}

// ---------------------------------------------------------------- export
/** The legend of a view as [{color, text}] (what its PNG carries below the plot). */
function legendItems(view) {
  return [...panels[view].legend.children].map((sp) => {
    const i = sp.querySelector('i');
    return { color: i ? i.style.background : null, text: sp.textContent.trim() };
  }).filter((x) => x.text);
}

async function exportPng(view) {
  const p = panels[view];
  const svg = p.body.querySelector(':scope > svg');
  const leg = legendItems(view);
  let blob;
  if (svg && svg.childNodes.length) blob = await svgToPng(svg, leg);
  else {
    const cs = [...p.body.querySelectorAll('canvas')];
    if (!cs.length) { toast('nothing to export yet'); return; }
    blob = await canvasesToPng(cs, cs.map((c) => { const f = c.closest('figure'); return f ? f.querySelector('figcaption').textContent : ''; }), leg);
  }
  window.gonioExplorer.lastExport = { view, size: blob.size };
  download(`gonio-${view}.png`, blob);
}

function exportCsv(view) {
  const d = data[view];
  if (!d) { toast('nothing to export yet'); return; }
  const rows = [];
  const rgb = (v) => (v ? v : [null, null, null]);
  if (view === 'polar') {
    rows.push(['material', 'theta_i_deg', 'phi_i_deg', 'theta_o_deg', 'f_r', 'f_g', 'f_b']);
    for (const m of d) m.angle.forEach((a, i) => rows.push([m.label, state.theta_i, state.phi_i, a, ...rgb(m.f[i])]));
  } else if (view === 'lobe') {
    rows.push(['material', 'theta_i_deg', 'phi_i_deg', 'theta_o_deg', 'phi_o_deg', 'f_r', 'f_g', 'f_b']);
    for (const m of d) m.theta.forEach((t, i) => m.phi.forEach((p, j) => rows.push([m.label, state.theta_i, state.phi_i, t, p, ...rgb(m.f[i][j])])));
  } else if (view === 'albedo') {
    rows.push(['material', 'theta_deg', 'total_r', 'total_g', 'total_b', 'transmitted_r', 'transmitted_g', 'transmitted_b']);
    for (const m of d) m.theta.forEach((t, i) => rows.push([m.label, t, ...m.total[i], ...m.transmission[i]]));
  } else if (view === 'slice') {
    rows.push(['material', 'phi_d_deg', 'theta_h_deg', 'theta_d_deg', 'f_r', 'f_g', 'f_b']);
    for (const m of d) m.theta_h.forEach((h, x) => m.theta_d.forEach((t, y) => rows.push([m.label, state.slice.phi_d, h, t, ...rgb(m.f[x][y])])));
  } else if (view === 'fresnel') {
    const keys = Object.keys(d.curves || {});
    rows.push(['theta_deg', ...keys]);
    (d.theta || []).forEach((t, i) => rows.push([t, ...keys.map((k) => d.curves[k][i])]));
  } else if (view === 'diff') {
    rows.push(['theta_o_deg', `A: ${d.labels[0]}`, `B: ${d.labels[1]}`, 'A_minus_B']);
    d.angle.forEach((a, i) => rows.push([a, d.a[i], d.b[i], d.diff[i]]));
  } else if (view === 'sphere') {
    rows.push(['material', 'x', 'y', 'r', 'g', 'b']);
    for (const S of d) if (S.sum) for (let y = 0; y < S.res; y++) for (let x = 0; x < S.res; x++) { const o = 3 * (y * S.res + x); if (Number.isFinite(S.sum[o])) rows.push([S.label, x, y, S.sum[o] / S.passes, S.sum[o + 1] / S.passes, S.sum[o + 2] / S.passes]); }
  } else if (view === 'object') {
    rows.push(['material', 'x', 'y', 'r', 'g', 'b']);
    if (d.sum) for (let y = 0; y < d.h; y++) for (let x = 0; x < d.w; x++) { const o = 3 * (y * d.w + x); rows.push([d.label, x, y, d.sum[o] / d.n, d.sum[o + 1] / d.n, d.sum[o + 2] / d.n]); }
  } else if (view === 'check') {
    rows.push(['check', 'verdict', 'figure', 'details']);
    for (const r of d.rows || []) rows.push([r.name, r.verdict, r.figure, r.details]);
  }
  download(`gonio-${view}.csv`, csvBlob(rows));
}

// ---------------------------------------------------------------- fits
/** Add a material (a loaded or fitted dictionary) and compare it with material `against` in Difference. */
function addMaterial(bsdf, against) {
  const used = new Set(state.mats.map((m) => m.color));
  state.mats.push({ bsdf, color: PALETTE.find((c) => !used.has(c)) || PALETTE[state.mats.length % PALETTE.length], visible: true, solo: false });
  state.sel = state.mats.length - 1;
  if (against !== undefined) { state.diff = [against, state.sel]; state.views.diff = true; }
  renderAll();
}

function buildFit() {
  const status = document.getElementById('fit-status'), file = document.getElementById('fit-file'), model = document.getElementById('fit-model');
  const fitModels = ['roughconductor', 'principled', 'cook_torrance', 'ward', 'blinn_phong', 'phong', 'ashikhmin_shirley', 'diffuse'].filter((n) => modelByName(n));
  model.replaceChildren(...fitModels.map((n) => el('option', { value: n }, n)));
  document.getElementById('open-fit').addEventListener('click', () => file.click());
  file.addEventListener('change', async () => {
    const f = file.files[0];
    if (!f) return;
    try {
      const d = await post('/api/fit-json', { data: JSON.parse(await f.text()), name: f.name });
      status.textContent = `opened ${f.name}: ${d.model}`;
      addMaterial(d.bsdf);
    } catch (e) { status.textContent = `${f.name}: ${e.message}`; status.classList.add('error'); }
    file.value = '';
  });
  document.getElementById('run-fit').addEventListener('click', async () => {
    const src = state.sel, m = edited();
    status.classList.remove('error');
    status.textContent = `fitting ${model.value} to ${label(m)}… (tens of seconds)`;
    try {
      const d = await post('/api/fit', { bsdf: m.bsdf, model: model.value });
      window.gonioExplorer.lastFit = d;
      status.textContent = `fit: ${d.model}, validation RMS ${fmt(d.validation_rms)} ± ${fmt(d.validation_stderr, 2)} (${fmt(d.seconds, 3)} s)` + (d.warnings.length ? `; ${d.warnings.join('; ')}` : '');
      addMaterial(d.bsdf, src);
    } catch (e) { status.textContent = `the fit failed: ${e.message}`; status.classList.add('error'); }
  });
}

// ---------------------------------------------------------------- start
async function refreshFiles() {
  const f = await getJSON('/api/files');
  FILES = [...f.files, ...f.uploads];
  return f;
}

/** Upload a file: for a model's file parameter (kind 'bsdf'), or a mesh or envmap of the rendered views. */
async function uploadFile(file, model, param, kind = 'bsdf') {
  const q = new URLSearchParams({ name: file.name, kind, ...(kind === 'bsdf' ? { model, param } : {}) });
  const j = await answerOf(await fetchRetry(`/api/upload?${q}`, { method: 'POST', body: file, headers: { 'Content-Type': 'application/octet-stream' } }));
  await refreshFiles();
  return j.ref;
}

async function main() {
  INFO = await getJSON('/api/models');
  await refreshFiles();
  setContext({ models: INFO.models, materials: INFO.materials, files: () => FILES, upload: uploadFile,
    refuse: (why) => { const e = document.getElementById('mat-error'); e.hidden = false; e.textContent = `refused: ${why}`; } });
  state = readHash() || defaultState();
  buildPanels();
  document.getElementById('model-select').addEventListener('change', (e) => {
    edited().bsdf = freshDict(e.target.value);
    errors.delete(edited());
    renderAll();
  });
  buildFit();
  document.getElementById('add-mat').addEventListener('click', () => {
    const src = edited();
    const used = new Set(state.mats.map((m) => m.color));
    state.mats.push({ bsdf: JSON.parse(JSON.stringify(src.bsdf)), color: PALETTE.find((c) => !used.has(c)) || PALETTE[state.mats.length % PALETTE.length], visible: true, solo: false });
    state.sel = state.mats.length - 1;
    state.diff = [Math.max(0, state.sel - 1), state.sel];
    renderAll();
  });
  const t = document.getElementById('theta-i'), p = document.getElementById('phi-i');
  t.addEventListener('input', () => { state.theta_i = +t.value; syncLight(); changed(false); });
  p.addEventListener('input', () => { state.phi_i = +p.value; syncLight(); changed(false); });
  lightDrag(document.getElementById('light-pad'), discOf(document.getElementById('light-pad'), 4));
  document.getElementById('opt-log').addEventListener('change', (e) => { state.opts.log = e.target.checked; changed(); });
  document.getElementById('opt-cos').addEventListener('change', (e) => { state.opts.cos = e.target.checked; changed(); });
  document.getElementById('opt-channel').addEventListener('change', (e) => { state.opts.channel = e.target.value; changed(); });
  document.getElementById('opt-norm').addEventListener('change', (e) => { state.opts.norm = e.target.checked; changed(); });
  document.getElementById('copy-dict').addEventListener('click', async () => {
    const txt = JSON.stringify(edited().bsdf, null, 1);
    window.gonioExplorer.copied = txt;
    try { await navigator.clipboard.writeText(txt); toast('dictionary copied: gonio.load(...) or Mitsuba\'s load_dict takes it'); } catch { prompt('Copy this dictionary:', txt); }
  });
  document.getElementById('share').addEventListener('click', async () => {
    writeHash();
    try { await navigator.clipboard.writeText(location.href); toast('link copied: it reopens this exact view'); } catch { prompt('Copy this link:', location.href); }
  });
  window.addEventListener('hashchange', () => { const s = readHash(); if (s) { state = s; renderAll(); } });
  renderAll();
  document.body.dataset.ready = '1';
}

main().catch((e) => { document.body.prepend(el('p', { class: 'error' }, 'The explorer failed to start: ' + e.message)); console.error(e); });
