#!/usr/bin/env bash
# Instructions of the native two-fluid solver, counted by callgrind (repeatable on a shared
# machine, unlike wall time): the first 0.04 simulated seconds of the reduced silo
# (tfm-silo-quick's geometry) with each frictional model. The paper cases' models with
# tfm-silo-quick's reductions, written to a temporary directory; the run stops at
# run.max_time before the rate window is reached, so it ends with a fit error, which is
# expected here.
# Usage: scripts/count-tfm-instructions.sh [binary]   (default target/release/silo-verify)
set -euo pipefail
bin="$(realpath "${1:-target/release/silo-verify}")"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
for model in schaeffer ss css; do
  cat >"$tmp/count-$model.toml" <<CASE
base = "tfm-silo-$model"
description = "instruction count: tfm-silo-$model on tfm-silo-quick's geometry, first 0.04 s"
[geometry]
width = [10.0, 10.0]
height = 16.0
orifice = 4.0
below = 3.0
headspace = 2.0
[initial]
fill_height = 16.0
[run]
max_time = 0.04
stop_fraction = 0.45
rate_window = [0.1, 0.4]
CASE
  valgrind --tool=callgrind --callgrind-out-file="$tmp/cg.out" "$bin" run "$tmp/count-$model.toml" \
    --backend native-tfm --out "$tmp/runs" --quiet --force 2>"$tmp/err" >/dev/null || true
  echo "tfm-silo-$model (reduced, 0.04 s): $(grep Collected "$tmp/err" | awk '{print $4}') instructions ($bin)"
done
