//! The reduced silo end to end through the same entry point as `silo-verify run`.
mod common;
use silo_verify::backend::native_dem::run_case;
use silo_verify::case::load_case;

#[test]
fn silo_quick_runs_and_writes_every_output() {
    let out = tempfile::tempdir().unwrap();
    let case = load_case("silo-quick").unwrap();
    let opts = common::test_options(out.path(), 2);
    let dir = run_case(&case, &opts).unwrap();
    for f in [
        "summary.json",
        "discharge.csv",
        "midplane_velocity.csv",
        "outlet_profile.csv",
        "fields.h5",
        "midplane.vti",
        "snapshots.pvd",
        "discharge.svg",
        "midplane_speed.svg",
        "snapshots/particles_0500.vtp",
        "walls.vtp",
        "figure3_0025.svg",
        "figure3_0500.svg",
        "figure3_0750.svg",
        "report.html",
    ] {
        assert!(dir.join(f).is_file(), "missing {f}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["backend"], "native-dem");
    let rate = s["discharge_rate"]["value"].as_f64().unwrap();
    let err = s["discharge_rate"]["stderr"].as_f64().unwrap();
    let bev = s["beverloo"]["value"].as_f64().unwrap();
    assert!(err > 0.0 && err < 0.1 * rate, "stderr {err} of rate {rate}");
    // Beverloo (a published correlation) within 25 %: D = 4 d is at the edge of its range.
    assert!(
        (rate - bev).abs() / bev < 0.25,
        "rate {rate} vs Beverloo {bev}"
    );
    let nu = s["solid_fraction_initial"].as_f64().unwrap();
    assert!((0.55..0.66).contains(&nu), "solid fraction {nu}");
    // discharged mass accounting: the CSV's last row is the summary's discharged fraction
    let csv = std::fs::read_to_string(dir.join("discharge.csv")).unwrap();
    let last: Vec<f64> = csv
        .lines()
        .last()
        .unwrap()
        .split(',')
        .map(|x| x.parse().unwrap())
        .collect();
    assert!((last[1] - s["discharged_fraction"].as_f64().unwrap()).abs() < 1e-12);
    assert!(last[1] >= 0.7, "stop_fraction 0.7 not reached: {}", last[1]);
    // Figure 7b's error bars: the bins over the orifice have a finite, positive batch-means
    // error of v_z, smaller than |v_z| there
    let prof = std::fs::read_to_string(dir.join("outlet_profile.csv")).unwrap();
    let head: Vec<&str> = prof.lines().next().unwrap().split(',').collect();
    let col = |name: &str| head.iter().position(|h| *h == name).unwrap();
    let (ix, ivz, ie) = (col("x_d"), col("vz"), col("vz_stderr"));
    let centre: Vec<(f64, f64)> = prof
        .lines()
        .skip(1)
        .map(|l| {
            l.split(',')
                .map(|x| x.parse::<f64>().unwrap())
                .collect::<Vec<_>>()
        })
        .filter(|r| (r[ix] - 5.0).abs() < 1.0)
        .map(|r| (r[ivz], r[ie]))
        .collect();
    assert!(!centre.is_empty());
    for (vz, e) in centre {
        assert!(e.is_finite() && e > 0.0 && e < vz.abs(), "v_z {vz} ± {e}");
    }
    common::check_fields_h5_with_h5py(&dir, &["sigma_zz", "sigma_zz_stderr", "k_star"]);
    common::check_vtk_files_with_vtk(&dir, &["velocity", "speed", "sigma_zz", "k_star"]);

    // The CI gate: native against the stored LIGGGHTS result passes ...
    let g = case.file.gate.clone().expect("silo-quick has a [gate]");
    let reference = silo_verify::report::load_reference(&g, &case.source).unwrap();
    let native = silo_verify::report::load_result(&dir).unwrap();
    let checks =
        silo_verify::report::gate_checks(&silo_verify::report::compare(&native, &reference), &g);
    assert!(
        checks.iter().all(|c| c.pass),
        "gate should pass: {checks:?}"
    );
    // ... and a deliberately perturbed result (rate +30 %, outlet profile x1.5) fails it.
    let mut perturbed = native.clone();
    perturbed.summary.discharge_rate.value *= 1.3;
    perturbed.profile.1.iter_mut().for_each(|v| *v *= 1.5);
    let checks =
        silo_verify::report::gate_checks(&silo_verify::report::compare(&perturbed, &reference), &g);
    assert!(
        checks.iter().all(|c| !c.pass),
        "perturbed result must fail every check: {checks:?}"
    );

    // Second run reuses the cached packing and gives the identical rate.
    let dir2 = run_case(&case, &opts).unwrap();
    let s2: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir2.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s2["fill"]["reused_from_cache"], true);
    assert_eq!(s2["discharge_rate"]["value"], s["discharge_rate"]["value"]);

    // A discharge from a given packing (`silo.packing`, here the cached CSV): no fill, the
    // identical rate, the file and its SHA-256 recorded as the packing's provenance.
    let cached = std::fs::read_dir(out.path().join("cache"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|x| x == "csv"))
        .expect("a cached packing");
    let import = out.path().join("imported.toml");
    std::fs::write(
        &import,
        format!(
            "base = \"silo-quick\"\nname = \"silo-quick-imported\"\n[silo]\npacking = {:?}\n",
            cached.display().to_string()
        ),
    )
    .unwrap();
    let imported = load_case(import.to_str().unwrap()).unwrap();
    let dir3 = run_case(&imported, &opts).unwrap();
    let s3: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir3.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s3["discharge_rate"]["value"], s["discharge_rate"]["value"]);
    assert_eq!(s3["fill"]["steps"], 0, "no fill ran");
    assert!(
        s3["fill"]["packing_file"]
            .as_str()
            .unwrap()
            .ends_with(".csv")
    );
    assert_eq!(s3["fill"]["packing_sha256"].as_str().unwrap().len(), 64);

    // The same packing as a LAMMPS/LIGGGHTS dump is read too; one particle short is an
    // error naming the key and the fix, before anything runs.
    let text = std::fs::read_to_string(&cached).unwrap();
    let rows: Vec<&str> = text.lines().skip(1).collect();
    let mut dump = format!(
        "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n{}\nITEM: BOX BOUNDS ff ff ff\n0 10\n0 10\n-1 40\nITEM: ATOMS id type x y z vx vy vz omegax omegay omegaz radius mass\n",
        rows.len() - 1
    );
    for r in &rows[1..] {
        let v: Vec<&str> = r.split(',').collect();
        dump += &format!("{} 1 {}\n", v[0], v[1..].join(" "));
    }
    std::fs::write(out.path().join("packing.dump"), dump).unwrap();
    std::fs::write(
        &import,
        "base = \"silo-quick\"\nname = \"silo-quick-dump\"\n[silo]\npacking = \"packing.dump\"\n",
    )
    .unwrap();
    let from_dump = load_case(import.to_str().unwrap()).unwrap();
    let e = format!("{:#}", run_case(&from_dump, &opts).unwrap_err());
    assert!(
        e.contains("silo.packing")
            && e.contains("1199 particles")
            && e.contains("set silo.particles = 1199"),
        "{e}"
    );
    // `bench` from the cached packing: the scalar kernel asked for by name, and the
    // default (the fastest this CPU has: AVX-512 where detected)
    let bench = |kernel| {
        silo_verify::bench::bench_discharge(
            &case,
            &opts,
            &[1],
            50,
            10,
            silo_verify::bench::BenchLayout::AS_IS,
            kernel,
        )
        .unwrap()
    };
    let scalar = bench(Some(silo_verify::dem::PairKernel::Scalar));
    assert_eq!(scalar[0].backend, "native-dem-scalar");
    assert_eq!(
        scalar[0].pair_kernel,
        Some(silo_verify::dem::PairKernel::Scalar)
    );
    assert!(scalar[0].particle_steps_per_second > 0.0);
    let default = bench(None);
    assert_eq!(default[0].backend, "native-dem");
    let law = silo_verify::dem::LinearSpringDashpot {
        kn: 1.0,
        kt: 1.0,
        gamma_n: 0.0,
        gamma_t: 0.0,
    };
    let silo = silo_verify::dem::Domain {
        lo: silo_verify::dem::V3::zeros(),
        hi: silo_verify::dem::V3::repeat(1.0),
        periodic: [false; 3],
        lees_edwards: None,
    };
    assert_eq!(
        default[0].pair_kernel,
        Some(silo_verify::dem::PairKernel::fastest(&law, &silo))
    );
}

#[test]
fn a_run_that_fails_leaves_no_complete_looking_result() {
    let out = tempfile::tempdir().unwrap();
    let dir = out.path().join("c");
    std::fs::create_dir_all(&dir).unwrap();
    // stops after 8 % of the mass: too little for the rate window, so the run must fail
    std::fs::write(
        dir.join("short.toml"),
        "base = \"silo-quick\"\n[silo.discharge]\nstop_fraction = 0.08\n",
    )
    .unwrap();
    let case = load_case(dir.join("short.toml").to_str().unwrap()).unwrap();
    let opts = common::test_options(out.path(), 2);
    let e = run_case(&case, &opts).expect_err("must fail").to_string();
    assert!(e.contains("discharged"), "{e}");
    assert!(!out.path().join("short/native-dem/summary.json").exists());
}
