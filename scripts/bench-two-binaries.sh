#!/usr/bin/env bash
# Interleaved rounds of `silo-verify bench silo-paper` for an old and a new binary: each
# round and skin, one bench of OLD (native-dem) and one of NEW (native-dem, lammps,
# liggghts), so that the new native code and the reference codes are timed in the same
# invocation and the old binary beside them. Prints one JSON line per bench; summarise with
# the medians of each row and of each round's native / fastest-reference ratio.
# Usage: scripts/bench-two-binaries.sh OLD_BINARY NEW_BINARY [ROUNDS] [OUT] [SKINS...]
#        (defaults: 4 rounds, OUT=runs, skins 0.3 0.05; OUT/.packings caches the packing)
set -euo pipefail
old="$1"
new="$2"
rounds="${3:-4}"
out="${4:-runs}"
shift $(( $# < 4 ? $# : 4 ))
skins=("$@")
[ ${#skins[@]} -gt 0 ] || skins=(0.3 0.05)
for r in $(seq "$rounds"); do
  for sk in "${skins[@]}"; do
    echo "old skin=$sk r=$r $("$old" bench silo-paper --backends native-dem --threads 1,2 --steps 2000 --out "$out" --quiet --skin "$sk" | tail -1)"
    echo "new skin=$sk r=$r $("$new" bench silo-paper --backends native-dem,lammps,liggghts --threads 1,2 --steps 2000 --out "$out" --quiet --skin "$sk" | tail -1)"
  done
done
