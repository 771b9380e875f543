"use strict";
// pofvol view's page: sends the whole view state over the WebSocket whenever it changes
// (drafts while the camera moves, a full-quality request once it rests) and draws the PNG
// frames that come back. window.pofvol exposes counters for tests and measurements.
(() => {
  const REFINE_AFTER_MS = 120; // the camera rests this long: ask for the full frame
  const ORBIT_RAD_PER_PX = 0.01;
  const $ = (id) => document.getElementById(id);
  const token = new URLSearchParams(location.search).get("token") || "";
  const view = $("view");
  const ctx = view.getContext("2d");
  const pv = (window.pofvol = {
    frames: 0, // frames received and drawn
    drafts: 0,
    fulls: 0,
    last: null, // the last frame's statistics and state
    lastPng: null, // its PNG bytes (Uint8Array)
    errors: [],
    latencies: [], // {ms, quality, kind}: an input (of kind orbit, pan, zoom, weight, key...) to the first frame showing it
    // The last 2000 frames: {seq, quality, format, ms (render + encode), ms_queue, ms_render,
    // ms_encode, sent, received, t} (page clock: request sent, frame text received, drawn)
    log: [],
    warmed: null, // the server's last "warmed" message (the full level read into its caches)
    state: null,
    hello: null,
    saves: 0,
  });
  pv.sent = () => seq; // the newest request's sequence number
  pv.lastPngBase64 = () => {
    let s = "";
    const b = pv.lastPng || new Uint8Array();
    for (let i = 0; i < b.length; i += 0x8000) s += String.fromCharCode.apply(null, b.subarray(i, i + 0x8000));
    return btoa(s);
  };

  let ws = null, seq = 0, meta = null, refineTimer = null, start = null;
  let d = [0, -1, 0], up = [0, 0, 1]; // eye direction (centre to eye) and view-up, world
  const inputs = []; // {seq, t, kind}: inputs not yet shown
  const sentAt = new Map(); // seq -> when its request went out (the newest few hundred)

  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const add = (a, b, s) => [a[0] + b[0] * s, a[1] + b[1] * s, a[2] + b[2] * s];
  const norm = (a) => { const l = Math.hypot(a[0], a[1], a[2]) || 1; return [a[0] / l, a[1] / l, a[2] / l]; };
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const fromAngles = (theta, phi) => {
    const t = theta * Math.PI / 180, p = phi * Math.PI / 180;
    return norm([Math.sin(t) * Math.cos(p), Math.sin(t) * Math.sin(p), Math.cos(t)]);
  };
  const orthoUp = (u) => norm(add(u, d, -dot(u, d)));

  // A camera turned by hand is no longer a named view (it keeps the named view's mirror).
  function setCamera(newD, newUp) {
    d = norm(newD);
    up = orthoUp(newUp);
    const s = pv.state;
    s.theta = Math.acos(Math.max(-1, Math.min(1, d[2]))) * 180 / Math.PI;
    s.phi = Math.atan2(d[1], d[0]) * 180 / Math.PI;
    s.up = up.slice();
    s.view = null;
  }

  function send(type, quality) {
    if (!ws || ws.readyState !== WebSocket.OPEN || !pv.state) return;
    seq += 1;
    ws.send(JSON.stringify(Object.assign({ type, seq, quality }, pv.state)));
    sentAt.set(seq, performance.now());
    if (sentAt.size > 500) sentAt.delete(sentAt.keys().next().value);
    return seq;
  }

  // An input changed the state: show a draft now (moving) or the full frame, and refine
  // once things rest.
  // `kind` names the input for the latency figures.
  function changed(moving, kind) {
    const s = send("view", moving ? "draft" : "full");
    if (s) inputs.push({ seq: s, t: performance.now(), kind });
    clearTimeout(refineTimer);
    if (moving) refineTimer = setTimeout(refine, REFINE_AFTER_MS);
  }

  // The input rests (or was let go): the full frame of the newest state, once.
  function refine() {
    clearTimeout(refineTimer);
    refineTimer = null;
    send("view", "full");
  }

  function onText(m) {
    if (m.type === "hello") return onHello(m);
    if (m.type === "histogram") { pv.histogram = m; return drawHistogram(); }
    if (m.type === "error") { pv.errors.push(m.message); $("error").textContent = m.message; return; }
    if (m.type === "warmed") { pv.warmed = m; return; }
    if (m.type === "frame" || m.type === "save") { meta = m; meta.received = performance.now(); }
  }

  // Tells the server this frame is handled: it paces what it sends by these.
  function drawn(m) {
    if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify({ type: "drawn", seq: m.seq }));
  }

  // A frame on the canvas, and the figures that go with it.
  function shown(m, bytes) {
    const now = performance.now();
    while (inputs.length && inputs[0].seq <= m.seq) {
      const i = inputs.shift();
      pv.latencies.push({ ms: now - i.t, quality: m.quality, kind: i.kind });
    }
    pv.last = m;
    pv.lastPng = m.format === "png" ? bytes : null;
    pv.log.push({
      seq: m.seq, quality: m.quality, format: m.format, ms: m.ms_render + m.ms_encode, ms_queue: m.ms_queue,
      ms_render: m.ms_render, ms_encode: m.ms_encode, sent: sentAt.get(m.seq),
      received: m.received, t: now,
    });
    if (pv.log.length > 2000) pv.log.shift();
    pv.frames += 1;
    if (m.quality === "draft") pv.drafts += 1; else pv.fulls += 1;
    status(m);
    drawn(m);
  }

  const scratch = document.createElement("canvas"); // a draft at its own size, then scaled

  function onBinary(buf) {
    const m = meta;
    meta = null;
    if (!m) return;
    const bytes = new Uint8Array(buf);
    if (m.type === "frame" && m.format === "rgba") {
      // Raw pixels: drawn at once, nothing to decode.
      if (bytes.length !== m.width * m.height * 4) return drawn(m);
      scratch.width = m.width;
      scratch.height = m.height;
      scratch.getContext("2d").putImageData(new ImageData(new Uint8ClampedArray(buf), m.width, m.height), 0, 0);
      ctx.imageSmoothingEnabled = true;
      ctx.drawImage(scratch, 0, 0, view.width, view.height);
      return shown(m, bytes);
    }
    const blob = new Blob([bytes], { type: "image/png" });
    if (m.type === "save") {
      const a = document.createElement("a");
      a.href = URL.createObjectURL(blob);
      a.download = "pofvol-view.png";
      document.body.appendChild(a);
      a.click();
      a.remove();
      setTimeout(() => URL.revokeObjectURL(a.href), 10000);
      pv.saves += 1;
      pv.savedPng = bytes;
      return drawn(m);
    }
    createImageBitmap(blob).then((bmp) => {
      ctx.imageSmoothingEnabled = m.quality === "draft";
      ctx.drawImage(bmp, 0, 0, view.width, view.height);
      bmp.close();
      shown(m, bytes);
    }, () => drawn(m));
  }

  function status(m) {
    const mb = (m.bytes_read / 1048576).toFixed(1);
    $("status").textContent =
      `${m.quality} ${m.width}×${m.height} · ${m.ms_render.toFixed(1)} ms · level ${m.level} · ` +
      `bricks cast ${m.bricks_cast}, culled ${m.bricks_culled} · read ${mb} MiB · frame ${pv.frames}`;
  }

  function onHello(h) {
    pv.hello = h;
    start = JSON.parse(JSON.stringify(h.state));
    pv.state = JSON.parse(JSON.stringify(h.state));
    const [w, hh] = h.size;
    view.width = w;
    view.height = hh;
    const fit = 512 / Math.max(w, hh);
    view.style.width = `${Math.round(w * fit)}px`;
    view.style.height = `${Math.round(hh * fit)}px`;
    d = fromAngles(h.state.theta, h.state.phi);
    up = orthoUp(h.state.up);
    $("threshold").value = h.state.threshold;
    $("step").value = h.state.step;
    const ext = h.extent;
    const box = h.state.clip || [0, ext[0], 0, ext[1], 0, ext[2]];
    for (let i = 0; i < 6; i++) $(`clip${i}`).value = box[i];
    $("clip-on").checked = !!h.state.clip;
    $("clipbox").classList.toggle("on", !!h.state.clip);
    h.state.k.forEach((k, i) => { const s = $(`k${i}`); if (s) { s.value = k; $(`k${i}v`).textContent = k; } });
    drawHistogram();
    send("view", "full");
  }

  function readWeights() {
    document.querySelectorAll("input[data-basis]").forEach((s) => {
      const i = Number(s.dataset.basis);
      pv.state.k[i] = Number(s.value);
      $(`k${i}v`).textContent = Number(s.value).toFixed(2);
    });
    // Once per displayed frame however fast the slider's events come (the page's time is
    // the frames' too).
    if (!histogramPending) {
      histogramPending = true;
      requestAnimationFrame(() => { histogramPending = false; drawHistogram(); });
    }
  }
  let histogramPending = false;

  function readClip() {
    const on = $("clip-on").checked;
    $("clipbox").classList.toggle("on", on);
    const c = [0, 1, 2, 3, 4, 5].map((i) => Number($(`clip${i}`).value));
    pv.state.clip = on && c.every(Number.isFinite) ? c : null;
  }

  // The histogram (log counts) with each weighted basis's opacity and their sum over it.
  function drawHistogram() {
    const c = $("histogram"), g = c.getContext("2d"), h = pv.hello;
    g.clearRect(0, 0, c.width, c.height);
    if (!h) return;
    const hist = pv.histogram;
    const [lo, hi] = hist ? [hist.lo, hist.hi] : h.value_range;
    if (hist) {
      const top = Math.log1p(Math.max(...hist.counts));
      const bw = c.width / hist.counts.length;
      g.fillStyle = "#556";
      hist.counts.forEach((n, i) => {
        const bh = (Math.log1p(n) / (top || 1)) * c.height;
        g.fillRect(i * bw, c.height - bh, Math.max(1, bw - 0.5), bh);
      });
    } else {
      g.fillStyle = "#888";
      g.fillText(h.histogram_coming ? "histogram: computing…" : "no histogram (a store of over 2^29 voxels)", 6, 14);
    }
    const k = pv.state ? pv.state.k : h.state.k;
    const opacityAt = (pts, v) => {
      if (v <= pts[0][0]) return pts[0][1];
      for (let i = 1; i < pts.length; i++) {
        if (v <= pts[i][0]) {
          const [a, b] = [pts[i - 1], pts[i]];
          return a[1] + ((b[1] - a[1]) * (v - a[0])) / (b[0] - a[0] || 1);
        }
      }
      return pts[pts.length - 1][1];
    };
    const curve = (f, style) => {
      g.strokeStyle = style;
      g.beginPath();
      for (let px = 0; px <= c.width; px++) {
        const v = lo + ((hi - lo) * px) / c.width;
        const y = c.height - Math.min(1, f(v)) * (c.height - 2) - 1;
        px ? g.lineTo(px, y) : g.moveTo(px, y);
      }
      g.stroke();
    };
    h.bases.forEach((b, i) => {
      const col = b.color.length ? b.color[Math.floor(b.color.length / 2)][1] : [1, 1, 1];
      const rgb = col.map((v) => Math.round(255 * Math.max(0, Math.min(1, v)))).join(",");
      curve((v) => k[i] * opacityAt(b.opacity, v), `rgb(${rgb})`);
    });
    curve((v) => h.bases.reduce((s, b, i) => s + k[i] * opacityAt(b.opacity, v), 0), "#fff");
  }

  // Pointer: drag orbits (about the image's up and right axes), shift-drag pans.
  let drag = null;
  view.addEventListener("pointerdown", (e) => {
    if (!pv.state) return;
    try {
      view.setPointerCapture(e.pointerId);
    } catch (_) {
      // A synthetic pointer (a script's) cannot be captured; the drag works without.
    }
    drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey };
    view.focus();
  });
  view.addEventListener("pointermove", (e) => {
    if (!drag) return;
    const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
    drag.x = e.clientX;
    drag.y = e.clientY;
    if (!dx && !dy) return;
    if (drag.pan) {
      const ext = pv.hello.extent;
      const r = Math.max(0.5, Math.hypot(ext[0], ext[1], ext[2]) / 2);
      const perPx = (2 * r) / pv.state.zoom / view.clientHeight;
      pv.state.pan = [pv.state.pan[0] - dx * perPx, pv.state.pan[1] + dy * perPx];
    } else {
      const right = norm(cross(up, d));
      // A mirrored image shows `right` on the screen's left: turn the way the hand goes.
      const a = (pv.state.mirror ? dx : -dx) * ORBIT_RAD_PER_PX, b = dy * ORBIT_RAD_PER_PX;
      // About up (horizontal drag), then about right (vertical drag).
      const nd = add(add([0, 0, 0], d, Math.cos(a)), right, Math.sin(a));
      const nd2 = add(add([0, 0, 0], nd, Math.cos(b)), up, Math.sin(b));
      const nu = add(add([0, 0, 0], up, Math.cos(b)), nd, -Math.sin(b));
      setCamera(nd2, nu);
    }
    drag.moved = true;
    changed(true, drag.pan ? "pan" : "orbit");
  });
  // Let go after moving: the full frame now, not after the rest.
  const endDrag = () => {
    const moved = drag && drag.moved;
    drag = null;
    if (moved && refineTimer) refine();
  };
  view.addEventListener("pointerup", endDrag);
  view.addEventListener("pointercancel", endDrag);
  view.addEventListener("wheel", (e) => {
    if (!pv.state) return;
    e.preventDefault();
    const z = pv.state.zoom * Math.exp(-e.deltaY * 0.0015);
    pv.state.zoom = Math.max(0.05, Math.min(pv.hello.zoom_max, z));
    changed(true, "zoom");
  }, { passive: false });

  // Keys: named views, up axis, zoom.
  const AXES = { x: [1, 0, 0], y: [0, 1, 0], z: [0, 0, 1] };
  const UPS = [[0, 0, 1], [0, 1, 0], [1, 0, 0], [0, 0, -1], [0, -1, 0], [-1, 0, 0]];
  const NAMED = { a: "anterior", p: "posterior", l: "left", r: "right", s: "superior", i: "inferior" };
  document.addEventListener("keydown", (e) => {
    if (!pv.state || e.target.tagName === "INPUT" || e.ctrlKey || e.metaKey || e.altKey) return;
    const key = e.key.toLowerCase();
    if (AXES[key]) {
      const dir = AXES[key].map((v) => (e.shiftKey ? -v : v));
      const u = key === "z" ? [0, 1, 0] : [0, 0, 1];
      d = norm(dir);
      setCamera(dir, u);
      pv.state.mirror = false; // a world axis, as render --theta --phi shows it
    } else if (key === "u") {
      const i = UPS.findIndex((u) => dot(u, up) > 0.999);
      for (let j = 1; j <= UPS.length; j++) {
        const u = UPS[(i + j) % UPS.length];
        if (Math.abs(dot(u, d)) < 0.99) { setCamera(d, u); break; }
      }
    } else if (NAMED[key] && pv.hello.views[NAMED[key]]) {
      const v = pv.hello.views[NAMED[key]];
      d = fromAngles(v.theta, v.phi);
      setCamera(d, v.up);
      // The server places the camera as render --view does (its mirror included).
      pv.state.view = NAMED[key];
      pv.state.mirror = v.mirror;
    } else if (key === "+" || key === "=") {
      pv.state.zoom = Math.min(pv.hello.zoom_max, pv.state.zoom * 1.25);
    } else if (key === "-") {
      pv.state.zoom = Math.max(0.05, pv.state.zoom / 1.25);
    } else if (key === "0") {
      return reset();
    } else return;
    e.preventDefault();
    changed(false, "key");
  });

  function reset() {
    pv.state = Object.assign(JSON.parse(JSON.stringify(start)), { k: pv.state.k, threshold: pv.state.threshold, step: pv.state.step, clip: pv.state.clip });
    d = fromAngles(start.theta, start.phi);
    up = orthoUp(start.up);
    changed(false, "key");
  }

  document.querySelectorAll("input[data-basis]").forEach((s) => {
    // While the slider moves: drafts (then the full frame once it rests); let go: full.
    // Nothing recomputed but the frame: the server recombines its table for the weights.
    s.addEventListener("input", () => { readWeights(); changed(true, "weight"); });
    s.addEventListener("change", () => { readWeights(); refine(); });
  });
  $("threshold").addEventListener("change", (e) => { pv.state.threshold = Number(e.target.value); changed(false, "threshold"); });
  $("step").addEventListener("change", (e) => { pv.state.step = Number(e.target.value); changed(false, "step"); });
  ["clip-on", "clip0", "clip1", "clip2", "clip3", "clip4", "clip5"].forEach((id) =>
    $(id).addEventListener("change", () => { readClip(); changed(false, "clip"); }));
  $("save").addEventListener("click", () => send("save", "full"));
  $("reset").addEventListener("click", reset);

  function connect() {
    const scheme = location.protocol === "https:" ? "wss" : "ws";
    ws = new WebSocket(`${scheme}://${location.host}/ws?token=${encodeURIComponent(token)}`);
    ws.binaryType = "arraybuffer";
    ws.onmessage = (e) => (typeof e.data === "string" ? onText(JSON.parse(e.data)) : onBinary(e.data));
    ws.onclose = () => { $("status").textContent = "disconnected: is pofvol view still running?"; };
  }
  connect();
})();
