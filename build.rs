//! Embeds every case and suite file of `cases/` in the binary (`case::builtin`), so the
//! list of built-in cases is the folder's contents rather than a hand-kept table.

use std::fmt::Write as _;
use std::path::Path;

fn toml_files(dir: &Path) -> Vec<(String, String)> {
    let mut out: Vec<(String, String)> = std::fs::read_dir(dir)
        .map(|rd| {
            rd.filter_map(|e| e.ok())
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .filter_map(|p| {
                    let stem = p.file_stem()?.to_str()?.to_string();
                    let abs = std::fs::canonicalize(&p).ok()?;
                    Some((stem, abs.to_str()?.to_string()))
                })
                .collect()
        })
        .unwrap_or_default();
    out.sort();
    out
}

fn table(name: &str, doc: &str, files: &[(String, String)]) -> String {
    let mut s = format!("/// {doc}\npub const {name}: &[(&str, &str)] = &[\n");
    for (stem, path) in files {
        let _ = writeln!(s, "    ({stem:?}, include_str!({path:?})),");
    }
    s.push_str("];\n");
    s
}

fn main() {
    println!("cargo:rerun-if-changed=cases");
    println!("cargo:rerun-if-changed=cases/suites");
    println!("cargo:rerun-if-changed=cases/maps");
    let cases = toml_files(Path::new("cases"));
    let suites = toml_files(Path::new("cases/suites"));
    let maps = toml_files(Path::new("cases/maps"));
    let mut s = table(
        "BUILTIN_CASES",
        "Case files of `cases/`, embedded at build time.",
        &cases,
    );
    s += &table(
        "BUILTIN_SUITES",
        "Suite files of `cases/suites/`, embedded at build time.",
        &suites,
    );
    s += &table(
        "BUILTIN_MAPS",
        "Regime-map files of `cases/maps/`, embedded at build time.",
        &maps,
    );
    let out = std::env::var("OUT_DIR").expect("cargo sets OUT_DIR");
    std::fs::write(Path::new(&out).join("builtin_cases.rs"), s).expect("writing OUT_DIR");
}
