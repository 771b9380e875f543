#!/usr/bin/env python3
"""What `pofvol view` feels like, measured in headless Chromium (Playwright). Per kind of
input — an orbit (a mouse drag), a weight slider dragged, the wheel — the events are sent
inside the page at 60/s for --seconds (Playwright's own mouse, one round trip an event,
delivers far fewer on a loaded machine), and it reports:

- frames/s received, and input-to-frame latency (the page's clock: from an event to the
  first frame drawn that shows it), median and p90;
- where a frame's time goes (medians): waiting in the server's queue, rendering, encoding,
  the transport (request out to the frame's text in, less the server's three) and the
  page's decode and draw;
- the time to the refined (full-quality) frame after the input stops: from the last event
  (an orbit or the wheel just stops: the page's 120 ms rest is included) and after letting
  go (the mouse button, the slider);
- a click on a slider (one change): to the first frame and to the full frame;
- the server's CPU while idle with the page open, and whether it rendered anything.

Before the timed inputs it waits for the server to have read the full-quality level into
its caches (the "warmed" message), and says how long that took.

    tools/viewer_measure.py STORE TF [--seconds S] [--size WxH] [--mem-mb M]
                            [--drop-caches] [-- VIEW FLAGS...]

--mem-mb runs the server in a fresh memory cgroup of M MiB and --drop-caches drops the page
cache first (both need root; tools/benchlib.py). Prints one JSON object. The machine may be
shared: the load (`uptime`) is given beside the figures.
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
import benchlib  # noqa: E402
import viewer_session as vs  # noqa: E402
from playwright.sync_api import sync_playwright  # noqa: E402

# Events inside the page at 60/s for `ms`, of one kind; resolves to the page's clock at the
# last event. `release` ends the input as a user does (button up, slider let go).
DRIVE = """([kind, ms]) => new Promise((done) => {
    const v = document.getElementById('view'), r = v.getBoundingClientRect();
    const x0 = r.left + r.width / 2, y0 = r.top + r.height / 2;
    const ev = (type, x, y) => v.dispatchEvent(new PointerEvent(type,
        {clientX: x, clientY: y, pointerId: 7, bubbles: true, buttons: 1}));
    const slider = document.getElementById('k0');
    const k0 = Number(slider.value) || 0.1 * Number(slider.max);
    if (kind === 'orbit') ev('pointerdown', x0, y0);
    const t0 = performance.now();
    let i = 0;
    const tick = setInterval(() => {
        i += 1;
        if (kind === 'orbit') {
            ev('pointermove', x0 + 150 * ((i % 240) / 120 - 1), y0 + 20 * ((i % 60) / 30 - 1));
        } else if (kind === 'weight') {
            // Back and forth between half and 1.5 times the starting weight.
            const f = 0.5 + Math.abs(((i % 120) / 60) - 1);
            slider.value = String(Math.round(f * k0 * 1e4) / 1e4);
            slider.dispatchEvent(new Event('input', {bubbles: true}));
        } else if (kind === 'zoom') {
            v.dispatchEvent(new WheelEvent('wheel', {deltaY: (i % 60) < 30 ? -20 : 20,
                clientX: x0, clientY: y0, bubbles: true, cancelable: true}));
        }
        // Stops at the end of a whole back-and-forth (the wheel's zoom back where it began).
        const period = {orbit: 1, weight: 120, zoom: 60}[kind];
        if (performance.now() - t0 > ms && i % period === 0) {
            clearInterval(tick); done(performance.now());
        }
    }, 1000 / 60);
})"""

# The server has read the last full frame's level, for its weights, into its caches.
WARMED_LAST = """() => { const w = window.pofvol.warmed, l = window.pofvol.last;
    return w && l && w.level === l.level && JSON.stringify(w.k) === JSON.stringify(l.k); }"""

RELEASE = {
    "orbit": """() => { document.getElementById('view').dispatchEvent(
        new PointerEvent('pointerup', {pointerId: 7, bubbles: true})); return performance.now(); }""",
    "weight": """() => { const s = document.getElementById('k0');
        s.dispatchEvent(new Event('change', {bubbles: true})); return performance.now(); }""",
}


def pct(xs, q):
    xs = sorted(xs)
    return xs[min(len(xs) - 1, int(q * len(xs)))] if xs else None


def med(xs):
    return round(statistics.median(xs), 1) if xs else None


def breakdown(log):
    """Medians of where the frames' time went (page clock and the server's figures)."""
    log = [f for f in log if f.get("sent") is not None and f.get("received") is not None]
    server = [f["ms_queue"] + f["ms_render"] + f["ms_encode"] for f in log]
    return {
        "queue_ms": med([f["ms_queue"] for f in log]),
        "render_ms": med([f["ms_render"] for f in log]),
        "encode_ms": med([f["ms_encode"] for f in log]),
        "transport_ms": med([f["received"] - f["sent"] - s for f, s in zip(log, server)]),
        "decode_draw_ms": med([f["t"] - f["received"] for f in log]),
        "n": len(log),
    }


def drive(page, kind, seconds):
    """One kind of input for `seconds`, then its refined frame: the figures."""
    f0 = page.evaluate("window.pofvol.frames")
    s0 = page.evaluate("window.pofvol.sent()")
    g0 = page.evaluate("window.pofvol.log.length")
    l0 = page.evaluate("window.pofvol.latencies.length")
    t0 = time.time()
    last = page.evaluate(DRIVE, [kind, seconds * 1000])
    t1 = time.time()
    draft = page.evaluate("window.pofvol.last")
    released = page.evaluate(RELEASE[kind]) if kind in RELEASE else None
    f1 = page.evaluate("window.pofvol.frames")
    s1 = page.evaluate("window.pofvol.sent()")
    lat = page.evaluate(f"window.pofvol.latencies.slice({l0})"
                        ".filter(l => l.quality === 'draft').map(l => l.ms)")
    log = page.evaluate(f"window.pofvol.log.slice({g0}).filter(l => l.quality === 'draft')")
    still = vs.wait_refined(page, timeout=300_000)
    drawn = page.evaluate("window.pofvol.log[window.pofvol.log.length - 1].t")
    out = {
        "fps": round((f1 - f0) / (t1 - t0), 2),
        "requests_per_s": round((s1 - s0) / (t1 - t0), 1),
        "latency_ms": {"median": med(lat), "p90": round(pct(lat, 0.9), 1) if lat else None,
                       "n": len(lat)},
        "draft_breakdown": breakdown(log),
        "last_draft": {k: draft[k] for k in ("quality", "width", "height", "level")},
        "refined_after_last_event_s": round((drawn - last) / 1000, 3),
        "refined_ms_render": round(still["ms_render"], 1),
        "refined_level": still["level"],
        "refined_bytes_read": still["bytes_read"],
    }
    if released is not None:
        out["refined_after_release_s"] = round((drawn - released) / 1000, 3)
    return out


def main():
    argv = sys.argv[1:]
    extra = []
    if "--" in argv:
        extra = argv[argv.index("--") + 1:]
        argv = argv[:argv.index("--")]
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("store")
    ap.add_argument("tf")
    ap.add_argument("--seconds", type=float, default=6.0)
    ap.add_argument("--size", default="512x512")
    ap.add_argument("--clicks", type=int, default=8, help="slider clicks timed")
    ap.add_argument("--mem-mb", type=int, help="run the server in a memory cgroup of this size")
    ap.add_argument("--drop-caches", action="store_true", help="drop the page cache first")
    ap.add_argument("--idle-seconds", type=float, default=10.0)
    a = ap.parse_args(argv)
    out = {"store": a.store, "size": a.size, "flags": extra, "load": os.getloadavg()}
    cg, enter = None, None
    if a.mem_mb:
        cg = benchlib.cgroup(a.mem_mb, "viewer")
        out["mem_mb"] = a.mem_mb

        def enter():
            with open(os.path.join(cg, "cgroup.procs"), "w") as f:
                f.write(str(os.getpid()))
    if a.drop_caches:
        benchlib.drop_caches()
        out["page_cache_dropped"] = True
    server = vs.Server(a.store, a.tf, ["--size", a.size, *extra], preexec_fn=enter)
    try:
        with sync_playwright() as p:
            browser = vs.launch(p)
            page = browser.new_page(viewport={"width": 1000, "height": 700})
            t = time.time()
            page.goto(server.url)
            vs.wait_frames(page, 1, timeout=300_000)
            first = vs.wait_refined(page, timeout=300_000)
            out["first_still_s"] = round(time.time() - t, 3)
            out["first_still_ms_render"] = round(first["ms_render"], 1)
            out["first_still_bytes_read"] = first["bytes_read"]
            page.wait_for_function(WARMED_LAST, timeout=600_000)
            w = page.evaluate("window.pofvol.warmed")
            out["warmed"] = {"after_start_s": round(time.time() - t, 2), "level": w["level"],
                             "bricks": w["bricks"], "read": w["read"],
                             "cache_used_MiB": round(w["cache_used_bytes"] / 2**20)}

            for kind in ("orbit", "weight", "zoom"):
                out[kind] = drive(page, kind, a.seconds)

            # A click on the slider: one change (input and change at once).
            first_ms, full_ms = [], []
            g0 = page.evaluate("window.pofvol.log.length")
            k0 = float(page.eval_on_selector("#k0", "e => e.value"))
            for j in range(a.clicks):
                n = page.evaluate("window.pofvol.latencies.length")
                t_click = page.evaluate("performance.now()")
                vs.set_slider(page, "#k0", round(k0 * (0.5 + 0.1 * j), 4))
                vs.wait_refined(page, timeout=300_000)
                lat = page.evaluate(f"window.pofvol.latencies.slice({n})")
                first_ms.append(min(l["ms"] for l in lat))
                full_ms.append(page.evaluate("window.pofvol.log[window.pofvol.log.length - 1].t")
                               - t_click)
                time.sleep(0.2)
            out["weight_click_ms"] = {"first_frame_median": med(first_ms),
                                      "full_frame_median": med(full_ms),
                                      "full_frame_max": round(max(full_ms), 1), "n": len(full_ms),
                                      "full_breakdown": breakdown(page.evaluate(
                                          f"window.pofvol.log.slice({g0})"
                                          ".filter(l => l.quality === 'full')"))}

            # Idle: the page open, nothing moving (the histogram and the warming of the last
            # full frame's level and weights, if any, done).
            page.wait_for_function("!window.pofvol.hello.histogram_coming || window.pofvol.histogram",
                                   timeout=600_000)
            t_w = time.time()
            page.wait_for_function(WARMED_LAST, timeout=600_000)
            out["rewarm_after_clicks_s"] = round(time.time() - t_w, 2)
            time.sleep(1.0)
            frames_before = page.evaluate("window.pofvol.frames")
            c0, ti = server.cpu_ticks(), time.time()
            time.sleep(a.idle_seconds)
            c1, ti1 = server.cpu_ticks(), time.time()
            tick = os.sysconf("SC_CLK_TCK")
            out["idle_cpu_percent"] = round(100.0 * (c1 - c0) / tick / (ti1 - ti), 3)
            out["idle_frames"] = page.evaluate("window.pofvol.frames") - frames_before
            browser.close()
        out["sigint_exit"] = server.interrupt()
    finally:
        server.close()
    try:
        # The scale of the minute: `pofvol render`'s warm frames of the starting view, same
        # size, in the same cgroup.
        with tempfile.TemporaryDirectory() as tmp:
            stats = Path(tmp) / "stats.json"
            subprocess.run([vs.pofvol_binary(), "render", a.store, "--tf", a.tf, "--size", a.size,
                            "--frames", "5", "-o", str(Path(tmp) / "r.png"), "--stats",
                            str(stats), *[f for f in extra if f != "--open"]],
                           check=True, stdin=subprocess.DEVNULL, preexec_fn=enter)
            s = json.loads(stats.read_text())
            out["render_same_minutes_ms"] = {"first": round(s["ms_first"], 1),
                                             "warm_median": round(s["ms_median"], 1)}
    finally:
        if cg:
            for name in ("memory.max_usage_in_bytes", "memory.peak"):
                f = os.path.join(cg, name)
                if os.path.exists(f):
                    out["cgroup_peak_MiB"] = round(int(open(f).read()) / 2**20)
            try:
                os.rmdir(cg)
            except OSError:
                pass
    out["load_after"] = os.getloadavg()
    print(json.dumps(out))


if __name__ == "__main__":
    main()
