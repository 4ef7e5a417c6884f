// Drawing: polar plot and line charts in SVG, 3D lobe and images on canvas.
import { s, toSRGB, fmt } from './util.js';

const LIGHT = '#e0a100';

/** Radius mapping shared by the polar and 3D plots. */
export function scaler(vmax, log) {
  vmax = vmax > 0 && Number.isFinite(vmax) ? vmax : 1;
  if (!log) return { r: (v) => Math.max(0, v) / vmax, vmax, label: (q) => fmt(q * vmax, 3) };
  const dec = 3, vmin = vmax / 10 ** dec;
  return { r: (v) => (v > vmin ? Math.log10(v / vmin) / dec : 0), vmax, label: (q) => fmt(vmin * 10 ** (q * dec), 2) };
}

/**
 * Polar plot in the plane of incidence. series: [{color, angle[] (deg), val[], deltas:[{angle, e}], dash}]
 * Returns {svg, pick(evt) -> {index, angle} | null}.
 */
export function polarPlot(svg, series, { full, thetaI, log, note }) {
  const W = 440, H = full ? 440 : 250, cx = 220, cy = full ? 220 : 228, R = 196;
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  svg.replaceChildren();
  let vmax = 0;
  for (const se of series) for (const v of se.val) if (v > vmax && Number.isFinite(v)) vmax = v;
  const sc = scaler(vmax, log);
  // the light's side (t < 0) is drawn on the right, as in the top view (φi = 0 along +x)
  const P = (t, r) => [cx - r * R * Math.sin(t), cy - r * R * Math.cos(t)];
  const g = s('g', { 'font-size': 10, fill: '#777' });
  svg.append(s('rect', { x: 0, y: 0, width: W, height: H, fill: '#fff' }), g);
  for (const q of [0.25, 0.5, 0.75, 1]) {
    g.append(s('circle', { cx, cy, r: q * R, fill: 'none', stroke: '#e4e4e4' }));
    g.append(s('text', { x: cx + 3, y: cy - q * R - 2 }, sc.label(q)));
  }
  const t0 = full ? -180 : -90;
  for (let a = t0; a <= (full ? 150 : 90); a += 30) {
    const [x, y] = P((a * Math.PI) / 180, 1.0);
    g.append(s('line', { x1: cx, y1: cy, x2: x, y2: y, stroke: a === 0 ? '#bbb' : '#eee' }));
    const [lx, ly] = P((a * Math.PI) / 180, 1.06);
    g.append(s('text', { x: lx, y: ly + 3, 'text-anchor': 'middle' }, `${Math.abs(a)}°`));
  }
  svg.append(s('line', { x1: cx - R - 10, y1: cy, x2: cx + R + 10, y2: cy, stroke: '#888', 'stroke-width': 1.5 }));
  svg.append(s('text', { x: cx - R, y: cy + (full ? 14 : 16), 'font-size': 11, fill: '#777' }, 'surface'));
  if (full) svg.append(s('text', { x: cx - R, y: cy + 28, 'font-size': 11, fill: '#777' }, 'below: transmission'));
  // light and mirror directions
  const ti = (-thetaI * Math.PI) / 180;
  const [lx, ly] = P(ti, 1.0);
  svg.append(s('line', { x1: lx, y1: ly, x2: cx, y2: cy, stroke: LIGHT, 'stroke-width': 2.5, 'marker-end': 'url(#arrow)' }));
  const defs = s('defs');
  const mk = s('marker', { id: 'arrow', viewBox: '0 0 10 10', refX: 10, refY: 5, markerWidth: 7, markerHeight: 7, orient: 'auto-start-reverse' });
  mk.append(s('path', { d: 'M0,0 L10,5 L0,10 z', fill: LIGHT }));
  defs.append(mk);
  svg.append(defs);
  svg.append(s('text', { x: lx - 4, y: ly - 6, fill: '#a87400', 'font-size': 12, 'text-anchor': 'middle' }, 'light'));
  const [mx, my] = P(-ti, 1.0);
  svg.append(s('line', { x1: cx, y1: cy, x2: mx, y2: my, stroke: '#aaa', 'stroke-dasharray': '4 4' }));
  svg.append(s('text', { x: mx - 40, y: my - 4, fill: '#999', 'font-size': 11 }, 'mirror'));
  for (const se of series) {
    let d = '';
    se.angle.forEach((a, i) => {
      const v = se.val[i];
      const [x, y] = P((a * Math.PI) / 180, Number.isFinite(v) ? sc.r(v) : 0);
      d += (i ? 'L' : 'M') + x.toFixed(2) + ',' + y.toFixed(2);
    });
    svg.append(s('path', { d, fill: 'none', stroke: se.color, 'stroke-width': 2, 'stroke-dasharray': se.dash || null, class: 'curve', 'data-mat': se.id }));
    (se.deltas || []).forEach((dl, k) => {
      if (dl.enters) {
        // light entering a medium leaves elsewhere (subsurface): no direction to draw, only its share
        svg.append(s('text', { x: 8, y: H - 8 - 13 * k, fill: se.color, 'font-size': 11, class: 'delta-enters' }, `${fmt(dl.e, 3)} of the energy enters the medium (re-emerges elsewhere: BSSRDF)`));
        return;
      }
      const t = (dl.angle * Math.PI) / 180;
      const [x, y] = P(t, 0.35 + 0.6 * Math.min(1, dl.e));
      svg.append(s('line', { x1: cx, y1: cy, x2: x, y2: y, stroke: se.color, 'stroke-width': 3.5, class: 'delta' }));
      svg.append(s('circle', { cx: x, cy: y, r: 4, fill: se.color }));
      const rad = dl.rad !== undefined && Math.abs(dl.rad - dl.e) > 1e-4 * Math.max(1, dl.e) ? ` (radiance ×1/η²: ${fmt(dl.rad, 3)})` : '';
      const right = x > cx;
      svg.append(s('text', { x: right ? x - 6 : x + 6, y: y + 4 + 12 * k, fill: se.color, 'font-size': 11, 'text-anchor': right ? 'end' : 'start', class: 'delta-label' }, `δ energy ${fmt(dl.e, 3)}${rad}`));
    });
  }
  if (note) svg.append(s('text', { x: 8, y: 14, 'font-size': 11, fill: '#666' }, note));
  return {
    pick(evt) {
      const pt = svg.getBoundingClientRect();
      const x = ((evt.clientX - pt.left) / pt.width) * W - cx, y = cy - ((evt.clientY - pt.top) / pt.height) * H;
      if (!full && y < -5) return null;
      return { angle: (Math.atan2(-x, y) * 180) / Math.PI };
    },
  };
}

/** Line chart. series: [{color, x[], y[], dash, label}]; marks: [{x, label}] */
export function lineChart(svg, series, { xlabel, ylabel, xmin = 0, xmax = 90, ymin = 0, ymax, marks = [] }) {
  const W = 440, H = 260, L = 46, Rm = 10, T = 10, B = 34;
  svg.setAttribute('viewBox', `0 0 ${W} ${H}`);
  svg.replaceChildren(s('rect', { x: 0, y: 0, width: W, height: H, fill: '#fff' }));
  if (ymax === undefined) {
    ymax = 0;
    for (const se of series) for (const v of se.y) if (Number.isFinite(v) && v > ymax) ymax = v;
    ymax = ymax > 0 ? niceCeil(ymax * 1.05) : 1;
  }
  const X = (x) => L + ((x - xmin) / (xmax - xmin)) * (W - L - Rm), Y = (y) => H - B - ((y - ymin) / (ymax - ymin)) * (H - T - B);
  const g = s('g', { 'font-size': 10, fill: '#666' });
  svg.append(g);
  const step = xmax - xmin <= 90 ? 15 : xmax - xmin <= 180 ? 30 : 60;
  for (let x = xmin; x <= xmax; x += step) {
    g.append(s('line', { x1: X(x), x2: X(x), y1: T, y2: H - B, stroke: '#eee' }));
    g.append(s('text', { x: X(x), y: H - B + 13, 'text-anchor': 'middle' }, `${x}°`));
  }
  for (let k = 0; k <= 4; k++) {
    const y = ymin + ((ymax - ymin) * k) / 4;
    g.append(s('line', { x1: L, x2: W - Rm, y1: Y(y), y2: Y(y), stroke: '#eee' }));
    g.append(s('text', { x: L - 4, y: Y(y) + 3, 'text-anchor': 'end' }, fmt(y, 3)));
  }
  g.append(s('text', { x: (L + W) / 2, y: H - 4, 'text-anchor': 'middle', 'font-size': 11 }, xlabel));
  g.append(s('text', { x: 12, y: (T + H - B) / 2, 'text-anchor': 'middle', 'font-size': 11, transform: `rotate(-90 12 ${(T + H - B) / 2})` }, ylabel));
  svg.append(s('rect', { x: L, y: T, width: W - L - Rm, height: H - T - B, fill: 'none', stroke: '#bbb' }));
  for (const m of marks) {
    svg.append(s('line', { x1: X(m.x), x2: X(m.x), y1: T, y2: H - B, stroke: '#999', 'stroke-dasharray': '3 3' }));
    svg.append(s('text', { x: X(m.x) + 3, y: T + 12, 'font-size': 10, fill: '#555' }, `${m.label} ${m.x.toFixed(1)}°`));
  }
  for (const se of series) {
    let d = '';
    se.x.forEach((x, i) => { if (Number.isFinite(se.y[i])) d += (d ? 'L' : 'M') + X(x).toFixed(2) + ',' + Y(se.y[i]).toFixed(2); });
    svg.append(s('path', { d, fill: 'none', stroke: se.color, 'stroke-width': 2, 'stroke-dasharray': se.dash || null, class: 'curve', 'data-mat': se.id }));
  }
  return {
    pick(evt) {
      const r = svg.getBoundingClientRect();
      const x = xmin + ((((evt.clientX - r.left) / r.width) * W - L) / (W - L - Rm)) * (xmax - xmin);
      return x >= xmin && x <= xmax ? { x } : null;
    },
  };
}

function niceCeil(x) {
  const e = 10 ** Math.floor(Math.log10(x));
  for (const m of [1, 1.2, 1.5, 2, 2.5, 3, 4, 5, 6, 8, 10]) if (m * e >= x) return m * e;
  return 10 * e;
}

/** 3D lobe on a canvas: meshes [{color, theta[], phi[], val[i][j]}], view {yaw, pitch, zoom} (degrees). */
export function lobe3d(canvas, meshes, view, { thetaI, phiI, log, full }) {
  const W = canvas.width, H = canvas.height, g = canvas.getContext('2d');
  g.fillStyle = '#fff'; g.fillRect(0, 0, W, H);
  const yaw = (view.yaw * Math.PI) / 180, pitch = (view.pitch * Math.PI) / 180;
  const cy_ = Math.cos(yaw), sy = Math.sin(yaw), cp = Math.cos(pitch), sp = Math.sin(pitch);
  const S = Math.min(W, H) * 0.42 * view.zoom, ox = W / 2, oy = full ? H / 2 : H * 0.68;
  const proj = ([x, y, z]) => {
    const x1 = cy_ * x - sy * y, y1 = sy * x + cy_ * y;  // yaw about the normal
    const z2 = cp * z - sp * y1;                          // pitch: tilt toward the viewer
    return [ox + S * x1, oy - S * z2];
  };
  const line = (a, b, color, w = 1) => { const p = proj(a), q = proj(b); g.strokeStyle = color; g.lineWidth = w; g.beginPath(); g.moveTo(p[0], p[1]); g.lineTo(q[0], q[1]); g.stroke(); };
  // the surface: a disc with a grid
  g.strokeStyle = '#ccc'; g.lineWidth = 1; g.beginPath();
  for (let k = 0; k <= 64; k++) { const a = (k / 64) * 2 * Math.PI; const p = proj([Math.cos(a), Math.sin(a), 0]); k ? g.lineTo(p[0], p[1]) : g.moveTo(p[0], p[1]); }
  g.stroke();
  line([-1, 0, 0], [1, 0, 0], '#ddd'); line([0, -1, 0], [0, 1, 0], '#ddd');
  line([0, 0, 0], [0, 0, 1.05], '#999');
  const lab = (p, t, c) => { const q = proj(p); g.fillStyle = c; g.font = '11px sans-serif'; g.fillText(t, q[0] + 3, q[1]); };
  lab([0, 0, 1.08], 'N', '#777'); lab([1.05, 0, 0], 'x (tangent)', '#aaa');
  let vmax = 0;
  for (const m of meshes) for (const row of m.val) for (const v of row) if (Number.isFinite(v) && v > vmax) vmax = v;
  const sc = scaler(vmax, log);
  const picked = [];  // projected vertices, for the readout under the cursor
  for (const m of meshes) {
    const P = m.theta.map((t, i) => m.phi.map((p, j) => {
      const r = sc.r(m.val[i][j]) || 0, th = (t * Math.PI) / 180, ph = (p * Math.PI) / 180;
      return proj([r * Math.sin(th) * Math.cos(ph), r * Math.sin(th) * Math.sin(ph), r * Math.cos(th)]);
    }));
    g.strokeStyle = m.color; g.globalAlpha = 0.55; g.lineWidth = 1;
    g.beginPath();
    for (let i = 0; i < P.length; i++) for (let j = 0; j < P[i].length; j++) {
      const p = P[i][j];
      if (j) g.lineTo(p[0], p[1]); else g.moveTo(p[0], p[1]);
    }
    for (let j = 0; j < P[0].length; j += 2) for (let i = 0; i < P.length; i++) {
      const p = P[i][j];
      if (i) g.lineTo(p[0], p[1]); else g.moveTo(p[0], p[1]);
    }
    g.stroke(); g.globalAlpha = 1;
    P.forEach((row, i) => row.forEach((q, j) => picked.push({ x: q[0], y: q[1], mesh: m, i, j })));
  }
  for (const m of meshes) for (const dl of m.deltas || []) {
    if (dl.enters) continue;  // light entering a medium leaves elsewhere: no direction to draw
    // an ideal (delta) lobe: a spike toward its direction, length by its energy
    const len = 0.35 + 0.6 * Math.min(1, dl.e);
    line([0, 0, 0], dl.wi.map((x) => len * x), m.color, 4);
    lab(dl.wi.map((x) => len * x), `δ energy ${fmt(dl.e, 3)}`, m.color);
  }
  const ti = (thetaI * Math.PI) / 180, pi = (phiI * Math.PI) / 180;
  const Ld = [Math.sin(ti) * Math.cos(pi), Math.sin(ti) * Math.sin(pi), Math.cos(ti)];
  line(Ld.map((x) => 1.15 * x), [0, 0, 0], LIGHT, 2.5); lab(Ld.map((x) => 1.18 * x), 'light', '#a87400');
  line([0, 0, 0], [-Ld[0] * 1.1, -Ld[1] * 1.1, Ld[2] * 1.1], '#bbb', 1);
  g.fillStyle = '#777'; g.font = '11px sans-serif';
  g.fillText(`scale: outer ring ${sc.label(1)} sr⁻¹${log ? ' (log, 3 decades)' : ''} · drag to rotate, wheel to zoom`, 8, H - 8);
  return {
    /** The mesh vertex nearest to a mouse event (within 12 px), or null. */
    pick(evt) {
      const r = canvas.getBoundingClientRect();
      const x = ((evt.clientX - r.left) / r.width) * W, y = ((evt.clientY - r.top) / r.height) * H;
      let best = null, bd = 144;
      for (const q of picked) { const d = (q.x - x) ** 2 + (q.y - y) ** 2; if (d < bd && (q.i > 0 || q.j === 0)) { bd = d; best = q; } }
      return best;
    },
  };
}

/** An RGB float image (rows × cols × 3 nested lists or Float32Array) to canvas pixels. */
export function imageToCanvas(canvas, w, h, get, map) {
  canvas.width = w; canvas.height = h;
  const g = canvas.getContext('2d');
  const im = g.createImageData(w, h);
  for (let y = 0; y < h; y++) for (let x = 0; x < w; x++) {
    const v = get(x, y), o = 4 * (y * w + x);
    if (!v || !Number.isFinite(v[0])) { const c = ((x >> 2) + (y >> 2)) & 1 ? 235 : 220; im.data[o] = im.data[o + 1] = im.data[o + 2] = c; im.data[o + 3] = 255; continue; }
    const c = map(v);
    im.data[o] = c[0]; im.data[o + 1] = c[1]; im.data[o + 2] = c[2]; im.data[o + 3] = 255;
  }
  g.putImageData(im, 0, 0);
}

export const toneRGB = (scale, log) => (v) => v.map((x) => {
  let q = log ? Math.max(0, 1 + Math.log10(Math.max(x, 1e-12) * scale) / 3) : Math.max(0, x * scale);
  return Math.round(255 * toSRGB(Math.min(1, q)));
});

/** Linear tone map with exposure `scale` and display gamma `gamma` (the slice image's other mode). */
export const gammaTone = (scale, gamma) => (v) => v.map((x) => Math.round(255 * Math.pow(Math.min(1, Math.max(0, x * scale)), 1 / gamma)));

export const diverging = (scale) => (v) => {
  const q = Math.max(-1, Math.min(1, v[0] * scale));
  // blue (B larger) - white - red (A larger)
  return q >= 0 ? [255, Math.round(255 * (1 - q)), Math.round(255 * (1 - q))] : [Math.round(255 * (1 + q)), Math.round(255 * (1 + q)), 255];
};
