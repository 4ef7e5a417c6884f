// Small helpers: requests with a cache, colours, downloads.

const cache = new Map();          // request key -> Promise of parsed JSON
const CACHE_MAX = 400;

/** The answer to an identical earlier request, if one is kept. */
export function cached(url, body) {
  return cache.get(url + ' ' + JSON.stringify(body));
}

// A 503 ("the server is busy": its work queue is full, Retry-After given) is not an error: the
// request is sent again after a backoff (Retry-After, else 0.25 s doubling, each wait at most 8 s),
// for up to RETRY_FOR ms, while the page shows "busy" (#server-busy, body[data-server-busy="1"]).
const RETRY_FOR = 120000;
let waiting = 0;  // requests now waiting to be sent again

function showServerBusy(on, text) {
  waiting += on ? 1 : -1;
  document.body.dataset.serverBusy = waiting > 0 ? '1' : '0';
  let b = document.getElementById('server-busy');
  if (!b) { b = el('div', { id: 'server-busy', role: 'status' }); document.body.append(b); }
  b.hidden = waiting <= 0;
  if (on) { b.textContent = text; window.gonioExplorer.retries = (window.gonioExplorer.retries || 0) + 1; }
}

function sleep(ms, signal) {
  return new Promise((resolve, reject) => {
    if (signal && signal.aborted) { reject(new DOMException('aborted', 'AbortError')); return; }
    const t = setTimeout(resolve, ms);
    if (signal) signal.addEventListener('abort', () => { clearTimeout(t); reject(new DOMException('aborted', 'AbortError')); }, { once: true });
  });
}

/** fetch(url, init), sent again while the server answers 503 (see above); any other answer is returned. */
export async function fetchRetry(url, init = {}) {
  const t0 = performance.now();
  for (let k = 0; ; k++) {
    const r = await fetch(url, init);
    if (r.status !== 503 || performance.now() - t0 > RETRY_FOR) return r;
    const after = parseFloat(r.headers.get('Retry-After'));
    const ms = Math.min(8000, Number.isFinite(after) && after >= 0 ? Math.max(250, 1000 * after) : 250 * 2 ** k);
    showServerBusy(true, `the server is busy; trying again in ${(ms / 1000).toFixed(ms < 1000 ? 2 : 0)} s…`);
    try { await sleep(ms, init.signal); } finally { showServerBusy(false); }
  }
}

/** The error text of a failed answer's JSON body (FastAPI's detail: a string or a list of field errors). */
export function detailOf(j) {
  const msg = j.detail;
  return String(Array.isArray(msg) ? msg.map((e) => `${(e.loc || []).slice(1).join('.')}: ${e.msg}`).join('; ') : msg);
}

/** The JSON of answer `r`; a failed answer throws its error text, carrying its `status`. An abort while the
 *  body arrives rejects (AbortError) and a body that does not parse throws: neither may pass for an answer. */
export async function answerOf(r) {
  if (r.ok) return await r.json();
  const j = await r.json().catch((e) => { if (e.name === 'AbortError') throw e; return { detail: r.statusText }; });
  throw Object.assign(new Error(detailOf(j)), { status: r.status });
}

/** POST JSON to the server (503s sent again), its answer's JSON (`answerOf`). */
export async function send(url, body, signal) {
  return answerOf(await fetchRetry(url, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body), signal }));
}

/** `send`, with identical requests sharing one answer (an aborted one is not kept). */
export function post(url, body, signal) {
  const key = url + ' ' + JSON.stringify(body);
  if (cache.has(key)) {
    const p = cache.get(key);
    cache.delete(key); cache.set(key, p);  // LRU order
    return p;
  }
  const p = send(url, body, signal);
  p.catch(() => { if (cache.get(key) === p) cache.delete(key); });  // errors and aborts are not kept
  cache.set(key, p);
  while (cache.size > CACHE_MAX) cache.delete(cache.keys().next().value);
  return p;
}

export async function getJSON(url) {
  const r = await fetch(url);
  return await r.json();
}

/** A float32 array from base64 (the server's little-endian images). */
export function b64f32(s) {
  const bin = atob(s), bytes = new Uint8Array(bin.length);
  for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
  return new Float32Array(bytes.buffer);
}

export function el(tag, attrs = {}, ...children) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'class') e.className = v;
    else if (k.startsWith('on')) e.addEventListener(k.slice(2), v);
    else if (v !== undefined && v !== null && v !== false) e.setAttribute(k, v === true ? '' : v);
  }
  for (const c of children) if (c !== null && c !== undefined) e.append(c);
  return e;
}

export const LUMA = [0.2126, 0.7152, 0.0722];
export function channel(rgb, ch) {
  if (!rgb) return NaN;
  if (ch === 'r') return rgb[0];
  if (ch === 'g') return rgb[1];
  if (ch === 'b') return rgb[2];
  return LUMA[0] * rgb[0] + LUMA[1] * rgb[1] + LUMA[2] * rgb[2];
}

// sRGB transfer functions (the colour picker shows sRGB, gonio takes linear RGB).
export const toSRGB = (x) => (x <= 0.0031308 ? 12.92 * x : 1.055 * Math.pow(x, 1 / 2.4) - 0.055);
export const toLinear = (x) => (x <= 0.04045 ? x / 12.92 : Math.pow((x + 0.055) / 1.055, 2.4));
export function linearToHex(rgb) {
  return '#' + rgb.map((x) => Math.round(255 * Math.min(1, Math.max(0, toSRGB(x)))).toString(16).padStart(2, '0')).join('');
}
export function hexToLinear(hex) {
  const v = [1, 3, 5].map((i) => parseInt(hex.slice(i, i + 2), 16) / 255);
  return v.map((x) => +toLinear(x).toFixed(4));
}

export const fmt = (x, d = 4) => (x === null || x === undefined || Number.isNaN(x) ? '—' : Math.abs(x) >= 1e4 || (Math.abs(x) < 1e-3 && x !== 0) ? x.toExponential(2) : (+x.toPrecision(d)).toString());
export const fmt3 = (v) => (v ? '(' + v.map((x) => fmt(x)).join(', ') + ')' : '—');

export function download(name, blob) {
  const a = el('a', { href: URL.createObjectURL(blob), download: name });
  document.body.append(a);
  a.click();
  setTimeout(() => { URL.revokeObjectURL(a.href); a.remove(); }, 1000);
}

export function csvBlob(rows) {
  return new Blob([rows.map((r) => r.map((x) => (typeof x === 'string' && /[",\n]/.test(x) ? '"' + x.replace(/"/g, '""') + '"' : x ?? '')).join(',')).join('\n') + '\n'], { type: 'text/csv' });
}

/** Lines of legend text wrapped to width w on context g: [[{color, text}]]. */
function legendLines(g, items, w) {
  const lines = [[]];
  let x = 0;
  for (const it of items) {
    const iw = g.measureText(it.text).width + (it.color ? 20 : 0) + 14;
    if (x + iw > w && lines[lines.length - 1].length) { lines.push([]); x = 0; }
    lines[lines.length - 1].push(it); x += iw;
  }
  return lines.filter((l) => l.length);
}

/** A canvas with `draw(g)` filling a w×h area at scale k and the legend below it, as a PNG blob. */
function withLegend(w, h, k, draw, legend) {
  const font = `${12 * k}px sans-serif`;
  const probe = document.createElement('canvas').getContext('2d');
  probe.font = font;
  const W = w * k, lines = legendLines(probe, legend || [], W - 16 * k), lh = 18 * k;
  const c = document.createElement('canvas');
  c.width = W; c.height = h * k + (lines.length ? lines.length * lh + 10 * k : 0);
  const g = c.getContext('2d');
  g.fillStyle = '#fff'; g.fillRect(0, 0, c.width, c.height);
  draw(g);
  g.font = font; g.textBaseline = 'middle';
  lines.forEach((line, i) => {
    let x = 8 * k;
    const y = h * k + 6 * k + lh * (i + 0.5);
    for (const it of line) {
      if (it.color) { g.fillStyle = it.color; g.fillRect(x, y - 2 * k, 14 * k, 4 * k); x += 20 * k; }
      g.fillStyle = '#222'; g.fillText(it.text, x, y); x += g.measureText(it.text).width + 14 * k;
    }
  });
  return new Promise((resolve) => c.toBlob(resolve, 'image/png'));
}

/** PNG of an SVG element (drawn at 2x) with its legend ([{color, text}]) below, via an image and a canvas. */
export function svgToPng(svg, legend = []) {
  return new Promise((resolve, reject) => {
    const vb = svg.viewBox.baseVal;
    const w = vb && vb.width ? vb.width : svg.clientWidth, h = vb && vb.height ? vb.height : svg.clientHeight;
    const clone = svg.cloneNode(true);
    clone.setAttribute('xmlns', 'http://www.w3.org/2000/svg');
    clone.setAttribute('width', w); clone.setAttribute('height', h);
    const img = new Image();
    img.onload = () => withLegend(w, h, 2, (g) => g.drawImage(img, 0, 0, 2 * w, 2 * h), legend).then(resolve);
    img.onerror = reject;
    img.src = 'data:image/svg+xml;charset=utf-8,' + encodeURIComponent(new XMLSerializer().serializeToString(clone));
  });
}

/** Canvases side by side at their displayed size (×2), each label below its canvas (wrapped, never cut), then the legend. */
export function canvasesToPng(canvases, labels, legend = []) {
  const pad = 8, k = 2;
  const sizes = canvases.map((c) => [c.clientWidth || c.width, c.clientHeight || c.height]);
  const w = Math.max(sizes.reduce((s, [cw]) => s + cw + pad, pad), 360);
  const probe = document.createElement('canvas').getContext('2d');
  probe.font = `${12 * k}px sans-serif`;
  const wrap = (text, width) => {
    const words = String(text || '').split(' '), out = [''];
    for (const wd of words) {
      const t = out[out.length - 1] ? out[out.length - 1] + ' ' + wd : wd;
      if (probe.measureText(t).width > width * k && out[out.length - 1]) out.push(wd); else out[out.length - 1] = t;
    }
    return out;
  };
  const wrapped = canvases.map((c, i) => wrap(labels[i], sizes[i][0]));
  const labH = 16 * Math.max(1, ...wrapped.map((l) => l.length));
  const h = Math.max(...sizes.map(([, ch]) => ch)) + 2 * pad + labH;
  return withLegend(w, h, k, (g) => {
    g.imageSmoothingEnabled = false;
    let x = pad;
    canvases.forEach((c, i) => {
      const [cw, ch] = sizes[i];
      g.drawImage(c, x * k, pad * k, cw * k, ch * k);
      g.fillStyle = '#222'; g.font = `${12 * k}px sans-serif`; g.textBaseline = 'top';
      wrapped[i].forEach((t, j) => g.fillText(t, x * k, (pad + ch + 4 + 16 * j) * k));
      x += cw + pad;
    });
  }, legend);
}

export function toast(msg) {
  let t = document.getElementById('toast');
  if (!t) { t = el('div', { id: 'toast' }); document.body.append(t); }
  t.textContent = msg; t.hidden = false;
  clearTimeout(t._h); t._h = setTimeout(() => { t.hidden = true; }, 1800);
}

export const SVGNS = 'http://www.w3.org/2000/svg';
export function s(tag, attrs = {}, text) {
  const e = document.createElementNS(SVGNS, tag);
  for (const [k, v] of Object.entries(attrs)) if (v !== undefined && v !== null) e.setAttribute(k, v);
  if (text !== undefined) e.textContent = text;
  return e;
}
