//! Discharge curve, fitted discharge rate with its standard error, and Beverloo's law.
//!
//! **Window rule** (automatic, stated in every summary): the rate is fitted between the
//! times at which the discharged mass first reaches `lo` and `hi` of the initial mass
//! (defaults 0.10 and 0.60: past the start-up transient, before the bed height falls
//! towards the orifice size). If less than `hi` was discharged, `hi` becomes 90 % of the
//! fraction discharged, and the fit fails if that leaves less than 0.10 of the mass.
//!
//! **Rate and standard error** (batch means): the window is cut into `blocks` equal time
//! intervals; the rate is the mean of the block rates (= discharged mass / duration) and
//! its standard error is their standard deviation over sqrt(blocks). Batch means are used
//! because the cumulative discharged mass is strongly autocorrelated, which makes the
//! ordinary least-squares error of a slope far too small.

/// Discharged mass against time since opening: `mass[k]` has left by `time[k]`.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct DischargeCurve {
    /// Event times, sqrt(d/g), non-decreasing.
    pub time: Vec<f64>,
    /// Cumulative discharged mass, m.
    pub mass: Vec<f64>,
}

impl DischargeCurve {
    /// Builds the cumulative curve from removal events (time, mass).
    pub fn from_events(events: impl IntoIterator<Item = (f64, f64)>) -> Self {
        let mut ev: Vec<(f64, f64)> = events.into_iter().collect();
        ev.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut c = DischargeCurve::default();
        let mut total = 0.0;
        for (t, m) in ev {
            total += m;
            c.time.push(t);
            c.mass.push(total);
        }
        c
    }

    /// Discharged mass at time `t` (right-continuous step function).
    pub fn mass_at(&self, t: f64) -> f64 {
        let k = self.time.partition_point(|&x| x <= t);
        if k == 0 { 0.0 } else { self.mass[k - 1] }
    }

    /// First time the discharged mass reaches `m`, if it does.
    pub fn time_reaching(&self, m: f64) -> Option<f64> {
        let k = self.mass.partition_point(|&x| x < m);
        self.time.get(k).copied()
    }

    pub fn total(&self) -> f64 {
        self.mass.last().copied().unwrap_or(0.0)
    }
}

/// The automatic window rule (see module docs).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RateWindow {
    /// Start of the window as a fraction of the initial mass.
    pub lo: f64,
    /// End of the window as a fraction of the initial mass.
    pub hi: f64,
    /// Number of batches for the standard error.
    pub blocks: usize,
}

impl Default for RateWindow {
    fn default() -> Self {
        RateWindow {
            lo: 0.10,
            hi: 0.60,
            blocks: 8,
        }
    }
}

/// A fitted discharge rate in mass per unit time (m / sqrt(d/g) in reduced units).
#[derive(Clone, Debug, Default, serde::Serialize, serde::Deserialize)]
pub struct RateFit {
    pub value: f64,
    pub stderr: f64,
    pub t_start: f64,
    pub t_end: f64,
    pub fraction_start: f64,
    pub fraction_end: f64,
    pub block_rates: Vec<f64>,
    pub method: String,
}

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum FitError {
    #[error(
        "only {discharged:.3} of the initial mass was discharged; the rate window needs at least {need:.3} (run longer: raise max_time or stop_fraction, `silo.discharge.*` in a DEM silo case, `run.*` in a two-fluid one)"
    )]
    TooLittle { discharged: f64, need: f64 },
    #[error("initial mass must be positive")]
    NoMass,
}

/// Fits the discharge rate by the window rule and batch means of the module docs.
pub fn fit_discharge_rate(
    curve: &DischargeCurve,
    initial_mass: f64,
    rule: RateWindow,
) -> Result<RateFit, FitError> {
    if initial_mass <= 0.0 {
        return Err(FitError::NoMass);
    }
    let discharged = curve.total() / initial_mass;
    let mut hi = rule.hi;
    if discharged < hi {
        hi = 0.9 * discharged;
    }
    if hi - rule.lo < 0.1 || discharged <= rule.lo {
        return Err(FitError::TooLittle {
            discharged,
            need: rule.lo + 0.1,
        });
    }
    let t0 = curve.time_reaching(rule.lo * initial_mass).unwrap();
    let t1 = curve.time_reaching(hi * initial_mass).unwrap();
    let blocks = rule.blocks.max(2);
    let dtb = (t1 - t0) / blocks as f64;
    let block_rates: Vec<f64> = (0..blocks)
        .map(|b| {
            let (a, c) = (t0 + b as f64 * dtb, t0 + (b + 1) as f64 * dtb);
            // the window's end point is included in its last block
            let mc = if b + 1 == blocks {
                curve.mass_at(t1)
            } else {
                curve.mass_at(c)
            };
            (mc - curve.mass_at(a)) / dtb
        })
        .collect();
    let (mean, stderr) = super::batch_mean_stderr(&block_rates);
    Ok(RateFit {
        value: mean,
        stderr,
        t_start: t0,
        t_end: t1,
        fraction_start: curve.mass_at(t0) / initial_mass,
        fraction_end: curve.mass_at(t1) / initial_mass,
        block_rates,
        method: format!(
            "batch means over {blocks} equal-time blocks between the first times {:.2} and {:.2} of the initial mass had discharged",
            rule.lo, hi
        ),
    })
}

/// Beverloo's correlation (paper eq 27): `ṁ = C ρ_b g^(1/2) (D − k d)^(5/2)`.
/// Any consistent units; returns `None` when `D ≤ k d` (no flow predicted).
pub fn beverloo_rate(
    c: f64,
    k: f64,
    bulk_density: f64,
    g: f64,
    orifice: f64,
    d: f64,
) -> Option<f64> {
    let eff = orifice - k * d;
    (eff > 0.0).then(|| c * bulk_density * g.sqrt() * eff.powf(2.5))
}

/// Least-squares exponent `b` of `y = a x^b` (log-log fit), with its standard error.
pub fn power_law_exponent(x: &[f64], y: &[f64]) -> Option<(f64, f64)> {
    let n = x.len();
    if n < 2 || n != y.len() {
        return None;
    }
    let lx: Vec<f64> = x.iter().map(|v| v.ln()).collect();
    let ly: Vec<f64> = y.iter().map(|v| v.ln()).collect();
    let mx = lx.iter().sum::<f64>() / n as f64;
    let my = ly.iter().sum::<f64>() / n as f64;
    let sxx: f64 = lx.iter().map(|v| (v - mx).powi(2)).sum();
    let sxy: f64 = lx.iter().zip(&ly).map(|(a, b)| (a - mx) * (b - my)).sum();
    let b = sxy / sxx;
    let a = my - b * mx;
    let se = if n > 2 {
        let rss: f64 = lx
            .iter()
            .zip(&ly)
            .map(|(u, v)| (v - a - b * u).powi(2))
            .sum();
        (rss / (n - 2) as f64 / sxx).sqrt()
    } else {
        0.0
    };
    Some((b, se))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn beverloo_matches_paper_4_29_g_per_s() {
        // rho_b = 0.6 * 2900 kg/m3, D = 6 mm, k = 1.5, d = 1 mm (paper eq 27: 4.29 g/s)
        let r = beverloo_rate(0.58, 1.5, 0.6 * 2900.0, 9.81, 6e-3, 1e-3).unwrap();
        assert!((r * 1e3 - 4.29).abs() < 0.005, "{}", r * 1e3);
    }

    #[test]
    fn constant_rate_is_recovered_with_small_error() {
        // one particle of unit mass every 0.03 time units: rate 33.33
        let curve = DischargeCurve::from_events((1..=1000).map(|k| (k as f64 * 0.03, 1.0)));
        let fit = fit_discharge_rate(&curve, 1000.0, RateWindow::default()).unwrap();
        assert!(
            (fit.value - 1.0 / 0.03).abs() / (1.0 / 0.03) < 0.01,
            "{fit:?}"
        );
        assert!(fit.stderr < 0.5);
    }

    #[test]
    fn too_short_a_discharge_is_an_error() {
        let curve = DischargeCurve::from_events((1..=100).map(|k| (k as f64, 1.0)));
        assert!(matches!(
            fit_discharge_rate(&curve, 1000.0, RateWindow::default()),
            Err(FitError::TooLittle { .. })
        ));
    }

    #[test]
    fn power_law_exponent_of_exact_data() {
        let x = [6.0, 7.0, 8.0, 9.0];
        let y: Vec<f64> = x.iter().map(|v: &f64| 3.0 * v.powf(2.4)).collect();
        let (b, se) = power_law_exponent(&x, &y).unwrap();
        assert!((b - 2.4).abs() < 1e-12 && se < 1e-10);
    }
}
