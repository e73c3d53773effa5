// metro's HTML report (html_report.cpp writes the page around it): the figures from the
// report's JSON, the histograms as SVG, the pivot in WebGL (three.js r111) coloured by its
// error with the same ramps as metro's --color, and the worst regions.
(function () {
  'use strict';
  const $ = (id) => document.getElementById(id);
  const data = (id) => JSON.parse($(id).textContent);
  const report = data('report'), hist = data('histogram-data'), regionData = data('region-data');
  const info = data('mesh-info');
  const SVG = 'http://www.w3.org/2000/svg';

  function bytes(id) {
    const s = atob($(id).textContent.trim());
    const b = new Uint8Array(s.length);
    for (let i = 0; i < s.length; i++) b[i] = s.charCodeAt(i);
    return b.buffer;
  }
  // As the text report: 6 significant digits; counts whole.
  function fmt(v) {
    if (v === null || v === undefined) return '\u2014';
    if (typeof v === 'boolean') return v ? 'yes' : 'no';
    if (typeof v !== 'number') return String(v);
    if (Number.isInteger(v) && Math.abs(v) < 1e15) return v.toLocaleString('en-US');
    return String(parseFloat(v.toPrecision(6)));
  }
  function el(tag, text, cls) {
    const e = document.createElement(tag);
    if (text !== undefined) e.textContent = text;
    if (cls) e.className = cls;
    return e;
  }
  // A table cell; a number carries its JSON key and exact value.
  function cell(key, v) {
    const td = el('td', fmt(v));
    if (typeof v === 'number') {
      td.dataset.key = key;
      td.dataset.value = String(v);
      td.className = 'num';
    }
    return td;
  }
  // [dotted key, value] of an object's leaves (arrays by index).
  function leaves(obj, prefix, out) {
    for (const [k, v] of Object.entries(obj || {})) {
      const key = prefix ? prefix + '.' + k : k;
      if (v !== null && typeof v === 'object') leaves(v, key, out);
      else out.push([key, v]);
    }
    return out;
  }
  function table(columns, rows) {  // columns: [[title, prefix, object]]
    const t = el('table');
    const head = el('tr');
    head.appendChild(el('th', ''));
    for (const [title] of columns) head.appendChild(el('th', title));
    t.appendChild(head);
    for (const name of rows) {
      const tr = el('tr');
      tr.appendChild(el('th', name));
      for (const [, prefix, obj] of columns) {
        const v = leaves(obj, '', []).find(([k]) => k === name);
        tr.appendChild(cell(prefix + '.' + name, v ? v[1] : undefined));
      }
      t.appendChild(tr);
    }
    return t;
  }
  function keysOf(objs) {
    const keys = [];
    for (const o of objs) for (const [k] of leaves(o, '', [])) if (!keys.includes(k)) keys.push(k);
    return keys;
  }

  // ---- figures ----
  const a = report.meshes[0], b = report.meshes[1];
  $('pair').textContent = (a.file.split('/').pop()) + ' \u2192 ' + (b.file.split('/').pop());
  $('command').textContent = data('command-line');
  const sides = [['forward', 'forward', report.forward]];
  if (report.backward) sides.push(['backward', 'backward', report.backward]);
  $('side-table').appendChild(table(sides, keysOf(sides.map((s) => s[2]))));
  if (report.hausdorff !== null && report.hausdorff !== undefined) {
    const h = el('p');
    h.appendChild(el('span', 'Hausdorff distance '));
    const v = el('span', fmt(report.hausdorff), 'num');
    v.dataset.key = 'hausdorff';
    v.dataset.value = String(report.hausdorff);
    h.appendChild(v);
    if (typeof report.hausdorff_upper === 'number') {
      h.appendChild(el('span', ', certified upper bound '));
      const u = el('span', fmt(report.hausdorff_upper), 'num');
      u.dataset.key = 'hausdorff_upper';
      u.dataset.value = String(report.hausdorff_upper);
      h.appendChild(u);
    }
    $('side-table').appendChild(h);
  }
  const meshes = [['A: ' + a.file.split('/').pop(), 'meshes.0', a], ['B: ' + b.file.split('/').pop(), 'meshes.1', b]];
  $('mesh-table').appendChild(table(meshes, keysOf([a, b])));
  for (const w of report.warnings || []) $('warnings').appendChild(el('p', 'warning: ' + w, 'warning'));

  // ---- histograms ----
  function niceTicks(lo, hi, n) {
    const span = hi - lo;
    if (!(span > 0)) return [lo];
    const raw = span / n, p = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 2.5, 5, 10].map((m) => m * p).find((s) => s >= raw);
    const out = [];
    for (let t = Math.ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) out.push(Math.abs(t) < step * 1e-9 ? 0 : t);
    return out;
  }
  function svg(tag, attrs, text) {
    const e = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs)) e.setAttribute(k, v);
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function drawHistograms() {
    const box = $('histogram-plots');
    box.textContent = '';
    const log = $('hist-log').checked, signed = $('hist-signed').checked;
    for (const side of Object.keys(hist)) {
      const h = hist[side][signed ? 'signed' : 'unsigned'];
      const W = 640, H = 280, L = 64, R = 16, T = 28, B = 44;
      const s = svg('svg', {width: W, height: H, viewBox: `0 0 ${W} ${H}`, class: 'histogram', 'data-side': side});
      const pct = h.bins.map((x) => (h.area > 0 ? (100 * x.area) / h.area : 0));
      const lo = h.bins[0].lower, hi = h.bins[h.bins.length - 1].upper;
      const top = Math.max(...pct, 1e-12);
      const minPos = Math.min(...pct.filter((v) => v > 0), top);
      const yLo = log ? Math.pow(10, Math.floor(Math.log10(minPos))) : 0;
      const yHi = log ? Math.pow(10, Math.ceil(Math.log10(top))) : top;
      const X = (v) => L + ((v - lo) / (hi - lo)) * (W - L - R);
      const Y = (v) => (log ? H - B - ((Math.log10(Math.max(v, yLo)) - Math.log10(yLo)) / (Math.log10(yHi) - Math.log10(yLo) || 1)) * (H - T - B)
                            : H - B - (v / yHi) * (H - T - B));
      s.appendChild(svg('text', {x: L, y: 16, class: 'title'}, side + ': ' + fmt(h.samples) + ' samples, % of the area per bin' + (signed ? ' (signed error)' : '')));
      h.bins.forEach((bin, i) => {
        if (!(pct[i] > 0)) return;
        const x0 = X(bin.lower), x1 = X(bin.upper), y = Y(pct[i]);
        const mid = 0.5 * (bin.lower + bin.upper);
        const c = signed ? signedColor(mid, h.top) : rampColor(mid, h.top);
        const r = svg('rect', {x: x0, y: y, width: Math.max(0.5, x1 - x0 - 0.5), height: H - B - y, fill: `rgb(${c[0]},${c[1]},${c[2]})`});
        r.appendChild(svg('title', {}, `${fmt(bin.lower)} \u2013 ${fmt(bin.upper)}: ${fmt(bin.samples)} samples, ${fmt(pct[i])}% of the area`));
        s.appendChild(r);
      });
      s.appendChild(svg('line', {x1: L, y1: H - B, x2: W - R, y2: H - B, class: 'axis'}));
      s.appendChild(svg('line', {x1: L, y1: T, x2: L, y2: H - B, class: 'axis'}));
      for (const t of niceTicks(lo, hi, 6)) {
        s.appendChild(svg('line', {x1: X(t), y1: H - B, x2: X(t), y2: H - B + 5, class: 'axis'}));
        s.appendChild(svg('text', {x: X(t), y: H - B + 18, class: 'tick', 'text-anchor': 'middle'}, fmt(t)));
      }
      const yt = log ? (() => { const o = []; for (let v = yLo; v <= yHi * 1.0001; v *= 10) o.push(v); return o; })() : niceTicks(0, yHi, 5);
      for (const t of yt) {
        s.appendChild(svg('line', {x1: L - 5, y1: Y(t), x2: L, y2: Y(t), class: 'axis'}));
        s.appendChild(svg('text', {x: L - 8, y: Y(t) + 4, class: 'tick', 'text-anchor': 'end'}, fmt(t) + '%'));
      }
      s.appendChild(svg('text', {x: (L + W - R) / 2, y: H - 6, class: 'tick', 'text-anchor': 'middle'}, signed ? 'signed error' : '|error|'));
      box.appendChild(s);
    }
    const first = box.querySelector('svg');  // (for the tests' screenshots)
    if (first) {
      const r = first.getBoundingClientRect();
      box.dataset.rect = [r.left + window.scrollX, r.top + window.scrollY, r.width, r.height].map(Math.round).join(',');
    }
  }

  // ---- colours: metro's ramps (colorize.cpp) ----
  const STOPS = [[0, 0, 255], [0, 255, 255], [0, 255, 0], [255, 255, 0], [255, 0, 0]];
  function clamp(x, lo, hi) { return Math.min(hi, Math.max(lo, x)); }
  function rampColor(e, top) {
    let t = top > 0 ? clamp(e / top, 0, 1) : 0;
    if (!isFinite(t)) t = 1;
    const x = t * 4, k = Math.min(3, Math.floor(x)), f = x - k;
    return [0, 1, 2].map((i) => Math.round(STOPS[k][i] + (STOPS[k + 1][i] - STOPS[k][i]) * f));
  }
  function signedColor(e, top) {
    let t = top > 0 ? clamp(e / top, -1, 1) : 0;
    if (!isFinite(t)) t = e > 0 ? 1 : -1;
    const m = Math.abs(t), lo = Math.round(255 * m), hi = Math.round(255 * (1 - m));
    return t < 0 ? [lo, hi, 0] : [0, hi, lo];
  }
  function legend(signed) {
    const box = $('legend');
    box.textContent = '';
    const stops = [];
    for (let i = 0; i <= 8; i++) {
      const e = signed ? info.top * (i / 4 - 1) : (info.top * i) / 8;
      const c = signed ? signedColor(e, info.top) : rampColor(e, info.top);
      stops.push(`rgb(${c[0]},${c[1]},${c[2]}) ${(100 * i) / 8}%`);
    }
    const bar = el('div', '', 'bar');
    bar.style.background = `linear-gradient(to right, ${stops.join(', ')})`;
    box.appendChild(bar);
    const labels = el('div', '', 'labels');
    labels.appendChild(el('span', fmt(signed ? -info.top : 0)));
    labels.appendChild(el('span', fmt(signed ? 0 : info.top / 2)));
    labels.appendChild(el('span', fmt(info.top)));
    box.appendChild(labels);
  }

  // ---- the view ----
  const positions = new Float32Array(bytes('mesh-positions'));
  const index = new Uint32Array(bytes('mesh-index'));
  const error = new Float32Array(bytes('mesh-error'));
  const signedError = new Float32Array(bytes('mesh-signed-error'));
  $('mesh-note').textContent = info.simplified
    ? `Simplified for the browser: ${fmt(info.faces)} of ${fmt(info.source_faces)} faces (${(100 * info.faces / info.source_faces).toPrecision(3)}%), by vertex clustering on a grid of cell ${fmt(info.cell)}; each cluster coloured by its worst error.`
    : `${info.file}: ${fmt(info.faces)} faces, ${fmt(info.vertices)} vertices, the whole mesh; a vertex coloured by the mean error of its faces.`;
  const canvas = $('canvas');
  const renderer = new THREE.WebGLRenderer({canvas: canvas, antialias: true, preserveDrawingBuffer: true});
  renderer.setPixelRatio(window.devicePixelRatio || 1);
  const scene = new THREE.Scene();
  scene.background = new THREE.Color(0x202428);
  const geometry = new THREE.BufferGeometry();
  geometry.setAttribute('position', new THREE.BufferAttribute(positions, 3));
  geometry.setIndex(new THREE.BufferAttribute(index, 1));
  const colors = new Uint8Array(positions.length);
  geometry.setAttribute('color', new THREE.BufferAttribute(colors, 3, true));
  geometry.computeVertexNormals();
  geometry.computeBoundingSphere();
  function paint(signed) {
    for (let v = 0; v < error.length; v++) {
      const e = signed ? signedError[v] : error[v];
      const c = isNaN(e) ? [128, 128, 128] : signed ? signedColor(e, info.top) : rampColor(e, info.top);
      colors[3 * v] = c[0];
      colors[3 * v + 1] = c[1];
      colors[3 * v + 2] = c[2];
    }
    geometry.attributes.color.needsUpdate = true;
    legend(signed);
  }
  const material = new THREE.MeshLambertMaterial({vertexColors: THREE.VertexColors, side: THREE.DoubleSide});
  scene.add(new THREE.Mesh(geometry, material));
  scene.add(new THREE.AmbientLight(0xffffff, 0.55));
  const sphere = geometry.boundingSphere;
  const radius = sphere && sphere.radius > 0 ? sphere.radius : 1;
  const camera = new THREE.PerspectiveCamera(40, 1, radius / 1000, radius * 100);
  const light = new THREE.DirectionalLight(0xffffff, 0.6);
  light.position.set(0.3, 0.5, 1);
  camera.add(light);
  scene.add(camera);
  const controls = new THREE.OrbitControls(camera, canvas);
  function home() {
    const c = sphere ? sphere.center : new THREE.Vector3();
    controls.target.copy(c);
    // The bounding sphere within the narrower of the two fields of view.
    const half = Math.atan(Math.tan((20 * Math.PI) / 180) * Math.min(1, camera.aspect));
    camera.position.set(c.x, c.y, c.z + (1.05 * radius) / Math.sin(half));
    camera.up.set(0, 1, 0);
    controls.update();
  }
  function render() { renderer.render(scene, camera); }
  function resize() {
    const w = canvas.clientWidth || 800, h = canvas.clientHeight || 500;
    renderer.setSize(w, h, false);
    camera.aspect = w / h;
    camera.updateProjectionMatrix();
    render();
    const r = canvas.getBoundingClientRect();  // (for the tests' screenshots)
    canvas.dataset.rect = [r.left + window.scrollX, r.top + window.scrollY, r.width, r.height].map(Math.round).join(',');
  }
  controls.addEventListener('change', render);
  window.addEventListener('resize', resize);
  // A region: the camera flies to look at it from its current direction.
  function fly(region) {
    const target = new THREE.Vector3(...region.centroid);
    const size = Math.hypot(region.hi[0] - region.lo[0], region.hi[1] - region.lo[1], region.hi[2] - region.lo[2]);
    const dist = Math.max(3 * size, 0.08 * radius);
    const dir = camera.position.clone().sub(controls.target).normalize();
    const p0 = camera.position.clone(), t0 = controls.target.clone(), p1 = target.clone().add(dir.multiplyScalar(dist));
    const start = performance.now();
    function step(now) {
      const u = Math.min(1, (now - start) / 700), s = u * u * (3 - 2 * u);
      camera.position.lerpVectors(p0, p1, s);
      controls.target.lerpVectors(t0, target, s);
      controls.update();
      if (u < 1) requestAnimationFrame(step);
    }
    requestAnimationFrame(step);
  }
  const list = $('region-list');
  $('regions-note').textContent = regionData.regions.length
    ? `Connected faces above ${fmt(regionData.threshold)} (half the forward maximum), the worst ${regionData.regions.length}` +
      (regionData.faces_grouped < regionData.faces_above ? ` among the first ${fmt(regionData.faces_grouped)} of those ${fmt(regionData.faces_above)} faces` : '') +
      '; click one to fly there.'
    : 'No face above half the forward maximum.';
  regionData.regions.forEach((r, i) => {
    const li = el('li');
    li.appendChild(el('span', `max ${fmt(r.max)}`, 'num'));
    li.appendChild(el('span', ` \u2014 ${fmt(r.faces)} face${r.faces === 1 ? '' : 's'}, area ${fmt(r.area)}`));
    li.dataset.region = String(i);
    li.addEventListener('click', () => fly(r));
    list.appendChild(li);
  });
  $('signed-ramp').addEventListener('change', (e) => { paint(e.target.checked); render(); });
  $('reset-view').addEventListener('click', () => { home(); render(); });
  $('hist-log').addEventListener('change', drawHistograms);
  $('hist-signed').addEventListener('change', drawHistograms);
  drawHistograms();
  paint(false);
  resize();
  home();
  render();
  document.body.dataset.ready = 'yes';
})();
