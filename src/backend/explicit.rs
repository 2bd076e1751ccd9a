//! The explicit-particles scene: particles from a CSV file (x,y,z,vx,vy,vz,wx,wy,wz,
//! diameter,density), planes from the case, run for a fixed time, trajectories written at
//! an interval. This is how contact tests run, and how a packing made elsewhere starts.

use crate::analysis::ParticleFrame;
use crate::case::Case;
use crate::dem::{ContactModel, Domain, Particles, System, SystemConfig, V3, Wall, WallShape};
use crate::options::RunOptions;
use crate::output::{AtomicDir, vtk};
use anyhow::{Context, Result, bail};
use std::io::Write;
use std::path::{Path, PathBuf};

pub use crate::case::particles_file::{PARTICLE_COLUMNS, read_particles_csv};

/// Largest overlap of a sphere with a plane at the start, relative to its diameter (the
/// pair limit too): beyond it the spring would shoot the sphere out at an unphysical speed.
const MAX_START_OVERLAP: f64 = 0.05;

/// No sphere may start deeper than [`MAX_START_OVERLAP`] in a plane (or behind it): the
/// error names the plane's key, the particle's row and the fix.
fn check_plane_overlaps(case: &Case, path: &Path, p: &Particles, walls: &[Wall]) -> Result<()> {
    for (k, w) in walls.iter().enumerate() {
        let WallShape::Plane { point, normal } = w.shape else {
            continue;
        };
        for i in 0..p.len() {
            let (a, s) = (p.radius[i], (p.pos[i] - point).dot(&normal));
            let rel = (a - s) / (2.0 * a);
            if rel > MAX_START_OVERLAP {
                let how = if s < 0.0 {
                    "its centre is behind the plane".to_string()
                } else {
                    format!(
                        "it overlaps the plane by {:.1} % of its diameter",
                        100.0 * rel
                    )
                };
                bail!(
                    "{}: key `particles.planes[{k}]`: the particle in row {} of {} starts inside the plane ({how}; at most {:.0} % allowed); move the particle or the plane",
                    case.source,
                    i + 2,
                    path.display(),
                    100.0 * MAX_START_OVERLAP
                );
            }
        }
    }
    Ok(())
}

/// Builds the system of an explicit-particles case.
pub fn build_system<M: ContactModel>(case: &Case, pair: M, wall: M) -> Result<System<M>> {
    let e = case
        .file
        .particles
        .as_ref()
        .context("case has no [particles] table")?;
    let path: PathBuf = if Path::new(&e.file).is_absolute() {
        PathBuf::from(&e.file)
    } else {
        case.dir.join(&e.file)
    };
    let particles = crate::case::particles_file::read_particles_csv_in(&path, case.si)
        .with_context(|| format!("{}: key `particles.file`", case.source))?;
    let walls: Vec<Wall> = e
        .planes
        .iter()
        .map(|pl| {
            let n = V3::from(pl.normal).normalize();
            Wall {
                shape: WallShape::Plane {
                    point: V3::from(pl.point),
                    normal: n,
                },
                friction: pl.friction.unwrap_or(case.file.wall.friction),
                model: 0,
            }
        })
        .collect();
    check_plane_overlaps(case, &path, &particles, &walls)?;
    let config = SystemConfig {
        dt: case.dt,
        gravity: V3::from(e.gravity),
        skin: 0.3 * case.file.particle().diameter,
        contact_skin: 0.05 * case.file.particle().diameter,
        rotation: e.rotation,
        removal_z: None,
        tangential_cap: case.file.contact.tangential_cap,
        domain: Domain {
            lo: V3::from(e.domain_lo),
            hi: V3::from(e.domain_hi),
            periodic: e.periodic,
            lees_edwards: None,
        },
    };
    let sys = System::new(
        particles,
        pair,
        case.file.contact.friction,
        walls,
        vec![wall],
        config,
    )?;
    if let Some((i, j, rel)) = sys.max_relative_overlap().filter(|w| w.2 > 0.05) {
        bail!(
            "{}: key `particles.file` ({}): particles in rows {} and {} overlap by {:.1} % of their contact diameter (more than 5 %); fix the packing (or its domain/periodicity)",
            case.source,
            path.display(),
            i + 2,
            j + 2,
            100.0 * rel
        );
    }
    Ok(sys)
}

/// The mechanical energy (`System::mechanical_energy`) over a run, sampled: with damping
/// and friction it can only fall, so its largest rise above the lowest value reached before
/// is the integration error, reported relative to the energy dissipated over the run.
#[derive(Clone, Copy, Debug, serde::Serialize)]
struct EnergyBudget {
    /// m g d.
    initial: f64,
    last: f64,
    lowest: f64,
    /// Largest E(t) − min_{s≤t} E(s), m g d.
    max_gain: f64,
    /// max_gain / (initial − lowest), or 0 for a run that dissipated nothing.
    max_gain_relative: f64,
    finite: bool,
}

impl EnergyBudget {
    fn new(e: f64) -> Self {
        EnergyBudget {
            initial: e,
            last: e,
            lowest: e,
            max_gain: 0.0,
            max_gain_relative: 0.0,
            finite: e.is_finite(),
        }
    }
    fn sample(&mut self, e: f64) {
        self.finite &= e.is_finite();
        self.last = e;
        self.max_gain = self.max_gain.max(e - self.lowest);
        self.lowest = self.lowest.min(e);
        let dissipated = self.initial - self.lowest;
        self.max_gain_relative = if dissipated > 0.0 {
            self.max_gain / dissipated
        } else if self.max_gain > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
    }
}

/// Runs an explicit-particles case: `trajectory.csv`, `final.vtp`, `summary.json`.
pub fn run_particles<M: ContactModel>(
    case: &Case,
    opts: &RunOptions,
    pair: M,
    wall: M,
) -> Result<PathBuf> {
    let t0 = std::time::Instant::now();
    let e = case
        .file
        .particles
        .as_ref()
        .context("case has no [particles] table")?;
    let mut sys = build_system(case, pair, wall)?;
    let dir = AtomicDir::create(&opts.out.join(&case.name).join("native-dem"))?;
    let mut traj = std::io::BufWriter::new(std::fs::File::create(dir.path("trajectory.csv"))?);
    writeln!(traj, "time,id,x,y,z,vx,vy,vz,wx,wy,wz")?;
    let every = e
        .trajectory_interval
        .map(|t| ((t / case.dt).round() as u64).max(1));
    let write_frame = |sys: &System<M>, w: &mut dyn Write| -> std::io::Result<()> {
        let p = &sys.particles;
        for i in 0..p.len() {
            let (x, v, o) = (p.pos[i], p.vel[i], p.omega[i]);
            writeln!(
                w,
                "{},{},{},{},{},{},{},{},{},{},{}",
                sys.time, p.id[i], x.x, x.y, x.z, v.x, v.y, v.z, o.x, o.y, o.z
            )?;
        }
        Ok(())
    };
    let mut contacts = String::new();
    let dump_contacts = |sys: &System<M>, out: &mut String| {
        if case.file.output.contacts {
            let mut f = ParticleFrame::from(sys);
            f.contacts = Some(sys.contacts());
            crate::output::contact_rows(&f, out);
        }
    };
    if every.is_some() {
        write_frame(&sys, &mut traj)?;
        dump_contacts(&sys, &mut contacts);
    }
    let mut ui = crate::output::progress::ProgressUi::new(opts.quiet, &case.name);
    let steps = (e.duration / case.dt).round() as u64;
    let mut particle_steps = 0u64;
    let mut energy = EnergyBudget::new(sys.mechanical_energy());
    let energy_every = (steps / 2000).max(1);
    let mut worst_overlap = sys.max_relative_overlap().map_or(0.0, |w| w.2);
    for s in 1..=steps {
        particle_steps += sys.len() as u64;
        sys.step();
        if s % energy_every == 0 || s == steps {
            energy.sample(sys.mechanical_energy());
            worst_overlap = worst_overlap.max(sys.max_relative_overlap().map_or(0.0, |w| w.2));
        }
        if every.is_some_and(|k| s % k == 0) {
            write_frame(&sys, &mut traj)?;
            dump_contacts(&sys, &mut contacts);
        }
        if s % 1000 == 0 || s == steps {
            sys.check_finite()
                .with_context(|| format!("{} (native-dem)", case.source))?;
            ui.update(crate::dem::silo::Progress::of_time(
                "run",
                sys.time,
                e.duration,
                sys.len(),
                s,
            ));
        }
    }
    ui.finish();
    traj.flush()?;
    drop(traj);
    if case.file.output.contacts {
        dir.write(
            "contacts.csv",
            format!("{}\n{contacts}", crate::output::CONTACT_COLUMNS),
        )?;
    }
    dir.write("final.vtp", vtk::particles_vtp(&ParticleFrame::from(&sys)))?;
    let wall_seconds = t0.elapsed().as_secs_f64();
    let summary = serde_json::json!({
        "case": case.name,
        "backend": "native-dem",
        "scene": "particles",
        "program_version": env!("CARGO_PKG_VERSION"),
        "case_hash": case.hash,
        "particles_initial": sys.len(),
        "steps": sys.steps,
        "dt": case.dt,
        "collision_time": case.contact.collision_time,
        "contact_model": case.contact.pair.name(),
        "threads": rayon::current_num_threads(),
        "wall_seconds": wall_seconds,
        "particle_steps_per_second": particle_steps as f64 / wall_seconds.max(1e-9),
        "kinetic_energy": sys.kinetic_energy(),
        "energy": energy,
        "max_relative_overlap": worst_overlap,
        "units": "reduced: length d, mass m (a particle of diameter d), time sqrt(d/g)",
        "si_input": case.si,
        "warnings": case.warnings,
    });
    dir.write("summary.json", serde_json::to_string_pretty(&summary)?)?;
    crate::page::write_run_page(&dir.tmp)?;
    Ok(dir.commit()?)
}
