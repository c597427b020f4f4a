#!/usr/bin/env python3
"""Browser test of the replay page in headless Chromium (Debian's package), plain Python 3.

    python3 viewer/tests/browser_test.py --page PAGE.html --recording REC.json \
        [--template viewer/replay.html] [--screenshot OUT.png] [--report OUT.json]

PAGE is a page made from the template with REC substituted (viewer/tools/make_sample.py makes
both). Chromium is driven over the DevTools protocol on a pipe (cdp.py). Checks, each printed as
"ok"/"FAIL":
  - the page loads from file:// with WebGL 2 on SwiftShader, no console error, exception or WebGL
    error, and no request but the page itself;
  - under a fixed camera, the trunk of each engine (found in the screenshot by its engine colour)
    is drawn where the recorded pose projects, and moves between slider times by the recorded
    distance under the known projection (side-by-side viewports);
  - the time slider element (mouse click, arrow key, input event) moves the time and the picture;
  - in the overlay the ghost trunks separate on screen as the recorded positions separate;
  - the playback over ~3 s at 1x shows the recorded frame rate within 10 %;
  - the bare template (no recording) says so without errors.
The recording is decoded here independently of the page's JavaScript.
"""

import argparse
import base64
import json
import math
import os
import pathlib
import struct
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
import cdp  # noqa: E402

WIDTH, HEIGHT = 1280, 800
# Warnings that SwiftShader's GL driver prints about its own speed (screenshots read pixels back).
BENIGN_LOG = ("GL Driver Message (OpenGL, Performance",)
WEBGL_ERROR_WORDS = ("INVALID_ENUM", "INVALID_VALUE", "INVALID_OPERATION", "INVALID_FRAMEBUFFER", "OUT_OF_MEMORY", "WebGL: ", "CONTEXT_LOST")


class Failed(Exception):
    pass


class Checks:
    def __init__(self):
        self.failures = []
        self.passed = 0

    def check(self, ok, what):
        print(("ok    " if ok else "FAIL  ") + what, flush=True)
        if ok:
            self.passed += 1
        else:
            self.failures.append(what)
        return ok


# -- the recording, decoded here ------------------------------------------------------------------
def decode_array(v):
    if isinstance(v, list):
        return [float(x) for x in v]
    fmt = {"f32": "f", "f64": "d", "i8": "b", "u8": "B", "i16": "h", "u16": "H", "i32": "i", "u32": "I"}[v["dtype"]]
    raw = base64.b64decode(v["b64"])
    n = len(raw) // struct.calcsize(fmt)
    vals = struct.unpack(f"<{n}{fmt}", raw)
    s = v.get("scale", 1)
    return [x * s for x in vals] if s != 1 else list(vals)


class Recording:
    def __init__(self, path):
        rec = json.loads(pathlib.Path(path).read_text())
        self.fps = rec["meta"]["frame_rate_hz"]
        self.nb = len(rec["model"]["bodies"])
        self.trunk = rec["model"].get("trunk_body", 0)
        self.runs = []
        for r in rec["runs"]:
            self.runs.append({"engine": r["engine"], "times": decode_array(r["frame_times"]), "pos": decode_array(r["body_pos"])})

    def trunk_pos(self, run, k):
        r = self.runs[run]
        k = min(k, len(r["times"]) - 1)
        o = (k * self.nb + self.trunk) * 3
        return r["pos"][o : o + 3]


# -- the camera, computed here from the parameters the test sets -------------------------------------
def eye_of(cam):
    az, el, d, t = math.radians(cam["azimuth_deg"]), math.radians(cam["elevation_deg"]), cam["distance"], cam["target"]
    return [t[0] + d * math.cos(el) * math.cos(az), t[1] + d * math.cos(el) * math.sin(az), t[2] + d * math.sin(el)]


def project(cam, vp, p):
    """Pixel (CSS px in the page) of world point p under the orbit camera cam in viewport vp."""
    eye = eye_of(cam)
    f = [cam["target"][i] - eye[i] for i in range(3)]
    n = math.sqrt(sum(c * c for c in f))
    f = [c / n for c in f]
    up = [0.0, 0.0, 1.0]
    s = [f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]]
    n = math.sqrt(sum(c * c for c in s))
    s = [c / n for c in s]
    u = [s[1] * f[2] - s[2] * f[1], s[2] * f[0] - s[0] * f[2], s[0] * f[1] - s[1] * f[0]]
    d = [p[i] - eye[i] for i in range(3)]
    xc, yc, zc = (sum(d[i] * a[i] for i in range(3)) for a in (s, u, f))
    t = math.tan(math.radians(cam["fovy_deg"]) / 2)
    aspect = vp["w"] / vp["h"]
    nx, ny = xc / zc / t / aspect, yc / zc / t
    return vp["x"] + (nx + 1) / 2 * vp["w"], vp["y"] + (1 - ny) / 2 * vp["h"]


def side_camera(points, aspect, margin, min_dist):
    """A fixed camera from the robot's right (-y), slightly above, that sees all points (+ margin m)."""
    xs, ys, zs = zip(*points)
    target = [(min(xs) + max(xs)) / 2, (min(ys) + max(ys)) / 2, (min(zs) + max(zs)) / 2]
    t = math.tan(math.radians(20.0))
    dist = max((max(xs) - min(xs) + margin) / (2 * t * aspect), (max(zs) - min(zs) + 0.25) / (2 * t), min_dist)
    return {"target": target, "distance": dist, "azimuth_deg": -90.0, "elevation_deg": 12.0, "fovy_deg": 40.0}


# -- pixels ------------------------------------------------------------------------------------------
def hue_of(hexcolor):
    r, g, b = (int(hexcolor[i : i + 2], 16) for i in (1, 3, 5))
    return hue(r, g, b)


def hue(r, g, b):
    mx, mn = max(r, g, b), min(r, g, b)
    c = mx - mn
    if c == 0:
        return 0.0
    if mx == r:
        h = ((g - b) / c) % 6
    elif mx == g:
        h = (b - r) / c + 2
    else:
        h = (r - g) / c + 4
    return 60.0 * h


def centroids(img, rect, hues, min_chroma=24, tol=13.0):
    """Per target hue: (pixel count, centroid x, centroid y) of the pixels in rect of that hue."""
    x0, y0 = max(0, int(rect["x"])), max(0, int(rect["y"]))
    x1, y1 = min(img.width, int(rect["x"] + rect["w"])), min(img.height, int(rect["y"] + rect["h"]))
    acc = [[0, 0.0, 0.0] for _ in hues]
    ch = img.channels
    for y in range(y0, y1):
        row = img.rows[y]
        for x in range(x0, x1):
            o = x * ch
            r, g, b = row[o], row[o + 1], row[o + 2]
            mx = r if r > g else g
            if b > mx:
                mx = b
            mn = r if r < g else g
            if b < mn:
                mn = b
            if mx - mn < min_chroma:
                continue
            h = hue(r, g, b)
            for i, th in enumerate(hues):
                dh = abs(h - th)
                if dh > 180:
                    dh = 360 - dh
                if dh <= tol:
                    a = acc[i]
                    a[0] += 1
                    a[1] += x + 0.5
                    a[2] += y + 0.5
                    break
    return [(n, sx / n, sy / n) if n else (0, float("nan"), float("nan")) for n, sx, sy in acc]


# -- the test ----------------------------------------------------------------------------------------
class Session:
    def __init__(self, chromium, log_path):
        self.browser = cdp.Browser(chromium, log_path=log_path)
        try:
            self.page = cdp.Page(self.browser)
            for d in ("Page.enable", "Runtime.enable", "Log.enable", "Network.enable"):
                self.page.send(d)
            self.page.send("Emulation.setDeviceMetricsOverride", {"width": WIDTH, "height": HEIGHT, "deviceScaleFactor": 1, "mobile": False})
        except BaseException:
            self.browser.close()
            raise

    def open(self, url, timeout=30.0):
        start = len(self.browser.events)
        self.page.send("Page.navigate", {"url": url})
        self.browser.wait_event("Page.loadEventFired", self.page.session, timeout=timeout, start=start)
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if self.page.eval("!!(window.ratReplay)"):
                return self.page.eval("window.ratReplay.ready === true")
            time.sleep(0.05)
        raise Failed("window.ratReplay never appeared")

    def js(self, expr):
        return self.page.eval(expr)

    def shot(self):
        self.js("ratReplay.nextFrame()")
        png = self.page.screenshot_png()
        return png, cdp.decode_png(png)

    def close(self):
        self.browser.close()


def console_problems(page):
    errors, warnings = [], []
    for m, p in ((m, p) for s, m, p in page.b.events if s == page.session):
        if m == "Runtime.consoleAPICalled":
            text = " ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", []))
            if p["type"] in ("error", "assert"):
                errors.append(f"console.{p['type']}: {text}")
            elif p["type"] == "warning":
                warnings.append(f"console.warn: {text}")
        elif m == "Runtime.exceptionThrown":
            d = p["exceptionDetails"]
            errors.append("exception: " + (d.get("exception", {}).get("description") or d.get("text", "")))
        elif m == "Log.entryAdded":
            e = p["entry"]
            text = e.get("text", "")
            if any(b in text for b in BENIGN_LOG):
                continue
            if e["level"] == "error" or any(w in text for w in WEBGL_ERROR_WORDS):
                errors.append(f"log {e['level']} ({e.get('source')}): {text}")
            elif e["level"] == "warning":
                warnings.append(f"log warning ({e.get('source')}): {text}")
    return errors, warnings


def requests_seen(page):
    return [p["request"]["url"] for s, m, p in page.b.events if s == page.session and m == "Network.requestWillBeSent"]


def run(args):
    c = Checks()
    t_start = time.monotonic()
    rec = Recording(args.recording)
    page_path = pathlib.Path(args.page).resolve()
    url = page_path.as_uri()
    size = page_path.stat().st_size
    report = {"page": str(page_path), "page_bytes": size}
    c.check(size < 5_000_000, f"page size {size / 1e6:.2f} MB < 5 MB")

    sess = Session(args.chromium, args.browser_log)
    try:
        t_load = time.monotonic()
        ready = sess.open(url)
        report["load_s"] = time.monotonic() - t_load
        c.check(ready, f"page loaded from file:// and window.ratReplay.ready ({report['load_s']:.2f} s)")
        if not ready:
            raise Failed("the page did not get ready: " + json.dumps(sess.js("window.ratReplay.error")))
        st = sess.js("ratReplay.stats()")
        report["gl_renderer"] = st["gl_renderer"]
        c.check("WebGL 2" in st["gl_version"], f"WebGL: {st['gl_version']} on {st['gl_renderer']}")
        info = sess.js("ratReplay.info()")
        runs = info["runs"]
        c.check(len(runs) == len(rec.runs) and all(r["frames"] == len(rr["times"]) for r, rr in zip(runs, rec.runs)),
                f"{len(runs)} runs, {[r['frames'] for r in runs]} frames, {info['bodies']} bodies, as recorded")
        hues = [hue_of(r["color"]) for r in runs]
        n_runs = len(runs)

        # 1. Fixed camera, side by side: each trunk where its recorded pose projects.
        # Times and cameras come from the recording: three frames over the first third of the
        # shortest run, one side-on camera that sees every trunk at all three.
        f_min = min(len(r["times"]) for r in rec.runs)
        frames = sorted({max(1, round(f * (f_min - 1))) for f in (0.1, 0.2, 0.3)})
        sess.js("ratReplay.setMode('side')")
        vp0 = sess.js("ratReplay.state().viewports[0]")
        cam = side_camera([rec.trunk_pos(i, k) for i in range(n_runs) for k in frames], vp0["w"] / vp0["h"], 0.35, 0.8)
        sess.js(f"ratReplay.setCamera('fixed', {json.dumps(cam)})")
        seen = {}
        for k in frames:
            s = sess.js(f"ratReplay.seekFrame({k})")
            c.check(s["frame"] == k and abs(s["time"] - k / rec.fps) < 1e-6, f"seekFrame({k}) -> frame {s['frame']}, t {s['time']:.4f} s")
            for i in range(n_runs):
                want = rec.trunk_pos(i, k)
                got = s["runs"][i]["trunk_pos"]
                c.check(max(abs(a - b) for a, b in zip(want, got)) < 1e-5, f"  run {i} trunk at frame {k}: page {fmt3(got)} = recorded {fmt3(want)}")
            png, img = sess.shot()
            vps = s["viewports"]
            c.check(len(vps) == n_runs, f"  side by side: {len(vps)} viewports")
            for vp in vps:
                i = vp["run"]
                n, cx, cy = centroids(img, vp, [hues[i]])[0]
                ex, ey = project(cam, vp, rec.trunk_pos(i, k))
                seen[(i, k)] = (cx, cy, ex, ey)
                err = math.hypot(cx - ex, cy - ey)
                c.check(n > 300 and err < args.abs_px, f"  {runs[i]['engine']}: trunk pixels {n}, centroid ({cx:.1f}, {cy:.1f}) vs projected ({ex:.1f}, {ey:.1f}): {err:.1f} px")
        moves = []
        for i in range(n_runs):
            for a, b in zip(frames, frames[1:]):
                ca, cb = seen[(i, a)], seen[(i, b)]
                dpix = (cb[0] - ca[0], cb[1] - ca[1])
                dexp = (cb[2] - ca[2], cb[3] - ca[3])
                dm = [rec.trunk_pos(i, b)[j] - rec.trunk_pos(i, a)[j] for j in range(3)]
                err = math.hypot(dpix[0] - dexp[0], dpix[1] - dexp[1])
                moves.append(err)
                c.check(err < args.rel_px and math.hypot(*dexp) > 30,
                        f"  {runs[i]['engine']} frames {a}->{b}: moved {dm[0] * 1000:.1f} mm -> {dpix[0]:.1f} px on screen, projection says {dexp[0]:.1f} px (error {err:.1f} px)")
        report["side_move_error_px_max"] = max(moves) if moves else None

        # 2. The slider element: mouse click, arrow key and an input event.
        rect = sess.js("(() => { const r = document.getElementById('slider').getBoundingClientRect(); return {x: r.left, y: r.top, w: r.width, h: r.height}; })()")
        nframes = sess.js("ratReplay.state().frames")
        for frac in (0.25, 0.6):
            x, y = rect["x"] + frac * rect["w"], rect["y"] + rect["h"] / 2
            for typ in ("mousePressed", "mouseReleased"):
                sess.page.send("Input.dispatchMouseEvent", {"type": typ, "x": x, "y": y, "button": "left", "clickCount": 1})
            s = sess.js("ratReplay.state()")
            want = frac * (nframes - 1)
            c.check(abs(s["frame"] - want) <= 0.04 * nframes, f"slider click at {frac:.0%}: frame {s['frame']} (about {want:.0f}), t {s['time']:.2f} s")
        before = sess.js("ratReplay.state().frame")
        for typ in ("keyDown", "keyUp"):
            sess.page.send("Input.dispatchKeyEvent", {"type": typ, "key": "ArrowRight", "code": "ArrowRight", "windowsVirtualKeyCode": 39})
        after = sess.js("ratReplay.state().frame")
        c.check(after == before + 1, f"slider ArrowRight: frame {before} -> {after}")
        k = (frames[0] + frames[1]) // 2
        s = sess.js(f"(() => {{ const el = document.getElementById('slider'); el.value = {k}; el.dispatchEvent(new Event('input', {{bubbles: true}})); return ratReplay.state(); }})()")
        c.check(s["frame"] == k and str(sess.js("document.getElementById('slider').value")) == str(k), f"slider input event to {k}: frame {s['frame']}, time {s['time']:.3f} s")
        png, img = sess.shot()
        vp = s["viewports"][0]
        n, cx, cy = centroids(img, vp, [hues[0]])[0]
        ex, ey = project(cam, vp, rec.trunk_pos(0, k))
        ca = seen[(0, frames[1])]
        c.check(abs((cx - ca[0]) - (ex - ca[2])) < args.rel_px, f"  after the slider: {runs[0]['engine']} trunk at x {cx:.1f} px, projection {ex:.1f} px (moved {cx - ca[0]:.1f} px since frame {frames[1]})")

        # 3. Overlay: ghosts separate on screen as the recorded positions separate.
        if n_runs > 1:
            sess.js("ratReplay.setMode('overlay'); ratReplay.setFocus(0)")
            seps = {}
            vpo = sess.js("ratReplay.state().viewports[0]")
            for k in (round(0.35 * (f_min - 1)), round(0.7 * (f_min - 1))):
                ocam = side_camera([rec.trunk_pos(i, k) for i in range(n_runs)], vpo["w"] / vpo["h"], 0.5, 1.6)
                sess.js(f"ratReplay.setCamera('fixed', {json.dumps(ocam)})")
                s = sess.js(f"ratReplay.seekFrame({k})")
                png, img = sess.shot()
                vp = s["viewports"][0]
                found = centroids(img, vp, hues, min_chroma=20)
                proj = [project(ocam, vp, rec.trunk_pos(i, k)) for i in range(n_runs)]
                # A trunk is told apart only where it is clear of the others on the screen.
                clear = [all(math.dist(proj[i], proj[j]) > args.sep_px for j in range(n_runs) if j != i) for i in range(n_runs)]
                for i, (n, cx, cy) in enumerate(found):
                    ex, ey = proj[i]
                    kind = "solid" if i == 0 else "ghost"
                    if not clear[i]:
                        print(f"      overlay t {k / rec.fps:.1f} s {runs[i]['engine']}: within {args.sep_px:g} px of another trunk, not told apart")
                        continue
                    c.check(n > 80 and math.hypot(cx - ex, cy - ey) < args.abs_px,
                            f"overlay t {k / rec.fps:.1f} s {runs[i]['engine']} ({kind}): {n} px at ({cx:.1f}, {cy:.1f}), projected ({ex:.1f}, {ey:.1f})")
                for i in range(1, n_runs):
                    if not (clear[0] and clear[i]):
                        continue
                    dpix, dexp = found[0][1] - found[i][1], proj[0][0] - proj[i][0]
                    seps[(i, k)] = dpix
                    dm = rec.trunk_pos(0, k)[0] - rec.trunk_pos(i, k)[0]
                    c.check(abs(dpix - dexp) < args.rel_px,
                            f"  {runs[0]['engine']} ahead of {runs[i]['engine']} by {dm * 1000:.0f} mm: {dpix:.1f} px on screen, {dexp:.1f} px projected")
            ks = sorted({k for _, k in seps})
            for i in range(1, n_runs):
                if len(ks) < 2 or (i, ks[0]) not in seps or (i, ks[1]) not in seps:
                    continue
                d0 = rec.trunk_pos(0, ks[0])[0] - rec.trunk_pos(i, ks[0])[0]
                d1 = rec.trunk_pos(0, ks[1])[0] - rec.trunk_pos(i, ks[1])[0]
                s0, s1 = seps[(i, ks[0])], seps[(i, ks[1])]
                c.check((abs(s1) > abs(s0)) == (abs(d1) > abs(d0)),
                        f"  separation {runs[0]['engine']}-{runs[i]['engine']}: {d0 * 1000:.0f} -> {d1 * 1000:.0f} mm recorded, {s0:.1f} -> {s1:.1f} px on screen")
            c.check(bool(seps) or n_runs < 2, f"overlay: {len(seps)} engine pairs told apart on the screen")

        # 3b. The mouse on the 3D view (orbit, zoom) and the play button.
        sess.js("ratReplay.setCamera('follow', {distance: 0.6, azimuth_deg: -115, elevation_deg: 20})")
        vr = sess.js("(() => { const r = document.getElementById('gl').getBoundingClientRect(); return {x: r.left, y: r.top, w: r.width, h: r.height}; })()")
        cx, cy = vr["x"] + vr["w"] / 2, vr["y"] + vr["h"] / 2
        mouse = lambda typ, x, y, **kw: sess.page.send("Input.dispatchMouseEvent", {"type": typ, "x": x, "y": y, **kw})
        mouse("mousePressed", cx, cy, button="left", buttons=1, clickCount=1)
        for i in range(1, 6):
            mouse("mouseMoved", cx + 20 * i, cy, button="left", buttons=1)
        mouse("mouseReleased", cx + 100, cy, button="left", buttons=0, clickCount=1)
        az = sess.js("ratReplay.state().camera.azimuth_deg")
        c.check(abs(az - (-115 - math.degrees(100 * 0.008))) < 1.0, f"drag 100 px on the view: camera azimuth -115 -> {az:.1f} deg")
        mouse("mouseWheel", cx, cy, deltaX=0, deltaY=200)
        dist = sess.js("ratReplay.state().camera.distance")
        c.check(abs(dist - 0.6 * math.exp(0.3)) < 1e-3, f"wheel: camera distance 0.6 -> {dist:.3f} m")
        pb = sess.js("(() => { const r = document.getElementById('play').getBoundingClientRect(); return [r.left + r.width / 2, r.top + r.height / 2]; })()")
        for typ in ("mousePressed", "mouseReleased"):
            mouse(typ, pb[0], pb[1], button="left", clickCount=1)
        on = sess.js("ratReplay.state().playing")
        for typ in ("mousePressed", "mouseReleased"):
            mouse(typ, pb[0], pb[1], button="left", clickCount=1)
        off = sess.js("ratReplay.state().playing")
        c.check(on is True and off is False, "the play button plays and pauses")

        # 4. Playback at the recorded frame rate (a second try if a burst of load spoilt the first).
        fps = rec.fps
        for attempt in (1, 2):
            sess.js("ratReplay.setMode('side'); ratReplay.setCamera('follow'); ratReplay.setSpeed(1); ratReplay.seek(0)")
            sess.js("ratReplay.resetStats(); ratReplay.play()")
            w0 = time.monotonic()
            t0 = sess.js("ratReplay.state().time")
            time.sleep(args.play_s)
            st = sess.js("ratReplay.stats()")
            t1 = sess.js("ratReplay.state().time")
            w1 = time.monotonic()
            sess.js("ratReplay.pause()")
            ok = abs(st["playback_fps"] - fps) <= 0.1 * fps
            print(f"      playback try {attempt}: {st['playback_fps']:.1f} frames shown per second, render scale {st['render_scale_min']:.2f}-{st['render_scale']:.2f}")
            if ok:
                break
        report["playback"] = st
        c.check(st["elapsed_s"] > 0.8 * args.play_s, f"played {st['elapsed_s']:.2f} s, {st['draws']} draws ({st['render_fps']:.1f} draws/s, {st['cpu_ms_per_draw']:.1f} ms script per draw)")
        c.check(ok, f"playback: {st['playback_fps']:.1f} recorded frames shown per second (recorded {fps:g} fps, {st['frames_skipped']} skipped)")
        c.check(abs(st["advance_fps"] - fps) <= 0.1 * fps, f"playback clock: {st['advance_fps']:.1f} frames advanced per second")
        rate = (t1 - t0) / (w1 - w0)
        c.check(abs(rate - 1) <= 0.1, f"page time advanced {t1 - t0:.2f} s in {w1 - w0:.2f} s of wall time (x{rate:.3f})")

        # 4b. The other speeds: the page clock runs at 0.25x and 4x the wall clock.
        for speed in (0.25, 4.0):
            sess.js(f"ratReplay.seek(1); ratReplay.setSpeed({speed}); ratReplay.play()")
            w0, t0 = time.monotonic(), sess.js("ratReplay.state().time")
            time.sleep(1.5)
            t1, w1 = sess.js("ratReplay.state().time"), time.monotonic()
            sess.js("ratReplay.pause(); ratReplay.setSpeed(1)")
            rate = (t1 - t0) / (w1 - w0)
            c.check(abs(rate / speed - 1) <= 0.1, f"speed {speed:g}x: page time advanced {t1 - t0:.2f} s in {w1 - w0:.2f} s (x{rate:.3f})")

        # 5. The screenshot for the README.
        sess.js("document.activeElement.blur(); ratReplay.setMode('side'); ratReplay.setFocus(0)")
        sess.js("ratReplay.setCamera('follow', {distance: 0.55, azimuth_deg: -115, elevation_deg: 20}); ratReplay.seek(5.0)")
        png, img = sess.shot()
        if args.screenshot:
            pathlib.Path(args.screenshot).write_bytes(png)
            print(f"saved {args.screenshot}")
        c.check(sess.js("ratReplay.glError()") == 0, "no WebGL error pending")

        # 6. The same rollout with plain JSON arrays: the same poses.
        if args.plain_page:
            ready = sess.open(pathlib.Path(args.plain_page).resolve().as_uri())
            n = sess.js("ratReplay.state().frames")
            k = min(30, n - 1)
            s = sess.js(f"ratReplay.seekFrame({k})")
            err = max(abs(a - b) for i in range(n_runs) for a, b in zip(s["runs"][i]["trunk_pos"], rec.trunk_pos(i, k)))
            c.check(ready and err < 1e-5, f"plain-array recording: ready, trunk poses at frame {k} as in the packed one (max difference {err:.1e} m)")

        # 6b. The bare template.
        if args.template:
            ready = sess.open(pathlib.Path(args.template).resolve().as_uri())
            msg = sess.js("document.getElementById('message').textContent")
            c.check(not ready and "without a recording" in msg, f"bare template: {msg[:60]!r}...")

        errors, warnings = console_problems(sess.page)
        for w in warnings:
            print("      (warning) " + w)
        c.check(not errors, "no console errors" + ("".join("\n        " + e for e in errors)))
        allowed = {url, "about:blank"} | {pathlib.Path(p).resolve().as_uri() for p in (args.template, args.plain_page) if p}
        reqs = requests_seen(sess.page)
        other = [u for u in reqs if u.split("#")[0] not in allowed]
        c.check(not other, f"no network requests: {len(reqs)} requests, all the page's own file" + "".join("\n        " + u for u in other))
        # 7. A broken recording: a readable message, ready false (its console error is expected).
        bad = pathlib.Path(args.bad_page_dir or pathlib.Path(args.page).resolve().parent) / "broken-recording.html"
        rec_text = pathlib.Path(args.recording).read_text()
        broken = json.loads(rec_text)
        broken["runs"][0]["frame_times"] = broken["runs"][0]["frame_times"][:-1]
        if args.template:
            template = pathlib.Path(args.template).read_text(encoding="utf-8")
            bad.write_text(template.replace("/*RAT_REPLAY_DATA*/", json.dumps(broken).replace("<", "\\u003c")), encoding="utf-8")
            ready = sess.open(bad.as_uri())
            msg = sess.js("document.getElementById('message').textContent")
            c.check(not ready and "body_pos" in msg, f"broken recording: {msg[:90]!r}")
            bad.unlink()
    finally:
        sess.close()
    report["seconds"] = time.monotonic() - t_start
    report["passed"] = c.passed
    report["failed"] = len(c.failures)
    if args.report:
        pathlib.Path(args.report).write_text(json.dumps(report, indent=1))
    print(f"browser test: {report['seconds']:.1f} s")
    print(f"{c.passed} passed, {len(c.failures)} failed")
    return 0 if not c.failures else 1


def fmt3(v):
    return "(" + ", ".join(f"{x:.4f}" for x in v) + ")"


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--page", required=True)
    ap.add_argument("--recording", required=True)
    ap.add_argument("--template", help="the bare template, checked to load without errors")
    ap.add_argument("--plain-page", help="a page of the same rollout with plain JSON arrays (make_sample.py --plain)")
    ap.add_argument("--screenshot", help="write a PNG screenshot of the page here")
    ap.add_argument("--report", help="write the measurements here (JSON)")
    ap.add_argument("--chromium", default=os.environ.get("RAT_CHROMIUM", "/usr/bin/chromium"))
    ap.add_argument("--browser-log", default=None, help="Chromium's own stderr goes here")
    ap.add_argument("--bad-page-dir", default=None, help="where to write the broken-recording page (default: beside --page)")
    ap.add_argument("--play-s", type=float, default=3.0)
    ap.add_argument("--abs-px", type=float, default=8.0, help="trunk centroid vs projected centre")
    ap.add_argument("--rel-px", type=float, default=3.0, help="trunk movement on screen vs projected movement")
    ap.add_argument("--sep-px", type=float, default=45.0, help="overlay: trunks closer than this on the screen are not told apart")
    args = ap.parse_args()
    try:
        return run(args)
    except (Failed, cdp.CDPError) as e:
        print(f"FAIL  {e}")
        print("0 passed, 1 failed")
        return 1


if __name__ == "__main__":
    sys.exit(main())
