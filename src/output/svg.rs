//! Minimal SVG plots for people to look at: line charts (discharge curves, profiles) and a
//! heat map (midplane speed, the paper's Figure 3).

use std::fmt::Write;

const W: f64 = 640.0;
const H: f64 = 420.0;
const ML: f64 = 70.0;
const MR: f64 = 20.0;
const MT: f64 = 40.0;
const MB: f64 = 55.0;
const COLOURS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
];

/// One line of a chart; `dashed` lines are reference curves (e.g. Beverloo).
pub struct Series<'a> {
    pub label: &'a str,
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub dashed: bool,
}

fn nice_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).abs().max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| span / s <= 6.0)
        .unwrap_or(mag * 10.0);
    let mut t = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while t <= hi + 1e-9 * span {
        out.push(if t.abs() < 1e-12 * span { 0.0 } else { t });
        t += step;
    }
    out
}

fn header(title: &str) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{W}" height="{H}" viewBox="0 0 {W} {H}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{W}" height="{H}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="22" text-anchor="middle" font-size="14">{}</text>"#,
        W / 2.0,
        esc(title)
    );
    s
}

fn esc(t: &str) -> String {
    t.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn axes(s: &mut String, x: (f64, f64), y: (f64, f64), xlabel: &str, ylabel: &str) {
    let (pw, ph) = (W - ML - MR, H - MT - MB);
    let _ = writeln!(
        s,
        r#"<rect x="{ML}" y="{MT}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"#
    );
    for t in nice_ticks(x.0, x.1) {
        let px = ML + (t - x.0) / (x.1 - x.0) * pw;
        let _ = writeln!(
            s,
            r#"<line x1="{px}" y1="{}" x2="{px}" y2="{}" stroke="black"/><text x="{px}" y="{}" text-anchor="middle">{}</text>"#,
            MT + ph,
            MT + ph + 5.0,
            MT + ph + 18.0,
            fmt_tick(t)
        );
    }
    for t in nice_ticks(y.0, y.1) {
        let py = MT + ph - (t - y.0) / (y.1 - y.0) * ph;
        let _ = writeln!(
            s,
            r#"<line x1="{}" y1="{py}" x2="{ML}" y2="{py}" stroke="black"/><text x="{}" y="{}" text-anchor="end">{}</text>"#,
            ML - 5.0,
            ML - 8.0,
            py + 4.0,
            fmt_tick(t)
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">{}</text>"#,
        ML + pw / 2.0,
        H - 12.0,
        esc(xlabel)
    );
    let _ = writeln!(
        s,
        r#"<text x="16" y="{}" text-anchor="middle" transform="rotate(-90 16 {})">{}</text>"#,
        MT + ph / 2.0,
        MT + ph / 2.0,
        esc(ylabel)
    );
}

fn fmt_tick(t: f64) -> String {
    if t == 0.0 || (t.abs() >= 0.01 && t.abs() < 1e4) {
        let s = format!("{t:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{t:.1e}")
    }
}

fn range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for x in v.filter(|x| x.is_finite()) {
        lo = lo.min(x);
        hi = hi.max(x);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 {
        return (lo - 0.5, hi + 0.5);
    }
    (lo, hi)
}

/// A line chart of several series.
pub fn line_chart(title: &str, xlabel: &str, ylabel: &str, series: &[Series<'_>]) -> String {
    let xr = range(series.iter().flat_map(|s| s.x.iter().copied()));
    let yr0 = range(series.iter().flat_map(|s| s.y.iter().copied()));
    let pad = 0.05 * (yr0.1 - yr0.0);
    let yr = (yr0.0 - pad, yr0.1 + pad);
    let mut s = header(title);
    axes(&mut s, xr, yr, xlabel, ylabel);
    let (pw, ph) = (W - ML - MR, H - MT - MB);
    for (k, se) in series.iter().enumerate() {
        let c = COLOURS[k % COLOURS.len()];
        let mut pts = String::new();
        for (x, y) in se.x.iter().zip(se.y) {
            if x.is_finite() && y.is_finite() {
                let _ = write!(
                    pts,
                    "{:.2},{:.2} ",
                    ML + (x - xr.0) / (xr.1 - xr.0) * pw,
                    MT + ph - (y - yr.0) / (yr.1 - yr.0) * ph
                );
            }
        }
        let dash = if se.dashed {
            r#" stroke-dasharray="6 4""#
        } else {
            ""
        };
        let _ = writeln!(
            s,
            r#"<polyline points="{pts}" fill="none" stroke="{c}" stroke-width="1.8"{dash}/>"#
        );
        let ly = MT + 16.0 + 16.0 * k as f64;
        let _ = writeln!(
            s,
            r#"<line x1="{}" y1="{ly}" x2="{}" y2="{ly}" stroke="{c}" stroke-width="2"{dash}/><text x="{}" y="{}">{}</text>"#,
            ML + 10.0,
            ML + 34.0,
            ML + 40.0,
            ly + 4.0,
            esc(se.label)
        );
    }
    s.push_str("</svg>\n");
    s
}

fn colour_map(t: f64) -> String {
    // blue -> cyan -> yellow -> red
    let t = t.clamp(0.0, 1.0);
    let stops = [
        (0.0, [48.0, 18.0, 160.0]),
        (0.35, [30.0, 160.0, 220.0]),
        (0.7, [250.0, 220.0, 40.0]),
        (1.0, [200.0, 20.0, 20.0]),
    ];
    for w in stops.windows(2) {
        let ((a, ca), (b, cb)) = (w[0], w[1]);
        if t <= b {
            let f = (t - a) / (b - a);
            let c: Vec<u8> = (0..3)
                .map(|i| (ca[i] + f * (cb[i] - ca[i])) as u8)
                .collect();
            return format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2]);
        }
    }
    "#c81414".into()
}

/// [`heat_map`] of per-bin `values` on a regular grid given by each bin's centre (`x`, `z`,
/// row-major as the values): the grid's extent is the outer centres ± half a spacing. None
/// when the centres do not span at least two bins per axis.
pub fn heat_map_of_bins(
    title: &str,
    label: &str,
    x: &[f64],
    z: &[f64],
    values: &[f64],
) -> Option<String> {
    let distinct = |v: &[f64]| {
        let mut v = v.to_vec();
        v.sort_by(f64::total_cmp);
        v.dedup();
        v
    };
    let (xs, zs) = (distinct(x), distinct(z));
    if xs.len() < 2 || zs.len() < 2 {
        return None;
    }
    let (hx, hz) = (0.5 * (xs[1] - xs[0]), 0.5 * (zs[1] - zs[0]));
    Some(heat_map(
        title,
        label,
        xs.len(),
        zs.len(),
        (xs[0] - hx, xs[xs.len() - 1] + hx),
        (zs[0] - hz, zs[zs.len() - 1] + hz),
        values,
    ))
}

/// A heat map of `values` (row-major, `nz` rows of `nx`) over `[x0, x1] × [z0, z1]`;
/// NaN bins are left white.
#[allow(clippy::too_many_arguments)]
pub fn heat_map(
    title: &str,
    label: &str,
    nx: usize,
    nz: usize,
    x: (f64, f64),
    z: (f64, f64),
    values: &[f64],
) -> String {
    let vr = range(values.iter().copied());
    let mut s = header(title);
    // keep the aspect ratio of the domain
    let (pw0, ph0) = (W - ML - MR - 80.0, H - MT - MB);
    let scale = (pw0 / (x.1 - x.0)).min(ph0 / (z.1 - z.0));
    let (pw, ph) = ((x.1 - x.0) * scale, (z.1 - z.0) * scale);
    let (bw, bh) = (pw / nx as f64, ph / nz as f64);
    for k in 0..nz {
        for i in 0..nx {
            let v = values[k * nx + i];
            if !v.is_finite() {
                continue;
            }
            let c = colour_map((v - vr.0) / (vr.1 - vr.0));
            let _ = writeln!(
                s,
                r#"<rect x="{:.2}" y="{:.2}" width="{:.2}" height="{:.2}" fill="{c}"/>"#,
                ML + i as f64 * bw,
                MT + ph - (k + 1) as f64 * bh,
                bw + 0.3,
                bh + 0.3
            );
        }
    }
    let _ = writeln!(
        s,
        r#"<rect x="{ML}" y="{MT}" width="{pw}" height="{ph}" fill="none" stroke="black"/>"#
    );
    for t in nice_ticks(x.0, x.1) {
        let px = ML + (t - x.0) * scale;
        let _ = writeln!(
            s,
            r#"<text x="{px}" y="{}" text-anchor="middle">{}</text>"#,
            MT + ph + 16.0,
            fmt_tick(t)
        );
    }
    for t in nice_ticks(z.0, z.1) {
        let py = MT + ph - (t - z.0) * scale;
        let _ = writeln!(
            s,
            r#"<text x="{}" y="{}" text-anchor="end">{}</text>"#,
            ML - 6.0,
            py + 4.0,
            fmt_tick(t)
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}" text-anchor="middle">x / d</text><text x="20" y="{}" transform="rotate(-90 20 {})" text-anchor="middle">z / d</text>"#,
        ML + pw / 2.0,
        MT + ph + 34.0,
        MT + ph / 2.0,
        MT + ph / 2.0
    );
    // colour bar
    let bx = ML + pw + 30.0;
    for j in 0..50 {
        let t = j as f64 / 49.0;
        let _ = writeln!(
            s,
            r#"<rect x="{bx}" y="{:.2}" width="16" height="{:.2}" fill="{}"/>"#,
            MT + ph - (j + 1) as f64 * ph / 50.0,
            ph / 50.0 + 0.3,
            colour_map(t)
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{}" y="{}">{}</text><text x="{}" y="{}">{}</text><text x="{bx}" y="{}">{}</text>"#,
        bx + 20.0,
        MT + ph,
        fmt_tick(vr.0),
        bx + 20.0,
        MT + 10.0,
        fmt_tick(vr.1),
        MT - 8.0,
        esc(label)
    );
    s.push_str("</svg>\n");
    s
}
