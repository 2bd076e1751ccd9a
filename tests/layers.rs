//! The crate's shape (README "How it works"): numerics at the bottom knowing no file format,
//! imports pointing down only, and one typed results contract that every stored reference
//! still satisfies.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(rust_files(&p));
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
    out
}

/// The top-level module a file of `src/` belongs to (`src/dem/system.rs` -> `dem`).
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap();
    let first = rel
        .components()
        .next()
        .unwrap()
        .as_os_str()
        .to_string_lossy();
    first.trim_end_matches(".rs").to_string()
}

/// Top-level modules a file names through `crate::<module>` (comments skipped).
fn imports(text: &str) -> BTreeSet<String> {
    let mut out = BTreeSet::new();
    for line in text.lines() {
        let code = line.split("//").next().unwrap_or("");
        let mut rest = code;
        while let Some(i) = rest.find("crate::") {
            let tail = &rest[i + "crate::".len()..];
            let name: String = tail
                .chars()
                .take_while(|c| c.is_alphanumeric() || *c == '_')
                .collect();
            if !name.is_empty() {
                out.insert(name);
            }
            rest = tail;
        }
    }
    out
}

fn graph() -> BTreeMap<String, BTreeSet<String>> {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    let mut g: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    for f in rust_files(&src) {
        let m = module_of(&src, &f);
        if m == "main" || m == "lib" {
            continue;
        }
        let text = std::fs::read_to_string(&f).unwrap();
        let deps = g.entry(m.clone()).or_default();
        for d in imports(&text) {
            if d != m {
                deps.insert(d);
            }
        }
    }
    g
}

#[test]
fn numerics_import_no_io_layer() {
    let g = graph();
    let io = [
        "case", "result", "backend", "output", "report", "options", "bench", "page", "figures",
    ];
    for numerics in ["dem", "tfm", "analysis"] {
        let bad: Vec<&String> = g[numerics]
            .iter()
            .filter(|d| io.contains(&d.as_str()))
            .collect();
        assert!(bad.is_empty(), "{numerics} imports {bad:?}");
    }
    // and touch no files or processes
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("src");
    for numerics in ["dem", "tfm", "analysis"] {
        for f in rust_files(&src.join(numerics)) {
            let text = std::fs::read_to_string(&f).unwrap();
            for banned in ["std::fs", "std::process", "File::", "toml::", "csv::"] {
                assert!(
                    !text.contains(banned),
                    "{} uses {banned}: numerics do no I/O",
                    f.display()
                );
            }
        }
    }
}

#[test]
fn no_import_cycle_between_modules() {
    let g = graph();
    // depth-first search for a back edge
    fn visit(
        m: &str,
        g: &BTreeMap<String, BTreeSet<String>>,
        stack: &mut Vec<String>,
        done: &mut BTreeSet<String>,
    ) {
        if done.contains(m) {
            return;
        }
        if let Some(i) = stack.iter().position(|s| s == m) {
            panic!("import cycle: {} -> {m}", stack[i..].join(" -> "));
        }
        stack.push(m.to_string());
        for d in g.get(m).into_iter().flatten() {
            if g.contains_key(d) {
                visit(d, g, stack, done);
            }
        }
        stack.pop();
        done.insert(m.to_string());
    }
    let mut done = BTreeSet::new();
    for m in g.keys() {
        visit(m, &g, &mut Vec::new(), &mut done);
    }
    assert!(g.contains_key("backend") && g.contains_key("result"));
}

#[test]
fn every_stored_reference_summary_reads_as_the_typed_summary() {
    fn summaries(dir: &Path, out: &mut Vec<PathBuf>) {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                summaries(&p, out);
            } else if p.file_name().is_some_and(|n| n == "summary.json") {
                out.push(p);
            }
        }
    }
    let mut all = Vec::new();
    summaries(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("reference"),
        &mut all,
    );
    assert!(all.len() >= 20, "found {} stored summaries", all.len());
    for p in &all {
        let dir = p.parent().unwrap();
        // a shear-scene result has its own typed summary
        let (command, case_source) = match silo_verify::result::shear::ShearSummary::read(dir) {
            Ok(s) => {
                assert!(s.averages.shear_stress.value.is_finite(), "{}", p.display());
                (s.command, s.case_source)
            }
            // a ladder rung (`tfm-box`) has its own typed summary too
            Err(_) if silo_verify::result::ladder::LadderSummary::read(dir).is_ok() => {
                let s = silo_verify::result::ladder::LadderSummary::read(dir).unwrap();
                assert!(
                    s.quantities.iter().all(|q| q.value.is_finite()),
                    "{}",
                    p.display()
                );
                (s.command, s.case_source)
            }
            Err(_) => {
                let s = silo_verify::result::Summary::read(dir).unwrap_or_else(|e| panic!("{e:#}"));
                assert!(s.discharge_rate.value.is_finite(), "{}", p.display());
                (s.command, s.case_source)
            }
        };
        assert!(
            !command.contains("/work/") && !command.contains("/tmp/"),
            "{}: command names a machine's path: {command}",
            p.display(),
        );
        assert!(
            !case_source.starts_with('/'),
            "{}: case_source names a machine's path: {case_source}",
            p.display(),
        );
    }
}
