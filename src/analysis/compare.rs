//! Comparison metrics between two backends' results (pure functions).

/// Difference of two rates in units of their combined standard error,
/// `(a − b) / sqrt(σ_a² + σ_b²)`.
pub fn difference_in_stderr(a: f64, sa: f64, b: f64, sb: f64) -> f64 {
    let s = (sa * sa + sb * sb).sqrt();
    if s > 0.0 {
        (a - b) / s
    } else if a == b {
        0.0
    } else {
        f64::INFINITY
    }
}

/// Relative L2 difference `‖a − b‖₂ / ‖b‖₂` over the entries where both are finite
/// (`b` is the reference). `None` when no entry is shared or the reference is zero.
pub fn relative_l2(a: &[f64], b: &[f64]) -> Option<f64> {
    let (mut num, mut den, mut n) = (0.0, 0.0, 0);
    for (x, y) in a.iter().zip(b) {
        if x.is_finite() && y.is_finite() {
            num += (x - y) * (x - y);
            den += y * y;
            n += 1;
        }
    }
    (n > 0 && den > 0.0).then(|| (num / den).sqrt())
}

/// Largest `|a − b|` over entries where both are finite.
pub fn max_abs_difference(a: &[f64], b: &[f64]) -> Option<f64> {
    a.iter()
        .zip(b)
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .map(|(x, y)| (x - y).abs())
        .fold(None, |m, d| Some(m.map_or(d, |m: f64| m.max(d))))
}

/// A gate on a rate: passes when `|a − b| ≤ max(k σ_comb, floor |b|)`.
pub fn rate_within(a: f64, sa: f64, b: f64, sb: f64, k_sigma: f64, rel_floor: f64) -> bool {
    let allowed = (k_sigma * (sa * sa + sb * sb).sqrt()).max(rel_floor * b.abs());
    (a - b).abs() <= allowed
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metrics_on_hand_values() {
        assert!((difference_in_stderr(10.0, 0.3, 9.0, 0.4) - 2.0).abs() < 1e-12);
        let l2 = relative_l2(&[1.0, 2.0, f64::NAN], &[1.0, 1.0, 5.0]).unwrap();
        assert!((l2 - (1.0f64 / 2.0).sqrt()).abs() < 1e-12);
        assert_eq!(max_abs_difference(&[1.0, 4.0], &[1.5, 1.0]), Some(3.0));
        assert!(rate_within(10.0, 0.3, 9.0, 0.4, 3.0, 0.05)); // 1.0 <= 1.5
        assert!(!rate_within(10.0, 0.1, 9.0, 0.1, 3.0, 0.05)); // 1.0 > max(0.42, 0.45)
    }
}
