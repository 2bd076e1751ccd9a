//! The regime map of granular rheology (paper section 2.4, ref 26's method): from
//! homogeneous-shear points at fixed (ν, μ_p) and several shear rates, the local exponent
//! n = d ln τ / d ln γ̇ classifies each point: quasi-static (τ independent of γ̇, n ≈ 0),
//! inertial (Bagnold, n ≈ 2) or intermediate (0 < n < 2). A silo bin is labelled by the
//! nearest map point in (ν, log10 k*) at the map's μ_p nearest the silo's (Figure 6).
//!
//! Thresholds (stated, not from the paper, which gives none): n < 0.5 quasi-static,
//! n > 1.5 inertial, intermediate between.

/// A regime label with the paper's Figure 6 values: 0 quasi-static, 1 intermediate,
/// 2 inertial.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Regime {
    QuasiStatic,
    Intermediate,
    Inertial,
}

impl Regime {
    pub fn value(self) -> f64 {
        match self {
            Regime::QuasiStatic => 0.0,
            Regime::Intermediate => 1.0,
            Regime::Inertial => 2.0,
        }
    }
}

/// n below which a point is quasi-static and above which it is inertial.
pub const QUASI_STATIC_BELOW: f64 = 0.5;
pub const INERTIAL_ABOVE: f64 = 1.5;

pub fn classify(n: f64) -> Regime {
    if n < QUASI_STATIC_BELOW {
        Regime::QuasiStatic
    } else if n > INERTIAL_ABOVE {
        Regime::Inertial
    } else {
        Regime::Intermediate
    }
}

/// One point of the map: its state and its measured shear stress (any consistent units).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MapPoint {
    pub nu: f64,
    pub mu_p: f64,
    pub k_star: f64,
    pub shear_rate: f64,
    pub shear_stress: f64,
    pub shear_stress_stderr: f64,
    pub pressure: f64,
    /// Θ of the run (g d; NaN in maps stored before it was recorded).
    #[serde(default = "nan")]
    pub theta: f64,
    /// n = d ln τ / d ln γ̇ (central difference between the neighbouring shear rates of the
    /// same (ν, μ_p); one-sided at the ends; NaN for a lone point).
    pub exponent: f64,
    pub regime: Option<Regime>,
}

fn nan() -> f64 {
    f64::NAN
}

/// Fills `exponent` and `regime` of every point from its (ν, μ_p) series.
pub fn classify_map(points: &mut [MapPoint]) {
    let same = |a: &MapPoint, b: &MapPoint| a.nu == b.nu && a.mu_p == b.mu_p;
    for i in 0..points.len() {
        let mut series: Vec<usize> = (0..points.len())
            .filter(|&j| same(&points[i], &points[j]))
            .collect();
        series.sort_by(|&a, &b| points[a].shear_rate.total_cmp(&points[b].shear_rate));
        let k = series.iter().position(|&j| j == i).unwrap_or(0);
        let (lo, hi) = match series.len() {
            0 | 1 => (None, None),
            _ if k == 0 => (Some(series[0]), Some(series[1])),
            n if k == n - 1 => (Some(series[n - 2]), Some(series[n - 1])),
            _ => (Some(series[k - 1]), Some(series[k + 1])),
        };
        let n = match (lo, hi) {
            (Some(a), Some(b)) => {
                (points[b].shear_stress / points[a].shear_stress).ln()
                    / (points[b].shear_rate / points[a].shear_rate).ln()
            }
            _ => f64::NAN,
        };
        points[i].exponent = n;
        points[i].regime = n.is_finite().then(|| classify(n));
    }
}

/// The classified points of the map at its μ_p nearest `mu_p`, with their extent in ν and
/// log10 k*.
struct MapSlice<'a> {
    points: Vec<&'a MapPoint>,
    nu: (f64, f64),
    log_k: (f64, f64),
}

fn slice_at_mu(map: &[MapPoint], mu_p: f64) -> Option<MapSlice<'_>> {
    let mu = map
        .iter()
        .filter(|p| p.regime.is_some())
        .map(|p| p.mu_p)
        .min_by(|a, b| (a - mu_p).abs().total_cmp(&(b - mu_p).abs()))?;
    let points: Vec<&MapPoint> = map
        .iter()
        .filter(|p| p.regime.is_some() && p.mu_p == mu)
        .collect();
    let span = |f: &dyn Fn(&MapPoint) -> f64| {
        points
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(f(p)), b.max(f(p)))
            })
    };
    let nu = span(&|p| p.nu);
    let log_k = span(&|p| p.k_star.log10());
    Some(MapSlice { points, nu, log_k })
}

impl MapSlice<'_> {
    /// The nearest point's label, None outside the slice's ν range by more than 0.02 or
    /// its k* range by more than one decade.
    fn nearest(&self, nu: f64, lk: f64) -> Option<Regime> {
        if !(nu.is_finite() && lk.is_finite())
            || nu < self.nu.0 - 0.02
            || nu > self.nu.1 + 0.02
            || lk < self.log_k.0 - 1.0
            || lk > self.log_k.1 + 1.0
        {
            return None;
        }
        self.points
            .iter()
            .min_by(|a, b| {
                let d =
                    |p: &MapPoint| ((p.nu - nu) / 0.01).powi(2) + (p.k_star.log10() - lk).powi(2);
                d(a).total_cmp(&d(b))
            })
            .and_then(|p| p.regime)
    }
}

/// The label of a state (ν, μ_p, k*): the nearest classified map point at the map's μ_p
/// nearest `mu_p`, distance √((Δν / 0.01)² + (Δ log10 k*)²) (one decade of k* weighs as
/// 0.01 of ν); None outside the map's ν range by more than 0.02 or its k* range by more than
/// one decade.
pub fn regime_at(map: &[MapPoint], nu: f64, mu_p: f64, k_star: f64) -> Option<Regime> {
    slice_at_mu(map, mu_p)?.nearest(nu, k_star.log10())
}

/// How a silo bin got its label (Figure 6): inside the map, or by one of the stated
/// extrapolations of [`regime_of_bin`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Labelled {
    /// Within the map's range (the nearest-point rule of [`regime_at`]).
    Inside,
    /// k* above the map's largest: labelled at the map's largest k*.
    RigidLimit,
    /// ν below the map's smallest, where the smallest ν is inertial.
    DiluteSide,
    /// ν above the map's largest, where the largest ν is quasi-static.
    DenseSide,
}

/// The label of a silo bin: [`regime_at`] inside the map, and beyond it three stated
/// extrapolations (ours; the paper does not say how it treated bins outside its map):
/// - k* above the map's largest by more than a decade is read at the map's largest k*: an
///   assumption of the rigid limit, in which the regime at a given (ν, μ_p) stops depending
///   on k* (k* → ∞ is the hard-sphere limit; the paper's eq 26 measures softness by
///   γ̂ = k*^(-1/2)). It keeps the intermediate band as wide as it is at the map's largest
///   k*; a map reaching higher k* would narrow it, if the rigid-limit band is narrower;
/// - ν below the map's smallest by more than 0.02 is inertial when the map's smallest ν is
///   inertial at that k* (a more dilute assembly at the same k* is further from jamming);
/// - ν above the map's largest is quasi-static when the map's largest ν is quasi-static.
///
/// None: no strain rate or k* (NaN), or no rule applies.
pub fn regime_of_bin(
    map: &[MapPoint],
    nu: f64,
    mu_p: f64,
    k_star: f64,
) -> Option<(Regime, Labelled)> {
    let slice = slice_at_mu(map, mu_p)?;
    let mut lk = k_star.log10();
    if !(nu.is_finite() && lk.is_finite()) {
        return None;
    }
    let mut how = Labelled::Inside;
    if lk > slice.log_k.1 + 1.0 {
        lk = slice.log_k.1;
        how = Labelled::RigidLimit;
    }
    if nu < slice.nu.0 - 0.02 {
        let edge = slice.nearest(slice.nu.0, lk)?;
        return (edge == Regime::Inertial).then_some((edge, Labelled::DiluteSide));
    }
    if nu > slice.nu.1 + 0.02 {
        let edge = slice.nearest(slice.nu.1, lk)?;
        return (edge == Regime::QuasiStatic).then_some((edge, Labelled::DenseSide));
    }
    slice.nearest(nu, lk).map(|r| (r, how))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(nu: f64, g: f64, tau: f64) -> MapPoint {
        MapPoint {
            nu,
            mu_p: 0.5,
            k_star: 1.0 / (g * g),
            shear_rate: g,
            shear_stress: tau,
            shear_stress_stderr: 0.0,
            pressure: tau,
            theta: 1.0,
            exponent: f64::NAN,
            regime: None,
        }
    }

    #[test]
    fn exponents_of_power_laws_classify_the_three_regimes() {
        let mut m = vec![];
        for g in [0.1, 0.2, 0.4] {
            m.push(point(0.50, g, 3.0 * g * g)); // Bagnold: n = 2
            m.push(point(0.58, g, 3.0 * g)); // n = 1
            m.push(point(0.64, g, 3.0)); // n = 0
        }
        classify_map(&mut m);
        for p in &m {
            let want = if p.nu < 0.55 {
                (2.0, Regime::Inertial)
            } else if p.nu < 0.6 {
                (1.0, Regime::Intermediate)
            } else {
                (0.0, Regime::QuasiStatic)
            };
            assert!((p.exponent - want.0).abs() < 1e-12, "{p:?}");
            assert_eq!(p.regime, Some(want.1));
        }
        assert_eq!(
            regime_at(&m, 0.505, 0.5, 1.0 / 0.04),
            Some(Regime::Inertial)
        );
        assert_eq!(regime_at(&m, 0.639, 0.25, 50.0), Some(Regime::QuasiStatic));
        assert_eq!(regime_at(&m, 0.70, 0.5, 50.0), None);
    }

    #[test]
    fn bins_outside_the_map_follow_the_stated_extrapolations() {
        let mut m = vec![];
        for g in [0.1, 0.2, 0.4] {
            m.push(point(0.50, g, 3.0 * g * g)); // inertial
            m.push(point(0.58, g, 3.0 * g)); // intermediate
            m.push(point(0.64, g, 3.0)); // quasi-static
        }
        classify_map(&mut m);
        let inside = regime_of_bin(&m, 0.58, 0.5, 50.0);
        assert_eq!(inside, Some((Regime::Intermediate, Labelled::Inside)));
        // k* 1e6, four decades above the map's largest (100): read at the largest
        assert_eq!(regime_at(&m, 0.58, 0.5, 1e6), None);
        assert_eq!(
            regime_of_bin(&m, 0.58, 0.5, 1e6),
            Some((Regime::Intermediate, Labelled::RigidLimit))
        );
        // more dilute than an inertial edge: inertial; denser than a quasi-static edge
        assert_eq!(
            regime_of_bin(&m, 0.35, 0.5, 1e6),
            Some((Regime::Inertial, Labelled::DiluteSide))
        );
        assert_eq!(
            regime_of_bin(&m, 0.70, 0.5, 50.0),
            Some((Regime::QuasiStatic, Labelled::DenseSide))
        );
        // an edge of another regime gives no label, nor does a bin without k*
        let mut flipped = m.clone();
        for p in &mut flipped {
            p.nu = 1.14 - p.nu; // inertial now at 0.64, quasi-static at 0.50
        }
        classify_map(&mut flipped);
        assert_eq!(regime_of_bin(&flipped, 0.35, 0.5, 50.0), None);
        assert_eq!(regime_of_bin(&flipped, 0.70, 0.5, 50.0), None);
        assert_eq!(regime_of_bin(&m, 0.58, 0.5, f64::NAN), None);
    }
}
