//! Case validation under mutation: every built-in case, mutated by a seeded generator (one
//! key replaced by NaN, an infinity, a negative, zero, a tiny or huge number, a string
//! with a newline, a wrong type, or removed), goes through the loader. No mutation may
//! panic; every refusal names the file and either the key or the TOML position; and the
//! classes of invalid input that were once accepted are refused.

use rand::{Rng, SeedableRng};
use silo_verify::case::{BUILTIN_CASES, load_any_case};
use std::path::Path;

/// Every leaf of a table, as a path of keys (array elements by index).
fn leaves(v: &toml::Value, path: &mut Vec<String>, out: &mut Vec<Vec<String>>) {
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                path.push(k.clone());
                leaves(x, path, out);
                path.pop();
            }
        }
        toml::Value::Array(a) if a.iter().all(|x| !x.is_table()) => {
            out.push(path.clone());
            for (i, x) in a.iter().enumerate() {
                path.push(format!("#{i}"));
                leaves(x, path, out);
                path.pop();
            }
        }
        _ => out.push(path.clone()),
    }
}

fn slot<'a>(v: &'a mut toml::Value, path: &[String]) -> &'a mut toml::Value {
    path.iter().fold(v, |v, k| match k.strip_prefix('#') {
        Some(i) => &mut v.as_array_mut().unwrap()[i.parse::<usize>().unwrap()],
        None => v.as_table_mut().unwrap().get_mut(k).unwrap(),
    })
}

fn mutation(rng: &mut impl Rng) -> Option<toml::Value> {
    use toml::Value::*;
    Some(match rng.gen_range(0..14) {
        0 => Float(f64::NAN),
        1 => Float(f64::INFINITY),
        2 => Float(f64::NEG_INFINITY),
        3 => Float(-1.0),
        4 => Float(0.0),
        5 => Float(5e-324),
        6 => Float(1e308),
        7 => Integer(i64::MAX),
        8 => Integer(-7),
        9 => String("x\ny".into()),
        10 => String("../../escape".into()),
        11 => Boolean(true),
        12 => Array(vec![]),
        _ => return None, // remove the key
    })
}

/// Loads `text` as a case file in `dir`; Err(message) or Ok(()), and a panic is reported.
fn load(dir: &Path, name: &str, text: &str) -> Result<Result<(), String>, String> {
    let p = dir.join(format!("{name}.toml"));
    std::fs::write(&p, text).unwrap();
    let path = p.to_str().unwrap().to_string();
    std::panic::catch_unwind(|| load_any_case(&path).map(|_| ()).map_err(|e| e.to_string()))
        .map_err(|e| {
            e.downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default()
        })
}

#[test]
fn mutated_cases_never_panic_and_every_error_names_file_and_key() {
    let dir = tempfile::tempdir().unwrap();
    // the data files the explicit cases name sit beside them
    std::fs::copy(
        "tests/data/two-spheres.csv",
        dir.path().join("two-spheres.csv"),
    )
    .unwrap();
    let mut sources: Vec<(String, String)> = BUILTIN_CASES
        .iter()
        .map(|(n, t)| (n.to_string(), t.to_string()))
        .collect();
    sources.push((
        "periodic-collision".into(),
        std::fs::read_to_string("tests/data/periodic-collision.toml").unwrap(),
    ));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(20261216);
    let (mut n, mut refused, mut accepted) = (0, 0, 0);
    let mut panics = Vec::new();
    let mut vague = Vec::new();
    while n < 600 {
        let (name, text) = &sources[rng.gen_range(0..sources.len())];
        let mut v: toml::Value = toml::from_str(text).unwrap();
        let mut all = Vec::new();
        leaves(&v, &mut Vec::new(), &mut all);
        all.retain(|p| p.first().is_some_and(|k| k != "base"));
        if all.is_empty() {
            continue;
        }
        let path = all[rng.gen_range(0..all.len())].clone();
        match mutation(&mut rng) {
            Some(m) => *slot(&mut v, &path) = m,
            None => {
                let (last, parent) = path.split_last().unwrap();
                if last.starts_with('#') {
                    continue;
                }
                slot(&mut v, parent).as_table_mut().unwrap().remove(last);
            }
        }
        let mutated = toml::to_string(&v).unwrap();
        let stem = format!("m{n}-{name}");
        n += 1;
        match load(dir.path(), &stem, &mutated) {
            Err(p) => panics.push(format!("{stem} ({}): {p}", path.join("."))),
            Ok(Ok(())) => accepted += 1,
            Ok(Err(e)) => {
                refused += 1;
                let names_file = e.contains(&format!("{stem}.toml"));
                let names_where = e.contains("key `")
                    || e.contains("line ")
                    || e.contains("missing field")
                    || e.contains("unknown field")
                    || e.contains("invalid type")
                    || e.contains("unknown variant")
                    || e.contains("in `");
                if !(names_file && names_where && e.contains("fix:")) {
                    vague.push(format!("{stem} ({}): {e}", path.join(".")));
                }
            }
        }
    }
    eprintln!(
        "fuzzed {n} cases: {refused} refused, {accepted} accepted, {} panics, {} errors without file/key/fix",
        panics.len(),
        vague.len()
    );
    assert!(panics.is_empty(), "panics:\n{}", panics.join("\n"));
    assert!(
        vague.is_empty(),
        "errors without file, key or fix:\n{}",
        vague.join("\n")
    );
    assert!(
        refused > n / 2,
        "most of these mutations are invalid: {refused} of {n} refused"
    );
}

#[test]
fn the_invalid_classes_once_accepted_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        "tests/data/two-spheres.csv",
        dir.path().join("two-spheres.csv"),
    )
    .unwrap();
    let explicit = std::fs::read_to_string("tests/data/periodic-collision.toml").unwrap();
    let dem = |extra: &str| format!("base = \"silo-quick\"\n{extra}");
    let tfm = |extra: &str| format!("base = \"tfm-silo-quick\"\n{extra}");
    let particles = |from: &str, to: &str| explicit.replace(from, to);
    let cases: Vec<(&str, String)> = vec![
        ("fill.min_time nan", dem("[silo.fill]\nmin_time = nan\n")),
        (
            "fill.min_time negative",
            dem("[silo.fill]\nmin_time = -1.0\n"),
        ),
        (
            "fill.min_time > max_time",
            dem("[silo.fill]\nmin_time = 100.0\nmax_time = 50.0\n"),
        ),
        ("output.bin 0", dem("[output]\nbin = 0.0\n")),
        ("output.bin negative", dem("[output]\nbin = -2.0\n")),
        (
            "output.profile_bin nan",
            dem("[output]\nprofile_bin = nan\n"),
        ),
        (
            "output.profile_height negative",
            dem("[output]\nprofile_height = -1.0\n"),
        ),
        ("rate_blocks 0", dem("[silo.discharge]\nrate_blocks = 0\n")),
        ("rate_blocks 1", dem("[silo.discharge]\nrate_blocks = 1\n")),
        (
            "rate_window decreasing",
            dem("[silo.discharge]\nrate_window = [0.6, 0.1]\n"),
        ),
        (
            "rate_window out of range",
            dem("[silo.discharge]\nrate_window = [0.1, 1.5]\n"),
        ),
        (
            "gravity nan",
            particles("gravity = [0.0, 0.0, 0.0]", "gravity = [0.0, 0.0, nan]"),
        ),
        (
            "domain nan",
            particles("domain_hi = [4.0, 4.0, 4.0]", "domain_hi = [4.0, nan, 4.0]"),
        ),
        (
            "trajectory_interval 0",
            particles("trajectory_interval = 0.1", "trajectory_interval = 0.0"),
        ),
        (
            "trajectory_interval negative",
            particles("trajectory_interval = 0.1", "trajectory_interval = -0.1"),
        ),
        (
            "particles.file missing",
            particles("file = \"two-spheres.csv\"", "file = \"missing.csv\""),
        ),
        (
            "particles.file a directory",
            particles("file = \"two-spheres.csv\"", "file = \".\""),
        ),
        (
            "particles.file /dev/zero",
            particles("file = \"two-spheres.csv\"", "file = \"/dev/zero\""),
        ),
        (
            "characteristic_velocity 0",
            dem("[contact]\ncharacteristic_velocity = 0.0\n"),
        ),
        (
            "characteristic_velocity nan",
            dem("[contact]\ncharacteristic_velocity = nan\n"),
        ),
        ("kn tiny", dem("[contact]\nkn = 1e-308\n")),
        ("kn huge", dem("[contact]\nkn = 1e300\n")),
        ("dt 64 t_c", dem("[time]\ndt = 1.0\n")),
        (
            "gate negative",
            dem("[gate]\nreference = \"reference/silo-quick/liggghts\"\nrate_sigma = -1.0\n"),
        ),
        (
            "particles i64 max",
            dem("[silo]\nparticles = 9223372036854775807\n"),
        ),
        ("name traversal", dem("name = \"../../x\"\n")),
        ("name absolute", dem("name = \"/tmp/x\"\n")),
        ("name dot-dot", dem("name = \"..\"\n")),
        ("name empty", dem("name = \"\"\n")),
        ("name packing cache", dem("name = \".packings\"\n")),
        ("tfm max_outer 0", tfm("[numerics]\nmax_outer = 0\n")),
        ("tfm max_outer 1", tfm("[numerics]\nmax_outer = 1\n")),
        ("tfm headspace nan", tfm("[geometry]\nheadspace = nan\n")),
        ("tfm dz 5e-324", tfm("[geometry]\ndz = 5e-324\n")),
        ("tfm dz 1e-12", tfm("[geometry]\ndz = 1e-12\n")),
        (
            "tfm cells beyond the limit",
            tfm("[geometry]\ndx = 0.01\ndz = 0.01\ndz_below = 0.01\n"),
        ),
        ("tfm output.bin negative", tfm("[output]\nbin = -2.0\n")),
        ("tfm output.bin 0", tfm("[output]\nbin = 0.0\n")),
        ("tfm rate_blocks 1", tfm("[run]\nrate_blocks = 1\n")),
        (
            "tfm rate_window decreasing",
            tfm("[run]\nrate_window = [0.5, 0.2]\n"),
        ),
        (
            "tfm outer_accept below outer_tol",
            tfm("[numerics]\nouter_accept = 1e-9\n"),
        ),
        (
            "tfm gate negative",
            tfm("[gate]\nreference = \"reference/tfm-silo-quick/openfoam\"\nrate_sigma = -3.0\n"),
        ),
        ("tfm name traversal", tfm("name = \"../x\"\n")),
    ];
    let mut accepted = Vec::new();
    for (i, (what, text)) in cases.iter().enumerate() {
        match load(dir.path(), &format!("c{i}"), text) {
            Err(p) => panic!("{what}: panicked: {p}"),
            Ok(Ok(())) => accepted.push(*what),
            Ok(Err(e)) => assert!(
                e.contains(&format!("c{i}.toml")) && e.contains("fix:"),
                "{what}: {e}"
            ),
        }
    }
    assert!(accepted.is_empty(), "accepted: {accepted:?}");
    // non-UTF-8 text is reported with its byte offset
    let p = dir.path().join("latin1.toml");
    std::fs::write(&p, b"description = \"caf\xe9\"\n").unwrap();
    let e = load_any_case(p.to_str().unwrap()).unwrap_err().to_string();
    assert!(e.contains("offset 18"), "{e}");
}
