#![allow(clippy::needless_range_loop)]
//! Two-fluid solver: operators under refinement, Haff cooling, a column at rest, mass
//! conservation over a discharge, the constitutive functions against hand-computed values
//! of the paper's equations, and bad input.

mod common;

use silo_verify::case::{AnyCase, load_any_case};
use silo_verify::tfm::closures::*;
use silo_verify::tfm::friction::*;
use silo_verify::tfm::grid::{FaceKind, Grid};
use silo_verify::tfm::linsolve::{Stencil, pcg};
use silo_verify::tfm::solver::*;
use std::f64::consts::PI;

fn box_grid(n: [usize; 3], h: [f64; 3], stretched: bool) -> Grid {
    let mut dz: Vec<f64> = vec![h[2]; n[2]];
    if stretched {
        // alternate layer heights (the silo's 1 d / 2 d layers are a milder case)
        for (k, d) in dz.iter_mut().enumerate() {
            if k < n[2] / 3 {
                *d *= 0.5;
            }
        }
    }
    let mut zf = vec![0.0];
    for d in &dz {
        zf.push(zf.last().unwrap() + d);
    }
    Grid {
        n,
        dx: h[0],
        dy: h[1],
        dz,
        zf,
        plate: None,
        orifice: vec![false; n[0] * n[1]],
        bottom: FaceKind::Wall,
        periodic: [false; 2],
    }
}

fn material() -> Material {
    Material {
        rho_s: 2900.0,
        d: 1e-3,
        e: 0.91,
        nu_max: 0.65,
        g0_cap_fraction: 0.999,
        transport: Default::default(),
        rdf: Default::default(),
    }
}

fn walls(specularity: f64, e_w: f64, delta_deg: f64) -> JohnsonJackson {
    JohnsonJackson {
        specularity,
        e_w,
        delta: delta_deg.to_radians(),
        nu_max: 0.65,
    }
}

/// Solves φ − ∇·(κ∇φ) = f on the unit cube with no-flux walls for the manufactured
/// φ = cos πx cos πy cos πz, κ = 1 + x/2; returns the max error at cell centres.
fn diffusion_error(n: usize, stretched: bool) -> f64 {
    let mut nz = n;
    let mut h = 1.0 / n as f64;
    if stretched {
        // n/3 layers of h/2 and the rest of h', all summing to 1
        nz = n;
        h = 1.0 / (n as f64 - (n / 3) as f64 * 0.5);
    }
    let g = box_grid([n, n, nz], [1.0 / n as f64, 1.0 / n as f64, h], stretched);
    let kappa_at = |x: f64| 1.0 + 0.5 * x;
    let phi = |x: f64, y: f64, z: f64| (PI * x).cos() * (PI * y).cos() * (PI * z).cos();
    let cells = g.cells();
    let mut kappa = vec![0.0; cells];
    let mut sys = Stencil::new(cells);
    let mut rhs = vec![0.0; cells];
    for c in 0..cells {
        let ijk = g.cell_ijk(c);
        let (x, y, z) = (
            g.centre(0, ijk[0]),
            g.centre(1, ijk[1]),
            g.centre(2, ijk[2]),
        );
        kappa[c] = kappa_at(x);
        let v = g.volume(ijk);
        // f = φ − ∇·(κ∇φ) = φ (1 + 3π² κ) + (1/2) π sin πx cos πy cos πz
        let f = phi(x, y, z) * (1.0 + 3.0 * PI * PI * kappa_at(x))
            + 0.5 * PI * (PI * x).sin() * (PI * y).cos() * (PI * z).cos();
        sys.diag[c] += v;
        rhs[c] = v * f;
    }
    add_cell_diffusion(&g, &kappa, &vec![true; cells], &mut sys);
    let mut sol = vec![0.0; cells];
    let s = pcg(&sys, &rhs, &mut sol, 1e-13, 0.0, 10000);
    assert!(s.converged);
    (0..cells)
        .map(|c| {
            let ijk = g.cell_ijk(c);
            (sol[c]
                - phi(
                    g.centre(0, ijk[0]),
                    g.centre(1, ijk[1]),
                    g.centre(2, ijk[2]),
                ))
            .abs()
        })
        .fold(0.0, f64::max)
}

#[test]
fn diffusion_operator_is_second_order_under_refinement() {
    for stretched in [false, true] {
        let e: Vec<f64> = [6, 12, 24]
            .iter()
            .map(|&n| diffusion_error(n, stretched))
            .collect();
        let orders: Vec<f64> = e.windows(2).map(|w| (w[0] / w[1]).log2()).collect();
        eprintln!("stretched={stretched}: errors {e:?}, observed orders {orders:?}");
        // uniform: 2; the abrupt 2:1 jump in layer height costs accuracy locally but the
        // max error must still fall at better than first order
        let need = if stretched { 1.5 } else { 1.9 };
        assert!(
            orders[1] > need,
            "observed order {} below {need}",
            orders[1]
        );
    }
}

#[test]
fn strain_rate_of_a_linear_velocity_field_is_exact() {
    let g = box_grid([4, 4, 4], [1e-3, 1e-3, 2e-3], false);
    let physics = Physics::native(
        material(),
        KineticOnly,
        ThetaModel::Pde,
        walls(0.0, 1.0, 0.0),
        [0.0; 3],
    );
    let mut s = Solver::new(
        g.clone(),
        physics,
        Numerics::default(),
        vec![0.5; g.cells()],
        1e-4,
    );
    // u = 3 x + 2 z, v = −y, w = x (per second)
    for a in 0..3 {
        for f in 0..g.faces(a) {
            let ijk = g.face_ijk(a, f);
            let pos = [0, 1, 2].map(|b| {
                if b == a {
                    g.face_pos(b, ijk[b])
                } else {
                    g.centre(b, ijk[b])
                }
            });
            s.state.vel[a][f] = match a {
                0 => 3.0 * pos[0] + 2.0 * pos[2],
                1 => -pos[1],
                _ => pos[0],
            };
        }
    }
    s.update_fields();
    let c = g.cell([1, 2, 1]);
    let d = s.fields.strain[c];
    let expect = [3.0, 0.0, 1.5, 0.0, -1.0, 0.0, 1.5, 0.0, 0.0];
    for k in 0..9 {
        assert!(
            (d[k] - expect[k]).abs() < 1e-9,
            "D[{k}] = {} != {}",
            d[k],
            expect[k]
        );
    }
}

#[test]
fn homogeneous_cooling_follows_haffs_law_within_one_percent() {
    let g = box_grid([3, 3, 3], [1e-3, 1e-3, 1e-3], false);
    let m = material();
    let physics = Physics::native(
        m,
        KineticOnly,
        ThetaModel::Pde,
        // adiabatic walls: no specular slip production, elastic wall collisions
        walls(0.0, 1.0, 0.0),
        [0.0; 3],
    );
    let numerics = Numerics {
        cooling_fraction: Some(0.002),
        dt_max: 1.0,
        ..Numerics::default()
    };
    let (nu, th0) = (0.3, 1e-3);
    let mut s = Solver::new(g.clone(), physics, numerics, vec![nu; g.cells()], th0);
    let k = kinetic(&m, nu, th0).dissipation_coeff;
    let tau = 3.0 * m.rho_s * nu / (k * th0.sqrt());
    let mut checked = 0;
    for target in [0.5, 1.0, 2.0, 4.0] {
        while s.state.time < target * tau {
            s.step().unwrap();
        }
        let exact = haff_temperature(&m, nu, th0, s.state.time);
        for c in 0..g.cells() {
            let rel = (s.state.theta[c] - exact) / exact;
            assert!(
                rel.abs() < 0.01,
                "t/τ = {target}: Θ = {} vs Haff {exact} ({rel:+.4})",
                s.state.theta[c]
            );
        }
        checked += 1;
        eprintln!(
            "t/τ = {:.2}: Θ/Θ0 = {:.5}, Haff {:.5}",
            s.state.time / tau,
            s.state.theta[0] / th0,
            exact / th0
        );
    }
    assert_eq!(checked, 4);
    // nothing moved
    assert!(s.state.vel.iter().flatten().all(|v| v.abs() < 1e-12));
}

#[test]
fn column_at_rest_carries_its_weight() {
    // with the viscous cross terms from the step's old velocities and from each outer
    // iteration's (`numerics.cross_terms`)
    for form in [CrossTerms::StepStart, CrossTerms::OuterIterate] {
        eprintln!("cross terms {form:?}");
        column_at_rest_with(form);
    }
}

fn column_at_rest_with(form: CrossTerms) {
    // 4 x 4 d column, 20 d of material at ν = 0.655 (just above ν_max, where Schaeffer's
    // pressure holds it; from 0.60 the model keeps compacting as Θ decays), frictionless
    // walls
    let d = 1e-3;
    let g = box_grid([4, 4, 12], [d, d, 2.0 * d], false);
    let m = material();
    let phi = 26.56f64.to_radians();
    let physics = Physics::native(
        m,
        Schaeffer {
            phi,
            prefactor: 1e24,
            nu_max: 0.65,
        },
        ThetaModel::Pde,
        walls(0.0, 0.91, 0.0),
        [0.0, 0.0, -9.81],
    );
    let mut nu = vec![0.0; g.cells()];
    for c in 0..g.cells() {
        if g.cell_ijk(c)[2] < 10 {
            nu[c] = 0.655;
        }
    }
    let numerics = Numerics {
        cross_terms: form,
        ..Numerics::default()
    };
    let mut s = Solver::new(g.clone(), physics, numerics, nu, 0.01 * d * 9.81);
    let m0 = s.mass_inside();
    while s.state.time < 0.3 {
        s.step().unwrap();
    }
    // the bulk is at rest (faces between two cells of ν > 0.3; a face on the free surface
    // whose donor cell is empty carries no mass)
    let mut wmax = 0.0f64;
    for f in 0..g.faces(2) {
        let ijk = g.face_ijk(2, f);
        if ijk[2] == 0 || ijk[2] == g.n[2] {
            continue;
        }
        let (lo, hi) = (g.cell([ijk[0], ijk[1], ijk[2] - 1]), g.cell(ijk));
        if s.state.nu[lo] > 0.3 && s.state.nu[hi] > 0.3 {
            wmax = wmax.max(s.state.vel[2][f].abs());
        }
    }
    assert!(wmax < 1e-4, "still moving: max |w| = {wmax:.3e} m/s");
    // hydrostatic balance between neighbouring layers: (P_k − P_k+1) = ρ g ν_face Δz
    let column = |k: usize| g.cell([1, 2, k]);
    let mut checked = 0;
    for k in 0..9 {
        let (c0, c1) = (column(k), column(k + 1));
        let dp = s.fields.pressure[c0] - s.fields.pressure[c1];
        let weight =
            m.rho_s * 9.81 * 0.5 * (s.state.nu[c0] + s.state.nu[c1]) * g.centre_distance(2, k + 1);
        // layers carried by the frictional pressure (ν > ν_max); the top layer below ν_max
        // is held by the kinetic pressure, which lags Θ's decay by a step
        if s.state.nu[c0] > 0.65 && s.state.nu[c1] > 0.65 {
            let rel = (dp - weight) / weight;
            assert!(
                rel.abs() < 0.01,
                "layer {k}: ΔP = {dp:.3} Pa, weight {weight:.3} Pa ({rel:+.4})"
            );
            checked += 1;
        }
    }
    assert!(checked >= 8, "only {checked} layers were checked");
    // total: the pressure of the bottom layer carries the material above its centre
    let bottom = s.fields.pressure[column(0)];
    let above: f64 = (0..g.n[2])
        .map(|k| s.state.nu[column(k)] * g.dz[k])
        .sum::<f64>()
        - 0.5 * s.state.nu[column(0)] * g.dz[0];
    let rel = (bottom - m.rho_s * 9.81 * above) / (m.rho_s * 9.81 * above);
    assert!(
        rel.abs() < 0.01,
        "bottom pressure {bottom:.2} Pa vs weight {:.2} Pa",
        m.rho_s * 9.81 * above
    );
    assert!(((s.mass_inside() - m0) / m0).abs() < 1e-12);
    eprintln!(
        "column: max |w| {wmax:.2e} m/s, bottom P {bottom:.2} Pa, max ν {:.5}",
        s.state.nu.iter().fold(0.0f64, |a, &b| a.max(b))
    );
}

#[test]
fn mass_is_conserved_to_round_off_over_a_discharge() {
    let AnyCase::Tfm(case) = load_any_case("tfm-silo-quick").unwrap() else {
        panic!("tfm-silo-quick is a TFM case");
    };
    let Friction::Schaeffer(model) = case.physics.friction else {
        panic!("tfm-silo-quick runs Schaeffer");
    };
    let mut s = silo_verify::backend::native_tfm::solver_for(&case, model);
    let m0 = s.mass_inside();
    while s.state.time < 0.15 {
        s.step().unwrap();
        assert!(s.state.nu.iter().all(|&v| v >= 0.0));
    }
    let err = (s.mass_inside() + s.state.mass_out - m0) / m0;
    eprintln!(
        "after {} steps: {:.3} of the mass crossed the orifice, {:.3} left the domain, balance {err:.2e}",
        s.stats.steps,
        s.state.mass_through_orifice / m0,
        s.state.mass_out / m0
    );
    assert!(
        s.state.mass_out / m0 > 0.05,
        "the silo should be discharging"
    );
    assert!(err.abs() < 1e-12, "mass balance error {err:e}");
}

#[test]
fn constitutive_models_match_hand_computed_values() {
    let m = material();
    let phi = 26.56f64.to_radians();
    // radial distribution and pressure, Lun et al. (paper: P_s = ρ ν Θ (1 + 2(1+e) ν g0))
    let (nu, th) = (0.5, 2e-3);
    let g0 = 1.0 / (1.0 - (0.5f64 / 0.65).powf(1.0 / 3.0));
    let k = kinetic(&m, nu, th);
    assert!((k.g0 - g0).abs() < 1e-12 * g0);
    let ps = 2900.0 * 0.5 * 2e-3 * (1.0 + 2.0 * 1.91 * 0.5 * g0);
    assert!((k.pressure - ps).abs() < 1e-9 * ps);
    // J_s = 12 (1 − e²) ρ ν² g0 Θ^{3/2} / (d √π)
    let j = 12.0 * (1.0 - 0.91f64 * 0.91) * 2900.0 * 0.25 * g0 * th.powf(1.5) / (1e-3 * PI.sqrt());
    assert!((k.dissipation_coeff * th.powf(1.5) - j).abs() < 1e-9 * j);
    // Schaeffer, eqs 12-13: ν = 0.66 → P = 1e24 × 0.01^10 = 1e4 Pa; S:S = 8 → √I2D = 2
    let rate = StrainRate {
        divergence: 0.0,
        ss: 8.0,
    };
    let s = Schaeffer {
        phi,
        prefactor: 1e24,
        nu_max: 0.65,
    }
    .stress(0.66, rate, 1e9);
    assert!((s.pressure - 1e4).abs() < 1e-6);
    assert!((s.viscosity - 1e4 * phi.sin() / 4.0).abs() < 1e-9);
    assert_eq!(
        Schaeffer {
            phi,
            prefactor: 1e24,
            nu_max: 0.65
        }
        .stress(0.64, rate, 1e9)
        .pressure,
        0.0
    );
    // S&S, eq 14: ν = 0.6 → P_c = 0.05 × 0.1² / 0.05⁵ = 1600 Pa; at ∇·v = 0, P_f = P_c and
    // eq 16 gives μ_f = sin φ P_f / (√2 ζ), ζ = √(S:S + Θ/d²)
    let ss = SrivastavaSundaresan {
        phi,
        fr: 0.05,
        r: 2.0,
        s: 5.0,
        nu_min: 0.5,
        nu_max: 0.65,
        prefactor: 1e24,
        n_compaction: 1.03,
        d: 1e-3,
    };
    assert!((ss.critical_pressure(0.6) - 1600.0).abs() < 1e-6);
    let st = ss.stress(0.6, 1e-6, rate, 1e9);
    let zeta = (8.0f64 + 1e-6 / 1e-6).sqrt();
    assert!((st.pressure - 1600.0).abs() < 1e-6);
    assert!((st.viscosity - phi.sin() * 1600.0 / (2f64.sqrt() * zeta)).abs() < 1e-9);
    // compaction (∇·v < 0, n = 1.03) raises P_f above P_c: (1 + 1/(1.03 √2 sin φ ζ))^0.03
    let comp = ss.stress(
        0.6,
        1e-6,
        StrainRate {
            divergence: -1.0,
            ss: 8.0,
        },
        1e9,
    );
    let expect = 1600.0 * (1.0 + 1.0 / (1.03 * 2f64.sqrt() * phi.sin() * zeta)).powf(0.03);
    assert!((comp.pressure - expect).abs() < 1e-9 * expect);
    // CSS, eqs 18-25 with Table 2 (k_n = 2978 N/m, ρ = 2900, d = 1 mm)
    let css = Css {
        nu_c: 0.587,
        kn: 2978.0,
        rho_s: 2900.0,
        d: 1e-3,
    };
    let (p, tau) = css.pressure_and_shear(0.597, 0.0);
    assert!((p - 0.676 * 2978.0 / 1e-3 * 0.01).abs() < 1e-6);
    assert!((tau - 0.260 * 2978.0 / 1e-3 * 0.01).abs() < 1e-6);
    let gd = 50.0;
    let (p, tau) = css.pressure_and_shear(0.55, gd);
    let p_int = 0.15 * 2978.0 * (2900.0f64 / 2978.0).powf(1.0 / 3.0) * gd.powf(2.0 / 3.0);
    let p_inert = 0.0185 * 1e-6 * 2900.0 * gd * gd / (0.037f64 * 0.037);
    assert!((p - 1.0 / (1.0 / p_int + 1.0 / p_inert)).abs() < 1e-9 * p);
    let t_int =
        0.0854 * 2978.0 / 1e-3 * (2900.0 * 1e-9 / 2978.0f64).powf(5.0 / 14.0) * gd.powf(5.0 / 7.0);
    let t_inert = 0.0217 * 1e-6 * 2900.0 * gd * gd / 0.037f64.powf(1.8);
    assert!((tau - 1.0 / (1.0 / t_int + 1.0 / t_inert)).abs() < 1e-9 * tau);
    // Johnson-Jackson eq 10 slip coefficient
    let jj = walls(0.25, 0.91, 12.3);
    let c = jj.slip_coefficient(2900.0, 0.5, g0, th);
    assert!(
        (c - PI * 3f64.sqrt() / (6.0 * 0.65) * 0.25 * 2900.0 * 0.5 * g0 * th.sqrt()).abs()
            < 1e-9 * c
    );
}

fn case_error(text: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, text).unwrap();
    match load_any_case(p.to_str().unwrap()) {
        Ok(_) => panic!("accepted a bad case:\n{text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn bad_tfm_input_names_the_key_and_the_fix() {
    let e = case_error(
        "base = \"tfm-silo-schaeffer\"\n[initial]\nsolid_fraction = 0.66\nfill_height = 36.0\ntheta = 0.01\n",
    );
    assert!(
        e.contains("initial.solid_fraction") && e.contains("nu_max") && e.contains("fix"),
        "{e}"
    );
    let e = case_error(
        "base = \"tfm-silo-schaeffer\"\n[model]\nfriction = \"css\"\ngranular_energy = \"none\"\n[css]\nkn = 2e5\n",
    );
    assert!(e.contains("css.nu_c") && e.contains("missing"), "{e}");
    let e = case_error(
        "base = \"tfm-silo-schaeffer\"\n[geometry]\nwidth = [18.0, 18.0]\nheight = 36.0\norifice = 1.0\nbelow = 5.0\ndx = 1.0\ndz = 2.0\ndz_below = 1.0\n",
    );
    assert!(
        e.contains("geometry.orifice") && e.contains("resolve"),
        "{e}"
    );
    let e = case_error(
        "base = \"tfm-silo-schaeffer\"\n[geometry]\nwidth = [18.0, 18.0]\nheight = 35.0\norifice = 6.0\nbelow = 5.0\ndx = 1.0\ndz = 2.0\ndz_below = 1.0\n",
    );
    assert!(
        e.contains("geometry.height") && e.contains("whole number"),
        "{e}"
    );
    let e = case_error(
        "base = \"tfm-silo-schaeffer\"\n[geometry]\nwidth = [18.0, 18.0]\nheight = 36.0\norifice = 6.0\nbelow = 0.0\ndx = 1.0\ndz = 2.0\ndz_below = 1.0\n",
    );
    assert!(e.contains("geometry.below") && e.contains("plate"), "{e}");
    // a retry count beyond any use is refused, not silently run
    let e = case_error("base = \"tfm-silo-schaeffer\"\n[numerics]\nouter_retry = 1000\n");
    assert!(
        e.contains("numerics.outer_retry") && e.contains("100"),
        "{e}"
    );
    let e = case_error("base = \"tfm-silo-schaeffer\"\n[numerics]\nrejection_ceiling = 0.0\n");
    assert!(e.contains("numerics.rejection_ceiling"), "{e}");
    let e = case_error("base = \"tfm-silo-schaeffer\"\n[numerics]\nceiling_relax = 0.5\n");
    assert!(e.contains("numerics.ceiling_relax"), "{e}");
    // a linear solve that never stops, or one that stops before it starts, is refused
    for key in [
        "pressure_tol",
        "momentum_tol",
        "first_outer_momentum_tol",
        "theta_tol",
    ] {
        for bad in ["0.0", "1.0", "nan"] {
            let e = case_error(&format!(
                "base = \"tfm-silo-schaeffer\"\n[numerics]\n{key} = {bad}\n"
            ));
            assert!(e.contains(&format!("numerics.{key}")), "{key} = {bad}: {e}");
        }
    }
}

#[test]
fn reduced_tfm_silo_writes_every_output_and_a_failed_fit_writes_none() {
    let AnyCase::Tfm(case) = load_any_case("tfm-silo-quick").unwrap() else {
        panic!("tfm-silo-quick is a TFM case");
    };
    let out = tempfile::tempdir().unwrap();
    let opts = common::test_options(out.path(), 1);
    let dir = silo_verify::backend::native_tfm::run_tfm_case(&case, &opts).unwrap();
    for f in [
        "summary.json",
        "discharge.csv",
        "discharge_rate.csv",
        "discharge_rate.svg",
        "outlet_profile.csv",
        "outlet_profile.svg",
        "midplane_velocity.csv",
        "midplane_stress.csv",
        "midplane.vti",
        "fields.h5",
        "fields3d.vtr",
        "case.toml",
    ] {
        assert!(dir.join(f).is_file(), "missing {f}");
    }
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(s["backend"], "native-tfm");
    let rate = s["discharge_rate_si"]["value"].as_f64().unwrap();
    let err = s["discharge_rate_si"]["stderr"].as_f64().unwrap();
    assert!(
        rate > 0.0 && err > 0.0 && err < 0.2 * rate,
        "{rate} ± {err}"
    );
    assert!(s["mass_balance"]["relative_error"].as_f64().unwrap().abs() < 1e-12);
    assert!(s["caps"].as_array().unwrap().len() >= 4);
    common::check_fields_h5_with_h5py(&dir, &["sigma_xz", "pressure", "shear_viscosity"]);
    common::check_vtk_files_with_vtk(&dir, &["velocity", "speed", "pressure"]);
    // the shared comparison reader accepts it like a particle backend's result
    let r = silo_verify::report::load_result(&dir).unwrap();
    assert!(!r.profile.0.is_empty() && r.discharge.0.len() > 10);
    // too short to fit a rate: an error naming the case, and no result directory
    let mut short = (*case).clone();
    short.file.run.max_time = 0.02;
    short.name = "tfm-short".into();
    let e = silo_verify::backend::native_tfm::run_tfm_case(&short, &opts).unwrap_err();
    assert!(format!("{e:#}").contains("discharged"), "{e:#}");
    assert!(!out.path().join("tfm-short").join("native-tfm").exists());
}

#[test]
fn a_failing_step_names_time_cell_and_quantity() {
    // a column whose volume fraction may not exceed 0.61 and whose step may not shrink:
    // the first compaction is rejected and the run stops with the reason
    let d = 1e-3;
    let g = box_grid([3, 3, 6], [d, d, 2.0 * d], false);
    let physics = Physics::native(
        material(),
        Schaeffer {
            phi: 0.46,
            prefactor: 1e24,
            nu_max: 0.65,
        },
        ThetaModel::Pde,
        walls(0.0, 0.91, 0.0),
        [0.0, 0.0, -9.81],
    );
    let numerics = Numerics {
        nu_reject: 0.61,
        dt_min: 1e-4,
        dt_initial: 5e-4,
        ..Numerics::default()
    };
    let mut s = Solver::new(g.clone(), physics, numerics, vec![0.6; g.cells()], 1e-5);
    let mut err = None;
    for _ in 0..2000 {
        if let Err(e) = s.step() {
            err = Some(e.to_string());
            break;
        }
    }
    let e = err.expect("the step limit should stop the run");
    assert!(
        e.contains("t = ") && e.contains("cell (i, j, k)") && e.contains("volume fraction"),
        "{e}"
    );
}

/// The initial fill holds exactly ν₀ × (silo cross-section) × fill height of solids, also
/// when the free surface lies inside a cell (`hard-tfm-surface`: 14.0002 d with 2 d cells,
/// the top cell filled to 1e-4 of its volume); filling cells by their centre instead would
/// miss a whole layer's worth.
#[test]
fn the_initial_fill_holds_the_volume_below_the_fill_height() {
    for name in ["tfm-silo-quick", "hard-tfm-surface"] {
        let AnyCase::Tfm(case) = load_any_case(name).unwrap() else {
            panic!("{name} is a two-fluid case");
        };
        let grid = case.geometry().grid();
        let nu = silo_verify::backend::native_tfm::initial_fill(&case, &grid);
        let solids: f64 = (0..grid.cells())
            .map(|c| nu[c] * grid.volume(grid.cell_ijk(c)))
            .sum();
        let ini = &case.file.initial;
        let g = &case.file.geometry;
        let d = case.d;
        let expected = ini.solid_fraction * g.width[0] * g.width[1] * ini.fill_height * d.powi(3);
        assert!(
            (solids / expected - 1.0).abs() < 1e-12,
            "{name}: {solids} against {expected}"
        );
    }
}

/// Carnahan & Starling's g0 (MFIX 21.3's `CARNAHAN_STARLING`, the `-cs` cases) against hand
/// values: (1 − ν/2)/(1 − ν)³ = 0.7/0.064 = 10.9375 at ν = 0.6 and 0.85/0.343 at ν = 0.3,
/// and the Lun-Savage default at 0.6: 1/(1 − (0.6/0.65)^{1/3}) = 37.98 (3.5× larger).
#[test]
fn radial_distributions_match_hand_values() {
    use silo_verify::tfm::closures::{RadialDistribution, radial_distribution};
    let mut m = material();
    m.rdf = RadialDistribution::CarnahanStarling;
    assert!((radial_distribution(&m, 0.6) - 10.9375).abs() < 1e-12);
    assert!((radial_distribution(&m, 0.3) - 0.85 / 0.343).abs() < 1e-12);
    m.rdf = RadialDistribution::LunSavage;
    let ls = 1.0 / (1.0 - (0.6f64 / 0.65).cbrt());
    assert!((radial_distribution(&m, 0.6) - ls).abs() < 1e-12);
    assert!((ls - 37.98).abs() < 0.005, "{ls}");
}

/// The analytic ∂P_s/∂ν the solids-pressure Newton iteration uses agrees with a
/// difference quotient of P_s itself, for both g0, from dilute to near the g0 cap
/// (a wrong factor in ν² g0′ moves it by far more than the 1e-6 allowed).
#[test]
fn kinetic_pressure_slope_matches_a_difference_quotient() {
    use silo_verify::tfm::closures::{
        RadialDistribution, kinetic_pressure, kinetic_pressure_and_slope,
    };
    let mut m = material();
    for rdf in [
        RadialDistribution::LunSavage,
        RadialDistribution::CarnahanStarling,
    ] {
        m.rdf = rdf;
        for nu in [0.01, 0.1, 0.3, 0.5, 0.6, 0.64] {
            let theta = 0.02;
            let h = 1e-6;
            let fd = (kinetic_pressure(&m, nu + h, theta) - kinetic_pressure(&m, nu - h, theta))
                / (2.0 * h);
            let k = kinetic_pressure_and_slope(&m, nu, theta).1;
            assert!(
                (k - fd).abs() < 1e-6 * fd.abs(),
                "{rdf:?} nu {nu}: {k} vs {fd}"
            );
        }
        // ν ≤ 0: the one-sided limit ρ Θ
        assert_eq!(kinetic_pressure_and_slope(&m, 0.0, 0.02).1, m.rho_s * 0.02);
    }
}

/// The pressure half of the combined evaluation is `kinetic_pressure` itself.
#[test]
fn kinetic_pressure_and_slope_returns_the_kinetic_pressure() {
    use silo_verify::tfm::closures::{kinetic_pressure, kinetic_pressure_and_slope};
    let m = material();
    for nu in [0.0, 0.05, 0.4, 0.62] {
        let (p, _) = kinetic_pressure_and_slope(&m, nu, 0.03);
        assert!((p - kinetic_pressure(&m, nu, 0.03)).abs() <= 1e-12 * p.abs().max(1e-300));
    }
}

/// A closed, gravity-free box at uniform ν = 0.4 whose left half is hotter than its right
/// half: after one step, the velocity on the faces between the halves.
fn hot_cold_interface_velocity(force: PressureForce) -> f64 {
    let g = box_grid([4, 1, 1], [1e-3, 1e-3, 1e-3], false);
    let physics = Physics {
        pressure_force: force,
        ..Physics::native(
            material(),
            KineticOnly,
            ThetaModel::Pde,
            walls(0.0, 1.0, 0.0),
            [0.0; 3],
        )
    };
    let numerics = Numerics {
        dt_max: 1e-5,
        ..Numerics::default()
    };
    let mut s = Solver::new(g.clone(), physics, numerics, vec![0.4; g.cells()], 1e-4);
    for i in 0..2 {
        s.state.theta[g.cell([i, 0, 0])] = 4e-4;
    }
    s.update_fields();
    s.step().unwrap();
    s.state.vel[0][g.face(0, [2, 0, 0])]
}

#[test]
fn openfoam_pressure_force_leaves_out_the_granular_temperature_gradient() {
    // −∇P_s with P_s = C(ν) Θ pushes the hot half into the cold one (+x); OpenFOAM's
    // pPrime ∇α form has no force at uniform ν (twoPhaseEulerFoam's phiP flux)
    let full = hot_cold_interface_velocity(PressureForce::Gradient);
    let foam = hot_cold_interface_velocity(PressureForce::OpenfoamAlphaGradient);
    // the impulse of the Θ step over one dt: C ΔΘ dt / (ρ ν h), at most (viscosity and the
    // pressure correction take some back)
    let m = material();
    let c = kinetic_pressure(&m, 0.4, 1.0);
    let bound = c * 3e-4 * 1e-5 / (m.rho_s * 0.4 * 1e-3);
    eprintln!(
        "interface velocity: gradient {full:.3e} m/s, OpenFOAM form {foam:.3e}, bound {bound:.3e}"
    );
    assert!(
        full > 0.1 * bound && full <= bound * 1.0001,
        "{full} vs {bound}"
    );
    assert!(foam.abs() < 1e-6 * full, "{foam}");
}

#[test]
fn openfoam_gidaspow_transport_matches_hand_computed_coefficients() {
    // ν = 0.5, g0 = 2, e = 0.9: 4/5 · 0.25 · 2 · 1.9/√π + √π · 2 · 1.9 · 0.25/15 + √π 0.5/6
    // + 10√π/(96 · 1.9 · 2)
    let sp = PI.sqrt();
    let f = 0.8 * 0.25 * 2.0 * 1.9 / sp
        + sp * 2.0 * 1.9 * 0.25 / 15.0
        + sp * 0.5 / 6.0
        + 10.0 * sp / (96.0 * 1.9 * 2.0);
    assert!((gidaspow_viscosity_coefficient(0.5, 2.0, 0.9) - f).abs() < 1e-14);
    let k = 2.0 * 0.25 * 2.0 * 1.9 / sp
        + 9.0 / 16.0 * sp * 2.0 * 1.9 * 0.25
        + 15.0 / 16.0 * sp * 0.5
        + 25.0 * sp / (64.0 * 1.9 * 2.0);
    assert!((gidaspow_conductivity_coefficient(0.5, 2.0, 0.9) - k).abs() < 1e-14);
    // the solver's kinetic() takes them with the case's g0, scaled by ρ d √Θ; pressure,
    // λ and dissipation stay the Lun forms (OpenFOAM's are the same)
    let lun = material();
    let foam = Material {
        transport: KineticTransport::OpenfoamGidaspow,
        ..lun
    };
    let (nu, th) = (0.55, 2e-4);
    let (a, b) = (kinetic(&lun, nu, th), kinetic(&foam, nu, th));
    let scale = foam.rho_s * foam.d * th.sqrt();
    assert!(
        (b.shear_viscosity - scale * gidaspow_viscosity_coefficient(nu, b.g0, foam.e)).abs()
            < 1e-12 * b.shear_viscosity
    );
    assert!(
        (b.conductivity - scale * gidaspow_conductivity_coefficient(nu, b.g0, foam.e)).abs()
            < 1e-12 * b.conductivity
    );
    assert_eq!(
        (a.pressure, a.lambda + 2.0 / 3.0 * a.shear_viscosity),
        (b.pressure, b.lambda + 2.0 / 3.0 * b.shear_viscosity)
    );
    assert_eq!(a.dissipation_coeff, b.dissipation_coeff);
    assert_ne!(a.shear_viscosity, b.shear_viscosity);
}

/// The state mirrored in x (x → W − x): cells and faces swap, u_x changes sign.
fn mirror_x(g: &Grid, st: &State) -> State {
    let n = g.n;
    let mut out = st.clone();
    for c in 0..g.cells() {
        let [i, j, k] = g.cell_ijk(c);
        let q = g.cell([n[0] - 1 - i, j, k]);
        out.nu[c] = st.nu[q];
        out.theta[c] = st.theta[q];
    }
    for a in 0..3 {
        for f in 0..g.faces(a) {
            let ijk = g.face_ijk(a, f);
            let mut q = ijk;
            q[0] = if a == 0 {
                n[0] - ijk[0]
            } else {
                n[0] - 1 - ijk[0]
            };
            let sign = if a == 0 { -1.0 } else { 1.0 };
            out.vel[a][f] = sign * st.vel[a][g.face(a, q)];
        }
    }
    out
}

#[test]
fn a_silo_step_is_mirror_equivariant() {
    // One step of the reduced silo (symmetric in x) from an asymmetric state S, and from
    // its mirror image M S: step(M S) must be M step(S) to round-off. It was not while the
    // upwind convection had the wrong sign for negative velocities (a defect of the size
    // of S's asymmetry, 1e-3 here, which grew a round-off asymmetry ×4 per step). With
    // the viscous cross terms from the step's old velocities and from each outer
    // iteration's (`numerics.cross_terms`).
    for form in [CrossTerms::StepStart, CrossTerms::OuterIterate] {
        eprintln!("cross terms {form:?}");
        mirror_equivariance_with(form);
    }
}

fn mirror_equivariance_with(form: CrossTerms) {
    let AnyCase::Tfm(mut case) = load_any_case("tfm-silo-quick").unwrap() else {
        panic!("tfm-silo-quick is a two-fluid case")
    };
    case.numerics.cross_terms = form;
    let Friction::Schaeffer(model) = case.physics.friction else {
        panic!("tfm-silo-quick uses Schaeffer")
    };
    let mut s = silo_verify::backend::native_tfm::solver_for(&case, model);
    for _ in 0..20 {
        s.step().unwrap();
    }
    let g = s.grid.clone();
    // an asymmetric state: a tilt in ν and a lateral drift, where there are solids
    for c in 0..g.cells() {
        let [i, _, k] = g.cell_ijk(c);
        if s.state.nu[c] > 0.1 {
            s.state.nu[c] *= 1.0 + 2e-3 * (i as f64 / g.n[0] as f64 - 0.5);
            s.state.theta[c] *= 1.0 + 0.05 * (k as f64 / g.n[2] as f64);
        }
    }
    for f in 0..g.faces(0) {
        s.state.vel[0][f] += 1e-3 * (f % 7) as f64 / 7.0;
    }
    s.update_fields();
    let st0 = s.state.clone();
    let mut m = silo_verify::backend::native_tfm::solver_for(&case, model);
    m.state = mirror_x(&g, &st0);
    m.dt = s.dt;
    m.update_fields();
    s.step().unwrap();
    m.step().unwrap();
    let ms = mirror_x(&g, &s.state);
    let m0 = mirror_x(&g, &st0);
    let asym = (0..3)
        .flat_map(|a| {
            st0.vel[a]
                .iter()
                .zip(&m0.vel[a])
                .map(|(x, y)| (x - y).abs())
        })
        .fold(0.0, f64::max);
    let dv = (0..3)
        .flat_map(|a| {
            ms.vel[a]
                .iter()
                .zip(&m.state.vel[a])
                .map(|(x, y)| (x - y).abs())
        })
        .fold(0.0, f64::max);
    let dn = ms
        .nu
        .iter()
        .zip(&m.state.nu)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    let dt = ms
        .theta
        .iter()
        .zip(&m.state.theta)
        .map(|(x, y)| (x - y).abs() / x.abs().max(1e-30))
        .fold(0.0, f64::max);
    eprintln!(
        "asymmetry of S {asym:.2e} m/s; |M step(S) − step(M S)|: velocity {dv:.2e} m/s, ν {dn:.2e}, Θ relative {dt:.2e}"
    );
    assert!(asym > 1e-4, "the test state must be asymmetric");
    assert!(
        dv < 1e-10 && dn < 1e-12 && dt < 1e-10,
        "velocity {dv:e}, ν {dn:e}, Θ {dt:e}"
    );
}

/// The paper S&S silo's case (with its Newton slope replaced by `slope`) and its model.
fn ss_silo(slope: NewtonSlope) -> (silo_verify::case::TfmCase, SrivastavaSundaresan) {
    let AnyCase::Tfm(mut case) = load_any_case("tfm-silo-ss").unwrap() else {
        panic!("tfm-silo-ss is a TFM case");
    };
    let Friction::SrivastavaSundaresan(model) = case.physics.friction else {
        panic!("tfm-silo-ss runs Srivastava-Sundaresan");
    };
    case.numerics.newton_slope = slope;
    (*case, model)
}

/// The S&S silo of `case` run from its fill to `until` seconds, its step counts printed.
fn run_ss_silo(
    case: &silo_verify::case::TfmCase,
    model: SrivastavaSundaresan,
    until: f64,
    label: &str,
) -> Solver<SrivastavaSundaresan> {
    let mut s = silo_verify::backend::native_tfm::solver_for(case, model);
    while s.state.time < until {
        s.step().unwrap();
    }
    let st = &s.stats;
    eprintln!(
        "{label}: t {:.5}, {} steps, {} rejected, {} retries, {} outer, {} Newton iterations",
        s.state.time,
        st.steps,
        st.rejected_steps,
        st.outer_retries,
        st.outer_iterations,
        st.newton_iterations
    );
    s
}

/// `numerics.pressure_tol`: the solids-pressure correction solved to 1e-3 instead of 1e-8
/// (relative residual) takes far fewer conjugate-gradient iterations and leaves the state
/// where the Newton and outer iterations put it: they iterate on ν (to `inner_tol`,
/// 1e-7, and `outer_tol`, 1e-5) whatever the linear tolerance, so after the first 0.02 s
/// (53 steps) of the paper S&S silo ν agrees within `outer_tol` everywhere (measured:
/// 2.6e-6, the same steps and Newton iterations, 3,735 -> 1,577 CG iterations; with the
/// case's cross terms per outer iteration since 2026-12-25, 1.3e-8 and 3,809 -> 1,612; with
/// its first outer iteration's momentum tolerance of 1e-4 as well, 8.3e-6 and
/// 3,798 -> 1,629). Fails if the iterations stopped on the linear solve's accuracy rather
/// than on ν. The margin is thin: 26d4163 evaluated the cross term μ_e Δu_b / h_a A_e in
/// another rounding order (one home for both cross-term forms), and this test then read
/// 1.6e-5, with 302 against 301 Newton iterations; that change was reverted, and the
/// difference between the two runs is as much the spread of rounding-level differences
/// over 53 steps as the effect of the linear tolerance.
#[test]
fn a_loose_pressure_tolerance_cuts_linear_iterations_not_the_newton_solution() {
    let (case, model) = ss_silo(NewtonSlope::LogPressure);
    let run = |tol: f64| {
        let mut c = case.clone();
        c.numerics.pressure_tol = tol;
        run_ss_silo(&c, model, 0.02, &format!("pressure_tol {tol:e}"))
    };
    let (tight, loose) = (run(1e-8), run(1e-3));
    let (t, l) = (&tight.stats, &loose.stats);
    assert!(
        (l.pressure_linear_iterations as f64) < 0.7 * t.pressure_linear_iterations as f64,
        "pressure CG iterations {} at 1e-3 against {} at 1e-8",
        l.pressure_linear_iterations,
        t.pressure_linear_iterations
    );
    assert_eq!(l.steps, t.steps, "the same steps");
    let dnu = tight
        .state
        .nu
        .iter()
        .zip(&loose.state.nu)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(dnu < 1e-5, "largest difference in nu after 0.02 s: {dnu:e}");
    eprintln!(
        "pressure CG iterations {} -> {}, Newton {} -> {}, max |dnu| {dnu:e}",
        t.pressure_linear_iterations,
        l.pressure_linear_iterations,
        t.newton_iterations,
        l.newton_iterations
    );
}

/// `numerics.rejection_ceiling`: after a rejected step the later ones stay below that
/// fraction of the rejected dt (with `ceiling_relax` = 1 for the rest of the run), so the
/// step no longer grows back into the size just rejected. Off (1, 1) by default.
#[test]
fn a_rejection_ceiling_keeps_later_steps_below_the_rejected_one() {
    // measured with the tangent Newton slope (the case's before 2026-12-22)
    let (case, model) = ss_silo(NewtonSlope::Tangent);
    let run = |ceiling: f64| {
        let mut c = case.clone();
        c.numerics.outer_retry = 0; // rejections in the first 0.03 s (see below)
        c.numerics.rejection_ceiling = ceiling;
        c.numerics.ceiling_relax = 1.0;
        let mut s = silo_verify::backend::native_tfm::solver_for(&c, model);
        // (dt taken, the last rejected attempt's dt) for every step after the first rejection
        let mut after = Vec::new();
        let mut rejected_dt: Option<f64> = None;
        while s.state.time < 0.03 {
            let rejected_before = s.stats.rejected_steps;
            let dt = s.step().unwrap();
            let halvings = s.stats.rejected_steps - rejected_before;
            if halvings > 0 {
                // the step was retried at half dt per rejection: the last rejected attempt
                // was twice the dt taken
                rejected_dt = Some(2.0 * dt);
            }
            if let Some(r) = rejected_dt {
                after.push((dt, r));
            }
        }
        (s.stats, after)
    };
    let (off, off_after) = run(1.0);
    let (on, on_after) = run(0.8);
    assert!(off.rejected_steps >= 2, "{off:?}");
    // without the ceiling the step grows back past 0.8 of the size just rejected
    assert!(
        off_after.iter().any(|&(dt, r)| dt > 0.8 * r),
        "{off_after:?}"
    );
    assert!(!on_after.is_empty());
    assert!(
        on_after
            .iter()
            .all(|&(dt, r)| dt <= 0.8 * r * (1.0 + 1e-12)),
        "{on_after:?}"
    );
    assert!(on.rejected_steps < off.rejected_steps, "{on:?} {off:?}");
}

/// `numerics.outer_retry`: a step whose outer change is still above `outer_accept` after
/// `max_outer` iterations takes up to `outer_retry` more before it is rejected at half the
/// step. On the paper's S&S silo the first 0.03 s has steps just above the threshold
/// (changes of 1.03e-3 at t = 1.4 and 2.4 ms, 1.006e-3 at 24.7 ms): without retries they are
/// rejected, with two they are accepted after a third outer iteration.
#[test]
fn outer_retries_accept_steps_that_would_be_rejected() {
    // the changes above were measured with the tangent (the case's before 2026-12-22)
    let (case, model) = ss_silo(NewtonSlope::Tangent);
    let run = |retry: usize| {
        let mut c = case.clone();
        c.numerics.outer_retry = retry;
        run_ss_silo(&c, model, 0.03, &format!("outer_retry {retry}")).stats
    };
    let (none, two) = (run(0), run(2));
    assert_eq!(none.outer_retries, 0);
    assert!(none.rejected_steps >= 2, "{none:?}");
    assert!(two.outer_retries > 0, "{two:?}");
    assert!(two.rejected_steps < none.rejected_steps, "{two:?}");
    assert!(two.steps < none.steps, "{two:?}");
}

/// One Newton step ν₁ = ν₀ − (P(ν₀) − p)/k with the slope `k` of `slope`.
fn newton_step(slope: NewtonSlope, p_of: impl Fn(f64) -> (f64, f64), nu0: f64, p: f64) -> f64 {
    let (p0, tangent) = p_of(nu0);
    nu0 - (p0 - p) / slope.slope(tangent, p0, p)
}

#[test]
fn the_log_pressure_slope_solves_an_exponential_pressure_in_one_step() {
    // P(ν) = A exp(b ν): ln P is linear in ν, so Newton on ln P lands on the root in one
    // step from either side; Newton on P does not (it walks back from the stiff side by
    // 1/b per step).
    let (a, b) = (1.0, 200.0);
    let p_of = |nu: f64| (a * (b * nu).exp(), a * b * (b * nu).exp());
    let p = 1e3;
    let root = (p / a).ln() / b;
    for nu0 in [root + 0.05, root - 0.02] {
        let log = newton_step(NewtonSlope::LogPressure, p_of, nu0, p);
        assert!(
            (log - root).abs() < 1e-12,
            "log-pressure step from {nu0}: {log} against {root}"
        );
        let tangent = newton_step(NewtonSlope::Tangent, p_of, nu0, p);
        assert!(
            (tangent - root).abs() > 1e-3,
            "the tangent step lands too: {tangent}"
        );
    }
    // S&S's critical pressure from its stiff side, (ν_max − ν)^{−5}: the log step covers
    // at least 5× the tangent's distance towards the root
    let ss = |nu: f64| {
        let gap: f64 = 0.65 - nu;
        (0.05 * gap.powf(-5.0), 0.05 * 5.0 * gap.powf(-6.0))
    };
    let p = ss(0.62).0;
    let nu0 = 0.6497;
    let log_move = nu0 - newton_step(NewtonSlope::LogPressure, ss, nu0, p);
    let tangent_move = nu0 - newton_step(NewtonSlope::Tangent, ss, nu0, p);
    assert!(
        log_move > 5.0 * tangent_move,
        "log {log_move} against tangent {tangent_move}"
    );
    assert!(
        nu0 - log_move > 0.62,
        "the log step overshoots the root: {}",
        nu0 - log_move
    );
    // near the root both are Newton's step to second order
    let (p0, k) = ss(0.62 + 1e-6);
    let ratio = NewtonSlope::LogPressure.slope(k, p0, p) / k;
    assert!(
        (ratio - 1.0).abs() < 1e-3,
        "slope ratio at the root {ratio}"
    );
    // no positive pressure: the tangent
    assert_eq!(NewtonSlope::LogPressure.slope(3.0, 0.0, 1.0), 3.0);
    assert_eq!(NewtonSlope::LogPressure.slope(3.0, 1.0, -1.0), 3.0);
}

/// `numerics.newton_slope = "log-pressure"` (the paper S&S silo's choice) takes fewer
/// Newton iterations than the tangent over the S&S silo's first 0.05 s, where cells
/// overshoot towards ν_max and the tangent walks back from the stiff side (measured 1,491
/// against 2,708), and discharges the same mass (that the whole runs' rates agree is the
/// sweep's finding: `reference/speed-history/continuum.md`, fifth pass). Measured, as then,
/// with the cross terms from the step's old velocities: taken per outer iteration (the
/// case's form since 2026-12-25) the two slopes take 598 (tangent) and 603 Newton
/// iterations over the same 0.05 s, so the overshoots the log slope walked back were
/// part of the two-step cycle of `outer_iterate_cross_terms_end_the_two_step_cycle_of_the_ss_silo`.
#[test]
fn log_pressure_newton_takes_fewer_iterations_on_the_ss_silo() {
    let (mut case, model) = ss_silo(NewtonSlope::LogPressure);
    case.numerics.cross_terms = CrossTerms::StepStart;
    let AnyCase::Tfm(stored) = load_any_case("tfm-silo-ss").unwrap() else {
        panic!("tfm-silo-ss is a TFM case");
    };
    assert_eq!(stored.numerics.newton_slope, NewtonSlope::LogPressure);
    let run = |slope: NewtonSlope| {
        let mut c = case.clone();
        c.numerics.newton_slope = slope;
        run_ss_silo(&c, model, 0.05, &format!("{slope:?}"))
    };
    let (tangent, log) = (run(NewtonSlope::Tangent), run(NewtonSlope::LogPressure));
    // the two stop at slightly different times (0.0501 and 0.0504 s): the mass inside
    // differs by the discharge in between (1.5e-4 of it)
    let (mt, ml) = (tangent.mass_inside(), log.mass_inside());
    eprintln!("mass inside {mt:.6e} against {ml:.6e}");
    assert!(
        (log.stats.newton_iterations as f64) < 0.8 * tangent.stats.newton_iterations as f64,
        "{:?} against {:?}",
        log.stats,
        tangent.stats
    );
    assert!(
        ((mt - ml) / mt).abs() < 1e-3,
        "mass inside {mt} against {ml}"
    );
}

/// `numerics.cross_terms`: with the viscous cross terms μ ∂u_b/∂x_a taken from the step's
/// old velocities (explicit in time, MFIX's form), the paper S&S silo's dense cells by the
/// walls 10-12 d above the plate cycle with a period of two steps (their horizontal face
/// velocities change sign every step: there the frictional viscosity makes the explicit
/// term's diffusion number μ dt/(ρ ν Δx²) far larger than 1/2), and every other step needs
/// two outer retries (measured: 100 retries in the 100 steps from 0.1 to 0.15 s; over the
/// whole run 50-57 of every 100 steps from 0.1 to 1.1 s needed them). Taken from each
/// outer iteration's starting velocities (a Picard iteration: at the new time level once
/// the step converges) the cycle is gone (no retry in those 100 steps, none after 0.1 s
/// in the whole run) and the case uses that form. Fails if the S&S silo falls back to
/// the old velocities, or if the old form stops cycling (then this finding is stale).
#[test]
fn outer_iterate_cross_terms_end_the_two_step_cycle_of_the_ss_silo() {
    let (case, model) = ss_silo(NewtonSlope::LogPressure);
    assert_eq!(
        case.numerics.cross_terms,
        CrossTerms::OuterIterate,
        "tfm-silo-ss takes its cross terms per outer iteration"
    );
    // the steps and retries from 0.1 s to 0.15 s, past the fill's first transient, with
    // every momentum solve to `momentum_tol` (the case's loose first outer iteration adds
    // retries of its own: 22 in these 100 steps)
    let retries_per_step = |form: CrossTerms| {
        let mut c = case.clone();
        c.numerics.cross_terms = form;
        c.numerics.first_outer_momentum_tol = None;
        let mut s = silo_verify::backend::native_tfm::solver_for(&c, model);
        while s.state.time < 0.1 {
            s.step().unwrap();
        }
        let (steps, retries) = (s.stats.steps, s.stats.outer_retries);
        while s.state.time < 0.15 {
            s.step().unwrap();
        }
        let (steps, retries) = (s.stats.steps - steps, s.stats.outer_retries - retries);
        eprintln!("{form:?}: {retries} outer retries in {steps} steps from 0.1 to 0.15 s");
        retries as f64 / steps as f64
    };
    let (old, per_outer) = (
        retries_per_step(CrossTerms::StepStart),
        retries_per_step(CrossTerms::OuterIterate),
    );
    assert!(
        old > 0.3,
        "step-start cross terms: {old:.3} retries per step"
    );
    assert!(
        per_outer < 0.05,
        "outer-iterate cross terms: {per_outer:.3} retries per step"
    );
}

/// The S&S silo's MFIX like-for-like children keep the numerics every stored result of
/// theirs was made with (MFIX's cross terms from the step start, every momentum solve to
/// `momentum_tol`), while the paper case itself takes the cross terms per outer iteration
/// and a loose first outer iteration (2026-12-25).
#[test]
fn like_for_like_ss_cases_keep_the_numerics_of_their_stored_results() {
    let (paper, _) = ss_silo(NewtonSlope::LogPressure);
    assert_eq!(paper.numerics.cross_terms, CrossTerms::OuterIterate);
    assert_eq!(paper.numerics.first_outer_momentum_tol, Some(1e-4));
    for name in [
        "tfm-silo-ss-cs",
        "tfm-silo-ss-plate-surface",
        "tfm-silo-ss-plate-surface-harmonic",
        "tfm-silo-ss-plate-surface-harmonic-conservative",
        "tfm-silo-ss-plate-surface-harmonic-conservative-po",
        "tfm-silo-ss-mfix-forms",
        "tfm-silo-ss-mfix-forms-po",
    ] {
        let AnyCase::Tfm(c) = load_any_case(name).unwrap() else {
            panic!("{name} is a TFM case");
        };
        let nm = &c.numerics;
        assert_eq!(nm.cross_terms, CrossTerms::StepStart, "{name}");
        assert_eq!(
            nm.first_outer_momentum_tol.unwrap_or(nm.momentum_tol),
            nm.momentum_tol,
            "{name}: the first outer iteration's momentum tolerance"
        );
        assert_eq!(nm.newton_slope, NewtonSlope::LogPressure, "{name}");
    }
}
