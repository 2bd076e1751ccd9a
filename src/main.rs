//! The `silo-verify` command line.

use anyhow::{Context, Result, bail};
use clap::{Parser, Subcommand};
use silo_verify::analysis::discharge::power_law_exponent;
use silo_verify::case::{self, AnyCase, Case, load_any_case, load_case, load_suite};
use silo_verify::run::{RunOptions, run_case};
use std::path::PathBuf;
use std::process::ExitCode;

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
    /// Run a case (name, path to a .toml) or a suite (e.g. `all`, `friction`, `orifice`).
    Run {
        target: String,
        /// Result directory; each run writes OUT/<case>/<backend>/.
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        /// Threads (default: all cores). Results are bitwise identical for any count.
        #[arg(long)]
        threads: Option<usize>,
        /// Backends to run, comma-separated: `native` (native-dem for DEM cases, native-tfm
        /// for two-fluid cases), `native-dem`, `native-tfm`, `liggghts` (discharge from the
        /// native packing), `liggghts-fill` (fill and discharge in LIGGGHTS); for two-fluid
        /// cases `openfoam` (twoPhaseEulerFoam with the case's gas, air by default) and
        /// `openfoam-inert` (the nearly inert gas). Two backends also write their comparison.
        #[arg(long, default_value = "native")]
        backend: String,
        /// MPI ranks for LIGGGHTS and OpenFOAM (`mpirun -np N ...`; 1 runs it directly).
        #[arg(long, default_value_t = 1)]
        ranks: usize,
        /// Timeout of a reference-code run, seconds.
        #[arg(long, default_value_t = 172800)]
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
    /// Compare two backends' results of a case (default native-dem against liggghts).
    Compare {
        case: String,
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        #[arg(long, default_value = "native-dem")]
        a: String,
        #[arg(long, default_value = "liggghts")]
        b: String,
        /// Read b from another case (e.g. `--b native-dem --b-case silo-paper` beside a
        /// two-fluid case: DEM against continuum on the same comparison grid).
        #[arg(long)]
        b_case: Option<String>,
    },
    /// Run a suite's cases natively and gate them against their stored references (each
    /// case's [gate] table); exit status 1 when any gated quantity is out of tolerance.
    Gate {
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
    /// List built-in cases and suites.
    List,
    /// Validate a case or suite without running it.
    Check { target: String },
    /// Particle-steps per second during discharge, at several thread counts, side by side.
    Bench {
        #[arg(default_value = "silo-paper")]
        case: String,
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        #[arg(long, default_value = "runs")]
        out: PathBuf,
        #[arg(long)]
        quiet: bool,
        /// Backends to measure side by side: native-dem, liggghts (threads = MPI ranks).
        #[arg(long, value_delimiter = ',', default_value = "native-dem")]
        backends: Vec<String>,
    },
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

fn run_options(
    out: &std::path::Path,
    threads: Option<usize>,
    quiet: bool,
    command: String,
) -> RunOptions {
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

/// Cases of a target, DEM or two-fluid.
fn resolve_any(target: &str) -> Result<(Option<String>, Vec<AnyCase>)> {
    if let Some((label, suite)) = load_suite(target)? {
        let cases = suite
            .cases
            .iter()
            .map(|c| load_any_case(c).with_context(|| format!("{label}: case `{c}`")))
            .collect::<Result<Vec<_>>>()?;
        let stem = std::path::Path::new(target)
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned());
        return Ok((stem, cases));
    }
    Ok((None, vec![load_any_case(target)?]))
}

/// The concrete backend a requested one means for a case.
fn backend_for(requested: &str, case: &AnyCase) -> Result<&'static str> {
    let tfm = matches!(case, AnyCase::Tfm(_));
    Ok(match (requested, tfm) {
        ("native", false) | ("native-dem", false) => "native-dem",
        ("native", true) | ("native-tfm", true) => "native-tfm",
        ("liggghts", false) => "liggghts",
        ("liggghts-fill", false) => "liggghts-fill",
        ("openfoam", true) => "openfoam",
        ("openfoam-inert", true) => "openfoam-inert",
        (b, true) => bail!(
            "{}: backend `{b}` does not run two-fluid cases (use native-tfm or openfoam)",
            case.name()
        ),
        (b, false) => bail!(
            "{}: backend `{b}` does not run DEM cases (use native-dem or liggghts)",
            case.name()
        ),
    })
}

/// Ok(false): ran, but a gate failed.
fn real_main() -> Result<bool> {
    let cli = Cli::parse();
    let command_line = std::env::args().collect::<Vec<_>>().join(" ");
    match cli.command {
        Command::List => {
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
        }
        Command::Check { target } => {
            let (_, any) = resolve_any(&target)?;
            for a in &any {
                if let AnyCase::Tfm(t) = a {
                    let g = t.geometry().grid();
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
                    match silo_verify::reference::openfoam::settings_for(t, None) {
                        Ok(set) => println!("    OpenFOAM would run: {}", set.label),
                        Err(e) => println!("    OpenFOAM cannot run it: {e}"),
                    }
                }
            }
            let cases: Vec<Case> = any
                .into_iter()
                .filter_map(|a| match a {
                    AnyCase::Dem(c) => Some(*c),
                    AnyCase::Tfm(_) => None,
                })
                .collect();
            for c in &cases {
                for w in &c.warnings {
                    eprintln!("warning: {w}");
                }
                println!(
                    "ok  {:<16} {} contact, t_c = {:.4e}, dt = {:.4e} sqrt(d/g), hash {}",
                    c.name,
                    c.contact.pair.name(),
                    c.contact.collision_time,
                    c.dt,
                    &c.hash[..12]
                );
            }
        }
        Command::Run {
            target,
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
            let requested: Vec<&str> = backend.split(',').map(str::trim).collect();
            if reanalyse && let Some(b) = requested.iter().find(|b| !b.starts_with("openfoam")) {
                bail!(
                    "--reanalyse re-parses a kept OpenFOAM case directory; backend `{b}` keeps none (use --backend openfoam or openfoam-inert)"
                );
            }
            let (suite, mut cases) = resolve_any(&target)?;
            if let Some(s) = seed {
                for c in &mut cases {
                    if let AnyCase::Dem(d) = c {
                        **d = d.with_seed(s);
                    }
                }
            }
            let mut opts = run_options(&out, threads, quiet, command_line);
            if let Some(dir) = packing_cache {
                opts.packing_cache = dir;
            }
            let mut rows = Vec::new();
            for any in &cases {
                let backends = requested
                    .iter()
                    .map(|b| backend_for(b, any))
                    .collect::<Result<Vec<_>>>()?;
                for b in &backends {
                    let dir = match (any, up_to_date_any(&out, any, b)) {
                        (_, Some(dir)) if !force && !reanalyse => {
                            eprintln!(
                                "{} ({b}): up to date (same case hash and version) in {}; --force reruns",
                                any.name(),
                                dir.display()
                            );
                            dir
                        }
                        (AnyCase::Tfm(t), _) if b.starts_with("openfoam") && reanalyse => {
                            silo_verify::reference::openfoam::reanalyse_openfoam_case(t, &opts, b)
                                .with_context(|| {
                                format!("case `{}` ({}), re-analysing {b}", t.name, t.source)
                            })?
                        }
                        (AnyCase::Tfm(t), _) if b.starts_with("openfoam") => {
                            silo_verify::reference::openfoam::run_openfoam_case(
                                t,
                                &opts,
                                b,
                                ranks,
                                std::time::Duration::from_secs(timeout),
                            )
                            .with_context(|| {
                                format!("case `{}` ({}), backend {b}", t.name, t.source)
                            })?
                        }
                        (AnyCase::Tfm(t), _) => silo_verify::tfm::run::run_tfm_case(t, &opts)
                            .with_context(|| {
                                format!("case `{}` ({}), backend native-tfm", t.name, t.source)
                            })?,
                        (AnyCase::Dem(c), _) if b.starts_with("liggghts") => {
                            for w in &c.warnings {
                                eprintln!("warning: {w}");
                            }
                            let run = if *b == "liggghts-fill" {
                                silo_verify::reference::liggghts::run_silo_case_with_fill
                            } else {
                                silo_verify::reference::liggghts::run_silo_case
                            };
                            run(c, &opts, ranks, std::time::Duration::from_secs(timeout))
                                .with_context(|| {
                                    format!("case `{}` ({}), backend {b}", c.name, c.source)
                                })?
                        }
                        (AnyCase::Dem(c), _) => {
                            for w in &c.warnings {
                                eprintln!("warning: {w}");
                            }
                            run_case(c, &opts)
                                .with_context(|| format!("case `{}` ({})", c.name, c.source))?
                        }
                    };
                    let summary: serde_json::Value =
                        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json"))?)?;
                    print_result(&summary, &dir);
                    if b.starts_with("native") {
                        rows.push(summary);
                    }
                }
            }
            let backends: Vec<&str> = match cases.first() {
                Some(c) if cases.len() == 1 => requested
                    .iter()
                    .map(|b| backend_for(b, c))
                    .collect::<Result<Vec<_>>>()?,
                _ => Vec::new(),
            };
            let cases: Vec<&str> = cases.iter().map(|c| c.name()).collect();
            if backends.len() == 2 {
                for c in &cases {
                    let ra = silo_verify::report::load_result(&out.join(c).join(backends[0]))?;
                    let rb = silo_verify::report::load_result(&out.join(c).join(backends[1]))?;
                    let cmp = silo_verify::report::compare(&ra, &rb);
                    silo_verify::report::write_comparison(&out.join(c), &cmp, &ra, &rb)?;
                }
            }
            if let Some(name) = suite {
                write_suite_report(&out, &name, &rows)?;
            }
        }
        Command::Compare {
            case,
            out,
            a,
            b,
            b_case,
        } => {
            let c = load_any_case(&case)?;
            let name_b = match &b_case {
                Some(n) => load_any_case(n)?.name().to_string(),
                None => c.name().to_string(),
            };
            let ra = silo_verify::report::load_result(&out.join(c.name()).join(&a))?;
            let rb = silo_verify::report::load_result(&out.join(&name_b).join(&b))?;
            let mut cmp = silo_verify::report::compare(&ra, &rb);
            if name_b != c.name() {
                cmp.b = format!("{name_b}-{b}");
            }
            let path = silo_verify::report::write_comparison(&out.join(c.name()), &cmp, &ra, &rb)?;
            println!("-> {}", path.display());
        }
        Command::Gate {
            target,
            out,
            threads,
            quiet,
            force,
        } => {
            let (_, cases) = resolve_any(&target)?;
            let opts = run_options(&out, threads, quiet, command_line);
            let mut all_pass = true;
            let mut report = Vec::new();
            for any in &cases {
                let (g, source) = match any {
                    AnyCase::Dem(c) => (c.file.gate.clone(), &c.source),
                    AnyCase::Tfm(t) => (t.file.gate.clone(), &t.source),
                };
                let g = g.with_context(|| {
                    format!("{source}: no [gate] table; add one with `reference = \"reference/<case>/<backend>\"`")
                })?;
                let reference = silo_verify::report::load_reference(&g, source)?;
                let mut runs = Vec::new();
                match any {
                    AnyCase::Dem(c) => {
                        let variants: Vec<Case> = std::iter::once(c.as_ref().clone())
                            .chain(g.seeds.iter().map(|&s| c.with_seed(s)))
                            .collect();
                        for v in &variants {
                            let dir = match up_to_date(&out, v, "native-dem") {
                                Some(d) if !force => d,
                                _ => run_case(v, &opts)
                                    .with_context(|| format!("case `{}` ({})", v.name, v.source))?,
                            };
                            runs.push(silo_verify::report::load_result(&dir)?);
                        }
                    }
                    AnyCase::Tfm(t) => {
                        let dir = match up_to_date_any(&out, any, "native-tfm") {
                            Some(d) if !force => d,
                            _ => silo_verify::tfm::run::run_tfm_case(t, &opts)
                                .with_context(|| format!("case `{}` ({})", t.name, t.source))?,
                        };
                        runs.push(silo_verify::report::load_result(&dir)?);
                    }
                }
                let c_name = any.name();
                let ra = silo_verify::report::pool(&runs)?;
                let cmp = silo_verify::report::compare(&ra, &reference);
                let checks = silo_verify::report::gate_checks(&cmp, &g);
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
                report.push(serde_json::json!({"case": c_name, "reference": g.reference, "comparison": cmp, "checks": checks}));
            }
            silo_verify::output::write_atomic(
                &out.join(format!(
                    "gate-{}.json",
                    target.trim_end_matches(".toml").replace('/', "_")
                )),
                serde_json::to_string_pretty(&report)?.as_bytes(),
            )?;
            println!(
                "gate {target}: {}",
                if all_pass { "passed" } else { "FAILED" }
            );
            return Ok(all_pass);
        }
        Command::Bench {
            case,
            threads,
            steps,
            out,
            quiet,
            backends,
        } => {
            let c = load_case(&case)?;
            let opts = run_options(&out, Some(1), quiet, command_line);
            let mut rows = Vec::new();
            for b in &backends {
                match b.as_str() {
                    "native-dem" => rows.extend(silo_verify::bench::bench_discharge(
                        &c,
                        &opts,
                        &threads,
                        steps,
                        steps / 10 + 10,
                    )?),
                    "liggghts" => rows.extend(silo_verify::bench::bench_liggghts(
                        &c, &opts, &threads, steps,
                    )?),
                    other => bail!("unknown backend `{other}` (native-dem, liggghts)"),
                }
            }
            println!(
                "discharge benchmark, case {} ({} particles at the opening), {steps} steps",
                c.name,
                rows.first().map(|r| r.particles).unwrap_or(0)
            );
            println!(
                "{:>11} {:>8} {:>12} {:>22} {:>14}",
                "backend", "cores", "wall s", "particle-steps/s", "vs 1st row"
            );
            let base = rows
                .first()
                .map(|r| r.particle_steps_per_second)
                .unwrap_or(1.0);
            for r in &rows {
                println!(
                    "{:>11} {:>8} {:>12.3} {:>22.4e} {:>14.2}",
                    r.backend,
                    r.threads,
                    r.wall_seconds,
                    r.particle_steps_per_second,
                    r.particle_steps_per_second / base
                );
            }
            println!("{}", serde_json::to_string(&rows)?);
        }
    }
    Ok(true)
}

fn up_to_date_any(out: &std::path::Path, c: &AnyCase, backend: &str) -> Option<PathBuf> {
    let hash = match c {
        AnyCase::Dem(c) => &c.hash,
        AnyCase::Tfm(t) => &t.hash,
    };
    up_to_date_result(out, c.name(), hash, backend)
}

fn up_to_date(out: &std::path::Path, c: &Case, backend: &str) -> Option<PathBuf> {
    up_to_date_result(out, &c.name, &c.hash, backend)
}

/// An existing complete result of the same case text and program version, if any.
fn up_to_date_result(
    out: &std::path::Path,
    name: &str,
    hash: &str,
    backend: &str,
) -> Option<PathBuf> {
    let dir = out.join(name).join(backend);
    let s: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).ok()?).ok()?;
    (s["case_hash"] == hash && s["program_version"] == env!("CARGO_PKG_VERSION")).then_some(dir)
}

fn num(v: &serde_json::Value, path: &[&str]) -> f64 {
    let mut x = v;
    for p in path {
        x = &x[*p];
    }
    x.as_f64().unwrap_or(f64::NAN)
}

fn print_result(s: &serde_json::Value, dir: &std::path::Path) {
    if s.get("discharge_rate").is_none() {
        println!(
            "{}: done in {:.1} s -> {}",
            s["case"].as_str().unwrap_or("?"),
            num(s, &["wall_seconds"]),
            dir.display()
        );
        return;
    }
    if s.get("wall_seconds_per_simulated_second").is_some() {
        println!(
            "{} ({}): discharge rate {:.3} ± {:.3} particles/sqrt(d/g) = {:.3} ± {:.3} g/s (paper {}, Beverloo {:.3} g/s); {:.0} wall s per simulated s -> {}",
            s["case"].as_str().unwrap_or("?"),
            s["model"].as_str().unwrap_or("?"),
            num(s, &["discharge_rate", "value"]),
            num(s, &["discharge_rate", "stderr"]),
            num(s, &["discharge_rate_si", "value"]),
            num(s, &["discharge_rate_si", "stderr"]),
            s["paper_rate_si"]
                .as_f64()
                .map(|p| format!("{p} g/s"))
                .unwrap_or_else(|| "-".into()),
            num(s, &["beverloo_si", "value"]),
            num(s, &["wall_seconds_per_simulated_second"]),
            dir.display()
        );
        return;
    }
    println!(
        "{}: discharge rate {:.3} ± {:.3} particles/sqrt(d/g) = {:.3} ± {:.3} g/s (Beverloo {:.3} g/s); nu0 = {:.3}; {:.0} s wall, {:.3e} particle-steps/s -> {}",
        s["case"].as_str().unwrap_or("?"),
        num(s, &["discharge_rate", "value"]),
        num(s, &["discharge_rate", "stderr"]),
        num(s, &["discharge_rate_si", "value"]),
        num(s, &["discharge_rate_si", "stderr"]),
        num(s, &["beverloo_si", "value"]),
        num(s, &["solid_fraction_initial"]),
        num(s, &["wall_seconds"]),
        num(s, &["particle_steps_per_second"]),
        dir.display()
    );
}

/// `OUT/suite-<name>.md` and `.json`: a table of the suite's rates, plus the power-law
/// exponent of rate against orifice size when the suite varies it.
fn write_suite_report(out: &std::path::Path, name: &str, rows: &[serde_json::Value]) -> Result<()> {
    let mut md = format!(
        "# Suite `{name}`\n\n| case | rate (particles/sqrt(d/g)) | rate (g/s) | Beverloo (g/s) | nu0 |\n|---|---|---|---|---|\n"
    );
    let mut orifice = Vec::new();
    let mut effective = Vec::new();
    let mut rates = Vec::new();
    for s in rows {
        let case = s["case"].as_str().unwrap_or("?");
        md += &format!(
            "| {case} | {:.3} ± {:.3} | {:.3} ± {:.3} | {:.3} | {:.3} |\n",
            num(s, &["discharge_rate", "value"]),
            num(s, &["discharge_rate", "stderr"]),
            num(s, &["discharge_rate_si", "value"]),
            num(s, &["discharge_rate_si", "stderr"]),
            num(s, &["beverloo_si", "value"]),
            num(s, &["solid_fraction_initial"]),
        );
        if let Ok(c) = load_case(case)
            && let Some(silo) = &c.file.silo
        {
            orifice.push(silo.orifice_size);
            effective.push(silo.orifice_size - c.file.beverloo.k * c.file.particle().diameter);
            rates.push(num(s, &["discharge_rate", "value"]));
        }
    }
    let mut extra = serde_json::Map::new();
    if let (Some(first), Some(last)) = (rates.first(), rates.last()) {
        let change = (last - first) / first;
        md += &format!(
            "
Rate change from the first to the last case: {:+.1} %\n",
            100.0 * change
        );
        extra.insert(
            "relative_change_first_to_last".into(),
            serde_json::json!(change),
        );
    }
    let distinct = orifice.windows(2).any(|w| w[0] != w[1]);
    if distinct && let Some((b, se)) = power_law_exponent(&orifice, &rates) {
        md += &format!(
            "\nFitted exponent of rate against D: {b:.2} ± {se:.2} (paper Figure 5a: 2.4)\n"
        );
        extra.insert(
            "orifice_exponent".into(),
            serde_json::json!({"value": b, "stderr": se}),
        );
        if let Some((b, se)) = power_law_exponent(&effective, &rates) {
            md += &format!(
                "Fitted exponent of rate against D - k d (Beverloo's form, k from the case): {b:.2} ± {se:.2} (Beverloo: 2.5)\n"
            );
            extra.insert(
                "orifice_exponent_beverloo_form".into(),
                serde_json::json!({"value": b, "stderr": se}),
            );
        }
    }
    let json = serde_json::json!({"suite": name, "runs": rows, "derived": extra});
    silo_verify::output::write_atomic(
        &out.join(format!("suite-{name}.json")),
        serde_json::to_string_pretty(&json)?.as_bytes(),
    )?;
    silo_verify::output::write_atomic(&out.join(format!("suite-{name}.md")), md.as_bytes())?;
    print!("{md}");
    Ok(())
}
