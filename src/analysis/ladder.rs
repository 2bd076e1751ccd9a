//! The continuum verification ladder's analytic rungs: what a closed box's history (from
//! any continuum backend, in SI) gives against its analytic answer. One function per rung;
//! every backend's history goes through the same ones.
//!
//! * Homogeneous cooling (rung 1): a resting, uniform granular gas cools by collisional
//!   dissipation alone, 3/2 ρ ν dΘ/dt = −γ with γ = k Θ^{3/2} (paper eq 6 without
//!   production, conduction or convection), so Θ(t) = Θ0 / (1 + t/τ)², 1/τ = k √Θ0 / (3 ρ ν)
//!   (Haff 1983), with the k (and so the g0) of the code that ran: the caller passes
//!   Haff's Θ(t) (`tfm::closures::haff_temperature` with that code's material; this module
//!   evaluates no closure, so the numerics layers import nothing from each other).
//! * Column at rest (rung 3): a bed on a closed bottom with frictionless walls at rest
//!   carries its weight in its normal stress: the pressure of the bottom cells equals
//!   g (m/A − ρ ν_b Δz_b / 2), the weight per area above their centres, and the pressure
//!   difference between the bottom and the middle layer equals the weight between their
//!   centres (the interior balance, which does not depend on how a code loads its
//!   free-surface cell).
//! * Plane Couette (rung 2): without gravity, between no-slip adiabatic walls sliding at
//!   ∓U a distance W apart, uniform ν and Θ with u = γ̇ (y − W/2), γ̇ = 2U/W, solve the
//!   two-fluid equations exactly (uniform shear stress and pressure satisfy the momentum
//!   balance; no Θ gradient, so no conduction) when the production 2 μ_s S:S equals the
//!   dissipation γ: Θ is the local-equilibrium one. The core's (middle half of the gap)
//!   Θ, τ_xy = μ γ̇ and P are checked against that equilibrium at the core's own ν and γ̇
//!   (the caller evaluates it with the code's closures), the core's γ̇ against 2U/W.

/// One sample of a box run's history, SI.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoxSample {
    /// s.
    pub time: f64,
    /// Solids-volume-weighted mean granular temperature, m²/s².
    pub theta_mean: f64,
    /// Mean solids pressure (kinetic + frictional) of the bottom layer of cells, Pa.
    pub bottom_pressure: f64,
    /// Mean volume fraction of the bottom layer.
    pub bottom_nu: f64,
    /// Mean solids pressure and volume fraction of the middle layer of the fill (layer
    /// `fill layers / 2`), Pa and 1.
    pub mid_pressure: f64,
    pub mid_nu: f64,
    /// Solids mass of the layers strictly between the bottom and the middle layer, kg.
    pub mass_between: f64,
    /// Largest solids speed in the bed's interior (the cells below the fill's top layer,
    /// whose velocity holds the free surface's), m/s.
    pub max_speed: f64,
    /// Solids mass in the box, kg.
    pub mass: f64,
    /// The core of a plane Couette box (rung 2 only).
    #[serde(default)]
    pub couette: Option<CouetteCore>,
}

/// The core of a plane Couette box as fractions of the gap W: the middle half.
pub const COUETTE_CORE: [f64; 2] = [0.25, 0.75];

/// Whether a cell centred at y (m) lies in the core of a Couette gap W (m).
pub fn in_couette_core(y: f64, w: f64) -> bool {
    (COUETTE_CORE[0] * w..=COUETTE_CORE[1] * w).contains(&y)
}

/// Means over the core of a plane Couette box (the cells whose centres lie in the middle
/// half of the gap between the walls), SI.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CouetteCore {
    /// Mean volume fraction.
    pub nu: f64,
    /// Mean shear rate ∂u/∂y, 1/s.
    pub shear_rate: f64,
    /// Solids-volume-weighted mean Θ, m²/s².
    pub theta: f64,
    /// Mean shear stress τ_xy = μ (∂u/∂y + ∂v/∂x), kinetic + frictional, Pa (None where a
    /// code does not write its viscosity: MFIX's monitors).
    pub shear_stress: Option<f64>,
    /// Mean solids pressure (kinetic + frictional), Pa.
    pub pressure: f64,
}

/// The local-equilibrium state of simple shear at a (ν, γ̇), with a code's closures.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ShearEquilibrium {
    /// m²/s².
    pub theta: f64,
    /// τ_xy, Pa.
    pub shear_stress: f64,
    /// Pa.
    pub pressure: f64,
}

/// One gated quantity of a rung against its analytic value.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RungQuantity {
    pub name: String,
    pub unit: String,
    pub value: f64,
    pub analytic: f64,
    /// (value − analytic) / analytic, or value − analytic where the analytic value is 0.
    pub error: f64,
    pub tolerance: f64,
    pub pass: bool,
}

fn quantity(name: &str, unit: &str, value: f64, analytic: f64, tolerance: f64) -> RungQuantity {
    let error = if analytic == 0.0 {
        value - analytic
    } else {
        (value - analytic) / analytic
    };
    RungQuantity {
        name: name.into(),
        unit: unit.into(),
        value,
        analytic,
        error,
        tolerance,
        pass: error.is_finite() && error.abs() <= tolerance,
    }
}

/// Rung 1: Θ against Haff's law at the last sample and the worst sample, for a box started
/// at Θ0 (m²/s²); `haff(t)` is Haff's Θ at t s with the dissipation of the code that ran.
pub fn homogeneous_cooling(
    haff: impl Fn(f64) -> f64,
    theta0: f64,
    history: &[BoxSample],
    tolerance: f64,
) -> Vec<RungQuantity> {
    let ratio = |s: &BoxSample| s.theta_mean / haff(s.time);
    let Some(last) = history.last() else {
        return vec![quantity(
            "Θ/Θ_Haff at the end",
            "1",
            f64::NAN,
            1.0,
            tolerance,
        )];
    };
    let worst = history.iter().map(ratio).fold(1.0f64, |w, r| {
        if (r - 1.0).abs() > (w - 1.0).abs() {
            r
        } else {
            w
        }
    });
    vec![
        quantity(
            &format!("Θ/Θ_Haff at t = {:.3e} s", last.time),
            "1",
            ratio(last),
            1.0,
            tolerance,
        ),
        quantity("Θ/Θ_Haff, worst sample", "1", worst, 1.0, tolerance),
        quantity(
            "Θ_end/Θ0",
            "1",
            last.theta_mean / theta0,
            haff(last.time) / theta0,
            tolerance,
        ),
    ]
}

/// Rung 3: the bottom pressure against the weight above the bottom cells' centres, the
/// largest speed in the bed (analytic 0; `speed_tolerance` m/s) and the mass change, at the
/// last sample. `area` m², `dz_bottom` m, `rho_s` kg/m³, `gravity` m/s².
pub fn column_at_rest(
    rho_s: f64,
    gravity: f64,
    area: f64,
    dz_bottom: f64,
    history: &[BoxSample],
    tolerance: f64,
    speed_tolerance: f64,
) -> Vec<RungQuantity> {
    let (Some(first), Some(last)) = (history.first(), history.last()) else {
        return vec![quantity(
            "bottom pressure / weight",
            "1",
            f64::NAN,
            1.0,
            tolerance,
        )];
    };
    let weight = gravity * (last.mass / area - 0.5 * rho_s * last.bottom_nu * dz_bottom);
    let between = gravity
        * (last.mass_between / area + 0.5 * rho_s * (last.bottom_nu + last.mid_nu) * dz_bottom);
    vec![
        quantity(
            "(bottom − middle layer pressure) / weight between their centres",
            "1",
            (last.bottom_pressure - last.mid_pressure) / between,
            1.0,
            tolerance,
        ),
        quantity(
            "bottom pressure / weight above the bottom cells",
            "1",
            last.bottom_pressure / weight,
            1.0,
            tolerance,
        ),
        quantity(
            "largest solids speed in the bed",
            "m/s",
            last.max_speed,
            0.0,
            speed_tolerance,
        ),
        quantity("mass change", "1", last.mass / first.mass, 1.0, 1e-6),
    ]
}

/// Rung 2: the core at the last sample against local equilibrium at its own ν and γ̇
/// (`equilibrium(ν, γ̇)`), its γ̇ against the walls' `nominal_shear_rate` (1/s) and ν against
/// the fill's `nu0`, Θ steady over the last quarter of the run, and the mass change.
pub fn plane_couette(
    equilibrium: impl Fn(f64, f64) -> ShearEquilibrium,
    nominal_shear_rate: f64,
    nu0: f64,
    history: &[BoxSample],
    tolerance: f64,
) -> Vec<RungQuantity> {
    let cores: Vec<(f64, CouetteCore)> = history
        .iter()
        .filter_map(|s| s.couette.map(|c| (s.time, c)))
        .collect();
    let (Some(first), Some(&(t_end, core))) = (history.first(), cores.last()) else {
        return vec![quantity(
            "core Θ / local-equilibrium Θ",
            "1",
            f64::NAN,
            1.0,
            tolerance,
        )];
    };
    let last = history.last().unwrap_or(first);
    let eq = equilibrium(core.nu, core.shear_rate);
    // Θ three quarters of the way through the run: the state must have stopped moving
    let theta_at_3_4 = cores
        .iter()
        .find(|(t, _)| *t >= 0.75 * t_end)
        .map_or(f64::NAN, |(_, c)| c.theta);
    let mut q = vec![
        quantity(
            "core shear rate ∂u/∂y (analytic 2U/W)",
            "1/s",
            core.shear_rate,
            nominal_shear_rate,
            tolerance,
        ),
        quantity("core ν", "1", core.nu, nu0, tolerance),
        quantity(
            "core Θ (analytic: local equilibrium at the core's ν, γ̇)",
            "m²/s²",
            core.theta,
            eq.theta,
            tolerance,
        ),
        quantity(
            "core pressure (local equilibrium)",
            "Pa",
            core.pressure,
            eq.pressure,
            tolerance,
        ),
        quantity(
            &format!("core Θ at t = {t_end:.3e} s / at 3/4 of it (steady)"),
            "1",
            core.theta / theta_at_3_4,
            1.0,
            tolerance,
        ),
        quantity("mass change", "1", last.mass / first.mass, 1.0, 1e-6),
    ];
    // last, so that the quantities of a code without it (MFIX) keep their places in the
    // ladder table's rows
    if let Some(tau) = core.shear_stress {
        q.push(quantity(
            "core shear stress τ_xy (local equilibrium)",
            "Pa",
            tau,
            eq.shear_stress,
            tolerance,
        ));
    }
    q
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(time: f64, theta_mean: f64) -> BoxSample {
        BoxSample {
            time,
            theta_mean,
            bottom_pressure: 0.0,
            bottom_nu: 0.0,
            mid_pressure: 0.0,
            mid_nu: 0.0,
            mass_between: 0.0,
            max_speed: 0.0,
            mass: 1.0,
            couette: None,
        }
    }

    /// Haff's law Θ0 / (1 + t/τ)².
    fn haff(tau: f64) -> impl Fn(f64) -> f64 {
        move |t| 1e-3 / (1.0 + t / tau).powi(2)
    }

    #[test]
    fn haff_history_passes_and_a_wrong_cooling_time_fails() {
        let h: Vec<BoxSample> = (0..10)
            .map(|i| {
                let t = 0.01 * i as f64;
                sample(t, haff(0.06)(t))
            })
            .collect();
        assert!(
            homogeneous_cooling(haff(0.06), 1e-3, &h, 0.02)
                .iter()
                .all(|q| q.pass)
        );
        // a dissipation 1.78 × smaller (Carnahan-Starling's g0 against Lun-Savage's at 0.3)
        assert!(
            !homogeneous_cooling(haff(0.06 * 1.78), 1e-3, &h, 0.02)
                .iter()
                .all(|q| q.pass)
        );
    }

    #[test]
    fn column_pressure_is_weight_above_bottom_centres() {
        let mut s = sample(0.3, 0.0);
        // 1 kg on 1e-4 m², bottom ν 0.65 in a 2 mm layer
        s.bottom_nu = 0.65;
        let w = 9.81 * (1.0 / 1e-4 - 0.5 * 2900.0 * 0.65 * 2e-3);
        s.bottom_pressure = w;
        // the middle layer: 0.5 kg between, ν 0.65
        s.mid_nu = 0.65;
        s.mass_between = 0.5;
        s.mid_pressure = w - 9.81 * (0.5 / 1e-4 + 2900.0 * 0.65 * 2e-3);
        let q = column_at_rest(2900.0, 9.81, 1e-4, 2e-3, &[s, s], 0.01, 1e-4);
        assert!(q.iter().all(|q| q.pass), "{q:?}");
        s.bottom_pressure = 1.05 * w;
        assert!(!column_at_rest(2900.0, 9.81, 1e-4, 2e-3, &[s, s], 0.01, 1e-4)[1].pass);
    }
}
