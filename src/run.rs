//! Running a case on the native DEM backend and writing its result directory
//! `OUT/<case>/native-dem/` atomically (see `output::AtomicDir`).

use crate::analysis::ParticleFrame;
use crate::analysis::discharge::{
    DischargeCurve, RateFit, RateWindow, beverloo_rate, fit_discharge_rate,
};
use crate::analysis::fields::{SlabField, SlabGrid, SlabSums, box_solid_fraction};
use crate::case::{Case, Scene, default_discharge, default_fill};
use crate::dem::silo::{
    self, DischargeHooks, DischargeSpec, FillSpec, Materials, Progress, SiloSpec,
};
use crate::dem::{ContactModel, Particles, V3};
use crate::output::{AtomicDir, h5, svg, vtk, write_atomic};
use anyhow::{Context, Result, bail};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Version of the fill procedure; bump when it changes so stale cached packings are not used.
const PACKING_VERSION: u32 = 1;

/// Options of a run that are not physics.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub out: PathBuf,
    pub threads: usize,
    pub quiet: bool,
    /// Directory of cached settled packings.
    pub packing_cache: PathBuf,
    /// Command line, recorded in the summary.
    pub command: String,
}

#[derive(Clone, Debug, Serialize)]
pub struct Quantity {
    pub value: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stderr: Option<f64>,
    pub unit: String,
}

/// `summary.json` of a silo run. Field names are the contract with `compare` and `gate`.
#[derive(Clone, Debug, Serialize)]
pub struct SiloSummary {
    pub case: String,
    pub description: String,
    pub backend: String,
    pub program_version: String,
    pub case_hash: String,
    pub case_source: String,
    pub command: String,
    pub discharge_rate: Quantity,
    pub discharge_rate_si: Quantity,
    pub beverloo: Quantity,
    pub beverloo_si: Quantity,
    pub rate_fit: RateFit,
    pub particles_initial: usize,
    pub solid_fraction_initial: f64,
    pub solid_fraction_region: [[f64; 3]; 2],
    pub fill: FillInfo,
    pub discharge_time: f64,
    pub discharged_fraction: f64,
    pub end_reason: silo::EndReason,
    pub contact_model: String,
    pub collision_time: f64,
    pub dt: f64,
    pub steps: u64,
    pub neighbor_rebuilds: Option<u64>,
    pub threads: usize,
    pub wall_seconds: f64,
    pub wall_seconds_fill: f64,
    pub wall_seconds_discharge: f64,
    pub particle_steps_per_second: f64,
    pub snapshots: Vec<SnapshotInfo>,
    pub si_particle: String,
    pub warnings: Vec<String>,
    /// Backend-specific keys (e.g. `liggghts_version`, `deck`).
    #[serde(flatten)]
    pub extra: serde_json::Map<String, serde_json::Value>,
}

#[derive(Clone, Debug, Serialize, serde::Deserialize)]
pub struct FillInfo {
    pub friction: f64,
    pub wall_friction: f64,
    pub settled: bool,
    pub settle_time: f64,
    pub relax_time: f64,
    pub kinetic_energy_per_particle: f64,
    pub steps: u64,
    pub cache_file: String,
    pub reused_from_cache: bool,
}

#[derive(Clone, Debug, Serialize)]
pub struct SnapshotInfo {
    pub fraction_of_discharge_time: f64,
    pub time: f64,
    pub file: String,
}

/// SI conversions for the case's physical particle.
struct Si {
    /// Mass of the reference particle, g.
    mass_g: f64,
    /// sqrt(d/g), s.
    time_s: f64,
}

impl Si {
    fn of(case: &Case) -> Self {
        let p = &case.file.physical;
        let d_cm = p.diameter_mm * 0.1;
        let d_m = p.diameter_mm * 1e-3;
        Si {
            mass_g: p.density_g_cm3 * std::f64::consts::PI / 6.0 * d_cm.powi(3),
            time_s: (d_m / p.g_m_s2).sqrt(),
        }
    }
    /// (reduced mass rate, in reference-particle masses per sqrt(d/g)) -> g/s.
    fn rate(&self, r: f64) -> f64 {
        r * self.mass_g / self.time_s
    }
}

/// Specs of a silo case.
pub fn silo_specs(case: &Case) -> (SiloSpec, FillSpec, DischargeSpec, RateWindow) {
    let s = case.file.silo.as_ref().expect("validated");
    let p = case.file.particle();
    let f = s.fill.clone().unwrap_or_else(default_fill);
    let d = s.discharge.clone().unwrap_or_else(default_discharge);
    let spec = SiloSpec {
        width: s.width,
        height: s.height,
        orifice_shape: s.orifice_shape,
        orifice_size: s.orifice_size,
        particles: s.particles,
        diameter: p.diameter,
        diameter_spread: p.diameter_spread,
        density: p.density,
        seed: s.seed,
        removal_depth: s.removal_depth,
        skin: 0.3 * p.diameter,
    };
    let fill = FillSpec {
        friction: f.friction,
        wall_friction: f.wall_friction,
        min_time: f.min_time,
        max_time: f.max_time,
        ke_tol: f.kinetic_energy_tol,
        relax_time: f.relax_time,
    };
    let dis = DischargeSpec {
        max_time: d.max_time,
        stop_fraction: d.stop_fraction,
        stall_time: d.stall_time,
        sample_interval: d.sample_interval,
        snapshot_interval: 1.0, // set from the Beverloo estimate in run_silo
    };
    let rule = RateWindow {
        lo: d.rate_window[0],
        hi: d.rate_window[1],
        blocks: d.rate_blocks,
    };
    (spec, fill, dis, rule)
}

/// Contact models, frictions and time step of a case, for the silo scene.
pub fn materials<M: ContactModel>(case: &Case, pair: M, wall: M) -> Materials<M> {
    Materials {
        pair,
        wall,
        friction: case.file.contact.friction,
        wall_friction: case.file.wall.friction,
        dt: case.dt,
    }
}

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
        fill,
        friction: case.file.contact.friction,
        wall_friction: case.file.wall.friction,
        contact: format!("{:?}", case.contact),
        dt: case.dt,
    };
    use sha2::Digest;
    let h = sha2::Sha256::digest(serde_json::to_vec(&key).unwrap_or_default());
    h.iter().take(8).map(|b| format!("{b:02x}")).collect()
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

fn read_packing(path: &Path) -> Result<Particles> {
    let mut rdr = csv::Reader::from_path(path)
        .with_context(|| format!("reading packing {}", path.display()))?;
    let mut p = Particles::default();
    for (line, rec) in rdr.records().enumerate() {
        let rec = rec.with_context(|| format!("{}: row {}", path.display(), line + 2))?;
        let v: Vec<f64> = rec
            .iter()
            .map(|s| s.trim().parse::<f64>())
            .collect::<std::result::Result<_, _>>()
            .with_context(|| format!("{}: row {}: not a number", path.display(), line + 2))?;
        if v.len() != 12 {
            bail!(
                "{}: row {}: expected 12 columns ({PACKING_HEADER})",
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

/// A progress bar over simulated time, hidden with `--quiet`.
/// The progress bar every long run shows (hidden with `--quiet`), prefixed by the case.
pub fn progress_bar(quiet: bool, case: &str) -> indicatif::ProgressBar {
    let bar = if quiet {
        indicatif::ProgressBar::hidden()
    } else {
        let b = indicatif::ProgressBar::new(1000);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{prefix:>18} {wide_bar} {msg} [{elapsed_precise}, eta {eta}]",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        );
        b
    };
    bar.set_prefix(case.to_string());
    bar
}

pub struct ProgressUi {
    bar: indicatif::ProgressBar,
    phase: &'static str,
}

impl ProgressUi {
    pub fn new(quiet: bool, case: &str) -> Self {
        ProgressUi {
            bar: progress_bar(quiet, case),
            phase: "",
        }
    }
    pub fn update(&mut self, p: Progress) {
        if p.phase != self.phase {
            self.phase = p.phase;
            self.bar.reset();
            self.bar.set_length((p.end_time * 100.0).max(1.0) as u64);
        }
        self.bar.set_position((p.time * 100.0) as u64);
        self.bar.set_message(format!(
            "{} t={:.1} particles={}",
            p.phase, p.time, p.particles
        ));
    }
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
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
            crate::explicit::run_particles(case, opts, pair, wall)
        }),
    })
}

/// Samples of the observables at one analysis frame.
struct Sample {
    time: f64,
    midplane: SlabSums,
    profile: SlabSums,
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
    let key = packing_key(case, spec, fill_spec);
    let cache_file = opts.packing_cache.join(format!("packing-{key}.csv"));
    let info_file = opts.packing_cache.join(format!("packing-{key}.json"));
    if cache_file.is_file() && info_file.is_file() {
        let info: FillInfo = serde_json::from_str(&std::fs::read_to_string(&info_file)?)
            .with_context(|| format!("reading {}", info_file.display()))?;
        return Ok((
            read_packing(&cache_file)?,
            FillInfo {
                reused_from_cache: true,
                ..info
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
    };
    write_atomic(&cache_file, packing_csv(&fr.particles).as_bytes())?;
    write_atomic(&info_file, serde_json::to_string_pretty(&info)?.as_bytes())?;
    Ok((fr.particles, info))
}

/// Observables sampled during a discharge: the same code for every particle backend.
pub struct SiloObservables {
    grid: SlabGrid,
    pgrid: SlabGrid,
    samples: Vec<Sample>,
    snapshots: Vec<ParticleFrame>,
}

impl SiloObservables {
    pub fn new(case: &Case, spec: &SiloSpec) -> Self {
        let h = case.file.output.bin;
        let mid = 0.5 * spec.width[1];
        let grid = SlabGrid::covering(
            (0.0, spec.width[0]),
            h,
            (0.0, spec.height),
            h,
            (mid - 0.5 * h, mid + 0.5 * h),
        );
        // Figure 7b: a 2 d thick layer centred `profile_height` above the plate, in the
        // 2 d thick midplane slab.
        let pz = case.file.output.profile_height;
        let pgrid = SlabGrid::covering(
            (0.0, spec.width[0]),
            case.file.output.profile_bin,
            (pz - 1.0, pz + 1.0),
            2.0,
            (mid - 1.0, mid + 1.0),
        );
        SiloObservables {
            grid,
            pgrid,
            samples: Vec::new(),
            snapshots: Vec::new(),
        }
    }
    /// The y range of particles the analysis reads (a backend may dump only these).
    pub fn slab_y(&self) -> (f64, f64) {
        (
            self.grid.y_lo.min(self.pgrid.y_lo),
            self.grid.y_hi.max(self.pgrid.y_hi),
        )
    }
    /// An analysis frame (midplane field and outlet profile).
    pub fn sample(&mut self, f: &ParticleFrame) {
        let mut midplane = SlabSums::new(self.grid);
        midplane.accumulate(f);
        let mut profile = SlabSums::new(self.pgrid);
        profile.accumulate(f);
        self.samples.push(Sample {
            time: f.time,
            midplane,
            profile,
        });
    }
    /// A candidate snapshot for the T_d fractions of `output.snapshots`.
    pub fn snapshot(&mut self, f: &ParticleFrame) {
        self.snapshots.push(f.clone());
    }
}

/// What a particle backend hands to the shared analysis and writer.
pub struct SiloRun {
    pub backend: &'static str,
    /// The packing at the opening.
    pub packing: Particles,
    pub fill: FillInfo,
    /// Removal events: (time since opening, mass).
    pub events: Vec<(f64, f64)>,
    pub end_reason: silo::EndReason,
    pub end_time: f64,
    pub steps: u64,
    pub neighbor_rebuilds: Option<u64>,
    pub threads: usize,
    pub wall_seconds_fill: f64,
    pub wall_seconds_discharge: f64,
    pub particle_steps: u64,
    pub observables: SiloObservables,
    pub warnings: Vec<String>,
    /// Backend-specific summary keys (e.g. the LIGGGHTS version).
    pub extra: serde_json::Map<String, serde_json::Value>,
    /// Files to keep beside the result (deck, log), copied under their names.
    pub keep: Vec<PathBuf>,
}

/// Beverloo's rate for the case, in reference-particle masses per sqrt(d/g).
pub fn beverloo_reduced(case: &Case, spec: &SiloSpec) -> Option<f64> {
    let bev = &case.file.beverloo;
    beverloo_rate(
        bev.c,
        bev.k,
        bev.bulk_fraction * spec.density,
        1.0,
        spec.orifice_size,
        spec.diameter,
    )
    .map(|r| r / spec.reference_mass())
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

/// The shared analysis and writer of every particle backend: fits the rate, averages the
/// fields over the rate window, and writes `OUT/<case>/<backend>/` atomically.
pub fn write_silo_result(
    case: &Case,
    opts: &RunOptions,
    spec: &SiloSpec,
    run: SiloRun,
) -> Result<PathBuf> {
    let (_, _, _, rule) = silo_specs(case);
    let mut warnings = run.warnings;
    let packing = &run.packing;
    // Core solid fraction: 3 d from the side walls and plate, 3 d below the free surface.
    let frame0 = ParticleFrame::from(packing);
    let mut zs: Vec<f64> = packing.pos.iter().map(|x| x.z).collect();
    zs.sort_by(f64::total_cmp);
    let surface = zs
        .get(zs.len().saturating_sub(1 + zs.len() / 100))
        .copied()
        .unwrap_or(0.0);
    let region = [
        [3.0, 3.0, 3.0],
        [
            spec.width[0] - 3.0,
            spec.width[1] - 3.0,
            (surface - 3.0).max(4.0),
        ],
    ];
    let solid_fraction = box_solid_fraction(&frame0, region[0], region[1]);
    let m_ref = spec.reference_mass();
    let bev_rate = beverloo_reduced(case, spec);
    let initial_mass: f64 = packing.mass.iter().sum();
    let curve = DischargeCurve::from_events(run.events.iter().copied());
    let fit = fit_discharge_rate(&curve, initial_mass, rule).map_err(|e| {
        let arrested = if run.end_reason == silo::EndReason::Stalled {
            format!(
                "; the flow arrested at t = {:.1} (nothing left for a whole stall_time: an arch over the orifice?)",
                curve.time.last().copied().unwrap_or(0.0)
            )
        } else {
            String::new()
        };
        anyhow::anyhow!("{} ({}): {e}{arrested}", case.source, run.backend)
    })?;
    let obs = &run.observables;
    let mut mid_sum = SlabSums::new(obs.grid);
    let mut prof_sum = SlabSums::new(obs.pgrid);
    for s in obs
        .samples
        .iter()
        .filter(|s| s.time >= fit.t_start && s.time <= fit.t_end)
    {
        add_sums(&mut mid_sum, &s.midplane);
        add_sums(&mut prof_sum, &s.profile);
    }
    let midplane = mid_sum.field();
    let profile = prof_sum.field();
    let discharge_time = match run.end_reason {
        silo::EndReason::Stalled => curve.time.last().copied().unwrap_or(run.end_time),
        _ => run.end_time,
    };
    if run.end_reason != silo::EndReason::Stalled && run.end_reason != silo::EndReason::Empty {
        warnings.push(format!(
            "discharge ended by {:?} at t = {:.1}, before the flow stopped: T_d (and the snapshot times) refer to this shortened run",
            run.end_reason, run.end_time
        ));
    }
    let si = Si::of(case);
    // Write everything into OUT/<case>/<backend>.partial, then rename.
    let dir = AtomicDir::create(&opts.out.join(&case.name).join(run.backend))?;
    write_discharge_csv(&dir.path("discharge.csv"), &curve, initial_mass)?;
    write_field_csv(&dir.path("midplane_velocity.csv"), &midplane)?;
    write_field_csv(&dir.path("outlet_profile.csv"), &profile)?;
    std::fs::write(dir.path("midplane.vti"), vtk::slab_field_vti(&midplane))?;
    h5::write_fields(
        &dir.path("fields.h5"),
        &curve,
        initial_mass,
        &midplane,
        &profile,
        &[
            ("case", case.name.clone()),
            ("backend", run.backend.into()),
            ("case_hash", case.hash.clone()),
        ],
    )
    .map_err(|e| anyhow::anyhow!("writing fields.h5: {e}"))?;
    let snapshots = write_snapshots(
        &dir,
        &obs.snapshots,
        discharge_time,
        &case.file.output.snapshots,
    )?;
    write_plots(
        &dir,
        case,
        run.backend,
        &curve,
        initial_mass,
        &fit,
        bev_rate,
        m_ref,
        &midplane,
        &profile,
    )?;
    std::fs::write(
        dir.path("case.toml"),
        toml::to_string(&case.file).unwrap_or_default(),
    )?;
    for f in &run.keep {
        if let Some(name) = f.file_name() {
            std::fs::copy(f, dir.path(&name.to_string_lossy()))
                .with_context(|| format!("keeping {}", f.display()))?;
        }
    }
    let summary = SiloSummary {
        case: case.name.clone(),
        description: case.file.description.clone(),
        backend: run.backend.into(),
        program_version: env!("CARGO_PKG_VERSION").into(),
        case_hash: case.hash.clone(),
        case_source: case.source.clone(),
        command: opts.command.clone(),
        discharge_rate: Quantity {
            value: fit.value / m_ref,
            stderr: Some(fit.stderr / m_ref),
            unit: "particles/sqrt(d/g)".into(),
        },
        discharge_rate_si: Quantity {
            value: si.rate(fit.value / m_ref),
            stderr: Some(si.rate(fit.stderr / m_ref)),
            unit: "g/s".into(),
        },
        beverloo: Quantity {
            value: bev_rate.unwrap_or(0.0),
            stderr: None,
            unit: "particles/sqrt(d/g)".into(),
        },
        beverloo_si: Quantity {
            value: si.rate(bev_rate.unwrap_or(0.0)),
            stderr: None,
            unit: "g/s".into(),
        },
        rate_fit: fit,
        particles_initial: packing.len(),
        solid_fraction_initial: solid_fraction,
        solid_fraction_region: region,
        fill: run.fill,
        discharge_time,
        discharged_fraction: curve.total() / initial_mass,
        end_reason: run.end_reason,
        contact_model: case.contact.pair.name().into(),
        collision_time: case.contact.collision_time,
        dt: case.dt,
        steps: run.steps,
        neighbor_rebuilds: run.neighbor_rebuilds,
        threads: run.threads,
        wall_seconds: run.wall_seconds_fill + run.wall_seconds_discharge,
        wall_seconds_fill: run.wall_seconds_fill,
        wall_seconds_discharge: run.wall_seconds_discharge,
        particle_steps_per_second: run.particle_steps as f64 / run.wall_seconds_discharge.max(1e-9),
        snapshots,
        si_particle: format!(
            "{} mm, {} g/cm3, g = {} m/s2",
            case.file.physical.diameter_mm,
            case.file.physical.density_g_cm3,
            case.file.physical.g_m_s2
        ),
        warnings,
        extra: run.extra,
    };
    std::fs::write(
        dir.path("summary.json"),
        serde_json::to_string_pretty(&summary)?,
    )?;
    Ok(dir.commit()?)
}

pub(crate) fn add_sums(acc: &mut SlabSums, s: &SlabSums) {
    for b in 0..acc.mass.len() {
        acc.mass[b] += s.mass[b];
        acc.volume[b] += s.volume[b];
        for ax in 0..3 {
            acc.momentum[b][ax] += s.momentum[b][ax];
        }
    }
    acc.frames += s.frames;
}

pub(crate) fn write_discharge_csv(path: &Path, curve: &DischargeCurve, m0: f64) -> Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    // one row per removal event (native: one particle; LIGGGHTS: one thermo interval)
    w.write_record([
        "time_sqrt_d_g",
        "discharged_mass_fraction",
        "discharged_mass_m",
    ])?;
    w.write_record(["0", "0", "0"])?;
    for (t, m) in curve.time.iter().zip(&curve.mass) {
        w.write_record([t.to_string(), (m / m0).to_string(), m.to_string()])?;
    }
    w.flush()?;
    Ok(())
}

pub(crate) fn write_field_csv(path: &Path, f: &SlabField) -> Result<()> {
    let mut w = csv::Writer::from_path(path)?;
    w.write_record(["x_d", "z_d", "vx", "vy", "vz", "speed", "solid_fraction"])?;
    let (xs, zs, sp) = (f.grid.x_centres(), f.grid.z_centres(), f.speed());
    for (k, z) in zs.iter().enumerate() {
        for (i, x) in xs.iter().enumerate() {
            let b = k * f.grid.nx + i;
            let v = f.vel[b];
            w.write_record(
                [x, z, &v[0], &v[1], &v[2], &sp[b], &f.solid_fraction[b]].map(|x| x.to_string()),
            )?;
        }
    }
    w.flush()?;
    Ok(())
}

fn write_snapshots(
    dir: &AtomicDir,
    snaps: &[ParticleFrame],
    t_d: f64,
    fractions: &[f64],
) -> Result<Vec<SnapshotInfo>> {
    std::fs::create_dir_all(dir.path("snapshots"))?;
    let mut out = Vec::new();
    let mut pvd = Vec::new();
    for &frac in fractions {
        let target = frac * t_d;
        let Some(f) = snaps
            .iter()
            .min_by(|a, b| (a.time - target).abs().total_cmp(&(b.time - target).abs()))
        else {
            continue;
        };
        let file = format!(
            "snapshots/particles_{:04}.vtp",
            (frac * 1000.0).round() as u32
        );
        std::fs::write(dir.path(&file), vtk::particles_vtp(f))?;
        pvd.push((f.time, file.clone()));
        out.push(SnapshotInfo {
            fraction_of_discharge_time: frac,
            time: f.time,
            file,
        });
    }
    std::fs::write(dir.path("snapshots.pvd"), vtk::pvd(&pvd))?;
    Ok(out)
}

#[allow(clippy::too_many_arguments)]
fn write_plots(
    dir: &AtomicDir,
    case: &Case,
    backend: &str,
    curve: &DischargeCurve,
    m0: f64,
    fit: &RateFit,
    bev_rate: Option<f64>,
    m_ref: f64,
    midplane: &SlabField,
    profile: &SlabField,
) -> Result<()> {
    let frac: Vec<f64> = curve.mass.iter().map(|m| m / m0).collect();
    let fit_x = [fit.t_start, fit.t_end];
    let fit_y = [
        fit.fraction_start,
        fit.fraction_start + fit.value * (fit.t_end - fit.t_start) / m0,
    ];
    let bev_x = [fit.t_start, fit.t_end];
    let bev_y = bev_rate.map(|r| {
        [
            fit.fraction_start,
            fit.fraction_start + r * m_ref * (fit.t_end - fit.t_start) / m0,
        ]
    });
    let mut series = vec![
        svg::Series {
            label: backend,
            x: &curve.time,
            y: &frac,
            dashed: false,
        },
        svg::Series {
            label: "fitted rate (window)",
            x: &fit_x,
            y: &fit_y,
            dashed: true,
        },
    ];
    if let Some(by) = bev_y.as_ref() {
        series.push(svg::Series {
            label: "Beverloo slope",
            x: &bev_x,
            y: by,
            dashed: true,
        });
    }
    std::fs::write(
        dir.path("discharge.svg"),
        svg::line_chart(
            &format!("{}: discharged mass (paper Fig. 2/4/5)", case.name),
            "t / sqrt(d/g)",
            "m_d / m_0",
            &series,
        ),
    )?;
    let g = &midplane.grid;
    std::fs::write(
        dir.path("midplane_speed.svg"),
        svg::heat_map(
            &format!(
                "{}: midplane |v| during steady discharge (paper Fig. 3)",
                case.name
            ),
            "|v| / sqrt(g d)",
            g.nx,
            g.nz,
            (g.x0, g.x0 + g.nx as f64 * g.dx),
            (g.z0, g.z0 + g.nz as f64 * g.dz),
            &midplane.speed(),
        ),
    )?;
    let px = profile.grid.x_centres();
    let pv: Vec<f64> = profile.vel.iter().map(|v| v[2]).collect();
    std::fs::write(
        dir.path("outlet_profile.svg"),
        svg::line_chart(
            &format!(
                "{}: v_z at {} d above the orifice (paper Fig. 7b)",
                case.name, case.file.output.profile_height
            ),
            "x / d",
            "v_z / sqrt(g d)",
            &[svg::Series {
                label: backend,
                x: &px,
                y: &pv,
                dashed: false,
            }],
        ),
    )?;
    Ok(())
}
