//! Report pages a person opens in a browser: one self-contained `report.html` per result
//! directory, per comparison and per suite, and `index.html` over an output directory.
//!
//! A page is a view of files already written (summary.json, the SVG plots, the comparison
//! rows): it computes nothing, so a page regenerated from `reference/` shows the stored
//! numbers (`silo-verify report <dir>`). Rendered by minijinja from `templates/page.html`
//! (autoescaped: case names and descriptions are user text); the plots are our own SVG,
//! inlined.

use crate::output::write_atomic;
use anyhow::{Context, Result};
use serde::Serialize;
use serde_json::Value;
use std::path::{Path, PathBuf};

const TEMPLATE: &str = include_str!("../templates/page.html");

/// One table cell: text, an optional CSS class (`num`, `status-pass`, `status-fail`) and an
/// optional link.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Cell {
    pub text: String,
    pub class: &'static str,
    pub href: Option<String>,
}

impl Cell {
    pub fn text(t: impl Into<String>) -> Cell {
        Cell {
            text: t.into(),
            ..Cell::default()
        }
    }
    pub fn num(t: impl Into<String>) -> Cell {
        Cell {
            text: t.into(),
            class: "num",
            href: None,
        }
    }
    pub fn link(t: impl Into<String>, href: impl Into<String>) -> Cell {
        Cell {
            text: t.into(),
            class: "",
            href: Some(href.into()),
        }
    }
    pub fn status(pass: bool, t: impl Into<String>) -> Cell {
        Cell {
            text: t.into(),
            class: if pass { "status-pass" } else { "status-fail" },
            href: None,
        }
    }
}

/// A table: the same rows the Markdown report prints.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Table {
    pub id: String,
    pub caption: String,
    pub header: Vec<String>,
    pub rows: Vec<Vec<Cell>>,
}

impl Table {
    pub fn new(id: &str, caption: &str, header: &[&str]) -> Table {
        Table {
            id: id.into(),
            caption: caption.into(),
            header: header.iter().map(|h| h.to_string()).collect(),
            rows: Vec::new(),
        }
    }

    /// The table as GitHub Markdown (cells' `|` escaped).
    pub fn markdown(&self) -> String {
        let cell = |t: &str| t.replace('|', "\\|").replace('\n', " ");
        let mut s = format!(
            "| {} |\n|{}\n",
            self.header.join(" | "),
            "---|".repeat(self.header.len())
        );
        for r in &self.rows {
            let cells: Vec<String> = r.iter().map(|c| cell(&c.text)).collect();
            s += &format!("| {} |\n", cells.join(" | "));
        }
        s
    }
}

#[derive(Clone, Debug, Serialize)]
struct Figure {
    id: String,
    caption: String,
    file: String,
    svg: String,
}

#[derive(Clone, Debug, Serialize)]
struct Details {
    caption: String,
    rows: Vec<[String; 2]>,
}

#[derive(Clone, Debug, Serialize)]
struct FileLink {
    href: String,
    size: String,
    opens_with: &'static str,
}

/// Everything one page shows.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Page {
    title: String,
    subtitle: String,
    warnings: Vec<String>,
    notes: Vec<String>,
    tables: Vec<Table>,
    figures: Vec<Figure>,
    details: Vec<Details>,
    provenance: Vec<[String; 2]>,
    links: Vec<FileLink>,
    version: &'static str,
}

impl Page {
    pub fn new(title: &str, subtitle: &str) -> Page {
        Page {
            title: title.into(),
            subtitle: subtitle.into(),
            version: env!("CARGO_PKG_VERSION"),
            ..Page::default()
        }
    }

    pub fn table(&mut self, t: Table) -> &mut Self {
        self.tables.push(t);
        self
    }

    pub fn warning(&mut self, w: impl Into<String>) -> &mut Self {
        self.warnings.push(w.into());
        self
    }

    /// A note shown above the tables (a derived figure, how to read the page).
    pub fn note(&mut self, n: impl Into<String>) -> &mut Self {
        self.notes.push(n.into());
        self
    }

    pub fn provenance(&mut self, key: &str, value: impl Into<String>) -> &mut Self {
        self.provenance.push([key.into(), value.into()]);
        self
    }

    /// Inlines the SVG plots of `dir` whose names start with `prefix` (sorted by name).
    pub fn figures_from(&mut self, dir: &Path, prefix: &str) -> Result<&mut Self> {
        self.figures_from_under(dir, "", prefix)
    }

    /// The number of figures on the page so far.
    pub fn figure_count(&self) -> usize {
        self.figures.len()
    }

    /// [`Self::figures_from`] for the SVGs of `dir/rel` on a page written in `dir`: each
    /// figure links to `rel/<file>`. [`Self::figure_count`] tells how many were found.
    pub fn figures_from_under(&mut self, dir: &Path, rel: &str, prefix: &str) -> Result<&mut Self> {
        let link = |name: &str| {
            if rel.is_empty() {
                name.to_string()
            } else {
                format!("{rel}/{name}")
            }
        };
        let dir = &dir.join(rel);
        for name in sorted_files(dir)? {
            if !(name.starts_with(prefix) && name.ends_with(".svg")) {
                continue;
            }
            let text = std::fs::read_to_string(dir.join(&name))
                .with_context(|| format!("reading {}", dir.join(&name).display()))?;
            let svg = match text.find("<svg") {
                Some(i) => text[i..].to_string(),
                None => continue,
            };
            let stem = name.trim_end_matches(".svg");
            self.figures.push(Figure {
                id: link(stem).replace(|c: char| !c.is_ascii_alphanumeric(), "-"),
                caption: stem.replace(['_', '-'], " "),
                file: link(&name),
                svg,
            });
        }
        Ok(self)
    }

    /// Lists the data files of `dir` (and of its `snapshots/`) whose names start with
    /// `prefix`, with their sizes and the tool that opens each kind.
    pub fn links_from(&mut self, dir: &Path, prefix: &str) -> Result<&mut Self> {
        let mut names = sorted_files(dir)?;
        if dir.join("snapshots").is_dir() && prefix.is_empty() {
            names.extend(
                sorted_files(&dir.join("snapshots"))?
                    .into_iter()
                    .map(|n| format!("snapshots/{n}")),
            );
        }
        for name in names {
            if !name.starts_with(prefix) || name.ends_with(".html") || name.ends_with(".lock") {
                continue;
            }
            let size = std::fs::metadata(dir.join(&name))
                .map(|m| human_size(m.len()))
                .unwrap_or_default();
            self.links.push(FileLink {
                opens_with: opens_with(&name),
                href: name,
                size,
            });
        }
        Ok(self)
    }

    /// The page as HTML.
    pub fn render(&self) -> Result<String> {
        let mut env = minijinja::Environment::new();
        env.set_formatter(html_text);
        env.add_template("page.html", TEMPLATE)?;
        Ok(env
            .get_template("page.html")?
            .render(minijinja::value::Serde(self))?)
    }

    /// Renders the page into `path` (atomically: a reader never sees half a page).
    pub fn write(&self, path: &Path) -> Result<PathBuf> {
        write_atomic(path, self.render()?.as_bytes())
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(path.to_path_buf())
    }
}

/// Writes a template value: `| safe` values (our SVG) as they are, everything else with
/// the five HTML-significant characters escaped (minijinja's own HTML escape also turns
/// `/` into `&#x2f;`, which makes the pages' links unreadable as text).
fn html_text(
    out: &mut minijinja::Output,
    _state: &mut minijinja::State,
    value: &minijinja::Value,
) -> Result<(), minijinja::Error> {
    let io = |_| minijinja::Error::new(minijinja::ErrorKind::WriteFailure, "writing the page");
    if value.is_undefined() || value.is_none() {
        return Ok(());
    }
    let text = value.to_string();
    if value.is_safe() {
        return out.write_str(&text).map_err(io);
    }
    out.write_str(&crate::output::escape_markup(&text))
        .map_err(io)
}

fn sorted_files(dir: &Path) -> Result<Vec<String>> {
    sorted_entries(dir, false)
}

fn sorted_dirs(dir: &Path) -> Vec<String> {
    sorted_entries(dir, true).unwrap_or_default()
}

/// The names of the files (`dirs` false) or folders (`dirs` true) in `dir`, sorted.
fn sorted_entries(dir: &Path, dirs: bool) -> Result<Vec<String>> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .with_context(|| format!("listing {}", dir.display()))?
        .filter_map(|e| e.ok())
        .filter(|e| {
            e.file_type()
                .is_ok_and(|t| if dirs { t.is_dir() } else { t.is_file() })
        })
        .filter_map(|e| e.file_name().into_string().ok())
        .collect();
    v.sort();
    Ok(v)
}

fn human_size(bytes: u64) -> String {
    match bytes {
        b if b < 10_000 => format!("{b} B"),
        b if b < 10_000_000 => format!("{:.0} kB", b as f64 / 1e3),
        b => format!("{:.1} MB", b as f64 / 1e6),
    }
}

fn opens_with(name: &str) -> &'static str {
    match name.rsplit('.').next().unwrap_or("") {
        "csv" => "numpy.loadtxt(..., delimiter=',', skiprows=1), pandas, a spreadsheet",
        "h5" => "h5py, h5dump, HDFView",
        "vti" | "vtp" | "pvd" => "ParaView, VTK",
        "json" => "any JSON reader (json.load)",
        "toml" => "silo-verify run <this file>",
        "svg" => "a browser",
        "md" => "a Markdown viewer",
        "stl" => "ParaView, a CAD viewer",
        _ => "",
    }
}

/// A summary value as text: a `{value, stderr, unit}` quantity as `v ± e unit`, numbers
/// with 4 significant digits.
fn value_text(v: &Value) -> String {
    match v {
        Value::Number(n) if n.is_i64() || n.is_u64() => n.to_string(),
        Value::Number(n) => n.as_f64().map(sig4).unwrap_or_else(|| n.to_string()),
        Value::String(s) => s.clone(),
        Value::Bool(b) => b.to_string(),
        Value::Null => "-".into(),
        Value::Object(m) if m.contains_key("value") => {
            let val = m.get("value").map(value_text).unwrap_or_default();
            let err = m
                .get("stderr")
                .and_then(Value::as_f64)
                .map(|e| format!(" ± {}", sig4(e)))
                .unwrap_or_default();
            let unit = m.get("unit").and_then(Value::as_str).unwrap_or("");
            format!("{val}{err} {unit}").trim_end().to_string()
        }
        other => other.to_string(),
    }
}

/// A number with four significant digits (plain between 1e-3 and 1e6, else exponent).
pub fn sig4(x: f64) -> String {
    if !x.is_finite() {
        return x.to_string();
    }
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        let digits = (3 - x.abs().log10().floor() as i32).max(0) as usize;
        let digits = if x == 0.0 { 0 } else { digits };
        format!("{x:.digits$}")
    } else {
        format!("{x:.3e}")
    }
}

/// Keys of a summary shown first, in this order (the rest follow alphabetically).
const HEADLINE_KEYS: [&str; 14] = [
    "discharge_rate",
    "discharge_rate_si",
    "paper_rate_si",
    "beverloo",
    "beverloo_si",
    "shear_stress",
    "pressure",
    "stress_ratio",
    "solid_fraction_initial",
    "discharged_fraction",
    "end_reason",
    "wall_seconds",
    "particle_steps_per_second",
    "threads",
];

/// Keys of a summary shown as provenance rather than as results.
const PROVENANCE_KEYS: [&str; 10] = [
    "command",
    "case_source",
    "case_hash",
    "program_version",
    "liggghts_version",
    "liggghts_binary",
    "lammps_version",
    "openfoam_version",
    "deck",
    "si_particle",
];

/// A result directory's `summary.json` as JSON, whichever summary type wrote it.
pub fn summary_json(dir: &Path) -> Result<Value> {
    let path = dir.join("summary.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

/// The page of one result directory: its headline numbers, every other summary key, its
/// plots, its provenance and links to its data files.
pub fn run_page(dir: &Path) -> Result<Page> {
    let path = dir.join("summary.json");
    let s = summary_json(dir)?;
    let str_of = |k: &str| s.get(k).and_then(Value::as_str).unwrap_or("").to_string();
    let mut page = Page::new(
        &format!("{} — {}", str_of("case"), str_of("backend")),
        &str_of("description"),
    );
    let Some(obj) = s.as_object() else {
        anyhow::bail!("{}: not a JSON object", path.display());
    };
    let mut results = Table::new("results", "Results", &["quantity", "value"]);
    let mut keys: Vec<&String> = obj.keys().collect();
    keys.sort_by_key(|k| {
        HEADLINE_KEYS
            .iter()
            .position(|h| h == k)
            .unwrap_or(usize::MAX)
    });
    for k in keys {
        let v = &obj[k];
        if PROVENANCE_KEYS.contains(&k.as_str()) {
            page.provenance(k, value_text(v));
            continue;
        }
        match (k.as_str(), v) {
            ("case" | "backend" | "description", _) => {}
            ("warnings", Value::Array(ws)) => {
                for w in ws {
                    page.warning(value_text(w));
                }
            }
            (_, Value::Object(m)) if !m.contains_key("value") => {
                page.details.push(Details {
                    caption: k.clone(),
                    rows: flatten(v, ""),
                });
            }
            (_, Value::Array(a)) if a.iter().any(Value::is_object) => {
                page.details.push(Details {
                    caption: k.clone(),
                    rows: flatten(v, ""),
                });
            }
            _ => results
                .rows
                .push(vec![Cell::text(k), Cell::num(value_text(v))]),
        }
    }
    page.table(results);
    page.figures_from(dir, "")?;
    page.links_from(dir, "")?;
    Ok(page)
}

/// `key.sub[i] = value` rows of a nested JSON value.
fn flatten(v: &Value, prefix: &str) -> Vec<[String; 2]> {
    match v {
        Value::Object(m) if !m.contains_key("value") || prefix.is_empty() => m
            .iter()
            .flat_map(|(k, x)| {
                let key = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                flatten(x, &key)
            })
            .collect(),
        Value::Array(a) if a.iter().any(|x| x.is_object() || x.is_array()) => a
            .iter()
            .enumerate()
            .flat_map(|(i, x)| flatten(x, &format!("{prefix}[{i}]")))
            .collect(),
        _ => vec![[prefix.to_string(), value_text(v)]],
    }
}

/// Writes `dir/report.html` for a result directory.
pub fn write_run_page(dir: &Path) -> Result<PathBuf> {
    run_page(dir)?.write(&dir.join("report.html"))
}

/// Result directories (holding summary.json) under `out`, up to three levels down
/// (`runs/<case>/<backend>/`, a campaign's `<case>/`), sorted; directories still being
/// written (`*.partial*`) are returned apart, as incomplete.
fn result_dirs(out: &Path) -> (Vec<PathBuf>, Vec<PathBuf>) {
    fn walk(dir: &Path, depth: usize, done: &mut Vec<PathBuf>, partial: &mut Vec<PathBuf>) {
        for name in sorted_dirs(dir) {
            let d = dir.join(&name);
            if name.contains(".partial") || name.contains(".old-") {
                partial.push(d);
            } else if d.join("summary.json").is_file() {
                done.push(d);
            } else if depth > 1 && name != "snapshots" && !name.starts_with('.') {
                walk(&d, depth - 1, done, partial);
            }
        }
    }
    let (mut done, mut partial) = (Vec::new(), Vec::new());
    walk(out, 3, &mut done, &mut partial);
    (done, partial)
}

/// Writes the report page of every result directory under `out`, returning the pages.
pub fn write_pages_under(out: &Path) -> Result<Vec<PathBuf>> {
    result_dirs(out)
        .0
        .iter()
        .map(|d| write_run_page(d))
        .collect()
}

/// One row of the index: a result directory's case, backend, rate and status.
fn index_row(out: &Path, dir: &Path) -> Option<Vec<Cell>> {
    let s = summary_json(dir).ok()?;
    let rel = dir.strip_prefix(out).ok()?.to_string_lossy().to_string();
    let page = if dir.join("report.html").is_file() {
        format!("{rel}/report.html")
    } else {
        format!("{rel}/summary.json")
    };
    let rate = s
        .get("discharge_rate")
        .map(value_text)
        .or_else(|| s.get("shear_stress").map(value_text))
        .unwrap_or_else(|| "-".into());
    let warnings = s
        .get("warnings")
        .and_then(Value::as_array)
        .map_or(0, Vec::len);
    let status = Cell::status(
        true,
        match warnings {
            0 => "complete".to_string(),
            n => format!("complete, {n} warning(s)"),
        },
    );
    Some(vec![
        Cell::link(s.get("case").and_then(Value::as_str).unwrap_or("?"), page),
        Cell::text(s.get("backend").and_then(Value::as_str).unwrap_or("?")),
        Cell::num(rate),
        status,
    ])
}

/// `out/index.html`: every result under `out` (`<case>/<backend>/summary.json`), every
/// comparison and suite page beside them. Directories still being written (`*.partial`)
/// are listed as incomplete, never as results.
pub fn write_index(out: &Path) -> Result<PathBuf> {
    let mut page = Page::new(
        "silo-verify results",
        &format!("Every result under {}", out.display()),
    );
    let mut runs = Table::new(
        "runs",
        "Runs",
        &[
            "case",
            "backend",
            "discharge rate (or shear stress)",
            "status",
        ],
    );
    let mut others = Table::new("pages", "Comparisons and suites", &["page"]);
    let (done, partial) = result_dirs(out);
    for dir in &done {
        if let Some(row) = index_row(out, dir) {
            runs.rows.push(row);
        }
    }
    for dir in &partial {
        let rel = dir.strip_prefix(out).unwrap_or(dir).display().to_string();
        runs.rows.push(vec![
            Cell::text(rel),
            Cell::text("-"),
            Cell::num("-"),
            Cell::status(
                false,
                "incomplete (interrupted or still running): not a result",
            ),
        ]);
    }
    let mut page_dirs = vec![out.to_path_buf()];
    page_dirs.extend(sorted_dirs(out).into_iter().map(|c| out.join(c)));
    for d in page_dirs {
        for name in sorted_files(&d).unwrap_or_default() {
            if name.ends_with(".html") && name != "index.html" {
                let rel = d.join(&name);
                let rel = rel.strip_prefix(out).unwrap_or(&rel).display().to_string();
                others.rows.push(vec![Cell::link(&rel, &rel)]);
            }
        }
    }
    page.table(runs);
    if !others.rows.is_empty() {
        page.table(others);
    }
    page.write(&out.join("index.html"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn user_text_is_escaped_and_quantities_read_as_value_and_error() {
        let dir = tempfile::tempdir().unwrap();
        let summary = serde_json::json!({
            "case": "<script>alert(1)</script>",
            "backend": "native-dem",
            "description": "a & b",
            "discharge_rate": {"value": 6.2201, "stderr": 0.3234, "unit": "particles/sqrt(d/g)"},
            "command": "silo-verify run x",
            "warnings": ["w <1>"],
            "rate_fit": {"t_start": 1.0, "block_rates": [1.0, 2.0]}
        });
        std::fs::write(dir.path().join("summary.json"), summary.to_string()).unwrap();
        std::fs::write(dir.path().join("a.csv"), "x\n1\n").unwrap();
        let html = run_page(dir.path()).unwrap().render().unwrap();
        assert!(!html.contains("<script>alert"), "{html}");
        assert!(html.contains("&lt;script&gt;"));
        assert!(
            html.contains("6.220 ± 0.3234 particles/sqrt(d/g)"),
            "{html}"
        );
        assert!(html.contains("w &lt;1&gt;"));
        assert!(html.contains(r#"href="a.csv""#));
        assert!(html.contains("<summary>rate_fit</summary>") && html.contains("t_start"));
    }

    #[test]
    fn four_significant_digits() {
        assert_eq!(sig4(24.39912), "24.40");
        assert_eq!(sig4(0.0123456), "0.01235");
        assert_eq!(sig4(3.4e6), "3.400e6");
        assert_eq!(sig4(0.0), "0");
    }

    #[test]
    fn tables_render_as_markdown_with_escaped_bars() {
        let mut t = Table::new("t", "T", &["a", "b"]);
        t.rows.push(vec![Cell::text("x|y"), Cell::num("1")]);
        assert_eq!(t.markdown(), "| a | b |\n|---|---|\n| x\\|y | 1 |\n");
    }
}
