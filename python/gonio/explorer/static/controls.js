// Controls generated from a model's parameter declarations (gonio.models()).
import { el, fmt, hexToLinear, linearToHex } from './util.js';

let CTX = null;  // {models, materials: {ior}, files: () => [...], upload: async (file, model, param) => ref}
export function setContext(ctx) { CTX = ctx; }

export function modelByName(name) { return CTX.models.find((m) => m.name === name); }

// The file formats each file model reads (by the extensions gonio's readers recognise): the file
// menu lists only those, and a fresh material takes the first matching file, not any file.
const FORMATS = { measured: ['.bsdf'], merl: ['.binary'], tabulated: ['.gbtf'], btf: ['.gbtf'] };

/** The files (data folder and uploads) that model `name` can read. */
export function filesFor(name) {
  const ext = FORMATS[name];
  const fs = CTX.files();
  return ext ? fs.filter((f) => ext.some((e) => f.name.toLowerCase().endsWith(e))) : fs;
}

/** A fresh dictionary for a model: its type plus what must be chosen (files, nested BSDFs). */
export function freshDict(name) {
  const m = modelByName(name);
  const d = { type: name };
  for (const p of m.params) {
    if (p.kind === 'file' && p.default === null) {
      const f = filesFor(name)[0];
      if (f) d[p.name] = f.ref;
    }
    if (p.kind === 'bsdf' && p.default === null) d[p.name] = { type: 'diffuse' };
  }
  for (const k of nestedSlots(m)) if (!(k in d)) d[k] = { type: 'diffuse' };
  return d;
}

/** Names of the unnamed nested BSDF slots a model takes (Mitsuba's children). */
function nestedSlots(m) {
  const named = m.params.filter((p) => p.kind === 'bsdf').length;
  const out = [];
  for (let i = named; i < (m.nested || 0); i++) out.push('bsdf' + (i + 1));
  return out;
}

/**
 * Build the editor of dictionary `d` into `root`. `onChange(d, final)` is
 * called with the (mutated) dictionary; final=false while a slider moves.
 */
export function buildEditor(root, d, onChange, depth = 0) {
  root.replaceChildren();
  const m = modelByName(d.type);
  if (!m) { root.append(el('p', { class: 'error' }, `unknown model '${d.type}'`)); return; }
  for (const p of m.params) root.append(paramControl(p, d, onChange, depth));
  for (const slot of nestedSlots(m)) {
    root.append(paramControl({ name: slot, kind: 'bsdf', default: null, doc: 'nested BSDF' }, d, onChange, depth));
  }
}

function paramControl(p, d, onChange, depth) {
  const wrap = el('div', { class: 'param', 'data-param': p.name, title: p.doc });
  const optional = p.default === null && !['file', 'bsdf'].includes(p.kind);
  const present = d[p.name] !== undefined;
  const label = el('span', {}, p.name);
  const set = (v, final = true) => {
    if (v === undefined) delete d[p.name]; else d[p.name] = v;
    onChange(d, final);
  };
  let input;
  const cur = present ? d[p.name] : p.default;
  switch (p.kind) {
    case 'float': case 'int': {
      const step = p.kind === 'int' ? 1 : (p.ui_max - p.ui_min) / 1000;
      const x = typeof cur === 'number' ? cur : (p.ui_min + p.ui_max) / 2;
      const range = el('input', { type: 'range', min: p.ui_min, max: p.ui_max, step, value: x, 'aria-label': p.name });
      const num = el('input', { type: 'number', min: p.min, max: p.max, step, value: +x.toPrecision(5), class: 'num' });
      range.addEventListener('input', () => { num.value = +(+range.value).toPrecision(5); num.setCustomValidity(''); num.classList.remove('invalid'); set(+range.value, false); });
      range.addEventListener('change', () => set(+range.value, true));
      num.addEventListener('change', () => {
        // a number input hands "abc" over as "": refuse it (and out-of-range values) visibly, keep the value
        const v = num.value.trim() === '' ? NaN : +num.value;
        const why = !Number.isFinite(v) ? `${p.name}: not a number` : v < p.min || v > p.max ? `${p.name} must be in [${p.min}, ${p.max}]`
          : p.kind === 'int' && !Number.isInteger(v) ? `${p.name} must be an integer` : '';
        num.setCustomValidity(why);
        num.classList.toggle('invalid', !!why);
        num.title = why || '';
        if (why) { num.reportValidity(); CTX.refuse && CTX.refuse(why); return; }
        range.value = v; set(v, true);
      });
      input = [range, num];
      break;
    }
    case 'rgb': {
      let v = Array.isArray(cur) ? cur.slice() : typeof cur === 'number' ? [cur, cur, cur] : [0.5, 0.5, 0.5];
      if (p.ui_max <= 1) {
        const pick = el('input', { type: 'color', value: linearToHex(v), 'aria-label': p.name });
        const txt = el('span', { class: 'rgbtxt' }, v.map((x) => fmt(x, 2)).join(' '));
        pick.addEventListener('input', () => { v = hexToLinear(pick.value); txt.textContent = v.map((x) => fmt(x, 2)).join(' '); set(v, false); });
        pick.addEventListener('change', () => set(hexToLinear(pick.value), true));
        input = [pick, txt];
      } else {
        const nums = v.map((x, i) => {
          const n = el('input', { type: 'number', min: p.min, max: p.max, step: 0.01, value: +(+x).toPrecision(4), 'aria-label': `${p.name} ${'RGB'[i]}` });
          n.addEventListener('change', () => { v[i] = +n.value; set(v.slice(), true); });
          return n;
        });
        input = [el('span', { class: 'rgb3' }, ...nums), el('span')];
      }
      break;
    }
    case 'bool': {
      const c = el('input', { type: 'checkbox', 'aria-label': p.name });
      c.checked = !!cur;
      c.addEventListener('change', () => set(c.checked));
      input = [c, el('span')];
      break;
    }
    case 'enum': {
      const sel = el('select', { 'aria-label': p.name }, ...p.options.map((o) => el('option', { value: o, selected: o === cur }, o)));
      sel.addEventListener('change', () => set(sel.value));
      input = [sel, el('span')];
      break;
    }
    case 'ior': {
      const names = Object.entries(CTX.materials.ior).sort((a, b) => a[1] - b[1]);
      const sel = el('select', { 'aria-label': p.name },
        ...names.map(([n, x]) => el('option', { value: n, selected: n === cur }, `${n} (${+x.toPrecision(5)})`)),
        el('option', { value: '__num', selected: typeof cur === 'number' }, 'a number…'));
      const num = el('input', { type: 'number', min: p.min, max: p.max, step: 0.01, value: typeof cur === 'number' ? cur : CTX.materials.ior[cur] ?? 1.5, class: 'num' });
      num.hidden = typeof cur !== 'number';
      sel.addEventListener('change', () => { num.hidden = sel.value !== '__num'; set(sel.value === '__num' ? +num.value : sel.value); });
      num.addEventListener('change', () => set(+num.value));
      input = [sel, num];
      break;
    }
    case 'file': {
      const sel = el('select', { 'aria-label': p.name });
      const fill = (now) => {
        const fs = filesFor(d.type);
        sel.replaceChildren(el('option', { value: '' }, fs.length ? 'choose a file…' : `no ${(FORMATS[d.type] || ['']).join('/')} files: upload one`),
          ...fs.map((f) => el('option', { value: f.ref, selected: f.ref === now }, f.name + (f.ref.startsWith('upload:') ? ' (uploaded)' : ''))));
      };
      fill(cur);
      sel.addEventListener('change', () => set(sel.value || undefined));
      const fileIn = el('input', { type: 'file', hidden: true, 'aria-label': `upload ${p.name}`, accept: (FORMATS[d.type] || []).join(',') || undefined });
      const up = el('button', { type: 'button', title: 'upload a measured file from this computer' }, 'Upload…');
      up.addEventListener('click', () => fileIn.click());
      fileIn.addEventListener('change', async () => {
        const f = fileIn.files[0];
        if (!f) return;
        up.textContent = 'uploading…';
        try {
          const ref = await CTX.upload(f, d.type, p.name);
          fill(ref); set(ref);
        } catch (e) { alert(`Upload failed: ${e.message}`); }
        up.textContent = 'Upload…';
      });
      input = [sel, el('span', {}, up, fileIn)];
      break;
    }
    case 'bsdf': {
      const inner = typeof cur === 'object' && cur ? cur : { type: 'diffuse' };
      if (!present) d[p.name] = inner;
      const box = el('div', { class: 'nested' });
      const sel = el('select', { 'aria-label': p.name }, ...CTX.models.map((mm) => el('option', { value: mm.name, selected: mm.name === inner.type }, mm.name)));
      const sub = el('div');
      sel.addEventListener('change', () => {
        d[p.name] = freshDict(sel.value);
        buildEditor(sub, d[p.name], (_, final) => onChange(d, final), depth + 1);
        onChange(d, true);
      });
      if (depth < 2) buildEditor(sub, inner, (_, final) => onChange(d, final), depth + 1);
      box.append(sub);
      wrap.append(el('label', { class: 'ctl' }, label, sel, el('span')), box);
      return wrap;
    }
    default: {
      const t = el('input', { type: 'text', value: cur ?? '', 'aria-label': p.name });
      t.addEventListener('change', () => set(t.value || undefined));
      input = [t, el('span')];
    }
  }
  const row = el('label', { class: 'ctl' }, label, ...input);
  if (optional) {
    const on = el('input', { type: 'checkbox', title: 'set this optional parameter', 'aria-label': `set ${p.name}` });
    on.checked = present;
    const enable = () => {
      for (const i of input) {
        i.disabled = !on.checked;
        i.querySelectorAll('input').forEach((x) => { x.disabled = !on.checked; });
      }
    };
    enable();
    on.addEventListener('change', () => {
      enable();
      set(on.checked ? readValue(p, input) : undefined);
    });
    label.prepend(on);
  }
  wrap.append(row, el('div', { class: 'pdoc' }, p.doc + (optional ? ' (optional: tick to set)' : '')));
  return wrap;
}

function readValue(p, input) {
  if (p.kind === 'float' || p.kind === 'int') return +input[0].value;
  if (p.kind === 'rgb') {
    if (input[0].type === 'color') return hexToLinear(input[0].value);
    return [...input[0].querySelectorAll('input')].map((n) => +n.value);
  }
  return undefined;
}
