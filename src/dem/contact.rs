//! Contact laws of the paper's appendix and of LIGGGHTS' `model hertz`.
//!
//! Every law is reduced to four coefficients at the current overlap, so one kernel
//! (`contact_force`) evaluates all of them:
//!
//! * normal force (eq A.5):      `F_n = K_n δ n − C_n v_n`
//! * tangential force (eq A.6):  `F_t = −K_t u_t − C_t v_t`, truncated at `μ |F_n|`
//!
//! with the elastic tangential displacement `u_t` integrated by eq A.4.
//! Units are reduced: lengths in d, masses in m, time in sqrt(d/g), forces in m g.

use super::V3;

/// Coefficients of a contact at its current overlap (see module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactCoeffs {
    /// Normal stiffness multiplying δ, m g / d.
    pub kn: f64,
    /// Normal damping multiplying v_n (includes m_eff), m / sqrt(d/g).
    pub cn: f64,
    /// Tangential stiffness multiplying u_t, m g / d.
    pub kt: f64,
    /// Tangential damping multiplying v_t (includes m_eff), m / sqrt(d/g).
    pub ct: f64,
}

/// A contact law: coefficients as a function of overlap and pair properties.
pub trait ContactModel: Copy + Send + Sync + std::fmt::Debug {
    /// Coefficients for overlap `delta` (d), contact diameter `d_ij = a_i + a_j` (d),
    /// reduced mass `meff` (m) and reduced radius `reff` (d).
    fn coeffs(&self, delta: f64, d_ij: f64, meff: f64, reff: f64) -> ContactCoeffs;
    /// Elastic energy stored in the normal spring at overlap `delta`, m g d.
    fn normal_potential(&self, delta: f64, d_ij: f64, reff: f64) -> f64;
    /// The law as the vector pair kernel evaluates it (`pair_kernel`), where it has that
    /// form; `None` (the default) keeps the scalar kernel.
    fn lane_law(&self) -> Option<LaneLaw> {
        None
    }
}

/// A law of the appendix's form for the vector pair kernel: eqs A.5-A.6 with
/// `K_n = f k_n`, `C_n = f γ_n m_eff`, `K_t = f k_t`, `C_t = f γ_t m_eff`, where f = 1
/// (linear) or f = (δ/d_ij)^(1/2) (Hertzian). The scalar `coeffs` of both laws is
/// `LaneLaw::coeffs`, and the vector kernel repeats its operations lane by lane.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaneLaw {
    pub kn: f64,
    pub kt: f64,
    pub gamma_n: f64,
    pub gamma_t: f64,
    pub hertzian: bool,
}

impl LaneLaw {
    /// The coefficients in the vector kernel's order of operations (one lane of it); the
    /// two laws' `ContactModel::coeffs` are this.
    #[inline(always)]
    pub fn coeffs(&self, delta: f64, d_ij: f64, meff: f64) -> ContactCoeffs {
        if self.hertzian {
            let f = (delta / d_ij).sqrt();
            ContactCoeffs {
                kn: f * self.kn,
                cn: f * self.gamma_n * meff,
                kt: f * self.kt,
                ct: f * self.gamma_t * meff,
            }
        } else {
            ContactCoeffs {
                kn: self.kn,
                cn: self.gamma_n * meff,
                kt: self.kt,
                ct: self.gamma_t * meff,
            }
        }
    }
}

/// Damping constant γ_n (per unit reduced mass, 1/sqrt(d/g)) that gives normal restitution
/// `e` for a linear spring `kn` and reduced mass `meff`, from eqs A.7-A.8:
/// `e = exp(−γ t_c / 2)`, `t_c = π (k_n/m_eff − γ²/4)^(−1/2)`, solved for γ.
pub fn gamma_n_for_restitution(kn: f64, meff: f64, e: f64) -> f64 {
    let ln_e = e.ln();
    let omega0 = (kn / meff).sqrt();
    2.0 * omega0 * (-ln_e) / (std::f64::consts::PI.powi(2) + ln_e * ln_e).sqrt()
}

/// Binary collision time of eq A.8, sqrt(d/g).
pub fn linear_contact_time(kn: f64, meff: f64, gamma_n: f64) -> f64 {
    std::f64::consts::PI / (kn / meff - 0.25 * gamma_n * gamma_n).sqrt()
}

/// Linear spring-dashpot (eqs A.5-A.6 with f = 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearSpringDashpot {
    /// k_n, m g / d.
    pub kn: f64,
    /// k_t, m g / d (2/7 k_n by default).
    pub kt: f64,
    /// γ_n, 1/sqrt(d/g) (multiplied by m_eff in eq A.5).
    pub gamma_n: f64,
    /// γ_t, 1/sqrt(d/g).
    pub gamma_t: f64,
}

impl LinearSpringDashpot {
    /// The law's coefficients (f = 1), shared by both pair kernels.
    #[inline(always)]
    fn lane(&self) -> LaneLaw {
        LaneLaw {
            kn: self.kn,
            kt: self.kt,
            gamma_n: self.gamma_n,
            gamma_t: self.gamma_t,
            hertzian: false,
        }
    }
}

impl ContactModel for LinearSpringDashpot {
    #[inline(always)]
    fn coeffs(&self, delta: f64, d_ij: f64, meff: f64, _reff: f64) -> ContactCoeffs {
        self.lane().coeffs(delta, d_ij, meff)
    }
    fn normal_potential(&self, delta: f64, _d_ij: f64, _reff: f64) -> f64 {
        0.5 * self.kn * delta * delta
    }
    fn lane_law(&self) -> Option<LaneLaw> {
        Some(self.lane())
    }
}

/// Hertzian spring-dashpot of the appendix: eqs A.5-A.6 multiplied by f = (δ/d)^(1/2),
/// so that `F_n = k_n d^(-1/2) δ^(3/2)` for the elastic part.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HertzianSpringDashpot {
    pub kn: f64,
    pub kt: f64,
    pub gamma_n: f64,
    pub gamma_t: f64,
}

impl HertzianSpringDashpot {
    /// The law's coefficients (f = (δ/d_ij)^(1/2)), shared by both pair kernels.
    #[inline(always)]
    fn lane(&self) -> LaneLaw {
        LaneLaw {
            kn: self.kn,
            kt: self.kt,
            gamma_n: self.gamma_n,
            gamma_t: self.gamma_t,
            hertzian: true,
        }
    }
}

impl ContactModel for HertzianSpringDashpot {
    #[inline(always)]
    fn coeffs(&self, delta: f64, d_ij: f64, meff: f64, _reff: f64) -> ContactCoeffs {
        self.lane().coeffs(delta, d_ij, meff)
    }
    fn normal_potential(&self, delta: f64, d_ij: f64, _reff: f64) -> f64 {
        0.4 * self.kn / d_ij.sqrt() * delta.powf(2.5)
    }
    fn lane_law(&self) -> Option<LaneLaw> {
        Some(self.lane())
    }
}

/// Hertz-Mindlin from material properties, as LIGGGHTS 3.x `pair_style gran model hertz
/// tangential history` defines it (LIGGGHTS documentation, `gran model hertz`):
///
/// `k_n = 4/3 Y* sqrt(R* δ)`, `γ_n = −2 sqrt(5/6) β sqrt(S_n m*)`, `S_n = 2 Y* sqrt(R* δ)`,
/// `k_t = 8 G* sqrt(R* δ)`, `γ_t = −2 sqrt(5/6) β sqrt(S_t m*)`, `S_t = 8 G* sqrt(R* δ)`,
/// `β = ln e / sqrt(ln² e + π²)`, `1/Y* = 2 (1−ν²)/Y`, `1/G* = 4 (2−ν)(1+ν)/Y`
/// (identical materials on both sides).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HertzMindlin {
    /// Effective Young's modulus Y*, m g / d².
    pub y_star: f64,
    /// Effective shear modulus G*, m g / d².
    pub g_star: f64,
    /// β of the restitution coefficient (negative for e < 1).
    pub beta: f64,
}

impl HertzMindlin {
    /// From Young's modulus `y` (m g / d²), Poisson ratio `nu` and restitution `e`.
    pub fn from_material(y: f64, nu: f64, e: f64) -> Self {
        let ln_e = e.ln();
        HertzMindlin {
            y_star: y / (2.0 * (1.0 - nu * nu)),
            g_star: y / (4.0 * (2.0 - nu) * (1.0 + nu)),
            beta: ln_e / (ln_e * ln_e + std::f64::consts::PI.powi(2)).sqrt(),
        }
    }

    /// A contact between two materials (particle `y1`, `nu1`; wall `y2`, `nu2`):
    /// 1/Y* = (1 − ν1²)/Y1 + (1 − ν2²)/Y2 and 1/G* = 2(2 − ν1)(1 + ν1)/Y1 +
    /// 2(2 − ν2)(1 + ν2)/Y2 (Hertz; Mindlin with G = Y / (2(1 + ν)), the LIGGGHTS 3.8
    /// `hertz` convention). Equal materials give [`HertzMindlin::from_material`].
    pub fn between(y1: f64, nu1: f64, y2: f64, nu2: f64, e: f64) -> Self {
        let inv_y = (1.0 - nu1 * nu1) / y1 + (1.0 - nu2 * nu2) / y2;
        let inv_g = 2.0 * (2.0 - nu1) * (1.0 + nu1) / y1 + 2.0 * (2.0 - nu2) * (1.0 + nu2) / y2;
        HertzMindlin {
            y_star: 1.0 / inv_y,
            g_star: 1.0 / inv_g,
            ..Self::from_material(y1, nu1, e)
        }
    }
}

impl ContactModel for HertzMindlin {
    #[inline(always)]
    fn coeffs(&self, delta: f64, _d_ij: f64, meff: f64, reff: f64) -> ContactCoeffs {
        let sq = (reff * delta).sqrt();
        let sn = 2.0 * self.y_star * sq;
        let st = 8.0 * self.g_star * sq;
        let c = -2.0 * (5.0f64 / 6.0).sqrt() * self.beta;
        ContactCoeffs {
            kn: 4.0 / 3.0 * self.y_star * sq,
            cn: c * (sn * meff).sqrt(),
            kt: st,
            ct: c * (st * meff).sqrt(),
        }
    }
    fn normal_potential(&self, delta: f64, _d_ij: f64, reff: f64) -> f64 {
        // ∫ 4/3 Y* sqrt(R*) δ^(3/2) dδ
        8.0 / 15.0 * self.y_star * reff.sqrt() * delta.powf(2.5)
    }
}

/// Geometry and kinematics of one contact, in the pair's frame (i is the particle the
/// force acts on; for a wall, j is the wall).
#[derive(Clone, Copy, Debug)]
pub struct ContactKinematics {
    /// Overlap δ = a_i + a_j − r_ij (eq A.1), d.
    pub delta: f64,
    /// d_ij = a_i + a_j (for a wall: 2 a_i), d.
    pub d_ij: f64,
    /// Reduced mass, m.
    pub meff: f64,
    /// Reduced radius, d.
    pub reff: f64,
    /// Unit normal from j to i.
    pub n: V3,
    /// r_ij = r_i − r_j (for a wall: centre minus nearest wall point), d.
    pub r_ij: V3,
    /// v_ij = v_i − v_j, sqrt(g d).
    pub v_ij: V3,
    /// a_i ω_i + a_j ω_j, sqrt(g d).
    pub spin_sum: V3,
}

/// Force on particle i and the tangential part of it, m g.
#[derive(Clone, Copy, Debug)]
pub struct ContactForce {
    pub total: V3,
    pub tangential: V3,
}

/// Which tangential force the Coulomb limit μ|F_n| caps. The two agree when the
/// tangential damping is zero (`contact.gamma_t_over_gamma_n = 0`, the paper's linear law)
/// and differ while sliding with it (Hertz-Mindlin always has it).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TangentialCap {
    /// |−k_t u_t − γ_t v_t| ≤ μ|F_n|: spring and damping together (LAMMPS
    /// `gran/hooke/history`, `pair_gran_hooke_history.cpp`; the default here).
    #[default]
    SpringAndDamping,
    /// |k_t u_t| ≤ μ|F_n|, the damping added only while sticking and dropped while
    /// sliding (LIGGGHTS 3.8 `tangential_model_history.h`).
    Spring,
}

/// One contact: advances the elastic tangential displacement `u_t` by eq A.4 over `dt`,
/// then returns the force of eqs A.5-A.6 with Coulomb truncation at friction `mu` as
/// `cap` says (the displacement is truncated with it, so that the capped force is
/// `μ |F_n|` while sliding).
#[inline(always)]
pub fn contact_force<M: ContactModel>(
    model: &M,
    mu: f64,
    cap: TangentialCap,
    k: &ContactKinematics,
    u_t: &mut V3,
    dt: f64,
) -> ContactForce {
    let vn_s = k.v_ij.dot(&k.n);
    let vn = k.n * vn_s; // A.2
    let vt = k.v_ij - vn - k.spin_sum.cross(&k.n); // A.3
    let r2 = k.r_ij.norm_squared();
    // A.4: du/dt = v_t − (u·v_ij) r_ij / r_ij²
    *u_t += (vt - k.r_ij * (u_t.dot(&k.v_ij) / r2)) * dt;
    let c = model.coeffs(k.delta, k.d_ij, k.meff, k.reff);
    // A.5: F_n = (K_n δ − C_n v_n) n, so |F_n| is the scalar's magnitude (no square root)
    let fn_s = c.kn * k.delta - c.cn * vn_s;
    let f_n = k.n * fn_s;
    let limit = mu * fn_s.abs();
    // the Coulomb tests compare squares: a square root only for sliding contacts
    let f_t = match cap {
        TangentialCap::SpringAndDamping => {
            let mut f_t = -*u_t * c.kt - vt * c.ct; // A.6
            let ft2 = f_t.norm_squared();
            if ft2 > limit * limit {
                // Coulomb yield: slide with |F_t| = μ|F_n|, and keep u_t consistent with it.
                f_t *= limit / ft2.sqrt();
                if c.kt > 0.0 {
                    *u_t = -(f_t + vt * c.ct) / c.kt;
                }
            }
            f_t
        }
        TangentialCap::Spring => {
            let spring = -*u_t * c.kt;
            let s2 = spring.norm_squared();
            if s2 > limit * limit {
                // sliding: the spring alone at μ|F_n|, no damping; u_t rescaled with it
                let f_t = spring * (limit / s2.sqrt());
                if c.kt > 0.0 {
                    *u_t = -f_t / c.kt;
                }
                f_t
            } else {
                spring - vt * c.ct // sticking: A.6 with its damping
            }
        }
    };
    ContactForce {
        total: f_n + f_t,
        tangential: f_t,
    }
}

#[cfg(test)]
mod tests {

    #[test]
    fn the_two_tangential_caps_agree_when_sticking_and_differ_while_sliding_with_damping() {
        use super::*;
        let m = LinearSpringDashpot {
            kn: 1000.0,
            kt: 300.0,
            gamma_n: 0.0,
            gamma_t: 10.0,
        };
        let kin = |vt: f64| ContactKinematics {
            delta: 0.01,
            d_ij: 1.0,
            meff: 0.5,
            reff: 0.25,
            n: V3::z(),
            r_ij: V3::z() * 0.99,
            v_ij: V3::x() * vt,
            spin_sum: V3::zeros(),
        };
        let fn_mag = 1000.0 * 0.01;
        let run = |cap, vt, u0: f64| {
            let mut u = V3::x() * u0;
            let f = contact_force(&m, 0.5, cap, &kin(vt), &mut u, 0.0);
            (f.tangential, u)
        };
        // sticking (small spring, slow): identical forces
        let (a, _) = run(TangentialCap::SpringAndDamping, 0.01, 1e-3);
        let (b, _) = run(TangentialCap::Spring, 0.01, 1e-3);
        assert!((a - b).norm() < 1e-15, "{a} {b}");
        // sliding: both at μ|F_n| = 5, but the spring-only cap keeps u_t at μF_n/k_t
        let (a, ua) = run(TangentialCap::SpringAndDamping, 0.1, 0.1);
        let (b, ub) = run(TangentialCap::Spring, 0.1, 0.1);
        assert!((a.norm() - 0.5 * fn_mag).abs() < 1e-12 && (b.norm() - 0.5 * fn_mag).abs() < 1e-12);
        assert!((ub.x - 0.5 * fn_mag / 300.0).abs() < 1e-12, "{ub}");
        // with damping the combined cap leaves a smaller spring: γ_t v_t / k_t less
        let g = m.coeffs(0.01, 1.0, 0.5, 0.25).ct;
        assert!(
            (ua.x - (0.5 * fn_mag - g * 0.1) / 300.0).abs() < 1e-12,
            "{ua}"
        );
        // a spring still below the limit with damping above it: the two differ
        let (a, _) = run(TangentialCap::SpringAndDamping, 0.5, 0.015);
        let (b, _) = run(TangentialCap::Spring, 0.5, 0.015);
        assert!(
            (a.norm() - 5.0).abs() < 1e-12 && (b.norm() - (4.5 + g * 0.5)).abs() < 1e-12,
            "{a} {b}"
        );
    }

    #[test]
    fn hertz_mindlin_between_materials_reduces_to_one_material_and_to_a_rigid_wall() {
        let (y, nu, e) = (1.0e6, 0.3, 0.8);
        let same = HertzMindlin::between(y, nu, y, nu, e);
        let one = HertzMindlin::from_material(y, nu, e);
        assert!((same.y_star / one.y_star - 1.0).abs() < 1e-14);
        assert!((same.g_star / one.g_star - 1.0).abs() < 1e-14);
        assert_eq!(same.beta, one.beta);
        // a rigid wall: Y* = Y / (1 − ν²), G* = Y / (2 (2 − ν)(1 + ν)) (Hertz, Mindlin)
        let rigid = HertzMindlin::between(y, nu, 1e12 * y, 0.25, e);
        assert!((rigid.y_star / (y / (1.0 - nu * nu)) - 1.0).abs() < 1e-11);
        assert!((rigid.g_star / (y / (2.0 * (2.0 - nu) * (1.0 + nu))) - 1.0).abs() < 1e-11);
    }

    use super::*;

    #[test]
    fn lane_laws_give_the_coefficients_of_their_laws_bitwise() {
        let lin = LinearSpringDashpot {
            kn: 2.0e5,
            kt: 2.0e5 * 2.0 / 7.0,
            gamma_n: 123.4,
            gamma_t: 61.7,
        };
        let hz = HertzianSpringDashpot {
            kn: 2.0e5,
            kt: 5.7e4,
            gamma_n: 99.1,
            gamma_t: 12.3,
        };
        for (delta, d_ij, meff) in [(1e-3, 1.0, 0.5), (3.7e-2, 1.1, 0.47), (1e-9, 0.9, 0.31)] {
            let reff = 0.25;
            assert_eq!(
                lin.lane_law().unwrap().coeffs(delta, d_ij, meff),
                lin.coeffs(delta, d_ij, meff, reff)
            );
            assert_eq!(
                hz.lane_law().unwrap().coeffs(delta, d_ij, meff),
                hz.coeffs(delta, d_ij, meff, reff)
            );
        }
        // Hertz-Mindlin's damping is not of this form: it keeps the scalar kernel
        assert!(
            HertzMindlin::from_material(1e6, 0.3, 0.9)
                .lane_law()
                .is_none()
        );
    }

    #[test]
    fn gamma_from_restitution_inverts_a7_a8() {
        let (kn, meff) = (2.0e5, 0.5);
        for e in [0.5, 0.7, 0.88, 0.91, 0.99] {
            let g = gamma_n_for_restitution(kn, meff, e);
            let tc = linear_contact_time(kn, meff, g);
            let e_back = (-g * tc / 2.0).exp();
            assert!((e_back - e).abs() < 1e-12, "e={e} back={e_back}");
        }
    }

    #[test]
    fn hertz_mindlin_matches_material_formulas() {
        let hm = HertzMindlin::from_material(1.0e7, 0.3, 0.9);
        assert!((hm.y_star - 1.0e7 / (2.0 * 0.91)).abs() < 1e-6);
        let c = hm.coeffs(1e-3, 1.0, 0.5, 0.25);
        let sq = (0.25f64 * 1e-3).sqrt();
        assert!((c.kn - 4.0 / 3.0 * hm.y_star * sq).abs() / c.kn < 1e-14);
        assert!(c.cn > 0.0 && c.ct > 0.0);
    }
}
