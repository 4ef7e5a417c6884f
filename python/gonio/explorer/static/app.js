// gonio explorer: state (mirrored in the URL), the views, and their updates.
import { post, cached, getJSON, el, channel, fmt, fmt3, download, csvBlob, svgToPng, canvasesToPng, toast, toSRGB } from './util.js';
import { setContext, buildEditor, freshDict, modelByName } from './controls.js';
import { polarPlot, lineChart, lobe3d, imageToCanvas, toneRGB, diverging } from './plots.js';

const PALETTE = ['#d1495b', '#2e6fd8', '#3f9b45', '#9b4fb0', '#e08e0b', '#1aa3a3', '#6b5a3e', '#555'];
const VIEWS = [
  { id: 'polar', title: 'Plane of incidence', hint: 'f(ωi, ωo) in sr⁻¹ for viewers ωo in the plane of the light and the normal (0° = overhead). δ: the share of the arriving energy an ideal mirror reflection or refraction carries (the radiance-mode weight T/η² of a refraction is given beside it, labelled).' },
  { id: 'lobe', title: '3D lobe', hint: 'f for every viewing direction: distance from the centre = value. Drag to rotate, wheel to zoom.' },
  { id: 'sphere', title: 'Lit sphere', hint: 'Each material on a sphere. Drag on a sphere to move the light. Ideal mirrors and glass reflect a point light in one direction only: choose the environment to see them.' },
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
    views: { polar: true, lobe: true, sphere: true, albedo: true, slice: true, fresnel: true, diff: mats.length > 1, check: false },
    opts: { log: false, cos: false, channel: 'lum' },
    lobe: { yaw: -35, pitch: 70, zoom: 1 },
    sphere: { mode: 'point', exposure: 1 },
    slice: { phi_d: 90 },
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
    return { ...d, ...s, views: { ...d.views, ...s.views }, opts: { ...d.opts, ...s.opts }, lobe: { ...d.lobe, ...s.lobe }, sphere: { ...d.sphere, ...s.sphere }, slice: { ...d.slice, ...s.slice }, fresnel: { ...d.fresnel, ...s.fresnel } };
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
    if (p.kind === 'file') parts.push(String(v).replace(/^(data|upload):/, '').replace(/^.*\//, ''));
    else if (p.kind === 'enum' || p.kind === 'ior' || p.kind === 'string') parts.push(String(v));
    else if (typeof v === 'number') parts.push(`${p.name} ${fmt(v, 3)}`);
  }
  return parts.join(' · ');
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

function buildTools() {
  // sphere: light mode and exposure
  const mode = el('select', { 'aria-label': 'sphere lighting' }, el('option', { value: 'point' }, 'point light'), el('option', { value: 'env' }, 'environment (studio)'));
  mode.addEventListener('change', () => { state.sphere.mode = mode.value; changed(); });
  const expo = el('input', { type: 'range', min: -4, max: 4, step: 0.25, 'aria-label': 'exposure' });
  expo.addEventListener('input', () => { state.sphere.exposure = 2 ** +expo.value; drawSpheres(); writeHash(); });
  panels.sphere.tools.append(el('label', {}, 'lighting ', mode), el('label', {}, 'exposure ', expo));
  panels.sphere.sync = () => { mode.value = state.sphere.mode; expo.value = Math.log2(state.sphere.exposure); };
  // slice: phi_d
  const pd = el('input', { type: 'range', min: 0, max: 180, step: 1, 'aria-label': 'phi_d' });
  const pdo = el('output');
  pd.addEventListener('input', () => { state.slice.phi_d = +pd.value; pdo.textContent = `${pd.value}°`; changed(false); });
  pd.addEventListener('change', () => changed());
  panels.slice.tools.append(el('label', {}, 'φd ', pd, pdo));
  panels.slice.sync = () => { pd.value = state.slice.phi_d; pdo.textContent = `${state.slice.phi_d}°`; };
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
  changed();
}

let timer = null;
/** Something changed: write the URL and recompute the views (debounced). */
function changed(final = true) {
  gen++;
  window.gonioExplorer.idle = false;
  writeHash();
  clearTimeout(timer);
  timer = setTimeout(update, final ? 0 : 30);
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

async function update() {
  const g = gen;
  const jobs = [];
  for (const v of VIEWS) if (state.views[v.id]) jobs.push(UPDATERS[v.id](g).catch((e) => { console.error(e); panels[v.id].readout.textContent = 'error: ' + e.message; }));
  await Promise.all(jobs);
  if (g === gen) window.gonioExplorer.idle = true;  // every view shows the current state (tests wait for this)
}

const cosOf = (deg) => Math.abs(Math.cos((deg * Math.PI) / 180));
const val = (f, deg) => channel(f, state.opts.channel) * (state.opts.cos ? cosOf(deg) : 1);

const UPDATERS = {
  async polar(g) {
    const res = noteErrors(await fetchAll('/api/polar', shown(), () => ({ theta_i: state.theta_i, phi_i: state.phi_i, n: 361 })));
    if (g !== gen) return;
    data.polar = res.map(({ m, d }) => ({ label: label(m), color: m.color, ...d }));
    const full = res.some((r) => r.d.full);
    const series = res.map(({ m, d }) => ({
      id: state.mats.indexOf(m), color: m.color, angle: d.angle, val: d.f.map((f, i) => val(f, d.angle[i])),
      deltas: d.deltas.map((x) => ({ angle: x.angle, e: channel(x.energy, state.opts.channel), rad: x.radiance && channel(x.radiance, state.opts.channel), enters: x.enters })),
    }));
    const svg = panels.polar.body.querySelector('svg') || panels.polar.body.appendChild(document.createElementNS('http://www.w3.org/2000/svg', 'svg'));
    const plot = polarPlot(svg, series, { full, thetaI: state.theta_i, log: state.opts.log, note: `φi = ${state.phi_i}°, ${state.opts.cos ? 'f·cos θo' : 'f'} [sr⁻¹]` });
    legend('polar', res.map((r) => r.m));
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

  async lobe(g) {
    const res = noteErrors(await fetchAll('/api/lobe', shown(), (m) => ({ theta_i: state.theta_i, phi_i: state.phi_i, n_theta: 24, n_phi: 49 })));
    if (g !== gen) return;
    data.lobe = res.map(({ m, d }) => ({ label: label(m), color: m.color, ...d }));
    legend('lobe', res.map((r) => r.m));
    drawLobe();
  },

  async sphere(g) {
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
      f.querySelector('figcaption').replaceChildren(el('span', { style: `color:${m.color}` }, '● '), label(m));
      return f;
    });
    while (box.children.length > mats.length) box.lastChild.remove();
    data.sphere = mats.map((m) => ({ label: label(m), res: 0, sum: null, passes: 0, mat: m }));
    legend('sphere', []);
    const env = state.sphere.mode === 'env';
    const plan = env ? Array.from({ length: 16 }, (_, i) => ({ res: 128, spp: 4, seed: i, acc: true })) : [{ res: 64, spp: 1, seed: 0 }, { res: 192, spp: 1, seed: 0 }];
    await Promise.all(mats.map(async (m, k) => {
      for (const step of plan) {
        if (g !== gen) return;
        let d;
        try {
          d = await post('/api/sphere', { bsdf: m.bsdf, theta_i: env ? 0 : state.theta_i, phi_i: env ? 0 : state.phi_i, mode: state.sphere.mode, res: step.res, spp: step.spp, seed: step.seed });
        } catch (e) { noteErrors([{ m, e: e.message }]); return; }
        if (g !== gen) return;
        const bin = atob(d.rgb), bytes = new Uint8Array(bin.length);
        for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
        const img = new Float32Array(bytes.buffer);
        const S = data.sphere[k];
        if (step.acc && S.sum && S.res === d.res) { for (let i = 0; i < img.length; i++) S.sum[i] += img[i]; S.passes++; }
        else { S.sum = img; S.passes = 1; S.res = d.res; }
        drawSphere(figs[k].querySelector('canvas'), S);
        panels.sphere.readout.textContent = (env ? `environment: ${S.passes * 4} samples per pixel` : 'point light') + (d.engine ? ` · ${d.engine}` : '');
      }
    }));
  },

  async albedo(g) {
    const res = noteErrors(await fetchAll('/api/albedo', shown(), () => ({ n_theta: 30, spp: 1024 })));
    if (g !== gen) return;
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
    const plot = lineChart(svg, series, { xlabel: 'viewing angle θ from the normal', ylabel: 'albedo', ymax: Math.max(1, ...series.flatMap((x) => x.y.filter(Number.isFinite))) });
    legend('albedo', res.map((r) => r.m), [el('span', {}, '— total  - - transmitted  ··· reflected (when it transmits)')]);
    svg.onmousemove = (e) => {
      const q = plot.pick(e); if (!q) return;
      panels.albedo.readout.textContent = [`θ = ${q.x.toFixed(1)}°`, ...res.map(({ m, d }) => { const i = nearest(d.theta, q.x); return `● ${label(m)}: total ${fmt3(d.total[i])}${d.err ? ` ± ${fmt(d.err[i], 2)}` : ''}, transmitted ${fmt3(d.transmission[i])}`; })].join('\n');
    };
  },

  async slice(g) {
    const res = noteErrors(await fetchAll('/api/slice', shown(), () => ({ phi_d: state.slice.phi_d, n: 64 })));
    if (g !== gen) return;
    data.slice = res.map(({ m, d }) => ({ label: label(m), color: m.color, ...d }));
    // each image on its own log scale: 3 decades below its 99th percentile (one sharp peak would hide the rest)
    const tops = res.map(({ d }) => {
      const l = d.f.flat().map((v) => channel(v, 'lum')).filter((x) => Number.isFinite(x) && x > 0).sort((p, q) => p - q);
      return l.length ? l[Math.min(l.length - 1, Math.floor(0.99 * l.length))] : 1;
    });
    const box = imagesBox('slice', res.length);
    res.forEach(({ m, d }, k) => {
      const fig = box.children[k], c = fig.querySelector('canvas');
      const n = d.f.length;
      imageToCanvas(c, n, n, (x, y) => d.f[x][y], toneRGB(tops[k] > 0 ? 1 / tops[k] : 1, true));
      c.title = `white: ${fmt(tops[k])} sr⁻¹ and above; black: 1000 times less`;
      fig.querySelector('figcaption').replaceChildren(el('span', { style: `color:${m.color}` }, '● '), label(m));
      c.onmousemove = (e) => {
        const r = c.getBoundingClientRect(), x = Math.floor(((e.clientX - r.left) / r.width) * n), y = Math.floor(((e.clientY - r.top) / r.height) * n);
        if (x < 0 || y < 0 || x >= n || y >= n) return;
        panels.slice.readout.textContent = `θh = ${d.theta_h[x].toFixed(1)}°, θd = ${d.theta_d[y].toFixed(1)}°, φd = ${state.slice.phi_d}°\n● ${label(m)}: f = ${fmt3(d.f[x][y])}`;
      };
    });
    legend('slice', [], [el('span', {}, `θh → across 0–90°, θd ↓ down 0–90°; brightness: log, each image from its 99th percentile (white) down 3 decades (black); grey checks: below the horizon`)]);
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

  async diff(g) {
    const [ia, ib] = state.diff.map((k) => Math.min(k, state.mats.length - 1));
    const A = state.mats[ia], B = state.mats[ib];
    const pol = noteErrors(await fetchAll('/api/polar', [A, B], () => ({ theta_i: state.theta_i, phi_i: state.phi_i, n: 361 })));
    const sl = noteErrors(await fetchAll('/api/slice', [A, B], () => ({ phi_d: state.slice.phi_d, n: 64 })));
    if (g !== gen) return;
    if (pol.length < 2 || sl.length < 2) { panels.diff.readout.textContent = 'choose two materials that load'; return; }
    const [pa, pb] = [pol[0].d, pol[1].d];
    const full = pa.full || pb.full;
    // same angle grid only when both are full or both half
    const grid = full ? (pa.full ? pa : pb).angle : pa.angle;
    const at = (d, a) => { const i = nearest(d.angle, a); return Math.abs(d.angle[i] - a) < 0.6 ? val(d.f[i], a) : 0; };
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
    const fa = sl[0].d.f, fb = sl[1].d.f, n = fa.length;
    const D = fa.map((row, x) => row.map((v, y) => channel(v, state.opts.channel) - channel(fb[x][y], state.opts.channel)));
    // colour scale: the 98th percentile of |A − B|, so that one sharp peak does not wash out the rest
    const mags = D.flat().filter(Number.isFinite).map(Math.abs).sort((p, q) => p - q);
    const mx = mags.length ? mags[Math.min(mags.length - 1, Math.floor(0.98 * mags.length))] || mags[mags.length - 1] : 0;
    const c = box.children[0].querySelector('canvas');
    imageToCanvas(c, n, n, (x, y) => (Number.isFinite(D[x][y]) ? [D[x][y]] : null), diverging(mx > 0 ? 1 / mx : 1));
    box.children[0].querySelector('figcaption').textContent = `(θh, θd) slice: A − B, full colour at ±${fmt(mx)} sr⁻¹`;
    panels.diff.legend.replaceChildren(el('span', {}, el('i', { style: `background:${A.color}` }), 'A (dashed)'), el('span', {}, el('i', { style: `background:${B.color}` }), 'B (dotted)'), el('span', {}, el('i', { style: 'background:#111' }), 'A − B'), el('span', {}, `RMS of (A − B)·cos θo in the plane: ${fmt(rms)} sr⁻¹`));
    svg.onmousemove = (e) => {
      const q = plot.pick(e); if (!q) return;
      const i = nearest(grid, q.x);
      panels.diff.readout.textContent = `θo = ${grid[i].toFixed(1)}°  A = ${fmt(dA[i])}  B = ${fmt(dB[i])}  A − B = ${fmt(dd[i])}`;
    };
    c.onmousemove = (e) => {
      const r = c.getBoundingClientRect(), x = Math.floor(((e.clientX - r.left) / r.width) * n), y = Math.floor(((e.clientY - r.top) / r.height) * n);
      if (x >= 0 && y >= 0 && x < n && y < n) panels.diff.readout.textContent = `θh = ${sl[0].d.theta_h[x].toFixed(1)}°, θd = ${sl[0].d.theta_d[y].toFixed(1)}°: A − B = ${fmt(D[x][y])}`;
    };
  },

  async check(g) {
    const m = edited();
    if (!INFO.features.check) {
      panels.check.body.replaceChildren(el('p', { class: 'note' }, 'This build of gonio has no gonio.check.'));
      return;
    }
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

function drawLobe() {
  const c = panels.lobe.body.querySelector('canvas');
  const L = data.lobe || [];
  const meshes = L.map((d) => ({ color: d.color, theta: d.theta, phi: d.phi, val: d.f.map((row, i) => row.map((f) => val(f, d.theta[i]))), deltas: (d.deltas || []).map((x) => ({ wi: x.wi, e: channel(x.energy, state.opts.channel), enters: x.enters })) }));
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
async function exportPng(view) {
  const p = panels[view];
  const svg = p.body.querySelector('svg');
  let blob;
  if (svg && svg.childNodes.length) blob = await svgToPng(svg);
  else {
    const cs = [...p.body.querySelectorAll('canvas')];
    if (!cs.length) { toast('nothing to export yet'); return; }
    blob = await canvasesToPng(cs, [...p.body.querySelectorAll('figcaption')].map((f) => f.textContent));
    if (view === 'diff' && svg) blob = await svgToPng(svg);
  }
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
  } else if (view === 'check') {
    rows.push(['check', 'verdict', 'figure', 'details']);
    for (const r of d.rows || []) rows.push([r.name, r.verdict, r.figure, r.details]);
  }
  download(`gonio-${view}.csv`, csvBlob(rows));
}

// ---------------------------------------------------------------- start
async function refreshFiles() {
  const f = await getJSON('/api/files');
  FILES = [...f.files, ...f.uploads];
  return f;
}

async function uploadFile(file, model, param) {
  const r = await fetch(`/api/upload?name=${encodeURIComponent(file.name)}&model=${encodeURIComponent(model)}&param=${encodeURIComponent(param)}`, { method: 'POST', body: file, headers: { 'Content-Type': 'application/octet-stream' } });
  const j = await r.json().catch(() => ({ detail: r.statusText }));
  if (!r.ok) throw new Error(j.detail);
  await refreshFiles();
  return j.ref;
}

async function main() {
  INFO = await getJSON('/api/models');
  await refreshFiles();
  setContext({ models: INFO.models, materials: INFO.materials, files: () => FILES, upload: uploadFile });
  state = readHash() || defaultState();
  buildPanels();
  document.getElementById('model-select').addEventListener('change', (e) => {
    edited().bsdf = freshDict(e.target.value);
    errors.delete(edited());
    renderAll();
  });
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
  document.getElementById('share').addEventListener('click', async () => {
    writeHash();
    try { await navigator.clipboard.writeText(location.href); toast('link copied: it reopens this exact view'); } catch { prompt('Copy this link:', location.href); }
  });
  window.addEventListener('hashchange', () => { const s = readHash(); if (s) { state = s; renderAll(); } });
  renderAll();
  document.body.dataset.ready = '1';
}

main().catch((e) => { document.body.prepend(el('p', { class: 'error' }, 'The explorer failed to start: ' + e.message)); console.error(e); });
