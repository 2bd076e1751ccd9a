//! LAMMPS driver (Debian `lammps`, 29 Sep 2021, GRANULAR package) for the homogeneous-shear
//! scene: writes the case as a LAMMPS deck, runs `lmp` as a child process and parses its
//! thermo output into the same [`ShearSample`]s the native solver produces, so both go
//! through `analysis::shear`.
//!
//! Mapping (LAMMPS documentation: `pair_style gran/hooke/history`, `fix deform`,
//! `compute temp/deform`, `compute pressure`):
//!
//! | silo-verify | LAMMPS |
//! |---|---|
//! | linear law, eqs A.5-A.6 | `pair_style gran/hooke/history Kn Kt γn γt μ 1`: F_n = Kn δ − m_eff γn v_n, F_t = −Kt ξ − m_eff γt v_t capped at μ F_n (the total, as the native law) |
//! | Lees-Edwards, u = γ̇ y x̂ | triclinic box, `fix deform 1 all deform 1 xy erate γ̇ remap v flip yes` (tilt xy = γ̇ L t, images displaced and moving as `dem::LeesEdwards`) |
//! | SLLOD, no thermostat | `fix nve/sphere` (Newton for the laboratory velocity; see `dem::shear`) |
//! | box stress, eq A.9 | `compute pressure` with `compute temp/deform` (kinetic part about u = γ̇ (y − y_lo) x̂): σ = −P |
//! | coordination number | `compute contact/atom` (touching neighbours, r < r_i + r_j) averaged by `compute reduce ave` |
//!
//! Atoms are one type; the start is the native solver's (`dem::shear::fcc_start`), written
//! as a data file.

use super::lammps_format::data_file_tilted;
use super::process;
use crate::analysis::ParticleFrame;
use crate::analysis::shear::ShearSample;
use crate::case::{Case, ContactLaw, Scene};
use crate::dem::V3;
use crate::dem::shear::ShearSpec;
use crate::options::RunOptions;
use anyhow::{Context, Result, bail};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

/// The `lmp` executable: `$LAMMPS` if set, else `lmp` on PATH.
pub fn find_binary() -> Result<PathBuf> {
    find_binary_from(
        std::env::var_os("LAMMPS"),
        std::env::var_os("PATH").unwrap_or_default(),
    )
}

fn find_binary_from(var: Option<std::ffi::OsString>, path: std::ffi::OsString) -> Result<PathBuf> {
    process::find_tool(
        ("LAMMPS", var),
        &path,
        "lmp",
        "install LAMMPS (Debian: apt-get install -y lammps, see scripts/install-deps.sh)",
    )
}

/// Writes `in.deck` and `shear.data` into `dir`.
pub fn write_shear_deck(
    case: &Case,
    spec: &ShearSpec,
    start: &ParticleFrame,
    dir: &Path,
) -> Result<PathBuf> {
    let ContactLaw::Linear(l) = case.contact.pair else {
        bail!(
            "{}: contact.model: the LAMMPS shear deck maps the linear law only (gran/hooke/history); use model = \"linear\" or the native backend",
            case.source
        );
    };
    std::fs::create_dir_all(dir)?;
    let box_l = spec.box_length;
    std::fs::write(
        dir.join("shear.data"),
        data_file_tilted(
            start,
            V3::zeros(),
            V3::new(box_l, box_l, box_l),
            Some([0.0; 3]),
        ),
    )?;
    let (every, total) = spec.steps(case.dt);
    let mut s = format!(
        "# LAMMPS deck written by silo-verify {} for case {} (hash {})\n# reduced units: d = 1, m = 1, g = 1 (`units lj`; no gravity in the shear scene)\n",
        env!("CARGO_PKG_VERSION"),
        crate::output::one_line(&case.name),
        &case.hash[..case.hash.len().min(12)]
    );
    s.push_str("units lj\natom_style sphere\natom_modify map array\nboundary p p p\nnewton off\ncomm_modify vel yes\nread_data shear.data\n");
    let _ = writeln!(
        s,
        "# contact law: linear spring-dashpot with tangential history (eqs A.5-A.6)\npair_style gran/hooke/history {:e} {:e} {:e} {:e} {} 1\npair_coeff * *",
        l.kn, l.kt, l.gamma_n, l.gamma_t, case.file.contact.friction
    );
    let _ = writeln!(
        s,
        "neighbor {} bin\nneigh_modify delay 0\ntimestep {:e}",
        0.3 * spec.diameter,
        case.dt
    );
    let _ = writeln!(
        s,
        "# simple shear: Lees-Edwards by a deforming triclinic box\nfix integr all nve/sphere\nfix shear all deform 1 xy erate {:e} remap v flip yes",
        spec.shear_rate
    );
    s.push_str("# box stress: virial plus the kinetic part about the streaming profile\ncompute tdef all temp/deform\ncompute p all pressure tdef\n# coordination: touching neighbours per sphere, averaged over the spheres\ncompute z all contact/atom\ncompute zmean all reduce ave c_z\n");
    let _ = writeln!(
        s,
        "thermo_style custom step c_p[1] c_p[2] c_p[3] c_p[4] c_p[5] c_p[6] c_tdef c_zmean\nthermo_modify norm no format float %.10g\nthermo {every}\nrun {total}\nprint \"silo-verify: shear finished\""
    );
    let input = dir.join("in.deck");
    std::fs::write(&input, s)?;
    Ok(input)
}

/// Thermo rows `(step, P_xx, P_yy, P_zz, P_xy, P_xz, P_yz, T, Z)` of a log; Z, the mean
/// coordination, is NaN in a table without its column (the decks before `c_zmean`).
pub fn parse_thermo(log: &str) -> Vec<[f64; 9]> {
    let mut rows: Vec<[f64; 9]> = Vec::new();
    let mut columns = 0;
    for line in log.lines() {
        if line.trim_start().starts_with("Step") {
            columns = line.split_whitespace().count();
            continue;
        }
        if line.starts_with("Loop time") {
            columns = 0;
            continue;
        }
        if !(columns == 8 || columns == 9) {
            continue;
        }
        let v: Vec<f64> = line
            .split_whitespace()
            .filter_map(|w| w.parse().ok())
            .collect();
        if v.len() == columns && line.split_whitespace().count() == columns {
            let row: [f64; 9] = std::array::from_fn(|k| v.get(k).copied().unwrap_or(f64::NAN));
            if rows.last().is_none_or(|r| r[0] < row[0]) {
                rows.push(row);
            }
        }
    }
    rows
}

/// The samples of a thermo table: σ = −P, strain γ̇ t, the coordination of
/// `compute contact/atom`; Θ = Σ m v'² / (3 Σ m) from `compute temp/deform`'s
/// T = Σ m v'² / (3N − 3) (k_B = 1 in `units lj`).
fn samples_of(rows: &[[f64; 9]], spec: &ShearSpec, dt: f64) -> Vec<ShearSample> {
    let n = spec.particles as f64;
    rows.iter()
        .filter(|r| r[0] > 0.0)
        .map(|r| ShearSample {
            strain: r[0] * dt * spec.shear_rate,
            // LAMMPS order xx yy zz xy xz yz, the project's Sym6 order
            sigma: [-r[1], -r[2], -r[3], -r[4], -r[5], -r[6]],
            theta: r[7] * (3.0 * n - 3.0) / (3.0 * n * spec.mass()),
            coordination: r[8],
        })
        .collect()
}

/// Runs the deck `input` (written by [`write_shear_deck`]) with `bin` in its directory,
/// output to `log.lammps` there, reporting the last thermo step to `progress`; returns the
/// log. An `ERROR` line, a failed exit or a run that stops before the deck's last line is
/// an error naming the deck and the log.
pub fn run_deck(
    bin: &Path,
    input: &Path,
    timeout: Duration,
    progress: &mut dyn FnMut(u64),
) -> Result<String> {
    run_deck_ranks(bin, input, timeout, 1, progress)
}

/// [`run_deck`] on `ranks` MPI ranks (`mpirun -np N lmp ...` for `ranks > 1`).
pub fn run_deck_ranks(
    bin: &Path,
    input: &Path,
    timeout: Duration,
    ranks: usize,
    progress: &mut dyn FnMut(u64),
) -> Result<String> {
    let dir = input.parent().context("the deck has no directory")?;
    let log = dir.join("log.lammps");
    let mut cmd = if ranks > 1 {
        let mut c = std::process::Command::new("mpirun");
        if process::is_root() {
            c.arg("--allow-run-as-root");
        }
        c.arg("-np").arg(ranks.to_string()).arg(bin);
        c
    } else {
        std::process::Command::new(bin)
    };
    cmd.arg("-in")
        .arg(input.file_name().unwrap_or_default())
        .arg("-log")
        .arg("none")
        .current_dir(dir);
    let mut child = process::spawn(cmd, "LAMMPS", &log)?;
    let ended = child
        .supervise(
            std::time::Instant::now(),
            timeout,
            Duration::from_millis(500),
            || {
                if let Ok(text) = std::fs::read_to_string(&log)
                    && let Some(step) = text
                        .lines()
                        .rev()
                        .find_map(|l| l.split_whitespace().next()?.parse::<u64>().ok())
                {
                    progress(step);
                }
                Ok(process::Tick::Continue)
            },
        )
        .with_context(|| format!("running {}", input.display()))?;
    let process::Ended::Exited(status) = ended else {
        bail!("LAMMPS was stopped before it finished");
    };
    let text = std::fs::read_to_string(&log).unwrap_or_default();
    if let Some(line) = text.lines().find(|l| l.starts_with("ERROR")) {
        bail!(
            "LAMMPS failed on {}: {line} (log: {})",
            input.display(),
            log.display()
        );
    }
    let finished = text
        .lines()
        .any(|l| l.starts_with("silo-verify: ") && l.ends_with(" finished"));
    if !status.success() || !finished {
        bail!(
            "LAMMPS exited with {status} before the end of {} (log: {})",
            input.display(),
            log.display()
        );
    }
    Ok(text)
}

/// The settled silo packing `frame` on a closed plate for `steps` steps, for `bench`: the
/// case's linear law as `pair_style gran/hooke/history`, the four side walls and the plate
/// as `fix wall/gran hooke/history` planes (LAMMPS 2021's plane walls have no orifice, so
/// the plate stays closed), gravity −z, the native skin. Writes `in.deck` and `silo.data`.
pub fn write_silo_bench_deck(
    case: &Case,
    spec: &crate::dem::silo::SiloSpec,
    frame: &ParticleFrame,
    dir: &Path,
    steps: u64,
) -> Result<PathBuf> {
    let (ContactLaw::Linear(l), ContactLaw::Linear(w)) = (case.contact.pair, case.contact.wall)
    else {
        bail!(
            "{}: contact.model: the LAMMPS deck maps the linear law only (gran/hooke/history); use model = \"linear\" or another backend",
            case.source
        );
    };
    std::fs::create_dir_all(dir)?;
    let top = frame.pos.iter().map(|p| p.z).fold(spec.height, f64::max) + 2.0;
    std::fs::write(
        dir.join("silo.data"),
        super::lammps_format::data_file(
            frame,
            V3::new(0.0, 0.0, -1.0),
            V3::new(spec.width[0], spec.width[1], top),
        ),
    )?;
    let mut s = format!(
        "# LAMMPS silo deck written by silo-verify {} for case {} (hash {}): bench only\n# reduced units: d = 1, m = 1, g = 1 (`units lj`)\n",
        env!("CARGO_PKG_VERSION"),
        crate::output::one_line(&case.name),
        &case.hash[..case.hash.len().min(12)]
    );
    s.push_str("units lj\natom_style sphere\natom_modify map array\nboundary f f f\nnewton off\ncomm_modify vel yes\nread_data silo.data\n");
    let _ = writeln!(
        s,
        "# contact law: linear spring-dashpot with tangential history (eqs A.5-A.6)\npair_style gran/hooke/history {:e} {:e} {:e} {:e} {} 1\npair_coeff * *",
        l.kn, l.kt, l.gamma_n, l.gamma_t, case.file.contact.friction
    );
    let _ = writeln!(
        s,
        "neighbor {} bin\nneigh_modify delay 0 every 1 check yes\ntimestep {:e}",
        spec.skin, case.dt
    );
    let law = format!(
        "hooke/history {:e} {:e} {:e} {:e} {}",
        w.kn, w.kt, w.gamma_n, w.gamma_t, case.file.wall.friction
    );
    let _ = writeln!(
        s,
        "# side walls and the closed plate\nfix wx all wall/gran {law} 1 xplane 0 {}\nfix wy all wall/gran {law} 1 yplane 0 {}\nfix wz all wall/gran {law} 1 zplane 0 NULL",
        spec.width[0], spec.width[1]
    );
    let _ = writeln!(
        s,
        "fix grav all gravity 1.0 vector 0 0 -1\nfix integr all nve/sphere\nthermo {steps}\nrun {steps}\nprint \"silo-verify: bench finished\""
    );
    let input = dir.join("in.deck");
    std::fs::write(&input, s)?;
    Ok(input)
}

/// Runs a shear case in LAMMPS and commits `OUT/<case>/lammps/`.
pub fn run_shear_case(case: &Case, opts: &RunOptions, timeout: Duration) -> Result<PathBuf> {
    use crate::output::progress::ProgressUi;
    use crate::result::shear::{ShearRun, write_shear_result};
    if case.file.scene != Scene::Shear {
        bail!(
            "{}: the LAMMPS driver runs scene = \"shear\" (use liggghts for silos)",
            case.source
        );
    }
    let spec = case
        .shear_spec()
        .with_context(|| format!("{}: no valid [shear] table", case.source))?;
    if spec.sub_sample_time.is_some() {
        bail!(
            "{}: shear.sub_sample_every (samples averaged over their interval) is native-only: the LAMMPS deck samples the instantaneous thermo state every sample_strain; remove the key to run this case with --backend lammps",
            case.source
        );
    }
    let bin = find_binary()?;
    let work = opts.out.join(&case.name).join("lammps.work");
    if work.exists() {
        std::fs::remove_dir_all(&work)?;
    }
    let start = ParticleFrame::from(&crate::dem::shear::fcc_start(&spec));
    let input = write_shear_deck(case, &spec, &start, &work)?;
    let mut ui = ProgressUi::new(opts.quiet, &format!("{} (lammps)", case.name));
    let (_, total) = spec.steps(case.dt);
    let t0 = std::time::Instant::now();
    let text = run_deck(&bin, &input, timeout, &mut |step| {
        ui.update(crate::dem::silo::Progress::of_time(
            "lammps",
            step as f64 * case.dt * spec.shear_rate,
            spec.strain,
            spec.particles,
            step,
        ))
    })?;
    ui.finish();
    let log = work.join("log.lammps");
    let wall_seconds = t0.elapsed().as_secs_f64();
    let rows = parse_thermo(&text);
    let samples = samples_of(&rows, &spec, case.dt);
    let mut extra = serde_json::Map::new();
    if let Some(v) = text.lines().find(|l| l.starts_with("LAMMPS (")) {
        extra.insert("lammps_version".into(), v.trim().into());
    }
    extra.insert("lammps_binary".into(), bin.display().to_string().into());
    let dir = write_shear_result(
        case,
        &spec,
        opts,
        ShearRun {
            backend: "lammps",
            samples,
            steps: total,
            neighbor_rebuilds: text
                .lines()
                .find_map(|l| l.strip_prefix("Neighbor list builds = "))
                .and_then(|v| v.trim().parse().ok()),
            contact_selections: None,
            threads: 1,
            wall_seconds,
            particle_steps: total * spec.particles as u64,
            warnings: vec![],
            extra,
            keep: vec![input.clone(), log.clone(), work.join("shear.data")],
        },
    )?;
    std::fs::remove_dir_all(&work)?;
    Ok(dir)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thermo_rows_are_read_once_each_and_garbage_skipped() {
        let log = "LAMMPS (29 Sep 2021)\nStep c_p[1] c_p[2] c_p[3] c_p[4] c_p[5] c_p[6] c_tdef \n0 1 2 3 4 5 6 7\n100 1.5 2 3 -4 5 6 7\nWARNING: something\nLoop time of 1 on 1 procs for 100 steps with 500 atoms\n";
        let rows = parse_thermo(log);
        assert_eq!(rows.len(), 2);
        assert_eq!(rows[1][4], -4.0);
        assert!(
            rows[1][8].is_nan(),
            "a table without c_zmean has no coordination"
        );
        let log = "Step c_p[1] c_p[2] c_p[3] c_p[4] c_p[5] c_p[6] c_tdef c_zmean \n0 1 2 3 4 5 6 7 0\n100 1.5 2 3 -4 5 6 7 0.25\n100 1.5 2 3 -4 5 6 7\nLoop time of 1 on 1 procs for 100 steps with 500 atoms\n200 1 2 3 4 5 6 7 8\n";
        let rows = parse_thermo(log);
        assert_eq!(
            rows.len(),
            2,
            "one row per step, none outside the table: {rows:?}"
        );
        assert_eq!(rows[1][8], 0.25);
    }

    #[test]
    fn missing_binary_error_says_how_to_install() {
        let e = find_binary_from(None, "/nonexistent-dir".into())
            .unwrap_err()
            .to_string();
        assert!(e.contains("apt-get install -y lammps"), "{e}");
        let e = find_binary_from(Some("/nonexistent/lmp".into()), "".into())
            .unwrap_err()
            .to_string();
        assert!(e.contains("LAMMPS=/nonexistent/lmp"), "{e}");
    }
}
