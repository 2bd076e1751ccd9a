#!/usr/bin/env bash
# Instructions per particle-step of the native DEM discharge benchmark, counted by
# callgrind (repeatable on a shared machine, unlike wall time): the difference of two
# `silo-verify bench` runs of 100 and 300 steps at one thread (240 more timed steps, as each
# run also does steps/10 + 10 warm-up steps twice).
# Valgrind emulates AVX2 but not AVX-512: under it `native-dem` runs the AVX2 pair kernel
# (the scalar one on a CPU without AVX2); `native-dem-scalar` counts the scalar kernel.
# Usage: scripts/count-instructions.sh [case] [binary] [backend] [skin]
#        (defaults: silo-paper, target/release/silo-verify, native-dem, the case's skin;
#        a skin in d is passed to `bench --skin`)
set -euo pipefail
case="${1:-silo-paper}"
bin="${2:-target/release/silo-verify}"
backend="${3:-native-dem}"
skin=()
[ -n "${4:-}" ] && skin=(--skin "$4")
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
total() {
  valgrind --tool=callgrind --callgrind-out-file="$tmp/cg.out" "$bin" bench "$case" \
    --backends "$backend" --threads 1 --steps "$1" --quiet --out runs "${skin[@]}" 2>"$tmp/err" >"$tmp/out"
  grep Collected "$tmp/err" | awk '{print $4}'
}
particles=$("$bin" bench "$case" --threads 1 --steps 10 --quiet --out runs | grep -o '"particles":[0-9]*' | head -1 | cut -d: -f2)
a=$(total 100)
b=$(total 300)
echo "$case: $(( (b - a) / (240 * particles) )) instructions per particle-step ($particles particles, $bin, $backend${4:+, skin $4})"
