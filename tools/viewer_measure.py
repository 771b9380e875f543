#!/usr/bin/env python3
"""What `pofvol view` feels like, measured in headless Chromium (Playwright):

- frames/s received while orbiting (a continuous mouse drag, 60 moves/s) and the
  input-to-frame latency of those drafts (the page's clock: from the move to the first
  frame drawn that shows it);
- time to the refined still after the mouse stops (includes the page's 120 ms rest);
- a weight slider's change on screen (input to the full frame drawn);
- the server's CPU while idle with the page open, and whether it rendered anything.

    tools/viewer_measure.py STORE TF [--seconds S] [--size WxH] [-- VIEW FLAGS...]

Prints one JSON object. The machine may be shared: give the load (`uptime`) beside the
figures.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import viewer_session as vs  # noqa: E402
from playwright.sync_api import sync_playwright  # noqa: E402


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else None


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("store")
    ap.add_argument("tf")
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--sliders", type=int, default=8)
    ap.add_argument("view_flags", nargs="*")
    a = ap.parse_args()
    server = vs.Server(a.store, a.tf, ["--size", a.size, *a.view_flags])
    out = {"store": a.store, "size": a.size, "load": os.getloadavg()}
    try:
        with sync_playwright() as p:
            browser = vs.launch(p)
            page = browser.new_page(viewport={"width": 1000, "height": 700})
            t = time.time()
            page.goto(server.url)
            vs.wait_frames(page, 1, timeout=300_000)
            first = vs.wait_refined(page, timeout=300_000)
            out["first_still_s"] = round(time.time() - t, 3)
            out["first_still_ms_render"] = first["ms_render"]
            # Warm the caches with one turn before timing.
            vs.drag(page, 200, 0, steps=20, pause=0.016)
            vs.wait_refined(page, timeout=300_000)

            # Orbit: a continuous drag at 60 moves/s, the pointer events sent inside the page
            # (Playwright's own mouse, one round trip a move, delivers far fewer on a loaded
            # machine).
            f0 = page.evaluate("window.pofvol.frames")
            s0 = page.evaluate("window.pofvol.sent()")
            g0 = page.evaluate("window.pofvol.log.length")
            l0 = page.evaluate("window.pofvol.latencies.length")
            t0 = time.time()
            last_move = page.evaluate("""(ms) => new Promise((done) => {
                const v = document.getElementById('view'), r = v.getBoundingClientRect();
                const x0 = r.left + r.width / 2, y0 = r.top + r.height / 2;
                const ev = (type, x, y) => v.dispatchEvent(new PointerEvent(type,
                    {clientX: x, clientY: y, pointerId: 7, bubbles: true, buttons: 1}));
                ev('pointerdown', x0, y0);
                const t0 = performance.now();
                let i = 0;
                const tick = setInterval(() => {
                    i += 1;
                    ev('pointermove', x0 + 150 * ((i % 240) / 120 - 1), y0 + 20 * ((i % 60) / 30 - 1));
                    if (performance.now() - t0 > ms) { clearInterval(tick); done(performance.now()); }
                }, 1000 / 60);
            })""", a.seconds * 1000)
            f1 = page.evaluate("window.pofvol.frames")
            t1 = time.time()
            s1 = page.evaluate("window.pofvol.sent()")
            busy = page.evaluate(f"window.pofvol.log.slice({g0}).reduce((a, l) => a + l.ms, 0)")
            out["orbit_requests_per_s"] = round((s1 - s0) / (t1 - t0), 1)
            out["orbit_server_busy"] = round(busy / 1000 / (t1 - t0), 2)
            page.evaluate("""() => document.getElementById('view').dispatchEvent(
                new PointerEvent('pointerup', {pointerId: 7, bubbles: true}))""")
            frames = f1 - f0
            out["orbit_fps"] = round(frames / (t1 - t0), 2)
            lat = page.evaluate(f"window.pofvol.latencies.slice({l0}).filter(l => l.quality === 'draft').map(l => l.ms)")
            out["orbit_latency_ms"] = {"median": round(statistics.median(lat), 1) if lat else None,
                                       "p90": round(pct(lat, 0.9), 1) if lat else None, "n": len(lat)}
            draft = page.evaluate("window.pofvol.last")
            out["orbit_last_draft"] = {k: draft[k] for k in ("quality", "width", "height", "level", "ms_render")}
            still = vs.wait_refined(page, timeout=300_000)
            drawn = page.evaluate("window.pofvol.log[window.pofvol.log.length - 1].t")
            # The page's clock: the last move to the full frame drawn (the 120 ms rest included).
            out["refined_after_stop_s"] = round((drawn - last_move) / 1000, 3)
            out["refined_ms_render"] = round(still["ms_render"], 1)
            out["refined_level"] = still["level"]
            out["refined_ms_encode"] = round(still["ms_encode"], 1)

            # Weight slider: each change to the full frame on screen.
            slider = []
            k0 = float(page.eval_on_selector("#k0", "e => e.value"))
            for j in range(a.sliders):
                n = page.evaluate("window.pofvol.latencies.length")
                vs.set_slider(page, "#k0", round(k0 * (0.5 + 0.1 * j), 4))
                vs.wait_refined(page, timeout=300_000)
                slider += page.evaluate(f"window.pofvol.latencies.slice({n}).map(l => l.ms)")
                time.sleep(0.2)
            out["slider_to_screen_ms"] = {"median": round(statistics.median(slider), 1),
                                          "max": round(max(slider), 1), "n": len(slider)}

            # Idle: the page open, nothing moving (and the histogram, if one comes, done).
            page.wait_for_function("!window.pofvol.hello.histogram_coming || window.pofvol.histogram",
                                   timeout=600_000)
            time.sleep(1.0)
            frames_before = page.evaluate("window.pofvol.frames")
            c0, ti = server.cpu_ticks(), time.time()
            time.sleep(10.0)
            c1, ti1 = server.cpu_ticks(), time.time()
            tick = os.sysconf("SC_CLK_TCK")
            out["idle_cpu_percent"] = round(100.0 * (c1 - c0) / tick / (ti1 - ti), 3)
            out["idle_frames"] = page.evaluate("window.pofvol.frames") - frames_before
            browser.close()
        out["sigint_exit"] = server.interrupt()
    finally:
        server.close()
    # The scale of the minute: `pofvol render`'s warm frames of the starting view, same size.
    with tempfile.TemporaryDirectory() as tmp:
        stats = Path(tmp) / "stats.json"
        subprocess.run([vs.pofvol_binary(), "render", a.store, "--tf", a.tf, "--size", a.size,
                        "--frames", "5", "-o", str(Path(tmp) / "r.png"), "--stats", str(stats),
                        *a.view_flags], check=True, stdin=subprocess.DEVNULL)
        s = json.loads(stats.read_text())
        out["render_same_minutes_ms"] = {"first": round(s["ms_first"], 1),
                                         "warm_median": round(s["ms_median"], 1)}
    out["load_after"] = os.getloadavg()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
