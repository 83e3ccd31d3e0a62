#!/usr/bin/env python3
"""Open a leaderboard page in headless Chromium and report what a reader would see: console errors, whether the 3D
viewer drew its meshes, whether a click on a column header reorders a table, and a full-page screenshot.

Chromium is driven over the DevTools protocol on a pipe (``--remote-debugging-pipe``: JSON messages ending in NUL on
file descriptors 3 and 4), with the standard library only -- no Python or npm dependency. WebGL runs on SwiftShader
(software), so this works on a machine without a GPU.

    python scripts/page_check.py PAGE.html [SCREENSHOT.png]     (prints the report as JSON)
"""
from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
         "--disable-background-networking", "--disable-component-update", "--disable-sync", "--no-first-run",
         "--hide-scrollbars", "--remote-debugging-pipe"]
WIDTH = 1366


class Browser:
    """A headless Chromium with one page, spoken to over the DevTools pipe."""

    def __init__(self, binary: str = "chromium"):
        self.profile = tempfile.mkdtemp(prefix="gceval-chromium-")
        to_child_r, self._w = os.pipe()
        self._r, from_child_w = os.pipe()

        # the protocol's fixed descriptors in the child: 3 = commands in, 4 = replies out (dup2 makes them inheritable;
        # every descriptor os.pipe and Python open is close-on-exec, so nothing else leaks into the browser)
        def fds():  # via fresh copies: dup2 onto the same number would keep close-on-exec
            a, b = os.dup(to_child_r), os.dup(from_child_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen([shutil.which(binary) or binary, *FLAGS, f"--user-data-dir={self.profile}",
                                      "about:blank"], close_fds=False, preexec_fn=fds,
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        os.close(to_child_r)
        os.close(from_child_w)
        self._id, self._buf, self.events = 0, b"", []
        target = self.call("Target.createTarget", {"url": "about:blank"})["targetId"]
        self.session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True})["sessionId"]
        for domain in ("Runtime", "Log", "Page"):
            self.call(f"{domain}.enable", session=True)
        self.call("Emulation.setDeviceMetricsOverride",
                  {"width": WIDTH, "height": 900, "deviceScaleFactor": 1, "mobile": False}, session=True)

    def _read(self, timeout: float) -> dict:
        import select

        while b"\0" not in self._buf:
            ready, _, _ = select.select([self._r], [], [], timeout)
            if not ready:
                raise TimeoutError("chromium did not answer")
            chunk = os.read(self._r, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed the pipe")
            self._buf += chunk
        msg, self._buf = self._buf.split(b"\0", 1)
        return json.loads(msg)

    def call(self, method: str, params: dict | None = None, session: bool = False, timeout: float = 60) -> dict:
        self._id += 1
        msg = {"id": self._id, "method": method, "params": params or {}}
        if session:
            msg["sessionId"] = self.session
        os.write(self._w, json.dumps(msg).encode() + b"\0")
        deadline = time.monotonic() + timeout
        while True:
            m = self._read(max(0.1, deadline - time.monotonic()))
            if m.get("id") == self._id:
                if "error" in m:
                    raise RuntimeError(f"{method}: {m['error']}")
                return m.get("result", {})
            self.events.append(m)

    def wait_event(self, method: str, timeout: float = 60) -> dict:
        deadline = time.monotonic() + timeout
        seen = 0
        while True:
            for m in self.events[seen:]:
                if m.get("method") == method:
                    return m
            seen = len(self.events)
            self.events.append(self._read(max(0.1, deadline - time.monotonic())))

    def js(self, expression: str, timeout: float = 60):
        r = self.call("Runtime.evaluate", {"expression": expression, "returnByValue": True, "awaitPromise": True},
                      session=True, timeout=timeout)
        if "exceptionDetails" in r:
            raise RuntimeError(f"{expression[:60]}...: {r['exceptionDetails']}")
        return r["result"].get("value")

    def errors(self) -> list[str]:
        out = []
        for m in self.events:
            p = m.get("params", {})
            if m.get("method") == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                out.append(" ".join(str(a.get("value", a.get("description", ""))) for a in p.get("args", [])))
            elif m.get("method") == "Runtime.exceptionThrown":
                d = p.get("exceptionDetails", {})
                out.append(d.get("exception", {}).get("description") or d.get("text", "exception"))
            elif m.get("method") == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                out.append(p["entry"].get("text", ""))
        return out

    def close(self) -> None:
        try:
            self.call("Browser.close", timeout=10)
        except Exception:  # noqa: BLE001 -- it is going away either way
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()
        os.close(self._w)
        os.close(self._r)
        shutil.rmtree(self.profile, ignore_errors=True)


#: per viewport of the viewer's canvas: pixels that are not the white background
CANVAS_PIXELS = """(() => {
  const c = document.querySelector('#viewer canvas'); if (!c) return null;
  const n = document.querySelectorAll('#viewer .labels div').length;
  const t = document.createElement('canvas'); t.width = c.width; t.height = c.height;
  const g = t.getContext('2d'); g.drawImage(c, 0, 0);
  const d = g.getImageData(0, 0, c.width, c.height).data, counts = new Array(n).fill(0);
  for (let y = 0; y < c.height; y += 2) for (let x = 0; x < c.width; x += 2) {
    const i = 4 * (y * c.width + x);
    if (d[i] < 235 || d[i + 1] < 235 || d[i + 2] < 235) counts[Math.min(n - 1, Math.floor(x * n / c.width))] += 1;
  }
  return counts;
})()"""
#: per viewport of the viewer's canvas: a hash of its pixels (to see that one drag turned every mesh)
CANVAS_HASHES = CANVAS_PIXELS.replace("counts[Math.min(n - 1, Math.floor(x * n / c.width))] += 1;",
                                      "{}").replace("return counts;", """
  const h = new Array(n).fill(0);
  for (let y = 0; y < c.height; y += 2) for (let x = 0; x < c.width; x += 2) {
    const i = 4 * (y * c.width + x), k = Math.min(n - 1, Math.floor(x * n / c.width));
    h[k] = (h[k] * 31 + d[i] + 7 * d[i + 1] + 13 * d[i + 2]) % 1000000007;
  }
  return h;""")
#: a table's row labels, then the same after clicking header ``col`` ``clicks`` times, with the values clicked on
SORT = """((col, clicks) => {
  const t = document.querySelector('table.sortable.lb');
  const names = () => Array.from(t.tBodies[0].rows).map(r => r.cells[1].childNodes[0].textContent.trim());
  const before = names();
  for (let k = 0; k < clicks; k++) t.tHead.rows[0].cells[col].click();
  const values = Array.from(t.tBodies[0].rows).map(r => r.cells[col].dataset.v);
  return {header: t.tHead.rows[0].cells[col].textContent, before, after: names(), values,
          dir: t.tHead.rows[0].cells[col].dataset.dir};
})(%d, %d)"""


def _drag_changes_every_viewport(b: Browser) -> list[bool]:
    """Drag across the first viewport of the viewer (a mouse drag, as a reader turns the model); per viewport, did
    its pixels change? (One camera for all: every one should.)"""
    before = b.js(CANVAS_HASHES)
    r = b.js("(() => { const c = document.querySelector('#viewer canvas'); c.scrollIntoView(); "
             "const q = c.getBoundingClientRect(); return [q.left, q.top, q.width, q.height]; })()")
    x0, y0 = r[0] + r[2] / (2 * len(before)), r[1] + r[3] / 2
    mouse = lambda kind, x, y, **kw: b.call("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y,
                                                                         "button": "left", **kw}, session=True)
    mouse("mousePressed", x0, y0, buttons=1, clickCount=1)
    for k in range(1, 11):
        mouse("mouseMoved", x0 + 12 * k, y0, buttons=1)
    mouse("mouseReleased", x0 + 120, y0, buttons=0, clickCount=1)
    b.js("new Promise(r => requestAnimationFrame(() => requestAnimationFrame(r)))")
    return [a != c for a, c in zip(before, b.js(CANVAS_HASHES))]


def _palette_png(png: bytes) -> bytes:
    """The screenshot as a 256-colour PNG (Pillow's median cut): a full page of figures is tens of thousands of
    pixels tall, about 10 MB as truecolour, about a third of that with a palette -- still enough to look at."""
    import io

    from PIL import Image

    with Image.open(io.BytesIO(png)) as im:
        buf = io.BytesIO()
        im.convert("RGB").quantize(256, method=Image.Quantize.MEDIANCUT).save(buf, "PNG", optimize=True)
    return buf.getvalue()


def check_page(page: str | Path, screenshot: str | Path | None = None, sort_column: int = 3, clicks: int = 2,
               timeout: float = 90) -> dict:
    """Load ``page``; returns {errors, viewer (loaded, failed), canvas_pixels (per viewport), drag_changed (per
    viewport), sort, height} and writes the full-page screenshot (PNG) if asked."""
    b = Browser()
    try:
        b.call("Page.navigate", {"url": Path(page).resolve().as_uri()}, session=True)
        b.wait_event("Page.loadEventFired", timeout)
        deadline = time.monotonic() + timeout
        loaded = None
        while time.monotonic() < deadline:
            loaded = b.js("(() => { const v = document.getElementById('viewer'); return v ? "
                          "[v.dataset.loaded || null, v.dataset.failed || null] : null; })()")
            if loaded is None or loaded[0] or loaded[1]:
                break
            time.sleep(0.25)
        pixels = b.js(CANVAS_PIXELS) if loaded else None
        height = int(b.js("document.documentElement.scrollHeight"))
        if screenshot is not None:  # the page as it opens, before the drag and the sort below
            b.call("Emulation.setDeviceMetricsOverride",
                   {"width": WIDTH, "height": height, "deviceScaleFactor": 1, "mobile": False}, session=True)
            shot = b.call("Page.captureScreenshot", {"format": "png", "captureBeyondViewport": True}, session=True,
                          timeout=timeout)
            Path(screenshot).write_bytes(_palette_png(base64.b64decode(shot["data"])))
        turned = _drag_changes_every_viewport(b) if loaded and loaded[0] else None
        sort = b.js(SORT % (sort_column, clicks))
        return {"errors": b.errors(), "viewer": loaded, "canvas_pixels": pixels, "drag_changed": turned, "sort": sort,
                "height": height}
    finally:
        b.close()


if __name__ == "__main__":
    print(json.dumps(check_page(sys.argv[1], sys.argv[2] if len(sys.argv) > 2 else None), indent=1))
