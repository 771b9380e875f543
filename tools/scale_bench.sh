#!/usr/bin/env bash
# scale_bench.sh — the whole pofvol pipeline at scale, under a memory limit.
#
#   tools/scale_bench.sh DIMS MEMLIMIT CACHE_MB VIEWS
#   e.g. tools/scale_bench.sh 512x512x1728 512M 256 36x36
#
# Steps (each timed with /usr/bin/time -v; the kernel's read count is taken from
# /proc/<pid>/io of a wrapper shell, which includes the reaped pofvol child):
#   synth    pofvol synth -o OUT/phantom.store --dims X Y Z --dtype u16   (store written directly)
#   info     pofvol info STORE --json
#   pof      pofvol pof STORE --tf TF --views VIEWS --subdiv SUBDIV --json
#   base     cold `pofvol --version`: the kernel bytes of loading the binary itself
#   pof1     render --cull pof, cold (drop_caches), first frame only    (kernel bytes of 1 frame)
#   pof10    render --cull pof, cold, then --frames FRAMES warm          (ms_first, ms_median)
#   none1    render --cull none, cold, first frame only
#   none10   render --cull none, cold, then --frames FRAMES warm
# Renders use --size SIZE --cache-mb CACHE_MB --stats and run inside the memory limit: a
# cgroup v2 (memory.max) if the memory controller is on the unified hierarchy, else a cgroup
# v1 child of our own memory cgroup (memory.limit_in_bytes + memsw), else prlimit --as
# (which also caps the store's mmap and so is much stricter). LIMIT_STEPS says which steps run
# inside the limit (default: all of them).
#
# Environment (all optional):
#   BIN=path/to/pofvol   TF=../shared/peers/tf/cthead.json   OUT=/work/scale/DIMS
#   STEPS="synth info pof base pof1 pof10 none1 none10"   LIMIT_STEPS="$STEPS"
#   STORE=path of the store (default OUT/phantom.store)
#   POF=path of the POF file (default STORE.pof)   SUBDIV=1  SIZE=512x512  FRAMES=10  THETA=90  PHI=-90  THREADS=(all)
#   KEEP=1 (reuse an existing store / .pof instead of failing on synth/pof when STEPS omits them)
#   NO_DROP=1 (skip drop_caches; the "cold" figures are then not cold)
# Output: OUT/<step>.{stdout,stderr,time,io,cg} per step, OUT/summary.md (table), OUT/summary.json.

set -u

if [ "${1:-}" = "__io" ]; then
    # Internal: __io IOFILE CGPROCS CMD... — join the cgroup (if any), run CMD, then record
    # this shell's /proc io counters (which include the reaped CMD's).
    iofile=$2 cgprocs=$3; shift 3
    if [ -n "$cgprocs" ]; then echo $$ > "$cgprocs" || { echo "scale_bench: cannot join cgroup $cgprocs" >&2; exit 125; }; fi
    "$@"; rc=$?
    : > "$iofile"
    while read -r line; do echo "$line" >> "$iofile"; done < /proc/$$/io
    exit $rc
fi

usage() { sed -n '2,30p' "$0" >&2; exit 2; }
[ $# -eq 4 ] || usage
DIMS=$1 MEMLIMIT=$2 CACHE_MB=$3 VIEWS=$4
IFS=x read -r DX DY DZ <<< "$DIMS"
[ -n "$DZ" ] || usage

HERE=$(cd "$(dirname "$0")" && pwd)
BIN=${BIN:-$HERE/../target/release/pofvol}
TF=${TF:-$HERE/../../shared/peers/tf/cthead.json}
OUT=${OUT:-/work/scale/$DIMS}
STEPS=${STEPS:-synth info pof base pof1 pof10 none1 none10}
LIMIT_STEPS=${LIMIT_STEPS-$STEPS}
SUBDIV=${SUBDIV:-1} SIZE=${SIZE:-512x512} FRAMES=${FRAMES:-10}
THETA=${THETA:-90} PHI=${PHI:--90}
THREADS_ARG=(); [ -n "${THREADS:-}" ] && THREADS_ARG=(--threads "$THREADS")
STORE=${STORE:-$OUT/phantom.store}
POF=${POF:-$STORE.pof}
mkdir -p "$OUT"
[ -x "$BIN" ] || { echo "scale_bench: no binary at $BIN" >&2; exit 2; }
[ -x /usr/bin/time ] || { echo "scale_bench: /usr/bin/time missing (apt-get install time)" >&2; exit 2; }

to_bytes() { # 512M, 2G, 1048576
    local v=$1; case $v in
        *[Kk]) echo $(( ${v%?} * 1024 ));; *[Mm]) echo $(( ${v%?} * 1024 * 1024 ));;
        *[Gg]) echo $(( ${v%?} * 1024 * 1024 * 1024 ));; *) echo "$v";; esac; }
LIMIT_BYTES=$(to_bytes "$MEMLIMIT")

# ---- memory limit ---------------------------------------------------------------------------
CG_KIND=none CG_DIR="" CG_PROCS=""
setup_limit() {
    if [ -f /sys/fs/cgroup/cgroup.controllers ] && grep -qw memory /sys/fs/cgroup/cgroup.controllers; then
        local me; me=$(awk -F: '$1=="0"{print $3}' /proc/self/cgroup)
        CG_DIR=/sys/fs/cgroup$me/pofvol-scale-$$
        if mkdir -p "$CG_DIR" 2>/dev/null && echo "$LIMIT_BYTES" > "$CG_DIR/memory.max" 2>/dev/null; then
            echo 0 > "$CG_DIR/memory.swap.max" 2>/dev/null
            CG_KIND=cgroup2 CG_PROCS=$CG_DIR/cgroup.procs; return
        fi
        rmdir "$CG_DIR" 2>/dev/null
    fi
    if [ -d /sys/fs/cgroup/memory ]; then
        local me; me=$(awk -F: '$2=="memory"{print $3}' /proc/self/cgroup)
        CG_DIR=/sys/fs/cgroup/memory$me/pofvol-scale-$$
        if mkdir -p "$CG_DIR" 2>/dev/null && echo "$LIMIT_BYTES" > "$CG_DIR/memory.limit_in_bytes" 2>/dev/null; then
            echo "$LIMIT_BYTES" > "$CG_DIR/memory.memsw.limit_in_bytes" 2>/dev/null
            CG_KIND=cgroup1 CG_PROCS=$CG_DIR/cgroup.procs; return
        fi
        rmdir "$CG_DIR" 2>/dev/null
    fi
    CG_KIND=prlimit CG_DIR=""
}
cleanup() { [ -n "$CG_DIR" ] && [ -d "$CG_DIR" ] && rmdir "$CG_DIR" 2>/dev/null; }
trap cleanup EXIT
setup_limit
echo "scale_bench: memory limit $MEMLIMIT via $CG_KIND ${CG_DIR:+($CG_DIR)}"

cg_reset() {
    case $CG_KIND in
        cgroup1) echo 0 > "$CG_DIR/memory.max_usage_in_bytes" 2>/dev/null; echo 0 > "$CG_DIR/memory.failcnt" 2>/dev/null;;
        cgroup2) echo reset > "$CG_DIR/memory.peak" 2>/dev/null;;
    esac; }
cg_record() { # -> OUT/step.cg: peak usage (incl. page cache), failcnt, oom kills
    local f=$1
    case $CG_KIND in
        cgroup1) { echo "peak_bytes $(cat "$CG_DIR/memory.max_usage_in_bytes")"
                   echo "failcnt $(cat "$CG_DIR/memory.failcnt")"
                   echo "oom_kill $(awk '$1=="oom_kill"{print $2}' "$CG_DIR/memory.oom_control")"; } > "$f";;
        cgroup2) { echo "peak_bytes $(cat "$CG_DIR/memory.peak" 2>/dev/null)"
                   echo "oom_kill $(awk '$1=="oom_kill"{print $2}' "$CG_DIR/memory.events")"; } > "$f";;
        *) : > "$f";;
    esac; }

drop_caches() {
    [ -n "${NO_DROP:-}" ] && { echo "drop_caches skipped (NO_DROP)"; return; }
    sync
    if echo 3 > /proc/sys/vm/drop_caches 2>/dev/null; then echo "drop_caches ok"; else echo "drop_caches FAILED"; fi
}

# run STEP CMD... : timed, io-counted, inside the limit when STEP is in LIMIT_STEPS
run() {
    local step=$1; shift
    local procs="" pre=()
    if [[ " $LIMIT_STEPS " == *" $step "* ]]; then
        case $CG_KIND in
            cgroup1|cgroup2) procs=$CG_PROCS; cg_reset;;
            prlimit) pre=(prlimit --as="$LIMIT_BYTES");;
        esac
    fi
    echo "== $step: $* (load $(cut -d' ' -f1-3 /proc/loadavg))" | tee -a "$OUT/commands.log"
    local t0 t1 rc
    t0=$(date +%s.%N)
    /usr/bin/time -v -o "$OUT/$step.time" "$0" __io "$OUT/$step.io" "$procs" "${pre[@]}" "$@" \
        > "$OUT/$step.stdout" 2> "$OUT/$step.stderr"
    rc=$?
    t1=$(date +%s.%N)
    echo "$rc" > "$OUT/$step.rc"
    echo "$t0 $t1" > "$OUT/$step.wall"
    [ -n "$procs" ] && cg_record "$OUT/$step.cg" || : > "$OUT/$step.cg"
    echo "   rc=$rc wall=$(echo "$t1 - $t0" | bc)s maxrss=$(awk -F': ' '/Maximum resident/{print $2}' "$OUT/$step.time")kB" \
         "kernel_read=$(awk '$1=="read_bytes:"{print $2}' "$OUT/$step.io" 2>/dev/null)" | tee -a "$OUT/commands.log"
    [ "$rc" -ne 0 ] && { echo "   stderr:"; tail -5 "$OUT/$step.stderr"; } | tee -a "$OUT/commands.log"
    return 0
}

render() { # STEP CULL FRAMES
    local step=$1 cull=$2 frames=$3 pofarg=()
    # --cull none needs no POFs: name the file only when it exists (or when culling needs it)
    if [ "$cull" != none ] || [ -e "$POF" ]; then pofarg=(--pof "$POF"); fi
    drop_caches | tee -a "$OUT/commands.log"
    run "$step" "$BIN" render "$STORE" --tf "$TF" --theta "$THETA" --phi "$PHI" --size "$SIZE" \
        --cull "$cull" "${pofarg[@]}" --cache-mb "$CACHE_MB" --frames "$frames" "${THREADS_ARG[@]}" \
        -o "$OUT/$step.png" --stats "$OUT/$step.json"
    # what of the store / POF file the page cache holds afterwards (a lower bound on what was read)
    fincore -b -n -o RES,FILE "$STORE" "$POF" > "$OUT/$step.fincore" 2>/dev/null
}

{ echo "# scale_bench $DIMS limit=$MEMLIMIT ($CG_KIND) cache=$CACHE_MB views=$VIEWS subdiv=$SUBDIV size=$SIZE frames=$FRAMES"
  echo "# $(date -Is) $(uname -r) nproc=$(nproc) bin=$BIN ($("$BIN" --version 2>/dev/null))"; } > "$OUT/commands.log"

for step in $STEPS; do
    case $step in
        synth) [ -e "$STORE" ] && rm -rf "$STORE" "$STORE.pof"
               run synth "$BIN" synth -o "$STORE" --dims "$DX" "$DY" "$DZ" --dtype u16;;
        info)  run info "$BIN" info "$STORE" --json;;
        pof)   run pof "$BIN" pof "$STORE" --tf "$TF" --views "$VIEWS" --subdiv "$SUBDIV" "${THREADS_ARG[@]}" -o "$POF" --json;;
        base)  drop_caches | tee -a "$OUT/commands.log"; run base "$BIN" --version;;
        pof1)  render pof1 pof 0;;
        pof10) render pof10 pof "$FRAMES";;
        none1) render none1 none 0;;
        none10) render none10 none "$FRAMES";;
        *) echo "scale_bench: unknown step $step" >&2; exit 2;;
    esac
done

# ---- summary --------------------------------------------------------------------------------
DX=$DX DY=$DY DZ=$DZ OUT=$OUT STORE=$STORE POF=$POF CG_KIND=$CG_KIND MEMLIMIT=$MEMLIMIT CACHE_MB=$CACHE_MB VIEWS=$VIEWS python3 - <<'EOF'
import json, os, re
out = os.environ["OUT"]; store = os.environ["STORE"]; pofpath = os.environ["POF"]
dx, dy, dz = (int(os.environ[k]) for k in ("DX", "DY", "DZ"))
raw = dx * dy * dz * 2
def rd(step, ext):
    try: return open(f"{out}/{step}.{ext}").read()
    except OSError: return None
def tv(step):
    t = rd(step, "time") or ""
    rss = re.search(r"Maximum resident set size \(kbytes\): (\d+)", t)
    return int(rss.group(1)) * 1024 if rss else None
def io(step):
    t = rd(step, "io") or ""
    m = re.search(r"read_bytes: (\d+)", t); w = re.search(r"^write_bytes: (\d+)", t, re.M)
    return (int(m.group(1)) if m else None, int(w.group(1)) if w else None)
def cg(step):
    d = {}
    for l in (rd(step, "cg") or "").split("\n"):
        if l.strip():
            k, *v = l.split(); d[k] = v[0] if v else ""
    return d
def wall(step):
    w = rd(step, "wall")
    if not w: return None
    a, b = map(float, w.split()); return b - a
def js(step, ext):
    t = rd(step, ext)
    try: return json.loads(t) if t else None
    except ValueError: return None
def rc(step):
    r = rd(step, "rc"); return int(r) if r else None
store_bytes = os.path.getsize(store) if os.path.exists(store) else None
MB = 1e6; MiB = 1 << 20
S = {"dims": [dx, dy, dz], "raw_bytes": raw, "store_bytes": store_bytes, "limit": os.environ["MEMLIMIT"],
     "limit_kind": os.environ["CG_KIND"], "cache_mb": int(os.environ["CACHE_MB"]), "views": os.environ["VIEWS"]}
rows = []
def row(k, v): rows.append((k, v))
def f(x, fmt="{:.1f}"): return "—" if x is None else fmt.format(x)
if rc("synth") is not None:
    w = wall("synth"); S["synth"] = {"rc": rc("synth"), "s": w, "maxrss": tv("synth"), "cg": cg("synth"), "write_bytes": io("synth")[1]}
    row("synth exit / wall", f"{rc('synth')} / {f(w)} s")
    if w: row("synth MB/s (decoded voxels / wall)", f(raw / MB / w)); row("synth store MB/s written", f((store_bytes or 0) / MB / w))
    row("synth peak RSS / cgroup peak", f"{f((tv('synth') or 0)/MiB)} MiB / {f(int(cg('synth').get('peak_bytes', 0) or 0)/MiB)} MiB")
info = js("info", "stdout")
if info:
    S["info"] = info
    row("store size", f"{store_bytes/MB:.1f} MB ({info.get('compression_ratio', 0):.2f}× vs {raw/MB:.1f} MB raw)")
    row("bricks total / info-empty / non-empty", f"{info.get('bricks_total')} / {info.get('bricks_empty')} / {info.get('bricks_nonempty')}")
pof = js("pof", "stdout")
if rc("pof") is not None:
    S["pof"] = {"rc": rc("pof"), "json": pof, "maxrss": tv("pof"), "wall": wall("pof"), "cg": cg("pof")}
    if pof:
        row("POF bricks × views × bases", f"{pof['bricks']} × {pof['views']} × {pof['bases']}")
        row("POF minutes (reported / wall)", f"{pof['seconds']/60:.2f} / {wall('pof')/60:.2f}")
        row("POF brick-views/s", f"{pof.get('brick_views_per_s', pof['bricks']*pof['views']/pof['seconds']):.0f}")
        row("POF file MB", f"{pof['bytes']/MB:.1f}")
    else:
        row("POF", f"exit {rc('pof')} after {f(wall('pof'))} s")
    row("POF peak RSS", f"{f((tv('pof') or 0)/MiB)} MiB")
base = io("base")[0] if rc("base") is not None else None
if base is not None: row("kernel read_bytes of loading the binary (cold --version)", f"{base/MB:.1f} MB"); S["base_read_bytes"] = base
for step in ("pof1", "pof10", "none1", "none10"):
    if rc(step) is None: continue
    st = js(step, "json"); kr, _ = io(step); c = cg(step)
    S[step] = {"rc": rc(step), "stats": st, "kernel_read_bytes": kr, "maxrss": tv(step), "wall": wall(step), "cg": c}
    p = f"render {step}"
    if rc(step) != 0 or not st:
        row(p, f"FAILED exit {rc(step)}: {(rd(step, 'stderr') or '').strip().splitlines()[-1:]}"); continue
    row(f"{p}: ms_first (cold)", f(st.get("ms_first", st.get("ms_total"))))
    if st.get("ms_median") is not None and st.get("frames", 0):
        row(f"{p}: warm ms_median / min / max → fps", f"{st['ms_median']:.1f} / {st['ms_min']:.1f} / {st['ms_max']:.1f} → {1000/st['ms_median']:.2f} fps")
    row(f"{p}: bricks visible / culled / empty / offscreen", f"{st.get('bricks_visible')} / {st.get('bricks_culled')} / {st.get('bricks_empty')} / {st.get('bricks_offscreen')}")
    row(f"{p}: stats bytes_read (first frame)", f"{st['bytes_read']/MB:.1f} MB = {100*st['bytes_read']/store_bytes:.1f}% of store")
    if kr is not None:
        row(f"{p}: kernel read_bytes (whole process)", f"{kr/MB:.1f} MB = {100*kr/store_bytes:.1f}% of store")
        if base is not None:
            row(f"{p}: kernel read_bytes minus binary load", f"{(kr-base)/MB:.1f} MB = {100*(kr-base)/store_bytes:.1f}% of store")
    fc = rd(step, "fincore")
    if fc:
        res = {}
        for l in fc.split("\n"):
            if l.strip(): b, fn = l.split(None, 1); res[fn.strip()] = int(b)
        S[step]["fincore"] = res
        row(f"{p}: page-cache resident after (store / .pof)", f"{res.get(store, 0)/MB:.1f} MB / {res.get(pofpath, 0)/MB:.1f} MB")
    row(f"{p}: ms cull / io / raycast / composite", " / ".join(f(st.get(k)) for k in ("ms_cull", "ms_io", "ms_raycast", "ms_composite")))
    row(f"{p}: cache hits / misses, used MiB", f"{st.get('cache_hits')} / {st.get('cache_misses')}, {f((st.get('cache_used_bytes') or 0)/MiB)}")
    row(f"{p}: peak RSS / cgroup peak (incl. page cache) / failcnt / oom", f"{f((tv(step) or 0)/MiB)} MiB / {f(int(c.get('peak_bytes', 0) or 0)/MiB)} MiB / {c.get('failcnt', '—')} / {c.get('oom_kill', '—')}")
    row(f"{p}: process wall", f"{f(wall(step), '{:.2f}')} s")
json.dump(S, open(f"{out}/summary.json", "w"), indent=1)
with open(f"{out}/summary.md", "w") as fh:
    fh.write(f"| {dx}×{dy}×{dz} u16, limit {S['limit']} ({S['limit_kind']}), cache {S['cache_mb']} MiB, views {S['views']} | |\n|---|---|\n")
    for k, v in rows: fh.write(f"| {k} | {v} |\n")
print(open(f"{out}/summary.md").read())
EOF
