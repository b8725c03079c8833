// The report's 3D viewer: plain WebGL 1 (no library), so that any browser of the last
// decade runs it, offline.
//
// It reads the JSON in the element #report-data: geometry quantised to uint16 on the
// report's bounding box (`lo` + q * `step`, metres), colours as uint8, all base64. Once
// the first frame is drawn it sets document.body.dataset.viewerReady = "1"; without WebGL
// it shows the static PNG instead and sets "fallback". station/report/viewer_script.py
// inlines this file into the page at build time; .ci/run checks its syntax (node --check).
(function () {
"use strict";
var body = document.body;
var canvas = document.getElementById("viewer");
var wrap = document.getElementById("viewer-wrap");
var statusEl = document.getElementById("viewer-status");
var labelsEl = document.getElementById("labels");
var D = JSON.parse(document.getElementById("report-data").textContent);

function setStatus(text) { statusEl.textContent = text; statusEl.hidden = !text; }

function fallback(reason) {
  canvas.hidden = true;
  labelsEl.hidden = true;
  wrap.classList.add("fallback");
  var controls = document.querySelector(".controls");
  if (controls) { controls.hidden = true; }  // layers and views need the 3D view
  var img = document.getElementById("fallback-img");
  img.src = document.getElementById("static-img").src;
  img.hidden = false;
  setStatus("3D view unavailable (" + reason + "): static views shown.");
  body.dataset.viewerReady = "fallback";
}

function bytes(s) {
  var bin = atob(s), out = new Uint8Array(bin.length);
  for (var i = 0; i < bin.length; i++) { out[i] = bin.charCodeAt(i); }
  return out.buffer;
}
function positions(s, n) {  // uint16 quantised -> float metres
  var q = new Uint16Array(bytes(s)), out = new Float32Array(n * 3);
  for (var i = 0; i < n; i++) {
    for (var k = 0; k < 3; k++) { out[3 * i + k] = D.lo[k] + q[3 * i + k] * D.step[k]; }
  }
  return out;
}
function hexRgb(h) {
  return [parseInt(h.substr(1, 2), 16) / 255, parseInt(h.substr(3, 2), 16) / 255,
          parseInt(h.substr(5, 2), 16) / 255];
}

// ---- small matrix helpers (column-major, as WebGL wants) ----
function perspective(fovy, aspect, near, far) {
  var f = 1 / Math.tan(fovy / 2), nf = 1 / (near - far);
  return [f / aspect, 0, 0, 0, 0, f, 0, 0, 0, 0, (far + near) * nf, -1,
          0, 0, 2 * far * near * nf, 0];
}
function sub(a, b) { return [a[0] - b[0], a[1] - b[1], a[2] - b[2]]; }
function cross(a, b) {
  return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
}
function norm(a) {
  var l = Math.hypot(a[0], a[1], a[2]) || 1;
  return [a[0] / l, a[1] / l, a[2] / l];
}
function dot(a, b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }
function lookAt(eye, target, up) {
  var z = norm(sub(eye, target)), x = norm(cross(up, z)), y = cross(z, x);
  return [x[0], y[0], z[0], 0, x[1], y[1], z[1], 0, x[2], y[2], z[2], 0,
          -dot(x, eye), -dot(y, eye), -dot(z, eye), 1];
}
function mul(a, b) {
  var o = new Array(16);
  for (var c = 0; c < 4; c++) {
    for (var r = 0; r < 4; r++) {
      var s = 0;
      for (var k = 0; k < 4; k++) { s += a[k * 4 + r] * b[c * 4 + k]; }
      o[c * 4 + r] = s;
    }
  }
  return o;
}

// ---- GL setup ----
var gl = null;
try {
  var opts = {antialias: true, preserveDrawingBuffer: true, alpha: false};
  gl = canvas.getContext("webgl", opts) || canvas.getContext("experimental-webgl", opts);
} catch (e) { gl = null; }
if (!gl) { fallback("WebGL is off or not supported"); return; }
canvas.addEventListener("webglcontextlost", function (e) {
  e.preventDefault(); fallback("the WebGL context was lost");
});

function shader(type, src) {
  var s = gl.createShader(type);
  gl.shaderSource(s, src);
  gl.compileShader(s);
  if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) {
    throw new Error("shader: " + gl.getShaderInfoLog(s));
  }
  return s;
}
function program(vs, fs) {
  var p = gl.createProgram();
  gl.attachShader(p, shader(gl.VERTEX_SHADER, vs));
  gl.attachShader(p, shader(gl.FRAGMENT_SHADER, fs));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) {
    throw new Error("program: " + gl.getProgramInfoLog(p));
  }
  p.loc = function (n) { return gl.getAttribLocation(p, n); };
  p.uni = function (n) { return gl.getUniformLocation(p, n); };
  return p;
}
function buffer(data) {
  var b = gl.createBuffer();
  gl.bindBuffer(gl.ARRAY_BUFFER, b);
  gl.bufferData(gl.ARRAY_BUFFER, data, gl.STATIC_DRAW);
  return b;
}
function attrib(p, name, buf, size, type, normalized) {
  var loc = p.loc(name);
  if (loc < 0) { return; }
  gl.bindBuffer(gl.ARRAY_BUFFER, buf);
  gl.enableVertexAttribArray(loc);
  gl.vertexAttribPointer(loc, size, type || gl.FLOAT, !!normalized, 0, 0);
}
function unbindAttribs() {
  var n = gl.getParameter(gl.MAX_VERTEX_ATTRIBS);
  for (var i = 0; i < n; i++) { gl.disableVertexAttribArray(i); }
}

var PREC = "precision mediump float;\n";
var pointProg = program(
  "attribute vec3 aPos; attribute vec3 aCol; uniform mat4 uMVP; uniform float uSize;" +
  "varying vec3 vCol; void main() { gl_Position = uMVP * vec4(aPos, 1.0);" +
  " gl_PointSize = uSize; vCol = aCol; }",
  PREC + "varying vec3 vCol; void main() { gl_FragColor = vec4(vCol, 1.0); }");
// Thick lines: every segment is a screen-space quad (WebGL lines are 1 px wide).
var lineProg = program(
  "attribute vec3 aA; attribute vec3 aB; attribute vec2 aSide; attribute vec3 aCol;" +
  "attribute float aWidth; uniform mat4 uMVP; uniform vec2 uViewport; varying vec3 vCol;" +
  "void main() { vec4 ca = uMVP * vec4(aA, 1.0); vec4 cb = uMVP * vec4(aB, 1.0);" +
  " vec4 c = aSide.x < 0.5 ? ca : cb;" +
  " vec2 sa = ca.xy / ca.w * uViewport; vec2 sb = cb.xy / cb.w * uViewport;" +
  " vec2 d = sb - sa; float l = length(d); d = l > 1e-6 ? d / l : vec2(1.0, 0.0);" +
  " vec2 n = vec2(-d.y, d.x) * aSide.y * aWidth;" +
  " c.xy += n / uViewport * c.w; gl_Position = c; vCol = aCol; }",
  PREC + "varying vec3 vCol; void main() { gl_FragColor = vec4(vCol, 1.0); }");
var meshProg = program(
  "attribute vec3 aPos; attribute vec3 aNor; uniform mat4 uMVP; uniform vec3 uLight;" +
  "varying float vShade; void main() { gl_Position = uMVP * vec4(aPos, 1.0);" +
  " vShade = 0.38 + 0.62 * abs(dot(normalize(aNor), uLight)); }",
  PREC + "uniform vec3 uColor; uniform float uAlpha; varying float vShade;" +
  " void main() { gl_FragColor = vec4(uColor * vShade, uAlpha); }");
var markerProg = program(
  "attribute vec3 aPos; uniform mat4 uMVP; uniform float uSize;" +
  "void main() { gl_Position = uMVP * vec4(aPos, 1.0); gl_PointSize = uSize; }",
  PREC + "uniform vec3 uColor; void main() {" +
  " float r = length(gl_PointCoord - vec2(0.5)) * 2.0; if (r > 1.0) discard;" +
  " vec3 c = r > 0.86 ? vec3(0.1) : (r > 0.66 ? vec3(1.0) : (r < 0.2 ? vec3(1.0) : uColor));" +
  " gl_FragColor = vec4(c, 1.0); }");

// ---- geometry ----
var layers = {};
if (D.cloud.n > 0) {
  layers.cloud = {n: D.cloud.n, pos: buffer(positions(D.cloud.q, D.cloud.n)),
                  col: buffer(new Uint8Array(bytes(D.cloud.rgb)))};
}
var sp = D.skeleton.n > 0 ? positions(D.skeleton.q, D.skeleton.n) : new Float32Array(0);
if (D.skeleton.n > 1) {
  var sn = D.skeleton.n;
  var par = new Int32Array(bytes(D.skeleton.parent));
  var lab = new Uint8Array(bytes(D.skeleton.label));
  var segs = [];
  for (var li = D.labels.length - 1; li >= 0; li--) {  // laterals first: trunk ends on top
    for (var v = 0; v < sn; v++) { if (par[v] >= 0 && lab[v] === li) { segs.push(v); } }
  }
  var ns = segs.length, A = new Float32Array(ns * 18), B = new Float32Array(ns * 18);
  var S = new Float32Array(ns * 12), C = new Float32Array(ns * 18), W = new Float32Array(ns * 6);
  var corners = [[0, -1], [1, -1], [1, 1], [0, -1], [1, 1], [0, 1]];
  var dpr0 = window.devicePixelRatio || 1;
  for (var s = 0; s < ns; s++) {
    var c = segs[s], p = par[c], name = D.labels[lab[c]], rgb = hexRgb(D.colors[name]);
    for (var k = 0; k < 6; k++) {
      var o = s * 6 + k;
      for (var j = 0; j < 3; j++) {
        A[3 * o + j] = sp[3 * p + j]; B[3 * o + j] = sp[3 * c + j]; C[3 * o + j] = rgb[j];
      }
      S[2 * o] = corners[k][0]; S[2 * o + 1] = corners[k][1];
      W[o] = 0.5 * D.widths[name] * dpr0;
    }
  }
  layers.skeleton = {n: ns * 6, a: buffer(A), b: buffer(B), s: buffer(S), c: buffer(C),
                     w: buffer(W)};
}
function meshLayer(m) {
  if (!m || m.nt === 0) { return null; }
  var vp = positions(m.q, m.nv);
  var tri = m.idx === "u16" ? new Uint16Array(bytes(m.tri)) : new Uint32Array(bytes(m.tri));
  var vn = new Float32Array(m.nv * 3);  // smooth normals: face normals summed per vertex
  for (var t = 0; t < m.nt; t++) {
    var i0 = tri[3 * t], i1 = tri[3 * t + 1], i2 = tri[3 * t + 2];
    var a0 = [vp[3 * i0], vp[3 * i0 + 1], vp[3 * i0 + 2]];
    var fn = cross(sub([vp[3 * i1], vp[3 * i1 + 1], vp[3 * i1 + 2]], a0),
                   sub([vp[3 * i2], vp[3 * i2 + 1], vp[3 * i2 + 2]], a0));
    for (var q = 0; q < 3; q++) {
      var ix = tri[3 * t + q];
      vn[3 * ix] += fn[0]; vn[3 * ix + 1] += fn[1]; vn[3 * ix + 2] += fn[2];
    }
  }
  // Expanded to a triangle soup: no 32-bit index extension needed for big meshes.
  var P = new Float32Array(m.nt * 9), N = new Float32Array(m.nt * 9);
  for (var u = 0; u < m.nt * 3; u++) {
    var w = tri[u];
    for (var d = 0; d < 3; d++) { P[3 * u + d] = vp[3 * w + d]; N[3 * u + d] = vn[3 * w + d]; }
  }
  return {n: m.nt * 3, pos: buffer(P), nor: buffer(N)};
}
layers.model = meshLayer(D.model);
layers.pruned = meshLayer(D.pruned);
var markerPos = new Float32Array(D.pruning.length * 3);
D.pruning.forEach(function (p, i) { markerPos.set(p.position, 3 * i); });
if (D.pruning.length) { layers.pruning = {n: D.pruning.length, pos: buffer(markerPos)}; }

// ---- camera: orbit about a target, z up ----
var FOV = 40 * Math.PI / 180;
// The camera frames the cloud (cleaned upstream) and the skeleton, or the markers alone.
var fitPts = [];
function addFit(src, cap) {
  var n = src.length / 3, stride = Math.max(1, Math.floor(n / cap));
  for (var fi = 0; fi < n; fi += stride) {
    fitPts.push([src[3 * fi], src[3 * fi + 1], src[3 * fi + 2]]);
  }
}
addFit(sp, 2000);
if (layers.cloud) { addFit(positions(D.cloud.q, D.cloud.n), 4000); }
if (!fitPts.length) { addFit(markerPos, 100); }
if (!fitPts.length) { fitPts = [D.lo, D.lo.map(function (v, k) { return v + D.step[k]; })]; }
var fitLo = [0, 1, 2].map(function (k) {
  return Math.min.apply(null, fitPts.map(function (q) { return q[k]; }));
});
var fitHi = [0, 1, 2].map(function (k) {
  return Math.max.apply(null, fitPts.map(function (q) { return q[k]; }));
});
var centre = [0, 1, 2].map(function (k) { return (fitLo[k] + fitHi[k]) / 2; });
var radius = 0.5 * Math.hypot(fitHi[0] - fitLo[0], fitHi[1] - fitLo[1],
                              fitHi[2] - fitLo[2]) || 1;
var cam = {};
function setView(yaw, pitch) {
  // The nearest distance at which every fit point is in the picture (with a margin).
  var aspect = canvas.clientWidth / Math.max(1, canvas.clientHeight);
  var ty = Math.tan(FOV / 2), tx = ty * aspect;
  var cp = Math.cos(pitch);
  var back = [cp * Math.cos(yaw), cp * Math.sin(yaw), Math.sin(pitch)];
  var right = norm(cross(upFor(yaw, pitch), back));
  var upv = cross(back, right);
  var dist = 0;
  fitPts.forEach(function (q) {
    var r = sub(q, centre), b = dot(r, back);
    dist = Math.max(dist, b + 1.15 * Math.abs(dot(r, right)) / tx,
                    b + 1.15 * Math.abs(dot(r, upv)) / ty);
  });
  cam = {target: centre.slice(), yaw: yaw, pitch: pitch,
         dist: Math.max(dist, 0.05 * radius, 1e-3)};
  requestDraw();
}
var PRESETS = {reset: [-Math.PI / 2 - 0.35, 0.28], front: [-Math.PI / 2, 0],
               side: [0, 0], top: [-Math.PI / 2, Math.PI / 2 - 1e-3]};
// Screen "up": z, except looking (almost) straight down or up, where z is the view
// axis; then the horizontal direction that z-up tends to there (no jump at the switch).
function upFor(yaw, pitch) {
  if (Math.abs(Math.sin(pitch)) < 0.999) { return [0, 0, 1]; }
  var g = pitch > 0 ? -1 : 1;
  return [g * Math.cos(yaw), g * Math.sin(yaw), 0];
}
function eye() {
  var cp = Math.cos(cam.pitch);
  return [cam.target[0] + cam.dist * cp * Math.cos(cam.yaw),
          cam.target[1] + cam.dist * cp * Math.sin(cam.yaw),
          cam.target[2] + cam.dist * Math.sin(cam.pitch)];
}

// ---- drawing ----
var visible = {};
var pointSize = 2;
var pending = false;
var frames = 0;
function drawIfPending() { if (pending) { draw(); } }
function requestDraw() {
  // On the next animation frame, or after 100 ms where frames stall (a headless
  // browser on virtual time, a throttled window): draw() clears `pending`, so once.
  if (!pending) {
    pending = true;
    window.requestAnimationFrame(drawIfPending);
    window.setTimeout(drawIfPending, 100);
  }
}
function resize() {
  var dpr = window.devicePixelRatio || 1;
  var w = Math.max(1, Math.round(canvas.clientWidth * dpr));
  var h = Math.max(1, Math.round(canvas.clientHeight * dpr));
  if (canvas.width !== w || canvas.height !== h) { canvas.width = w; canvas.height = h; }
}
function draw() {
  pending = false;
  resize();
  var dpr = window.devicePixelRatio || 1;
  gl.viewport(0, 0, canvas.width, canvas.height);
  gl.clearColor(0.965, 0.969, 0.976, 1);
  gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
  var e = eye();
  var up = upFor(cam.yaw, cam.pitch);
  var proj = perspective(FOV, canvas.width / canvas.height, cam.dist * 0.01,
                         cam.dist + 4 * radius);
  var mvp = mul(proj, lookAt(e, cam.target, up));
  var light = norm(sub(e, cam.target));
  gl.enable(gl.DEPTH_TEST);
  gl.disable(gl.BLEND);
  gl.depthMask(true);
  if (visible.cloud && layers.cloud) {
    gl.useProgram(pointProg);
    unbindAttribs();
    attrib(pointProg, "aPos", layers.cloud.pos, 3);
    attrib(pointProg, "aCol", layers.cloud.col, 3, gl.UNSIGNED_BYTE, true);
    gl.uniformMatrix4fv(pointProg.uni("uMVP"), false, mvp);
    gl.uniform1f(pointProg.uni("uSize"), pointSize * dpr);
    gl.drawArrays(gl.POINTS, 0, layers.cloud.n);
  }
  function drawSkeleton() {
    if (!visible.skeleton || !layers.skeleton) { return; }
    var L = layers.skeleton;
    gl.useProgram(lineProg);
    unbindAttribs();
    attrib(lineProg, "aA", L.a, 3); attrib(lineProg, "aB", L.b, 3);
    attrib(lineProg, "aSide", L.s, 2); attrib(lineProg, "aCol", L.c, 3);
    attrib(lineProg, "aWidth", L.w, 1);
    gl.uniformMatrix4fv(lineProg.uni("uMVP"), false, mvp);
    gl.uniform2f(lineProg.uni("uViewport"), canvas.width / 2, canvas.height / 2);
    gl.drawArrays(gl.TRIANGLES, 0, L.n);
  }
  function mesh(layer, rgb, alpha) {
    gl.useProgram(meshProg);
    unbindAttribs();
    attrib(meshProg, "aPos", layer.pos, 3);
    attrib(meshProg, "aNor", layer.nor, 3);
    gl.uniformMatrix4fv(meshProg.uni("uMVP"), false, mvp);
    gl.uniform3fv(meshProg.uni("uLight"), light);
    gl.uniform3fv(meshProg.uni("uColor"), rgb);
    gl.uniform1f(meshProg.uni("uAlpha"), alpha);
    gl.drawArrays(gl.TRIANGLES, 0, layer.n);
  }
  var models = (visible.pruned && layers.pruned) || (visible.model && layers.model);
  // With a model shown, the skeleton is drawn first and depth-tested, so the solid model
  // hides the centre lines inside it instead of being covered by them.
  if (models) { drawSkeleton(); }
  if (visible.pruned && layers.pruned) { mesh(layers.pruned, hexRgb(D.colors.pruned), 1.0); }
  if (visible.model && layers.model) {  // a ghost: shows what the cut removes
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA);
    gl.depthMask(false);
    mesh(layers.model, hexRgb(D.colors.model), visible.pruned ? 0.45 : 0.6);
    gl.depthMask(true);
    gl.disable(gl.BLEND);
  }
  // Without a model, the skeleton stays visible through the cloud; the markers always.
  gl.disable(gl.DEPTH_TEST);
  if (!models) { drawSkeleton(); }
  if (visible.pruning && layers.pruning) {
    gl.useProgram(markerProg);
    unbindAttribs();
    attrib(markerProg, "aPos", layers.pruning.pos, 3);
    gl.uniformMatrix4fv(markerProg.uni("uMVP"), false, mvp);
    gl.uniform1f(markerProg.uni("uSize"), 28 * dpr);
    gl.uniform3fv(markerProg.uni("uColor"), hexRgb(D.colors.pruning));
    gl.drawArrays(gl.POINTS, 0, layers.pruning.n);
  }
  placeLabels(mvp);
  var err = gl.getError();
  if (err !== gl.NO_ERROR && err !== gl.CONTEXT_LOST_WEBGL) {
    window.__recordError("WebGL error " + err);
  }
  frames += 1;
  body.dataset.viewerFrames = String(frames);  // lets a test wait for a redraw
  if (body.dataset.viewerReady !== "1") {
    var rect = canvas.getBoundingClientRect();  // CSS px: lets a test crop a screenshot
    body.dataset.viewerRect = [rect.left, rect.top, rect.width, rect.height].map(Math.round)
      .join(",");
    body.dataset.viewerReady = "1";
    setStatus("");
  }
}
var labelEls = D.pruning.map(function (p) {
  var el = document.createElement("div");
  el.className = "pp-label";
  el.textContent = String(p.id);  // the id of pruning_points.json
  labelsEl.appendChild(el);
  return el;
});
function placeLabels(mvp) {
  // Each id goes to the first spot around its marker that covers no other marker or id.
  var w = canvas.clientWidth, h = canvas.clientHeight, R = 16;
  var screen = D.pruning.map(function (p) {
    var x = p.position;
    var cx = mvp[0] * x[0] + mvp[4] * x[1] + mvp[8] * x[2] + mvp[12];
    var cy = mvp[1] * x[0] + mvp[5] * x[1] + mvp[9] * x[2] + mvp[13];
    var cw = mvp[3] * x[0] + mvp[7] * x[1] + mvp[11] * x[2] + mvp[15];
    return cw > 0 ? [(cx / cw * 0.5 + 0.5) * w, (0.5 - cy / cw * 0.5) * h] : null;
  });
  var taken = screen.filter(Boolean).map(function (s) {
    return [s[0] - R, s[1] - R, s[0] + R, s[1] + R];
  });
  function free(b) {
    return taken.every(function (t) {
      return b[2] <= t[0] || t[2] <= b[0] || b[3] <= t[1] || t[3] <= b[1];
    });
  }
  screen.forEach(function (s, i) {
    var el = labelEls[i];
    el.hidden = !visible.pruning || !s;
    if (el.hidden) { return; }
    var lw = el.offsetWidth, lh = el.offsetHeight;
    var spots = [[R, -R - lh / 2], [R, R - lh / 2], [-R - lw, -R - lh / 2],
                 [-R - lw, R - lh / 2], [-lw / 2, -R - lh - 2], [-lw / 2, R + 2]];
    var pick = spots[0];
    for (var k = 0; k < spots.length; k++) {
      var b = [s[0] + spots[k][0], s[1] + spots[k][1], s[0] + spots[k][0] + lw,
               s[1] + spots[k][1] + lh];
      if (free(b)) { pick = spots[k]; taken.push(b); break; }
    }
    el.style.left = (s[0] + pick[0]) + "px";
    el.style.top = (s[1] + pick[1]) + "px";
  });
}

// ---- interaction ----
var drag = null;
canvas.addEventListener("contextmenu", function (e) { e.preventDefault(); });
canvas.addEventListener("pointerdown", function (e) {
  drag = {x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 || e.button === 1};
  try { canvas.setPointerCapture(e.pointerId); } catch (err) { /* not a live pointer */ }
});
canvas.addEventListener("pointermove", function (e) {
  if (!drag) { return; }
  var dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  drag.x = e.clientX; drag.y = e.clientY;
  if (drag.pan) {
    var f = norm(sub(cam.target, eye()));
    var right = norm(cross(f, upFor(cam.yaw, cam.pitch)));
    var upv = cross(right, f);
    var k = 2 * cam.dist * Math.tan(FOV / 2) / Math.max(1, canvas.clientHeight);
    for (var i = 0; i < 3; i++) { cam.target[i] += (-dx * right[i] + dy * upv[i]) * k; }
  } else {
    cam.yaw -= dx * 0.008;
    cam.pitch = Math.max(-1.55, Math.min(Math.PI / 2 - 1e-3, cam.pitch + dy * 0.008));
  }
  requestDraw();
});
function endDrag() { drag = null; }
canvas.addEventListener("pointerup", endDrag);
canvas.addEventListener("pointercancel", endDrag);
canvas.addEventListener("wheel", function (e) {
  e.preventDefault();
  var step = e.deltaMode === 1 ? e.deltaY * 33 : e.deltaY;
  cam.dist = Math.max(radius * 0.02, Math.min(radius * 40, cam.dist * Math.exp(step * 0.0015)));
  requestDraw();
}, {passive: false});
canvas.addEventListener("dblclick", function () { setView.apply(null, PRESETS.reset); });
document.querySelectorAll("[data-view]").forEach(function (b) {
  b.addEventListener("click", function () { setView.apply(null, PRESETS[b.dataset.view]); });
});
document.querySelectorAll("input[data-layer]").forEach(function (box) {
  visible[box.dataset.layer] = box.checked && !box.disabled;
  box.addEventListener("change", function () {
    visible[box.dataset.layer] = box.checked;
    if (box.dataset.layer === "pruning") { labelsEl.hidden = !box.checked; }
    requestDraw();
  });
});
// One button between the scan (cloud and skeleton) and the models (after the cuts, and
// the ghost of what they remove), for a clear look at either.
var modelsButton = document.getElementById("models-toggle");
function setLayer(name, on) {
  var box = document.querySelector("input[data-layer=" + name + "]");
  if (!box || box.disabled) { return; }
  box.checked = on;
  visible[name] = on;
  if (name === "pruning") { labelsEl.hidden = !on; }
}
if (modelsButton) {
  modelsButton.addEventListener("click", function () {
    var show = modelsButton.dataset.showing !== "1";
    setLayer("cloud", !show);
    setLayer("model", show);
    setLayer("pruned", show);
    modelsButton.dataset.showing = show ? "1" : "0";
    modelsButton.textContent = show ? "Show the scan" : "Show the models";
    requestDraw();
  });
}
var sizeInput = document.getElementById("point-size");
pointSize = Number(sizeInput.value);
sizeInput.addEventListener("input", function () {
  pointSize = Number(sizeInput.value); requestDraw();
});
document.querySelectorAll("tr[data-pid]").forEach(function (row) {
  row.addEventListener("click", function () {  // look at that pruning point, closer
    var p = D.pruning.filter(function (q) { return String(q.id) === row.dataset.pid; })[0];
    if (!p) { return; }
    cam.target = p.position.slice();
    cam.dist = Math.max(radius * 0.25, Math.min(cam.dist, radius * 0.8));
    wrap.scrollIntoView({behavior: "smooth", block: "nearest"});
    requestDraw();
  });
});
window.addEventListener("resize", requestDraw);
setView.apply(null, PRESETS.reset);
draw();  // the first frame now, not on a frame callback that may never come
})();
