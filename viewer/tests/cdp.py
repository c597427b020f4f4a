"""A small Chrome DevTools Protocol client over --remote-debugging-pipe, and a PNG decoder.

Plain Python 3 (standard library only): Chromium reads NUL-terminated JSON commands from fd 3 and
writes NUL-terminated JSON answers and events to fd 4, so no WebSocket client or npm package is
needed. Used by browser_test.py.
"""

import base64
import fcntl
import json
import os
import shutil
import struct
import subprocess
import tempfile
import threading
import time
import zlib

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--disable-default-apps",
    "--disable-extensions",
    "--mute-audio",
    "--hide-scrollbars",
    # WebGL without a GPU: ANGLE on SwiftShader (software Vulkan).
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    # Keep requestAnimationFrame at full rate in a page nobody looks at.
    "--disable-renderer-backgrounding",
    "--disable-background-timer-throttling",
    "--disable-backgrounding-occluded-windows",
    "--remote-debugging-pipe",
]


class CDPError(RuntimeError):
    pass


class Browser:
    """One headless Chromium with a fresh profile, driven through the debugging pipe."""

    def __init__(self, executable, extra_flags=(), log_path=None):
        self.profile = tempfile.mkdtemp(prefix="rat-viewer-chromium-")
        # Pipe ends far above 4 so that the shell's redirections below cannot clobber them.
        to_chrome_r, to_chrome_w = os.pipe()
        from_chrome_r, from_chrome_w = os.pipe()
        fds = []
        for fd in (to_chrome_r, from_chrome_w):
            hi = fcntl.fcntl(fd, fcntl.F_DUPFD, 10)
            os.close(fd)
            fds.append(hi)
        child_r, child_w = fds
        cmd = [executable, *CHROMIUM_FLAGS, *extra_flags, f"--user-data-dir={self.profile}", "about:blank"]
        shell = f'exec "$@" 3<&{child_r} 4>&{child_w} {child_r}<&- {child_w}>&-'
        self._log = open(log_path, "wb") if log_path else subprocess.DEVNULL
        self.proc = subprocess.Popen(
            ["/bin/bash", "-c", shell, "bash", *cmd],
            stdin=subprocess.DEVNULL,
            stdout=self._log,
            stderr=self._log,
            pass_fds=(child_r, child_w),
            start_new_session=True,
        )
        os.close(child_r)
        os.close(child_w)
        self._w = to_chrome_w
        self._r = from_chrome_r
        self._next_id = 0
        self._lock = threading.Lock()
        self._cond = threading.Condition()
        self._answers = {}
        self.events = []  # (session_id, method, params), in arrival order
        self._closed = False
        self._reader = threading.Thread(target=self._read_loop, daemon=True)
        self._reader.start()

    # -- transport ------------------------------------------------------------------------------
    def _read_loop(self):
        buf = b""
        while True:
            try:
                chunk = os.read(self._r, 1 << 20)
            except OSError:
                chunk = b""
            if not chunk:
                with self._cond:
                    self._closed = True
                    self._cond.notify_all()
                return
            buf += chunk
            while True:
                i = buf.find(b"\0")
                if i < 0:
                    break
                msg = json.loads(buf[:i])
                buf = buf[i + 1 :]
                with self._cond:
                    if "id" in msg:
                        self._answers[msg["id"]] = msg
                    else:
                        self.events.append((msg.get("sessionId"), msg["method"], msg.get("params", {})))
                    self._cond.notify_all()

    def send(self, method, params=None, session=None, timeout=30.0):
        with self._lock:
            self._next_id += 1
            mid = self._next_id
        msg = {"id": mid, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = session
        data = json.dumps(msg).encode() + b"\0"
        while data:
            n = os.write(self._w, data)
            data = data[n:]
        deadline = time.monotonic() + timeout
        with self._cond:
            while mid not in self._answers:
                if self._closed:
                    raise CDPError(f"browser closed the pipe while waiting for {method}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CDPError(f"no answer to {method} within {timeout} s")
                self._cond.wait(left)
            ans = self._answers.pop(mid)
        if "error" in ans:
            raise CDPError(f"{method}: {ans['error']}")
        return ans.get("result", {})

    def wait_event(self, method, session=None, timeout=30.0, start=0):
        """The first event `method` (of `session`) at index >= start of self.events."""
        deadline = time.monotonic() + timeout
        with self._cond:
            while True:
                for i in range(start, len(self.events)):
                    s, m, p = self.events[i]
                    if m == method and (session is None or s == session):
                        return p
                if self._closed:
                    raise CDPError(f"browser closed the pipe while waiting for {method}")
                left = deadline - time.monotonic()
                if left <= 0:
                    raise CDPError(f"no event {method} within {timeout} s")
                self._cond.wait(left)

    def close(self):
        try:
            if self.proc.poll() is None:
                try:
                    self.send("Browser.close", timeout=5)
                except CDPError:
                    pass
                try:
                    self.proc.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    os.killpg(self.proc.pid, 9)
                    self.proc.wait(timeout=10)
        finally:
            for fd in (self._w, self._r):
                try:
                    os.close(fd)
                except OSError:
                    pass
            if self._log is not subprocess.DEVNULL:
                self._log.close()
            shutil.rmtree(self.profile, ignore_errors=True)


class Page:
    """The browser's first page target, attached in flat session mode."""

    def __init__(self, browser):
        self.b = browser
        targets = browser.send("Target.getTargets")["targetInfos"]
        page = next(t for t in targets if t["type"] == "page")
        self.session = browser.send("Target.attachToTarget", {"targetId": page["targetId"], "flatten": True})["sessionId"]

    def send(self, method, params=None, timeout=30.0):
        return self.b.send(method, params, session=self.session, timeout=timeout)

    def events(self, method=None):
        return [p for s, m, p in list(self.b.events) if s == self.session and (method is None or m == method)]

    def eval(self, expr, timeout=30.0):
        """Evaluates `expr` (awaiting a promise) and returns its JSON value; raises on exceptions."""
        r = self.send(
            "Runtime.evaluate",
            {"expression": expr, "awaitPromise": True, "returnByValue": True},
            timeout=timeout,
        )
        if "exceptionDetails" in r:
            d = r["exceptionDetails"]
            text = d.get("exception", {}).get("description") or d.get("text")
            raise CDPError(f"JS exception in {expr[:80]!r}: {text}")
        return r["result"].get("value")

    def screenshot_png(self):
        data = self.send("Page.captureScreenshot", {"format": "png", "fromSurface": True, "captureBeyondViewport": False})["data"]
        return base64.b64decode(data)


# -- PNG ----------------------------------------------------------------------------------------
class Image:
    """8-bit RGB(A) pixels, rows top to bottom; px(x, y) -> (r, g, b)."""

    def __init__(self, width, height, channels, rows):
        self.width, self.height, self.channels, self.rows = width, height, channels, rows

    def px(self, x, y):
        c = self.channels
        r = self.rows[y]
        return r[x * c], r[x * c + 1], r[x * c + 2]


def decode_png(data):
    """Decodes a non-interlaced 8-bit RGB or RGBA PNG (what Chromium's screenshots are)."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG")
    pos = 8
    idat = []
    width = height = None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        kind = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            width, height, depth, ctype, _comp, _filt, interlace = struct.unpack(">IIBBBBB", body)
            if depth != 8 or ctype not in (2, 6) or interlace:
                raise ValueError(f"unsupported PNG: depth {depth}, colour type {ctype}, interlace {interlace}")
            channels = 3 if ctype == 2 else 4
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    raw = zlib.decompress(b"".join(idat))
    stride = width * channels
    rows = []
    prev = bytearray(stride)
    c = channels
    for y in range(height):
        f = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        if f == 0:
            pass
        elif f == 1:  # Sub
            for i in range(c, stride):
                line[i] = (line[i] + line[i - c]) & 255
        elif f == 2:  # Up
            line = bytearray((a + b) & 255 for a, b in zip(line, prev))
        elif f == 3:  # Average
            for i in range(stride):
                left = line[i - c] if i >= c else 0
                line[i] = (line[i] + ((left + prev[i]) >> 1)) & 255
        elif f == 4:  # Paeth
            for i in range(stride):
                a = line[i - c] if i >= c else 0
                b = prev[i]
                cc = prev[i - c] if i >= c else 0
                p = a + b - cc
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - cc)
                if pa <= pb and pa <= pc:
                    pr = a
                elif pb <= pc:
                    pr = b
                else:
                    pr = cc
                line[i] = (line[i] + pr) & 255
        else:
            raise ValueError(f"bad PNG filter {f}")
        rows.append(line)
        prev = line
    return Image(width, height, channels, rows)
