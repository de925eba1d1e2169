// balsi run viewer: a small WebGL2 renderer, a timeline with the identifier's events and two
// 2-D plots, all driven by the JSON in <script id="balsi-data">. No external code or request.
"use strict";
(function () {
  const root = document.documentElement;
  const D = JSON.parse(document.getElementById("balsi-data").textContent);
  const $ = (id) => document.getElementById(id);

  function b64(s, Type) {
    const bin = atob(s), bytes = new Uint8Array(bin.length);
    for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
    return new Type(bytes.buffer);
  }
  const T = D.t, NF = T.length, NB = D.n_bodies;
  const poses = b64(D.poses, Float64Array);
  const ghost = D.ghost ? b64(D.ghost, Float64Array) : null;
  const ghostFrames = ghost ? ghost.length / (12 * NB) : 0;

  // ---- small matrix helpers (column-major 4x4, as WebGL wants) ----
  function fromPose(a, o) {  // a[o..o+12]: rows of a 3x4 [R | p]
    return new Float32Array([a[o], a[o + 4], a[o + 8], 0, a[o + 1], a[o + 5], a[o + 9], 0,
      a[o + 2], a[o + 6], a[o + 10], 0, a[o + 3], a[o + 7], a[o + 11], 1]);
  }
  function mul(a, b) {
    const r = new Float32Array(16);
    for (let c = 0; c < 4; c++) for (let rr = 0; rr < 4; rr++) {
      let s = 0;
      for (let k = 0; k < 4; k++) s += a[k * 4 + rr] * b[c * 4 + k];
      r[c * 4 + rr] = s;
    }
    return r;
  }
  function perspective(fovy, aspect, near, far) {
    const f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
    return new Float32Array([f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1, 0, 0, 2 * far * near * nf, 0]);
  }
  function lookAt(e, c, u) {
    let zx = e[0] - c[0], zy = e[1] - c[1], zz = e[2] - c[2];
    let l = Math.hypot(zx, zy, zz); zx /= l; zy /= l; zz /= l;
    let xx = u[1] * zz - u[2] * zy, xy = u[2] * zx - u[0] * zz, xz = u[0] * zy - u[1] * zx;
    l = Math.hypot(xx, xy, xz); xx /= l; xy /= l; xz /= l;
    const yx = zy * xz - zz * xy, yy = zz * xx - zx * xz, yz = zx * xy - zy * xx;
    return new Float32Array([xx, yx, zx, 0, xy, yy, zy, 0, xz, yz, zz, 0,
      -(xx * e[0] + xy * e[1] + xz * e[2]), -(yx * e[0] + yy * e[1] + yz * e[2]), -(zx * e[0] + zy * e[1] + zz * e[2]), 1]);
  }

  // ---- WebGL scene ----
  const canvas = $("view");
  const gl = canvas.getContext("webgl2", { antialias: true, preserveDrawingBuffer: true });
  if (!gl) { $("nogl").hidden = false; root.dataset.balsiPixels = "0"; return; }
  const VS = `#version 300 es
  uniform mat4 uModel, uView, uProj; in vec3 aPos; out vec3 vPos;
  void main() { vec4 p = uView * uModel * vec4(aPos, 1.0); vPos = p.xyz; gl_Position = uProj * p; }`;
  const FS = `#version 300 es
  precision highp float; uniform vec4 uColor; uniform int uLit; in vec3 vPos; out vec4 o;
  void main() {
    if (uLit == 0) { o = uColor; return; }
    vec3 n = normalize(cross(dFdx(vPos), dFdy(vPos)));
    vec3 v = normalize(-vPos);
    if (dot(n, v) < 0.0) n = -n;
    vec3 l1 = normalize(vec3(0.35, 0.6, 0.7)), l2 = normalize(vec3(-0.6, -0.2, 0.4));
    float d = 0.30 + 0.60 * max(dot(n, l1), 0.0) + 0.22 * max(dot(n, l2), 0.0);
    float s = pow(max(dot(n, normalize(l1 + v)), 0.0), 40.0) * 0.25;
    o = vec4(uColor.rgb * d + s, uColor.a);
  }`;
  function shader(type, src) {
    const s = gl.createShader(type); gl.shaderSource(s, src); gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error(gl.getShaderInfoLog(s));
    return s;
  }
  const prog = gl.createProgram();
  gl.attachShader(prog, shader(gl.VERTEX_SHADER, VS)); gl.attachShader(prog, shader(gl.FRAGMENT_SHADER, FS));
  gl.linkProgram(prog); gl.useProgram(prog);
  const U = {}; for (const n of ["uModel", "uView", "uProj", "uColor", "uLit"]) U[n] = gl.getUniformLocation(prog, n);
  const aPos = gl.getAttribLocation(prog, "aPos");

  function upload(vertices, indices) {
    const vao = gl.createVertexArray(); gl.bindVertexArray(vao);
    const vb = gl.createBuffer(); gl.bindBuffer(gl.ARRAY_BUFFER, vb); gl.bufferData(gl.ARRAY_BUFFER, vertices, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(aPos); gl.vertexAttribPointer(aPos, 3, gl.FLOAT, false, 0, 0);
    let n = vertices.length / 3;
    if (indices) { const ib = gl.createBuffer(); gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib); gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW); n = indices.length; }
    gl.bindVertexArray(null);
    return { vao: vao, n: n, indexed: !!indices };
  }
  const meshes = D.meshes.map((m) => upload(b64(m.v, Float32Array), b64(m.i, Uint32Array)));
  const parts = D.parts.map((p) => ({ body: p.body, mesh: meshes[p.mesh], M: fromPose(p.M, 0), color: p.color }));

  // the floor grid and the base frame's axes
  const R = D.bounds.radius, C = D.bounds.center;
  const step = Math.pow(10, Math.floor(Math.log10(R))) / 2, ng = Math.ceil(1.3 * R / step);
  const gridV = [];
  const fz = D.bounds.floor, gx = Math.round(C[0] / step) * step, gy = Math.round(C[1] / step) * step;
  for (let k = -ng; k <= ng; k++) {
    gridV.push(gx + k * step, gy - ng * step, fz, gx + k * step, gy + ng * step, fz);
    gridV.push(gx - ng * step, gy + k * step, fz, gx + ng * step, gy + k * step, fz);
  }
  const grid = upload(new Float32Array(gridV), null);
  const a = 0.25 * R;
  const axes = [[1, 0, 0], [0, 1, 0], [0, 0, 1]].map((d) => upload(new Float32Array([0, 0, 0.001, d[0] * a, d[1] * a, d[2] * a + 0.001]), null));
  const IDENT = new Float32Array([1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]);

  const cam = { az: D.camera.azimuth, el: D.camera.elevation, dist: 3.1 * R, target: C.slice() };
  const home = { az: cam.az, el: cam.el, dist: cam.dist, target: C.slice() };
  let frame = 0;

  function draw(obj, model, color, lit) {
    gl.uniformMatrix4fv(U.uModel, false, model); gl.uniform4fv(U.uColor, color); gl.uniform1i(U.uLit, lit);
    gl.bindVertexArray(obj.vao);
    if (obj.indexed) gl.drawElements(gl.TRIANGLES, obj.n, gl.UNSIGNED_INT, 0); else gl.drawArrays(gl.LINES, 0, obj.n);
  }
  let robotOnly = false;  // for the health record: the robot's own pixels, without floor, axes or ghost
  function render() {
    const w = canvas.clientWidth, h = canvas.clientHeight, dpr = window.devicePixelRatio || 1;
    if (canvas.width !== Math.round(w * dpr) || canvas.height !== Math.round(h * dpr)) { canvas.width = Math.round(w * dpr); canvas.height = Math.round(h * dpr); }
    gl.viewport(0, 0, canvas.width, canvas.height);
    gl.clearColor(0.965, 0.972, 0.98, 1); gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
    gl.enable(gl.DEPTH_TEST);
    const ce = Math.cos(cam.el), eye = [cam.target[0] + cam.dist * ce * Math.cos(cam.az), cam.target[1] + cam.dist * ce * Math.sin(cam.az), cam.target[2] + cam.dist * Math.sin(cam.el)];
    gl.uniformMatrix4fv(U.uView, false, lookAt(eye, cam.target, [0, 0, 1]));
    gl.uniformMatrix4fv(U.uProj, false, perspective(0.7, canvas.width / Math.max(canvas.height, 1), cam.dist / 100, cam.dist * 10));
    if (!robotOnly) draw(grid, IDENT, [0.84, 0.86, 0.89, 1], 0);
    if (!robotOnly) axes.forEach((ax, k) => draw(ax, IDENT, [[0.85, 0.2, 0.2, 1], [0.2, 0.65, 0.25, 1], [0.2, 0.35, 0.9, 1]][k], 0));
    const base = frame * NB * 12;
    for (const p of parts) draw(p.mesh, p.body < 0 ? p.M : mul(fromPose(poses, base + p.body * 12), p.M), p.color.concat([1]), 1);
    if (ghost && $("ghost").checked && !robotOnly) {
      const gb = (ghostFrames === 1 ? 0 : frame) * NB * 12;
      gl.enable(gl.BLEND); gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA); gl.depthMask(false);
      for (const p of parts) if (p.body >= 0) draw(p.mesh, mul(fromPose(ghost, gb + p.body * 12), p.M), [0.05, 0.6, 0.32, 0.3], 1);
      gl.depthMask(true); gl.disable(gl.BLEND);
    }
  }

  // ---- camera: drag to orbit, shift/right-drag to pan, wheel to zoom, double-click to reset ----
  let drag = null;
  canvas.addEventListener("contextmenu", (e) => e.preventDefault());
  canvas.addEventListener("pointerdown", (e) => { drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 }; canvas.setPointerCapture(e.pointerId); });
  canvas.addEventListener("pointerup", () => { drag = null; });
  canvas.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y; drag.x = e.clientX; drag.y = e.clientY;
    if (drag.pan) {
      const s = cam.dist / canvas.clientHeight, sa = Math.sin(cam.az), ca = Math.cos(cam.az);
      cam.target[0] += s * (dx * sa); cam.target[1] -= s * (dx * ca); cam.target[2] += s * dy;
    } else {
      cam.az -= dx * 0.008; cam.el = Math.max(-1.5, Math.min(1.5, cam.el + dy * 0.008));
    }
    update();
  });
  canvas.addEventListener("wheel", (e) => { e.preventDefault(); cam.dist *= Math.exp(e.deltaY * 0.001); update(); }, { passive: false });
  canvas.addEventListener("dblclick", () => { Object.assign(cam, { az: home.az, el: home.el, dist: home.dist, target: home.target.slice() }); update(); });

  // ---- 2-D plots and the timeline ----
  const EV = { trigger: "#e67e22", period: "#7f8c8d" };
  const PALETTE = ["#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22", "#ff7f0e", "#7f7f7f"];
  const t0 = T[0], t1 = T[NF - 1] > T[0] ? T[NF - 1] : T[0] + 1;
  function fit(c) {
    const dpr = window.devicePixelRatio || 1, w = c.clientWidth, h = c.clientHeight;
    if (c.width !== Math.round(w * dpr) || c.height !== Math.round(h * dpr)) { c.width = Math.round(w * dpr); c.height = Math.round(h * dpr); }
    const g = c.getContext("2d"); g.setTransform(dpr, 0, 0, dpr, 0, 0); return [g, w, h];
  }
  function niceStep(raw) {
    const p = Math.pow(10, Math.floor(Math.log10(raw))), m = raw / p;
    return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
  }
  function fmt(v) { return v === null ? "–" : (Math.abs(v) >= 1e4 || (Math.abs(v) < 1e-3 && v !== 0)) ? v.toExponential(2) : v.toPrecision(4); }
  function plot(panel, c) {
    const [g, w, h] = fit(c), L = 52, Rr = 8, Tp = 6, B = 20;
    g.clearRect(0, 0, w, h); g.font = "11px system-ui, sans-serif";
    // a log panel draws log10 |y| (floored at 1e-16): convergence to round-off stays visible
    const tr = panel.log ? (v) => (v === null ? null : Math.log10(Math.max(Math.abs(v), 1e-16))) : (v) => v;
    let lo = Infinity, hi = -Infinity;
    for (const s of panel.series) for (const v of s.y) if (v !== null) { const u = tr(v); lo = Math.min(lo, u); hi = Math.max(hi, u); }
    if (panel.ref !== null && !panel.log) { lo = Math.min(lo, panel.ref); hi = Math.max(hi, panel.ref); }
    if (!(hi > lo)) { hi = lo + 1; lo -= 1; }
    const pad = 0.05 * (hi - lo); lo -= pad; hi += pad;
    const X = (t) => L + (w - L - Rr) * (t - t0) / (t1 - t0), Y = (v) => Tp + (h - Tp - B) * (hi - v) / (hi - lo);
    g.strokeStyle = "#e3e7eb"; g.fillStyle = "#555"; g.lineWidth = 1; g.textAlign = "right";
    const st = panel.log ? Math.max(1, Math.round(niceStep((hi - lo) / 4))) : niceStep((hi - lo) / 4);
    for (let v = Math.ceil(lo / st) * st; v <= hi; v += st) {
      g.beginPath(); g.moveTo(L, Y(v)); g.lineTo(w - Rr, Y(v)); g.stroke();
      g.fillText(panel.log ? "1e" + Math.round(v) : fmt(Math.abs(v) < st * 1e-6 ? 0 : v), L - 4, Y(v) + 4);
    }
    g.textAlign = "center";
    const ts = niceStep((t1 - t0) / 6);
    for (let t = Math.ceil(t0 / ts) * ts; t <= t1 + 1e-9; t += ts) g.fillText(ts < 1 ? t.toFixed(1) : t.toFixed(0), X(t), h - 5);
    for (const e of D.events) { g.strokeStyle = EV[e.kind] || "#000"; g.setLineDash(e.kind === "period" ? [3, 3] : []); g.beginPath(); g.moveTo(X(e.t), Tp); g.lineTo(X(e.t), h - B); g.stroke(); }
    g.setLineDash([]);
    if (panel.ref !== null && !panel.log) { g.strokeStyle = "#333"; g.setLineDash([6, 3]); g.beginPath(); g.moveTo(L, Y(panel.ref)); g.lineTo(w - Rr, Y(panel.ref)); g.stroke(); g.setLineDash([]); }
    panel.series.forEach((s, k) => {
      g.strokeStyle = PALETTE[k % PALETTE.length]; g.lineWidth = 1.6; g.beginPath(); let pen = false;
      s.y.forEach((v, i) => { if (v === null) { pen = false; return; } const u = tr(v); if (pen) g.lineTo(X(T[i]), Y(u)); else { g.moveTo(X(T[i]), Y(u)); pen = true; } });
      g.stroke();
    });
    g.strokeStyle = "#111"; g.lineWidth = 1.2; g.beginPath(); g.moveTo(X(T[frame]), Tp); g.lineTo(X(T[frame]), h - B); g.stroke();
    return X;
  }
  function legend(panel, el) {
    el.innerHTML = panel.series.map((s, k) => `<span><i style="background:${PALETTE[k % PALETTE.length]}"></i>${s.name} <b>${fmt(s.y[frame])}</b></span>`).join("");
  }
  function timeline() {
    const c = $("timeline"), [g, w, h] = fit(c), L = 8, Rr = 8;
    const X = (t) => L + (w - L - Rr) * (t - t0) / (t1 - t0);
    g.clearRect(0, 0, w, h);
    g.fillStyle = "#dfe3e8"; g.fillRect(L, h / 2 - 3, w - L - Rr, 6);
    g.fillStyle = "#2b6cb0"; g.fillRect(L, h / 2 - 3, X(T[frame]) - L, 6);
    for (const e of D.events) {
      g.fillStyle = EV[e.kind] || "#000"; const x = X(e.t);
      g.beginPath(); g.moveTo(x - 5, 2); g.lineTo(x + 5, 2); g.lineTo(x, 11); g.fill();
      g.fillRect(x - 1, 11, 2, h - 13);
    }
    g.fillStyle = "#fff"; g.strokeStyle = "#2b6cb0"; g.lineWidth = 2; g.beginPath(); g.arc(X(T[frame]), h / 2, 7, 0, 2 * Math.PI); g.fill(); g.stroke();
    return (x) => t0 + (x - L) / (w - L - Rr) * (t1 - t0);
  }
  function frameAt(t) {  // the last frame at or before t
    let lo = 0, hi = NF - 1;
    if (t <= T[0]) return 0;
    while (lo < hi) { const m = (lo + hi + 1) >> 1; if (T[m] <= t + 1e-12) lo = m; else hi = m - 1; }
    return lo;
  }
  function eventInfo() {
    let last = null;
    for (const e of D.events) if (e.t <= T[frame] + 1e-12) last = e;
    const n = D.events.filter((e) => e.t <= T[frame] + 1e-12).length;
    $("event").textContent = last ? `event ${n}/${D.events.length}: ${last.kind} at t = ${last.t.toFixed(3)} s, rank ${last.rank}, ${last.changed ? "θ̂ updated" : "θ̂ kept"}` : `no event yet (${D.events.length} in the run)`;
  }
  const plotX = [];
  function update() {
    render();
    D.panels.forEach((p, k) => { plotX[k] = plot(p, $("plot" + k)); legend(p, $("legend" + k)); });
    toTime = timeline();
    $("joints").innerHTML = D.joints.map((j) => `${j.name} <b>${fmt(j.y[frame])}</b> ${j.unit}`).join("<br>");
    $("time").textContent = `t = ${T[frame].toFixed(2)} s / ${T[NF - 1].toFixed(1)} s`;
    eventInfo();
  }
  let toTime = null;
  function seek(t) { frame = frameAt(t); simTime = T[frame]; update(); }
  const tl = $("timeline");
  let scrubbing = false;
  tl.addEventListener("pointerdown", (e) => { scrubbing = true; tl.setPointerCapture(e.pointerId); pause(); seek(toTime(e.offsetX)); });
  tl.addEventListener("pointermove", (e) => { if (scrubbing) seek(toTime(e.offsetX)); });
  tl.addEventListener("pointerup", () => { scrubbing = false; });
  D.panels.forEach((p, k) => $("plot" + k).addEventListener("click", (e) => {
    const c = $("plot" + k), L = 52, Rr = 8; pause(); seek(t0 + (e.offsetX - L) / (c.clientWidth - L - Rr) * (t1 - t0));
  }));

  // ---- playback ----
  let playing = false, simTime = T[0], last = null;
  function tick(now) {
    if (!playing) return;
    if (last !== null) simTime += (now - last) / 1000 * parseFloat($("speed").value);
    last = now;
    if (simTime > T[NF - 1]) { if ($("loop").checked) simTime = T[0]; else { simTime = T[NF - 1]; pause(); } }
    frame = frameAt(simTime); update();
    if (playing) requestAnimationFrame(tick);
  }
  function play() { if (frame >= NF - 1) simTime = T[0]; playing = true; last = null; $("play").textContent = "❚❚ pause"; requestAnimationFrame(tick); }
  function pause() { playing = false; $("play").textContent = "▶ play"; }
  $("play").addEventListener("click", () => (playing ? pause() : play()));
  $("ghost").addEventListener("change", update);
  document.addEventListener("keydown", (e) => {
    if (e.target.tagName === "SELECT") return;
    if (e.code === "Space") { e.preventDefault(); playing ? pause() : play(); }
    else if (e.code === "ArrowRight") { pause(); frame = Math.min(NF - 1, frame + 1); simTime = T[frame]; update(); }
    else if (e.code === "ArrowLeft") { pause(); frame = Math.max(0, frame - 1); simTime = T[frame]; update(); }
  });
  window.addEventListener("resize", update);
  // "animation.html#t=3.2" opens at t = 3.2 s (a link to a moment of the run)
  const hash = /t=([0-9.eE+-]+)/.exec(window.location.hash);
  frame = hash ? frameAt(parseFloat(hash[1])) : 0; simTime = T[frame];
  update();

  // health record for automated checks: how many pixels of the robot alone differ from the background
  robotOnly = true; render(); robotOnly = false;
  const px = new Uint8Array(canvas.width * canvas.height * 4);
  gl.readPixels(0, 0, canvas.width, canvas.height, gl.RGBA, gl.UNSIGNED_BYTE, px);
  let lit = 0;
  for (let i = 0; i < px.length; i += 4) if (Math.abs(px[i] - 246) + Math.abs(px[i + 1] - 248) + Math.abs(px[i + 2] - 250) > 40) lit++;
  root.dataset.balsiPixels = String(lit);
  render();
})();
