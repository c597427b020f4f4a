// Decoding and checking of a "rat-replay/1" recording (see viewer/README.md for the format).

const FORMAT = 'rat-replay/1';

const DTYPES = {
  f32: Float32Array, f64: Float64Array,
  i8: Int8Array, u8: Uint8Array, i16: Int16Array, u16: Uint16Array, i32: Int32Array, u32: Uint32Array,
};
const LITTLE_ENDIAN = new Uint8Array(new Uint16Array([1]).buffer)[0] === 1;

const ENGINE_COLORS = { mujoco: '#f08a24', rapier: '#2f7fe0', pybullet: '#2fae4a' };
const SPARE_COLORS = ['#9b4fd0', '#d8b400', '#e04a4a', '#14a3a3', '#f08a24', '#2f7fe0', '#2fae4a'];

class RecordingError extends Error {}

function fail(msg) {
  throw new RecordingError(msg);
}

function base64Bytes(s) {
  const bin = atob(s);
  const n = bin.length;
  const out = new Uint8Array(n);
  for (let i = 0; i < n; i++) out[i] = bin.charCodeAt(i);
  return out;
}

// A numeric array field: a JSON array of numbers (nested arrays are flattened) or a packed object
// {"dtype": "f32"|"f64"|"i8"|"u8"|"i16"|"u16"|"i32"|"u32", "scale": s, "b64": "..."} of
// little-endian values; the value is raw * scale. Returns a Float32Array (f32, i8, u8, i16, u16
// sources) or a Float64Array (f64, i32, u32 and plain JSON sources).
function decodeArray(v, what, expectLen, required) {
  if (v === undefined || v === null) {
    if (required) fail(`${what} is missing`);
    return null;
  }
  let out;
  if (Array.isArray(v)) {
    const flat = v.flat(Infinity);
    out = new Float64Array(flat.length);
    for (let i = 0; i < flat.length; i++) {
      const x = flat[i];
      if (typeof x !== 'number') fail(`${what}[${i}] is not a number`);
      out[i] = x;
    }
  } else if (typeof v === 'object' && typeof v.b64 === 'string') {
    const T = DTYPES[v.dtype];
    if (!T) fail(`${what}: unknown dtype ${JSON.stringify(v.dtype)}`);
    let bytes;
    try {
      bytes = base64Bytes(v.b64);
    } catch (e) {
      fail(`${what}: bad base64 (${e.message})`);
    }
    const size = T.BYTES_PER_ELEMENT;
    if (bytes.length % size) fail(`${what}: ${bytes.length} bytes is not a whole number of ${v.dtype}`);
    const n = bytes.length / size;
    let raw;
    if (LITTLE_ENDIAN || size === 1) {
      raw = new T(bytes.buffer, 0, n);
    } else {
      raw = new T(n);
      const dv = new DataView(bytes.buffer);
      const get = { f32: 'getFloat32', f64: 'getFloat64', i16: 'getInt16', u16: 'getUint16', i32: 'getInt32', u32: 'getUint32' }[v.dtype];
      for (let i = 0; i < n; i++) raw[i] = dv[get](i * size, true);
    }
    const scale = v.scale === undefined ? 1 : Number(v.scale);
    if (!Number.isFinite(scale)) fail(`${what}: bad scale`);
    const wide = v.dtype === 'f64' || v.dtype === 'i32' || v.dtype === 'u32';
    if (scale === 1 && (T === Float32Array || T === Float64Array)) {
      out = raw;
    } else {
      out = wide ? new Float64Array(n) : new Float32Array(n);
      for (let i = 0; i < n; i++) out[i] = raw[i] * scale;
    }
  } else {
    fail(`${what}: expected an array of numbers or {dtype, b64}`);
  }
  if (expectLen !== undefined && expectLen !== null && out.length !== expectLen) {
    fail(`${what}: ${out.length} numbers, expected ${expectLen}`);
  }
  return out;
}

function vec(v, n, what, dflt) {
  if (v === undefined || v === null) {
    if (dflt) return dflt.slice();
    fail(`${what} is missing`);
  }
  if (!Array.isArray(v) || v.length !== n || v.some((x) => typeof x !== 'number' || !Number.isFinite(x))) {
    fail(`${what}: expected ${n} numbers`);
  }
  return v.slice();
}

function positive(v, what) {
  if (typeof v !== 'number' || !(v > 0)) fail(`${what}: expected a positive number`);
  return v;
}

// A shape as the renderer wants it: type and size [a, b, c] (box: half extents; sphere: r, r, r;
// capsule and cylinder along local z: radius, radius, half length; plane: half extents x, y, 0).
function decodeShape(g, what, allowPlane) {
  const type = g.type;
  let size;
  if (type === 'box') size = vec(g.half_extents, 3, `${what}.half_extents`).map((x) => positive(x, `${what}.half_extents`));
  else if (type === 'sphere') { const r = positive(g.radius, `${what}.radius`); size = [r, r, r]; }
  else if (type === 'capsule' || type === 'cylinder') {
    const r = positive(g.radius, `${what}.radius`);
    const h = g.half_length === 0 ? 0 : positive(g.half_length, `${what}.half_length`);
    size = [r, r, h];
  } else if (type === 'plane' && allowPlane) {
    const he = g.half_extents === undefined || g.half_extents === null ? null : vec(g.half_extents, 2, `${what}.half_extents`);
    size = he ? [he[0], he[1], 0] : null;
  } else {
    return null;
  }
  return {
    type,
    size,
    pos: vec(g.pos, 3, `${what}.pos`, [0, 0, 0]),
    quat: vec(g.quat, 4, `${what}.quat`, [1, 0, 0, 0]),
    cls: typeof g.class === 'string' ? g.class : null,
    rgba: g.rgba ? vec(g.rgba, 4, `${what}.rgba`) : null,
    name: typeof g.name === 'string' ? g.name : '',
  };
}

function decodeRecording(raw) {
  const warnings = [];
  if (!raw || typeof raw !== 'object') fail('the recording is not a JSON object');
  if (typeof raw.format !== 'string' || !(raw.format === FORMAT || raw.format.startsWith(FORMAT + '.'))) {
    fail(`unsupported format ${JSON.stringify(raw.format)}; this viewer reads ${FORMAT}`);
  }
  const meta = raw.meta || {};
  const fps = positive(meta.frame_rate_hz, 'meta.frame_rate_hz');

  // Terrain.
  const terrainRaw = raw.terrain || {};
  const terrain = {
    name: terrainRaw.name || meta.terrain || '',
    finishX: typeof terrainRaw.finish_line_x_m === 'number' ? terrainRaw.finish_line_x_m : null,
    planes: [],
    solids: [],
  };
  (terrainRaw.primitives || []).forEach((p, i) => {
    const s = decodeShape(p, `terrain.primitives[${i}]`, true);
    if (!s) { warnings.push(`terrain.primitives[${i}]: unknown type ${JSON.stringify(p.type)}, not drawn`); return; }
    (s.type === 'plane' ? terrain.planes : terrain.solids).push(s);
  });
  if (terrain.planes.length === 0 && terrainRaw.ground !== false) {
    terrain.planes.push({ type: 'plane', size: null, pos: [0, 0, 0], quat: [1, 0, 0, 0], cls: 'ground', rgba: null, name: 'ground' });
  }

  // Robot model.
  const modelRaw = raw.model || fail('model is missing');
  if (!Array.isArray(modelRaw.bodies) || modelRaw.bodies.length === 0) fail('model.bodies: expected a non-empty list');
  const bodies = modelRaw.bodies.map((b, i) => {
    const cls = typeof b.class === 'string' ? b.class : 'body';
    const geoms = [];
    (b.geoms || []).forEach((g, j) => {
      const s = decodeShape(g, `model.bodies[${i}].geoms[${j}]`, false);
      if (!s) { warnings.push(`model.bodies[${i}].geoms[${j}]: unknown type ${JSON.stringify(g.type)}, not drawn`); return; }
      if (!s.cls) s.cls = cls;
      geoms.push(s);
    });
    return { name: String(b.name || `body ${i}`), cls, geoms };
  });
  const nb = bodies.length;
  const trunk = modelRaw.trunk_body === undefined ? 0 : modelRaw.trunk_body;
  if (!Number.isInteger(trunk) || trunk < 0 || trunk >= nb) fail('model.trunk_body: not a body index');
  const tendons = (modelRaw.tendons || []).map((t, i) => ({
    name: String(t.name || `tendon ${i}`),
    radius: typeof t.radius === 'number' && t.radius > 0 ? t.radius : 0.0008,
    cls: typeof t.class === 'string' ? t.class : 'tendon',
  }));
  const feet = Array.isArray(modelRaw.feet) && modelRaw.feet.length ? modelRaw.feet.map(String) : ['LF', 'RF', 'LH', 'RH'];
  const model = { name: modelRaw.name || '', bodies, trunk, tendons, feet, actionLabels: modelRaw.action_labels || null };

  // Runs.
  if (!Array.isArray(raw.runs) || raw.runs.length === 0) fail('runs: expected a non-empty list');
  const usedColors = new Set();
  const runs = raw.runs.map((r, i) => {
    const w = `runs[${i}]`;
    const engine = String(r.engine || `run ${i}`);
    const times = decodeArray(r.frame_times, `${w}.frame_times`, undefined, true);
    const nf = times.length;
    if (nf === 0) fail(`${w}.frame_times is empty`);
    for (let k = 1; k < nf; k++) if (!(times[k] > times[k - 1])) fail(`${w}.frame_times is not increasing at ${k}`);
    let color = r.color || ENGINE_COLORS[engine.toLowerCase()];
    if (!color || usedColors.has(color)) color = SPARE_COLORS.find((c) => !usedColors.has(c)) || '#808080';
    usedColors.add(color);
    const run = {
      index: i,
      engine,
      label: String(r.label || engine),
      color,
      rgb: hexToRgb(color) || [0.5, 0.5, 0.5],
      times: times instanceof Float64Array ? times : Float64Array.from(times),
      nf,
      pos: decodeArray(r.body_pos, `${w}.body_pos`, nf * nb * 3, true),
      quat: decodeArray(r.body_quat, `${w}.body_quat`, nf * nb * 4, true),
      footH: decodeArray(r.foot_heights, `${w}.foot_heights`, nf * feet.length, false),
      imuH: decodeArray(r.imu_height, `${w}.imu_height`, nf, false),
      imuPos: decodeArray(r.imu_pos, `${w}.imu_pos`, nf * 3, false),
      fwd: decodeArray(r.forward_distance, `${w}.forward_distance`, nf, false),
      events: (r.events || []).map((e) => ({ t: Number(e.t), kind: String(e.kind || 'event'), text: e.text ? String(e.text) : '' })),
      summary: r.summary && typeof r.summary === 'object' ? r.summary : null,
    };
    // Actions, on the frame times or on their own times.
    run.actionTimes = r.action_times ? decodeArray(r.action_times, `${w}.action_times`) : run.times;
    run.actions = decodeArray(r.actions, `${w}.actions`, undefined, false);
    run.nAct = 0;
    if (run.actions) {
      const na = run.actionTimes.length;
      if (na === 0 || run.actions.length % na) fail(`${w}.actions: ${run.actions.length} numbers for ${na} times`);
      run.nAct = run.actions.length / na;
    }
    run.actionLabels = r.action_labels || model.actionLabels;
    // Variable-length per-frame lists: offsets + flat points.
    const offsets = (name, count, ptsName) => {
      const off = decodeArray(r[name], `${w}.${name}`, count + 1, false);
      if (!off) return [null, null];
      const pts = decodeArray(r[ptsName], `${w}.${ptsName}`, off[count] * 3, true);
      if (off[0] !== 0) fail(`${w}.${name}[0] must be 0`);
      for (let k = 1; k <= count; k++) if (off[k] < off[k - 1]) fail(`${w}.${name} decreases at ${k}`);
      return [off, pts];
    };
    [run.contactOff, run.contactPts] = offsets('contact_offsets', nf, 'contact_points');
    [run.tendonOff, run.tendonPts] = tendons.length ? offsets('tendon_offsets', nf * tendons.length, 'tendon_points') : [null, null];
    for (let k = 0; k < nf * nb * 4; k += 4) {
      const q = run.quat;
      if (q[k] === 0 && q[k + 1] === 0 && q[k + 2] === 0 && q[k + 3] === 0) q[k] = 1;
    }
    return run;
  });
  let duration = Math.max(...runs.map((r) => r.times[r.nf - 1]));
  if (typeof meta.duration_s === 'number' && meta.duration_s > duration) duration = meta.duration_s;
  const t0 = Math.min(...runs.map((r) => r.times[0]));
  return { meta, fps, terrain, model, runs, duration, t0, warnings };
}
