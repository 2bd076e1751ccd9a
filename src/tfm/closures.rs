//! Constitutive closures of the two-fluid model as pure functions (SI units: Pa, Pa·s,
//! m²/s², 1/s), so that the solver and any later rheology comparison evaluate the same
//! formulas.
//!
//! Sources of the exact forms (read, not copied):
//! * Kinetic theory: Lun, Savage, Jeffrey & Chepurniy (1984) as MFIX implements it
//!   (`KT_TYPE = LUN_1984`, `calc_mu_s.f`): η = (1+e)/2, α = 1.6,
//!   P_s = ρ ν Θ (1 + 4 η ν g0), μ = (5/96) ρ d √(πΘ), μ_b = 256 μ ν² g0 / (5π),
//!   μ_s = (2+α)/3 [μ/(η(2−η)g0) (1 + 8/5 η ν g0)(1 + 8/5 η(3η−2) ν g0) + 3/5 η μ_b],
//!   λ_s = η μ_b − 2/3 μ_s (second coefficient; paper eq 7 writes η μ_b with the deviatoric
//!   S), κ = 75 ρ d √(πΘ) / (48 η (41−33η)),
//!   κ_s = κ/g0 [(1 + 12/5 η ν g0)(1 + 12/5 η²(4η−3) ν g0) + 64/(25π)(41−33η) η² ν² g0²],
//!   dissipation γ = 48/√π η(1−η) ρ ν² g0 Θ^{3/2} / d (= ρ_s J_s of paper eq 6).
//! * Radial distribution ([`RadialDistribution`], `model.radial_distribution`): the default
//!   g0 = 1 / (1 − (ν/ν_max)^{1/3}) (Lun & Savage 1986; OpenFOAM's `SinclairJackson`),
//!   consistent with ν_max = 0.65. It diverges at ν_max; the solver evaluates it at
//!   min(ν, `g0_cap_fraction` ν_max), a listed cap. MFIX 21.3 does not offer this form for
//!   one solids phase: its `RDF_TYPE` is `CARNAHAN_STARLING` (g0 = (1 − ν/2)/(1 − ν)³,
//!   `model/rdf_mod.f`, the form older MFIX wrote as 1/ε_g + 3ν/(2ε_g²) + ν²/(2ε_g³)) or
//!   `MA_AHMADI`; `carnahan-starling` is that form, uncapped like MFIX's (finite at ν_max).
//!   At ν = 0.6 the two differ by a factor of 3.5 (38.0 against 10.9).
//! * Transport coefficients ([`KineticTransport`], `model.kinetic_transport`): the default
//!   is the Lun et al. forms above; `openfoam-gidaspow` mirrors OpenFOAM v1912's
//!   `viscosityModel Gidaspow` and `conductivityModel Gidaspow`
//!   (`kineticTheoryModels/{viscosityModel,conductivityModel}/Gidaspow/*.C`, read, not
//!   copied): μ_s = ρ d √Θ [4/5 ν² g0 (1+e)/√π + √π g0 (1+e) ν²/15 + √π ν/6 + 10√π/(96 (1+e) g0)],
//!   κ_s = ρ d √Θ [2 ν² g0 (1+e)/√π + 9/16 √π g0 (1+e) ν² + 15/16 √π ν + 25√π/(64 (1+e) g0)].
//!   OpenFOAM's pressure (`Lun`), bulk viscosity λ = 4/3 ν² d g0 (1+e) √(Θ/π) (kinematic) and
//!   dissipation 12 (1−e²) ν² ρ g0 Θ^{3/2}/(d √π) (`kineticTheoryModel.C`) equal the native
//!   forms, so only μ_s and κ_s change. A controlled-experiment option for the continuum
//!   cross-check, not a model of the paper's.
//! * Schaeffer (paper eqs 12-13; MFIX `SCHAEFFER`): P_f = A (ν − ν_max)^10 for ν > ν_max,
//!   A = 10^25 dyn/cm² = 10^24 Pa; μ_f = P_f sin φ / (2 √I2D) with I2D = S:S/2 (MFIX's
//!   second invariant of the deviatoric strain rate; the paper's "I2D^{1/2} = (S:S)^{1/2}/2"
//!   is read as this, which makes the shear stress P_f sin φ in simple shear).
//! * Srivastava & Sundaresan (paper eqs 14-17; MFIX `FRICTION` with `SAVAGE = 2`): ζ =
//!   √(S:S + Θ/d²), n = √3/(2 sin φ) in dilation (∇·v ≥ 0; MFIX `calc_mu_s.f` — the paper's
//!   eq 17 prints √3/2 sin φ, which would make n − 1 negative) and 1.03 in compaction,
//!   P_f/P_c = (1 − ∇·v / (n √2 sin φ ζ))^{n−1} (0 past the yield surface), μ_f = √2 P_f
//!   sin φ (n − (n−1)(P_f/P_c)^{1/(n−1)}) / (2ζ), Fr = 0.5 dyn/cm² = 0.05 Pa, r = 2, s = 5,
//!   ν_min = 0.5 (MFIX `EPS_F_MIN` default).
//! * CSS (paper eqs 18-26, Table 2), written in Chialvo, Sun & Sundaresan's (2012)
//!   dimensionless form p* = p d / k_n, τ* = τ d / k_n, γ* = γ̇ √(ρ d³ / k_n) (eq 26): the
//!   Table 2 constants are then 0.676, 0.260 (QS), 0.15, 0.0854 (intermediate), 0.0185,
//!   0.0217 (inertial). Multiplying back by k_n/d reproduces every dimensional entry of
//!   Table 2 when γ̂ in eqs 21-25 is read as the dimensional γ̇ (eq 26's γ̂ is
//!   dimensionless; the table's units need γ̇). γ̇ = √(2 S:S), μ = τ/γ̇.

use std::f64::consts::PI;

/// Material and model constants of a TFM case, SI.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Material {
    /// Particle density ρ_s, kg/m³.
    pub rho_s: f64,
    /// Particle diameter d, m.
    pub d: f64,
    /// Particle-particle restitution e.
    pub e: f64,
    /// Maximum packing ν_max.
    pub nu_max: f64,
    /// g0 is evaluated at min(ν, g0_cap_fraction ν_max) (listed cap; Lun & Savage only).
    pub g0_cap_fraction: f64,
    /// Which radial distribution at contact.
    pub rdf: RadialDistribution,
    /// Which shear viscosity and conductivity.
    pub transport: KineticTransport,
}

/// The kinetic-theory shear viscosity and conductivity (module docs give the sources).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum KineticTransport {
    /// Lun et al. (1984) as MFIX implements them (the paper's model).
    #[default]
    Lun,
    /// OpenFOAM v1912's `Gidaspow` viscosity and conductivity models (a mirror of
    /// OpenFOAM's closure set for controlled comparisons).
    OpenfoamGidaspow,
}

/// The radial distribution function at contact g0(ν) (module docs give the sources).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum RadialDistribution {
    /// 1 / (1 − (ν/ν_max)^{1/3}), Lun & Savage (1986); OpenFOAM's SinclairJackson.
    #[default]
    LunSavage,
    /// (1 − ν/2) / (1 − ν)³, Carnahan & Starling (1969); MFIX 21.3's for one solids phase.
    CarnahanStarling,
}

impl Material {
    pub fn eta(&self) -> f64 {
        0.5 * (1.0 + self.e)
    }
}

/// Radial distribution at contact g0(ν) of the material's choice (Lun & Savage with the
/// listed cap, or Carnahan & Starling).
pub fn radial_distribution(m: &Material, nu: f64) -> f64 {
    match m.rdf {
        RadialDistribution::LunSavage => {
            let nu = nu.clamp(0.0, m.g0_cap_fraction * m.nu_max);
            1.0 / (1.0 - cube_root(nu / m.nu_max))
        }
        RadialDistribution::CarnahanStarling => carnahan_starling(nu),
    }
}

/// x^{1/3} for x ≥ 0, within one unit in the last place of the correctly rounded value
/// (`f64::cbrt`) and about 2.5× faster: g0 is evaluated in every cell at every Newton
/// iteration of the solids-pressure correction, and `cbrt` was 7 % of the paper S&S silo's
/// instructions (callgrind, its first 0.15 s; `scripts/count-tfm-instructions.sh` with this
/// one: −5.7 % Schaeffer, −4.3 % S&S). Not from a crate: the standard library's is the
/// correctly rounded one, and we found no crate with a faster double-precision cube root.
/// The guess divides the exponent by three (the bits of x/3 plus two thirds of the bits of
/// 1.0, a few per cent off); two Halley steps y ← y (y³ + 2x)/(2y³ + x) (cubic convergence:
/// about 10⁻¹³) and one Newton step y ← y − (y³ − x)/(3y²) bring it within one ulp (2×10⁷
/// points of (0, 1] in a micro-benchmark; the unit test checks 4×10⁵). Zero, negative,
/// subnormal and non-finite x go to `f64::cbrt` (the guess needs a normal float).
pub fn cube_root(x: f64) -> f64 {
    if x < f64::MIN_POSITIVE || !x.is_finite() {
        return x.cbrt();
    }
    let mut y = f64::from_bits(x.to_bits() / 3 + 0x2AA0_0000_0000_0000);
    for _ in 0..2 {
        let y3 = y * y * y;
        y = y * (y3 + 2.0 * x) / (2.0 * y3 + x);
    }
    y - (y * y * y - x) / (3.0 * y * y)
}

/// Carnahan & Starling's g0 = (1 − ν/2) / (1 − ν)³ (MFIX `rdf_mod.f`, `CARNAHAN_STARLING`).
pub fn carnahan_starling(nu: f64) -> f64 {
    let nu = nu.clamp(0.0, 0.99);
    (1.0 - 0.5 * nu) / (1.0 - nu).powi(3)
}

/// The kinetic-collisional pressure alone, P_s = ρ ν Θ (1 + 4 η ν g0), Pa (what the
/// solids-pressure correction evaluates many times per step).
pub fn kinetic_pressure(m: &Material, nu: f64, theta: f64) -> f64 {
    let nu = nu.max(0.0);
    m.rho_s * nu * theta.max(0.0) * (1.0 + 4.0 * m.eta() * nu * radial_distribution(m, nu))
}

/// [`kinetic_pressure`] and its slope ∂P_s/∂ν at fixed Θ, Pa, from one evaluation of g0:
/// ρ Θ (1 + 8 η ν g0 + 4 η ν² g0′), with g0′ of the material's g0 (zero where g0 is held at
/// its cap); at ν ≤ 0 the one-sided limit ρ Θ.
pub fn kinetic_pressure_and_slope(m: &Material, nu: f64, theta: f64) -> (f64, f64) {
    let theta = theta.max(0.0);
    if nu <= 0.0 {
        return (0.0, m.rho_s * theta);
    }
    let eta = m.eta();
    let g0 = radial_distribution(m, nu);
    // ν² g0′(ν)
    let nu2_dg0 = match m.rdf {
        RadialDistribution::LunSavage => {
            if nu >= m.g0_cap_fraction * m.nu_max {
                0.0
            } else {
                // g0 = 1/(1 − t), t = (ν/ν_max)^{1/3}: ν² g0′ = ν g0² t / 3
                let t = 1.0 - 1.0 / g0;
                nu * g0 * g0 * t / 3.0
            }
        }
        RadialDistribution::CarnahanStarling => {
            if nu >= 0.99 {
                0.0
            } else {
                // g0′ = (5/2 − ν) / (1 − ν)⁴
                nu * nu * (2.5 - nu) / (1.0 - nu).powi(4)
            }
        }
    };
    (
        m.rho_s * nu * theta * (1.0 + 4.0 * eta * nu * g0),
        m.rho_s * theta * (1.0 + 8.0 * eta * nu * g0 + 4.0 * eta * nu2_dg0),
    )
}

/// [`kinetic_pressure_and_slope`] of every cell (`nu`, `theta`) into `p` and `slope`, Pa:
/// with the Lun-Savage g0 on a CPU with AVX2, four cells per vector (the same operations
/// in the same order as the scalar function, no FMA, so the same bits:
/// `tests::the_vector_kinetic_pass_gives_the_scalar_bits`), else cell by cell. A group of
/// four with any cell off the plain branch (ν ≤ 0, g0 at its cap, Θ ≤ 0 or NaN, ν/ν_max
/// subnormal) goes through the scalar function. The Newton iterations evaluate this in
/// every cell at every iteration: g0's cube root and the slope are a chain of seven
/// divisions per cell, about a tenth of the whole paper S&S run's time in scalar code
/// (`perf`, `reference/speed-history/continuum.md`, ninth pass).
pub fn kinetic_pressures_and_slopes(
    m: &Material,
    nu: &[f64],
    theta: &[f64],
    p: &mut [f64],
    slope: &mut [f64],
) {
    let n = nu.len();
    assert!(
        theta.len() == n && p.len() == n && slope.len() == n,
        "kinetic_pressures_and_slopes: lengths differ"
    );
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if m.rdf == RadialDistribution::LunSavage && super::vector_isa_detected() {
        // SAFETY: the CPU has AVX2 (and so AVX)
        done = unsafe { lun_savage_pass_avx2(m, nu, theta, p, slope) };
    }
    for i in done..n {
        (p[i], slope[i]) = kinetic_pressure_and_slope(m, nu[i], theta[i]);
    }
}

/// The whole groups of four of [`kinetic_pressures_and_slopes`] with the Lun-Savage g0;
/// returns how many cells it did (the rest is the caller's).
///
/// # Safety
/// The CPU must have AVX and AVX2; `theta`, `p` and `slope` at least as long as `nu`.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx,avx2")]
unsafe fn lun_savage_pass_avx2(
    m: &Material,
    nu: &[f64],
    theta: &[f64],
    p: &mut [f64],
    slope: &mut [f64],
) -> usize {
    use std::arch::x86_64::*;
    let n = nu.len() - nu.len() % 4;
    let cap = m.g0_cap_fraction * m.nu_max;
    let eta = m.eta();
    let (four_eta, eight_eta) = (4.0 * eta, 8.0 * eta);
    let splat = |v: f64| _mm256_set1_pd(v);
    let (one, two, three) = (splat(1.0), splat(2.0), splat(3.0));
    for c in (0..n).step_by(4) {
        // SAFETY: c + 4 ≤ n ≤ each slice's length (the caller's contract)
        let (v, th) = unsafe {
            (
                _mm256_loadu_pd(nu.as_ptr().add(c)),
                _mm256_loadu_pd(theta.as_ptr().add(c)),
            )
        };
        let x = _mm256_div_pd(v, splat(m.nu_max));
        // the plain branch in every lane: 0 < ν < cap (no clamp, g0′ not zeroed), Θ > 0
        // (Θ.max(0) is Θ), ν/ν_max normal (`cube_root`'s guess)
        let plain = _mm256_and_pd(
            _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GT_OQ>(v, _mm256_setzero_pd()),
                _mm256_cmp_pd::<_CMP_LT_OQ>(v, splat(cap)),
            ),
            _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_GT_OQ>(th, _mm256_setzero_pd()),
                _mm256_cmp_pd::<_CMP_GE_OQ>(x, splat(f64::MIN_POSITIVE)),
            ),
        );
        if _mm256_movemask_pd(plain) != 0b1111 {
            for i in c..c + 4 {
                (p[i], slope[i]) = kinetic_pressure_and_slope(m, nu[i], theta[i]);
            }
            continue;
        }
        // `cube_root`: the exponent guess lane by lane (no 64-bit vector division), then
        // its two Halley steps and one Newton step
        let mut xs = [0.0f64; 4];
        // SAFETY: four lanes into four f64
        unsafe { _mm256_storeu_pd(xs.as_mut_ptr(), x) };
        let guess = xs.map(|x| f64::from_bits(x.to_bits() / 3 + 0x2AA0_0000_0000_0000));
        // SAFETY: four f64 into four lanes
        let mut y = unsafe { _mm256_loadu_pd(guess.as_ptr()) };
        for _ in 0..2 {
            let y3 = _mm256_mul_pd(_mm256_mul_pd(y, y), y);
            let num = _mm256_mul_pd(y, _mm256_add_pd(y3, _mm256_mul_pd(two, x)));
            y = _mm256_div_pd(num, _mm256_add_pd(_mm256_mul_pd(two, y3), x));
        }
        let y3 = _mm256_mul_pd(_mm256_mul_pd(y, y), y);
        let den = _mm256_mul_pd(_mm256_mul_pd(three, y), y);
        let t_cbrt = _mm256_sub_pd(y, _mm256_div_pd(_mm256_sub_pd(y3, x), den));
        // g0 = 1/(1 − t); ν² g0′ = ν g0² t / 3 with t = 1 − 1/g0
        let g0 = _mm256_div_pd(one, _mm256_sub_pd(one, t_cbrt));
        let t = _mm256_sub_pd(one, _mm256_div_pd(one, g0));
        let nu2_dg0 = _mm256_div_pd(
            _mm256_mul_pd(_mm256_mul_pd(_mm256_mul_pd(v, g0), g0), t),
            three,
        );
        // ρ ν Θ (1 + 4 η ν g0) and ρ Θ (1 + 8 η ν g0 + 4 η ν² g0′), in the scalar order
        let rho = splat(m.rho_s);
        let pressure = _mm256_mul_pd(
            _mm256_mul_pd(_mm256_mul_pd(rho, v), th),
            _mm256_add_pd(one, _mm256_mul_pd(_mm256_mul_pd(splat(four_eta), v), g0)),
        );
        let k = _mm256_mul_pd(
            _mm256_mul_pd(rho, th),
            _mm256_add_pd(
                _mm256_add_pd(one, _mm256_mul_pd(_mm256_mul_pd(splat(eight_eta), v), g0)),
                _mm256_mul_pd(splat(four_eta), nu2_dg0),
            ),
        );
        // SAFETY: c + 4 ≤ n ≤ the outputs' lengths
        unsafe {
            _mm256_storeu_pd(p.as_mut_ptr().add(c), pressure);
            _mm256_storeu_pd(slope.as_mut_ptr().add(c), k);
        }
    }
    n
}

/// Kinetic-collisional transport coefficients at (ν, Θ).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Kinetic {
    /// Solids pressure P_s, Pa.
    pub pressure: f64,
    /// Shear viscosity μ_s, Pa·s.
    pub shear_viscosity: f64,
    /// Bulk viscosity μ_b, Pa·s.
    pub bulk_viscosity: f64,
    /// Second coefficient λ_s = η μ_b − 2/3 μ_s, Pa·s (τ = (−P + λ ∇·v) I + 2 μ D).
    pub lambda: f64,
    /// Conductivity κ_s, kg/(m·s).
    pub conductivity: f64,
    /// Dissipation coefficient: γ = `dissipation_coeff` Θ^{3/2} (W/m³ for Θ in m²/s²).
    pub dissipation_coeff: f64,
    /// g0 used.
    pub g0: f64,
}

/// Lun et al. (1984) closures as in MFIX (see module docs).
pub fn kinetic(m: &Material, nu: f64, theta: f64) -> Kinetic {
    let nu = nu.max(0.0);
    let theta = theta.max(0.0);
    let g0 = radial_distribution(m, nu);
    let eta = m.eta();
    let alpha = 1.6;
    let sqrt_pi_theta = (PI * theta).sqrt();
    let mu = 5.0 / 96.0 * m.rho_s * m.d * sqrt_pi_theta;
    let mu_b = 256.0 * mu * nu * nu * g0 / (5.0 * PI);
    let ng = nu * g0;
    let (mu_s, kappa) = match m.transport {
        KineticTransport::Lun => {
            let mu_s = (2.0 + alpha) / 3.0
                * (mu / (eta * (2.0 - eta) * g0)
                    * (1.0 + 1.6 * eta * ng)
                    * (1.0 + 1.6 * eta * (3.0 * eta - 2.0) * ng)
                    + 0.6 * mu_b * eta);
            let kappa0 = 75.0 * m.rho_s * m.d * sqrt_pi_theta / (48.0 * eta * (41.0 - 33.0 * eta));
            let kappa = kappa0 / g0
                * ((1.0 + 2.4 * eta * ng) * (1.0 + 2.4 * eta * eta * (4.0 * eta - 3.0) * ng)
                    + 64.0 / (25.0 * PI) * (41.0 - 33.0 * eta) * eta * eta * ng * ng);
            (mu_s, kappa)
        }
        KineticTransport::OpenfoamGidaspow => {
            let scale = m.rho_s * m.d * theta.sqrt();
            (
                scale * gidaspow_viscosity_coefficient(nu, g0, m.e),
                scale * gidaspow_conductivity_coefficient(nu, g0, m.e),
            )
        }
    };
    Kinetic {
        pressure: m.rho_s * nu * theta * (1.0 + 4.0 * eta * ng),
        shear_viscosity: mu_s,
        bulk_viscosity: mu_b,
        lambda: eta * mu_b - 2.0 / 3.0 * mu_s,
        conductivity: kappa,
        dissipation_coeff: 48.0 / PI.sqrt() * eta * (1.0 - eta) * m.rho_s * nu * nu * g0 / m.d,
        g0,
    }
}

/// OpenFOAM's `Gidaspow` viscosity over ρ d √Θ (dimensionless; `viscosityModel/Gidaspow`):
/// 4/5 ν² g0 (1+e)/√π + √π g0 (1+e) ν²/15 + √π ν/6 + 10 √π/(96 (1+e) g0).
pub fn gidaspow_viscosity_coefficient(nu: f64, g0: f64, e: f64) -> f64 {
    let sp = PI.sqrt();
    0.8 * nu * nu * g0 * (1.0 + e) / sp
        + sp * g0 * (1.0 + e) * nu * nu / 15.0
        + sp * nu / 6.0
        + 10.0 * sp / (96.0 * (1.0 + e) * g0)
}

/// OpenFOAM's `Gidaspow` conductivity over ρ d √Θ (dimensionless;
/// `conductivityModel/Gidaspow`): 2 ν² g0 (1+e)/√π + 9/16 √π g0 (1+e) ν² + 15/16 √π ν
/// + 25 √π/(64 (1+e) g0).
pub fn gidaspow_conductivity_coefficient(nu: f64, g0: f64, e: f64) -> f64 {
    let sp = PI.sqrt();
    2.0 * nu * nu * g0 * (1.0 + e) / sp
        + 9.0 / 16.0 * sp * g0 * (1.0 + e) * nu * nu
        + 15.0 / 16.0 * sp * nu
        + 25.0 * sp / (64.0 * (1.0 + e) * g0)
}

/// Haff's law for a homogeneous, resting granular gas cooling by J_s:
/// Θ(t) = Θ0 / (1 + t/τ)², 1/τ = γ_coeff √Θ0 / (3 ρ ν) (from 3/2 ρ ν dΘ/dt = −γ).
pub fn haff_temperature(m: &Material, nu: f64, theta0: f64, t: f64) -> f64 {
    let k = kinetic(m, nu, theta0).dissipation_coeff;
    let inv_tau = k * theta0.sqrt() / (3.0 * m.rho_s * nu);
    theta0 / (1.0 + t * inv_tau).powi(2)
}

/// Local-equilibrium granular temperature (production = dissipation, no convection or
/// conduction): with P_s = a Θ, μ_s = b √Θ, λ = c √Θ, γ = k Θ^{3/2},
/// −a Θ tr D + √Θ (c tr² D + 2 b D:D) = k Θ^{3/2}, a quadratic in √Θ.
/// `tr_d` = ∇·v (1/s), `dd` = D:D (1/s²).
pub fn algebraic_temperature(m: &Material, nu: f64, tr_d: f64, dd: f64) -> f64 {
    let unit = kinetic(m, nu, 1.0);
    let (a, b, c, k) = (
        unit.pressure,
        unit.shear_viscosity,
        unit.lambda,
        unit.dissipation_coeff,
    );
    if k <= 0.0 {
        return 0.0;
    }
    let prod = (c * tr_d * tr_d + 2.0 * b * dd).max(0.0);
    let x = (-a * tr_d + ((a * tr_d).powi(2) + 4.0 * k * prod).sqrt()) / (2.0 * k);
    x.max(0.0).powi(2)
}

/// Johnson & Jackson wall coefficients (paper eqs 10-11) at the wall cell.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct JohnsonJackson {
    /// Specularity φ'.
    pub specularity: f64,
    /// Particle-wall restitution e_w.
    pub e_w: f64,
    /// Wall friction angle δ, rad.
    pub delta: f64,
    pub nu_max: f64,
}

impl JohnsonJackson {
    /// Collisional slip coefficient C = π√3/(6 ν_max) φ' ρ ν g0 √Θ, Pa·s/m: the wall shear
    /// stress is C v_sl plus the Coulomb part P_f tan δ.
    pub fn slip_coefficient(&self, rho_s: f64, nu: f64, g0: f64, theta: f64) -> f64 {
        PI * 3f64.sqrt() / (6.0 * self.nu_max)
            * self.specularity
            * rho_s
            * nu
            * g0
            * theta.max(0.0).sqrt()
    }

    /// Granular-energy flux into the bed through the wall, eq 11, W/m²:
    /// C |v_sl|² − π√3/(4 ν_max) (1 − e_w²) ρ ν g0 Θ^{3/2}.
    pub fn energy_flux(&self, rho_s: f64, nu: f64, g0: f64, theta: f64, slip: f64) -> f64 {
        let theta = theta.max(0.0);
        self.slip_coefficient(rho_s, nu, g0, theta) * slip * slip
            - self.wall_dissipation_coeff(rho_s, nu, g0) * theta.powf(1.5)
    }

    /// D_w in the dissipation D_w Θ^{3/2} of eq 11.
    pub fn wall_dissipation_coeff(&self, rho_s: f64, nu: f64, g0: f64) -> f64 {
        PI * 3f64.sqrt() / (4.0 * self.nu_max) * (1.0 - self.e_w * self.e_w) * rho_s * nu * g0
    }
}

/// The paper's material (Table 1: 1 mm, 2.9 g/cm³, e = 0.91, ν_max = 0.65) with the
/// default closures, for the crate's unit tests.
#[cfg(test)]
pub(crate) fn paper_material() -> Material {
    Material {
        rho_s: 2900.0,
        d: 1e-3,
        e: 0.91,
        nu_max: 0.65,
        g0_cap_fraction: 0.999,
        transport: Default::default(),
        rdf: Default::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::cube_root;
    use super::{
        Material, RadialDistribution, kinetic_pressure_and_slope, kinetic_pressures_and_slopes,
        paper_material,
    };

    /// The vector pass against the scalar function to the bit, on every branch and on
    /// groups of four that mix them (ν ≤ 0, tiny, dilute, dense, at and past g0's cap, Θ
    /// zero, negative and NaN), for both radial distributions.
    #[test]
    fn the_vector_kinetic_pass_gives_the_scalar_bits() {
        let mut nu = vec![-0.1, 0.0, 1e-310, 1e-9, 0.6494, 0.64935, 0.65, 0.7];
        let mut theta = vec![1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4, 1e-4];
        nu.extend([0.3, 0.3, 0.3, 0.3, 0.2, 0.2, 0.2, 0.2]);
        theta.extend([0.0, -1e-6, f64::NAN, 1e-3, 1e-3, 1e-3, 1e-3, 1e-3]);
        for k in 0..4001 {
            // a sweep over (0, ν_max) with Θ over six decades (4001: a partial last group)
            nu.push(0.65 * (k as f64 + 0.5) / 4001.0);
            theta.push(10f64.powf(-9.0 + 6.0 * ((k * 7919) % 4001) as f64 / 4001.0));
        }
        for rdf in [
            RadialDistribution::LunSavage,
            RadialDistribution::CarnahanStarling,
        ] {
            let m = Material {
                rdf,
                ..paper_material()
            };
            let n = nu.len();
            let (mut p, mut k) = (vec![f64::NAN; n], vec![f64::NAN; n]);
            kinetic_pressures_and_slopes(&m, &nu, &theta, &mut p, &mut k);
            for i in 0..n {
                let (ps, ks) = kinetic_pressure_and_slope(&m, nu[i], theta[i]);
                assert_eq!(
                    (p[i].to_bits(), k[i].to_bits()),
                    (ps.to_bits(), ks.to_bits()),
                    "{rdf:?}: ν = {}, Θ = {}",
                    nu[i],
                    theta[i]
                );
            }
        }
    }

    #[test]
    fn cube_root_is_within_one_ulp_of_the_correctly_rounded_one() {
        let ulps = |a: f64, b: f64| (a.to_bits() as i64 - b.to_bits() as i64).unsigned_abs();
        let n = 200_000;
        let mut worst = 0;
        for k in 0..=n {
            // (0, 1] uniformly, and six decades below it
            for x in [k as f64 / n as f64, 10f64.powf(-6.0 * k as f64 / n as f64)] {
                worst = worst.max(ulps(cube_root(x), x.cbrt()));
            }
        }
        assert!(worst <= 1, "{worst} ulp");
        assert_eq!(cube_root(0.0), 0.0);
        assert_eq!(cube_root(1.0), 1.0);
        assert_eq!(cube_root(0.125), 0.5);
        assert!(ulps(cube_root(1e-310), 1e-310f64.cbrt()) == 0);
    }
}
