//! Minimal SVG plots for people to look at: line charts (discharge curves, profiles) and a
//! heat map (midplane speed, the paper's Figure 3).

use super::escape_markup;
use std::fmt::Write;

const W: f64 = 830.0;
const H: f64 = 420.0;
const ML: f64 = 70.0;
/// Right margin: the legend sits there, off the data.
const MR: f64 = 210.0;
const MT: f64 = 40.0;
const MB: f64 = 55.0;
const COLOURS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
];

/// One line of a chart; `dashed` lines are reference curves (e.g. Beverloo). With `err`
/// (one standard error per point; empty for none) the points are marked with error bars.
pub struct Series<'a> {
    pub label: &'a str,
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub dashed: bool,
    pub err: &'a [f64],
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
        escape_markup(title)
    );
    s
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
        escape_markup(xlabel)
    );
    let _ = writeln!(
        s,
        r#"<text x="16" y="{}" text-anchor="middle" transform="rotate(-90 16 {})">{}</text>"#,
        MT + ph / 2.0,
        MT + ph / 2.0,
        escape_markup(ylabel)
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
    let xr0 = range(series.iter().flat_map(|s| s.x.iter().copied()));
    // points with error bars get a margin, so that no bar sits on the frame
    let xpad = if series.iter().any(|s| !s.err.is_empty()) {
        0.05 * (xr0.1 - xr0.0)
    } else {
        0.0
    };
    let xr = (xr0.0 - xpad, xr0.1 + xpad);
    let yr0 = range(series.iter().flat_map(|s| {
        s.y.iter().enumerate().flat_map(move |(i, &y)| {
            let e = s.err.get(i).copied().unwrap_or(0.0);
            [y - e, y + e]
        })
    }));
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
        let px = |x: f64| ML + (x - xr.0) / (xr.1 - xr.0) * pw;
        let py = |y: f64| MT + ph - (y - yr.0) / (yr.1 - yr.0) * ph;
        for ((&x, &y), &e) in se.x.iter().zip(se.y).zip(se.err) {
            if x.is_finite() && y.is_finite() && e.is_finite() {
                let _ = writeln!(
                    s,
                    r#"<line x1="{0:.2}" y1="{1:.2}" x2="{0:.2}" y2="{2:.2}" stroke="{c}" stroke-width="1.5"/><circle cx="{0:.2}" cy="{3:.2}" r="3.5" fill="{c}"/>"#,
                    px(x),
                    py(y - e),
                    py(y + e),
                    py(y)
                );
            }
        }
        let ly = MT + 10.0 + 18.0 * k as f64;
        let lx = W - MR + 12.0;
        let _ = writeln!(
            s,
            r#"<line x1="{}" y1="{ly}" x2="{}" y2="{ly}" stroke="{c}" stroke-width="2"{dash}/><text x="{}" y="{}" font-size="11">{}</text>"#,
            lx,
            lx + 24.0,
            lx + 30.0,
            ly + 4.0,
            escape_markup(se.label)
        );
    }
    s.push_str("</svg>\n");
    s
}

/// The colour map of a heat map.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum ColourMap {
    /// Viridis (perceptually uniform, readable in grey and by colour-blind readers), for a
    /// quantity that is only large or small: the matplotlib map sampled at nine points
    /// (`matplotlib.cm.viridis`, 0, 1/8, ..., 1).
    #[default]
    Viridis,
    /// Blue – white – red, for a signed difference on a range symmetric about zero (white
    /// at zero): ColorBrewer's 9-class RdBu (Brewer, colorbrewer2.org), reversed so that
    /// negative is blue.
    Diverging,
}

impl ColourMap {
    /// The colour at `t` in [0, 1] (clamped; NaN as 0), linear between the nine samples.
    fn at(self, t: f64) -> String {
        const VIRIDIS: [[f64; 3]; 9] = [
            [68.0, 1.0, 84.0],
            [71.0, 44.0, 122.0],
            [59.0, 81.0, 139.0],
            [44.0, 113.0, 142.0],
            [33.0, 144.0, 141.0],
            [39.0, 173.0, 129.0],
            [92.0, 200.0, 99.0],
            [170.0, 220.0, 50.0],
            [253.0, 231.0, 37.0],
        ];
        const BLUE_WHITE_RED: [[f64; 3]; 9] = [
            [33.0, 102.0, 172.0],
            [67.0, 147.0, 195.0],
            [146.0, 197.0, 222.0],
            [209.0, 229.0, 240.0],
            [247.0, 247.0, 247.0],
            [253.0, 219.0, 199.0],
            [244.0, 165.0, 130.0],
            [214.0, 96.0, 77.0],
            [178.0, 24.0, 43.0],
        ];
        let samples = match self {
            ColourMap::Viridis => &VIRIDIS,
            ColourMap::Diverging => &BLUE_WHITE_RED,
        };
        let t = if t.is_finite() {
            t.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let f = t * 8.0;
        let k = (f.floor() as usize).min(7);
        let w = f - k as f64;
        let c: Vec<u8> = (0..3)
            .map(|i| (samples[k][i] + w * (samples[k + 1][i] - samples[k][i])).round() as u8)
            .collect();
        format!("#{:02x}{:02x}{:02x}", c[0], c[1], c[2])
    }
}

/// Fill of a bin without data (empty, or masked for too few particles): light grey,
/// outside the colour map, with its own legend entry.
const NO_DATA: &str = "#d9d9d9";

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
    heat_map_of_bins_on(title, label, x, z, values, None)
}

/// [`heat_map_of_bins`] of a signed difference: the blue – white – red map on a range
/// symmetric about zero (± the largest |value|), so that white is "no difference".
pub fn heat_map_of_differences(
    title: &str,
    label: &str,
    x: &[f64],
    z: &[f64],
    values: &[f64],
) -> Option<String> {
    let span = values
        .iter()
        .filter(|v| v.is_finite())
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-12);
    heat_map_of_bins_with(
        title,
        label,
        (x, z),
        values,
        Some((-span, span)),
        ColourMap::Diverging,
    )
}

/// As [`heat_map_of_bins`] on a given colour range (maps to be read side by side share
/// one scale); None: the values' own range.
pub fn heat_map_of_bins_on(
    title: &str,
    label: &str,
    x: &[f64],
    z: &[f64],
    values: &[f64],
    colour_range: Option<(f64, f64)>,
) -> Option<String> {
    heat_map_of_bins_with(
        title,
        label,
        (x, z),
        values,
        colour_range,
        ColourMap::Viridis,
    )
}

fn heat_map_of_bins_with(
    title: &str,
    label: &str,
    (x, z): (&[f64], &[f64]),
    values: &[f64],
    colour_range: Option<(f64, f64)>,
    colour_map: ColourMap,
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
    // each value to its bin of the regular grid (the centres may come in any order)
    let bin = |v: f64, axis: &[f64], h: f64| ((v - axis[0]) / (2.0 * h)).round() as usize;
    let mut grid = vec![f64::NAN; xs.len() * zs.len()];
    for ((&xi, &zi), &v) in x.iter().zip(z).zip(values) {
        let (i, k) = (bin(xi, &xs, hx), bin(zi, &zs, hz));
        if i < xs.len() && k < zs.len() {
            grid[k * xs.len() + i] = v;
        }
    }
    Some(heat_map(&HeatMap {
        title,
        label,
        nx: xs.len(),
        nz: zs.len(),
        x: (xs[0] - hx, xs[xs.len() - 1] + hx),
        z: (zs[0] - hz, zs[zs.len() - 1] + hz),
        values: &grid,
        orifice: None,
        colour_range,
        colour_map,
    }))
}

/// A heat map's data and decorations: `values` row-major, `nz` rows of `nx`, over
/// `[x0, x1] × [z0, z1]`; the orifice's x range at z = 0 (marked on the plate) and the
/// colour range (maps read side by side share one; None: the values' own).
pub struct HeatMap<'a> {
    pub title: &'a str,
    pub label: &'a str,
    pub nx: usize,
    pub nz: usize,
    pub x: (f64, f64),
    pub z: (f64, f64),
    pub values: &'a [f64],
    pub orifice: Option<(f64, f64)>,
    pub colour_range: Option<(f64, f64)>,
    pub colour_map: ColourMap,
}

/// A heat map in its colour map (viridis, or blue – white – red for a difference) with a
/// labelled, ticked colour bar; NaN bins are grey ("no data").
pub fn heat_map(h: &HeatMap) -> String {
    let HeatMap {
        title,
        label,
        nx,
        nz,
        x,
        z,
        values,
        orifice,
        colour_range,
        colour_map,
    } = *h;
    let vr = colour_range.unwrap_or_else(|| range(values.iter().copied()));
    let mut s = header(title);
    // keep the aspect ratio of the domain
    let (pw0, ph0) = (W - ML - MR - 80.0, H - MT - MB);
    let scale = (pw0 / (x.1 - x.0)).min(ph0 / (z.1 - z.0));
    let (pw, ph) = ((x.1 - x.0) * scale, (z.1 - z.0) * scale);
    let (bw, bh) = (pw / nx as f64, ph / nz as f64);
    for k in 0..nz {
        for i in 0..nx {
            let v = values[k * nx + i];
            let c = if v.is_finite() {
                colour_map.at((v - vr.0) / (vr.1 - vr.0))
            } else {
                NO_DATA.to_string()
            };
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
        MT + ph + 46.0,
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
            colour_map.at(t)
        );
    }
    let _ = writeln!(
        s,
        r#"<rect x="{bx}" y="{MT}" width="16" height="{ph}" fill="none" stroke="black" stroke-width="0.5"/>"#
    );
    for t in nice_ticks(vr.0, vr.1) {
        let py = MT + ph - (t - vr.0) / (vr.1 - vr.0) * ph;
        let _ = writeln!(
            s,
            r#"<line x1="{}" y1="{py:.2}" x2="{}" y2="{py:.2}" stroke="black"/><text x="{}" y="{:.2}">{}</text>"#,
            bx + 16.0,
            bx + 20.0,
            bx + 23.0,
            py + 4.0,
            fmt_tick(t)
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="{bx}" y="{}">{}</text>"#,
        MT - 8.0,
        escape_markup(label)
    );
    if values.iter().any(|v| !v.is_finite()) {
        let _ = writeln!(
            s,
            r#"<rect x="{bx}" y="{}" width="16" height="10" fill="{NO_DATA}" stroke="black" stroke-width="0.5"/><text x="{}" y="{}">no data</text>"#,
            MT + ph + 12.0,
            bx + 20.0,
            MT + ph + 21.0
        );
    }
    if let Some((o0, o1)) = orifice {
        let y = MT + ph - (0.0 - z.0) * scale;
        let _ = writeln!(
            s,
            r##"<line x1="{:.2}" y1="{y:.2}" x2="{:.2}" y2="{y:.2}" stroke="#e8000b" stroke-width="4"/><text x="{:.2}" y="{:.2}" text-anchor="middle" fill="#e8000b">orifice</text>"##,
            ML + (o0 - x.0) * scale,
            ML + (o1 - x.0) * scale,
            ML + (0.5 * (o0 + o1) - x.0) * scale,
            y + 30.0
        );
    }
    s.push_str("</svg>\n");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_difference_map_is_white_at_zero_blue_below_and_red_above_on_a_symmetric_bar() {
        assert_eq!(ColourMap::Diverging.at(0.5), "#f7f7f7");
        assert_eq!(ColourMap::Diverging.at(0.0), "#2166ac");
        assert_eq!(ColourMap::Diverging.at(1.0), "#b2182b");
        assert_eq!(ColourMap::Viridis.at(0.0), "#440154");
        let (x, z) = ([0.5, 1.5, 0.5, 1.5], [0.5, 0.5, 1.5, 1.5]);
        let svg =
            heat_map_of_differences("d", "a − b", &x, &z, &[-2.0, 0.0, 1.0, f64::NAN]).unwrap();
        // bins: −2 at the blue end, 0 white, +1 three quarters up; the NaN bin grey
        assert!(svg.contains(r##"fill="#2166ac""##), "{svg}");
        assert!(svg.contains(r##"fill="#f7f7f7""##));
        assert!(svg.contains(&format!(r#"fill="{}""#, ColourMap::Diverging.at(0.75))));
        assert!(svg.contains(NO_DATA));
        // the colour bar runs from −2 to +2
        assert!(svg.contains(">-2<"), "{svg}");
        assert!(svg.contains(">2<"));
    }
}
