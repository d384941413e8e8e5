// pgmotion serve: the page. Plain ES module; the server computes joint
// positions and poses, the page only draws and plays them. Frames are
// numbered from 1 on the page, in links and in the API, as pose[]
// subscripts are in SQL; the drawing code indexes them from 0.
import { Camera, Figure, stripImage, drawStrip, fires } from './view.js';

const $ = id => document.getElementById(id);
const state = {
  info: null,
  query: null,      // {kind: 'clip'|'upload', id, motion}
  views: [],        // [{figure, el, mini, img}]
  camera: new Camera(),
  t: 0, playing: false, speed: 1, last: null,
  queryImg: null,
};

function setState(s) { document.body.dataset.state = s; }

function showError(msg) {
  const e = $('error');
  if (msg) { e.textContent = msg; e.hidden = false; } else { e.textContent = ''; e.hidden = true; }
}

async function api(path, opts) {
  let resp;
  try { resp = await fetch(path, opts); } catch (e) { throw new Error(`the server does not answer (${e.message})`); }
  let body;
  try { body = await resp.json(); } catch (e) { throw new Error(`${path}: HTTP ${resp.status}, not JSON`); }
  if (!resp.ok) throw new Error(body.error || `HTTP ${resp.status}`);
  return body;
}

function el(tag, attrs = {}, ...kids) {
  const e = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs)) {
    if (k === 'class') e.className = v; else if (k.startsWith('data-')) e.setAttribute(k, v); else e[k] = v;
  }
  for (const k of kids) e.append(k);
  return e;
}

// ---------------------------------------------------------------- library

let listTimer = null;
function filterParams() {
  const p = new URLSearchParams();
  if ($('f-name').value.trim()) p.set('name', $('f-name').value.trim());
  if ($('f-label').value) p.set('label', $('f-label').value);
  for (const c of state.info.columns) {
    const v = $(`f-m-${c}`).value.trim();
    if (v) p.set(`m.${c}`, v);
  }
  return p;
}

async function loadClips() {
  const p = filterParams(); p.set('limit', '500');
  try {
    const r = await api(`/api/clips?${p}`);
    const ul = $('clips'); ul.replaceChildren();
    for (const c of r.clips) {
      const meta = state.info.columns.map(k => c.meta[k]).filter(v => v != null).join(' · ');
      const li = el('li', { 'data-id': c.id, 'data-label': c.label ?? '', title: `${c.name ?? ''} (clip ${c.id}, ${c.label ?? 'no label'}, ${c.frames} frames${meta ? ', ' + meta : ''})` },
        el('span', {}, c.name ?? `clip ${c.id}`), el('span', { class: 'lab' }, c.label ?? ''));
      if (state.query && state.query.kind === 'clip' && state.query.id === c.id) li.classList.add('current');
      li.addEventListener('click', () => pickClip(c.id));
      ul.append(li);
    }
    $('count').textContent = `${r.total} clip${r.total === 1 ? '' : 's'}${r.total > r.clips.length ? `, first ${r.clips.length} shown` : ''}`;
  } catch (e) { showError(`Listing clips: ${e.message}`); }
}

// ---------------------------------------------------------------- query

async function pickClip(id, range, autoSearch = true) {
  showError('');
  try {
    const m = await api(`/api/motion?clip=${encodeURIComponent(id)}`);
    setQuery({ kind: 'clip', id: Number(id), motion: m, name: m.name, label: m.clip && m.clip.label }, range);
    for (const li of $('clips').children) li.classList.toggle('current', li.dataset.id === String(id));
    if (autoSearch) await search();
  } catch (e) { showError(`Clip ${id}: ${e.message}`); }
}

function setQuery(q, range) {
  state.query = q;
  const n = q.motion.frames;
  $('q-from').max = $('q-to').max = n;
  $('q-from').value = range && range[0] != null ? range[0] : '';
  $('q-to').value = range && range[1] != null ? range[1] : '';
  $('q-from').placeholder = '1'; $('q-to').placeholder = String(n);
  const what = q.kind === 'upload' ? 'dropped file' : `clip ${q.id}`;
  $('query-name').textContent = `Query: ${q.name} (${what}${q.label ? ', ' + q.label : ''}; ${n} frames at ${q.motion.frame_rate} Hz, ${q.motion.info.mapping} rig)`;
  $('search').disabled = false;
  state.queryImg = stripImage(q.motion.poses, state.info.features.length);
  $('features').hidden = false;
}

// [first, last] as typed (1-based, null when empty), then the frames to
// play, 0-based.
function queryRange() {
  const n = state.query.motion.frames;
  const a = $('q-from').value === '' ? null : Number($('q-from').value);
  const b = $('q-to').value === '' ? null : Number($('q-to').value);
  return [a, b, Math.max(0, (a ?? 1) - 1), Math.min(b ?? n, n) - 1];
}

function searchParams(extra = {}) {
  const q = state.query, p = new URLSearchParams();
  p.set(q.kind, q.kind === 'upload' ? q.id : String(q.id));
  const [a, b] = queryRange();
  if (a != null) p.set('from', a);
  if (b != null) p.set('to', b);
  p.set('top', $('q-top').value || '6');
  if ($('q-locate').checked) p.set('locate', '1');
  for (const [k, v] of Object.entries(extra)) p.set(k, v);
  return p;
}

// A link to frames [a, b] (1-based; null: to the start or end) of a
// library clip (or, with kind 'upload', a dropped BVH) as a BVH file.
function excerptHref(id, a, b, kind = 'clip') {
  const p = new URLSearchParams({ [kind]: String(id) });
  if (a != null) p.set('from', a);
  if (b != null) p.set('to', b);
  return `/api/excerpt?${p}`;
}

function updateLinks() {
  const p = searchParams();
  for (const [id, fmt] of [['export-csv', 'csv'], ['export-json', 'json']]) {
    const q = new URLSearchParams(p); q.set('format', fmt);
    $(id).href = `/api/search?${q}`; $(id).classList.remove('off');
  }
  // The query's frames as a BVH: a library clip, or a dropped BVH (not an
  // ASF+AMC motion, which has no BVH to cut).
  const q = state.query, [a, b] = queryRange();
  if (q.kind === 'clip' || q.motion.info.format === 'bvh') {
    $('export-bvh').href = excerptHref(q.id, a, b, q.kind); $('export-bvh').classList.remove('off');
  } else { $('export-bvh').href = '#'; $('export-bvh').classList.add('off'); }
  const h = new URLSearchParams(p);
  const f = filterParams();
  for (const [k, v] of f) h.set(`f.${k}`, v);
  const url = `${location.pathname}#${h}`;
  history.replaceState(null, '', url);
  $('share').href = url; $('share').classList.remove('off');
}

async function search() {
  if (!state.query) return;
  const [a, b, first, last] = queryRange();
  if (a != null && b != null && a > b) { showError(`The first frame (${a}) is after the last (${b}).`); return; }
  if ((a != null && a < 1) || (b != null && b < 1)) { showError('Frames are numbered from 1.'); return; }
  setState('searching');
  showError('');
  $('status').textContent = 'searching…';
  try {
    const r = await api(`/api/search?${searchParams()}`);
    const motions = await Promise.all(r.results.map(res =>
      api(`/api/motion?clip=${res.id}`).catch(e => ({ error: e.message }))));
    buildViews(r.results, motions, [first, last]);
    updateLinks();
    $('status').textContent = r.query.locate
      ? `${r.results.length} stretches of takes from ${r.index} (motion_locate)`
      : `${r.results.length} results from ${r.index}`;
    setState('results');
  } catch (e) {
    showError(`Search: ${e.message}`);
    $('status').textContent = 'search failed';
    setState('error');
  }
}

function fmtScore(s) { return Math.abs(s) < 5e-5 ? '0.0000' : s.toFixed(4); }

function buildViews(results, motions, range) {
  const box = $('viewers'); box.replaceChildren();
  state.views = [];
  const add = (motion, cls, title, sub, attrs, rng, bvh) => {
    const fig = el('canvas', { class: 'fig' }), mini = el('canvas', { class: 'mini' });
    const card = el('div', { class: `viewer ${cls}`, ...attrs }, el('h3', { title }, title), el('div', { class: 'sub', title: sub }, sub));
    if (bvh) card.append(el('a', { class: 'bvh', href: bvh, title: 'this clip as a BVH file' }, 'BVH'));
    box.append(card);
    if (motion.error) { card.append(el('div', { class: 'msg' }, motion.error)); return; }
    card.append(fig, mini);
    const figure = new Figure(fig, motion, state.info, state.camera, rng);
    const img = stripImage(motion.poses, state.info.features.length);
    state.views.push({ figure, el: card, mini, img, range: rng });
    orbit(fig);
  };
  const q = state.query;
  add(q.motion, 'query', `Query: ${q.name}`, `frames ${range[0] + 1}–${range[1] + 1} of ${q.motion.frames}${q.label ? ' · ' + q.label : ''}`,
    { 'data-role': 'query' }, range);
  results.forEach((res, i) => {
    const meta = state.info.columns.map(k => res.meta[k] != null ? `${k}: ${res.meta[k]}` : null).filter(Boolean).join(' · ');
    // A located stretch (motion_locate): played alone, highlighted on the
    // take's strip; its BVH is the stretch.
    const located = res.from != null;
    const attrs = { 'data-role': 'result', 'data-rank': res.rank, 'data-clip-id': res.id, 'data-label': res.label ?? '', 'data-score': res.score };
    if (located) { attrs['data-from'] = res.from; attrs['data-to'] = res.to; }
    add(motions[i], located ? 'located' : '', `#${res.rank} ${res.name ?? 'clip ' + res.id}`,
      `${located ? `frames ${res.from}–${res.to} of ${res.frames} · ` : ''}${res.label ?? 'no label'} · score ${fmtScore(res.score)}${meta ? ' · ' + meta : ''}`,
      attrs, located ? [res.from - 1, res.to - 1] : null,
      located ? excerptHref(res.id, res.from, res.to) : excerptHref(res.id, null, null));
  });
  state.t = 0;
  $('play').disabled = $('scrub').disabled = state.views.length === 0;
  render();
}

function totalDuration() {
  return Math.max(1e-6, ...state.views.map(v => v.figure.duration()));
}

function render() {
  const T = totalDuration();
  for (const v of state.views) {
    const f = v.figure.frameAt(state.t);
    v.figure.draw(f);
    v.el.dataset.frame = f + 1;
    drawStrip(v.mini, v.img, f, null, v.range);
  }
  const qv = state.views[0];
  if (qv && state.queryImg) {
    const f = qv.figure.frame;
    const strip = $('strip');
    strip.style.height = `${state.info.features.length * 12}px`;
    drawStrip(strip, state.queryImg, f, state.info.features, qv.range);
    const p = state.query.motion.poses[f] ?? 0;
    const on = state.info.features.filter((_, i) => fires(p, i));
    $('firing').replaceChildren(`frame ${f + 1}: `, ...(on.length ? on.map(n => el('span', {}, n)) : ['no feature holds']));
  }
  $('scrub').value = Math.round((state.t / T) * 1000);
  $('time').textContent = `${state.t.toFixed(2)} s / ${T.toFixed(2)} s${qv ? ` · query frame ${qv.figure.frame + 1}` : ''}`;
}

function tick(now) {
  if (!state.playing) { state.last = null; return; }
  if (state.last != null) {
    state.t += ((now - state.last) / 1000) * state.speed;
    const T = totalDuration();
    if (state.t >= T) state.t %= T;
  }
  state.last = now;
  render();
  requestAnimationFrame(tick);
}

function setPlaying(on) {
  state.playing = on && state.views.length > 0;
  $('play').textContent = state.playing ? '❚❚ Pause' : '▶ Play';
  document.body.dataset.playing = state.playing ? '1' : '0';
  if (state.playing) requestAnimationFrame(tick);
}

function orbit(canvas) {
  let drag = null;
  canvas.addEventListener('pointerdown', e => { drag = [e.clientX, e.clientY]; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener('pointermove', e => {
    if (!drag) return;
    const c = state.camera;
    c.yaw += (e.clientX - drag[0]) * 0.01;
    c.pitch = Math.max(-1.4, Math.min(1.4, c.pitch + (e.clientY - drag[1]) * 0.01));
    drag = [e.clientX, e.clientY];
    if (!state.playing) render();
  });
  canvas.addEventListener('pointerup', () => { drag = null; });
  canvas.addEventListener('wheel', e => {
    e.preventDefault();
    state.camera.zoom = Math.max(0.3, Math.min(4, state.camera.zoom * Math.exp(-e.deltaY * 0.001)));
    if (!state.playing) render();
  }, { passive: false });
}

// ---------------------------------------------------------------- upload

async function uploadFiles(files) {
  showError('');
  files = [...files];
  const ext = f => f.name.toLowerCase().split('.').pop();
  const bvh = files.filter(f => ext(f) === 'bvh'), asf = files.filter(f => ext(f) === 'asf'), amc = files.filter(f => ext(f) === 'amc');
  let body, name, asfLen = null;
  if (bvh.length === 1 && files.length === 1) {
    body = bvh[0]; name = bvh[0].name;
  } else if (asf.length === 1 && amc.length === 1 && files.length === 2) {
    const a = new Uint8Array(await asf[0].arrayBuffer()), m = new Uint8Array(await amc[0].arrayBuffer());
    const both = new Uint8Array(a.length + m.length); both.set(a); both.set(m, a.length);
    body = both; name = amc[0].name; asfLen = a.length;
  } else if (amc.length === 1 && files.length === 1) {
    showError(`${amc[0].name}: an AMC motion needs its ASF skeleton: drop both files together.`); return;
  } else {
    showError(`Drop one .bvh file, or one .asf skeleton with one .amc motion (got: ${files.map(f => f.name).join(', ') || 'nothing'}).`);
    return;
  }
  const size = body.size ?? body.length;
  if (size > state.info.max_upload) {
    showError(`${name} is ${(size / 1048576).toFixed(1)} MiB, over the server's limit of ${(state.info.max_upload / 1048576).toFixed(0)} MiB.`);
    return;
  }
  const p = new URLSearchParams({ name });
  if (asfLen != null) p.set('asf', asfLen);
  $('status').textContent = `reading ${name}…`;
  try {
    const u = await api(`/api/upload?${p}`, { method: 'POST', body, headers: { 'Content-Type': 'application/octet-stream' } });
    const m = await api(`/api/motion?upload=${u.upload}`);
    for (const li of $('clips').children) li.classList.remove('current');
    setQuery({ kind: 'upload', id: u.upload, motion: m, name: u.name });
    await search();
  } catch (e) {
    showError(e.message.startsWith(name) ? `Cannot use ${e.message}` : `Cannot use ${name}: ${e.message}`);
    $('status').textContent = 'upload refused';
    setState('error');
  }
}

function setupDrop() {
  // A drop anywhere on the page counts; the drop zone lights up.
  const d = $('drop'), b = document.body;
  b.addEventListener('dragover', e => { e.preventDefault(); d.classList.add('over'); });
  b.addEventListener('dragleave', e => { if (e.target === b || e.target === d) d.classList.remove('over'); });
  b.addEventListener('drop', e => {
    e.preventDefault(); d.classList.remove('over');
    if (e.dataTransfer && e.dataTransfer.files.length) uploadFiles(e.dataTransfer.files);
  });
  $('file').addEventListener('change', e => { if (e.target.files.length) uploadFiles(e.target.files); e.target.value = ''; });
}

// ---------------------------------------------------------------- start

async function fromHash() {
  const h = new URLSearchParams(location.hash.slice(1));
  for (const [k, v] of h) {
    if (!k.startsWith('f.')) continue;
    const f = k.slice(2);
    if (f === 'name') $('f-name').value = v;
    else if (f === 'label') $('f-label').value = v;
    else if (f.startsWith('m.') && $(`f-m-${f.slice(2)}`)) $(`f-m-${f.slice(2)}`).value = v;
  }
  if (h.get('top')) $('q-top').value = h.get('top');
  $('q-locate').checked = h.get('locate') === '1';
  const range = [h.get('from'), h.get('to')].map(v => (v == null || v === '' ? null : Number(v)));
  if (h.get('clip')) await pickClip(h.get('clip'), range);
  else if (h.get('upload')) {
    try {
      const m = await api(`/api/motion?upload=${encodeURIComponent(h.get('upload'))}`);
      setQuery({ kind: 'upload', id: h.get('upload'), motion: m, name: m.name }, range);
      await search();
    } catch (e) { showError(`Shared link: ${e.message}`); }
  }
}

async function start() {
  try {
    state.info = await api('/api/info');
  } catch (e) {
    showError(`Cannot reach the database: ${e.message}`);
    $('status').textContent = 'offline';
    setState('error');
    return;
  }
  const info = state.info;
  $('status').textContent = `${info.clips} clips in ${info.table} · index ${info.index}`;
  for (const l of info.labels) $('f-label').append(el('option', { value: l.label }, `${l.label} (${l.clips})`));
  for (const c of info.columns) {
    $('f-meta').append(el('label', {}, c, el('input', { id: `f-m-${c}`, type: 'search', placeholder: `${c} contains…` })));
  }
  const relist = () => { clearTimeout(listTimer); listTimer = setTimeout(loadClips, 200); };
  for (const e of $('filters').querySelectorAll('input, select')) e.addEventListener('input', relist);
  $('search').addEventListener('click', search);
  for (const id of ['q-from', 'q-to', 'q-top']) $(id).addEventListener('keydown', e => { if (e.key === 'Enter') search(); });
  $('q-locate').addEventListener('change', () => { if (state.query) search(); });
  $('play').addEventListener('click', () => setPlaying(!state.playing));
  $('speed').addEventListener('change', e => { state.speed = Number(e.target.value); });
  $('scrub').addEventListener('input', e => { state.t = (Number(e.target.value) / 1000) * totalDuration(); render(); });
  document.addEventListener('keydown', e => {
    if (e.key === ' ' && e.target === document.body) { e.preventDefault(); setPlaying(!state.playing); }
  });
  window.addEventListener('resize', () => { if (!state.playing) render(); });
  // A link pasted into this tab (our own replaceState fires no hashchange).
  window.addEventListener('hashchange', () => { setPlaying(false); fromHash(); });
  for (const id of ['export-csv', 'export-json', 'export-bvh', 'share']) $(id).classList.add('off');
  setupDrop();
  await fromHash();
  await loadClips();
  if (document.body.dataset.state === 'loading') setState('ready');
}

start();
