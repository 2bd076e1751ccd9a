#!/usr/bin/env bash
# System packages silo-verify needs on Debian (run as root, once per machine):
#   libhdf5-dev + pkg-config  -- HDF5 output (fields.h5) through the hdf5-metno crate;
#   liggghts + openmpi-bin    -- the LIGGGHTS 3.8 reference driver (reference::liggghts);
#   lammps                    -- the LAMMPS reference driver of the shear scene (backend::lammps:
#                                `lmp`, GRANULAR package);
#   openfoam                  -- the OpenFOAM v1912 reference driver (reference::openfoam):
#                                blockMesh, topoSet, createBaffles, setFields,
#                                twoPhaseEulerFoam on PATH (WM_PROJECT_DIR=/usr/share/openfoam
#                                is set by the driver).
set -euo pipefail
need=()
dpkg -s libhdf5-dev >/dev/null 2>&1 || need+=(libhdf5-dev)
command -v pkg-config >/dev/null 2>&1 || need+=(pkg-config)
command -v liggghts >/dev/null 2>&1 || need+=(liggghts)
command -v mpirun >/dev/null 2>&1 || need+=(openmpi-bin)
command -v lmp >/dev/null 2>&1 || need+=(lammps)
command -v twoPhaseEulerFoam >/dev/null 2>&1 || need+=(openfoam)
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y "${need[@]}"
fi
echo "system dependencies present: libhdf5-dev pkg-config liggghts openmpi-bin lammps openfoam"
