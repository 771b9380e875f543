#!/usr/bin/env bash
# The MPI launch, end to end: `mpirun -np N pofvol render|pof` for N = 1, 2, 4 (oversubscribed
# past the cores) against one process — images within 1e-5 (ortho, perspective, levels of
# detail, POF culling), the same bits on a rerun, orbit frames and POF files the same bytes —
# and the faults: a rank seeing another store, a rank failing to read, a rank killed. Each ends
# the job with one line naming the rank, exit 2 on rank 0 (and mpirun's own status 2, or
# 137, the killed rank's, for a kill), and no output file. Needs Open MPI (or MPICH) and libclang (rsmpi's bindings):
# .ci/run installs them. Builds only the binary with the `mpi` feature.
set -euo pipefail
cd "$(dirname "$0")/../../.." # the workspace root: this file is crates/cli/tests/mpi.sh
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
# No warnings about a container's missing network interfaces or shared memory size.
export OMPI_MCA_btl_base_warn_component_unused=0 OMPI_MCA_btl_vader_single_copy_mechanism=none
cargo build --release --features mpi --bin pofvol
bin="$(realpath "${CARGO_TARGET_DIR:-target}")/release/pofvol"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cd "$work"
tf=cthead.json
cat >"$tf" <<'EOF'
{ "bases": [
    { "name": "skin", "opacity": [[900, 0.0], [1000, 0.05], [1200, 0.05], [1300, 0.0]],
      "color":   [[900, 0.9, 0.6, 0.5], [1300, 0.9, 0.6, 0.5]] },
    { "name": "bone", "opacity": [[1400, 0.0], [2000, 0.8], [3272, 0.8]],
      "color":   [[1400, 1.0, 1.0, 0.95], [3272, 1.0, 1.0, 0.95]] } ],
  "weights": [1.0, 1.0] }
EOF
passed=0
failed=0
ok() { passed=$((passed + 1)); }
fail() {
    echo "FAIL: $*" >&2
    failed=$((failed + 1))
}
mpi() { mpirun --oversubscribe -np "$@"; }

"$bin" synth -o ph.store --dims 96 80 104 >/dev/null
"$bin" pof ph.store --tf "$tf" --views 12x12 >/dev/null

# Every stat the contract names, and each visible brick cast once over the ranks.
check_stats() { # stats.json ranks
    python3 - "$1" "$2" <<'EOF'
import json, sys
s = json.load(open(sys.argv[1]))
n = int(sys.argv[2])
assert s["ranks"] == n, s["ranks"]
r = s["rank_stats"]
assert len(r) == n, r
for x in r:
    for k in ("bricks_cast", "bytes_read", "ms_cast", "ms_composite"):
        assert k in x, k
assert sum(x["bricks_cast"] for x in r) == s["bricks_cast"] == s["bricks_visible"], s
EOF
}

views=(
    "--theta 70 --phi -50 --cull pof --lod 0"
    "--theta 115 --phi 200 --fov 40 --cull none --lod 0"
    "--theta 20 --phi 30 --cull pof"
)
for v in "${views[@]}"; do
    # shellcheck disable=SC2086
    "$bin" render ph.store --tf "$tf" --size 160x128 $v -o one.pfm
    for n in 1 2 4; do
        # shellcheck disable=SC2086
        mpi "$n" "$bin" render ph.store --tf "$tf" --size 160x128 $v -o "m$n.pfm" --stats "m$n.json"
        d=$("$bin" compare one.pfm "m$n.pfm" --json | python3 -c 'import json,sys; print(json.load(sys.stdin)["max_abs"])')
        if python3 -c "import sys; sys.exit(0 if $d <= 1e-5 else 1)"; then ok; else fail "$v, $n ranks: max abs $d"; fi
        if check_stats "m$n.json" "$n"; then ok; else fail "$v, $n ranks: stats"; fi
        # shellcheck disable=SC2086
        mpi "$n" "$bin" render ph.store --tf "$tf" --size 160x128 $v -o "again.pfm"
        if cmp -s "m$n.pfm" again.pfm; then ok; else fail "$v, $n ranks: other bits on a rerun"; fi
    done
done

# An orbit: every frame the one-process frame, bit for bit (PNG bytes).
mkdir one_orbit m_orbit
"$bin" render ph.store --tf "$tf" --size 96x96 --cull pof --orbit 3 -o one_orbit/f%02d.png
mpi 4 "$bin" render ph.store --tf "$tf" --size 96x96 --cull pof --orbit 3 -o m_orbit/f%02d.png --stats m_orbit/s.jsonl
for f in one_orbit/*.png; do
    if cmp -s "$f" "m_orbit/${f#one_orbit/}"; then ok; else fail "orbit frame $f differs"; fi
done
if [ "$(wc -l <m_orbit/s.jsonl)" = 3 ]; then ok; else fail "orbit stats: not one line a frame"; fi

# POFs: one file per level, the bytes one process writes.
"$bin" pof ph.store --tf "$tf" --views 12x12 -o one.pof >/dev/null
for n in 2 4; do
    mpi "$n" "$bin" pof ph.store --tf "$tf" --views 12x12 -o "m$n.pof" >/dev/null
    for f in one.pof*; do
        if cmp -s "$f" "m$n${f#one}"; then ok; else fail "pof, $n ranks: $f differs"; fi
    done
done

# Faults. Rank 1 runs in another folder, where the store's name is another store.
mkdir a b c
cp ph.store* a/
"$bin" synth -o b/ph.store --dims 96 80 104 --seed 2 >/dev/null
cp ph.store* c/
python3 - c/ph.store <<'EOF'
import os, sys
p = sys.argv[1]
n = os.path.getsize(p)
with open(p, "r+b") as f:  # flip bytes of payloads past the first quarter: header and index intact
    for at in range(n // 4, n - 256, 8192):
        f.seek(at)
        b = f.read(64)
        f.seek(at)
        f.write(bytes(x ^ 0xFF for x in b))
EOF
fault() { # name folder-of-rank-1 expected-text
    local rc=0
    mpirun --oversubscribe -np 1 --wdir "$work/a" "$bin" render ph.store --tf "$work/$tf" --lod 0 \
        -o "$work/fault.png" : -np 1 --wdir "$work/$2" "$bin" render ph.store --tf "$work/$tf" \
        --lod 0 -o "$work/fault.png" 2>"$1.err" || rc=$?
    local lines
    lines=$(grep -c '^pofvol:' "$1.err" || true)
    if [ "$rc" = 2 ] && [ "$lines" = 1 ] && grep -q "^pofvol: rank 1: .*$3" "$1.err" && [ ! -e fault.png ]; then
        ok
    else
        fail "$1: exit $rc, $lines lines: $(cat "$1.err")"
    fi
}
fault "another store" b "another store than rank 0's"
fault "a corrupt brick" c "checksum"

# A rank killed in the middle of a frame (SIGKILL to its pid): mpirun ends the others
# (SIGTERM, then SIGKILL a second later) and exits 137, the killed rank's status; rank 0
# itself prints one line naming the rank and exits 2, leaving no image and no temporary.
# Rank 0 runs under a wrapper that hands mpirun's SIGTERM on and records its exit status.
# Then the same job ended by the user (SIGTERM to mpirun): no rank died, so no such line.
cat >rank0.sh <<'EOF'
#!/usr/bin/env bash
trap 'kill -TERM "$child" 2>/dev/null; wait "$child"; echo $? >"$RC0"; exit 0' TERM
"$@" &
child=$!
wait "$child"
echo $? >"$RC0"
EOF
chmod +x rank0.sh
ended() { # name kill-rank-1|term-mpirun; prints mpirun's exit status
    local rc=0 cmd=(render ../ph.store --tf "../$tf" --lod 0 --frames 100000 -o k.png --stats k.json)
    rm -rf killed && mkdir killed
    (cd killed && RC0="$work/$1.rc0" exec mpirun --oversubscribe -np 1 ../rank0.sh "$bin" "${cmd[@]}" \
        : -np 1 "$bin" "${cmd[@]}" 2>"../$1.err") &
    local job=$! rank1=""
    for _ in $(seq 100); do
        sleep 0.1
        for p in $(pgrep -f "$bin render ../ph.store" || true); do
            if tr '\0' '\n' <"/proc/$p/environ" 2>/dev/null | grep -qx OMPI_COMM_WORLD_RANK=1; then
                rank1=$p
            fi
        done
        [ -n "$rank1" ] && break
    done
    sleep 2 # mid-frame: the ranks are past MPI start, in their warm frames
    if [ "$2" = kill-rank-1 ] && [ -n "$rank1" ]; then kill -9 "$rank1"; else kill -TERM "$job"; fi
    wait "$job" || rc=$?
    echo "$rc"
}
rc=$(ended killed kill-rank-1)
rc0=$(cat killed.rc0 2>/dev/null || echo none)
lines=$(grep -c '^pofvol:' killed.err || true)
if [ "$rc" = 137 ] && [ "$rc0" = 2 ] && [ "$lines" = 1 ] && [ -z "$(ls -A killed)" ] &&
    grep -q '^pofvol: rank 1: its process (pid [0-9]* on .*) ended before the job finished' killed.err; then
    ok
else
    fail "killed rank: mpirun exit $rc, rank 0 exit $rc0, $lines lines, files: $(ls -A killed), $(cat killed.err)"
fi
rc=$(ended termed term-mpirun)
rc0=$(cat termed.rc0 2>/dev/null || echo none)
if [ "$rc" != 0 ] && [ "$rc0" = 143 ] && ! grep -q '^pofvol:' termed.err && [ -z "$(ls -A killed)" ]; then
    ok
else
    fail "job ended by the user: mpirun exit $rc, rank 0 exit $rc0, files: $(ls -A killed), $(cat termed.err)"
fi

# No rank but 0 wrote a file, and nothing was left behind: the folder holds what this script made.
extra=$(ls -A | grep -v -E '^(ph\.store.*|cthead\.json|one.*|m[124].*|m_orbit|again\.pfm|a|b|c|killed|.*\.err|.*\.rc0|rank0\.sh)$' || true)
if [ -z "$extra" ]; then ok; else fail "unexpected files: $extra"; fi

echo "mpi: $passed passed, $failed failed"
[ "$failed" = 0 ]
