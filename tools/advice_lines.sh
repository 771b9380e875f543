#!/usr/bin/env bash
# The user-visible lines of the errors and warnings that advise a setting or a command
# (give --dims, run `pofvol pof …`, --apron 2, …), from two binaries on the same inputs:
# prints each case's stderr lines side by side where they differ and exits 1 if any does.
# For a change that words advice through the library's settings and tasks, which must leave
# every line as it was.
#
#   tools/advice_lines.sh BEFORE_BINARY AFTER_BINARY
set -uo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
tf=$here/tf/phantom.json
w=$(mktemp -d)
trap 'rm -rf "$w"' EXIT
# Both named `pofvol`, as the lines quote the program's name.
mkdir "$w/before" "$w/after"
cp "$1" "$w/before/pofvol"
cp "$2" "$w/after/pofvol"
before=$w/before/pofvol
after=$w/after/pofvol

# Inputs, made once with AFTER (the store format is shared).
"$after" synth -o "$w/a1.store" --dims 48 48 64 --levels auto --apron 1 >/dev/null
"$after" synth -o "$w/a2.store" --dims 48 48 64 --levels auto --apron 2 >/dev/null
"$after" synth -o "$w/other.store" --dims 40 48 64 --levels auto >/dev/null
"$after" pof "$w/a2.store" --tf "$tf" --views 6x6 >/dev/null 2>&1
"$after" pof "$w/other.store" --tf "$tf" --views 6x6 >/dev/null 2>&1
"$after" synth -o "$w/coarse.store" --dims 48 48 64 --levels auto >/dev/null
"$after" pof "$w/coarse.store" --tf "$tf" --views 6x6 --min-level 1 >/dev/null 2>&1
cp -r "$w/a2.store" "$w/stale.store"
for f in "$w"/other.store.pof*; do cp -r "$f" "$w/stale.store${f#"$w/other.store"}"; done
cp -r "$w/a2.store" "$w/noclass.store"
for f in "$w"/a2.store.pof*; do cp -r "$f" "$w/noclass.store${f#"$w/a2.store"}"; done
rm -f "$w"/noclass.store.pof*.classes
cp -r "$w/a2.store" "$w/cut.store"
for f in "$w"/a2.store.pof*; do cp -r "$f" "$w/cut.store${f#"$w/a2.store"}"; done
for f in "$w"/cut.store.pof*.classes; do truncate -s 100 "$f"; done
head -c 4096 /dev/zero >"$w/noname.raw"
python3 -c "import struct,sys; sys.stdout.buffer.write(struct.pack('<8f',1,2,float('nan'),4,5,6,7,8))" >"$w/nan.raw"
cat >"$w/high.json --size 32x32" <<'J'
{ "bases": [ { "name": "high", "opacity": [[60000, 0.0], [61000, 0.5]],
  "color": [[60000, 1, 1, 1], [61000, 1, 1, 1]] } ], "weights": [1.0] }
J

r="render -o $w/out.png"
cases=(
    "convert $w/noname.raw -o $w/x.store"
    "convert $w/noname.raw --dims 16 16 16 -o $w/x.store"
    "convert $w/nan.raw --dims 2 2 2 --dtype f32 -o $w/x.store"
    "$r $w/a2.store --tf $tf --size 32x32 --fov 30 --zoom 50"
    "$r $w/a2.store --tf $tf --supersample 8 --size 4096x4096"
    "$r $w/a2.store --tf $tf --size 32x32 --lod 1 --cull pof --pof-combine sets"
    "$r $w/coarse.store --tf $tf --size 32x32 --lod 0 --cull pof"
    "$r $w/a2.store --tf $tf --view anterior --size 32x32"
    "$r $w/a1.store --tf $tf --cull pof --size 32x32"
    "$r $w/a1.store --tf $tf --shade --size 32x32"
    "$r $w/a2.store --tf $w/high.json --size 32x32"
    "$r $w/stale.store --tf $tf --cull pof --size 32x32"
    "$r $w/noclass.store --tf $tf --lod 1 --size 32x32"
    "$r $w/cut.store --tf $tf --lod 1 --size 32x32"
    "$r $w/a2.store --tf $tf --lod 9 --size 32x32"
)
fail=0
for c in "${cases[@]}"; do
    # shellcheck disable=SC2086
    b=$("$before" $c 2>&1 >/dev/null; echo "status $?")
    rm -f "$w/out.png"
    # shellcheck disable=SC2086
    a=$("$after" $c 2>&1 >/dev/null; echo "status $?")
    rm -f "$w/out.png"
    if [ "$b" = "$a" ]; then
        echo "same: pofvol ${c//$w\//}"
        echo "$a" | sed "s|$w/||g; s/^/    /"
    else
        fail=1
        echo "DIFFERS: pofvol ${c//$w\//}"
        echo "  before:"; echo "$b" | sed "s|$w/||g; s/^/    /"
        echo "  after:"; echo "$a" | sed "s|$w/||g; s/^/    /"
    fi
done
[ $fail = 0 ] && echo "advice_lines: ${#cases[@]} cases, every line as before"
exit $fail
