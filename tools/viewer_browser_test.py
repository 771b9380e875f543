#!/usr/bin/env python3
"""`pofvol view` in a real browser: headless Debian Chromium driven by Playwright.

Loads the page, waits for the first frame, drags (orbit), checks drafts came while moving
and that the refined still is bit for bit `pofvol render`'s PNG for the camera the frame
reports; moves a weight slider and checks the frame changes to the new weights (and again
equals render's); pans, zooms, takes a named view by key, saves a PNG (the download equals
the view's full frame); a page without the token is refused; SIGINT ends the server with
exit 0. Prints 'N passed, N failed' and exits non-zero on any failure.

Needs: target/release/pofvol (cargo build --release), /usr/bin/chromium, playwright (pip).
"""

import sys
import tempfile
import time
import urllib.error
import urllib.request
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import viewer_session as vs  # noqa: E402

try:
    from playwright.sync_api import sync_playwright
except ImportError:
    raise SystemExit("playwright is missing: pip install playwright")

results = []


def check(name, cond, detail=""):
    results.append((name, bool(cond)))
    print(f"{'ok  ' if cond else 'FAIL'} {name}{'' if cond else ': ' + str(detail)}", flush=True)


def main():
    tmp = Path(tempfile.mkdtemp(prefix="viewer_browser_"))
    store = tmp / "head.store"
    tf = vs.REPO / "tf" / "phantom.json"
    import subprocess
    subprocess.run([vs.pofvol_binary(), "synth", "--dims", "96", "96", "80", "-o", str(store)],
                   check=True, stdin=subprocess.DEVNULL)
    server = vs.Server(store, tf, ["--size", "256x256"])
    try:
        try:
            urllib.request.urlopen(server.url.split("?")[0], timeout=10)
            check("a page without the token is refused", False, "200")
        except urllib.error.HTTPError as e:
            check("a page without the token is refused", e.code in (401, 403), e.code)
        with sync_playwright() as p:
            browser = vs.launch(p)
            page = browser.new_page(accept_downloads=True)
            page.goto(server.url)
            vs.wait_frames(page, 1)
            check("the first frame arrives", page.evaluate("window.pofvol.frames") >= 1)
            ids = page.eval_on_selector_all("input[type=range]", "els => els.map(e => e.id)")
            check("one range input per basis, the first basis first", ids == ["k0", "k1"], ids)
            first = vs.wait_refined(page)
            png0 = vs.last_png(page)
            check("the first still is render's", png0 == vs.render_png(store, tf, first, tmp / "r0.png"))

            frames, drafts = page.evaluate("[window.pofvol.frames, window.pofvol.drafts]")
            vs.drag(page, 120, 40, steps=30, pause=0.02)
            still = vs.wait_refined(page)
            png1 = vs.last_png(page)
            check("drafts arrive while dragging", page.evaluate("window.pofvol.drafts") > drafts)
            check("the frame changes when dragged", png1 != png0)
            check("the camera turned", (still["theta"], still["phi"]) != (first["theta"], first["phi"]), still)
            check("the refined still after a drag is render's PNG, bit for bit",
                  png1 == vs.render_png(store, tf, still, tmp / "r1.png"))

            # A slider dragged: raw-pixel drafts while it moves, the full frame when let go.
            drafts = page.evaluate("window.pofvol.drafts")
            page.eval_on_selector("#k0", """async (el) => {
                for (let i = 1; i <= 12; i++) {
                    el.value = String(0.1 * i);
                    el.dispatchEvent(new Event('input', {bubbles: true}));
                    await new Promise((r) => setTimeout(r, 30));
                }
                el.dispatchEvent(new Event('change', {bubbles: true}));
            }""")
            dragged = vs.wait_refined(page)
            check("a dragged slider shows drafts", page.evaluate("window.pofvol.drafts") > drafts)
            check("drafts come as raw RGBA pixels",
                  page.evaluate("window.pofvol.log.some(l => l.quality === 'draft') &&"
                                " window.pofvol.log.every(l => l.format ==="
                                " (l.quality === 'draft' ? 'rgba' : 'png'))"))
            check("let go, the slider's full frame has its last weight",
                  abs(dragged["k"][0] - 1.2) < 1e-9, dragged["k"])
            check("the server says it read the full frame's level into its caches",
                  page.evaluate("window.pofvol.warmed !== null"))

            vs.set_slider(page, "#k0", 0.05)
            weighted = vs.wait_refined(page)
            png2 = vs.last_png(page)
            check("a weight slider's change reaches the frame", weighted["k"][0] == 0.05, weighted["k"])
            check("the frame changes with the weight", png2 != png1)
            check("the re-weighted still is render's PNG",
                  png2 == vs.render_png(store, tf, weighted, tmp / "r2.png"))

            page.mouse.move(300, 300)
            page.locator("#view").hover()
            page.mouse.wheel(0, -400)
            zoomed = vs.wait_refined(page)
            check("the wheel zooms in", zoomed["zoom"] > weighted["zoom"], zoomed["zoom"])
            check("the zoomed still is render's PNG", vs.last_png(page) == vs.render_png(store, tf, zoomed, tmp / "r3.png"))

            vs.drag(page, 40, 0, steps=10, shift=True)
            panned = vs.wait_refined(page)
            check("shift-drag pans", panned["pan"][0] != 0 and panned["theta"] == zoomed["theta"], panned["pan"])

            page.locator("#view").focus()
            page.keyboard.press("z")
            top = vs.wait_refined(page)
            check("key z looks from +z", abs(top["theta"]) < 1e-9, top["theta"])

            with page.expect_download() as dl:
                page.click("#save")
            saved = Path(dl.value.path()).read_bytes()
            check("save PNG downloads the view's full frame", saved == vs.last_png(page))
            check("no error replies", page.evaluate("window.pofvol.errors.length") == 0,
                  page.evaluate("window.pofvol.errors"))
            browser.close()
        t = time.time()
        code = server.interrupt()
        check("SIGINT ends the server with exit 0", code == 0, code)
        print(f"(server ended {time.time() - t:.2f} s after SIGINT)")
    finally:
        server.close()
    failed = sum(1 for _, ok in results if not ok)
    print(f"{len(results) - failed} passed, {failed} failed")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
