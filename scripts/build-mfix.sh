#!/usr/bin/env bash
# Builds MFIX 21.3's serial solver `mfixsolver` for silo-verify's `mfix` backend.
#   scripts/build-mfix.sh <mfix-21.3.2 source dir> [build dir, default <source>/build]
# The source is the user's own download (MFIX is not packaged for Debian: mfix.netl.doe.gov,
# or a copy of the 21.3.2 tree such as the GitHub mirror soufiane92/MFiX-21.3.2; only its
# top CMakeLists.txt and model/ are needed). Needs gfortran and cmake (installed with
# apt-get when missing and run as root). About 4 minutes on 2 cores. silo-verify never
# copies or ships MFIX; it runs the binary this builds.
set -euo pipefail
src=${1:?usage: scripts/build-mfix.sh <mfix source dir> [build dir]}
build=${2:-$src/build}
[ -f "$src/CMakeLists.txt" ] && [ -d "$src/model" ] || {
  echo "error: $src is not an MFIX source tree (no CMakeLists.txt and model/)" >&2; exit 2; }
need=()
command -v gfortran >/dev/null 2>&1 || need+=(gfortran)
command -v cmake >/dev/null 2>&1 || need+=(cmake)
if [ ${#need[@]} -gt 0 ]; then
  [ "$(id -u)" -eq 0 ] || { echo "error: missing ${need[*]}; install them (apt-get install ${need[*]})" >&2; exit 2; }
  apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y "${need[@]}"
fi
mkdir -p "$build"
cd "$build"
cmake "$src" -DCMAKE_Fortran_COMPILER=gfortran -DCMAKE_BUILD_TYPE=Release -DENABLE_POSTMFIX=OFF
make -j"$(nproc)"
echo "built $build/mfixsolver"
echo "use it: export SILO_VERIFY_MFIXSOLVER=$build/mfixsolver   (or put mfixsolver on PATH)"
