#![allow(dead_code)]
use silo_verify::dem::*;

pub fn config(dt: f64, gravity: V3, lo: V3, hi: V3) -> SystemConfig {
    SystemConfig {
        dt,
        gravity,
        skin: 0.3,
        contact_skin: 0.3,
        rotation: true,
        removal_z: None,
        tangential_cap: TangentialCap::default(),
        domain: Domain {
            lo,
            hi,
            periodic: [false; 3],
            lees_edwards: None,
        },
    }
}

pub fn linear(kn: f64, e: f64, meff: f64) -> LinearSpringDashpot {
    let g = if e < 1.0 {
        contact::gamma_n_for_restitution(kn, meff, e)
    } else {
        0.0
    };
    LinearSpringDashpot {
        kn,
        kt: 2.0 / 7.0 * kn,
        gamma_n: g,
        gamma_t: 0.0,
    }
}

pub fn one_particle(pos: V3, vel: V3) -> Particles {
    let mut p = Particles::default();
    p.push(0, pos, vel, V3::zeros(), 0.5, 1.0);
    p
}

pub fn plane(point: V3, normal: V3, friction: f64) -> Wall {
    Wall {
        shape: WallShape::Plane { point, normal },
        friction,
        model: 0,
    }
}

pub fn total_energy<M: ContactModel>(s: &System<M>) -> f64 {
    s.kinetic_energy() + s.gravitational_energy() + s.elastic_energy()
}

/// Run options for a test writing into `dir` (packing cache inside it, no progress bar).
pub fn test_options(dir: &std::path::Path, threads: usize) -> silo_verify::options::RunOptions {
    silo_verify::options::RunOptions {
        out: dir.to_path_buf(),
        threads,
        quiet: true,
        packing_cache: dir.join("cache"),
        command: "test".into(),
    }
}

/// Two particles (at heights `z`) for deck tests.
pub fn two_particles(z: [f64; 2]) -> silo_verify::analysis::ParticleFrame {
    silo_verify::analysis::ParticleFrame {
        id: vec![0, 1],
        pos: vec![V3::new(2.0, 2.0, z[0]), V3::new(5.0, 5.0, z[1])],
        vel: vec![V3::zeros(); 2],
        omega: vec![V3::zeros(); 2],
        radius: vec![0.5; 2],
        mass: vec![1.0; 2],
        time: 0.0,
        contacts: None,
    }
}

/// The silo deck settings of the deck snapshots (tests/snapshots/silo-quick.deck).
pub fn silo_deck_settings(ranks: usize) -> silo_verify::backend::liggghts::SiloDeckSettings {
    silo_verify::backend::liggghts::SiloDeckSettings {
        stop_mass: 360.0,
        max_time: 300.0,
        chunk_steps: 63610,
        thermo_every: 64,
        dump_every: 1590,
        slab_y: (4.0, 6.0),
        snapshot_every: 5000,
        stress_every: 0,
        ranks,
    }
}

/// Checks `fields.h5` with h5py (the HDF5 C library, as a user opens it): every dataset has
/// a string `unit`, the (nz, nx) midplane arrays match the x and z axes, and the root
/// attribute `discharge_rate` is the summary's. Without h5py the check is skipped with a
/// note, except under CI (`CI` set), where `.ci/run` installs it and its absence fails.
pub fn check_fields_h5_with_h5py(dir: &std::path::Path, stress_datasets: &[&str]) {
    const SCRIPT: &str = r#"
import json, sys, h5py, numpy as np
path, summary, want = sys.argv[1], sys.argv[2], sys.argv[3].split(",") if sys.argv[3] else []
s = json.load(open(summary))
with h5py.File(path, "r") as f:
    names = []
    f.visititems(lambda n, o: names.append(n) if isinstance(o, h5py.Dataset) else None)
    for n in names:
        u = f[n].attrs["unit"]
        assert isinstance(u, str) and u and ";" not in u, (n, u)
        assert np.all(np.isfinite(f[n][()]) | np.isnan(f[n][()])), n
    nz, nx = len(f["midplane/z"]), len(f["midplane/x"])
    assert f["midplane/speed"].shape == (nz, nx), f["midplane/speed"].shape
    for w in want:
        assert f["midplane_stress/" + w].shape == (nz, nx), w
    assert abs(f.attrs["discharge_rate"] - s["discharge_rate"]["value"]) < 1e-9 * abs(f.attrs["discharge_rate"])
    assert f.attrs["case"] == s["case"], f.attrs["case"]
    assert "[" in f.attrs["case_toml"]
    print("h5py read", len(names), "datasets")
"#;
    let args = [
        dir.join("fields.h5").display().to_string(),
        dir.join("summary.json").display().to_string(),
        stress_datasets.join(","),
    ];
    run_python_check("h5py", "python3-h5py", SCRIPT, &args, "h5py read", dir);
}

/// Runs a Python check `script` with `args` in the first Python that imports `module`:
/// it must exit 0 and print `marker`. Without the module it is skipped with a note, except
/// under CI (`CI` set), where `scripts/install-deps.sh` installs `package` and its absence
/// fails.
pub fn run_python_check(
    module: &str,
    package: &str,
    script: &str,
    args: &[String],
    marker: &str,
    dir: &std::path::Path,
) {
    let Some(python) = python_with(module) else {
        assert!(
            std::env::var_os("CI").is_none(),
            "CI must have {package}: scripts/install-deps.sh installs it"
        );
        eprintln!(
            "note: {package} not installed, {} not read back with it",
            dir.display()
        );
        return;
    };
    let out = std::process::Command::new(python)
        .arg("-c")
        .arg(script)
        .args(args)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success() && stdout.contains(marker),
        "{module} check of {}: {stdout}{}",
        dir.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    eprint!("{stdout}");
}

/// The first Python (`python3` on PATH, then Debian's `/usr/bin/python3`, where
/// `scripts/install-deps.sh` puts python3-h5py and python3-vtk9) that imports `module`.
pub fn python_with(module: &str) -> Option<&'static str> {
    ["python3", "/usr/bin/python3"].into_iter().find(|py| {
        std::process::Command::new(py)
            .args(["-c", &format!("import {module}")])
            .output()
            .map(|o| o.status.success())
            .unwrap_or(false)
    })
}

/// Reads the result's VTK files with VTK's own XML readers (python3-vtk9): `midplane.vti`
/// has its cell arrays (`want_cell_arrays`) with one value per bin, NaN only where the bin
/// is empty (solid fraction 0); every `snapshots/*.vtp` gives its `TIME` field data equal
/// to the summary's snapshot time, and `walls.vtp`, when present, has polygons. Skipped
/// with a note without python3-vtk9, except under CI.
pub fn check_vtk_files_with_vtk(dir: &std::path::Path, want_cell_arrays: &[&str]) {
    const SCRIPT: &str = r#"
import json, math, os, sys, vtk
from vtk.util.numpy_support import vtk_to_numpy
d, want = sys.argv[1], sys.argv[2].split(",")
s = json.load(open(os.path.join(d, "summary.json")))
r = vtk.vtkXMLImageDataReader(); r.SetFileName(os.path.join(d, "midplane.vti")); r.Update()
img = r.GetOutput(); cd = img.GetCellData()
assert img.GetNumberOfCells() > 0, "no cells"
nu = vtk_to_numpy(cd.GetArray("solid_fraction"))
for w in want:
    a = cd.GetArray(w); assert a is not None, w
    v = vtk_to_numpy(a).reshape(img.GetNumberOfCells(), -1)
    assert len(v) == img.GetNumberOfCells(), w
    bad = [i for i in range(len(v)) if any(math.isnan(x) for x in v[i]) and nu[i] > 0.05]
    assert w.endswith("stderr") or w == "k_star" or not bad, (w, bad[:5])
n = 0
for snap in s.get("snapshots", []):
    p = vtk.vtkXMLPolyDataReader(); p.SetFileName(os.path.join(d, snap["file"])); p.Update()
    out = p.GetOutput(); t = out.GetFieldData().GetArray("TIME")
    assert t is not None, snap["file"]
    assert abs(t.GetValue(0) - snap["time"]) <= 1e-12 * max(1, abs(snap["time"])), (t.GetValue(0), snap)
    assert out.GetNumberOfPoints() > 0 and out.GetPointData().GetArray("velocity") is not None
    n += 1
if os.path.exists(os.path.join(d, "walls.vtp")):
    p = vtk.vtkXMLPolyDataReader(); p.SetFileName(os.path.join(d, "walls.vtp")); p.Update()
    assert p.GetOutput().GetNumberOfPolys() > 4
if os.path.exists(os.path.join(d, "fields3d.vtr")):
    r = vtk.vtkXMLRectilinearGridReader(); r.SetFileName(os.path.join(d, "fields3d.vtr")); r.Update()
    g = r.GetOutput(); dims = g.GetDimensions()
    assert g.GetNumberOfCells() == (dims[0] - 1) * (dims[1] - 1) * (dims[2] - 1) > 0, dims
    nu3 = vtk_to_numpy(g.GetCellData().GetArray("solid_fraction"))
    assert len(nu3) == g.GetNumberOfCells() and 0.0 <= nu3.min() and nu3.max() < 0.7, (nu3.min(), nu3.max())
    assert g.GetCellData().GetArray("velocity").GetNumberOfComponents() == 3
    assert g.GetFieldData().GetArray("TIME").GetValue(0) > 0
    print("vtk read fields3d.vtr with", g.GetNumberOfCells(), "cells")
print("vtk read midplane.vti and", n, "snapshots")
"#;
    let args = [dir.display().to_string(), want_cell_arrays.join(",")];
    run_python_check("vtk", "python3-vtk9", SCRIPT, &args, "vtk read", dir);
}

/// The vector pair kernels this CPU has for the appendix's laws (one it lacks is named on
/// stderr); on x86-64 with AVX2 (the CI machines) AVX2 must be among them, so that a test
/// comparing them with the scalar kernel cannot pass by comparing nothing.
pub fn vector_kernels_here() -> Vec<PairKernel> {
    let probe = LinearSpringDashpot {
        kn: 1.0,
        kt: 1.0,
        gamma_n: 0.0,
        gamma_t: 0.0,
    };
    let domain = Domain {
        lo: V3::zeros(),
        hi: V3::repeat(10.0),
        periodic: [false; 3],
        lees_edwards: None,
    };
    let kernels: Vec<PairKernel> = [PairKernel::Avx2, PairKernel::Avx512]
        .into_iter()
        .filter(|k| {
            let here = k.available(&probe, &domain);
            if !here {
                eprintln!("this CPU has no {k:?}: that kernel is not compared here");
            }
            here
        })
        .collect();
    #[cfg(target_arch = "x86_64")]
    if std::arch::is_x86_feature_detected!("avx2") {
        assert!(kernels.contains(&PairKernel::Avx2));
    }
    kernels
}

/// A rayon pool of `threads` threads.
pub fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap()
}
