//! The native DEM backend: runs a case (fill, cached packing, discharge; or the explicit
//! particles scene) and hands the observables to `result::particles`.

use crate::case::{Case, Scene, materials, silo_specs};
use crate::dem::silo::{self, DischargeHooks, FillSpec, Materials, SiloSpec};
use crate::dem::{ContactModel, Particles, V3};
use crate::options::RunOptions;
use crate::output::progress::ProgressUi;
use crate::output::write_atomic;
use crate::result::FillInfo;
use crate::result::particles::{SiloObservables, SiloRun, beverloo_reduced, write_silo_result};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Version of the fill procedure; bump when it changes so stale cached packings are not used.
const PACKING_VERSION: u32 = 1;
/// Key of the packing cache: everything that determines the settled packing.
fn packing_key(case: &Case, spec: &SiloSpec, fill: &FillSpec) -> String {
    #[derive(Serialize)]
    struct Key<'a> {
        version: u32,
        width: [f64; 2],
        particles: usize,
        diameter: f64,
        spread: f64,
        density: f64,
        seed: u64,
        skin: f64,
        /// only when off, so that the keys of existing packings stay as they were
        #[serde(skip_serializing_if = "std::ops::Not::not")]
        no_rotation: bool,
        fill: &'a FillSpec,
        friction: f64,
        wall_friction: f64,
        contact: String,
        dt: f64,
    }
    let key = Key {
        version: PACKING_VERSION,
        width: spec.width,
        particles: spec.particles,
        diameter: spec.diameter,
        spread: spec.diameter_spread,
        density: spec.density,
        seed: spec.seed,
        skin: spec.skin,
        no_rotation: !spec.rotation,
        fill,
        friction: case.file.contact.friction,
        wall_friction: case.file.wall.friction,
        contact: format!("{:?}", case.contact),
        dt: case.dt,
    };
    use sha2::Digest;
    let h = sha2::Sha256::digest(serde_json::to_vec(&key).unwrap_or_default());
    crate::case::hex(&h[..8])
}

const PACKING_HEADER: &str = "id,x,y,z,vx,vy,vz,wx,wy,wz,radius,mass";

fn packing_csv(p: &Particles) -> String {
    let mut s = String::with_capacity(p.len() * 200);
    s.push_str(PACKING_HEADER);
    s.push('\n');
    for i in 0..p.len() {
        let (x, v, w) = (p.pos[i], p.vel[i], p.omega[i]);
        s.push_str(&format!(
            "{},{},{},{},{},{},{},{},{},{},{},{}\n",
            p.id[i], x.x, x.y, x.z, v.x, v.y, v.z, w.x, w.y, w.z, p.radius[i], p.mass[i]
        ));
    }
    s
}

fn parse_packing(path: &Path, text: &str) -> Result<Particles> {
    let mut rdr = csv::Reader::from_reader(text.as_bytes());
    let mut p = Particles::default();
    for (line, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: row {}", path.display(), line + 2))?;
        let v: Vec<f64> = rec
            .iter()
            .map(|s| s.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .with_context(|| format!("{}: row {}: not a number", path.display(), line + 2))?;
        if v.len() != 12 || v.iter().any(|x| !x.is_finite()) {
            bail!(
                "{}: row {}: expected 12 finite columns ({PACKING_HEADER})",
                path.display(),
                line + 2
            );
        }
        p.push(
            v[0] as u32,
            V3::new(v[1], v[2], v[3]),
            V3::new(v[4], v[5], v[6]),
            V3::new(v[7], v[8], v[9]),
            v[10],
            v[11],
        );
    }
    Ok(p)
}

/// Runs any case natively and returns the result directory.
pub fn run_case(case: &Case, opts: &RunOptions) -> Result<PathBuf> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.threads)
        .build()
        .context("starting the thread pool")?;
    pool.install(|| match case.file.scene {
        Scene::Silo => {
            crate::with_contact_models!(case.contact, |pair, wall| run_silo(case, opts, pair, wall))
        }
        Scene::Particles => crate::with_contact_models!(case.contact, |pair, wall| {
            crate::backend::explicit::run_particles(case, opts, pair, wall)
        }),
        Scene::Shear => crate::with_contact_models!(case.contact, |pair, _wall| {
            run_shear_case(case, opts, pair)
        }),
    })
}

/// The native shear run: `dem::shear` with its frames through `analysis::shear`.
fn run_shear_case<M: ContactModel>(case: &Case, opts: &RunOptions, pair: M) -> Result<PathBuf> {
    use crate::analysis::shear::{IntervalMean, shear_sample};
    use crate::dem::shear::{run_shear, shear_system};
    use crate::result::shear::{ShearRun, write_shear_result};
    let spec = case
        .shear_spec()
        .with_context(|| format!("{}: no valid [shear] table", case.source))?;
    let mut sys = shear_system(&spec, pair, case.file.contact.friction, case.dt)
        .with_context(|| format!("{}: building the sheared box", case.source))?;
    let mut ui = ProgressUi::new(opts.quiet, &case.name);
    let t0 = std::time::Instant::now();
    let mut samples = Vec::new();
    let mut interval = IntervalMean::default();
    let volume = spec.volume();
    let steps = run_shear(
        &mut sys,
        &spec,
        &mut |f, closes| {
            let strain = f.time * spec.shear_rate;
            if let Some(s) = shear_sample(f, strain, volume, |x| spec.streaming(x)) {
                interval.add(s);
            }
            if closes {
                samples.extend(interval.close());
            }
        },
        &mut |p| {
            ui.update(crate::dem::silo::Progress::of_time(
                "shear",
                p.strain,
                spec.strain,
                spec.particles,
                p.steps,
            ))
        },
    )
    .with_context(|| format!("{} (native-dem)", case.source))?;
    ui.finish();
    let wall_seconds = t0.elapsed().as_secs_f64();
    write_shear_result(
        case,
        &spec,
        opts,
        ShearRun {
            backend: "native-dem",
            samples,
            steps,
            neighbor_rebuilds: Some(sys.rebuilds),
            contact_selections: Some(sys.selections),
            threads: rayon::current_num_threads(),
            wall_seconds,
            particle_steps: steps * spec.particles as u64,
            warnings: Vec::new(),
            extra: serde_json::Map::new(),
            keep: Vec::new(),
        },
    )
}
/// The settled packing of a silo case: from the cache when a packing with the same fill
/// parameters exists, otherwise filled now and cached (written atomically).
pub fn settled_packing<M: ContactModel>(
    case: &Case,
    opts: &RunOptions,
    spec: &SiloSpec,
    fill_spec: &FillSpec,
    mat: &Materials<M>,
    ui: &mut ProgressUi,
) -> Result<(Particles, FillInfo)> {
    if let Some(file) = case.file.silo.as_ref().and_then(|s| s.packing.as_ref()) {
        return imported_packing(case, spec, fill_spec, &case.dir.join(file));
    }
    let key = packing_key(case, spec, fill_spec);
    let cache_file = opts.packing_cache.join(format!("packing-{key}.csv"));
    let info_file = opts.packing_cache.join(format!("packing-{key}.json"));
    remove_stale_temporaries(&opts.packing_cache);
    // a record of an older format carries no checksum: it is filled again below
    if cache_file.is_file()
        && let Some(record) = read_cache_record(&info_file)
    {
        let text = std::fs::read_to_string(&cache_file)
            .with_context(|| format!("reading {}", cache_file.display()))?;
        let packing = parse_packing(&cache_file, &text)?;
        if packing.len() != record.particles || sha256_hex(&text) != record.csv_sha256 {
            bail!(
                "{}: the cached packing does not match its record {} ({} particles, checksum {}, expected {} particles, checksum {}): the file was cut or changed; delete both files to fill again",
                cache_file.display(),
                info_file.display(),
                packing.len(),
                &sha256_hex(&text)[..12],
                record.particles,
                record.csv_sha256.chars().take(12).collect::<String>()
            );
        }
        return Ok((
            packing,
            FillInfo {
                reused_from_cache: true,
                ..record.fill
            },
        ));
    }
    let fr = silo::fill(spec, fill_spec, mat, &mut |p| ui.update(p))?;
    let info = FillInfo {
        friction: fill_spec.friction,
        wall_friction: fill_spec.wall_friction,
        settled: fr.settled,
        settle_time: fr.settle_time,
        relax_time: fill_spec.relax_time,
        kinetic_energy_per_particle: fr.kinetic_energy_per_particle,
        steps: fr.steps,
        cache_file: cache_file.display().to_string(),
        reused_from_cache: false,
        packing_file: None,
        packing_sha256: None,
    };
    let csv = packing_csv(&fr.particles);
    let record = CacheRecord {
        fill: info.clone(),
        particles: fr.particles.len(),
        csv_sha256: sha256_hex(&csv),
    };
    write_atomic(&cache_file, csv.as_bytes())?;
    write_atomic(
        &info_file,
        serde_json::to_string_pretty(&record)?.as_bytes(),
    )?;
    Ok((fr.particles, info))
}

/// `silo.packing`: the settled packing read from `path` (a particle CSV, a packing-cache
/// CSV or the last frame of a LAMMPS/LIGGGHTS dump) instead of a fill. Every particle must
/// lie inside the box and above the plate, and their number must be `silo.particles`.
fn imported_packing(
    case: &Case,
    spec: &SiloSpec,
    fill_spec: &FillSpec,
    path: &Path,
) -> Result<(Particles, FillInfo)> {
    let key = format!("{}: key `silo.packing` ({})", case.source, path.display());
    let bytes = std::fs::read(path).with_context(|| key.clone())?;
    let text = String::from_utf8_lossy(&bytes);
    let first = text.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
    let packing = if first.starts_with("ITEM:") {
        let frames =
            crate::backend::lammps_format::parse_dump(path, 1.0).with_context(|| key.clone())?;
        let f = frames.last().context("no frame")?;
        let mut p = Particles::default();
        for i in 0..f.len() {
            p.push(
                f.id[i],
                f.pos[i],
                f.vel[i],
                f.omega[i],
                f.radius[i],
                f.mass[i],
            );
        }
        p
    } else if first.trim() == PACKING_HEADER {
        parse_packing(path, &text).with_context(|| key.clone())?
    } else {
        crate::backend::explicit::read_particles_csv(path).with_context(|| key.clone())?
    };
    if packing.len() != spec.particles {
        bail!(
            "{key}: {} particles, but silo.particles = {}; fix: set silo.particles = {}",
            packing.len(),
            spec.particles,
            packing.len()
        );
    }
    let [wx, wy] = spec.width;
    for i in 0..packing.len() {
        let (x, a) = (packing.pos[i], packing.radius[i]);
        let inside = x.x > 0.0 && x.x < wx && x.y > 0.0 && x.y < wy && x.z > 0.5 * a;
        if !inside || !x.iter().all(|c| c.is_finite()) {
            bail!(
                "{key}: particle {} (row {}) at ({}, {}, {}) is outside the silo box [0, {wx}] x [0, {wy}] or below the plate; fix: give a packing of this case's box (lengths in d)",
                packing.id[i],
                i + 2,
                x.x,
                x.y,
                x.z
            );
        }
    }
    let info = FillInfo {
        friction: fill_spec.friction,
        wall_friction: fill_spec.wall_friction,
        settled: true,
        settle_time: 0.0,
        relax_time: 0.0,
        kinetic_energy_per_particle: 0.5
            * (0..packing.len())
                .map(|i| packing.mass[i] * packing.vel[i].norm_squared())
                .sum::<f64>()
            / packing.len() as f64,
        steps: 0,
        cache_file: String::new(),
        reused_from_cache: false,
        packing_file: Some(path.display().to_string()),
        packing_sha256: Some(crate::case::sha256_hex(&bytes)),
    };
    Ok((packing, info))
}

/// The `.json` beside a cached packing: the fill's bookkeeping, and the particle count and
/// SHA-256 of the CSV, so a cut or edited cache file is refused rather than used.
#[derive(Serialize, serde::Deserialize)]
struct CacheRecord {
    #[serde(flatten)]
    fill: FillInfo,
    particles: usize,
    csv_sha256: String,
}

fn read_cache_record(path: &Path) -> Option<CacheRecord> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

fn sha256_hex(text: &str) -> String {
    crate::case::sha256_hex(text.as_bytes())
}

/// Temporary files of writers that died (`.<name>.tmp<pid>` with no such process) in the
/// packing cache.
fn remove_stale_temporaries(dir: &Path) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(pid) = name
            .rsplit_once(".tmp")
            .filter(|_| name.starts_with('.'))
            .and_then(|(_, p)| p.parse::<u32>().ok())
        else {
            continue;
        };
        if !Path::new(&format!("/proc/{pid}")).exists() {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

fn run_silo<M: ContactModel>(case: &Case, opts: &RunOptions, pair: M, wall: M) -> Result<PathBuf> {
    let t_start = Instant::now();
    let (spec, fill_spec, mut dspec, _) = silo_specs(case);
    let mat = materials(case, pair, wall);
    let mut ui = ProgressUi::new(opts.quiet, &case.name);
    let (packing, fill_info) = settled_packing(case, opts, &spec, &fill_spec, &mat, &mut ui)?;
    let wall_fill = t_start.elapsed().as_secs_f64();
    let mut warnings = case.warnings.clone();
    if !fill_info.settled {
        warnings.push(format!(
            "fill did not reach kinetic energy {} per particle within silo.fill.max_time (ended at {:.2e}); raise silo.fill.max_time",
            fill_spec.ke_tol, fill_info.kinetic_energy_per_particle
        ));
    }
    let initial_mass: f64 = packing.mass.iter().sum();
    let t_est = beverloo_reduced(case, &spec)
        .map(|r| initial_mass / spec.reference_mass() / r)
        .unwrap_or(200.0);
    dspec.snapshot_interval = (t_est / 80.0).max(case.dt);
    let mut obs = SiloObservables::new(case, &spec);
    let mut snaps = Vec::new();
    let t_dis = Instant::now();
    let result = silo::discharge(
        &spec,
        &dspec,
        &packing,
        &mat,
        DischargeHooks {
            on_sample: &mut |f| obs.sample(f),
            on_snapshot: &mut |f| snaps.push(f.clone()),
            on_progress: &mut |p| ui.update(p),
        },
    )?;
    let wall_discharge = t_dis.elapsed().as_secs_f64();
    ui.finish();
    obs.snapshots = snaps;
    let run = SiloRun {
        backend: "native-dem",
        packing,
        fill: fill_info,
        events: result.events.iter().map(|e| (e.time, e.mass)).collect(),
        end_reason: result.end_reason,
        end_time: result.end_time,
        steps: result.steps,
        neighbor_rebuilds: Some(result.rebuilds),
        contact_selections: Some(result.selections),
        threads: rayon::current_num_threads(),
        wall_seconds_fill: wall_fill,
        wall_seconds_discharge: wall_discharge,
        particle_steps: result.particle_steps,
        observables: obs,
        warnings,
        extra: Default::default(),
        keep: Vec::new(),
    };
    write_silo_result(case, opts, &spec, run)
}
