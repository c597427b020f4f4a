// The replay page: state, playback loop, scene building, UI, and the window.ratReplay test API.

// Everything but the trunk is nearly grey (chroma under 5 %), so that the engines' colours, which
// the trunk wears, stand out (the browser test finds trunks by hue).
const CLASS_COLORS = {
  head: '#c6c0bc', spine: '#b5b1ad', pelvis: '#b5b1ad', body: '#b1aeab', leg: '#9ea2a6',
  servo: '#414448', foot: '#38383c', tail: '#cdc7c4', tendon: '#26262a', other: '#a8a8a8',
};
const OBSTACLE_COLOR = '#9aa1a8';
const CONTACT_COLOR = '#e0248f';
const CONTACT_RADIUS = 0.004;
const GHOST_ALPHA = 0.42;
const ACTION_COLORS = ['#1b9e77', '#d95f02', '#7570b3', '#e7298a', '#66a61e', '#e6ab02', '#a6761d', '#555555'];
const SPEEDS = [0.25, 0.5, 1, 2, 4];
// The adaptive resolution goes no lower: below it a frame's fixed costs dominate anyway.
const MIN_SCALE = 0.5;
const SEPARATOR = [0.25, 0.27, 0.3];
const MAX_LAG = 5;
const CAMERA_DEFAULT = { az: -115 * DEG, el: 20 * DEG, dist: 0.55, fovy: 40 * DEG };

const $ = (id) => document.getElementById(id);

function showMessage(text, isError) {
  document.body.classList.add('empty');
  const el = $('message');
  el.textContent = text;
  el.hidden = false;
  el.className = isError ? 'error' : '';
}

function main() {
  const dataEl = $('rat-replay-data');
  const text = dataEl ? dataEl.textContent.trim() : '';
  if (!text || text.startsWith('/*')) {
    showMessage('This is the replay page template without a recording. Make a page with rat-bench replay, or with viewer/tools/make_sample.py for a synthetic one.', false);
    window.ratReplay = { ready: false, error: 'no recording' };
    return;
  }
  let rec;
  try {
    rec = decodeRecording(JSON.parse(text));
  } catch (e) {
    showMessage('Cannot read the recording: ' + e.message, true);
    console.error('rat-replay: cannot read the recording: ' + e.message);
    window.ratReplay = { ready: false, error: e.message };
    return;
  }
  for (const w of rec.warnings) console.warn('rat-replay: ' + w);
  let renderer;
  try {
    renderer = createRenderer($('gl'));
  } catch (e) {
    showMessage('Cannot draw in 3D: ' + e.message, true);
    console.error('rat-replay: ' + e.message);
    window.ratReplay = { ready: false, error: e.message };
    return;
  }
  new Replay(rec, renderer);
}

class Replay {
  constructor(rec, renderer) {
    this.rec = rec;
    this.r = renderer;
    this.runs = rec.runs;
    this.model = rec.model;
    const nb = this.model.bodies.length;
    for (const run of this.runs) {
      run.bp = new Float64Array(nb * 3);
      run.bq = new Float64Array(nb * 4);
      run.cur = { k: 0, a: 0, near: 0, ended: false };
    }
    this.t0 = rec.t0;
    this.t1 = rec.duration;
    this.nFrames = Math.round((this.t1 - this.t0) * rec.fps) + 1;
    this.t = this.t0;
    this.playing = false;
    this.speed = 1;
    this.mode = this.runs.length > 1 ? 'side' : 'overlay';
    this.focus = 0;
    this.loop = false;
    this.showContacts = true;
    this.showTendons = true;
    this.cam = { mode: 'follow', az: CAMERA_DEFAULT.az, el: CAMERA_DEFAULT.el, dist: CAMERA_DEFAULT.dist, fovy: CAMERA_DEFAULT.fovy, target: [0, 0, 0.05] };
    this.lists = new SceneLists();
    this.viewports = [];
    this.dirty = true;
    this.lastNow = performance.now();
    // Adaptive resolution: the fraction of the full device resolution drawn while playing or
    // interacting, lowered when frames take longer than the recorded frame rate allows.
    this.scale = renderer.software ? 0.6 : 1;
    this.costEma = null;
    this.basePeriod = 1000 / 60;
    this.prevTick = null;
    this.renderedPrevTick = false;
    this.lastAdapt = 0;
    this.refineAt = null;
    this.shownFrame = -1;
    this.playFrame = 0;
    this.resetStats();
    this.tmp = new Float64Array(8);
    this.colors = {};
    for (const [k, v] of Object.entries(CLASS_COLORS)) this.colors[k] = hexToRgb(v);
    this.obstacleRgb = hexToRgb(OBSTACLE_COLOR);
    this.contactRgb = hexToRgb(CONTACT_COLOR);
    this.computeBounds();
    this.buildPlanes();
    this.buildUi();
    this.applyHash();
    this.exposeApi();
    const loop = (now) => {
      requestAnimationFrame(loop);
      this.tick(now);
    };
    requestAnimationFrame(loop);
    this.redraw();
  }

  // -- time and poses -------------------------------------------------------------------------
  frameIndex(t) {
    return clamp(Math.floor((t - this.t0) * this.rec.fps + 1e-6), 0, this.nFrames - 1);
  }

  // While playing at 1x or faster the page shows recorded frames, one after the other: at most
  // one more per animation frame (more at high speed) unless it has fallen more than MAX_LAG (5)
  // frames behind the clock, so that a late frame delays the next ones a little instead of
  // skipping them. Paused or in slow motion it shows the clock's time, interpolated.
  framePaced() {
    return this.playing && this.speed >= 1;
  }

  displayFrame() {
    return this.framePaced() ? this.playFrame : this.frameIndex(this.t);
  }

  // The time whose poses are drawn.
  displayTime() {
    if (this.framePaced()) return Math.min(this.t1, this.t0 + this.playFrame / this.rec.fps);
    return this.t;
  }

  poseRuns() {
    const nb = this.model.bodies.length;
    const t = this.displayTime();
    for (const run of this.runs) {
      const k = frameAt(run.times, t);
      let a = 0;
      if (k < run.nf - 1) a = clamp((t - run.times[k]) / (run.times[k + 1] - run.times[k]), 0, 1);
      if (a < 1e-6) a = 0;
      const k2 = a > 0 ? k + 1 : k;
      const P = run.pos, Q = run.quat, bp = run.bp, bq = run.bq;
      for (let b = 0; b < nb; b++) {
        const i = (k * nb + b) * 3, j = (k2 * nb + b) * 3;
        bp[b * 3] = P[i] + (P[j] - P[i]) * a;
        bp[b * 3 + 1] = P[i + 1] + (P[j + 1] - P[i + 1]) * a;
        bp[b * 3 + 2] = P[i + 2] + (P[j + 2] - P[i + 2]) * a;
        const u = (k * nb + b) * 4, v = (k2 * nb + b) * 4;
        const s = Q[u] * Q[v] + Q[u + 1] * Q[v + 1] + Q[u + 2] * Q[v + 2] + Q[u + 3] * Q[v + 3] < 0 ? -1 : 1;
        let w = Q[u] + (s * Q[v] - Q[u]) * a, x = Q[u + 1] + (s * Q[v + 1] - Q[u + 1]) * a;
        let y = Q[u + 2] + (s * Q[v + 2] - Q[u + 2]) * a, z = Q[u + 3] + (s * Q[v + 3] - Q[u + 3]) * a;
        const n = Math.hypot(w, x, y, z) || 1;
        bq[b * 4] = w / n; bq[b * 4 + 1] = x / n; bq[b * 4 + 2] = y / n; bq[b * 4 + 3] = z / n;
      }
      run.cur = { k, a, near: a > 0.5 ? k + 1 : k, ended: t > run.times[run.nf - 1] + 1e-6 };
    }
  }

  trunkPos(run) {
    const b = this.model.trunk;
    return [run.bp[b * 3], run.bp[b * 3 + 1], run.bp[b * 3 + 2]];
  }

  computeBounds() {
    const nb = this.model.bodies.length, b = this.model.trunk;
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    for (const run of this.runs) {
      for (let k = 0; k < run.nf; k++) {
        for (let c = 0; c < 3; c++) {
          const v = run.pos[(k * nb + b) * 3 + c];
          if (v < lo[c]) lo[c] = v;
          if (v > hi[c]) hi[c] = v;
        }
      }
    }
    this.bounds = { lo, hi, centre: lo.map((v, c) => (v + hi[c]) / 2), span: Math.max(hi[0] - lo[0], hi[1] - lo[1], 0.2) };
  }

  buildPlanes() {
    const { centre, span } = this.bounds;
    const half = Math.max(3, 1.5 * span + 2);
    const finishX = this.rec.terrain.finishX;
    this.r.setPlanes(this.rec.terrain.planes.map((pl, i) => {
      const q = pl.quat;
      const pose = new Float32Array(16);
      if (pl.size || Math.abs(q[0]) < 0.999999) {
        poseMatrixInto(pose, 0, pl.pos[0], pl.pos[1], pl.pos[2], q[0], q[1], q[2], q[3], 1, 1, 1);
        const [hx, hy] = pl.size || [half, half];
        return { pose, hx, hy, ox: 0, oy: 0, finishX: null };
      }
      // An unbounded level plane: a square around the trajectories, grid on world multiples.
      const ox = Math.round((centre[0] - pl.pos[0]) * 10) / 10, oy = Math.round((centre[1] - pl.pos[1]) * 10) / 10;
      poseMatrixInto(pose, 0, pl.pos[0] + ox, pl.pos[1] + oy, pl.pos[2], 1, 0, 0, 0, 1, 1, 1);
      return { pose, hx: half, hy: half, ox: ox + pl.pos[0], oy: oy + pl.pos[1], finishX: i === 0 && finishX !== null ? finishX : null };
    }));
  }

  // -- scene ----------------------------------------------------------------------------------
  addTerrain(lists) {
    for (const g of this.rec.terrain.solids) {
      const rgb = g.rgba ? g.rgba : this.obstacleRgb;
      this.addShape(lists, g.type, g.pos, g.quat, g.size, rgb, g.rgba ? g.rgba[3] : 1);
    }
  }

  addShape(L, type, p, q, s, rgb, a) {
    if (type === 'box') L.box(p[0], p[1], p[2], q[0], q[1], q[2], q[3], s[0], s[1], s[2], rgb, a);
    else if (type === 'sphere') L.sphere(p[0], p[1], p[2], q[0], q[1], q[2], q[3], s[0], rgb, a);
    else if (type === 'cylinder') L.cylinder(p[0], p[1], p[2], q[0], q[1], q[2], q[3], s[0], s[2], rgb, a);
    else if (type === 'capsule') {
      if (s[2] > 0) L.cylinder(p[0], p[1], p[2], q[0], q[1], q[2], q[3], s[0], s[2], rgb, a, false);
      const t = this.tmp;
      quatRotateInto(q[0], q[1], q[2], q[3], 0, 0, s[2], t, 0);
      L.sphere(p[0] + t[0], p[1] + t[1], p[2] + t[2], q[0], q[1], q[2], q[3], s[0], rgb, a);
      if (s[2] > 0) L.sphere(p[0] - t[0], p[1] - t[1], p[2] - t[2], q[0], q[1], q[2], q[3], s[0], rgb, a);
    }
  }

  addRun(lists, run, ghost) {
    const bodies = this.model.bodies;
    const alpha = ghost ? GHOST_ALPHA : 1;
    const wp = [0, 0, 0], wq = [1, 0, 0, 0];
    const t = this.tmp;
    for (let b = 0; b < bodies.length; b++) {
      const bp = run.bp, bq = run.bq, o = b * 3, u = b * 4;
      for (const g of bodies[b].geoms) {
        quatRotateInto(bq[u], bq[u + 1], bq[u + 2], bq[u + 3], g.pos[0], g.pos[1], g.pos[2], t, 0);
        wp[0] = bp[o] + t[0]; wp[1] = bp[o + 1] + t[1]; wp[2] = bp[o + 2] + t[2];
        quatMulInto(bq, u, g.quat, 0, wq, 0);
        const rgb = g.rgba ? g.rgba : g.cls === 'trunk' ? run.rgb : this.colors[g.cls] || this.colors.other;
        this.addShape(lists, g.type, wp, wq, g.size, rgb, (g.rgba ? g.rgba[3] : 1) * alpha);
      }
    }
    const L = lists;
    const k = run.cur.near;
    if (this.showContacts && run.contactOff) {
      const P = run.contactPts, r = CONTACT_RADIUS;
      for (let i = run.contactOff[k]; i < run.contactOff[k + 1]; i++) {
        L.sphere(P[i * 3], P[i * 3 + 1], P[i * 3 + 2], 1, 0, 0, 0, r, this.contactRgb, alpha);
      }
    }
    if (this.showTendons && run.tendonOff) {
      const T = this.model.tendons, P = run.tendonPts, off = run.tendonOff;
      for (let j = 0; j < T.length; j++) {
        const rgb = this.colors[T[j].cls] || this.colors.tendon, r = T[j].radius;
        for (let i = off[k * T.length + j]; i + 1 < off[k * T.length + j + 1]; i++) {
          const ax = P[i * 3], ay = P[i * 3 + 1], az = P[i * 3 + 2];
          let dx = P[i * 3 + 3] - ax, dy = P[i * 3 + 4] - ay, dz = P[i * 3 + 5] - az;
          const len = Math.hypot(dx, dy, dz);
          if (len < 1e-9) continue;
          dx /= len; dy /= len; dz /= len;
          // Rotation taking +z onto d.
          let qw = 1 + dz, qx = -dy, qy = dx;
          if (qw < 1e-6) { qw = 0; qx = 1; qy = 0; }
          L.cylinder(ax + dx * len / 2, ay + dy * len / 2, az + dz * len / 2, qw, qx, qy, 0, r, len / 2, rgb, alpha, false);
          L.sphere(ax, ay, az, 1, 0, 0, 0, r, rgb, alpha);
        }
      }
    }
  }

  // -- camera and layout ----------------------------------------------------------------------
  layout() {
    const el = $('gl');
    const W = el.clientWidth, H = el.clientHeight;
    const n = this.runs.length;
    if (this.mode === 'overlay' || n === 1) return [{ run: this.focus, x: 0, y: 0, w: W, h: H }];
    const cols = n <= 3 ? n : Math.ceil(Math.sqrt(n));
    const rows = Math.ceil(n / cols);
    const out = [];
    for (let i = 0; i < n; i++) {
      const c = i % cols, r = Math.floor(i / cols);
      const x0 = Math.round((c * W) / cols), x1 = Math.round(((c + 1) * W) / cols) - (c < cols - 1 ? 2 : 0);
      const y0 = Math.round((r * H) / rows), y1 = Math.round(((r + 1) * H) / rows) - (r < rows - 1 ? 2 : 0);
      out.push({ run: i, x: x0, y: y0, w: x1 - x0, h: y1 - y0 });
    }
    return out;
  }

  camera(run, aspect) {
    const c = this.cam;
    const target = c.mode === 'follow' ? this.trunkPos(run) : c.target.slice();
    const ce = Math.cos(c.el);
    const eye = [target[0] + c.dist * ce * Math.cos(c.az), target[1] + c.dist * ce * Math.sin(c.az), target[2] + c.dist * Math.sin(c.el)];
    const near = Math.max(0.002, c.dist * 0.02), far = c.dist * 50 + 30;
    const up = [0, 0, 1];
    const view = mat4LookAt(eye, target, up);
    const viewProj = mat4Mul(mat4Perspective(c.fovy, aspect, near, far), view);
    const right = [view[0], view[4], view[8]], upv = [view[1], view[5], view[9]], back = [view[2], view[6], view[10]];
    return { eye, target, up, near, far, aspect, fovy: c.fovy, viewProj, right, upv, back, fade: Math.max(1.5, c.dist * 4) };
  }

  fitFixed() {
    const { centre, lo, hi } = this.bounds;
    this.cam.target = [centre[0], centre[1], 0.05];
    const vp = this.layout()[0];
    const aspect = vp && vp.h > 0 ? vp.w / vp.h : 1.5;
    const tan = Math.tan(this.cam.fovy / 2);
    const half = Math.max(hi[0] - lo[0], hi[1] - lo[1]) / 2 + 0.2;
    this.cam.dist = clamp(Math.max(half / (tan * aspect), 0.15 / tan) * 1.1, 0.3, 40);
  }

  // -- render ---------------------------------------------------------------------------------
  render(now, full) {
    const t0 = performance.now();
    const el = $('gl');
    const scale = full ? 1 : this.scale;
    const dpr = Math.min(window.devicePixelRatio || 1, 2) * scale;
    this.dpr = dpr;
    this.drawnScale = scale;
    this.r.resize(Math.max(1, Math.round(el.clientWidth * dpr)), Math.max(1, Math.round(el.clientHeight * dpr)));
    this.poseRuns();
    const vps = this.layout();
    for (const vp of vps) {
      const L = this.lists;
      const dev = { x: Math.round(vp.x * dpr), y: Math.round(vp.y * dpr), w: Math.max(1, Math.round(vp.w * dpr)), h: Math.max(1, Math.round(vp.h * dpr)) };
      vp.cam = this.camera(this.runs[vp.run], dev.w / dev.h);
      L.reset(vp.cam.eye, dev.h / (2 * Math.tan(this.cam.fovy / 2)));
      this.addTerrain(L);
      if (this.mode === 'overlay' || this.runs.length === 1) {
        for (const run of this.runs) if (run.index !== this.focus) this.addRun(L, run, true);
        this.addRun(L, this.runs[this.focus], false);
      } else {
        this.addRun(L, this.runs[vp.run], false);
      }
      vp.instances = L.count();
      this.r.drawViewport(dev, vp.cam, L);
    }
    // The separators between viewports.
    for (let i = 0; i + 1 < vps.length; i++) {
      const a = vps[i], b = vps[i + 1];
      if (b.y === a.y) this.r.fillRect(Math.round((a.x + a.w) * dpr), Math.round(a.y * dpr), Math.round(b.x * dpr) - Math.round((a.x + a.w) * dpr), Math.round(a.h * dpr), SEPARATOR);
      else this.r.fillRect(0, Math.round((a.y + a.h) * dpr), Math.round(el.clientWidth * dpr), Math.round(b.y * dpr) - Math.round((a.y + a.h) * dpr), SEPARATOR);
    }
    this.viewports = vps;
    this.updateHud();
    const frame = this.displayFrame();
    const s = this.st;
    s.draws++;
    if (s.first === null) { s.first = now; s.firstFrame = frame; }
    s.last = now;
    if (s.lastFrame !== null && frame !== s.lastFrame) {
      s.changes++;
      if (frame > s.lastFrame + 1) s.skipped += frame - s.lastFrame - 1;
    }
    s.lastFrame = frame;
    s.cpuMs += performance.now() - t0;
    s.minScale = Math.min(s.minScale, scale);
    this.shownFrame = frame;
  }

  tick(now) {
    // A frame drawn at the previous tick was on the screen when this one came: the interval
    // measures what a frame costs.
    const interval = this.prevTick === null ? null : now - this.prevTick;
    this.prevTick = now;
    if (interval !== null && interval > 1 && interval < 250) {
      this.basePeriod = Math.min(this.basePeriod + 0.02, interval);
      if (this.renderedPrevTick && this.playing) this.adapt(interval, now);
    }
    this.renderedPrevTick = false;
    if (this.playing) {
      const dt = clamp((now - this.lastNow) / 1000, 0, 0.5);
      this.lastNow = now;
      this.t += dt * this.speed;
      if (this.t >= this.t1) {
        if (this.loop) this.t = this.t0 + ((this.t - this.t0) % Math.max(this.t1 - this.t0, 1e-9));
        else { this.t = this.t1; this.setPlaying(false); }
      }
      // Draw when a new recorded frame is due (every tick in slow motion, which interpolates).
      if (this.framePaced()) {
        const target = this.frameIndex(this.t), shown = this.playFrame;
        const step = Math.max(1, Math.round((this.speed * this.rec.fps * this.basePeriod) / 1000));
        this.playFrame = target > shown && target - shown <= step + MAX_LAG ? Math.min(target, shown + step) : target;
        if (this.playFrame !== this.shownFrame) this.dirty = true;
      } else if (this.playing) {
        this.dirty = true;
      }
    }
    if (this.dirty) {
      this.dirty = false;
      this.render(now, false);
      this.renderedPrevTick = true;
      this.refineAt = this.scale < 1 ? now + 300 : null;
    } else if (!this.playing && this.refineAt !== null && now >= this.refineAt) {
      this.refineAt = null;
      this.render(now, true); // at rest: once more at the full resolution
    }
  }

  adapt(cost, now) {
    this.costEma = this.costEma === null ? cost : 0.75 * this.costEma + 0.25 * cost;
    const want = Math.max(1000 / (this.rec.fps * this.speed), this.basePeriod);
    if (this.costEma > 0.92 * want && this.scale > MIN_SCALE && now - this.lastAdapt > 150) {
      this.scale = Math.max(MIN_SCALE, this.scale * 0.8);
      this.lastAdapt = now;
      this.costEma = null;
    } else if (this.costEma < Math.max(1.3 * this.basePeriod, 0.5 * want) && this.scale < 1 && now - this.lastAdapt > 1500) {
      this.scale = Math.min(1, this.scale * 1.15);
      this.lastAdapt = now;
      this.costEma = null;
    }
  }

  resetStats() {
    this.st = { first: null, last: null, draws: 0, changes: 0, skipped: 0, firstFrame: null, lastFrame: null, cpuMs: 0, minScale: 1 };
  }

  stats() {
    const s = this.st;
    const elapsed = s.first === null ? 0 : (s.last - s.first) / 1000;
    const info = this.r.info();
    return {
      elapsed_s: elapsed,
      draws: s.draws,
      render_fps: elapsed > 0 ? (s.draws - 1) / elapsed : 0,
      frame_changes: s.changes,
      playback_fps: elapsed > 0 ? s.changes / elapsed : 0,
      advance_fps: elapsed > 0 && s.lastFrame !== null ? (s.lastFrame - s.firstFrame) / elapsed : 0,
      frames_skipped: s.skipped,
      recorded_fps: this.rec.fps,
      speed: this.speed,
      cpu_ms_per_draw: s.draws ? s.cpuMs / s.draws : 0,
      gl_renderer: info.renderer,
      gl_version: info.version,
      software_gl: info.software,
      antialias: info.antialias,
      render_scale: this.scale,
      render_scale_min: s.minScale,
    };
  }

  // -- UI -------------------------------------------------------------------------------------
  buildUi() {
    const rec = this.rec, meta = rec.meta;
    const title = meta.title || `${meta.policy || 'replay'} on ${rec.terrain.name || meta.terrain || '?'}`;
    document.title = title + ' - rat-locomotion replay';
    $('title').textContent = title;
    const bits = [];
    if (meta.policy) bits.push(`policy ${meta.policy}`);
    if (rec.terrain.name || meta.terrain) bits.push(`terrain ${rec.terrain.name || meta.terrain}`);
    if (meta.seed !== undefined) bits.push(`seed ${meta.seed}`);
    bits.push(`${rec.fps} fps`);
    if (meta.source_dt_s) bits.push(`dt ${meta.source_dt_s * 1000} ms`);
    if (meta.rl_steps) bits.push(`${meta.rl_steps} RL steps`);
    $('meta').textContent = bits.join(' \u00b7 ');

    const slider = $('slider');
    slider.min = 0;
    slider.max = this.nFrames - 1;
    slider.step = 1;
    slider.value = 0;
    slider.addEventListener('input', () => this.seek(this.t0 + Number(slider.value) / rec.fps));
    $('play').addEventListener('click', () => this.setPlaying(!this.playing));
    const speed = $('speed');
    for (const s of SPEEDS) {
      const o = document.createElement('option');
      o.value = String(s);
      o.textContent = `${s}\u00d7`;
      speed.appendChild(o);
    }
    speed.value = '1';
    speed.addEventListener('change', () => this.setSpeed(Number(speed.value)));
    $('mode').addEventListener('change', (e) => this.setMode(e.target.value));
    $('camera').addEventListener('change', (e) => this.setCamera(e.target.value));
    const focus = $('focus');
    for (const run of this.runs) {
      const o = document.createElement('option');
      o.value = String(run.index);
      o.textContent = run.label;
      focus.appendChild(o);
    }
    focus.addEventListener('change', () => this.setFocus(Number(focus.value)));
    for (const [id, key] of [['contacts', 'showContacts'], ['tendons', 'showTendons'], ['loop', 'loop']]) {
      $(id).checked = this[key];
      $(id).addEventListener('change', (e) => { this[key] = e.target.checked; this.dirty = true; });
    }
    if (!this.model.tendons.length) $('tendons').parentElement.hidden = true;
    // Legend.
    const legend = $('legend');
    for (const run of this.runs) {
      const item = document.createElement('span');
      item.className = 'run';
      const sw = document.createElement('i');
      sw.style.background = run.color;
      item.appendChild(sw);
      const ev = run.events.map((e) => `${e.kind} ${e.t.toFixed(2)} s`).join(', ');
      item.appendChild(document.createTextNode(run.label + (ev ? ` (${ev})` : '')));
      if (run.summary) item.title = Object.entries(run.summary).map(([k, v]) => `${k}: ${v}`).join('\n');
      item.addEventListener('click', () => this.setFocus(run.index));
      legend.appendChild(item);
    }
    // Mouse on the 3D view.
    const canvas = $('gl');
    let drag = null;
    canvas.addEventListener('contextmenu', (e) => e.preventDefault());
    canvas.addEventListener('pointerdown', (e) => {
      canvas.setPointerCapture(e.pointerId);
      drag = { x: e.clientX, y: e.clientY, pan: e.button === 2 || e.shiftKey };
    });
    canvas.addEventListener('pointermove', (e) => {
      if (!drag) return;
      const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
      drag.x = e.clientX;
      drag.y = e.clientY;
      if (drag.pan) {
        if (this.cam.mode === 'follow') this.freezeCamera();
        const vp = this.viewports[0];
        const h = vp ? vp.h : 400;
        const scale = (2 * this.cam.dist * Math.tan(this.cam.fovy / 2)) / h;
        const ca = Math.cos(this.cam.az), sa = Math.sin(this.cam.az), se = Math.sin(this.cam.el), ce = Math.cos(this.cam.el);
        // The camera's right and up vectors in the world.
        const right = [-sa, ca, 0], up = [-se * ca, -se * sa, ce];
        for (let i = 0; i < 3; i++) this.cam.target[i] += (-dx * right[i] + dy * up[i]) * scale;
      } else {
        this.cam.az -= dx * 0.008;
        this.cam.el = clamp(this.cam.el + dy * 0.008, -0.08, 1.55);
      }
      this.dirty = true;
    });
    const end = () => { drag = null; };
    canvas.addEventListener('pointerup', end);
    canvas.addEventListener('pointercancel', end);
    canvas.addEventListener('wheel', (e) => {
      e.preventDefault();
      this.cam.dist = clamp(this.cam.dist * Math.exp(e.deltaY * 0.0015), 0.05, 60);
      this.dirty = true;
    }, { passive: false });
    canvas.addEventListener('dblclick', () => {
      Object.assign(this.cam, { az: CAMERA_DEFAULT.az, el: CAMERA_DEFAULT.el, dist: CAMERA_DEFAULT.dist });
      if (this.cam.mode === 'fixed') this.fitFixed();
      this.dirty = true;
    });
    document.addEventListener('keydown', (e) => {
      const tag = e.target && e.target.tagName;
      if (tag === 'SELECT' || (tag === 'INPUT' && e.target.type !== 'checkbox' && e.target.type !== 'range')) return;
      if (tag === 'INPUT' && e.target.type === 'range' && e.key !== ' ') return;
      const step = (n) => { this.setPlaying(false); this.seek(this.t0 + (this.frameIndex(this.t) + n) / rec.fps); };
      if (e.key === ' ') { e.preventDefault(); this.setPlaying(!this.playing); }
      else if (e.key === 'ArrowRight') step(1);
      else if (e.key === 'ArrowLeft') step(-1);
      else if (e.key === 'Home') this.seek(this.t0);
      else if (e.key === 'End') this.seek(this.t1);
      else return;
      e.preventDefault();
    });
    // Plots.
    this.buildPlots();
    const ro = new ResizeObserver(() => {
      for (const p of this.plots) p.resize();
      this.dirty = true;
    });
    ro.observe($('view'));
    ro.observe($('plots'));
    this.buildLabels();
  }

  buildPlots() {
    const box = $('plots');
    box.textContent = '';
    const events = [];
    for (const run of this.runs) for (const e of run.events) events.push({ t: e.t, kind: e.kind, color: run.color, row: run.index });
    const seek = (t) => this.seek(t);
    const scaled = (arr, f) => { const o = new Float32Array(arr.length); for (let i = 0; i < arr.length; i++) o[i] = arr[i] * f; return o; };
    const nb = this.model.bodies.length, tb = this.model.trunk;
    const perRun = (get, stride, offset) => this.runs.map((run) => ({ label: run.label, color: run.color, times: run.times, values: get(run), stride, offset }));
    const plots = [];
    plots.push(new Plot(box, 'Forward distance', 'm', perRun((run) => run.fwd || (() => {
      const o = new Float32Array(run.nf);
      for (let k = 0; k < run.nf; k++) o[k] = run.pos[(k * nb + tb) * 3] - run.pos[tb * 3];
      return o;
    })(), 1, 0), events, this.t0, this.t1, seek));
    plots.push(new Plot(box, 'IMU height', 'mm', perRun((run) => {
      if (run.imuH) return scaled(run.imuH, 1000);
      const o = new Float32Array(run.nf);
      for (let k = 0; k < run.nf; k++) o[k] = 1000 * (run.imuPos ? run.imuPos[k * 3 + 2] : run.pos[(k * nb + tb) * 3 + 2]);
      return o;
    }, 1, 0), events, this.t0, this.t1, seek));
    const nfeet = this.model.feet.length;
    if (this.runs.some((r) => r.footH)) {
      this.model.feet.forEach((foot, j) => {
        const series = this.runs.filter((r) => r.footH).map((run) => ({ label: run.label, color: run.color, times: run.times, values: scaled(run.footH, 1000), stride: nfeet, offset: j }));
        plots.push(new Plot(box, `Foot height ${foot}`, 'mm', series, events, this.t0, this.t1, seek));
      });
    }
    this.actionPlotIndex = plots.length;
    this.plots = plots;
    this.buildActionPlot();
    for (const p of this.plots) p.resize();
  }

  buildActionPlot() {
    const box = $('plots');
    const run = this.runs[this.focus];
    const old = this.plots[this.actionPlotIndex];
    if (old) old.el.remove();
    if (!run.actions) { this.plots.length = this.actionPlotIndex; return; }
    const series = [];
    for (let d = 0; d < run.nAct; d++) {
      series.push({ label: (run.actionLabels && run.actionLabels[d]) || `a${d}`, color: ACTION_COLORS[d % ACTION_COLORS.length], times: run.actionTimes, values: run.actions, stride: run.nAct, offset: d, step: true });
    }
    const events = run.events.map((e) => ({ t: e.t, kind: e.kind, color: run.color }));
    const p = new Plot(box, `Actions \u00b7 ${run.label}`, '', series, events, this.t0, this.t1, (t) => this.seek(t));
    this.plots[this.actionPlotIndex] = p;
    p.resize();
  }

  buildLabels() {
    const box = $('labels');
    box.textContent = '';
    this.labelEls = [];
    const n = this.mode === 'overlay' || this.runs.length === 1 ? 1 : this.runs.length;
    for (let i = 0; i < n; i++) {
      const d = document.createElement('div');
      d.className = 'vplabel';
      box.appendChild(d);
      this.labelEls.push(d);
    }
  }

  runStatus(run) {
    const t = this.displayTime();
    const past = run.events.filter((e) => e.t <= t + 1e-6).map((e) => `${e.kind} at ${e.t.toFixed(2)} s`);
    if (run.cur.ended) past.push('recording ended');
    return past.join(', ');
  }

  // The time, slider, labels and plot cursors; while playing ten times a second (each change
  // costs a layout, a repaint and a composite; a plot's cursor moves under a pixel a frame).
  updateHud() {
    const t = this.displayTime();
    const now = performance.now();
    if (this.playing && now - (this.lastHud || 0) < 100) return;
    this.lastHud = now;
    for (const p of this.plots) p.drawCursor(t, false, false);
    const frame = this.displayFrame();
    const text = `${(t - this.t0).toFixed(2)} / ${(this.t1 - this.t0).toFixed(2)} s \u00b7 frame ${frame}`;
    if ($('time').textContent !== text) $('time').textContent = text;
    const slider = $('slider');
    if (Number(slider.value) !== frame) slider.value = frame;
    const vps = this.viewports;
    for (let i = 0; i < this.labelEls.length && i < vps.length; i++) {
      const vp = vps[i], el = this.labelEls[i];
      let label;
      if (this.mode === 'overlay' || this.runs.length === 1) {
        label = this.runs.map((run) => `${run.index === this.focus ? '\u25a0' : '\u25a1'} ${run.label}  ${this.runStatus(run)}`).join('\n');
      } else {
        const run = this.runs[vp.run];
        label = `${run.label}  ${this.runStatus(run)}`;
      }
      if (el.textContent !== label) el.textContent = label;
      const l = `${vp.x + 6}px`, tp = `${vp.y + 6}px`;
      if (el.style.left !== l) el.style.left = l;
      if (el.style.top !== tp) el.style.top = tp;
    }
  }

  // -- commands -------------------------------------------------------------------------------
  // Draws now at the adaptive resolution, and at the full one a moment later if that differs.
  redraw() {
    this.render(performance.now(), false);
    if (this.scale < 1) this.refineAt = performance.now() + 300;
  }

  // Seeks and draws at once (at the full resolution when asked, as the test API does).
  seek(t, full) {
    this.t = clamp(Number(t), this.t0, this.t1);
    this.playFrame = this.frameIndex(this.t);
    this.render(performance.now(), !!full);
    if (!full && this.scale < 1) this.refineAt = performance.now() + 300;
  }

  setPlaying(on) {
    if (on && !this.playing && this.t >= this.t1 - 1e-9) this.t = this.t0;
    this.playing = !!on;
    this.lastNow = performance.now();
    this.playFrame = this.frameIndex(this.t);
    $('play').textContent = this.playing ? '\u275a\u275a' : '\u25b6';
    $('play').setAttribute('aria-label', this.playing ? 'pause' : 'play');
    this.dirty = true;
  }

  setSpeed(s) {
    s = clamp(Number(s), 0.25, 4);
    this.speed = s;
    this.playFrame = this.frameIndex(this.t);
    const sel = $('speed');
    if (SPEEDS.includes(s)) sel.value = String(s);
  }

  setMode(m) {
    if (m !== 'side' && m !== 'overlay') throw new Error(`mode ${m}: expected side or overlay`);
    this.mode = m;
    $('mode').value = m;
    this.buildLabels();
    this.redraw();
  }

  setFocus(i) {
    i = clamp(Math.round(Number(i)), 0, this.runs.length - 1);
    this.focus = i;
    $('focus').value = String(i);
    this.buildActionPlot();
    this.redraw();
  }

  freezeCamera() {
    this.poseRuns();
    this.cam.target = this.trunkPos(this.runs[this.focus]);
    this.cam.mode = 'fixed';
    $('camera').value = 'fixed';
  }

  setCamera(mode, opts) {
    if (mode !== 'fixed' && mode !== 'follow') throw new Error(`camera ${mode}: expected fixed or follow`);
    if (mode === 'fixed' && this.cam.mode === 'follow') this.freezeCamera();
    this.cam.mode = mode;
    $('camera').value = mode;
    opts = opts || {};
    if (opts.target) this.cam.target = vec(opts.target, 3, 'target');
    if (opts.distance !== undefined) this.cam.dist = positive(opts.distance, 'distance');
    if (opts.azimuth_deg !== undefined) this.cam.az = Number(opts.azimuth_deg) * DEG;
    if (opts.elevation_deg !== undefined) this.cam.el = clamp(Number(opts.elevation_deg) * DEG, -1.55, 1.55);
    if (opts.fovy_deg !== undefined) this.cam.fovy = clamp(Number(opts.fovy_deg), 5, 120) * DEG;
    if (opts.fit) this.fitFixed();
    this.redraw();
  }

  applyHash() {
    const h = new URLSearchParams(location.hash.replace(/^#/, ''));
    try {
      if (h.has('mode')) this.setMode(h.get('mode'));
      if (h.has('focus')) this.setFocus(h.get('focus'));
      if (h.has('camera')) this.setCamera(h.get('camera'), h.get('camera') === 'fixed' ? { fit: true } : {});
      if (h.has('speed')) this.setSpeed(h.get('speed'));
      if (h.has('t')) this.seek(this.t0 + Number(h.get('t')));
      if (h.get('play') === '1') this.setPlaying(true);
    } catch (e) {
      console.warn('rat-replay: ignoring the URL fragment: ' + e.message);
    }
  }

  state() {
    const rect = $('gl').getBoundingClientRect();
    return {
      time: this.t,
      frame: this.displayFrame(),
      frames: this.nFrames,
      t0: this.t0,
      duration: this.t1,
      frame_rate_hz: this.rec.fps,
      playing: this.playing,
      speed: this.speed,
      mode: this.mode,
      focus: this.focus,
      camera: { mode: this.cam.mode, azimuth_deg: this.cam.az / DEG, elevation_deg: this.cam.el / DEG, distance: this.cam.dist, fovy_deg: this.cam.fovy / DEG, target: this.cam.target.slice() },
      viewports: this.viewports.map((vp) => ({
        run: vp.run,
        x: rect.left + vp.x, y: rect.top + vp.y, w: vp.w, h: vp.h,
        eye: vp.cam.eye, target: vp.cam.target, up: vp.cam.up, fovy_deg: this.cam.fovy / DEG,
        near: vp.cam.near, far: vp.cam.far, aspect: vp.cam.aspect, instances: vp.instances,
      })),
      runs: this.runs.map((run) => {
        const k = run.cur.k, b = this.model.trunk, nb = this.model.bodies.length;
        return {
          engine: run.engine, label: run.label, color: run.color,
          frame: k, frames: run.nf, ended: run.cur.ended,
          trunk_pos: this.trunkPos(run), trunk_quat: Array.from(run.bq.subarray(b * 4, b * 4 + 4)),
          recorded_trunk_pos: Array.from(run.pos.subarray((k * nb + b) * 3, (k * nb + b) * 3 + 3)),
          contacts: run.contactOff ? run.contactOff[run.cur.near + 1] - run.contactOff[run.cur.near] : 0,
        };
      }),
    };
  }

  exposeApi() {
    const self = this;
    window.ratReplay = {
      ready: true,
      format: FORMAT,
      seek: (t) => { self.seek(t, true); return self.state(); },
      seekFrame: (k) => { self.seek(self.t0 + Number(k) / self.rec.fps, true); return self.state(); },
      play: () => self.setPlaying(true),
      pause: () => self.setPlaying(false),
      setSpeed: (s) => self.setSpeed(s),
      setMode: (m) => self.setMode(m),
      setFocus: (i) => self.setFocus(i),
      setCamera: (m, o) => self.setCamera(m, o),
      setOption: (name, v) => {
        const key = { contacts: 'showContacts', tendons: 'showTendons', loop: 'loop' }[name];
        if (!key) throw new Error(`unknown option ${name}`);
        self[key] = !!v;
        const el = $(name);
        if (el) el.checked = !!v;
        self.render(performance.now());
      },
      state: () => self.state(),
      stats: () => self.stats(),
      resetStats: () => self.resetStats(),
      renderNow: () => self.render(performance.now(), true),
      // Resolves after the next two animation frames, when the last drawing is on the screen.
      nextFrame: () => new Promise((res) => requestAnimationFrame(() => requestAnimationFrame(() => res(true)))),
      glError: () => self.r.error(),
      // Draws `frames` frames at the current time (each waited for by reading a pixel) and returns
      // the mean milliseconds per frame, at the adaptive (full: false) or the full resolution.
      benchmark: (frames, full) => {
        const n = Math.max(1, Math.round(Number(frames) || 10));
        const t0 = performance.now();
        const px = new Uint8Array(4), gl = self.r.gl;
        for (let i = 0; i < n; i++) {
          self.render(performance.now(), full !== false);
          gl.readPixels(0, 0, 1, 1, gl.RGBA, gl.UNSIGNED_BYTE, px); // waits for the drawing
        }
        return (performance.now() - t0) / n;
      },
      info: () => ({
        meta: self.rec.meta, bodies: self.model.bodies.length, runs: self.runs.map((r) => ({ engine: r.engine, label: r.label, frames: r.nf, color: r.color })),
        warnings: self.rec.warnings,
      }),
    };
  }
}

main();
