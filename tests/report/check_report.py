#!/usr/bin/env python3
"""Opens an HTML report of rafare in headless Chromium from file:// and checks
it as a person would see it (tests/report/browser_report.sh runs it in ctest).

  check_report.py REPORT.html --results results.csv [--screenshot OUT.png]   # rafare evaluate's
  check_report.py REPORT.html --runs N [--screenshot OUT.png]                # a training report

Checks of an evaluation report, each an exit status 1 with the reason:
  - the page loads and its script sets window.rafareReport.ready;
  - the image table has a row per image of results.csv and a CD, MNE and CR
    (or a failure) per method and image, as many as results.csv has rows;
  - sorting by a method's CD orders the rows by it (failures last);
  - the 3D viewer of the first row draws: a screenshot of its canvas is not
    blank (pixel variance), and an orbit drag changes it;
  - the browser console has no error and no exception was thrown.
Of a training report: a row per run, charts that each draw a line per run
with data, a validation mesh viewer that draws and redraws on a drag, and no
console error.
Chromium is driven through its DevTools protocol over a pipe
(--remote-debugging-pipe): no extra package. Exit 77 (ctest: skipped) when
there is no Chromium.
"""
import argparse
import base64
import csv
import fcntl
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import zlib


def chromium_binary():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class Browser:
    """One headless Chromium with one page, spoken to over --remote-debugging-pipe."""

    def __init__(self, binary, width, height):
        self.profile = tempfile.mkdtemp(prefix="rafare_chromium_")
        to_browser_r, self.to_browser = os.pipe()
        self.from_browser, from_browser_w = os.pipe()
        # Chromium reads fd 3 and writes fd 4: the child's ends are moved
        # there from fds >= 10 (so that neither clobbers the other); every
        # other descriptor is close-on-exec (Python's default), dup2's
        # targets are not.
        high_r = fcntl.fcntl(to_browser_r, fcntl.F_DUPFD_CLOEXEC, 10)
        high_w = fcntl.fcntl(from_browser_w, fcntl.F_DUPFD_CLOEXEC, 10)
        for fd in (to_browser_r, from_browser_w):
            os.close(fd)
        self.proc = subprocess.Popen(
            [binary, "--headless=new", "--no-sandbox", "--remote-debugging-pipe",
             "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--no-first-run",
             "--no-default-browser-check", "--disable-extensions", "--hide-scrollbars",
             "--user-data-dir=" + self.profile, "--window-size=%d,%d" % (width, height), "about:blank"],
            close_fds=False, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
            preexec_fn=lambda: (os.dup2(high_r, 3), os.dup2(high_w, 4)))
        os.close(high_r)
        os.close(high_w)
        self.buffer = b""
        self.next_id = 0
        self.events = []
        self.session = None

    def _read_message(self, deadline):
        while b"\0" not in self.buffer:
            if time.time() > deadline:
                raise TimeoutError("no answer from Chromium")
            chunk = os.read(self.from_browser, 1 << 16)
            if not chunk:
                raise RuntimeError("Chromium closed its pipe (exit %s)" % self.proc.poll())
            self.buffer += chunk
        message, self.buffer = self.buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method, params=None, session=True, timeout=60):
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params or {}}
        if session and self.session:
            message["sessionId"] = self.session
        os.write(self.to_browser, json.dumps(message).encode() + b"\0")
        deadline = time.time() + timeout
        while True:
            reply = self._read_message(deadline)
            if reply.get("id") == self.next_id:
                if "error" in reply:
                    raise RuntimeError("%s: %s" % (method, reply["error"]))
                return reply.get("result", {})
            self.events.append(reply)

    def wait_event(self, method, timeout=60):
        deadline = time.time() + timeout
        for i, e in enumerate(self.events):
            if e.get("method") == method:
                return self.events.pop(i)
        while True:
            e = self._read_message(deadline)
            if e.get("method") == method:
                return e
            self.events.append(e)

    def open(self, url):
        target = self.call("Target.createTarget", {"url": "about:blank"}, session=False)["targetId"]
        self.session = self.call("Target.attachToTarget", {"targetId": target, "flatten": True},
                                 session=False)["sessionId"]
        for domain in ("Runtime.enable", "Log.enable", "Page.enable"):
            self.call(domain)
        self.call("Page.navigate", {"url": url})
        self.wait_event("Page.loadEventFired")

    def evaluate(self, expression, timeout=60):
        r = self.call("Runtime.evaluate", {"expression": expression, "awaitPromise": True,
                                           "returnByValue": True}, timeout=timeout)
        if "exceptionDetails" in r:
            raise RuntimeError("%s: %s" % (expression, r["exceptionDetails"]))
        return r["result"].get("value")

    def screenshot(self, rect):
        r = self.call("Page.captureScreenshot", {"format": "png", "clip": dict(rect, scale=1)})
        return base64.b64decode(r["data"])

    def drag(self, x0, y0, x1, y1, steps=8):
        self.call("Input.dispatchMouseEvent", {"type": "mousePressed", "x": x0, "y": y0, "button": "left",
                                               "clickCount": 1})
        for k in range(1, steps + 1):
            x, y = x0 + (x1 - x0) * k / steps, y0 + (y1 - y0) * k / steps
            self.call("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": x, "y": y, "button": "left",
                                                   "buttons": 1})
        self.call("Input.dispatchMouseEvent", {"type": "mouseReleased", "x": x1, "y": y1, "button": "left",
                                               "clickCount": 1})

    def console_errors(self):
        # Events that arrived after the last call.
        errors = []
        for e in self.events:
            m, p = e.get("method"), e.get("params", {})
            if m == "Runtime.exceptionThrown":
                errors.append("exception: %s" % p.get("exceptionDetails", {}).get("exception", {}).get(
                    "description", p.get("exceptionDetails", {}).get("text")))
            elif m == "Runtime.consoleAPICalled" and p.get("type") in ("error", "assert"):
                errors.append("console.%s: %s" % (p["type"], " ".join(
                    str(a.get("value", a.get("description", ""))) for a in p.get("args", []))))
            elif m == "Log.entryAdded" and p.get("entry", {}).get("level") == "error":
                errors.append("log: %s (%s)" % (p["entry"].get("text"), p["entry"].get("url", "")))
        return errors

    def close(self):
        try:
            self.call("Browser.close", session=False, timeout=10)
        except Exception:
            pass
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        shutil.rmtree(self.profile, ignore_errors=True)


def png_pixels(png):
    """(width, height, channels, rows of bytes) of an 8-bit non-interlaced PNG."""
    assert png[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
    pos, idat, header = 8, b"", None
    while pos < len(png):
        length = int.from_bytes(png[pos:pos + 4], "big")
        kind, body = png[pos + 4:pos + 8], png[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            header = body
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    width, height = int.from_bytes(header[0:4], "big"), int.from_bytes(header[4:8], "big")
    depth, color, interlace = header[8], header[9], header[12]
    assert depth == 8 and interlace == 0, "unsupported PNG (depth %d, interlace %d)" % (depth, interlace)
    channels = {0: 1, 2: 3, 4: 2, 6: 4}[color]
    raw, stride, rows, prev = zlib.decompress(idat), width * channels, [], bytearray(width * channels)
    for y in range(height):
        f, line = raw[y * (stride + 1)], bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - channels] if i >= channels else 0
            b, c = prev[i], prev[i - channels] if i >= channels else 0
            if f == 1:
                line[i] = (line[i] + a) & 255
            elif f == 2:
                line[i] = (line[i] + b) & 255
            elif f == 3:
                line[i] = (line[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append(bytes(line))
        prev = line
    return width, height, channels, rows


def gray_variance(png):
    width, height, channels, rows = png_pixels(png)
    values = [sum(row[x * channels:x * channels + 3]) / 3.0 for row in rows for x in range(width)]
    mean = sum(values) / len(values)
    return sum((v - mean) ** 2 for v in values) / len(values)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("report")
    ap.add_argument("--results", help="the evaluation's results.csv (an evaluation report)")
    ap.add_argument("--runs", type=int, help="runs in the training report")
    ap.add_argument("--screenshot", help="write the viewer's screenshot here")
    args = ap.parse_args()
    binary = chromium_binary()
    if not binary:
        print("check_report: no chromium on PATH (tools/setup.sh installs Debian's chromium); skipped")
        return 77
    if (args.results is None) == (args.runs is None):
        ap.error("give --results (an evaluation report) or --runs (a training report)")
    rows, ids, methods = [], [], []
    if args.results:
        with open(args.results) as f:
            rows = list(csv.DictReader(f))
        ids = sorted({r["id"] for r in rows})
        methods = list(dict.fromkeys(r["method"] for r in rows))
    failures = []

    def check(ok, what):
        print(("ok    " if ok else "FAIL  ") + what)
        if not ok:
            failures.append(what)

    browser = Browser(binary, 1400, 1000)
    try:
        browser.open("file://" + os.path.abspath(args.report))
        deadline = time.time() + 30
        while not browser.evaluate("!!(window.rafareReport && window.rafareReport.ready)"):
            if time.time() > deadline:
                raise TimeoutError("window.rafareReport.ready never became true")
            time.sleep(0.2)
        if args.runs is not None:
            check_training(browser, args, check)
        else:
            check_evaluation(browser, args, check, rows, ids, methods)
        errors = browser.console_errors() + (browser.evaluate("window.rafareReport.errors") or [])
        check(not errors, "no console error or exception%s" % ("" if not errors else ": " + "; ".join(errors)))
    finally:
        browser.close()
    print("check_report: %s" % ("all checks passed" if not failures else "%d check(s) failed" % len(failures)))
    return 1 if failures else 0


def viewer_checks(browser, args, check, canvas_id):
    time.sleep(0.5)
    rect = browser.evaluate("(() => { const r = document.getElementById('%s')"
                            ".getBoundingClientRect(); return {x: r.x, y: r.y, width: r.width,"
                            " height: r.height}; })()" % canvas_id)
    shot = browser.screenshot(rect)
    if args.screenshot:
        with open(args.screenshot, "wb") as f:
            f.write(shot)
    variance = gray_variance(shot)
    check(variance > 50, "viewer canvas %dx%d not blank: grey-level variance %.1f (> 50)"
          % (rect["width"], rect["height"], variance))
    frames = browser.evaluate("window.rafareReport.frames")
    cx, cy = rect["x"] + rect["width"] / 4, rect["y"] + rect["height"] / 2
    browser.drag(cx, cy, cx + 120, cy + 30)
    time.sleep(0.3)
    moved = browser.screenshot(rect)
    check(browser.evaluate("window.rafareReport.frames") > frames and moved != shot,
          "an orbit drag redraws the viewer with another view")
    return rect


def check_training(browser, args, check):
    n_runs = browser.evaluate("document.querySelectorAll('#runs tbody tr[data-run]').length")
    check(n_runs == args.runs, "runs table: %d rows for %d runs" % (n_runs, args.runs))
    charts = browser.evaluate("Array.from(document.querySelectorAll('svg.chart')).map(s => "
                              "new Set(Array.from(s.querySelectorAll('polyline')).map(p => p.dataset.series)).size)")
    check(len(charts) > 0 and all(n == args.runs for n in charts),
          "%d charts, each with a line per run: %s" % (len(charts), charts))
    key = browser.evaluate("(() => { const b = document.querySelector('button[data-mesh]'); "
                           "return b ? b.dataset.mesh : null; })()")
    check(key is not None, "a validation mesh opens in the viewer")
    if key is not None:
        browser.evaluate("window.rafareReport.openMesh(%s)" % json.dumps(key), timeout=120)
        viewer_checks(browser, args, check, "viewer-canvas")


def check_evaluation(browser, args, check, rows, ids, methods):
    n_rows = browser.evaluate("document.querySelectorAll('#images tbody tr').length")
    check(n_rows == len(ids), "image table: %d rows for the %d images of results.csv" % (n_rows, len(ids)))
    n_cells = browser.evaluate("document.querySelectorAll('#images tbody td[data-method]').length")
    check(n_cells == len(rows), "image table: %d method results for the %d rows of results.csv"
          % (n_cells, len(rows)))
    page_methods = browser.evaluate("JSON.parse(document.getElementById('report-data').textContent).methods")
    check(page_methods == methods, "methods in the page %s, in results.csv %s" % (page_methods, methods))
    order = browser.evaluate("window.rafareReport.sort('cd', 0, false)")
    cd = {r["id"]: float(r["cd_mm"]) for r in rows if r["method"] == methods[0] and r["success"] == "1"}
    expected = sorted(cd, key=lambda i: cd[i]) + [i for i in ids if i not in cd]
    check(order == expected, "sorted by %s's CD: %s (expected %s)" % (methods[0], order, expected))
    row0 = browser.evaluate("JSON.parse(document.getElementById('report-data').textContent)"
                            ".images.findIndex(im => im.meshes)")
    check(row0 >= 0, "some row has 3D meshes")
    if row0 >= 0:
        browser.evaluate("window.rafareReport.openViewer(%d, 0)" % row0, timeout=120)
        rect = viewer_checks(browser, args, check, "viewer-canvas")
        browser.evaluate("window.rafareReport.setMode('overlay')")
        time.sleep(0.2)
        check(gray_variance(browser.screenshot(rect)) > 50, "the overlaid view is not blank")


if __name__ == "__main__":
    sys.exit(main())
