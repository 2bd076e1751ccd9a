//! The particle observable pipeline: native DEM frames and LIGGGHTS dumps go through
//! exactly this code (midplane field, outlet profile, rate fit, snapshots, plots).

use super::summary::{ParticleSummary, SceneSummary, Summary};
use super::{
    DischargeFiles, FillInfo, Quantity, SnapshotInfo, add_sums, commit_result,
    write_bin_columns_csv, write_discharge_files,
};
use crate::analysis::ParticleFrame;
use crate::analysis::discharge::{DischargeCurve, RateFit, beverloo_rate, fit_discharge_rate};
use crate::analysis::fields::{SlabField, SlabGrid, SlabSums, box_solid_fraction};
use crate::analysis::particle_stress::{
    StressAverage, StressFrame, average_stress, bin_stress, pressure,
};
use crate::analysis::strain_rate::{StrainRateField, k_star, strain_rate};
use crate::case::{Case, silo_specs};
use crate::dem::Particles;
use crate::dem::silo::{self, SiloSpec};
use crate::options::RunOptions;
use crate::output::{AtomicDir, stl, svg, vtk};
use anyhow::{Context, Result};
use std::path::PathBuf;

/// SI conversions for the case's physical particle.
struct Si {
    /// Mass of the reference particle, g.
    mass_g: f64,
    /// sqrt(d/g), s.
    time_s: f64,
    /// d, m.
    d_m: f64,
    /// g, m/s².
    g: f64,
}

impl Si {
    fn of(case: &Case) -> Self {
        let p = &case.file.physical;
        let d_cm = p.diameter_mm * 0.1;
        let d_m = p.diameter_mm * 1e-3;
        Si {
            mass_g: p.density_g_cm3 * std::f64::consts::PI / 6.0 * d_cm.powi(3),
            time_s: (d_m / p.g_m_s2).sqrt(),
            d_m,
            g: p.g_m_s2,
        }
    }
    /// Reduced stress (reduced mass g / d², the reference particle of reduced mass `m_ref`)
    /// -> Pa.
    fn stress_pa(&self, s: f64, m_ref: f64) -> f64 {
        s * (self.mass_g * 1e-3 / m_ref) * self.g / (self.d_m * self.d_m)
    }
    /// Reduced granular temperature (g d) -> m²/s².
    fn theta_si(&self, t: f64) -> f64 {
        t * self.g * self.d_m
    }
    /// (reduced mass rate, in reference-particle masses per sqrt(d/g)) -> g/s.
    fn rate(&self, r: f64) -> f64 {
        r * self.mass_g / self.time_s
    }
}

/// Samples of the observables at one analysis frame.
struct Sample {
    time: f64,
    midplane: SlabSums,
    /// The slabs of the midplane grid centred one bin below and above it in y (for
    /// ∂u/∂y of the strain rate).
    neighbours: [SlabSums; 2],
    profile: SlabSums,
    /// The midplane stress of the frame, where the backend reported its contacts.
    stress: Option<StressFrame>,
}
/// Observables sampled during a discharge: the same code for every particle backend.
pub struct SiloObservables {
    grid: SlabGrid,
    /// `grid` shifted by −h and +h in y.
    neighbour_grids: [SlabGrid; 2],
    pgrid: SlabGrid,
    samples: Vec<Sample>,
    /// Candidate snapshots for the T_d fractions of `output.snapshots`.
    pub snapshots: Vec<ParticleFrame>,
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
        let shifted = |dy: f64| SlabGrid {
            y_lo: grid.y_lo + dy,
            y_hi: grid.y_hi + dy,
            ..grid
        };
        SiloObservables {
            neighbour_grids: [shifted(-h), shifted(h)],
            grid,
            pgrid,
            samples: Vec::new(),
            snapshots: Vec::new(),
        }
    }
    /// The midplane grid (the comparison grid of every backend).
    pub fn midplane_grid(&self) -> SlabGrid {
        self.grid
    }
    /// The y range of particles the analysis reads (a backend may dump only these).
    pub fn slab_y(&self) -> (f64, f64) {
        (
            self.neighbour_grids[0].y_lo.min(self.pgrid.y_lo),
            self.neighbour_grids[1].y_hi.max(self.pgrid.y_hi),
        )
    }
    /// An analysis frame (midplane field and outlet profile).
    pub fn sample(&mut self, f: &ParticleFrame) {
        let mut midplane = SlabSums::new(self.grid);
        midplane.accumulate(f);
        let mut profile = SlabSums::new(self.pgrid);
        profile.accumulate(f);
        let stress = f.contacts.as_ref().map(|c| bin_stress(self.grid, f, c));
        let neighbours = self.neighbour_grids.map(|g| {
            let mut s = SlabSums::new(g);
            s.accumulate(f);
            s
        });
        self.samples.push(Sample {
            time: f.time,
            midplane,
            neighbours,
            profile,
            stress,
        });
    }
    /// The samples inside the rate window of `fit`.
    fn in_window<'a>(&'a self, fit: &'a RateFit) -> impl Iterator<Item = &'a Sample> + 'a {
        self.samples
            .iter()
            .filter(|s| s.time >= fit.t_start && s.time <= fit.t_end)
    }
    /// The midplane stress averaged over the samples in the rate window (None when the
    /// backend reported no contacts), with `blocks` batches for its standard errors.
    pub fn average_stress(&self, fit: &RateFit, blocks: usize) -> Option<StressAverage> {
        let frames: Vec<&StressFrame> = self
            .in_window(fit)
            .filter_map(|s| s.stress.as_ref())
            .collect();
        (!frames.is_empty()).then(|| average_stress(&frames, self.grid.nx * self.grid.nz, blocks))
    }
    /// The midplane field and outlet profile averaged over the samples in the rate window.
    pub fn average(&self, fit: &RateFit) -> (SlabField, SlabField) {
        let mut mid_sum = SlabSums::new(self.grid);
        let mut prof_sum = SlabSums::new(self.pgrid);
        for s in self.in_window(fit) {
            add_sums(&mut mid_sum, &s.midplane);
            add_sums(&mut prof_sum, &s.profile);
        }
        (mid_sum.field(), prof_sum.field())
    }
    /// The batch-means standard error of the outlet profile's v_z per bin over the rate
    /// window (`blocks` batches), sqrt(g d).
    pub fn profile_vz_stderr(&self, fit: &RateFit, blocks: usize) -> Vec<f64> {
        let frames: Vec<&SlabSums> = self.in_window(fit).map(|s| &s.profile).collect();
        crate::analysis::fields::batch_stderr_of_vz(&frames, blocks)
    }
    /// The mean strain rate of the midplane field averaged over the rate window.
    /// `midplane` is the window's midplane field ([`Self::average`]).
    pub fn average_strain_rate(&self, fit: &RateFit, midplane: &SlabField) -> StrainRateField {
        let mut sums = self.neighbour_grids.map(SlabSums::new);
        for s in self.in_window(fit) {
            for (acc, n) in sums.iter_mut().zip(&s.neighbours) {
                add_sums(acc, n);
            }
        }
        let [below, above] = sums.map(|s| s.field());
        strain_rate(midplane, &below, &above, self.grid.y_hi - self.grid.y_lo)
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
    /// Contact-list selections between rebuilds (native: `silo.contact_skin`).
    pub contact_selections: Option<u64>,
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
/// A discharge that stopped (nothing left the orifice for a whole `stall_time`: an arch
/// over it) before the rate window was reached: an outcome with its time and discharged
/// fraction, not a result with a rate.
#[derive(Debug, thiserror::Error)]
#[error(
    "{case} ({backend}): the flow arrested at t = {time:.1} sqrt(d/g) with {:.1} % of the mass discharged (nothing left the orifice for a whole silo.discharge.stall_time: an arch over the orifice); no rate: {fit_error}",
    100.0 * fraction
)]
pub struct FlowArrested {
    pub case: String,
    pub backend: String,
    /// Time of the last discharged particle after the opening, sqrt(d/g).
    pub time: f64,
    /// Mass fraction discharged.
    pub fraction: f64,
    pub fit_error: String,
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
    let packing = &run.packing;
    let (solid_fraction, region) = core_solid_fraction(packing, spec);
    let m_ref = spec.reference_mass();
    let bev_rate = beverloo_reduced(case, spec);
    let initial_mass: f64 = packing.mass.iter().sum();
    let curve = DischargeCurve::from_events(run.events.iter().copied());
    let fit = fit_discharge_rate(&curve, initial_mass, rule).map_err(|e| {
        if run.end_reason == silo::EndReason::Stalled {
            let discharged: f64 = run.events.iter().map(|e| e.1).sum();
            anyhow::Error::new(FlowArrested {
                case: case.source.clone(),
                backend: run.backend.to_string(),
                time: curve.time.last().copied().unwrap_or(0.0),
                fraction: discharged / initial_mass,
                fit_error: e.to_string(),
            })
        } else {
            anyhow::anyhow!("{} ({}): {e}", case.source, run.backend)
        }
    })?;
    let (midplane, profile) = run.observables.average(&fit);
    let profile_vz_stderr = run.observables.profile_vz_stderr(&fit, rule.blocks);
    let si = Si::of(case);
    let strain = run.observables.average_strain_rate(&fit, &midplane);
    let kn = match case.contact.pair {
        crate::case::ContactLaw::Linear(_) => case.file.contact.kn,
        _ => None,
    };
    let stress = run
        .observables
        .average_stress(&fit, rule.blocks)
        .map(|a| MidplaneStress::in_si(&a, &strain, &midplane, &si, m_ref, kn, spec));
    let discharge_time = match run.end_reason {
        silo::EndReason::Stalled => curve.time.last().copied().unwrap_or(run.end_time),
        _ => run.end_time,
    };
    let mut warnings = run.warnings.clone();
    if run.end_reason != silo::EndReason::Stalled && run.end_reason != silo::EndReason::Empty {
        warnings.push(format!(
            "discharge ended by {:?} at t = {:.1}, before the flow stopped: T_d (and the snapshot times) refer to this shortened run",
            run.end_reason, run.end_time
        ));
    }
    // Write everything into OUT/<case>/<backend>.partial, then rename.
    let dir = AtomicDir::create(&opts.out.join(&case.name).join(run.backend))?;
    let case_toml = toml::to_string(&case.file).unwrap_or_default();
    write_discharge_files(
        &dir,
        &DischargeFiles {
            curve: &curve,
            initial_mass,
            midplane: &midplane,
            profile: &profile,
            profile_vz_stderr: &profile_vz_stderr,
            midplane_extra: &stress.as_ref().map(|s| s.columns()).unwrap_or_default(),
            fit: &fit,
            case_toml: &case_toml,
            attrs: [
                ("case", case.name.clone()),
                ("backend", run.backend.into()),
                ("case_hash", case.hash.clone()),
            ],
        },
    )?;
    if let Some(st) = &stress {
        write_bin_columns_csv(
            &dir.path("midplane_stress.csv"),
            &midplane.grid,
            &st.columns(),
        )?;
    }
    let snapshots = write_snapshots(
        &dir,
        &run.observables.snapshots,
        discharge_time,
        &case.file.output.snapshots,
    )?;
    write_figure3(
        &dir,
        case,
        spec,
        &midplane.grid,
        &run.observables.snapshots,
        &snapshots,
    )?;
    let orifice = spec.orifice();
    dir.write(
        "walls.vtp",
        vtk::polygons_vtp(
            &stl::silo_wall_polygons(spec.width, spec.height, Some(&orifice)),
            &stl::SILO_WALL_NAMES,
        ),
    )?;
    let fit_label = format!(
        "fit {:.3} ± {:.3} g/s\n({:.3} ± {:.3} particles/sqrt(d/g))",
        si.rate(fit.value / m_ref),
        si.rate(fit.stderr / m_ref),
        fit.value / m_ref,
        fit.stderr / m_ref
    );
    write_plots(
        &dir,
        case,
        run.backend,
        &fit_label,
        &curve,
        initial_mass,
        &fit,
        bev_rate,
        m_ref,
        &midplane,
        &profile,
        &profile_vz_stderr,
    )?;
    for f in &run.keep {
        if let Some(name) = f.file_name() {
            std::fs::copy(f, dir.path(&name.to_string_lossy()))
                .with_context(|| format!("keeping {}", f.display()))?;
        }
    }
    let summary = Summary {
        case: case.name.clone(),
        description: case.file.description.clone(),
        backend: run.backend.into(),
        program_version: env!("CARGO_PKG_VERSION").into(),
        case_hash: case.hash.clone(),
        case_source: case.source.clone(),
        command: opts.command.clone(),
        discharge_rate: Quantity::with_stderr(
            fit.value / m_ref,
            fit.stderr / m_ref,
            "particles/sqrt(d/g)",
        ),
        discharge_rate_si: Quantity::with_stderr(
            si.rate(fit.value / m_ref),
            si.rate(fit.stderr / m_ref),
            "g/s",
        ),
        beverloo: Quantity::exact(bev_rate.unwrap_or(0.0), "particles/sqrt(d/g)"),
        beverloo_si: Quantity::exact(si.rate(bev_rate.unwrap_or(0.0)), "g/s"),
        rate_fit: fit,
        solid_fraction_initial: solid_fraction,
        discharge_time,
        discharged_fraction: curve.total() / initial_mass,
        steps: run.steps,
        threads: run.threads,
        wall_seconds: run.wall_seconds_fill + run.wall_seconds_discharge,
        warnings,
        pooled_runs: Vec::new(),
        scene: SceneSummary::Particles(particle_summary(case, run, snapshots, region)),
    };
    commit_result(dir, case_toml, &summary)
}

/// The DEM midplane stress in SI units, in the column order of `midplane_stress.csv`.
struct MidplaneStress {
    /// One value per bin for each of [`DEM_STRESS_COLUMNS`].
    values: Vec<Vec<f64>>,
}

/// The columns of a DEM `midplane_stress.csv` after x_d, z_d: the continuum backends'
/// first seven (so `compare` reads both), then what only the DEM has: Θ, coordination, the
/// six standard errors, and the local state of the regime map (`analysis::strain_rate`).
pub(crate) const DEM_STRESS_COLUMNS: [&str; 24] = [
    "sigma_xx",
    "sigma_yy",
    "sigma_zz",
    "sigma_xy",
    "sigma_xz",
    "sigma_yz",
    "pressure",
    "theta",
    "coordination",
    "sigma_xx_stderr",
    "sigma_yy_stderr",
    "sigma_zz_stderr",
    "sigma_xy_stderr",
    "sigma_xz_stderr",
    "sigma_yz_stderr",
    "solid_fraction",
    "gamma_dot_xx",
    "gamma_dot_yy",
    "gamma_dot_zz",
    "gamma_dot_xy",
    "gamma_dot_xz",
    "gamma_dot_yz",
    "shear_rate",
    "k_star",
];

impl MidplaneStress {
    fn in_si(
        a: &StressAverage,
        strain: &StrainRateField,
        field: &SlabField,
        si: &Si,
        m_ref: f64,
        kn: Option<f64>,
        spec: &SiloSpec,
    ) -> MidplaneStress {
        let pa = |v: f64| si.stress_pa(v, m_ref);
        let per_s = |v: f64| v / si.time_s;
        let mut values: Vec<Vec<f64>> = (0..6)
            .map(|k| a.sigma.iter().map(|s| pa(s[k])).collect())
            .collect();
        values.push(a.sigma.iter().map(|s| pa(pressure(s))).collect());
        values.push(a.theta.iter().map(|t| si.theta_si(*t)).collect());
        values.push(a.coordination.clone());
        values.extend((0..6).map(|k| a.sigma_stderr.iter().map(|s| pa(s[k])).collect()));
        values.push(field.solid_fraction.clone());
        values.extend((0..6).map(|k| strain.rate.iter().map(|g| per_s(g[k])).collect()));
        values.push(strain.shear_rate.iter().map(|g| per_s(*g)).collect());
        values.push(
            strain
                .shear_rate
                .iter()
                .map(|g| kn.map_or(f64::NAN, |kn| k_star(kn, spec.density, spec.diameter, *g)))
                .collect(),
        );
        MidplaneStress { values }
    }
    fn columns(&self) -> Vec<(&'static str, &[f64])> {
        DEM_STRESS_COLUMNS
            .iter()
            .zip(&self.values)
            .map(|(n, v)| (*n, v.as_slice()))
            .collect()
    }
}

/// Core solid fraction of a packing and its box: 3 d from the side walls and plate, 3 d
/// below the free surface (the 99th percentile of the particle heights).
fn core_solid_fraction(packing: &Particles, spec: &SiloSpec) -> (f64, [[f64; 3]; 2]) {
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
    (box_solid_fraction(&frame0, region[0], region[1]), region)
}

/// What only a particle result reports.
fn particle_summary(
    case: &Case,
    run: SiloRun,
    snapshots: Vec<SnapshotInfo>,
    region: [[f64; 3]; 2],
) -> ParticleSummary {
    ParticleSummary {
        particles_initial: run.packing.len(),
        solid_fraction_region: region,
        fill: run.fill,
        end_reason: run.end_reason,
        contact_model: case.contact.pair.name().into(),
        collision_time: case.contact.collision_time,
        dt: case.dt,
        neighbor_rebuilds: run.neighbor_rebuilds,
        contact_selections: run.contact_selections,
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
        extra: run.extra,
    }
}

/// Figure 3: the midplane speed of each snapshot (one frame, the 2 d slab binned on the
/// midplane grid, bins with ν < 0.05 masked), one heat map per snapshot time,
/// `figure3_<frac>.svg` (each on its own colour scale, as the paper's panels).
fn write_figure3(
    dir: &AtomicDir,
    case: &Case,
    spec: &SiloSpec,
    grid: &SlabGrid,
    frames: &[ParticleFrame],
    snapshots: &[SnapshotInfo],
) -> Result<()> {
    for s in snapshots {
        let Some(f) = frames.iter().find(|f| f.time == s.time) else {
            continue;
        };
        let mut sums = SlabSums::new(*grid);
        sums.accumulate(f);
        let field = sums.field();
        let svg = svg::heat_map(&speed_map(
            &format!(
                "{}: midplane |v| at t = {:.3} T_d (paper Fig. 3)",
                case.name, s.fraction_of_discharge_time
            ),
            &masked_speed(&field),
            &field,
            spec,
        ));
        dir.write(
            &format!(
                "figure3_{:04}.svg",
                (s.fraction_of_discharge_time * 1000.0).round() as u32
            ),
            svg,
        )?;
    }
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
        dir.write(&file, vtk::particles_vtp(f))?;
        pvd.push((f.time, file.clone()));
        out.push(SnapshotInfo {
            fraction_of_discharge_time: frac,
            time: f.time,
            file,
        });
    }
    dir.write("snapshots.pvd", vtk::pvd(&pvd))?;
    Ok(out)
}

/// A midplane speed map (Figure 3) of `values` on `field`'s grid with the orifice marked.
fn speed_map<'a>(
    title: &'a str,
    values: &'a [f64],
    field: &SlabField,
    spec: &SiloSpec,
) -> svg::HeatMap<'a> {
    let g = &field.grid;
    svg::HeatMap {
        title,
        label: "|v| / sqrt(g d)",
        nx: g.nx,
        nz: g.nz,
        x: (g.x0, g.x0 + g.nx as f64 * g.dx),
        z: (g.z0, g.z0 + g.nz as f64 * g.dz),
        values,
        orifice: Some(orifice_x_range(spec)),
        colour_range: None,
        colour_map: svg::ColourMap::Viridis,
        bin_labels: None,
    }
}

/// The orifice's extent along x on the midplane, d.
fn orifice_x_range(spec: &SiloSpec) -> (f64, f64) {
    let o = spec.orifice();
    (o.cx - 0.5 * o.size, o.cx + 0.5 * o.size)
}

/// Bins whose time-averaged solid fraction is below this are masked in the speed map: a
/// few particles passing through make a mean velocity that is noise, not flow.
const MIN_SOLID_FRACTION_SHOWN: f64 = 0.05;

/// The midplane speed with sparsely occupied bins masked (NaN: "no data" on the map).
fn masked_speed(f: &SlabField) -> Vec<f64> {
    f.speed()
        .iter()
        .zip(&f.solid_fraction)
        .map(|(&v, &nu)| {
            if nu >= MIN_SOLID_FRACTION_SHOWN {
                v
            } else {
                f64::NAN
            }
        })
        .collect()
}

#[allow(clippy::too_many_arguments)]
fn write_plots(
    dir: &AtomicDir,
    case: &Case,
    backend: &str,
    fit_label: &str,
    curve: &DischargeCurve,
    m0: f64,
    fit: &RateFit,
    bev_rate: Option<f64>,
    m_ref: f64,
    midplane: &SlabField,
    profile: &SlabField,
    profile_vz_stderr: &[f64],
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
            err: &[],
        },
        svg::Series {
            label: fit_label,
            x: &fit_x,
            y: &fit_y,
            dashed: true,
            err: &[],
        },
    ];
    if let Some(by) = bev_y.as_ref() {
        series.push(svg::Series {
            label: "Beverloo slope",
            x: &bev_x,
            y: by,
            dashed: true,
            err: &[],
        });
    }
    dir.write(
        "discharge.svg",
        svg::line_chart(
            &format!("{}: discharged mass (paper Fig. 2/4/5)", case.name),
            "t / sqrt(d/g)",
            "m_d / m_0",
            &series,
        ),
    )?;
    dir.write(
        "midplane_speed.svg",
        svg::heat_map(&speed_map(
            &format!(
                "{}: midplane |v| during steady discharge (paper Fig. 3)",
                case.name
            ),
            &masked_speed(midplane),
            midplane,
            &silo_specs(case).0,
        )),
    )?;
    let px = profile.grid.x_centres();
    let pv: Vec<f64> = profile.vel.iter().map(|v| v[2]).collect();
    dir.write(
        "outlet_profile.svg",
        svg::line_chart(
            &format!(
                "{}: v_z at {} d above the orifice (paper Fig. 7b)",
                case.name, case.file.output.profile_height
            ),
            "x / d",
            "v_z / sqrt(g d)",
            &[svg::Series {
                label: &format!("{backend}\n(± 1 stderr, batch means)"),
                x: &px,
                y: &pv,
                dashed: false,
                err: profile_vz_stderr,
            }],
        ),
    )?;
    Ok(())
}
