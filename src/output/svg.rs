//! SVG plots for people to look at: line charts (discharge curves, profiles) and heat maps
//! (midplane speed, the paper's Figure 3; difference maps), drawn with the `plotters`
//! crate's SVG backend (text is left to the browser: no font library). This module holds
//! the layout (legend right of the data, aspect ratio of the domain, colour bar) and the
//! colour maps (viridis; blue – white – red), which plotters 0.3 does not provide.

const W: f64 = 830.0;
const H: f64 = 420.0;
const ML: f64 = 70.0;
/// Right margin: the legend sits there, off the data.
const MR: f64 = 210.0;
const MT: f64 = 40.0;
const COLOURS: [&str; 6] = [
    "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#17becf",
];

/// One line of a chart; `dashed` lines are reference curves (e.g. Beverloo); a `\n` in the
/// label breaks its legend entry into lines. With `err`
/// (one standard error per point; empty for none) the points are marked with error bars.
pub struct Series<'a> {
    pub label: &'a str,
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub dashed: bool,
    pub err: &'a [f64],
}

/// A tick value within 10⁻⁹ of the axis span of zero is zero (plotters' tick arithmetic
/// leaves round-off such as −2.2e-16 there).
fn snap(t: f64, span: f64) -> f64 {
    if t.abs() <= 1e-9 * span.abs() { 0.0 } else { t }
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

/// Font size for `plotters`, which writes `font-size` as 1/1.24 of the size asked for.
fn pt(px: f64) -> (&'static str, f64) {
    ("sans-serif", 1.24 * px)
}

/// Text anchored at the middle of its top edge (titles, labels under a mark).
fn top_centre() -> plotters::style::text_anchor::Pos {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    Pos::new(HPos::Center, VPos::Top)
}

fn centred() -> plotters::style::text_anchor::Pos {
    use plotters::style::text_anchor::{HPos, Pos, VPos};
    Pos::new(HPos::Center, VPos::Center)
}

/// `#rrggbb` as a plotters colour.
fn rgb(hex: &str) -> plotters::style::RGBColor {
    let c = |k: usize| {
        hex.get(k..k + 2)
            .and_then(|h| u8::from_str_radix(h, 16).ok())
            .unwrap_or(0)
    };
    plotters::style::RGBColor(c(1), c(3), c(5))
}

/// A line chart of several series, drawn with `plotters` (SVG backend): axes with ticks and
/// labels, the legend in a column right of the plot (off the data), dashed reference
/// curves, error bars with a marker where a series has them. Non-finite points are skipped.
pub fn line_chart(title: &str, xlabel: &str, ylabel: &str, series: &[Series<'_>]) -> String {
    let colours: Vec<usize> = (0..series.len()).collect();
    line_chart_coloured(title, xlabel, ylabel, series, &colours)
}

/// [`line_chart`] with series k drawn in palette colour `colours[k]` (e.g. a published value
/// in the colour of the run it belongs to).
pub fn line_chart_coloured(
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series<'_>],
    colours: &[usize],
) -> String {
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
    let mut out = String::new();
    if let Err(e) = draw_line_chart(&mut out, (title, xlabel, ylabel), series, colours, xr, yr) {
        return failed_plot(title, &e.to_string());
    }
    out.push('\n');
    out
}

/// What a plot shows when plotters could not draw it (never expected: the ranges are
/// finite and non-empty): its title and the reason, not a half-drawn figure.
fn failed_plot(title: &str, why: &str) -> String {
    format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{W}\" height=\"80\"><text x=\"10\" y=\"30\">{}: plot failed: {}</text></svg>\n",
        super::escape_markup(title),
        super::escape_markup(why)
    )
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw_line_chart(
    out: &mut String,
    (title, xlabel, ylabel): (&str, &str, &str),
    series: &[Series<'_>],
    colours: &[usize],
    xr: (f64, f64),
    yr: (f64, f64),
) -> DrawResult {
    use plotters::prelude::*;
    let root = SVGBackend::with_string(out, (W as u32, H as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let (plot, legend) = root.split_horizontally((W - MR) as u32);
    let mut chart = ChartBuilder::on(&plot)
        .caption(title, pt(14.0))
        .margin_top(8)
        .margin_right(12)
        .x_label_area_size(40)
        .y_label_area_size(ML as u32)
        .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)?;
    chart
        .configure_mesh()
        .light_line_style(TRANSPARENT)
        .bold_line_style(BLACK.mix(0.08))
        .x_labels(7)
        .y_labels(7)
        .x_label_formatter(&|v| fmt_tick(snap(*v, xr.1 - xr.0)))
        .y_label_formatter(&|v| fmt_tick(snap(*v, yr.1 - yr.0)))
        .label_style(pt(11.0))
        .axis_desc_style(pt(12.0))
        .x_desc(xlabel)
        .y_desc(ylabel)
        .draw()?;
    // the frame of the plot area
    chart.draw_series(std::iter::once(Rectangle::new(
        [(xr.0, yr.0), (xr.1, yr.1)],
        BLACK.stroke_width(1),
    )))?;
    let mut legend_y = (MT + 10.0) as i32;
    for (k, se) in series.iter().enumerate() {
        let c = rgb(COLOURS[colours.get(k).copied().unwrap_or(k) % COLOURS.len()]);
        let pts: Vec<(f64, f64)> =
            se.x.iter()
                .zip(se.y)
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .map(|(&x, &y)| (x, y))
                .collect();
        let style = c.stroke_width(2);
        if se.dashed {
            chart.draw_series(DashedLineSeries::new(pts, 6, 4, style))?;
        } else {
            chart.draw_series(LineSeries::new(pts, style))?;
        }
        let bars =
            se.x.iter()
                .zip(se.y)
                .zip(se.err)
                .filter(|((x, y), e)| x.is_finite() && y.is_finite() && e.is_finite());
        chart.draw_series(bars.clone().map(|((&x, &y), &e)| {
            ErrorBar::new_vertical(x, y - e, y, y + e, c.stroke_width(2), 6)
        }))?;
        chart.draw_series(bars.map(|((&x, &y), _)| Circle::new((x, y), 3.5, c.filled())))?;
        // legend entry: a line sample (dashed for a reference curve) and the label, one
        // text line per '\n' of it
        let ly = legend_y;
        legend_y += 18 + 13 * se.label.matches('\n').count() as i32;
        let sample = if se.dashed {
            vec![(12, ly), (18, ly), (22, ly), (28, ly), (32, ly), (36, ly)]
        } else {
            vec![(12, ly), (36, ly)]
        };
        for seg in sample.chunks(2) {
            legend.draw(&PathElement::new(seg.to_vec(), c.stroke_width(2)))?;
        }
        for (n, line) in se.label.split('\n').enumerate() {
            legend.draw(&Text::new(
                line.to_string(),
                (42, ly - 6 + 13 * n as i32),
                pt(11.0).into_font().color(&BLACK),
            ))?;
        }
    }
    root.present()?;
    Ok(())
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
        None,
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
        None,
    )
}

/// [`heat_map_of_bins`] with a short text at the centre of each bin (`labels[b]` for the
/// bin at `(x[b], z[b])`), e.g. the regime of each bin over an error map (Figure 8d).
pub fn heat_map_of_bins_labelled(
    title: &str,
    label: &str,
    (x, z): (&[f64], &[f64]),
    values: &[f64],
    labels: &[&str],
) -> Option<String> {
    heat_map_of_bins_with(
        title,
        label,
        (x, z),
        values,
        None,
        ColourMap::Viridis,
        Some(labels),
    )
}

/// The bins on a regular grid, drawn in `colour_map`, with an optional text per bin.
fn heat_map_of_bins_with(
    title: &str,
    label: &str,
    (x, z): (&[f64], &[f64]),
    values: &[f64],
    colour_range: Option<(f64, f64)>,
    colour_map: ColourMap,
    labels: Option<&[&str]>,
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
    let mut grid_labels = vec![""; xs.len() * zs.len()];
    for (b, ((&xi, &zi), &v)) in x.iter().zip(z).zip(values).enumerate() {
        let (i, k) = (bin(xi, &xs, hx), bin(zi, &zs, hz));
        if i < xs.len() && k < zs.len() {
            grid[k * xs.len() + i] = v;
            if let Some(l) = labels.and_then(|l| l.get(b)) {
                grid_labels[k * xs.len() + i] = l;
            }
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
        bin_labels: labels.map(|_| &grid_labels[..]),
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
    /// A short text drawn at the centre of each bin (row-major like `values`; "" for none).
    pub bin_labels: Option<&'a [&'a str]>,
}

/// A heat map in its colour map (viridis, or blue – white – red for a difference) with a
/// labelled, ticked colour bar; NaN bins are grey ("no data"). Drawn with `plotters` (SVG
/// backend) at the domain's aspect ratio.
pub fn heat_map(h: &HeatMap) -> String {
    let mut out = String::new();
    if let Err(e) = draw_heat_map(&mut out, h) {
        return failed_plot(h.title, &e.to_string());
    }
    out.push('\n');
    out
}

fn draw_heat_map(out: &mut String, h: &HeatMap) -> DrawResult {
    use plotters::prelude::*;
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
        bin_labels,
    } = *h;
    let vr = colour_range.unwrap_or_else(|| range(values.iter().copied()));
    let vr = if vr.1 > vr.0 {
        vr
    } else {
        (vr.0 - 0.5, vr.0 + 0.5)
    };
    // keep the aspect ratio of the domain
    // room under the plate for the tick labels, the orifice's label and the axis label
    let x_area = 56.0;
    let (pw0, ph0) = (W - ML - MR - 80.0, H - MT - x_area - 12.0);
    let scale = (pw0 / (x.1 - x.0)).min(ph0 / (z.1 - z.0));
    let (pw, ph) = ((x.1 - x.0) * scale, (z.1 - z.0) * scale);
    let root = SVGBackend::with_string(out, (W as u32, H as u32)).into_drawing_area();
    root.fill(&WHITE)?;
    let centre = TextStyle::from(pt(14.0).into_font()).pos(top_centre());
    root.draw(&Text::new(
        title.to_string(),
        ((W / 2.0) as i32, 10),
        centre,
    ))?;
    let region = root.clone().shrink(
        (0, 0),
        ((ML + pw) as u32 + 1, (MT + ph + x_area) as u32 + 1),
    );
    let mut chart = ChartBuilder::on(&region)
        .margin_top(MT as u32)
        .x_label_area_size(x_area as u32)
        .y_label_area_size(ML as u32)
        .build_cartesian_2d(x.0..x.1, z.0..z.1)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_label_formatter(&|v| fmt_tick(snap(*v, x.1 - x.0)))
        .y_label_formatter(&|v| fmt_tick(snap(*v, z.1 - z.0)))
        .label_style(pt(11.0))
        .axis_desc_style(pt(12.0))
        .x_desc("x / d")
        .y_desc("z / d")
        .draw()?;
    let (bw, bh) = ((x.1 - x.0) / nx as f64, (z.1 - z.0) / nz as f64);
    let bins = (0..nz).flat_map(|k| (0..nx).map(move |i| (i, k)));
    chart.draw_series(bins.map(|(i, k)| {
        let v = values[k * nx + i];
        let c = if v.is_finite() {
            colour_map.at((v - vr.0) / (vr.1 - vr.0))
        } else {
            NO_DATA.to_string()
        };
        let (x0, z0) = (x.0 + i as f64 * bw, z.0 + k as f64 * bh);
        Rectangle::new([(x0, z0), (x0 + bw, z0 + bh)], rgb(&c).filled())
    }))?;
    if let Some(labels) = bin_labels {
        // white on the dark half of the colour map, black on the light half and on "no data"
        for (b, l) in labels.iter().enumerate().filter(|(_, l)| !l.is_empty()) {
            let (i, k) = (b % nx, b / nx);
            let t = (values[b] - vr.0) / (vr.1 - vr.0);
            let ink = if t.is_finite() && t < 0.5 {
                WHITE
            } else {
                BLACK
            };
            let style = pt(10.0).into_font().color(&ink).pos(centred());
            let centre = (x.0 + (i as f64 + 0.5) * bw, z.0 + (k as f64 + 0.5) * bh);
            chart.draw_series(std::iter::once(Text::new(l.to_string(), centre, style)))?;
        }
    }
    chart.draw_series(std::iter::once(Rectangle::new(
        [(x.0, z.0), (x.1, z.1)],
        BLACK.stroke_width(1),
    )))?;
    if let Some((o0, o1)) = orifice {
        let red = rgb("#e8000b");
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(o0, 0.0), (o1, 0.0)],
            red.stroke_width(4),
        )))?;
        let below = pt(12.0).into_font().color(&red).pos(top_centre());
        let (px, py) = chart.backend_coord(&(0.5 * (o0 + o1), 0.0));
        root.draw(&Text::new("orifice", (px, py + 20), below))?;
    }
    // colour bar: 50 steps of the map on the value axis, ticks on its right
    let bx = (ML + pw + 30.0) as i32;
    let bar = root
        .clone()
        .shrink((bx, 0), (90, (MT + ph + x_area) as u32 + 1));
    let mut cb = ChartBuilder::on(&bar)
        .margin_top(MT as u32)
        .x_label_area_size(x_area as u32)
        .right_y_label_area_size(60)
        .build_cartesian_2d(0.0..1.0, vr.0..vr.1)?;
    cb.configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_formatter(&|v| fmt_tick(snap(*v, vr.1 - vr.0)))
        .label_style(pt(11.0))
        .draw()?;
    let step = (vr.1 - vr.0) / 50.0;
    cb.draw_series((0..50).map(|j| {
        let c = colour_map.at(j as f64 / 49.0);
        let v0 = vr.0 + j as f64 * step;
        Rectangle::new([(0.0, v0), (1.0, v0 + step)], rgb(&c).filled())
    }))?;
    cb.draw_series(std::iter::once(Rectangle::new(
        [(0.0, vr.0), (1.0, vr.1)],
        BLACK.stroke_width(1),
    )))?;
    // the bar's label runs up beside its tick labels
    let up = pt(12.0)
        .into_font()
        .transform(FontTransform::Rotate270)
        .color(&BLACK)
        .pos(top_centre());
    root.draw(&Text::new(
        label.to_string(),
        (bx + 16 + 62, (MT + 0.5 * ph) as i32),
        up,
    ))?;
    if values.iter().any(|v| !v.is_finite()) {
        let y = (MT + ph + 12.0) as i32;
        root.draw(&Rectangle::new(
            [(bx, y), (bx + 16, y + 10)],
            rgb(NO_DATA).filled(),
        ))?;
        root.draw(&Rectangle::new(
            [(bx, y), (bx + 16, y + 10)],
            BLACK.stroke_width(1),
        ))?;
        root.draw(&Text::new(
            "no data",
            (bx + 20, y - 1),
            pt(11.0).into_font().color(&BLACK),
        ))?;
    }
    root.present()?;
    Ok(())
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
        let svg = svg.to_lowercase();
        let fill = |c: &str| format!(r#"fill="{c}""#);
        assert!(svg.contains(&fill("#2166ac")), "{svg}");
        assert!(svg.contains(&fill("#f7f7f7")));
        assert!(svg.contains(&fill(&ColourMap::Diverging.at(0.75))));
        assert!(svg.contains(&fill(NO_DATA)) && svg.contains("no data"));
        // the colour bar runs from −2 to +2
        assert!(svg.contains(">\n-2\n<"), "{svg}");
        assert!(svg.contains(">\n2\n<"));
    }
}
