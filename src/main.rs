//! The `silo-verify` command line.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use silo_verify::backend::{Backend, ReferenceOptions};
use silo_verify::case::{self, AnyCase, Case, load_any_case, load_case, load_suite};
use silo_verify::options::RunOptions;
use silo_verify::report;
use silo_verify::result::Summary;
use silo_verify::result::shear::ShearSummary;
use silo_verify::result::summary::{Provenance, SceneSummary};
use std::path::{Path, PathBuf};
use std::process::ExitCode;

/// Limit of one reference-code run, seconds (`run --timeout`; two days).
const REFERENCE_TIMEOUT_S: u64 = 172800;

#[derive(Parser)]
#[command(
    name = "silo-verify",
    version,
    about = "DEM and continuum silo discharge, compared"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run cases (names, paths to .toml files) or suites (e.g. `all`, `friction`,
    /// `orifice`), one after the other; writes OUT/index.html over every result.
    Run {
        /// Case or suite names (`silo-verify list`) or paths to case/suite TOML files.
        #[arg(required = true, num_args = 1..)]
        targets: Vec<String>,
        /// Result directory; each run writes OUT/<case>/<backend>/.
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        /// Threads (default: all cores). Results are bitwise identical for any count.
        #[arg(long)]
        threads: Option<usize>,
        /// Backends to run, comma-separated: `native` (native-dem for DEM cases, native-tfm
        /// for two-fluid cases), `native-dem`, `native-tfm`, `liggghts` (discharge from the
        /// native packing), `liggghts-fill` (fill and discharge in LIGGGHTS), `lammps` (the
        /// shear scene); for two-fluid cases `openfoam` (twoPhaseEulerFoam with the case's
        /// gas, air by default) and `openfoam-inert` (the nearly inert gas). Two backends also
        /// write their comparison.
        #[arg(long, visible_alias = "backends", default_value = "native")]
        backend: String,
        /// MPI ranks for LIGGGHTS and OpenFOAM (`mpirun -np N ...`; 1 runs it directly).
        #[arg(long, default_value_t = 1)]
        ranks: usize,
        /// Timeout of a reference-code run, seconds.
        #[arg(long, default_value_t = REFERENCE_TIMEOUT_S)]
        timeout: u64,
        /// Directory of cached settled packings (default OUT/.packings).
        #[arg(long)]
        packing_cache: Option<PathBuf>,
        /// No progress bar.
        #[arg(long)]
        quiet: bool,
        /// Rerun even when OUT/<case>/native-dem holds a result of the same case hash and
        /// program version.
        #[arg(long)]
        force: bool,
        /// Run silo cases with this fill seed (`silo.seed`), as `<case>-seed<s>`.
        #[arg(long)]
        seed: Option<u64>,
        /// OpenFOAM backends: analyse the finished run kept in OUT/<case>/<backend>.work/
        /// again (after an analysis change) instead of running OpenFOAM.
        #[arg(long)]
        reanalyse: bool,
    },
    /// The paper's a-priori model assessment (eq 28, Figure 8): each continuum model's
    /// stress on the DEM's midplane state (ν, Θ, strain rate) against the DEM stress.
    Assess {
        /// The DEM case whose result is assessed (e.g. `silo-paper`).
        case: String,
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        /// The DEM backend whose result is read.
        #[arg(long, default_value = "native-dem")]
        backend: String,
        /// The continuum cases whose models are evaluated (their material and closures).
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "tfm-silo-schaeffer,tfm-silo-ss,tfm-silo-css"
        )]
        models: Vec<String>,
    },
    /// Run the homogeneous-shear points of a regime map (`cases/maps/<map>.toml`, e.g.
    /// `ci`, `paper`) and classify them; with --silo, label that DEM result's midplane bins
    /// (Figure 6).
    RegimeMap {
        /// A regime map: the name of any file in cases/maps/ (built in, e.g. `ci`, `paper`,
        /// `silo-e0.91`; an unknown name lists them all) or a path to a map TOML.
        map: String,
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        #[arg(long)]
        threads: Option<usize>,
        /// A DEM silo case whose native result is labelled with the map.
        #[arg(long)]
        silo: Option<String>,
        /// Read the map from this `regime-map.json` instead of running it.
        #[arg(long)]
        stored: Option<PathBuf>,
        /// Continuum cases whose models' shear stress is evaluated at every map point
        /// (Figure 9), into `DIR/regime-map-<map>/figure9.*`.
        #[arg(long, value_delimiter = ',')]
        models: Vec<String>,
        /// Figure 8d: these continuum cases' a-posteriori stress error against the --silo
        /// result (each from `silo-verify compare <model> --a native-tfm --b native-dem
        /// --b-case <silo>`), grouped by the silo's regime field, into
        /// `DIR/<silo>/regime/figure8d.*`.
        #[arg(long, value_delimiter = ',', requires = "silo")]
        errors_of: Vec<String>,
    },
    /// Compare two backends' results of a case through the same analysis (defaults from
    /// the case's scene): DIR/<case>/comparison-<a>-vs-<b>.{md,json,html}.
    Compare {
        /// The case whose results are compared (DIR/<case>/<backend>/).
        case: String,
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        /// The backend compared (default from the case's scene: native-dem for particle
        /// cases, native-tfm for two-fluid cases).
        #[arg(long = "backend-a", visible_alias = "a")]
        a: Option<String>,
        /// The reference it is compared against (default from the scene: liggghts for a
        /// silo, lammps for shear, openfoam for a two-fluid case).
        #[arg(long = "backend-b", visible_alias = "b")]
        b: Option<String>,
        /// Read b from another case (e.g. `--b native-dem --b-case silo-paper` beside a
        /// two-fluid case: DEM against continuum on the same comparison grid).
        #[arg(long)]
        b_case: Option<String>,
    },
    /// Run a suite's cases natively and gate them against their stored references (each
    /// case's [gate] table); exit status 1 when any gated quantity is out of tolerance.
    Gate {
        /// A suite (e.g. `ci`) or case whose cases have a [gate] table.
        target: String,
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long)]
        quiet: bool,
        #[arg(long)]
        force: bool,
    },
    /// (Re)write the report pages of existing results without rerunning anything: a
    /// result directory gets its report.html, an output directory (e.g. `runs`, or a
    /// campaign under `reference/`) a page for every result in it and its index.html.
    Report {
        /// Result directories (holding summary.json) or output directories.
        #[arg(required = true, num_args = 1..)]
        dirs: Vec<PathBuf>,
    },
    /// List built-in cases and suites.
    List,
    /// Validate a case or suite without running it.
    Check {
        /// A case or suite name (`silo-verify list`) or a path to a TOML file.
        target: String,
    },
    /// One case across the values of one setting (time step, stiffness, skin, grid, CFL,
    /// tolerance, or a physics switch): per setting the cost and the error of the rate,
    /// outlet profile and midplane stress against the finest setting and the stored
    /// reference-code result; a Pareto plot, a table and the cheapest setting within the
    /// tolerances (OUT/sweep-<case>-<key>/sweep.html).
    Sweep {
        case: String,
        /// key=v1,v2,... e.g. `time.dt_over_tc=0.01,0.02,0.04` or `geometry.dx=0.5,1,2`.
        #[arg(long)]
        vary: String,
        /// Backend (default: the scene's native solver).
        #[arg(long, default_value = "native")]
        backend: String,
        /// Largest relative rate difference from the finest setting that is acceptable.
        #[arg(long, default_value_t = 0.05)]
        rate_tolerance: f64,
        /// Largest outlet-profile relative L2 difference from the finest setting.
        #[arg(long, default_value_t = 0.15)]
        profile_tolerance: f64,
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        #[arg(long)]
        threads: Option<usize>,
        #[arg(long)]
        quiet: bool,
        /// Rerun settings that have an up-to-date result.
        #[arg(long)]
        force: bool,
    },
    /// Time backends side by side in one invocation: a DEM case's discharge (particle-steps
    /// per second at each thread count: native-dem, liggghts, lammps), or a two-fluid
    /// case's whole run (wall seconds per simulated second: native-tfm, openfoam, mfix;
    /// default native-tfm,openfoam)
    Bench {
        /// The case to time (e.g. `silo-quick`, `silo-paper`, `shear-quick`): the settled
        /// packing at the opening is timed for --steps steps.
        case: String,
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        #[arg(long)]
        quiet: bool,
        /// Backends to measure side by side: native-dem, liggghts and lammps (threads = MPI
        /// ranks; lammps on a silo keeps the plate closed), native-dem-scalar (the native
        /// DEM with its scalar pair kernel instead of the AVX2 or AVX-512 one, same results
        /// bitwise); native-tfm, openfoam and mfix for a two-fluid case. Default: native-dem for a DEM case, native-tfm,openfoam for a
        /// two-fluid one. `--backend` is the same option.
        #[arg(long, visible_alias = "backend", value_delimiter = ',')]
        backends: Vec<String>,
        /// Widen the silo to N × N copies of the settled packing side by side (cost against
        /// size: 1 ≈ 1.2e4 particles for silo-paper, 3 ≈ 1.1e5, 9 ≈ 9.7e5).
        #[arg(long, default_value_t = 1)]
        tile: usize,
        /// The neighbour skin of the timed discharge, d, for every code (default: the
        /// case's `silo.skin`); the packing is the one the case's own skin filled.
        #[arg(long)]
        skin: Option<f64>,
        /// Repeat the whole set of backends this many times, interleaved, and report the
        /// median of each row (wall times on a shared machine vary by ±20 %).
        #[arg(long, default_value_t = 1)]
        rounds: usize,
    },
}

/// OUT/index.html over every result; a failure to write it is reported, not fatal (the
/// results themselves are complete).
fn write_index(out: &std::path::Path) {
    if out.is_dir()
        && let Err(e) = silo_verify::page::write_index(out)
    {
        eprintln!(
            "warning: could not write {}/index.html: {e:#}",
            out.display()
        );
    }
}

/// `silo-verify report DIR...`.
fn report_pages(dirs: &[PathBuf]) -> Result<()> {
    for dir in dirs {
        if dir.join("summary.json").is_file() {
            let p = silo_verify::page::write_run_page(dir)?;
            println!("{}", p.display());
            continue;
        }
        anyhow::ensure!(
            dir.is_dir(),
            "{}: not a directory (give a result directory with summary.json, or an output directory such as `runs`)",
            dir.display()
        );
        for p in silo_verify::page::write_pages_under(dir)?
            .into_iter()
            .chain(silo_verify::report::rewrite_suite_pages(dir)?)
        {
            println!("{}", p.display());
        }
        if let Some(p) = silo_verify::figures::write_paper_figures(dir)? {
            println!("{}", p.display());
        }
        let p = silo_verify::page::write_index(dir)?;
        println!("{}", p.display());
    }
    Ok(())
}

fn main() -> ExitCode {
    match real_main() {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::from(1),
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}

/// Ok(false): ran, but a gate failed.
fn real_main() -> Result<bool> {
    let cli = Cli::parse();
    let command_line = std::env::args().collect::<Vec<_>>().join(" ");
    match cli.command {
        Command::List => list(),
        Command::Check { target } => check(&target),
        Command::Run {
            targets,
            out,
            threads,
            backend,
            packing_cache,
            quiet,
            force,
            ranks,
            timeout,
            seed,
            reanalyse,
        } => {
            let mut opts = run_options(&out, threads, quiet, command_line);
            if let Some(dir) = packing_cache {
                opts.packing_cache = dir;
            }
            let refs = ReferenceOptions {
                ranks,
                timeout: std::time::Duration::from_secs(timeout),
                reanalyse,
            };
            for target in &targets {
                run(target, &backend, seed, force, &opts, &refs)?;
            }
            write_index(&out);
            Ok(())
        }
        Command::Report { dirs } => report_pages(&dirs),
        Command::Sweep {
            case,
            vary,
            backend,
            rate_tolerance,
            profile_tolerance,
            out,
            threads,
            quiet,
            force,
        } => {
            let opts = run_options(&out, threads, quiet, command_line);
            let tol = silo_verify::sweep::Tolerances {
                rate: rate_tolerance,
                profile: profile_tolerance,
            };
            sweep(&case, &vary.parse()?, &backend, tol, force, &opts)?;
            write_index(&out);
            Ok(())
        }
        Command::Compare {
            case,
            out,
            a,
            b,
            b_case,
        } => {
            compare(&case, &out, a.as_deref(), b.as_deref(), b_case.as_deref())?;
            write_index(&out);
            Ok(())
        }
        Command::RegimeMap {
            map,
            out,
            threads,
            silo,
            stored,
            models,
            errors_of,
        } => regime_map(
            &map,
            &out,
            threads,
            (silo.as_deref(), &errors_of),
            stored.as_deref(),
            &models,
        ),
        Command::Assess {
            case,
            out,
            backend,
            models,
        } => assess(&case, &out, &backend, &models),
        Command::Gate {
            target,
            out,
            threads,
            quiet,
            force,
        } => {
            return gate(
                &target,
                force,
                &run_options(&out, threads, quiet, command_line),
            );
        }
        Command::Bench {
            case,
            threads,
            steps,
            out,
            quiet,
            backends,
            tile,
            skin,
            rounds,
        } => bench(
            &case,
            &threads,
            steps,
            &backends,
            (silo_verify::bench::BenchLayout { tile, skin }, rounds),
            &run_options(&out, Some(1), quiet, command_line),
        ),
    }?;
    Ok(true)
}

fn run_options(out: &Path, threads: Option<usize>, quiet: bool, command: String) -> RunOptions {
    RunOptions {
        threads: threads.unwrap_or_else(|| {
            std::thread::available_parallelism()
                .map(|n| n.get())
                .unwrap_or(1)
        }),
        quiet,
        packing_cache: out.join(".packings"),
        out: out.to_path_buf(),
        command,
    }
}

/// Cases of a target, DEM or two-fluid, and the suite's name when it is one; the first
/// case that does not load is the error.
fn resolve_any(target: &str) -> Result<(Option<String>, Vec<AnyCase>)> {
    let (suite, each) = resolve_each(target)?;
    let cases = each
        .into_iter()
        .map(|(_, c)| c)
        .collect::<Result<Vec<_>>>()?;
    Ok((suite, cases))
}

/// `silo-verify list`: the built-in cases and suites with their descriptions.
fn list() -> Result<()> {
    let (cases, suites) = case::builtin_names();
    println!("cases:");
    for c in cases {
        let d = load_any_case(c)
            .map(|k| k.description().to_string())
            .unwrap_or_else(|e| format!("INVALID: {e}"));
        println!("  {c:<16} {d}");
    }
    println!("suites:");
    for s in suites {
        let d = load_suite(s)
            .ok()
            .flatten()
            .map(|(_, f)| f.description)
            .unwrap_or_default();
        println!("  {s:<16} {d}");
    }
    Ok(())
}

/// `silo-verify check`: validates a case or suite and says what each case would run.
fn check(target: &str) -> Result<()> {
    let (_, any) = resolve_any(target)?;
    for a in &any {
        match a {
            AnyCase::Tfm(t) => {
                let g = if t.is_box() {
                    t.box_geometry().grid()
                } else {
                    t.geometry().grid()
                };
                println!(
                    "ok  {:<16} two-fluid, {}, {} cells ({} x {} x {}), hash {}",
                    t.name,
                    t.model_label(),
                    g.cells(),
                    g.n[0],
                    g.n[1],
                    g.n[2],
                    &t.hash[..12]
                );
                match (
                    Backend::OpenFoam.unsupported(a),
                    silo_verify::backend::openfoam::settings_for(t, None),
                ) {
                    (Some(why), _) => println!("    OpenFOAM cannot run it: {why}"),
                    (None, Ok(set)) => println!("    OpenFOAM would run: {}", set.label),
                    (None, Err(e)) => println!("    OpenFOAM cannot run it: {e}"),
                }
                let mfix = silo_verify::backend::mfix::settings_for(t)
                    .and_then(|set| silo_verify::backend::mfix::mfix_dat(t, &set).map(|_| set));
                match mfix {
                    Ok(set) => println!("    MFIX would run: {}", set.label),
                    Err(e) => println!("    MFIX cannot run it: {e}"),
                }
            }
            AnyCase::Dem(c) => {
                print_warnings(c);
                println!(
                    "ok  {:<16} {} contact, t_c = {:.4e}, dt = {:.4e} sqrt(d/g), hash {}",
                    c.name,
                    c.contact.pair.name(),
                    c.contact.collision_time,
                    c.dt,
                    &c.hash[..12]
                );
                if let Some(si) = c.si {
                    println!(
                        "    units = \"si\": d = {} m, m = {:.6e} kg, g = {} m/s², sqrt(d/g) = {:.6e} s; t_c = {:.6e} s, dt = {:.6e} s; the case in reduced units:",
                        si.length_m,
                        si.mass_kg,
                        si.acceleration_m_s2,
                        si.time_s(),
                        c.contact.collision_time * si.time_s(),
                        c.dt * si.time_s()
                    );
                    for line in toml::to_string(&c.file).unwrap_or_default().lines() {
                        println!("      {line}");
                    }
                }
            }
        }
    }
    Ok(())
}

fn print_warnings(c: &Case) {
    for w in &c.warnings {
        eprintln!("warning: {w}");
    }
}

/// A suite's name (None for a single case) and each case's name with its loaded case.
type Targets = (Option<String>, Vec<(String, Result<AnyCase>)>);

/// The cases of a target, each loaded on its own: a suite's invalid case is one failure,
/// not the end of the suite. A single case's error is returned at once.
fn resolve_each(target: &str) -> Result<Targets> {
    if let Some((label, suite)) = load_suite(target)? {
        let cases = suite
            .cases
            .iter()
            .map(|c| {
                let loaded = load_any_case(c)
                    .map_err(anyhow::Error::from)
                    .with_context(|| format!("{label}: case `{c}`"));
                (c.clone(), loaded)
            })
            .collect();
        let stem = Path::new(target)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned());
        return Ok((stem, cases));
    }
    let c = load_any_case(target)?;
    Ok((None, vec![(c.name().to_string(), Ok(c))]))
}

/// `silo-verify run`: every case of the target on every requested backend; two backends
/// also write their comparison. A suite runs every case even when some fail, writes its
/// report with the failures, and fails at the end when any case did.
fn run(
    target: &str,
    backend: &str,
    seed: Option<u64>,
    force: bool,
    opts: &RunOptions,
    refs: &ReferenceOptions,
) -> Result<()> {
    let requested: Vec<&str> = backend.split(',').map(str::trim).collect();
    let (suite, loaded) = resolve_each(target)?;
    let mut failures: Vec<report::SuiteFailure> = Vec::new();
    let mut cases = Vec::new();
    // hard cases: a suite's cases with an [expect] table are judged by it, not by success
    let mut expected = std::collections::HashMap::new();
    if suite.is_some() {
        for (name, c) in &loaded {
            if let Ok(Some(x)) = silo_verify::case::expectation_of(name) {
                if let Ok(c) = c {
                    expected.insert(c.name().to_string(), x.clone());
                }
                expected.insert(name.clone(), x);
            }
        }
    }
    let mut expect_rows = Vec::new();
    let mut judge = |name: &str, observed: silo_verify::expect::Observed| {
        let x: &silo_verify::expect::ExpectSection = &expected[name];
        let ok = silo_verify::expect::verdict(x, &observed);
        eprintln!(
            "{name}: {} ({}), expected {}: {}",
            observed.outcome,
            observed.detail,
            x.outcome,
            if ok { "as expected" } else { "NOT as expected" }
        );
        expect_rows.push(silo_verify::expect::ExpectRow {
            case: name.to_string(),
            expected: x.clone(),
            observed,
            as_expected: ok,
        });
    };
    for (name, c) in loaded {
        match c {
            Ok(mut c) => {
                if let (Some(s), AnyCase::Dem(d)) = (seed, &mut c) {
                    **d = d.with_seed(s);
                }
                cases.push(c);
            }
            Err(e) if expected.contains_key(&name) => {
                judge(&name, silo_verify::expect::observe_error(&e));
            }
            Err(e) if suite.is_some() => {
                eprintln!("error: {e:#}");
                failures.push(report::SuiteFailure::new(&name, None, &e));
            }
            Err(e) => return Err(e),
        }
    }
    let plan = cases
        .iter()
        .map(|c| {
            requested
                .iter()
                .map(|b| Backend::for_case(b, c))
                .collect::<Result<Vec<_>>>()
        })
        .collect::<Result<Vec<_>>>()?;
    if refs.reanalyse
        && let Some(b) = plan.iter().flatten().find(|b| !b.can_reanalyse())
    {
        bail!(
            "--reanalyse re-parses a kept OpenFOAM case directory; backend `{b}` keeps none (use --backend openfoam or openfoam-inert)"
        );
    }
    let mut rows = Vec::new();
    for (any, backends) in cases.iter().zip(&plan) {
        for &b in backends {
            // in a suite, a reference code whose driver cannot write this scene is skipped
            if suite.is_some()
                && let Some(why) = b.unsupported(any)
            {
                eprintln!("{} ({b}): skipped: {why}", any.name());
                continue;
            }
            let judged = b.is_native() && expected.contains_key(any.name());
            match run_one(any, b, force, opts, refs) {
                Ok(summary) if judged => {
                    let dir = opts.out.join(any.name()).join(b.name());
                    let x = &expected[any.name()];
                    judge(any.name(), silo_verify::expect::observe_result(&dir, x));
                    rows.extend(summary);
                }
                Err(e) if judged && !silo_verify::backend::process::interrupted() => {
                    judge(any.name(), silo_verify::expect::observe_error(&e));
                }
                Ok(Some(summary)) if b.is_native() => rows.push(summary),
                Ok(_) => {}
                // an interrupted run (Ctrl-C while a reference tool ran) ends the suite
                Err(e) if suite.is_some() && !silo_verify::backend::process::interrupted() => {
                    eprintln!("error: {e:#}");
                    failures.push(report::SuiteFailure::new(any.name(), Some(b), &e));
                }
                Err(e) => return Err(e),
            }
        }
    }
    if let [backends] = plan.as_slice()
        && let [a, b] = backends.as_slice()
    {
        let c = cases[0].name();
        let (da, db) = (
            opts.out.join(c).join(a.name()),
            opts.out.join(c).join(b.name()),
        );
        if let AnyCase::Tfm(t) = &cases[0]
            && t.is_box()
        {
            // a ladder rung: both codes against the analytic answer, side by side
            let dest = opts.out.join(c);
            silo_verify::ladder::write_ladder_table_in(&opts.out, &dest, &[t.as_ref()])?;
            println!("{c}: both codes in {}", dest.join("ladder.md").display());
        } else if let (Ok(sa), Ok(sb)) = (ShearSummary::read(&da), ShearSummary::read(&db)) {
            report::write_shear_comparison(&opts.out.join(c), &report::compare_shear(&sa, &sb))?;
        } else {
            let ra = report::load_result(&da)?;
            let rb = report::load_result(&db)?;
            let cmp = report::compare(&ra, &rb);
            report::write_comparison(&opts.out.join(c), &cmp, &ra, &rb)?;
        }
    }
    if let Some(name) = &suite
        && !expect_rows.is_empty()
    {
        print!(
            "{}",
            silo_verify::expect::write_expectations(&opts.out, name, &expect_rows)?
        );
        let wrong: Vec<&str> = expect_rows
            .iter()
            .filter(|r| !r.as_expected)
            .map(|r| r.case.as_str())
            .collect();
        if !wrong.is_empty() {
            failures.extend(wrong.iter().map(|c| {
                report::SuiteFailure::new(
                    c,
                    None,
                    &anyhow::anyhow!(
                        "outcome not as its [expect] table says (expectations-{name}.md)"
                    ),
                )
            }));
        }
    }
    if suite.as_deref() == Some("tfm-ladder") {
        let tfm: Vec<&silo_verify::case::TfmCase> = cases
            .iter()
            .filter_map(|c| match c {
                AnyCase::Tfm(t) => Some(&**t),
                AnyCase::Dem(_) => None,
            })
            .collect();
        print!(
            "{}",
            silo_verify::ladder::write_ladder_table(&opts.out, &tfm)?
        );
    }
    if let Some(name) = suite {
        print!(
            "{}",
            report::write_suite_report(&opts.out, &name, &rows, &failures)?
        );
        if !failures.is_empty() {
            bail!(
                "suite `{name}`: {} run(s) failed ({}); the others are in {}",
                failures.len(),
                failures
                    .iter()
                    .map(|f| f.case.as_str())
                    .collect::<Vec<_>>()
                    .join(", "),
                opts.out.join(format!("suite-{name}.md")).display()
            );
        }
    }
    Ok(())
}

/// One case on one backend (or its up-to-date result), its line printed; the summary of a
/// discharge result.
fn run_one(
    any: &AnyCase,
    b: Backend,
    force: bool,
    opts: &RunOptions,
    refs: &ReferenceOptions,
) -> Result<Option<Summary>> {
    let dir = match up_to_date(&opts.out, any, b) {
        Some(dir) if !force && !refs.reanalyse => {
            eprintln!(
                "{} ({b}): up to date (same case hash and version) in {}; --force reruns",
                any.name(),
                dir.display()
            );
            dir
        }
        _ => {
            if let AnyCase::Dem(c) = any {
                print_warnings(c);
            }
            b.run(any, opts, refs)?
        }
    };
    match Summary::read(&dir) {
        Ok(summary) => {
            print_result(&summary, &dir);
            Ok(Some(summary))
        }
        Err(_) if ShearSummary::read(&dir).is_ok() => {
            let s = ShearSummary::read(&dir)?;
            let a = &s.averages;
            println!(
                "{}: sigma_xy = {:.4} ± {:.4}, p = {:.4} ± {:.4} m g/d^2, sigma_xy/p = {:.4} ± {:.4}, I = {:.4}, Z = {:.2}{} ({}, {:.0} s wall, {:.3e} particle-steps/s) -> {}",
                s.case,
                a.shear_stress.value,
                a.shear_stress.stderr,
                a.pressure.value,
                a.pressure.stderr,
                a.stress_ratio.value,
                a.stress_ratio.stderr,
                a.inertial_number,
                a.coordination.value,
                if a.steady { "" } else { " (NOT STEADY)" },
                s.backend,
                s.wall_seconds,
                s.particle_steps_per_second,
                dir.display()
            );
            Ok(None)
        }
        Err(_) if silo_verify::result::ladder::LadderSummary::read(&dir).is_ok() => {
            let s = silo_verify::result::ladder::LadderSummary::read(&dir)?;
            let q: Vec<String> = s
                .quantities
                .iter()
                .map(|q| {
                    format!(
                        "{} = {:.5} (analytic {}, {:+.3e}{})",
                        q.name,
                        q.value,
                        q.analytic,
                        q.error,
                        if q.pass { "" } else { ", FAIL" }
                    )
                })
                .collect();
            println!(
                "{} ({}): rung {}: {}; {:.1} s wall -> {}",
                s.case,
                s.backend,
                s.rung_number,
                q.join("; "),
                s.wall_seconds,
                dir.display()
            );
            Ok(None)
        }
        // the explicit-particles scene writes no discharge summary
        Err(_) => {
            println!("{}: done -> {}", any.name(), dir.display());
            Ok(None)
        }
    }
}

/// `silo-verify regime-map`: the map's points (run or read back) and the silo's field.
fn regime_map(
    map: &str,
    out: &Path,
    threads: Option<usize>,
    (silo, errors_of): (Option<&str>, &[String]),
    stored: Option<&Path>,
    models: &[String],
) -> Result<()> {
    let opts = run_options(
        out,
        threads,
        true,
        std::env::args().collect::<Vec<_>>().join(" "),
    );
    let points = match stored {
        Some(p) => silo_verify::regime_map::read_map(p)?,
        None => silo_verify::regime_map::run_map(map, &opts)?.0,
    };
    if !models.is_empty() {
        let (stem, file) = silo_verify::regime_map::load_map(map)?;
        let AnyCase::Dem(base) = load_any_case(&file.base)? else {
            bail!("{map}: its base `{}` is not a shear case", file.base);
        };
        let tfm = load_model_cases(models)?;
        let path = silo_verify::regime_map::figure9(
            &points,
            &tfm,
            base.file.contact.restitution,
            &out.join(format!("regime-map-{stem}")),
        )?;
        println!("-> {}", path.display());
    }
    if let Some(s) = silo {
        let AnyCase::Dem(c) = load_any_case(s)? else {
            bail!("--silo {s}: a DEM silo case is needed");
        };
        let dem_dir = out.join(&c.name).join("native-dem");
        let regime_dir = out.join(&c.name).join("regime");
        let summary = Summary::read(&dem_dir)?;
        let full_below = match (&summary.scene, &c.file.silo) {
            (SceneSummary::Particles(p), Some(s)) => {
                Some(silo_verify::regime_map::bed_height_at_window_end(
                    p.particles_initial,
                    summary.rate_fit.fraction_end,
                    summary.solid_fraction_initial,
                    s.width,
                ))
            }
            _ => None,
        };
        let field = silo_verify::regime_map::silo_regime_field(
            &points,
            &dem_dir,
            c.file.contact.friction,
            full_below,
            &regime_dir,
        )?;
        if !errors_of.is_empty() {
            let b = format!("{}-{}", c.name, Backend::NativeDem.name());
            let errors: Vec<(String, PathBuf)> = errors_of
                .iter()
                .map(|m| {
                    let name = load_any_case(m)?.name().to_string();
                    let stem = report::comparison_stem(Backend::NativeTfm.name(), &b);
                    let csv = out.join(&name).join(format!("{stem}-stress-error.csv"));
                    Ok((name, csv))
                })
                .collect::<Result<_>>()?;
            let path = silo_verify::regime_map::figure8d(&field, &errors, &regime_dir)?;
            println!("-> {}", path.display());
        }
    }
    Ok(())
}

/// The two-fluid cases named by `--models`.
fn load_model_cases(models: &[String]) -> Result<Vec<silo_verify::case::tfm::TfmCase>> {
    models
        .iter()
        .map(|m| match load_any_case(m)? {
            AnyCase::Tfm(t) => Ok(*t),
            AnyCase::Dem(d) => bail!(
                "--models {m}: `{}` is a DEM case; name two-fluid cases (e.g. tfm-silo-schaeffer)",
                d.source
            ),
        })
        .collect()
}

/// `silo-verify assess`: the a-priori assessment of continuum models on a DEM result.
fn assess(case: &str, out: &Path, backend: &str, models: &[String]) -> Result<()> {
    let c = load_any_case(case)?;
    let b = backend.parse::<Backend>()?;
    let dem_dir = out.join(c.name()).join(b.name());
    let tfm = load_model_cases(models)?;
    let (_, path) =
        silo_verify::assess::assess(&dem_dir, &tfm, &out.join(c.name()).join("a-priori"))?;
    println!("-> {}", path.display());
    Ok(())
}

/// `silo-verify compare`: two backends' results of a case (or of two cases).
fn compare(
    case: &str,
    out: &Path,
    a: Option<&str>,
    b: Option<&str>,
    b_case: Option<&str>,
) -> Result<()> {
    let c = load_any_case(case)?;
    // defaults from the scene: the native backend against the scene's reference code
    let (default_a, default_b) = match &c {
        AnyCase::Tfm(_) => ("native-tfm", "openfoam"),
        AnyCase::Dem(d) if d.file.scene == silo_verify::case::Scene::Shear => {
            ("native-dem", "lammps")
        }
        AnyCase::Dem(_) => ("native-dem", "liggghts"),
    };
    let (a, b) = (
        a.unwrap_or(default_a).parse::<Backend>()?,
        b.unwrap_or(default_b).parse::<Backend>()?,
    );
    let name_b = match b_case {
        Some(n) => load_any_case(n)?.name().to_string(),
        None => c.name().to_string(),
    };
    let (da, db) = (
        out.join(c.name()).join(a.name()),
        out.join(&name_b).join(b.name()),
    );
    if let (Ok(sa), Ok(sb)) = (ShearSummary::read(&da), ShearSummary::read(&db)) {
        let path =
            report::write_shear_comparison(&out.join(c.name()), &report::compare_shear(&sa, &sb))?;
        println!("-> {}", path.display());
        return Ok(());
    }
    let ra = report::load_result(&da)?;
    let rb = report::load_result(&db)?;
    let mut cmp = report::compare(&ra, &rb);
    if name_b != c.name() {
        cmp.b = format!("{name_b}-{b}");
    }
    let path = report::write_comparison(&out.join(c.name()), &cmp, &ra, &rb)?;
    println!("-> {}", path.display());
    Ok(())
}

/// `silo-verify gate`: each case of the target run natively (or reused when up to date)
/// and gated against its stored reference. Ok(false) when any check fails.
fn gate(target: &str, force: bool, opts: &RunOptions) -> Result<bool> {
    let (_, cases) = resolve_any(target)?;
    let mut all_pass = true;
    let mut out = Vec::new();
    for any in &cases {
        let (g, source) = match any {
            AnyCase::Dem(c) => (c.file.gate.clone(), &c.source),
            AnyCase::Tfm(t) => (t.file.gate.clone(), &t.source),
        };
        let g = g.with_context(|| {
            format!("{source}: no [gate] table; add one with `reference = \"reference/<case>/<backend>\"`")
        })?;
        let reference = report::load_reference(&g, source)?;
        let native = Backend::for_case("native", any)?;
        let variants: Vec<AnyCase> = match any {
            AnyCase::Dem(c) => std::iter::once(c.as_ref().clone())
                .chain(g.seeds.iter().map(|&s| c.with_seed(s)))
                .map(|v| AnyCase::Dem(Box::new(v)))
                .collect(),
            AnyCase::Tfm(_) => vec![any.clone()],
        };
        let mut runs = Vec::new();
        for v in &variants {
            let dir = match up_to_date(&opts.out, v, native) {
                Some(d) if !force => d,
                _ => native.run(v, opts, &ReferenceOptions::default())?,
            };
            runs.push(report::load_result(&dir)?);
        }
        let c_name = any.name();
        let ra = report::pool(&runs)?;
        let cmp = report::compare(&ra, &reference);
        let checks = report::gate_checks(&cmp, &g);
        for k in &checks {
            println!(
                "{} {:<8} {}: {:.4} (allowed {:.4})",
                if k.pass { "PASS" } else { "FAIL" },
                c_name,
                k.quantity,
                k.value,
                k.allowed
            );
            all_pass &= k.pass;
        }
        out.push(serde_json::json!({"case": c_name, "reference": g.reference, "comparison": cmp, "checks": checks}));
    }
    silo_verify::output::write_atomic(
        &opts.out.join(format!(
            "gate-{}.json",
            target.trim_end_matches(".toml").replace('/', "_")
        )),
        serde_json::to_string_pretty(&out)?.as_bytes(),
    )?;
    println!(
        "gate {target}: {}",
        if all_pass { "passed" } else { "FAILED" }
    );
    Ok(all_pass)
}

/// `silo-verify sweep`: the settings' case files, their runs, the report.
fn sweep(
    case: &str,
    vary: &silo_verify::sweep::Vary,
    backend: &str,
    tol: silo_verify::sweep::Tolerances,
    force: bool,
    opts: &RunOptions,
) -> Result<()> {
    use silo_verify::sweep;
    if !(tol.rate > 0.0 && tol.rate.is_finite() && tol.profile > 0.0 && tol.profile.is_finite()) {
        bail!("--rate-tolerance and --profile-tolerance must be positive numbers");
    }
    let base = load_any_case(case)?;
    let b = Backend::for_case(backend, &base)?;
    // a case given by path is inherited by its absolute path; a built-in one by name
    let base_ref = if Path::new(case).is_file() {
        std::fs::canonicalize(case)?.display().to_string()
    } else {
        case.trim_end_matches(".toml").to_string()
    };
    let dir = opts.out.join(sweep::sweep_dir_name(base.name(), &vary.key));
    let files = sweep::write_setting_cases(base.name(), &base_ref, vary, &dir.join("cases"))?;
    let refs = ReferenceOptions {
        ranks: 1,
        timeout: std::time::Duration::from_secs(REFERENCE_TIMEOUT_S),
        reanalyse: false,
    };
    let mut results = Vec::new();
    for (k, (value, file)) in files.iter().enumerate() {
        let any = load_any_case(&file.display().to_string())
            .with_context(|| format!("--vary {}={value}", vary.key))?;
        if !opts.quiet {
            eprintln!(
                "sweep {}: setting {}/{} ({} = {value})",
                base.name(),
                k + 1,
                files.len(),
                vary.key
            );
        }
        // a setting that ends without a result (an arrested flow, a failed solver) is a row
        // of the report, not the end of the sweep
        let run = match run_one(&any, b, force, opts, &refs) {
            Ok(_) => Ok(opts.out.join(any.name()).join(b.name())),
            Err(e) if !silo_verify::backend::process::interrupted() => {
                eprintln!("error: {e:#}");
                Err(silo_verify::expect::observe_error(&e).detail)
            }
            Err(e) => return Err(e),
        };
        results.push((value.clone(), run));
    }
    let gate = match &base {
        AnyCase::Dem(c) => c.file.gate.clone(),
        AnyCase::Tfm(t) => t.file.gate.clone(),
    };
    let reference = gate.map(|g| silo_verify::report::reference_path(&g.reference));
    let report = sweep::analyse(
        base.name(),
        vary,
        &results,
        reference.as_deref(),
        tol,
        &opts.command,
    )?;
    print!("{}", sweep::write_sweep_report(&dir, &report)?);
    println!("-> {}", dir.join("sweep.html").display());
    Ok(())
}

/// `silo-verify bench`: particle-steps per second of DEM backends side by side.
fn bench(
    case: &str,
    threads: &[usize],
    steps: u64,
    backends: &[String],
    (layout, rounds): (silo_verify::bench::BenchLayout, usize),
    opts: &RunOptions,
) -> Result<()> {
    if let AnyCase::Tfm(t) = load_any_case(case)? {
        if layout.skin.is_some() {
            bail!("--skin sets a DEM neighbour skin; {case} is a two-fluid case");
        }
        return bench_tfm(&AnyCase::Tfm(t), backends, (layout.tile, rounds), opts);
    }
    let c = load_case(case)?;
    let shear = c.file.scene == silo_verify::case::Scene::Shear;
    if let Some(skin) = layout.skin
        && !(0.01..=2.0).contains(&skin)
    {
        bail!("--skin {skin}: the neighbour skin must lie in [0.01, 2] d");
    }
    if shear && (layout.tile != 1 || layout.skin.is_some()) {
        bail!("--tile and --skin apply to a silo; {case} is a shear case");
    }
    if rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    let dem_backends = if backends.is_empty() {
        vec!["native-dem".to_string()]
    } else {
        backends.to_vec()
    };
    let mut all: Vec<silo_verify::bench::BenchRow> = Vec::new();
    for round in 0..rounds {
        if rounds > 1 && !opts.quiet {
            eprintln!("bench round {}/{rounds}", round + 1);
        }
        all.extend(bench_round(
            &c,
            threads,
            steps,
            &dem_backends,
            layout,
            opts,
        )?);
    }
    let rows = silo_verify::bench::median_rows(&all);
    print_bench_table(&c, &rows, steps, shear, rounds);
    println!("{}", serde_json::to_string(&rows)?);
    Ok(())
}

/// The bench headline's ", median of N interleaved rounds" (nothing for one round).
fn rounds_note(rounds: usize) -> String {
    if rounds > 1 {
        format!(", median of {rounds} interleaved rounds")
    } else {
        String::new()
    }
}

/// `bench <tfm-case>`: each continuum backend's whole run, one core each, `rounds` times
/// interleaved; the median wall seconds per simulated second and its ratio to the native.
fn bench_tfm(
    case: &AnyCase,
    backends: &[String],
    (tile, rounds): (usize, usize),
    opts: &RunOptions,
) -> Result<()> {
    if tile != 1 {
        bail!(
            "--tile widens a DEM silo; {} is a two-fluid case",
            case.name()
        );
    }
    if let AnyCase::Tfm(t) = case
        && t.is_box()
    {
        bail!(
            "{}: bench times silo discharges; a `tfm-box` ladder rung is not benchmarked (run it with `silo-verify run`)",
            t.name
        );
    }
    if rounds == 0 {
        bail!("--rounds must be at least 1");
    }
    let list: Vec<Backend> = if backends.is_empty() {
        vec![Backend::NativeTfm, Backend::OpenFoam]
    } else {
        backends
            .iter()
            .map(|b| Backend::for_case(b, case))
            .collect::<Result<_>>()?
    };
    let mut all = Vec::new();
    for round in 0..rounds {
        if rounds > 1 && !opts.quiet {
            eprintln!("bench round {}/{rounds}", round + 1);
        }
        let mut o = opts.clone();
        o.out = opts
            .out
            .join("bench-tfm")
            .join(format!("round-{}", round + 1));
        all.extend(silo_verify::bench::bench_tfm_round(case, &list, &o)?);
    }
    let rows = silo_verify::bench::median_tfm_rows(&all);
    println!(
        "continuum benchmark, case {} ({} cells natively), whole runs, one core each{}",
        case.name(),
        rows.first().map_or(0, |r| r.cells),
        rounds_note(rounds)
    );
    println!(
        "{:>14} {:>7} {:>7} {:>9} {:>11} {:>20} {:>16} {:>12} {:>10}",
        "backend",
        "cells",
        "steps",
        "wall s",
        "simulated s",
        "wall s / simulated s",
        "cell-steps/s",
        "time / native",
        "rate g/s"
    );
    let native = rows
        .iter()
        .find(|r| r.backend == "native-tfm")
        .map(|r| r.wall_per_simulated);
    for r in &rows {
        println!(
            "{:>14} {:>7} {:>7} {:>9.2} {:>11.4} {:>20.1} {:>16.3e} {:>12} {:>10.3}",
            r.backend,
            r.cells,
            r.steps,
            r.wall_seconds,
            r.simulated_seconds,
            r.wall_per_simulated,
            r.cell_steps_per_second,
            native.map_or("—".into(), |n| format!("{:.2}", r.wall_per_simulated / n)),
            r.rate_g_s
        );
    }
    println!("{}", serde_json::to_string(&rows)?);
    Ok(())
}

/// One round of `bench`: every backend once, at each thread count.
fn bench_round(
    c: &silo_verify::case::Case,
    threads: &[usize],
    steps: u64,
    backends: &[String],
    layout: silo_verify::bench::BenchLayout,
    opts: &RunOptions,
) -> Result<Vec<silo_verify::bench::BenchRow>> {
    let shear = c.file.scene == silo_verify::case::Scene::Shear;
    let c = c.clone();
    let mut rows = Vec::new();
    for b in backends {
        // the native DEM with its scalar pair kernel asked for by name
        let (name, kernel) = match b.as_str() {
            "native-dem-scalar" => ("native-dem", Some(silo_verify::dem::PairKernel::Scalar)),
            other => (other, None),
        };
        match name.parse::<Backend>()? {
            Backend::NativeDem if shear => rows.extend(silo_verify::bench::bench_shear(
                &c,
                threads,
                steps,
                steps / 10 + 10,
                kernel,
            )?),
            Backend::Lammps if shear => {
                rows.extend(silo_verify::bench::bench_lammps_shear(&c, opts, steps)?)
            }
            Backend::NativeDem => rows.extend(silo_verify::bench::bench_discharge(
                &c,
                opts,
                threads,
                steps,
                steps / 10 + 10,
                layout,
                kernel,
            )?),
            Backend::Liggghts => rows.extend(silo_verify::bench::bench_liggghts(
                &c, opts, threads, steps, layout,
            )?),
            Backend::Lammps => rows.extend(silo_verify::bench::bench_lammps_silo(
                &c, opts, threads, steps, layout,
            )?),
            other => bail!(
                "backend `{other}` has no benchmark for this case (silo: native-dem, native-dem-scalar, liggghts, lammps; shear: native-dem, native-dem-scalar, lammps)"
            ),
        }
    }
    Ok(rows)
}

fn print_bench_table(
    c: &silo_verify::case::Case,
    rows: &[silo_verify::bench::BenchRow],
    steps: u64,
    shear: bool,
    rounds: usize,
) {
    println!(
        "{} benchmark, case {} ({} particles at the start), {steps} steps{}",
        if shear { "shear" } else { "discharge" },
        c.name,
        rows.first().map(|r| r.particles).unwrap_or(0),
        rounds_note(rounds)
    );
    println!(
        "{:>17} {:>8} {:>12} {:>22} {:>14} {:>24} {:>12} {:>9} {:>11}",
        "backend",
        "cores",
        "wall s",
        "particle-steps/s",
        "vs 1st row",
        "vs fastest other code",
        "peak B/part",
        "rebuilds",
        "selections"
    );
    let base = rows
        .first()
        .map(|r| r.particle_steps_per_second)
        .unwrap_or(1.0);
    for r in rows {
        // the fastest row of any other code on the same number of cores (the native
        // DEM's two pair kernels are one code)
        let native = |b: &str| b.starts_with("native-dem");
        let other = rows
            .iter()
            .filter(|o| {
                o.backend != r.backend
                    && !(native(o.backend) && native(r.backend))
                    && o.threads == r.threads
            })
            .map(|o| o.particle_steps_per_second)
            .fold(f64::NAN, f64::max);
        println!(
            "{:>17} {:>8} {:>12.3} {:>22.4e} {:>14.2} {:>24} {:>12} {:>9} {:>11}",
            r.backend,
            r.threads,
            r.wall_seconds,
            r.particle_steps_per_second,
            r.particle_steps_per_second / base,
            if other.is_nan() {
                "-".to_string()
            } else {
                format!("{:.2}", r.particle_steps_per_second / other)
            },
            if r.peak_bytes_per_particle.is_nan() {
                "-".to_string()
            } else {
                format!("{:.0}", r.peak_bytes_per_particle)
            },
            r.rebuilds.map_or("-".to_string(), |n| n.to_string()),
            r.selections.map_or("-".to_string(), |n| n.to_string())
        );
    }
}

/// An existing complete result of the same case text and program version, if any.
fn up_to_date(out: &Path, c: &AnyCase, backend: Backend) -> Option<PathBuf> {
    let hash = match c {
        AnyCase::Dem(c) => &c.hash,
        AnyCase::Tfm(t) => &t.hash,
    };
    let dir = out.join(c.name()).join(backend.name());
    let p = Provenance::read(&dir)?;
    (&p.case_hash == hash && p.program_version == env!("CARGO_PKG_VERSION")).then_some(dir)
}

/// One line per result: the rate in both units beside Beverloo (and the paper, for a
/// continuum run), and the speed.
fn print_result(s: &Summary, dir: &Path) {
    // a result the analysis marks unphysical is said on the rate's line's heels, even
    // with --quiet
    for w in s.warnings.iter().filter(|w| w.starts_with("UNPHYSICAL")) {
        eprintln!("warning: {}: {w}", s.case);
    }
    let r = &s.discharge_rate;
    let r_si = &s.discharge_rate_si;
    let se = |q: &silo_verify::result::Quantity| q.stderr.unwrap_or(f64::NAN);
    match &s.scene {
        SceneSummary::Continuum(c) => println!(
            "{} ({}): discharge rate {:.3} ± {:.3} particles/sqrt(d/g) = {:.3} ± {:.3} g/s (paper {}, Beverloo {:.3} g/s); {:.0} wall s per simulated s -> {}",
            s.case,
            c.model,
            r.value,
            se(r),
            r_si.value,
            se(r_si),
            c.paper_rate_si
                .map(|p| format!("{p} g/s"))
                .unwrap_or_else(|| "-".into()),
            s.beverloo_si.value,
            c.wall_seconds_per_simulated_second,
            dir.display()
        ),
        SceneSummary::Particles(p) => println!(
            "{}: discharge rate {:.3} ± {:.3} particles/sqrt(d/g) = {:.3} ± {:.3} g/s (Beverloo {:.3} g/s); nu0 = {:.3}; {:.0} s wall, {:.3e} particle-steps/s -> {}",
            s.case,
            r.value,
            se(r),
            r_si.value,
            se(r_si),
            s.beverloo_si.value,
            s.solid_fraction_initial,
            s.wall_seconds,
            p.particle_steps_per_second,
            dir.display()
        ),
    }
}
