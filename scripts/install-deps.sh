#!/usr/bin/env bash
# System packages silo-verify needs on Debian (run as root, once per machine):
# (None of them is needed to build and run silo-verify itself: fields.h5 is written by the
# pure-Rust hdf5-pure crate. They are the reference codes and the test tools.)
#   liggghts + openmpi-bin    -- the LIGGGHTS 3.8 reference driver (reference::liggghts);
#   lammps                    -- the LAMMPS reference driver of the shear scene (backend::lammps:
#                                `lmp`, GRANULAR package);
#   openfoam                  -- the OpenFOAM v1912 reference driver (reference::openfoam):
#                                blockMesh, topoSet, createBaffles, setFields,
#                                twoPhaseEulerFoam on PATH (WM_PROJECT_DIR=/usr/share/openfoam
#                                is set by the driver);
#   chromium                  -- the headless-browser test of the report pages (tests/report_pages.rs);
#   python3-h5py              -- reads fields.h5 back with the HDF5 C library in the tests;
#   python3-vtk9              -- reads midplane.vti back with VTK's own reader in the tests.
set -euo pipefail
need=()
command -v liggghts >/dev/null 2>&1 || need+=(liggghts)
command -v mpirun >/dev/null 2>&1 || need+=(openmpi-bin)
command -v lmp >/dev/null 2>&1 || need+=(lammps)
command -v twoPhaseEulerFoam >/dev/null 2>&1 || need+=(openfoam)
command -v chromium >/dev/null 2>&1 || need+=(chromium)
python3 -c "import h5py" >/dev/null 2>&1 || need+=(python3-h5py)
python3 -c "import vtk" >/dev/null 2>&1 || need+=(python3-vtk9)
if [ ${#need[@]} -gt 0 ]; then
  SUDO=""
  [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y "${need[@]}"
fi
echo "system dependencies present: liggghts openmpi-bin lammps openfoam chromium python3-h5py python3-vtk9"
