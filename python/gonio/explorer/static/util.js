// Small helpers: requests with a cache, colours, downloads.

const cache = new Map();          // request key -> Promise of parsed JSON
const CACHE_MAX = 400;
let busy = 0;

function setBusy(d) {
  busy += d;
  document.body.dataset.busy = String(busy);
}

/** The answer to an identical earlier request, if one is kept. */
export function cached(url, body) {
  return cache.get(url + ' ' + JSON.stringify(body));
}

/** POST JSON to the server; identical requests share one answer. */
export function post(url, body) {
  const key = url + ' ' + JSON.stringify(body);
  if (cache.has(key)) {
    const p = cache.get(key);
    cache.delete(key); cache.set(key, p);  // LRU order
    return p;
  }
  setBusy(1);
  const p = fetch(url, { method: 'POST', headers: { 'Content-Type': 'application/json' }, body: JSON.stringify(body) })
    .then(async (r) => {
      const j = await r.json().catch(() => ({ detail: r.statusText }));
      if (!r.ok) {
        cache.delete(key);  // errors are not kept
        let msg = j.detail;
        if (Array.isArray(msg)) msg = msg.map((e) => `${(e.loc || []).slice(1).join('.')}: ${e.msg}`).join('; ');
        throw new Error(String(msg));
      }
      return j;
    })
    .finally(() => setBusy(-1));
  cache.set(key, p);
  while (cache.size > CACHE_MAX) cache.delete(cache.keys().next().value);
  return p;
}

export async function getJSON(url) {
  setBusy(1);
  try {
    const r = await fetch(url);
    return await r.json();
  } finally { setBusy(-1); }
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

/** PNG of an SVG element (drawn at 2x), via an image and a canvas. */
export function svgToPng(svg) {
  return new Promise((resolve, reject) => {
    const vb = svg.viewBox.baseVal;
    const w = vb && vb.width ? vb.width : svg.clientWidth, h = vb && vb.height ? vb.height : svg.clientHeight;
    const clone = svg.cloneNode(true);
    clone.setAttribute('xmlns', 'http://www.w3.org/2000/svg');
    clone.setAttribute('width', w); clone.setAttribute('height', h);
    const img = new Image();
    img.onload = () => {
      const c = document.createElement('canvas');
      c.width = 2 * w; c.height = 2 * h;
      const g = c.getContext('2d');
      g.fillStyle = '#fff'; g.fillRect(0, 0, c.width, c.height);
      g.drawImage(img, 0, 0, c.width, c.height);
      c.toBlob(resolve, 'image/png');
    };
    img.onerror = reject;
    img.src = 'data:image/svg+xml;charset=utf-8,' + encodeURIComponent(new XMLSerializer().serializeToString(clone));
  });
}

export function canvasesToPng(canvases, labels) {
  // side by side on one image, with labels below
  const pad = 8, lab = 18;
  const w = canvases.reduce((s, c) => s + c.width + pad, pad);
  const h = Math.max(...canvases.map((c) => c.height)) + 2 * pad + lab;
  const out = document.createElement('canvas');
  out.width = w; out.height = h;
  const g = out.getContext('2d');
  g.fillStyle = '#fff'; g.fillRect(0, 0, w, h);
  let x = pad;
  canvases.forEach((c, i) => {
    g.drawImage(c, x, pad);
    g.fillStyle = '#222'; g.font = '12px sans-serif';
    g.fillText(labels[i] || '', x, pad + c.height + 14);
    x += c.width + pad;
  });
  return new Promise((resolve) => out.toBlob(resolve, 'image/png'));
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
