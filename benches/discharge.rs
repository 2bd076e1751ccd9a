//! `cargo bench`: particle-steps per second during discharge of the settled paper silo at
//! 1 and 2 threads (the same measurement as `silo-verify bench silo-paper`).
//! SILO_BENCH_CASE picks another case; the settled packing is cached in target/bench-runs.
use silo_verify::case::load_case;
use silo_verify::options::RunOptions;

fn main() {
    let name = std::env::var("SILO_BENCH_CASE").unwrap_or_else(|_| "silo-paper".into());
    let case = load_case(&name).expect("bench case");
    let out = std::path::PathBuf::from("target/bench-runs");
    let opts = RunOptions {
        packing_cache: out.join(".packings"),
        out,
        threads: 1,
        quiet: false,
        command: "cargo bench".into(),
    };
    let rows = silo_verify::bench::bench_discharge(
        &case,
        &opts,
        &[1, 2],
        2000,
        210,
        silo_verify::bench::BenchLayout::AS_IS,
        None,
    )
    .expect("bench");
    for r in &rows {
        println!(
            "discharge/{}/threads={}: {:.4e} particle-steps/s ({} particles, {} steps, {:.3} s)",
            case.name, r.threads, r.particle_steps_per_second, r.particles, r.steps, r.wall_seconds
        );
    }
    if rows.len() == 2 {
        println!(
            "speedup 2 threads / 1 thread: {:.2}",
            rows[1].particle_steps_per_second / rows[0].particle_steps_per_second
        );
    }
}
