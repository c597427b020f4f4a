// WebGL2 renderer. The scene is a list of instances of unit meshes (box, sphere, cylinder) with a
// model matrix and a colour each; per viewport they are transformed on the CPU into one vertex
// batch and drawn with one call per pass (opaque, translucent): a software rasteriser pays dearly
// per instance of an instanced draw. Small spheres are point sprites. No library.

const MESH_VS = `#version 300 es
layout(location = 0) in vec3 aPos;
layout(location = 1) in vec3 aNormal;
layout(location = 2) in vec4 aColor;
uniform mat4 uViewProj;
out vec3 vN;
out vec3 vW;
out vec4 vC;
void main() {
  vN = aNormal;
  vW = aPos;
  vC = aColor;
  gl_Position = uViewProj * vec4(aPos, 1.0);
}`;

const MESH_FS = `#version 300 es
precision highp float;
in vec3 vN;
in vec3 vW;
in vec4 vC;
uniform vec3 uEye;
uniform vec3 uLight;
out vec4 outColor;
void main() {
  vec3 n = normalize(vN);
  vec3 v = normalize(uEye - vW);
  if (dot(n, v) < 0.0) n = -n;
  float key = max(dot(n, uLight), 0.0);
  float head = max(dot(n, v), 0.0);
  float sky = 0.5 + 0.5 * n.z;
  outColor = vec4(vC.rgb * (0.26 + 0.44 * key + 0.2 * head + 0.12 * sky), vC.a);
}`;

// The ground: a flat quad, then its grid lines and finish line as geometry on top (a per-pixel
// procedural grid costs a software rasteriser more than the whole robot).
const FLAT_VS = `#version 300 es
layout(location = 0) in vec3 aPos;
uniform mat4 uModel;
uniform mat4 uViewProj;
void main() {
  gl_Position = uViewProj * uModel * vec4(aPos, 1.0);
}`;

const FLAT_FS = `#version 300 es
precision mediump float;
uniform vec3 uColor;
out vec4 outColor;
void main() {
  outColor = vec4(uColor, 1.0);
}`;

// Grid lines (kind 0 minor, 1 major) fading with distance, and finish-line squares (2 white,
// 3 black), in the plane's frame.
const GRID_VS = `#version 300 es
layout(location = 0) in vec3 aPos;
layout(location = 1) in float aKind;
uniform mat4 uModel;
uniform mat4 uViewProj;
out vec3 vW;
out float vK;
void main() {
  vec4 w = uModel * vec4(aPos, 1.0);
  vW = w.xyz;
  vK = aKind;
  gl_Position = uViewProj * w;
}`;

const GRID_FS = `#version 300 es
precision highp float;
in vec3 vW;
in float vK;
uniform vec3 uEye;
uniform float uFade;
out vec4 outColor;
void main() {
  float d = length(vW - uEye);
  if (vK < 0.5) outColor = vec4(0.60, 0.60, 0.59, 0.75 * clamp(1.0 - d / uFade, 0.0, 1.0));
  else if (vK < 1.5) outColor = vec4(0.40, 0.40, 0.40, 0.9 * clamp(1.0 - d / (3.0 * uFade), 0.25, 1.0));
  else if (vK < 2.5) outColor = vec4(0.96, 0.96, 0.96, 1.0);
  else outColor = vec4(0.12, 0.12, 0.12, 1.0);
}`;

// Small spheres (a few pixels across: contacts, feet, tail and leg joints) as shaded point sprites:
// one vertex instead of dozens of triangles each. The instance layout is the meshes' one.
const POINT_VS = `#version 300 es
layout(location = 2) in vec4 aM0;
layout(location = 5) in vec4 aM3;
layout(location = 6) in vec4 aColor;
uniform mat4 uViewProj;
uniform float uPxScale;
out vec4 vC;
void main() {
  gl_Position = uViewProj * vec4(aM3.xyz, 1.0);
  gl_PointSize = max(2.0 * length(aM0.xyz) * uPxScale / max(gl_Position.w, 1e-6), 1.0);
  vC = aColor;
}`;

const POINT_FS = `#version 300 es
precision highp float;
in vec4 vC;
uniform vec3 uRight;
uniform vec3 uUp;
uniform vec3 uBack;
uniform vec3 uLight;
out vec4 outColor;
void main() {
  vec2 d = gl_PointCoord * 2.0 - 1.0;
  float rr = dot(d, d);
  if (rr > 1.0) discard;
  vec3 n = normalize(d.x * uRight - d.y * uUp + sqrt(1.0 - rr) * uBack);
  float key = max(dot(n, uLight), 0.0);
  float head = max(dot(n, uBack), 0.0);
  float sky = 0.5 + 0.5 * n.z;
  outColor = vec4(vC.rgb * (0.26 + 0.44 * key + 0.2 * head + 0.12 * sky), vC.a);
}`;

function compile(gl, vsSrc, fsSrc) {
  const mk = (type, src) => {
    const s = gl.createShader(type);
    gl.shaderSource(s, src);
    gl.compileShader(s);
    if (!gl.getShaderParameter(s, gl.COMPILE_STATUS)) throw new Error('shader: ' + gl.getShaderInfoLog(s));
    return s;
  };
  const p = gl.createProgram();
  gl.attachShader(p, mk(gl.VERTEX_SHADER, vsSrc));
  gl.attachShader(p, mk(gl.FRAGMENT_SHADER, fsSrc));
  gl.linkProgram(p);
  if (!gl.getProgramParameter(p, gl.LINK_STATUS)) throw new Error('program: ' + gl.getProgramInfoLog(p));
  const u = {};
  const n = gl.getProgramParameter(p, gl.ACTIVE_UNIFORMS);
  for (let i = 0; i < n; i++) {
    const info = gl.getActiveUniform(p, i);
    u[info.name] = gl.getUniformLocation(p, info.name);
  }
  return { p, u };
}

function boxMesh() {
  const P = [], N = [], I = [];
  const faces = [
    [[1, 0, 0], [0, 1, 0], [0, 0, 1]], [[-1, 0, 0], [0, 0, 1], [0, 1, 0]],
    [[0, 1, 0], [0, 0, 1], [1, 0, 0]], [[0, -1, 0], [1, 0, 0], [0, 0, 1]],
    [[0, 0, 1], [1, 0, 0], [0, 1, 0]], [[0, 0, -1], [0, 1, 0], [1, 0, 0]],
  ];
  for (const [n, a, b] of faces) {
    const base = P.length / 3;
    for (const [sa, sb] of [[-1, -1], [1, -1], [1, 1], [-1, 1]]) {
      P.push(n[0] + sa * a[0] + sb * b[0], n[1] + sa * a[1] + sb * b[1], n[2] + sa * a[2] + sb * b[2]);
      N.push(n[0], n[1], n[2]);
    }
    I.push(base, base + 1, base + 2, base, base + 2, base + 3);
  }
  return { P, N, I };
}

function sphereMesh(lat, lon) {
  const P = [], N = [], I = [];
  for (let i = 0; i <= lat; i++) {
    const th = (i / lat) * Math.PI;
    for (let j = 0; j <= lon; j++) {
      const ph = (j / lon) * 2 * Math.PI;
      const x = Math.sin(th) * Math.cos(ph), y = Math.sin(th) * Math.sin(ph), z = Math.cos(th);
      P.push(x, y, z);
      N.push(x, y, z);
    }
  }
  for (let i = 0; i < lat; i++) {
    for (let j = 0; j < lon; j++) {
      const a = i * (lon + 1) + j, b = a + lon + 1;
      I.push(a, b, a + 1, a + 1, b, b + 1);
    }
  }
  return { P, N, I };
}

function cylinderMesh(seg, capped) {
  const P = [], N = [], I = [];
  for (let j = 0; j <= seg; j++) {
    const ph = (j / seg) * 2 * Math.PI, x = Math.cos(ph), y = Math.sin(ph);
    P.push(x, y, -1, x, y, 1);
    N.push(x, y, 0, x, y, 0);
  }
  for (let j = 0; j < seg; j++) {
    const a = 2 * j;
    I.push(a, a + 2, a + 1, a + 1, a + 2, a + 3);
  }
  for (const z of capped ? [-1, 1] : []) {
    const c = P.length / 3;
    P.push(0, 0, z);
    N.push(0, 0, z);
    for (let j = 0; j <= seg; j++) {
      const ph = (j / seg) * 2 * Math.PI;
      P.push(Math.cos(ph), Math.sin(ph), z);
      N.push(0, 0, z);
    }
    for (let j = 0; j < seg; j++) I.push(c, c + 1 + j, c + 2 + j);
  }
  return { P, N, I };
}

// A growable list of instances: 16 floats of model matrix + 4 of colour each.
class Instances {
  constructor() {
    this.data = new Float32Array(20 * 128);
    this.n = 0;
  }
  reset() {
    this.n = 0;
  }
  // Reserves one instance and returns its float offset; the caller writes 20 floats there.
  alloc() {
    if ((this.n + 1) * 20 > this.data.length) {
      const d = new Float32Array(this.data.length * 2);
      d.set(this.data);
      this.data = d;
    }
    return 20 * this.n++;
  }
  push(px, py, pz, qw, qx, qy, qz, sx, sy, sz, rgb, a) {
    const o = this.alloc();
    poseMatrixInto(this.data, o, px, py, pz, qw, qx, qy, qz, sx, sy, sz);
    this.data[o + 16] = rgb[0];
    this.data[o + 17] = rgb[1];
    this.data[o + 18] = rgb[2];
    this.data[o + 19] = a;
  }
}

const MESH_KINDS = ['box', 'sphere', 'sphereLo', 'cylinder', 'cylinderLo', 'tube', 'tubeLo'];
const ALL_KINDS = MESH_KINDS.concat(['point']);

// One scene to draw: instances per mesh kind, opaque and translucent. Spheres and cylinders take a
// mesh fine enough for their size on the screen (a software rasteriser pays for every triangle).
class SceneLists {
  constructor() {
    this.opaque = {};
    this.clear = {};
    for (const k of ALL_KINDS) { this.opaque[k] = new Instances(); this.clear[k] = new Instances(); }
    this.eye = [0, 0, 0];
    this.pxPerRad = 500;
  }
  // eye: camera position; pxPerRad: device pixels per radian of view (viewport height / fovy).
  reset(eye, pxPerRad) {
    for (const k of ALL_KINDS) { this.opaque[k].reset(); this.clear[k].reset(); }
    if (eye) { this.eye = eye; this.pxPerRad = pxPerRad; }
  }
  count() {
    let n = 0;
    for (const k of ALL_KINDS) n += this.opaque[k].n + this.clear[k].n;
    return n;
  }
  px(r, x, y, z) {
    const d = Math.hypot(x - this.eye[0], y - this.eye[1], z - this.eye[2]);
    return (r * this.pxPerRad) / Math.max(d, 1e-6);
  }
  box(x, y, z, qw, qx, qy, qz, hx, hy, hz, rgb, a) {
    (a < 1 ? this.clear : this.opaque).box.push(x, y, z, qw, qx, qy, qz, hx, hy, hz, rgb, a);
  }
  sphere(x, y, z, qw, qx, qy, qz, r, rgb, a) {
    const px = this.px(r, x, y, z);
    const kind = px >= 14 ? 'sphere' : px >= 6 ? 'sphereLo' : 'point';
    (a < 1 ? this.clear : this.opaque)[kind].push(x, y, z, qw, qx, qy, qz, r, r, r, rgb, a);
  }
  // capped: false for a capsule's body, whose ends are inside its spheres.
  cylinder(x, y, z, qw, qx, qy, qz, r, hl, rgb, a, capped) {
    const fine = this.px(r, x, y, z) >= 6;
    const kind = capped === false ? (fine ? 'tube' : 'tubeLo') : fine ? 'cylinder' : 'cylinderLo';
    (a < 1 ? this.clear : this.opaque)[kind].push(x, y, z, qw, qx, qy, qz, r, r, hl, rgb, a);
  }
}

function rendererName(gl) {
  const ext = gl.getExtension('WEBGL_debug_renderer_info');
  return String(ext ? gl.getParameter(ext.UNMASKED_RENDERER_WEBGL) : gl.getParameter(gl.RENDERER));
}

// A software rasteriser (SwiftShader, llvmpipe) pays for every pixel and every MSAA sample on the
// CPU: such a renderer gets no multisampling, and the page starts it at a reduced resolution.
function probeSoftware() {
  const gl = document.createElement('canvas').getContext('webgl2');
  return !!gl && /swiftshader|llvmpipe|softpipe|software/i.test(rendererName(gl));
}

function createRenderer(canvas) {
  const software = probeSoftware();
  const gl = canvas.getContext('webgl2', { antialias: !software, alpha: false, depth: true, preserveDrawingBuffer: false });
  if (!gl) throw new Error('WebGL 2 is not available in this browser');
  const mesh = compile(gl, MESH_VS, MESH_FS);
  const point = compile(gl, POINT_VS, POINT_FS);
  const flat = compile(gl, FLAT_VS, FLAT_FS);
  const grid = compile(gl, GRID_VS, GRID_FS);
  let planes = [];
  const instanceBuf = gl.createBuffer();

  const makeVao = (m) => {
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    const pb = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, pb);
    gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(m.P), gl.STATIC_DRAW);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 0, 0);
    const ib = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, ib);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, new Uint16Array(m.I), gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    return { vao, count: m.I.length };
  };
  const cpuMesh = (m) => ({ P: new Float32Array(m.P), N: new Float32Array(m.N), I: new Uint16Array(m.I) });
  const meshes = {
    box: cpuMesh(boxMesh()),
    sphere: cpuMesh(sphereMesh(12, 20)),
    sphereLo: cpuMesh(sphereMesh(6, 10)),
    cylinder: cpuMesh(cylinderMesh(18, true)),
    cylinderLo: cpuMesh(cylinderMesh(7, true)),
    tube: cpuMesh(cylinderMesh(18, false)),
    tubeLo: cpuMesh(cylinderMesh(7, false)),
  };
  // The batch: 10 floats a vertex (world position, world normal, colour), 32-bit indices.
  const batchVao = gl.createVertexArray();
  const batchBuf = gl.createBuffer();
  const batchIdx = gl.createBuffer();
  gl.bindVertexArray(batchVao);
  gl.bindBuffer(gl.ARRAY_BUFFER, batchBuf);
  gl.enableVertexAttribArray(0);
  gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 40, 0);
  gl.enableVertexAttribArray(1);
  gl.vertexAttribPointer(1, 3, gl.FLOAT, false, 40, 12);
  gl.enableVertexAttribArray(2);
  gl.vertexAttribPointer(2, 4, gl.FLOAT, false, 40, 24);
  gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, batchIdx);
  gl.bindVertexArray(null);
  let bv = new Float32Array(10 * 8192);
  let bi = new Uint32Array(3 * 8192);

  // Transforms every instance of `lists` (kind -> Instances) into the batch; returns the index count.
  function buildBatch(lists) {
    let nv = 0, ni = 0;
    for (const kind of MESH_KINDS) {
      const inst = lists[kind];
      if (!inst.n) continue;
      const { P, N, I } = meshes[kind];
      const mv = P.length / 3;
      if ((nv + inst.n * mv) * 10 > bv.length) { const d = new Float32Array(Math.max(2 * bv.length, (nv + inst.n * mv) * 10)); d.set(bv); bv = d; }
      if (ni + inst.n * I.length > bi.length) { const d = new Uint32Array(Math.max(2 * bi.length, ni + inst.n * I.length)); d.set(bi); bi = d; }
      const D = inst.data;
      for (let j = 0; j < inst.n; j++) {
        const o = j * 20;
        const m0 = D[o], m1 = D[o + 1], m2 = D[o + 2], m4 = D[o + 4], m5 = D[o + 5], m6 = D[o + 6];
        const m8 = D[o + 8], m9 = D[o + 9], m10 = D[o + 10], m12 = D[o + 12], m13 = D[o + 13], m14 = D[o + 14];
        // Normals of a scaled shape: R S^-1 n = M (n / s^2).
        const ix = 1 / Math.max(m0 * m0 + m1 * m1 + m2 * m2, 1e-24);
        const iy = 1 / Math.max(m4 * m4 + m5 * m5 + m6 * m6, 1e-24);
        const iz = 1 / Math.max(m8 * m8 + m9 * m9 + m10 * m10, 1e-24);
        const r = D[o + 16], g = D[o + 17], b = D[o + 18], a = D[o + 19];
        const base = nv;
        let w = nv * 10;
        for (let v = 0; v < mv; v++) {
          const x = P[3 * v], y = P[3 * v + 1], z = P[3 * v + 2];
          const nx = N[3 * v] * ix, ny = N[3 * v + 1] * iy, nz = N[3 * v + 2] * iz;
          bv[w] = m0 * x + m4 * y + m8 * z + m12;
          bv[w + 1] = m1 * x + m5 * y + m9 * z + m13;
          bv[w + 2] = m2 * x + m6 * y + m10 * z + m14;
          bv[w + 3] = m0 * nx + m4 * ny + m8 * nz;
          bv[w + 4] = m1 * nx + m5 * ny + m9 * nz;
          bv[w + 5] = m2 * nx + m6 * ny + m10 * nz;
          bv[w + 6] = r; bv[w + 7] = g; bv[w + 8] = b; bv[w + 9] = a;
          w += 10;
        }
        nv += mv;
        for (let q = 0; q < I.length; q++) bi[ni++] = base + I[q];
      }
    }
    if (ni) {
      gl.bindBuffer(gl.ARRAY_BUFFER, batchBuf);
      gl.bufferData(gl.ARRAY_BUFFER, bv.subarray(0, nv * 10), gl.STREAM_DRAW);
      gl.bindVertexArray(batchVao);
      gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, bi.subarray(0, ni), gl.STREAM_DRAW);
    }
    return ni;
  }

  function drawBatch(lists) {
    const ni = buildBatch(lists);
    if (!ni) return;
    gl.bindVertexArray(batchVao);
    gl.drawElements(gl.TRIANGLES, ni, gl.UNSIGNED_INT, 0);
  }

  const pointVao = gl.createVertexArray();
  gl.bindVertexArray(pointVao);
  gl.bindBuffer(gl.ARRAY_BUFFER, instanceBuf);
  for (let i = 0; i < 5; i++) {
    gl.enableVertexAttribArray(2 + i);
    gl.vertexAttribPointer(2 + i, 4, gl.FLOAT, false, 80, 16 * i);
  }
  gl.bindVertexArray(null);
  const quad = makeVao({ P: [-1, -1, 0, 1, -1, 0, 1, 1, 0, -1, 1, 0], N: null, I: [0, 1, 2, 0, 2, 3] });
  const light = [0.35, -0.45, 0.82];
  const ln = Math.hypot(...light);
  const lightDir = light.map((x) => x / ln);

  // Grid lines, made per view on the CPU: only those within the fade distance of the eye, each cut
  // at the camera's near plane (a line with an end behind the camera may not be drawn at all).
  const gridVao = gl.createVertexArray();
  const gridBuf = gl.createBuffer();
  let gridData = new Float32Array(8 * 1024);
  function drawGridBuffer(buf, mode, count) {
    gl.bindBuffer(gl.ARRAY_BUFFER, buf);
    gl.enableVertexAttribArray(0);
    gl.vertexAttribPointer(0, 3, gl.FLOAT, false, 16, 0);
    gl.enableVertexAttribArray(1);
    gl.vertexAttribPointer(1, 1, gl.FLOAT, false, 16, 12);
    gl.drawArrays(mode, 0, count);
  }
  function gridLines(pl, cam) {
    const m = pl.pose;
    // Eye and view direction in the plane's frame (the pose's rotation is orthonormal).
    const ex = cam.eye[0] - m[12], ey = cam.eye[1] - m[13], ez = cam.eye[2] - m[14];
    const e = [m[0] * ex + m[1] * ey + m[2] * ez, m[4] * ex + m[5] * ey + m[6] * ez, m[8] * ex + m[9] * ey + m[10] * ez];
    const b = cam.back;
    const f = [-(m[0] * b[0] + m[1] * b[1] + m[2] * b[2]), -(m[4] * b[0] + m[5] * b[1] + m[6] * b[2]), -(m[8] * b[0] + m[9] * b[1] + m[10] * b[2])];
    const near = cam.near * 1.01;
    const lift = 0.0002;
    let n = 0;
    const push = (x0, y0, x1, y1, k) => {
      let sa = (x0 - e[0]) * f[0] + (y0 - e[1]) * f[1] + (lift - e[2]) * f[2] - near;
      let sb = (x1 - e[0]) * f[0] + (y1 - e[1]) * f[1] + (lift - e[2]) * f[2] - near;
      if (sa < 0 && sb < 0) return;
      if (sa < 0) { const a = sa / (sa - sb); x0 += (x1 - x0) * a; y0 += (y1 - y0) * a; }
      else if (sb < 0) { const a = sb / (sb - sa); x1 += (x0 - x1) * a; y1 += (y0 - y1) * a; }
      if ((n + 1) * 8 > gridData.length) { const d = new Float32Array(gridData.length * 2); d.set(gridData); gridData = d; }
      gridData.set([x0, y0, lift, k, x1, y1, lift, k], n * 8);
      n++;
    };
    for (const [step, k, reach] of [[0.1, 0, cam.fade], [1, 1, 3 * cam.fade]]) {
      const u0 = Math.max(-pl.hx, e[0] - reach), u1 = Math.min(pl.hx, e[0] + reach);
      const v0 = Math.max(-pl.hy, e[1] - reach), v1 = Math.min(pl.hy, e[1] + reach);
      if (u0 >= u1 || v0 >= v1) continue;
      for (let i = Math.ceil((pl.ox + u0) / step - 1e-9); i <= Math.floor((pl.ox + u1) / step + 1e-9); i++) {
        if (k === 0 && i % 10 === 0) continue;
        const u = i * step - pl.ox;
        push(u, v0, u, v1, k);
      }
      for (let i = Math.ceil((pl.oy + v0) / step - 1e-9); i <= Math.floor((pl.oy + v1) / step + 1e-9); i++) {
        if (k === 0 && i % 10 === 0) continue;
        const v = i * step - pl.oy;
        push(u0, v, u1, v, k);
      }
    }
    return n;
  }

  function drawPoints(inst, cam, pxScale) {
    if (inst.n === 0) return;
    gl.useProgram(point.p);
    gl.uniformMatrix4fv(point.u.uViewProj, false, cam.viewProj);
    gl.uniform1f(point.u.uPxScale, pxScale);
    gl.uniform3fv(point.u.uRight, cam.right);
    gl.uniform3fv(point.u.uUp, cam.upv);
    gl.uniform3fv(point.u.uBack, cam.back);
    gl.uniform3fv(point.u.uLight, lightDir);
    gl.bindVertexArray(pointVao);
    gl.bindBuffer(gl.ARRAY_BUFFER, instanceBuf);
    gl.bufferData(gl.ARRAY_BUFFER, inst.data.subarray(0, inst.n * 20), gl.STREAM_DRAW);
    gl.drawArrays(gl.POINTS, 0, inst.n);
    gl.useProgram(mesh.p);
  }

  return {
    gl,
    software,
    info() {
      return { version: gl.getParameter(gl.VERSION), renderer: rendererName(gl), software, antialias: !!gl.getContextAttributes().antialias };
    },
    // Device-pixel size of the drawing buffer.
    resize(w, h) {
      if (canvas.width !== w || canvas.height !== h) {
        canvas.width = w;
        canvas.height = h;
      }
    },
    // Fills a device-pixel rectangle (y from the top) with a colour.
    fillRect(x, y, w, h, rgb) {
      gl.enable(gl.SCISSOR_TEST);
      gl.scissor(x, canvas.height - y - h, w, h);
      gl.clearColor(rgb[0], rgb[1], rgb[2], 1);
      gl.clear(gl.COLOR_BUFFER_BIT);
    },
    // Ground planes: [{pose: Float32Array(16) without scale, hx, hy, ox, oy, finishX}]: a quad of
    // half extents hx, hy centred at the pose's origin, grid lines where ox + u and oy + v (the
    // plane-frame coordinates from the plane's own origin) are multiples of 0.1 m, and a finish
    // line across at ox + u = finishX (null for none).
    setPlanes(list) {
      planes = list.map((pl) => {
        const model = new Float32Array(pl.pose);
        for (let i = 0; i < 3; i++) { model[i] *= pl.hx; model[4 + i] *= pl.hy; }
        const P = [];
        if (pl.finishX !== null && Math.abs(pl.finishX - pl.ox) < pl.hx) {
          const fx = pl.finishX - pl.ox, sq = 0.02, z = 0.0004;
          const square = (x0, y0, x1, y1, k) => {
            P.push(x0, y0, z, k, x1, y0, z, k, x1, y1, z, k, x0, y0, z, k, x1, y1, z, k, x0, y1, z, k);
          };
          const w = Math.min(pl.hy, 0.8);
          square(fx - sq, -w, fx + sq, w, 2);
          for (let j = 0; j < Math.round((2 * w) / sq); j++) {
            const y0 = -w + j * sq;
            square(j % 2 ? fx - sq : fx, y0, j % 2 ? fx : fx + sq, y0 + sq, 3);
          }
        }
        let finish = null;
        if (P.length) {
          finish = { buf: gl.createBuffer(), n: P.length / 4 };
          gl.bindBuffer(gl.ARRAY_BUFFER, finish.buf);
          gl.bufferData(gl.ARRAY_BUFFER, new Float32Array(P), gl.STATIC_DRAW);
        }
        return { model, pose: new Float32Array(pl.pose), hx: pl.hx, hy: pl.hy, ox: pl.ox, oy: pl.oy, finish };
      });
    },
    // vp: device-pixel viewport {x, y, w, h} with y from the top; cam: {viewProj, eye, fade, ...};
    // lists: SceneLists.
    drawViewport(vp, cam, lists) {
      const y = canvas.height - vp.y - vp.h;
      gl.enable(gl.SCISSOR_TEST);
      gl.viewport(vp.x, y, vp.w, vp.h);
      gl.scissor(vp.x, y, vp.w, vp.h);
      gl.clearColor(0.905, 0.925, 0.945, 1);
      gl.clear(gl.COLOR_BUFFER_BIT | gl.DEPTH_BUFFER_BIT);
      gl.enable(gl.DEPTH_TEST);
      gl.depthFunc(gl.LEQUAL);
      gl.disable(gl.CULL_FACE);
      gl.disable(gl.BLEND);
      gl.depthMask(true);

      gl.useProgram(flat.p);
      gl.uniformMatrix4fv(flat.u.uViewProj, false, cam.viewProj);
      gl.uniform3fv(flat.u.uColor, [0.862, 0.862, 0.845]);
      gl.bindVertexArray(quad.vao);
      gl.enable(gl.POLYGON_OFFSET_FILL);
      gl.polygonOffset(1, 1);
      for (const pl of planes) {
        gl.uniformMatrix4fv(flat.u.uModel, false, pl.model);
        gl.drawElements(gl.TRIANGLES, quad.count, gl.UNSIGNED_SHORT, 0);
      }
      gl.disable(gl.POLYGON_OFFSET_FILL);
      gl.useProgram(grid.p);
      gl.uniformMatrix4fv(grid.u.uViewProj, false, cam.viewProj);
      gl.uniform3fv(grid.u.uEye, cam.eye);
      gl.uniform1f(grid.u.uFade, cam.fade);
      gl.bindVertexArray(gridVao);
      for (const pl of planes) {
        gl.uniformMatrix4fv(grid.u.uModel, false, pl.pose);
        if (pl.finish) drawGridBuffer(pl.finish.buf, gl.TRIANGLES, pl.finish.n);
        const n = gridLines(pl, cam);
        if (n) {
          gl.bindBuffer(gl.ARRAY_BUFFER, gridBuf);
          gl.bufferData(gl.ARRAY_BUFFER, gridData.subarray(0, n * 8), gl.STREAM_DRAW);
          gl.enable(gl.BLEND);
          gl.blendFuncSeparate(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA, gl.ONE, gl.ONE_MINUS_SRC_ALPHA);
          gl.depthMask(false);
          drawGridBuffer(gridBuf, gl.LINES, 2 * n);
          gl.depthMask(true);
          gl.disable(gl.BLEND);
        }
      }

      gl.useProgram(mesh.p);
      gl.uniformMatrix4fv(mesh.u.uViewProj, false, cam.viewProj);
      gl.uniform3fv(mesh.u.uEye, cam.eye);
      gl.uniform3fv(mesh.u.uLight, lightDir);
      // Device pixels per metre at unit depth, for the point sprites' size.
      const pxScale = vp.h / (2 * Math.tan(cam.fovy / 2));
      drawBatch(lists.opaque);
      drawPoints(lists.opaque.point, cam, pxScale);
      gl.enable(gl.BLEND);
      gl.blendFuncSeparate(gl.SRC_ALPHA, gl.ONE_MINUS_SRC_ALPHA, gl.ONE, gl.ONE_MINUS_SRC_ALPHA);
      gl.depthMask(false);
      drawBatch(lists.clear);
      drawPoints(lists.clear.point, cam, pxScale);
      gl.depthMask(true);
      gl.disable(gl.BLEND);
      gl.bindVertexArray(null);
    },
    error() {
      return gl.getError();
    },
  };
}
