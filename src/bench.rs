//! `silo-verify bench`: particle-steps per second of the native DEM during discharge of a
//! settled silo, at several thread counts, measured side by side in one invocation; for a
//! two-fluid case, wall seconds per simulated second of each continuum code's whole run
//! (native, OpenFOAM, MFIX), side by side.

use crate::backend::native_dem::settled_packing;
use crate::case::silo_specs;
use crate::case::{Case, Scene};
use crate::dem::ContactModel;
use crate::dem::silo::{self, DischargeHooks};
use crate::options::RunOptions;
use crate::output::progress::ProgressUi;
use anyhow::{Context, Result, bail};
use serde::Serialize;

#[derive(Clone, Debug, Serialize)]
pub struct BenchRow {
    pub backend: &'static str,
    /// Threads (native) or MPI ranks (LIGGGHTS): cores used.
    pub threads: usize,
    pub particles: usize,
    pub steps: u64,
    pub wall_seconds: f64,
    pub particle_steps_per_second: f64,
    /// Neighbour-list rebuilds during the timed steps (native only).
    pub rebuilds: Option<u64>,
    /// Contact-list selections between rebuilds during the timed steps (native only;
    /// `silo.contact_skin`).
    pub selections: Option<u64>,
    /// Pairs per particle at the end of the timed steps in the Verlet list and in the
    /// contact list the force evaluation visits (native silo rows only; LAMMPS's log
    /// says "Ave neighs/atom" for its half list).
    pub verlet_pairs_per_particle: Option<f64>,
    pub contact_pairs_per_particle: Option<f64>,
    /// The native DEM's pair kernel (scalar, AVX2 or AVX-512; native rows only).
    pub pair_kernel: Option<crate::dem::PairKernel>,
    /// Peak resident memory of this process after the row (VmHWM), bytes per particle;
    /// NaN where it cannot be read or for an external code.
    pub peak_bytes_per_particle: f64,
}

/// The median row of each (backend, threads) over repeated rounds, in first-seen order
/// (particle-steps per second and wall seconds are medians; the rest from the median row).
pub fn median_rows(rows: &[BenchRow]) -> Vec<BenchRow> {
    let mut keys: Vec<(&str, usize)> = Vec::new();
    for r in rows {
        if !keys.contains(&(r.backend, r.threads)) {
            keys.push((r.backend, r.threads));
        }
    }
    keys.iter()
        .map(|&(b, t)| {
            let mut same: Vec<&BenchRow> = rows
                .iter()
                .filter(|r| r.backend == b && r.threads == t)
                .collect();
            same.sort_by(|x, y| {
                x.particle_steps_per_second
                    .total_cmp(&y.particle_steps_per_second)
            });
            let mut median = same[same.len() / 2].clone();
            if same.len().is_multiple_of(2) {
                let (lo, hi) = (same[same.len() / 2 - 1], same[same.len() / 2]);
                median.particle_steps_per_second =
                    0.5 * (lo.particle_steps_per_second + hi.particle_steps_per_second);
                median.wall_seconds = 0.5 * (lo.wall_seconds + hi.wall_seconds);
            }
            median
        })
        .collect()
}

/// Peak resident memory of this process (Linux `VmHWM`), bytes.
pub fn peak_resident_bytes() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let kb: f64 = status
        .lines()
        .find_map(|l| l.strip_prefix("VmHWM:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb * 1024.0)
}

/// What a benchmark changes in the case's settled silo before timing it.
#[derive(Clone, Copy, Debug)]
pub struct BenchLayout {
    /// `tile` × `tile` copies of the packing side by side (1: the case's silo).
    pub tile: usize,
    /// The neighbour skin of the timed discharge, d (None: the case's `silo.skin`); the
    /// packing is still the one the case's own skin filled, so that every skin is timed on
    /// the same particles. Applied to every code (the reference decks use the native skin).
    pub skin: Option<f64>,
}

impl BenchLayout {
    /// The case's silo as it is.
    pub const AS_IS: BenchLayout = BenchLayout {
        tile: 1,
        skin: None,
    };
}

/// The silo widened to `tile` × `tile` copies of `packing` ([`tile_packing`]; `tile` = 1
/// leaves both as they are), with the layout's skin.
fn widen_silo(
    spec: &mut crate::dem::silo::SiloSpec,
    packing: crate::dem::Particles,
    layout: BenchLayout,
) -> Result<crate::dem::Particles> {
    let tile = layout.tile;
    if tile == 0 {
        bail!("--tile must be at least 1");
    }
    if let Some(s) = layout.skin {
        if !(0.01..=2.0).contains(&s) {
            bail!("--skin {s}: the neighbour skin must lie in [0.01, 2] d");
        }
        spec.skin = s * spec.diameter;
    }
    if tile == 1 {
        return Ok(packing);
    }
    let tiled = tile_packing(&packing, spec.width, tile);
    spec.width = spec.width.map(|w| w * tile as f64);
    spec.particles = tiled.len();
    Ok(tiled)
}

/// `tile` × `tile` copies of a settled packing side by side (ids renumbered), for the cost
/// against size of a widened silo: copy (a, b) is shifted by (a w_x, b w_y). The copies'
/// particles pressed against their inner side walls meet with overlaps of at most twice
/// their wall overlap (a small transient), which the benchmark's warm-up absorbs.
pub fn tile_packing(
    packing: &crate::dem::Particles,
    width: [f64; 2],
    tile: usize,
) -> crate::dem::Particles {
    let mut out = crate::dem::Particles::default();
    let mut id = 0u32;
    for a in 0..tile {
        for b in 0..tile {
            let shift = crate::dem::V3::new(a as f64 * width[0], b as f64 * width[1], 0.0);
            for i in 0..packing.len() {
                out.push(
                    id,
                    packing.pos[i] + shift,
                    packing.vel[i],
                    packing.omega[i],
                    packing.radius[i],
                    packing.mass[i],
                );
                id += 1;
            }
        }
    }
    out
}

/// Particles left in the silo at the end of a discharge (at least one).
fn remaining(r: &silo::DischargeResult) -> f64 {
    (r.initial_particles - r.events.len()).max(1) as f64
}

/// Discharges the case's settled packing for `steps` steps (after `warmup` steps) at each
/// thread count, with the pair kernel `kernel` (None: the fastest this machine has; the row's
/// backend is `native-dem-scalar` for the scalar kernel asked for by name). The packing comes from the cache (or is filled once, not timed); a `tile`
/// above 1 widens the silo to `tile` × `tile` copies of it ([`tile_packing`]), the orifice
/// at the centre of the widened plate.
pub fn bench_discharge(
    case: &Case,
    opts: &RunOptions,
    threads: &[usize],
    steps: u64,
    warmup: u64,
    layout: BenchLayout,
    kernel: Option<crate::dem::PairKernel>,
) -> Result<Vec<BenchRow>> {
    if case.file.scene != Scene::Silo {
        bail!("{}: bench needs a silo case", case.source);
    }
    crate::with_contact_models!(case.contact, |pair, wall| bench_generic(
        case, opts, pair, wall, threads, steps, warmup, layout, kernel
    ))
}

#[allow(clippy::too_many_arguments)]
fn bench_generic<M: ContactModel>(
    case: &Case,
    opts: &RunOptions,
    pair: M,
    wall: M,
    threads: &[usize],
    steps: u64,
    warmup: u64,
    layout: BenchLayout,
    kernel: Option<crate::dem::PairKernel>,
) -> Result<Vec<BenchRow>> {
    let (mut spec, fill_spec, mut dspec, _) = silo_specs(case);
    let mat = crate::case::materials(case, pair, wall);
    let mut ui = ProgressUi::new(opts.quiet, &case.name);
    let (packing, _) = settled_packing(case, opts, &spec, &fill_spec, &mat, &mut ui)?;
    ui.finish();
    let packing = widen_silo(&mut spec, packing, layout)?;
    dspec.sample_interval = f64::INFINITY;
    dspec.snapshot_interval = f64::INFINITY;
    dspec.stop_fraction = 1.0;
    dspec.stall_time = f64::INFINITY;
    let mut rows = Vec::new();
    for &n in threads {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build()?;
        let row = pool.install(|| -> Result<BenchRow> {
            let run = |nsteps: u64| -> Result<(silo::DischargeResult, f64)> {
                let mut d = dspec.clone();
                d.max_time = nsteps as f64 * case.dt;
                let t = std::time::Instant::now();
                let discharge = || {
                    silo::discharge(
                        &spec,
                        &d,
                        &packing,
                        &mat,
                        DischargeHooks {
                            on_sample: &mut |_| {},
                            on_snapshot: &mut |_| {},
                            on_progress: &mut |_| {},
                        },
                    )
                };
                let r = match kernel {
                    Some(k) => k.with(discharge),
                    None => discharge(),
                }?;
                Ok((r, t.elapsed().as_secs_f64()))
            };
            let (warm, t_warm) = run(warmup)?;
            let (r, t_all) = run(warmup + steps)?;
            // subtract the warm-up segment (set-up + first steps) measured separately
            let secs = (t_all - t_warm).max(1e-9);
            let ps_warm = packing.len() as u64 * warmup;
            if let Some(k) = kernel
                && r.pair_kernel != k
            {
                bail!("the {k:?} pair kernel is not available on this machine for this case");
            }
            Ok(BenchRow {
                backend: if kernel == Some(crate::dem::PairKernel::Scalar) {
                    "native-dem-scalar"
                } else {
                    "native-dem"
                },
                pair_kernel: Some(r.pair_kernel),
                threads: n,
                particles: packing.len(),
                steps,
                wall_seconds: secs,
                particle_steps_per_second: (r.particle_steps.saturating_sub(ps_warm)) as f64 / secs,
                rebuilds: Some(r.rebuilds.saturating_sub(warm.rebuilds)),
                selections: Some(r.selections.saturating_sub(warm.selections)),
                verlet_pairs_per_particle: Some(r.verlet_pairs as f64 / remaining(&r)),
                contact_pairs_per_particle: Some(r.contact_pairs as f64 / remaining(&r)),
                peak_bytes_per_particle: peak_resident_bytes().unwrap_or(f64::NAN)
                    / packing.len() as f64,
            })
        })?;
        rows.push(row);
    }
    Ok(rows)
}

/// The case's settled packing at the opening (cached; filled natively once, not timed).
fn bench_packing(
    case: &Case,
    opts: &RunOptions,
    layout: BenchLayout,
) -> Result<(crate::dem::silo::SiloSpec, crate::analysis::ParticleFrame)> {
    if case.file.scene != Scene::Silo {
        bail!("{}: bench needs a silo case", case.source);
    }
    let (mut spec, fill_spec, _, _) = silo_specs(case);
    let mut ui = ProgressUi::new(opts.quiet, &case.name);
    let (packing, _) = crate::with_contact_models!(case.contact, |pair, wall| {
        settled_packing(
            case,
            opts,
            &spec,
            &fill_spec,
            &crate::case::materials(case, pair, wall),
            &mut ui,
        )
    })?;
    ui.finish();
    let packing = widen_silo(&mut spec, packing, layout)?;
    Ok((spec, crate::analysis::ParticleFrame::from(&packing)))
}

/// LAMMPS on the same settled packing for `steps` steps at each rank count, the plate
/// closed (`backend::lammps::write_silo_bench_deck`); particle-steps per second from the
/// `Loop time` line, as for LIGGGHTS.
pub fn bench_lammps_silo(
    case: &Case,
    opts: &RunOptions,
    ranks: &[usize],
    steps: u64,
    layout: BenchLayout,
) -> Result<Vec<BenchRow>> {
    use crate::backend::lammps;
    let (spec, frame) = bench_packing(case, opts, layout)?;
    let bin = lammps::find_binary()?;
    let mut rows = Vec::new();
    for &n in ranks {
        let dir = opts.out.join(&case.name).join(format!("bench-lammps-{n}"));
        if dir.exists() {
            std::fs::remove_dir_all(&dir)?;
        }
        let input = lammps::write_silo_bench_deck(case, &spec, &frame, &dir, steps)?;
        let text = lammps::run_deck_ranks(
            &bin,
            &input,
            std::time::Duration::from_secs(3600),
            n,
            &mut |_| {},
        )?;
        let (secs, m, k) = crate::backend::liggghts::loop_time(&text)
            .with_context(|| format!("{}: no `Loop time` line", input.display()))?;
        rows.push(BenchRow {
            backend: "lammps",
            threads: n,
            particles: k as usize,
            steps: m,
            wall_seconds: secs,
            particle_steps_per_second: (m * k) as f64 / secs,
            rebuilds: None,
            selections: None,
            verlet_pairs_per_particle: None,
            contact_pairs_per_particle: None,
            pair_kernel: None,
            peak_bytes_per_particle: f64::NAN,
        });
        std::fs::remove_dir_all(&dir)?;
    }
    Ok(rows)
}

/// LIGGGHTS on the same settled packing and case for `steps` steps at each rank count;
/// particle-steps per second from LIGGGHTS' own "Loop time of X on N procs for M steps with
/// K atoms" line (set-up excluded, as in the native measurement).
pub fn bench_liggghts(
    case: &Case,
    opts: &RunOptions,
    ranks: &[usize],
    steps: u64,
    layout: BenchLayout,
) -> Result<Vec<BenchRow>> {
    use crate::backend::liggghts;
    let (spec, frame) = bench_packing(case, opts, layout)?;
    let obs = crate::result::particles::SiloObservables::new(case, &spec);
    let mut rows = Vec::new();
    for &n in ranks {
        let dir = opts
            .out
            .join(&case.name)
            .join(format!("bench-liggghts-{n}"));
        let set = liggghts::SiloDeckSettings {
            stop_mass: -1.0,
            max_time: steps as f64 * case.dt,
            chunk_steps: steps,
            thermo_every: steps,
            dump_every: steps + 1,
            slab_y: obs.slab_y(),
            snapshot_every: 0,
            stress_every: 0,
            ranks: n,
        };
        let deck = liggghts::write_silo_deck(case, &spec, &frame, &dir, &set)?;
        let log =
            liggghts::run_deck_with(&deck, std::time::Duration::from_secs(3600), n, &mut |_| {})?;
        let text = std::fs::read_to_string(&log)?;
        let (secs, m, k) = liggghts::loop_time(&text)
            .with_context(|| format!("{}: no `Loop time` line", log.display()))?;
        rows.push(BenchRow {
            backend: "liggghts",
            threads: n,
            particles: k as usize,
            steps: m,
            wall_seconds: secs,
            particle_steps_per_second: (m * k) as f64 / secs,
            rebuilds: None,
            selections: None,
            verlet_pairs_per_particle: None,
            contact_pairs_per_particle: None,
            pair_kernel: None,
            peak_bytes_per_particle: f64::NAN,
        });
        std::fs::remove_dir_all(&dir)?;
    }
    Ok(rows)
}

/// The shear scene for `steps` steps from its FCC start (after `warmup` steps) at each
/// thread count, natively (`kernel`: a pair kernel asked for by name, as for a discharge).
pub fn bench_shear(
    case: &Case,
    threads: &[usize],
    steps: u64,
    warmup: u64,
    kernel: Option<crate::dem::PairKernel>,
) -> Result<Vec<BenchRow>> {
    let spec = case
        .shear_spec()
        .with_context(|| format!("{}: bench needs a valid [shear] table", case.source))?;
    let mut rows = Vec::new();
    for &t in threads {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
        let (secs, used, (rebuilds, selections)) = pool.install(|| {
            crate::with_contact_models!(case.contact, |pair, _wall| {
                let build = || {
                    crate::dem::shear::shear_system(
                        &spec,
                        pair,
                        case.file.contact.friction,
                        case.dt,
                    )
                };
                let mut sys = match kernel {
                    Some(k) => k.with(build),
                    None => build(),
                }?;
                if let Some(k) = kernel
                    && sys.pair_kernel() != k
                {
                    bail!("the {k:?} pair kernel is not available on this machine for this case");
                }
                for _ in 0..warmup {
                    sys.step();
                }
                let before = (sys.rebuilds, sys.selections);
                let t0 = std::time::Instant::now();
                for _ in 0..steps {
                    sys.step();
                }
                let secs = t0.elapsed().as_secs_f64();
                sys.check_finite()?;
                let lists = (sys.rebuilds - before.0, sys.selections - before.1);
                Ok::<_, anyhow::Error>((secs, sys.pair_kernel(), lists))
            })
        })?;
        rows.push(BenchRow {
            backend: if kernel == Some(crate::dem::PairKernel::Scalar) {
                "native-dem-scalar"
            } else {
                "native-dem"
            },
            threads: t,
            particles: spec.particles,
            steps,
            wall_seconds: secs,
            particle_steps_per_second: (steps * spec.particles as u64) as f64 / secs,
            rebuilds: Some(rebuilds),
            selections: Some(selections),
            verlet_pairs_per_particle: None,
            contact_pairs_per_particle: None,
            pair_kernel: Some(used),
            peak_bytes_per_particle: peak_resident_bytes().unwrap_or(f64::NAN)
                / spec.particles as f64,
        });
    }
    Ok(rows)
}

/// The same shear case in LAMMPS (1 rank): the deck of `backend::lammps` run for `steps`
/// steps, timed by LAMMPS's own `Loop time` (the run only, not start-up).
pub fn bench_lammps_shear(case: &Case, opts: &RunOptions, steps: u64) -> Result<Vec<BenchRow>> {
    use crate::backend::lammps;
    let spec = case
        .shear_spec()
        .with_context(|| format!("{}: bench needs a valid [shear] table", case.source))?;
    let mut short = spec;
    short.strain = steps as f64 * spec.shear_rate * case.dt;
    short.sample_strain = short.strain;
    let dir = opts
        .out
        .join(".bench")
        .join(format!("bench-lammps-{}", case.name));
    if dir.exists() {
        std::fs::remove_dir_all(&dir)?;
    }
    let start = crate::analysis::ParticleFrame::from(&crate::dem::shear::fcc_start(&spec));
    let input = lammps::write_shear_deck(case, &short, &start, &dir)?;
    let text = lammps::run_deck(
        &lammps::find_binary()?,
        &input,
        std::time::Duration::from_secs(3600),
        &mut |_| {},
    )?;
    let log = dir.join("log.lammps");
    let (secs, n, atoms) = crate::backend::liggghts::loop_time(&text).with_context(|| {
        format!(
            "{}: no `Loop time` line (log {})",
            input.display(),
            log.display()
        )
    })?;
    std::fs::remove_dir_all(&dir)?;
    Ok(vec![BenchRow {
        backend: "lammps",
        threads: 1,
        particles: atoms as usize,
        steps: n,
        wall_seconds: secs,
        particle_steps_per_second: (n * atoms) as f64 / secs,
        rebuilds: None,
        selections: None,
        verlet_pairs_per_particle: None,
        contact_pairs_per_particle: None,
        pair_kernel: None,
        peak_bytes_per_particle: f64::NAN,
    }])
}

/// One continuum backend's timing on a two-fluid case (`bench <tfm-case>`): the whole run
/// (to the case's stop fraction or `run.max_time`), as `silo-verify run` makes it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct TfmBenchRow {
    pub backend: String,
    pub cells: usize,
    pub steps: u64,
    pub wall_seconds: f64,
    pub simulated_seconds: f64,
    /// Wall seconds per simulated second (the measure: each code takes its own
    /// time steps).
    pub wall_per_simulated: f64,
    pub cell_steps_per_second: f64,
    /// The fitted rate, g/s (to see that the timed run is the one compared).
    pub rate_g_s: f64,
}

/// Runs `case` once on each backend (one core each: native single-threaded, reference
/// codes on one rank) under `opts.out`, and reads each result's timing.
pub fn bench_tfm_round(
    case: &crate::case::AnyCase,
    backends: &[crate::backend::Backend],
    opts: &RunOptions,
) -> Result<Vec<TfmBenchRow>> {
    let refs = crate::backend::ReferenceOptions::default();
    let mut rows = Vec::new();
    for &b in backends {
        let dir = b.run(case, opts, &refs)?;
        let s = crate::result::Summary::read(&dir)?;
        let (cells, sim) = match &s.scene {
            crate::result::summary::SceneSummary::Continuum(c) => (c.cells, c.simulated_seconds),
            _ => bail!("{}: not a continuum result", dir.display()),
        };
        rows.push(TfmBenchRow {
            backend: b.name().to_string(),
            cells,
            steps: s.steps,
            wall_seconds: s.wall_seconds,
            simulated_seconds: sim,
            wall_per_simulated: s.wall_seconds / sim,
            cell_steps_per_second: cells as f64 * s.steps as f64 / s.wall_seconds,
            rate_g_s: s.discharge_rate_si.value,
        });
    }
    Ok(rows)
}

/// The median row of each backend over rounds (by wall seconds per simulated second).
pub fn median_tfm_rows(rows: &[TfmBenchRow]) -> Vec<TfmBenchRow> {
    let mut names: Vec<&str> = Vec::new();
    for r in rows {
        if !names.contains(&r.backend.as_str()) {
            names.push(&r.backend);
        }
    }
    names
        .iter()
        .map(|n| {
            let mut same: Vec<&TfmBenchRow> = rows.iter().filter(|r| r.backend == *n).collect();
            same.sort_by(|a, b| a.wall_per_simulated.total_cmp(&b.wall_per_simulated));
            same[same.len() / 2].clone()
        })
        .collect()
}
