"""A `pofvol view` server and a headless Debian Chromium on its page, driven by Playwright:
what tools/viewer_browser_test.py and tools/viewer_measure.py share."""

import base64
from decimal import Decimal
import os
import signal
import subprocess
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
CHROMIUM = "/usr/bin/chromium"
CHROMIUM_ARGS = [
    "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
    "--disable-component-update", "--disable-sync", "--no-first-run",
]


def pofvol_binary():
    target = os.environ.get("CARGO_TARGET_DIR", str(REPO / "target"))
    exe = Path(target) / "release" / "pofvol"
    if not exe.exists():
        raise SystemExit(f"{exe} is missing: run cargo build --release first")
    return str(exe)


class Server:
    """`pofvol view STORE --tf TF ARGS...` on a free port; the URL from its first line."""

    def __init__(self, store, tf, args=(), preexec_fn=None):
        self.proc = subprocess.Popen(
            [pofvol_binary(), "view", str(store), "--tf", str(tf), "--port", "0", *args],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL, text=True,
            preexec_fn=preexec_fn)
        self.url = self.proc.stdout.readline().strip()
        if not self.url.startswith("http://127.0.0.1:") or "/?token=" not in self.url:
            err = self.proc.stderr.read() if self.proc.poll() is not None else ""
            raise SystemExit(f"pofvol view printed {self.url!r} {err}")

    def cpu_ticks(self):
        """utime + stime of the server so far, clock ticks."""
        fields = Path(f"/proc/{self.proc.pid}/stat").read_text().rsplit(")", 1)[1].split()
        return int(fields[11]) + int(fields[12])

    def interrupt(self, timeout=10):
        """SIGINT; the exit status."""
        self.proc.send_signal(signal.SIGINT)
        return self.proc.wait(timeout=timeout)

    def close(self):
        if self.proc.poll() is None:
            self.proc.kill()
            self.proc.wait()


def launch(playwright):
    if not Path(CHROMIUM).exists():
        raise SystemExit(f"{CHROMIUM} is missing (apt-get install chromium)")
    return playwright.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True)


def wait_frames(page, n, timeout=60_000):
    page.wait_for_function(f"window.pofvol && window.pofvol.frames >= {n}", timeout=timeout)


def wait_refined(page, timeout=60_000):
    """Waits for the full-quality frame of the newest state the page sent."""
    page.wait_for_function(
        "window.pofvol.last && window.pofvol.last.quality === 'full'"
        " && window.pofvol.last.seq === window.pofvol.sent()", timeout=timeout)
    return page.evaluate("window.pofvol.last")


def last_png(page):
    return base64.b64decode(page.evaluate("window.pofvol.lastPngBase64()"))


def num(x):
    """A float as a command-line number that parses back to the same bits: repr, or its
    exact fixed-point expansion where repr has an exponent (which a flag parser may take
    for an option: -3e-33)."""
    r = repr(float(x))
    return format(Decimal(float(x)), "f") if "e" in r else r


def render_png(store, tf, meta, out, args=()):
    """`pofvol render` of the state a frame reports (its camera, weights, threshold, step,
    clip), at the frame's size: the PNG bytes."""
    if any(meta["pan"]):
        raise ValueError("a panned view has no render flags")
    if meta.get("view"):
        camera = ["--view", meta["view"]]
    elif meta.get("mirror"):
        raise ValueError("a mirrored view turned away from a named view has no render flags")
    else:
        camera = ["--theta", num(meta["theta"]), "--phi", num(meta["phi"]),
                  "--up", *[num(u) for u in meta["up"]]]
    cmd = [pofvol_binary(), "render", str(store), "--tf", str(tf), "-o", str(out),
           "--size", f"{meta['width']}x{meta['height']}", *camera, "--zoom", num(meta["zoom"]),
           "--k", ",".join(num(k) for k in meta["k"]),
           "--threshold", num(meta["threshold"]), "--step", num(meta["step"]), *args]
    if meta["clip"]:
        cmd += ["--clip", *[num(c) for c in meta["clip"]]]
    subprocess.run(cmd, check=True, stdin=subprocess.DEVNULL)
    return Path(out).read_bytes()


def drag(page, dx, dy, steps=20, shift=False, pause=0.0):
    """A mouse drag across the view from its centre."""
    box = page.locator("#view").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    if shift:
        page.keyboard.down("Shift")
    page.mouse.move(x, y)
    page.mouse.down()
    for i in range(1, steps + 1):
        page.mouse.move(x + dx * i / steps, y + dy * i / steps)
        if pause:
            time.sleep(pause)
    page.mouse.up()
    if shift:
        page.keyboard.up("Shift")


def set_slider(page, selector, value):
    """Moves a range input as a user's drag ends: the value, then input and change events."""
    page.eval_on_selector(
        selector,
        "(el, v) => { el.value = v; el.dispatchEvent(new Event('input', {bubbles: true}));"
        " el.dispatchEvent(new Event('change', {bubbles: true})); }",
        str(value))
