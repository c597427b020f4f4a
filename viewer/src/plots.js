// Time-series plots on Canvas 2D, synced to the replay time: a static layer (axes, lines, events)
// drawn on resize, and a cursor drawn over it whenever the time changes.

function niceStep(span, target) {
  const raw = span / Math.max(target, 1);
  const p = Math.pow(10, Math.floor(Math.log10(raw)));
  const m = raw / p;
  return (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p;
}

function fmt(v, step) {
  const d = Math.max(0, Math.min(4, -Math.floor(Math.log10(step) + 1e-9)));
  return v.toFixed(d);
}

// series: [{label, color, times, values, stride, offset, step}] (values[k * stride + offset] at
// times[k]; step: sample-and-hold); events: [{t, kind, color}].
function fmtValue(v) {
  const a = Math.abs(v);
  return a >= 100 ? v.toFixed(0) : a >= 10 ? v.toFixed(1) : v.toFixed(2);
}

class Plot {
  constructor(parent, title, unit, series, events, t0, t1, onSeek) {
    this.title = title;
    this.unit = unit;
    this.series = series;
    this.events = events;
    this.t0 = t0;
    this.t1 = t1 > t0 ? t1 : t0 + 1;
    this.el = document.createElement('div');
    this.el.className = 'plot';
    this.canvas = document.createElement('canvas');
    this.el.appendChild(this.canvas);
    // The time cursor is an element moved over the canvas: moving it redraws nothing.
    this.cursorEl = document.createElement('div');
    this.cursorEl.className = 'cursor';
    this.el.appendChild(this.cursorEl);
    this.lastFull = -Infinity;
    parent.appendChild(this.el);
    this.ctx = this.canvas.getContext('2d');
    this.layer = document.createElement('canvas');
    this.cursorT = null;
    let lo = Infinity, hi = -Infinity;
    for (const s of series) {
      const n = s.times.length;
      for (let k = 0; k < n; k++) {
        const v = s.values[k * s.stride + s.offset];
        if (Number.isFinite(v)) { if (v < lo) lo = v; if (v > hi) hi = v; }
      }
    }
    if (!(lo <= hi)) { lo = 0; hi = 1; }
    if (hi - lo < 1e-9) { lo -= 0.5 * Math.max(Math.abs(lo), 1e-3); hi += 0.5 * Math.max(Math.abs(hi), 1e-3); }
    const pad = (hi - lo) * 0.06;
    this.lo = lo - pad;
    this.hi = hi + pad;
    const seek = (e) => {
      const r = this.canvas.getBoundingClientRect();
      const x = e.clientX - r.left;
      const t = this.t0 + ((x - this.m.l) / (r.width - this.m.l - this.m.r)) * (this.t1 - this.t0);
      onSeek(clamp(t, this.t0, this.t1));
    };
    this.canvas.addEventListener('pointerdown', (e) => {
      this.canvas.setPointerCapture(e.pointerId);
      seek(e);
    });
    this.canvas.addEventListener('pointermove', (e) => {
      if (e.buttons & 1) seek(e);
    });
    this.m = { l: 44, r: 8, t: 18, b: 18 };
  }

  resize() {
    const dpr = Math.min(window.devicePixelRatio || 1, 2);
    const w = Math.max(50, Math.round(this.el.clientWidth));
    const h = Math.max(50, Math.round(this.el.clientHeight));
    this.w = w;
    this.h = h;
    this.dpr = dpr;
    for (const c of [this.canvas, this.layer]) {
      c.width = Math.round(w * dpr);
      c.height = Math.round(h * dpr);
    }
    this.canvas.style.width = w + 'px';
    this.canvas.style.height = h + 'px';
    this.cursorEl.style.top = this.m.t + 'px';
    this.cursorEl.style.height = h - this.m.t - this.m.b + 'px';
    this.drawLayer();
    this.drawCursor(this.cursorT === null ? this.t0 : this.cursorT, true);
  }

  x(t) {
    return this.m.l + ((t - this.t0) / (this.t1 - this.t0)) * (this.w - this.m.l - this.m.r);
  }

  y(v) {
    return this.m.t + (1 - (v - this.lo) / (this.hi - this.lo)) * (this.h - this.m.t - this.m.b);
  }

  drawLayer() {
    const c = this.layer.getContext('2d');
    c.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    c.clearRect(0, 0, this.w, this.h);
    c.fillStyle = '#ffffff';
    c.fillRect(0, 0, this.w, this.h);
    c.font = '11px system-ui, sans-serif';
    c.textBaseline = 'middle';
    const x0 = this.m.l, x1 = this.w - this.m.r, y0 = this.m.t, y1 = this.h - this.m.b;
    // Grid and ticks.
    c.strokeStyle = '#e4e4e4';
    c.fillStyle = '#666';
    c.lineWidth = 1;
    const ys = niceStep(this.hi - this.lo, (y1 - y0) / 28);
    c.textAlign = 'right';
    for (let v = Math.ceil(this.lo / ys) * ys; v <= this.hi; v += ys) {
      const y = Math.round(this.y(v)) + 0.5;
      c.beginPath(); c.moveTo(x0, y); c.lineTo(x1, y); c.stroke();
      c.fillText(fmt(v, ys), x0 - 4, y);
    }
    const ts = niceStep(this.t1 - this.t0, (x1 - x0) / 60);
    c.textAlign = 'center';
    c.textBaseline = 'top';
    for (let t = Math.ceil(this.t0 / ts) * ts; t <= this.t1 + 1e-9; t += ts) {
      const x = Math.round(this.x(t)) + 0.5;
      c.beginPath(); c.moveTo(x, y0); c.lineTo(x, y1); c.stroke();
      c.fillText(fmt(t, ts), x, y1 + 3);
    }
    c.strokeStyle = '#999';
    c.strokeRect(x0 + 0.5, y0 + 0.5, x1 - x0 - 1, y1 - y0 - 1);
    // Title.
    c.textAlign = 'left';
    c.textBaseline = 'middle';
    c.fillStyle = '#222';
    c.font = '600 11px system-ui, sans-serif';
    c.fillText(this.title + (this.unit ? ` (${this.unit})` : ''), x0, 9);
    // Events.
    c.save();
    c.beginPath(); c.rect(x0, y0, x1 - x0, y1 - y0); c.clip();
    for (const e of this.events) {
      const x = Math.round(this.x(e.t)) + 0.5;
      c.strokeStyle = e.color;
      c.setLineDash([3, 3]);
      c.beginPath(); c.moveTo(x, y0); c.lineTo(x, y1); c.stroke();
      c.setLineDash([]);
      c.fillStyle = e.color;
      c.font = '10px system-ui, sans-serif';
      c.fillText(e.kind, x + 2, y0 + 7 + 10 * (e.row || 0));
    }
    // Lines.
    c.lineWidth = 1.3;
    c.lineJoin = 'round';
    for (const s of this.series) {
      c.strokeStyle = s.color;
      c.beginPath();
      const n = s.times.length;
      let lastX = -Infinity;
      for (let k = 0; k < n; k++) {
        const v = s.values[k * s.stride + s.offset];
        const x = this.x(s.times[k]);
        const y = this.y(v);
        if (k === 0) c.moveTo(x, y);
        else if (s.step) { c.lineTo(x, this.y(s.values[(k - 1) * s.stride + s.offset])); c.lineTo(x, y); }
        else if (x - lastX >= 0.5 || k === n - 1) c.lineTo(x, y);
        else continue;
        lastX = x;
      }
      if (s.step && n) c.lineTo(this.x(Math.min(this.t1, s.times[n - 1] + (n > 1 ? s.times[n - 1] - s.times[n - 2] : 0))), this.y(s.values[(n - 1) * s.stride + s.offset]));
      c.stroke();
    }
    c.restore();
  }

  // Moves the cursor to time t; redraws the current values (dots and numbers) too, at most ten
  // times a second when lazy (while playing).
  drawCursor(t, force, lazy) {
    if (!force && t === this.cursorT) return;
    this.cursorT = t;
    const x = this.x(t);
    this.cursorEl.style.transform = `translateX(${x.toFixed(1)}px)`;
    const now = performance.now();
    if (!force && lazy && now - this.lastFull < 100) return;
    this.lastFull = now;
    const c = this.ctx;
    c.setTransform(1, 0, 0, 1, 0, 0);
    c.drawImage(this.layer, 0, 0);
    c.setTransform(this.dpr, 0, 0, this.dpr, 0, 0);
    c.font = '11px system-ui, sans-serif';
    c.textAlign = 'right';
    c.textBaseline = 'middle';
    let tx = this.w - this.m.r;
    const labels = this.series.length <= 4;
    for (let i = this.series.length - 1; i >= 0; i--) {
      const s = this.series[i];
      const k = frameAt(s.times, t);
      const v = s.values[k * s.stride + s.offset];
      if (!Number.isFinite(v)) continue;
      const y = this.y(v);
      if (t >= s.times[0] - 1e-6) {
        c.fillStyle = s.color;
        c.beginPath(); c.arc(this.x(Math.min(t, s.times[s.times.length - 1])), y, 2.6, 0, 2 * Math.PI); c.fill();
      }
      if (!labels) continue;
      const label = fmtValue(v);
      c.fillStyle = s.color;
      c.fillText(label, tx, 9);
      tx -= c.measureText(label).width + 8;
    }
  }
}
