//! Finite-volume two-fluid (solids-only, "dry") solver on the staggered grid.
//!
//! Per time step (backward Euler for the implicit parts):
//! 1. Closures at cell centres from the old velocity (strain rate), Θ and ν: kinetic
//!    theory and the frictional model give P, μ, λ; the pressure is then *frozen as a
//!    function of ν alone* (strain rate and Θ held) for the implicit coupling.
//! 2. Outer iterations: (a) momentum predictor for u, v, w with implicit viscous terms
//!    (the 2μ ∂u_a/∂a and μ ∂u_a/∂b parts; bulk term and convection explicit,
//!    first-order upwind; the cross terms μ ∂u_b/∂x_a from the old velocity or, with
//!    [`CrossTerms::OuterIterate`], from the outer iteration's), pressure at the current
//!    iterate ν_k; (b) a solids volume
//!    fraction / pressure correction in the spirit of MFIX's solids-pressure correction:
//!    with u' = (A/a_P)(P'_L − P'_R) and P' = K (ν − ν_k), K = dP/dν, the continuity
//!    equation gives a symmetric positive-definite equation for P'; (c) velocities are
//!    corrected and ν is advanced by the flux form of eq 4 with upwind ν^n, so mass is
//!    conserved to round-off; repeat with P(ν_new) until ν stops changing. This is Newton's
//!    method on the stiff P(ν): the step is limited by convection, not by the frictional
//!    sound speed.
//! 3. Granular energy (eq 6) implicit in diffusion, dissipation and the expansion part of
//!    −P_s ∇·v, or the algebraic local-equilibrium Θ, or none (CSS).
//!
//! Adaptive step: dt = min(dt_max, cfl · min cell crossing time, 1.25 dt_prev); a step whose
//! outer iterations do not converge, or that makes ν negative or above `nu_reject`, is
//! rejected and retried at dt/2; below dt_min the run stops with the time, cell and
//! quantity.

use super::closures::{self, JohnsonJackson, Material, algebraic_temperature, kinetic};
use super::face_plan::{CellPlan, InteriorFace, MomentumPlan, others};
use super::friction::{Friction, FrictionalModel, StrainRate};
use super::grid::{FaceKind, Grid};
use super::linsolve::{Preconditioner, SolveStats, Stencil, Tolerance, solve};

/// How the granular temperature is obtained.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ThetaModel {
    /// Transport equation (paper eq 6).
    Pde,
    /// Local equilibrium: production = dissipation in each cell.
    Algebraic,
    /// No granular temperature (CSS carries the whole stress).
    None,
}

/// Numerical parameters and caps; every one is listed in the run's summary.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Numerics {
    pub dt_max: f64,
    pub dt_min: f64,
    pub dt_initial: f64,
    /// Courant number of the convective step limit.
    pub cfl: f64,
    /// Outer iterations (momentum solves) per step at most, and their tolerance on ν.
    /// Two by default (four until 2026-12-16): on the paper's Schaeffer silo 4 → 2 left
    /// the rate at 70.304 particles/sqrt(d/g) (±2.18) for 1.36× less time, on
    /// `tfm-silo-quick` it moved it by +0.23 % (0.1 σ) for 1.30× (`reference/speed-history/continuum.md`).
    pub max_outer: usize,
    pub outer_tol: f64,
    /// A step whose last outer change in ν is below this (but above outer_tol) is accepted
    /// and counted in `outer_unconverged_steps`.
    pub outer_accept: f64,
    /// Further outer iterations a step may take after `max_outer` when its change is
    /// still above `outer_accept`, only while its Newton iterations converge and its outer
    /// changes shrink, before it is rejected and retried at half the step. Two by default:
    /// on the paper's S&S silo 2,729 rejections → 33 and 2.35× less time, rate +1.27 %
    /// without (0.6 σ; `reference/speed-history/continuum.md`, third pass).
    pub outer_retry: usize,
    /// After a step is rejected at dt, later steps stay below this fraction of dt, a
    /// ceiling that rises by `ceiling_relax` per accepted step back to `dt_max`. Off by
    /// default (a ceiling of 1 is no ceiling: the step grows back ×1.25 per step to the
    /// size just rejected, as before 2026-12-17).
    /// At 0.8 and 1.02 on the paper grid (`reference/speed-history/continuum.md`, fourth pass): CSS
    /// 2,132 → 612 rejections and −25 % CG iterations, Schaeffer 480 → 247 and −14 %,
    /// but S&S +40 % (more outer iterations per step): a per-case choice.
    pub rejection_ceiling: f64,
    pub ceiling_relax: f64,
    /// Velocity-correction coefficient: SIMPLEC (a_P − Σ a_nb) when true, SIMPLE (a_P).
    /// SIMPLE is the default: on the paper silo SIMPLEC made the correction equation stiff
    /// and needed about 4x more linear iterations.
    pub simplec: bool,
    /// Newton iterations on the solids pressure per outer iteration, and their tolerance.
    pub max_inner: usize,
    pub inner_tol: f64,
    /// Cap on the frictional (or CSS) viscosity, Pa·s (MFIX's 1000 poise).
    pub mu_max: f64,
    /// Floor of Θ, m²/s².
    pub theta_min: f64,
    /// Faces and cells with ν below this are empty: no momentum equation, no stress.
    pub nu_void: f64,
    /// A step that makes ν exceed this is rejected.
    pub nu_reject: f64,
    /// Floor of the slip speed in the linearised Coulomb wall friction, m/s.
    pub slip_floor: f64,
    /// Optional accuracy limit: dt ≤ this × the local Haff cooling time (None: off).
    pub cooling_fraction: Option<f64>,
    /// Preconditioner of every conjugate-gradient solve. Jacobi by default: DIC needs
    /// 2.6-2.9× fewer iterations but each costs 3-5× more (its triangular sweeps are a
    /// chain of dependent rows), and the runs were slower (`reference/speed-history/continuum.md`).
    pub preconditioner: Preconditioner,
    /// How the Newton iterations on the solids pressure linearise P(ν)
    /// (`reference/speed-history/continuum.md`, fifth pass).
    pub newton_slope: NewtonSlope,
    /// Relative residual (‖r‖/‖b‖) at which the conjugate-gradient solves stop: the
    /// solids-pressure correction of each Newton iteration, each momentum component and
    /// the granular energy. The Newton iterations stop on their change in ν (`inner_tol`)
    /// and the step on its outer change (`outer_tol`), not on the linear residual, so the
    /// correction needs only a modest accuracy (an inexact Newton method): 1e-3 since
    /// 2026-12-23 (1e-8 before, 1e-10 until 2026-12-16). On the paper's three silos 1e-8 →
    /// 1e-3 cut the pressure iterations by 59-64 % and every conjugate-gradient iteration by
    /// 20-32 %, with the same Newton iteration counts to 1 % and the rates within 0.1 of
    /// their standard errors (`reference/speed-history/continuum.md`, sixth pass). The momentum solves
    /// keep 1e-7: on `tfm-silo-quick` 1e-5 moved the rate by −0.6 % and 1e-4 by −3.5 %.
    pub pressure_tol: f64,
    pub momentum_tol: f64,
    /// The momentum solves' relative residual in a step's first outer iteration, where
    /// the pressure is still the previous step's and the next outer iteration replaces
    /// the velocities anyway (an inexact first iterate); None: `momentum_tol` there too
    /// (the default). A per-case choice (`reference/speed-history/continuum.md`, tenth pass).
    pub first_outer_momentum_tol: Option<f64>,
    pub theta_tol: f64,
    /// Which velocities the viscous cross terms μ ∂u_b/∂x_a take ([`CrossTerms`]).
    pub cross_terms: CrossTerms,
}

/// The velocities from which the momentum equations' explicit viscous cross terms
/// μ_e ∂u_b/∂x_a (the part of the stress that is not μ ∇u_a) are evaluated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum CrossTerms {
    /// The step's old velocities, once per step: explicit in time (the default, and
    /// MFIX's form: its `time_march.f` calls `CALC_TRD_AND_TAU` once per time step, before
    /// `ITERATE`, and `iterate.f` updates them per iteration only for its manufactured-
    /// solution cases, `USE_MMS`). Where the frictional viscosity is large the explicit
    /// term's diffusion number μ dt/(ρ ν Δx²) is far above 1/2: on the paper S&S silo's
    /// near-wall cells 10-12 d above the plate it drives a two-step cycle (the horizontal
    /// velocities change sign every step), and every other step needs the outer retries
    /// (`reference/speed-history/continuum.md`, eleventh pass).
    #[default]
    StepStart,
    /// Each outer iteration's starting velocities (the previous outer iteration's
    /// corrected ones; the step's old velocities in the first): a Picard iteration, so
    /// that a converged step has them at the new time level (backward Euler, as the
    /// implicit μ ∇u_a part).
    OuterIterate,
}

/// The slope with which a Newton iteration of the solids-pressure correction linearises
/// P(ν) about a cell's advected ν (Θ and the frozen frictional factors fixed). Both reach
/// the same solution, P(ν) equal to the pressure the momentum equations used; they differ
/// in the path.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NewtonSlope {
    /// The tangent ∂P/∂ν: Newton's method on P(ν) = p (the default, and the only form
    /// before 2026-12-22).
    /// On a stiff branch (S&S's (ν_max − ν)^{−s}, Lun's g0 near its cap) a cell that
    /// overshoots towards the limit walks back by a fixed fraction of its distance to it
    /// per iteration (1/s for S&S): in the paper S&S silo's first 0.4 s, 84 % of the
    /// Newton iterations were in the steps that took more than 20.
    #[default]
    Tangent,
    /// Newton's method on ln P(ν) = ln p, written as a slope so that the correction keeps
    /// its symmetric form: with r = p / P(ν) (p the pressure the momentum equations used),
    /// ∂P/∂ν (1 − r) / ln(1/r), which tends to the tangent as r → 1 (quadratic convergence
    /// kept) and takes the step the logarithm predicts far from it. Chosen per case by
    /// `silo-verify sweep <case> --vary numerics.newton_slope=tangent,log-pressure`
    /// (`reference/speed-history/continuum.md`, fifth pass): the paper S&S silo's Newton iterations
    /// −48 % and its rate +0.11 % (0.08 σ); Schaeffer's rate −0.67 % (1.1 σ) at
    /// `dt_max`, CSS 4 % slower.
    LogPressure,
}

impl NewtonSlope {
    /// The slope of the linearised P(ν) at a cell where P(ν) = `p_at_nu` with tangent
    /// `tangent` and the momentum equations used `p_used`, Pa per unit ν.
    pub fn slope(self, tangent: f64, p_at_nu: f64, p_used: f64) -> f64 {
        match self {
            NewtonSlope::Tangent => tangent,
            NewtonSlope::LogPressure => {
                if !(p_at_nu > 0.0 && p_used > 0.0) {
                    return tangent;
                }
                let r = p_used / p_at_nu;
                // (1 − r)/ln(1/r) = 1 − (1 − r)/2 + O((1 − r)²): the tangent to 5e-4 here
                if (r - 1.0).abs() < 1e-3 || !r.is_finite() {
                    return tangent;
                }
                tangent * (1.0 - r) / (-r.ln())
            }
        }
    }
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            dt_max: 5e-4,
            dt_min: 1e-8,
            dt_initial: 1e-5,
            cfl: 0.3,
            max_outer: 2,
            outer_tol: 1e-5,
            outer_accept: 1e-3,
            outer_retry: 2,
            rejection_ceiling: 1.0,
            ceiling_relax: 1.0,
            simplec: false,
            max_inner: 30,
            inner_tol: 1e-7,
            mu_max: 100.0,
            theta_min: 1e-12,
            nu_void: 1e-6,
            nu_reject: 0.75,
            slip_floor: 1e-5,
            cooling_fraction: None,
            preconditioner: Preconditioner::Jacobi,
            newton_slope: NewtonSlope::Tangent,
            pressure_tol: 1e-3,
            momentum_tol: 1e-7,
            first_outer_momentum_tol: None,
            theta_tol: 1e-10,
            cross_terms: CrossTerms::StepStart,
        }
    }
}

/// The physics of a run. `F` is the frictional model: [`Friction`] (the case's choice, as
/// data) in the case layer, a concrete [`FrictionalModel`] in the solver.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Physics<F = Friction> {
    pub material: Material,
    pub friction: F,
    pub theta_model: ThetaModel,
    /// Johnson-Jackson walls (side walls, both faces of the plate; a closed bottom).
    pub walls: JohnsonJackson,
    /// Gravity vector, m/s².
    pub gravity: [f64; 3],
    /// Walls that slide in their plane (the plane Couette rung), replacing Johnson-Jackson.
    pub moving_walls: Option<MovingWalls>,
    /// How the solids pressure enters the momentum equation.
    pub pressure_force: PressureForce,
    /// What the plate's closed faces exert on the solids along them.
    pub plate: PlateWall,
    /// How the solids viscosity at a momentum control volume's edge is taken from the
    /// four cells around it.
    pub edge_viscosity: EdgeViscosity,
    /// The form of the momentum equations' convection term.
    pub convection: Convection,
    /// The bottom outflow boundary's solids velocity.
    pub outflow: Outflow,
    /// The granular temperature of cells past a sharp frictional onset.
    pub frictional_theta: FrictionalTheta,
}

/// The granular temperature where the frictional model's stress acts
/// (`model.frictional_theta`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FrictionalTheta {
    /// Θ solved from its equation in every occupied cell (the native default).
    #[default]
    Solved,
    /// MFIX's Schaeffer rule, a mirror for controlled comparisons: in every cell past
    /// Schaeffer's onset (ν > ν_max; MFIX: ε_g < EP_g_blend_start, which is EP_star without
    /// stress blending, `model/set_constprop.f` lines 243-245) the granular-energy equation
    /// is replaced by Θ = 10⁻⁸ m²/s² (`smallTheta` = ZERO_EP_S, `model/init_namelist.f`
    /// line 911), "Schaeffer (1987)", `model/solve_granular_energy.f` lines 200-217; so
    /// such cells carry no kinetic pressure or viscosity. MFIX's conduction coefficient at
    /// a face is the harmonic mean of the two cells' (`model/conv_dif_phi.f` lines 176-192),
    /// about 0 next to such a cell (its conductivity ∝ √Θ), so the native mirror couples
    /// them to no neighbour by conduction. Only with Schaeffer and the Θ PDE (checked by the case
    /// loader).
    MfixSchaefferZero,
}

/// Θ of the cells [`FrictionalTheta::MfixSchaefferZero`] fixes, m²/s².
pub const MFIX_SMALL_THETA: f64 = 1e-8;

/// The solids velocity on the bottom outflow faces (`model.outflow`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Outflow {
    /// w on each outflow face is the face above's, outflow only (zero gradient): the
    /// native default. The face's speed is then the one the bottom cell's top face gets
    /// from its own momentum balance, against the pressure of the bottom cell.
    #[default]
    ZeroGradient,
    /// MFIX's pressure outflow (PO), a mirror for controlled comparisons. MFIX's ghost
    /// cell below the boundary copies the cell above it: its solids density where the
    /// solids leave (`model/set_outflow.f` lines 295-330 and `SET_OUTFLOW_EP` lines
    /// 505-512; none where they would enter) and its solids pressures P_s and P* (lines
    /// 421-422), and the w face between the two is an unknown of the w momentum equation
    /// like an interior face (`model/source_w_s.f` line 130: only wall cells are skipped;
    /// its PO branch, lines 837-859, fixes only a top boundary's outer face): gravity,
    /// inertia, convection and viscous stress act on it and no solids-pressure
    /// difference. MFIX's volume-fraction correction moves it as well, the ghost's
    /// correction being 0 (`model/calc_e.f` lines 228-240: e_T ≠ 0 at a PO face;
    /// `model/conv_source_epp.f` lines 236-250). Here: the face is solved with its ghost
    /// cell taken as the bottom cell itself (`MomentumPlan` with `solved_outflow`), and
    /// the pressure correction moves it by (A / a_P)(0 − p'_cell). Where the bottom cell
    /// is empty the face falls back to the zero-gradient value.
    MfixPressure,
}

/// The convection term of the solids momentum equations, explicit in the step's starting
/// velocities either way (`model.convection`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Convection {
    /// ρ ν_f V (U·∇) u_a, first-order upwind, with ν_f the mean of the face's two cells and
    /// U at the face (the native default).
    #[default]
    NonConservative,
    /// MFIX's form, a mirror for controlled comparisons: first-order upwind on the mass
    /// fluxes through the momentum control volume's six faces, each the mean of the two
    /// continuity fluxes (ν upwind) it spans (MFIX 21.3 `model/conv_dif_w_s.f` lines
    /// 244-249, the same for u and v), the upstream neighbour taken where a flux enters
    /// (`STORE_A_W_S0`, lines 428-484: a_nb = D + the entering flux) and u_f times the net
    /// flux subtracted (continuity), so Σ_entering |F| (u_f − u_nb). Where ν varies
    /// steeply (the orifice) it carries the momentum of the cell the mass comes from, not
    /// the face's mean ν. Explicit here, implicit in MFIX.
    MfixConservative,
}

/// The convective force on a momentum control volume from the two faces normal to one
/// axis, conservative first-order upwind less continuity: `flux_lo` and `flux_hi` the mass
/// fluxes (kg/s, positive along the axis) through its low and high face, `u` the face's
/// velocity and `u_lo`, `u_hi` its neighbours' along the axis (None at a wall), N:
/// F_lo (u − u_lo) if mass enters from below, −F_hi (u − u_hi) if from above.
fn entering_flux_force(
    flux_lo: f64,
    flux_hi: f64,
    u: f64,
    u_lo: Option<f64>,
    u_hi: Option<f64>,
) -> f64 {
    let mut force = 0.0;
    if let Some(ul) = u_lo.filter(|_| flux_lo > 0.0) {
        force += flux_lo * (u - ul);
    }
    if let Some(uh) = u_hi.filter(|_| flux_hi < 0.0) {
        force -= flux_hi * (u - uh);
    }
    force
}

/// The solids viscosity at the edge of a momentum control volume (the tangential viscous
/// coupling μ_e A_e / dist and its cross term μ_e ∂u_b/∂x_a), from the four cells around
/// the edge (`model.edge_viscosity`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EdgeViscosity {
    /// The mean of the four cells (the native default).
    #[default]
    Arithmetic,
    /// MFIX's form, a mirror for controlled comparisons: nested distance-weighted harmonic
    /// means, first across the edge (along b, between each cell and its neighbour), then
    /// along the component's axis a between the two results (MFIX 21.3
    /// `model/conv_dif_w_s.f` lines 335-349 and `model/tau_w_s.f` lines 189-204 for w, the
    /// same nesting for u and v; `AVG_X_H` etc. in `model/include/fun_avg.inc` lines
    /// 93-129: m p / max(10⁻¹⁵, f m + (1 − f) p) with f = h_p / (h_m + h_p),
    /// `model/set_geometry.f` line 346). A harmonic mean is the series resistance of the
    /// two cells: it follows the smaller viscosity, so a flowing column beside a stagnant
    /// zone at the viscosity cap is coupled to it much less than by the mean.
    MfixHarmonic,
}

/// MFIX's distance-weighted harmonic mean of `m` (a cell of length `h_m` along the axis)
/// and `p` (the next cell, `h_p`): `AVG_X_H` of `model/include/fun_avg.inc` (lines 93-101).
fn mfix_harmonic_mean(m: f64, p: f64, h_m: f64, h_p: f64) -> f64 {
    let f = h_p / (h_m + h_p);
    m * p / (f * m + (1.0 - f) * p).max(1e-15)
}

/// [`EdgeViscosity::MfixHarmonic`] of the four cells around an edge of component a's
/// control volume, in the order of [`super::face_plan::EdgeCoupling`]'s cells (low and high along a,
/// then each one's neighbour across the edge along b): viscosities `mu` (Pa s), lengths
/// along b `h_b` and along a `h_a` (the low and high cell), m. Across the edge first, then
/// along a (MFIX's `AVG_Z_H(AVG_X_H(C, E), AVG_X_H(T, TE))` for w at an east edge).
fn mfix_edge_viscosity(mu: [f64; 4], h_b: [f64; 4], h_a: [f64; 2]) -> f64 {
    let low = mfix_harmonic_mean(mu[0], mu[2], h_b[0], h_b[2]);
    let high = mfix_harmonic_mean(mu[1], mu[3], h_b[1], h_b[3]);
    mfix_harmonic_mean(low, high, h_a[0], h_a[1])
}

/// The plate's wall condition (`walls.plate`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlateWall {
    /// Johnson-Jackson on both faces, as the side walls (the native default).
    #[default]
    JohnsonJackson,
    /// A mirror of MFIX's impermeable internal surface (`mfix.plate = "surface"`, which
    /// applies no Johnson-Jackson friction: `source_u_s.f` treats it in the normal component
    /// only): no flow through the plate, no shear stress along it and no granular-energy
    /// flux through it (MFIX couples the tangential velocities across it instead; below the
    /// plate the cells are empty, where it has no solids viscosity to couple through).
    Frictionless,
}

/// The solids-pressure force in the momentum equation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PressureForce {
    /// −∇P_s, P_s = P(ν, Θ) (the paper's eq 4; MFIX).
    #[default]
    Gradient,
    /// OpenFOAM's form, a mirror for controlled comparisons: twoPhaseEulerFoam moves the
    /// solids by `pPrime` ∇α (`kineticTheoryModel::pPrime`: Θ ∂PsCoeff/∂α + ∂P_f/∂α, the
    /// `phiP` flux of its pU/UEqns), i.e. −∇P_s + PsCoeff ∇Θ with P_s = PsCoeff(α) Θ + P_f:
    /// the force of a granular-temperature gradient at fixed α is left out. Here the
    /// native −∇P_s gets + C_f ∇Θ at each face, C = ρ ν (1 + 4 η ν g0) at the face's mean,
    /// explicit with the step's Θ (which P_s uses too).
    OpenfoamAlphaGradient,
    /// OpenFOAM's discrete form, a mirror for controlled comparisons: on each face the
    /// cells' ∂P_s/∂ν at fixed Θ (`pPrime`), averaged to the face, times the jump in ν
    /// (twoPhaseEulerFoam's `pU/pEqn.H`: `Df1 = interpolate(rAU1 pPrime)`, flux
    /// `Df1 snGrad(alpha1)`), in place of the jump in P_s. Here the native −ΔP_s gets the
    /// difference of the two, ΔP_s − ½ (P'_l + P'_r) Δν, at each face from the step's start
    /// (ν^n, Θ^n; explicit, a deferred correction). At uniform ν it leaves out the
    /// Θ-gradient force as `OpenfoamAlphaGradient` does; where P_s is strongly nonlinear in
    /// ν (Schaeffer's (ν − ν_max)^10 at a free surface) the two forms differ at first order.
    OpenfoamFaceSlope,
}

/// The walls of plane Couette flow: the wall at y = 0 slides at −`speed` along x, the wall
/// at y = W at +`speed`. Both are no-slip (the solids velocity at the wall is the wall's)
/// and adiabatic (no granular-energy flux through them): then uniform ν and Θ with the
/// linear velocity u = γ̇ (y − W/2), γ̇ = 2 speed / W, solve the equations exactly when Θ
/// is the local-equilibrium one (production = dissipation), which is rung 2's answer.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct MovingWalls {
    /// m/s.
    pub speed: f64,
}

impl MovingWalls {
    /// Velocity component `a` (m/s) of the wall normal to `b` on `side` (−1: the wall at 0).
    pub fn velocity(&self, a: usize, b: usize, side: i32) -> f64 {
        if a == 0 && b == 1 {
            f64::from(side) * self.speed
        } else {
            0.0
        }
    }
}

/// Solver state.
#[derive(Clone, Debug)]
pub struct State {
    pub time: f64,
    pub nu: Vec<f64>,
    pub theta: Vec<f64>,
    /// Face velocities per axis, m/s.
    pub vel: [Vec<f64>; 3],
    /// Total mass that crossed the plate's orifice downward, kg.
    pub mass_through_orifice: f64,
    /// Total mass that left through the bottom, kg.
    pub mass_out: f64,
}

/// Cell fields derived from the state (closures and strain rates).
#[derive(Clone, Debug, Default)]
pub struct CellFields {
    pub pressure: Vec<f64>,
    pub frictional_pressure: Vec<f64>,
    pub viscosity: Vec<f64>,
    pub lambda: Vec<f64>,
    /// Strain rate tensor D (symmetric part of ∇v), row-major 3×3 per cell, 1/s.
    pub strain: Vec<[f64; 9]>,
    /// Cell-centre velocity, m/s.
    pub velocity: Vec<[f64; 3]>,
    /// Frozen per-cell data for P(ν): Θ and strain-rate invariants.
    theta: Vec<f64>,
    rate: Vec<StrainRate>,
    /// Kinetic-theory coefficients.
    kin_viscosity: Vec<f64>,
    kin_bulk: Vec<f64>,
    conductivity: Vec<f64>,
    dissipation: Vec<f64>,
    g0: Vec<f64>,
}

/// Why a run stopped early: time, cell and quantity named.
#[derive(Debug, thiserror::Error)]
pub enum SolverError {
    #[error(
        "TFM step failed at t = {time:.6} s: {quantity} in cell (i, j, k) = {cell:?} (z = {z:.4} m); dt fell to {dt:.3e} s (numerics.dt_min). Check the case's frictional parameters and caps"
    )]
    Failed {
        time: f64,
        cell: [usize; 3],
        z: f64,
        quantity: String,
        dt: f64,
    },
}

/// Counters of a run.
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct StepStats {
    pub steps: u64,
    pub rejected_steps: u64,
    pub outer_iterations: u64,
    /// Conjugate-gradient iterations of every linear solve, and split by system: the
    /// three momentum components, the solids-pressure correction (one solve per Newton
    /// iteration) and the granular energy (where the time of a step goes).
    pub linear_iterations: u64,
    pub momentum_linear_iterations: u64,
    pub pressure_linear_iterations: u64,
    pub theta_linear_iterations: u64,
    /// Newton iterations on P(ν), summed over outer iterations.
    pub newton_iterations: u64,
    pub dt_min_used: f64,
    pub dt_max_used: f64,
    /// Largest volume fraction reached in any cell.
    pub max_nu: f64,
    /// Cells where the frictional viscosity hit mu_max (last step).
    pub mu_capped_cells: usize,
    /// Cells where Θ sat at its floor (last step).
    pub theta_floored_cells: usize,
    /// Accepted steps whose outer iterations ended between outer_tol and outer_accept.
    pub outer_unconverged_steps: u64,
    /// Outer iterations taken beyond `max_outer` (`Numerics::outer_retry`).
    pub outer_retries: u64,
    /// Why the last rejected step was rejected.
    pub last_rejection: String,
}

impl<F> Physics<F> {
    /// The given material, frictional model, granular-energy model, walls and gravity with
    /// every formulation option at the native default (no sliding walls; the pressure
    /// force, plate, edge viscosity, convection, outflow and Θ past the onset as
    /// `Default`): the base that a mirror or a test changes one field of.
    pub fn native(
        material: Material,
        friction: F,
        theta_model: ThetaModel,
        walls: JohnsonJackson,
        gravity: [f64; 3],
    ) -> Self {
        Physics {
            material,
            friction,
            theta_model,
            walls,
            gravity,
            moving_walls: None,
            pressure_force: Default::default(),
            plate: Default::default(),
            edge_viscosity: Default::default(),
            convection: Default::default(),
            outflow: Default::default(),
            frictional_theta: Default::default(),
        }
    }
}

impl Physics<Friction> {
    /// The same physics with the frictional model given as its concrete type.
    pub fn with_model<F: FrictionalModel>(&self, friction: F) -> Physics<F> {
        Physics {
            material: self.material,
            friction,
            theta_model: self.theta_model,
            walls: self.walls,
            gravity: self.gravity,
            moving_walls: self.moving_walls,
            pressure_force: self.pressure_force,
            edge_viscosity: self.edge_viscosity,
            convection: self.convection,
            outflow: self.outflow,
            frictional_theta: self.frictional_theta,
            plate: self.plate,
        }
    }
}

/// The two-fluid solver, generic over the frictional model (monomorphised per model).
pub struct Solver<F: FrictionalModel> {
    pub grid: Grid,
    pub physics: Physics<F>,
    pub numerics: Numerics,
    pub state: State,
    pub fields: CellFields,
    pub stats: StepStats,
    pub dt: f64,
    /// The step ceiling after rejections ([`Numerics::rejection_ceiling`]), s.
    dt_ceiling: f64,
    /// Every face that can carry mass (interior and outflow), precomputed.
    flux_faces: Vec<FluxFace>,
    /// The same faces by axis, compact, for the mass fluxes of every Newton iteration.
    advect_faces: [Vec<AdvectFace>; 3],
    /// Whether every interior flux face has a band slot of its own in the Newton system
    /// (not so on a periodic axis two cells long, whose two faces join the same cells and
    /// add): found once, it holds for each step's correction faces, a subset.
    own_band_slots: bool,
    /// The momentum systems' fixed geometry, by component ([`MomentumPlan`]).
    momentum_plans: [MomentumPlan; 3],
    /// Each cell's faces and centred differences for the strain rate ([`CellPlan`]).
    cell_plans: Vec<CellPlan>,
    /// Cell volumes, m³, by cell index.
    cell_volume: Vec<f64>,
    /// Each cell's frictional-pressure factors at its Θ and strain rate
    /// (`FrictionalModel::freeze`), set with the fields and fixed through a step.
    frozen: Vec<F::Frozen>,
}

/// Where a face with an empty cell beside it takes its velocity from
/// ([`Solver::surface_value`]): 0, another face of the same axis, or the mean of another
/// face and its own.
#[derive(Clone, Copy, Debug)]
enum SurfaceRule {
    Zero,
    Take(usize),
    MeanWithOwn(usize),
}

impl SurfaceRule {
    /// The face's value from the axis's velocities `u` (`own`: the face's index).
    fn value(self, u: &[f64], own: usize) -> f64 {
        match self {
            SurfaceRule::Zero => 0.0,
            SurfaceRule::Take(q) => u[q],
            SurfaceRule::MeanWithOwn(q) => 0.5 * (u[q] + u[own]),
        }
    }
}

/// The buffers of a step's Newton iterations on P(ν), allocated once per step.
struct NewtonScratch {
    sys: Stencil,
    rhs: Vec<f64>,
    correction: Vec<f64>,
    upwind_coupling: Vec<[f64; 2]>,
    /// Each correction face's band slot in `sys`, when every face has its own (then the
    /// couplings are set in place each iteration instead of cleared and added).
    slots: Option<Vec<(usize, usize)>>,
    /// P(ν) (Pa) and its tangent ∂P/∂ν (Pa) at each cell's current ν
    /// ([`Solver::pressures_and_slopes`]).
    p_at: Vec<f64>,
    tangent: Vec<f64>,
}

/// A face of a step's [`Solver::surface_plan`].
struct SurfaceFace {
    axis: usize,
    face: usize,
    rule: SurfaceRule,
}

/// A face that can carry mass: its axis and index, the cells below and above it along the
/// axis (None outside the domain), its area and whether it is an interior unknown.
#[derive(Clone, Copy, Debug)]
struct FluxFace {
    axis: usize,
    face: usize,
    lo: Option<usize>,
    hi: Option<usize>,
    area: f64,
    inv_vol_lo: f64,
    inv_vol_hi: f64,
    interior: bool,
    /// The face's (i, j, k) on its axis's face grid.
    ijk: [usize; 3],
}

/// A [`FluxFace`] as the continuity update reads it: its index on its axis, the cells either
/// side (`NO_CELL` outside the domain) and 1/volume of each (0 outside), its area. A fifth
/// of the full record's bytes: the update streams every face at every Newton iteration.
#[derive(Clone, Copy, Debug)]
struct AdvectFace {
    face: u32,
    lo: u32,
    hi: u32,
    area: f64,
    inv_vol_lo: f64,
    inv_vol_hi: f64,
}

/// The cell index of an [`AdvectFace`] side outside the domain.
const NO_CELL: u32 = u32::MAX;

/// `faces` split by axis in their order, compact.
fn advect_faces(faces: &[FluxFace]) -> [Vec<AdvectFace>; 3] {
    let index = |c: Option<usize>| {
        c.map_or(NO_CELL, |c| {
            u32::try_from(c).expect("cell index beyond 32 bits")
        })
    };
    [0, 1, 2].map(|a| {
        faces
            .iter()
            .filter(|ff| ff.axis == a)
            .map(|ff| AdvectFace {
                face: u32::try_from(ff.face).expect("face index beyond 32 bits"),
                lo: index(ff.lo),
                hi: index(ff.hi),
                area: ff.area,
                inv_vol_lo: ff.inv_vol_lo,
                inv_vol_hi: ff.inv_vol_hi,
            })
            .collect()
    })
}

/// Whether each interior face with cells on both sides has a band slot of its own in a
/// cell-centred stencil on `g` (see `Solver::own_band_slots`).
fn own_band_slots(g: &Grid, faces: &[FluxFace]) -> bool {
    let layout = Stencil::banded(g.cells(), &g.cell_strides());
    let slots: Option<Vec<(usize, usize)>> = faces
        .iter()
        .filter(|ff| ff.interior)
        .filter_map(|ff| Some((ff.lo?, ff.hi?)))
        .map(|(l, r)| layout.band_slot(l, r))
        .collect();
    slots.is_some_and(|mut v| {
        v.sort_unstable();
        v.windows(2).all(|w| w[0] != w[1])
    })
}

fn flux_faces(g: &Grid) -> Vec<FluxFace> {
    let mut out = Vec::new();
    for a in 0..3 {
        for f in 0..g.faces(a) {
            let ijk = g.face_ijk(a, f);
            let kind = g.face_kind(a, ijk);
            if kind != FaceKind::Interior && kind != FaceKind::Outflow {
                continue;
            }
            let lo = g.face_lo_cell(a, ijk).map(|q| g.cell(q));
            let hi = g.face_hi_cell(a, ijk).map(|q| g.cell(q));
            let inv = |c: Option<usize>| c.map(|c| 1.0 / g.volume(g.cell_ijk(c))).unwrap_or(0.0);
            out.push(FluxFace {
                axis: a,
                face: f,
                lo,
                hi,
                area: g.face_area(a, ijk[2].min(g.n[2] - 1)),
                inv_vol_lo: inv(lo),
                inv_vol_hi: inv(hi),
                interior: kind == FaceKind::Interior,
                ijk,
            });
        }
    }
    out
}

/// A face the pressure correction moves in this step: u += (A / a_P)(p'_l − p'_r).
struct CorrectionFace {
    axis: usize,
    face: usize,
    l: usize,
    r: usize,
    /// Face area, m².
    area: f64,
    /// A / a_P, m² s/kg (a_P: the momentum row's diagonal, kg/s).
    area_over_ap: f64,
}

/// A solved outflow face the pressure correction moves ([`Outflow::MfixPressure`]):
/// w −= (A / a_P) p'_cell.
struct OutflowCorrection {
    face: usize,
    cell: usize,
    /// A / a_P, m² s/kg.
    area_over_ap: f64,
    /// ν^n A² / a_P of the bottom cell (the upwind one while the solids leave), m³ s/kg.
    coupling: f64,
}

/// The momentum system of one velocity component for one step (see `assemble_momentum`).
struct MomentumSystem {
    sys: Stencil,
    /// Right-hand side without the pressure and without the fixed faces' values (and,
    /// with [`CrossTerms::OuterIterate`], without the cross terms: `cross`).
    rhs: Vec<f64>,
    /// Faces whose value is set, not solved (walls, outflow, free surface, empty).
    fixed: Vec<bool>,
    /// (row, fixed face, c): row's rhs gains c × the fixed face's value.
    links: Vec<(usize, usize, f64)>,
    /// Cells on either side, and the area the pressure difference acts on.
    lr: Vec<(usize, usize)>,
    p_area: Vec<f64>,
    /// Velocity-correction coefficient a_P per face (0 where fixed).
    ap: Vec<f64>,
    /// With [`CrossTerms::OuterIterate`], the viscous cross terms evaluated per outer
    /// iteration (empty with `StepStart`: they are in `rhs`).
    cross: Vec<CrossTerm>,
}

/// One edge's viscous cross term of a momentum component: τ = c (u_b[hi] − u_b[lo]) is
/// added to face `f`'s right-hand side and taken from face `gf`'s (a face that is not
/// fixed).
#[derive(Clone, Copy, Debug)]
struct CrossTerm {
    f: usize,
    gf: usize,
    /// μ_e A_e / h_a, kg/s.
    c: f64,
    /// The other component b and its two faces across the edge.
    b: usize,
    hi: usize,
    lo: usize,
}

impl CrossTerm {
    /// Adds this cross term, from the velocities `vel`, to a momentum right-hand side.
    fn add_to(&self, vel: &[Vec<f64>; 3], fixed: &[bool], rhs: &mut [f64]) {
        let tau = self.c * (vel[self.b][self.hi] - vel[self.b][self.lo]);
        if !fixed[self.f] {
            rhs[self.f] += tau;
        }
        if !fixed[self.gf] {
            rhs[self.gf] -= tau;
        }
    }
}

/// Adds a coupling between unknowns f0 and f1, or records a link to a fixed neighbour.
fn couple_or_link(
    sys: &mut Stencil,
    links: &mut Vec<(usize, usize, f64)>,
    fixed: &[bool],
    f0: usize,
    f1: usize,
    c: f64,
) {
    if c <= 0.0 {
        return;
    }
    match (fixed[f0], fixed[f1]) {
        (false, false) => sys.couple(f0, f1, c),
        (false, true) => {
            sys.diag[f0] += c;
            links.push((f0, f1, c));
        }
        (true, false) => {
            sys.diag[f1] += c;
            links.push((f1, f0, c));
        }
        _ => {}
    }
}

/// Adds the cell-centred diffusion operator −∇·(κ∇φ) (two-point flux, arithmetic face
/// coefficient, no flux through walls, the plate or the outflow) between active cells:
/// the conduction term of the granular-energy equation. Multiply by nothing: the rows are
/// integrated over cell volumes (units κ × m).
pub fn add_cell_diffusion(g: &Grid, kappa: &[f64], active: &[bool], sys: &mut Stencil) {
    for c in 0..g.cells() {
        let ijk = g.cell_ijk(c);
        for b in 0..3 {
            let Some(q) = g.cell_neighbour(ijk, b, 1) else {
                continue;
            };
            if g.face_kind(b, g.cell_hi_face(b, ijk)) != FaceKind::Interior {
                continue;
            }
            let cq = g.cell(q);
            if !active[c] || !active[cq] {
                continue;
            }
            let kf = 0.5 * (kappa[c] + kappa[cq]);
            let area = g.face_area(b, ijk[2]);
            let dist = g.centre_span(b, ijk[b], q[b]);
            sys.couple(c, cq, kf * area / dist);
        }
    }
}

impl<F: FrictionalModel> Solver<F> {
    pub fn new(
        grid: Grid,
        physics: Physics<F>,
        numerics: Numerics,
        nu: Vec<f64>,
        theta0: f64,
    ) -> Self {
        let n = grid.cells();
        assert_eq!(nu.len(), n);
        let theta = vec![
            if physics.theta_model == ThetaModel::None {
                0.0
            } else {
                theta0
            };
            n
        ];
        let vel = [0, 1, 2].map(|a| vec![0.0; grid.faces(a)]);
        let cell_volume = (0..grid.cells())
            .map(|c| grid.volume(grid.cell_ijk(c)))
            .collect();
        let frictionless_plate = physics.plate == PlateWall::Frictionless;
        let solved_outflow = physics.outflow == Outflow::MfixPressure;
        let momentum_plans =
            [0, 1, 2].map(|a| MomentumPlan::new(&grid, a, frictionless_plate, solved_outflow));
        let cell_plans = CellPlan::all(&grid);
        let mut s = Solver {
            state: State {
                time: 0.0,
                nu,
                theta,
                vel,
                mass_through_orifice: 0.0,
                mass_out: 0.0,
            },
            dt: numerics.dt_initial,
            dt_ceiling: numerics.dt_max,
            grid,
            physics,
            numerics,
            fields: CellFields::default(),
            flux_faces: Vec::new(),
            advect_faces: [Vec::new(), Vec::new(), Vec::new()],
            own_band_slots: false,
            momentum_plans,
            cell_plans,
            cell_volume,
            frozen: Vec::new(),
            stats: StepStats {
                dt_min_used: f64::INFINITY,
                ..Default::default()
            },
        };
        s.flux_faces = flux_faces(&s.grid);
        s.advect_faces = advect_faces(&s.flux_faces);
        s.own_band_slots = own_band_slots(&s.grid, &s.flux_faces);
        s.update_fields();
        s
    }

    /// Solids mass in the domain, kg.
    pub fn mass_inside(&self) -> f64 {
        let g = &self.grid;
        (0..g.cells())
            .map(|c| self.state.nu[c] * g.volume(g.cell_ijk(c)))
            .sum::<f64>()
            * self.physics.material.rho_s
    }

    /// Solids mass above the plate, kg.
    pub fn mass_above_plate(&self) -> f64 {
        let g = &self.grid;
        let k0 = g.plate.unwrap_or(0);
        (0..g.cells())
            .filter(|&c| g.cell_ijk(c)[2] >= k0)
            .map(|c| self.state.nu[c] * g.volume(g.cell_ijk(c)))
            .sum::<f64>()
            * self.physics.material.rho_s
    }

    /// Pressure at ν with the cell's strain rate and Θ frozen, Pa, and dP/dν: both parts'
    /// slopes analytic (the frictional part's `FrictionalModel::frozen_pressure_and_slope`
    /// from the factors `update_fields` froze).
    fn pressure_and_slope(&self, c: usize, nu: f64) -> (f64, f64) {
        let th = self.fields.theta[c];
        let m = &self.physics.material;
        let model = &self.physics.friction;
        let (pk, kk) = if model.is_whole_stress() {
            (0.0, 0.0)
        } else {
            closures::kinetic_pressure_and_slope(m, nu, th)
        };
        let (pf, kf) = model.frozen_pressure_and_slope(nu, &self.frozen[c]);
        (pk + pf, (kk + kf).max(0.0))
    }

    /// [`Solver::pressure_and_slope`] of every cell at `nu` into `p` (Pa) and `slope`
    /// (Pa): the same operations, so the same bits
    /// (`tests::the_pressure_passes_are_each_cells_pressure_and_slope`), in two passes over
    /// the cells, kinetic theory's (in AVX2 vectors where the CPU has them:
    /// [`closures::kinetic_pressures_and_slopes`]), then the frictional model's. Each
    /// cell's evaluation is a long chain of dependent divisions (g0's cube root, S&S's
    /// eq 14 and its slope); in shorter passes the chains of neighbouring cells overlap.
    /// Cell by cell the evaluation was a quarter of the paper S&S silo's time (`perf`, its
    /// first 0.25 s); in two scalar passes that run took 8 % less wall time
    /// (`reference/speed-history/continuum.md`, ninth pass).
    fn pressures_and_slopes(&self, nu: &[f64], p: &mut [f64], slope: &mut [f64]) {
        let m = &self.physics.material;
        let model = &self.physics.friction;
        let theta = &self.fields.theta[..nu.len()];
        let (p, slope) = (&mut p[..nu.len()], &mut slope[..nu.len()]);
        if model.is_whole_stress() {
            p.fill(0.0);
            slope.fill(0.0);
        } else {
            closures::kinetic_pressures_and_slopes(m, nu, theta, p, slope);
        }
        let frozen = &self.frozen[..nu.len()];
        for (((&nu, frozen), p), k) in nu.iter().zip(frozen).zip(p).zip(slope) {
            let (pf, kf) = model.frozen_pressure_and_slope(nu, frozen);
            (*p, *k) = (*p + pf, (*k + kf).max(0.0));
        }
    }

    /// Solves A x = b with the case's preconditioner to relative residual `relative` in at
    /// most `max_iter` iterations (an absolute floor of 1e-300 only guards an exactly zero
    /// right-hand side).
    fn linear_solve(
        &self,
        a: &Stencil,
        b: &[f64],
        x: &mut [f64],
        relative: f64,
        max_iter: usize,
    ) -> SolveStats {
        let tol = Tolerance {
            relative,
            absolute: 1e-300,
            max_iter,
        };
        solve(a, b, x, tol, self.numerics.preconditioner)
    }

    /// Recomputes strain rates and closures from the state.
    pub fn update_fields(&mut self) {
        let g = &self.grid;
        let n = g.cells();
        let st = &self.state;
        let plan = &self.cell_plans;
        let mut velocity = vec![[0.0; 3]; n];
        for c in 0..n {
            let p = &plan[c];
            for a in 0..3 {
                velocity[c][a] = 0.5 * (st.vel[a][p.lo_face[a]] + st.vel[a][p.hi_face[a]]);
            }
        }
        let mut strain = vec![[0.0; 9]; n];
        for c in 0..n {
            let p = &plan[c];
            let mut grad = [[0.0; 3]; 3]; // grad[a][b] = ∂v_a/∂x_b
            for a in 0..3 {
                grad[a][a] = (st.vel[a][p.hi_face[a]] - st.vel[a][p.lo_face[a]]) / p.size[a];
                for b in others(a) {
                    // central inside, one-sided at a wall, wrapped across a periodic axis
                    grad[a][b] = match p.difference[b] {
                        Some(d) => (velocity[d.hi][a] - velocity[d.lo][a]) / d.span,
                        None => 0.0,
                    };
                }
            }
            for a in 0..3 {
                for b in 0..3 {
                    strain[c][3 * a + b] = 0.5 * (grad[a][b] + grad[b][a]);
                }
            }
        }
        let m = self.physics.material;
        let mu_max = self.numerics.mu_max;
        let mut f = CellFields {
            pressure: vec![0.0; n],
            frictional_pressure: vec![0.0; n],
            viscosity: vec![0.0; n],
            lambda: vec![0.0; n],
            theta: st.theta.clone(),
            rate: Vec::with_capacity(n),
            kin_viscosity: vec![0.0; n],
            kin_bulk: vec![0.0; n],
            conductivity: vec![0.0; n],
            dissipation: vec![0.0; n],
            g0: vec![0.0; n],
            strain,
            velocity,
        };
        let mut capped = 0;
        for c in 0..n {
            let rate = StrainRate::of_strain_tensor(&f.strain[c]);
            f.rate.push(rate);
            let nu = st.nu[c];
            let th = st.theta[c];
            f.g0[c] = closures::radial_distribution(&m, nu);
            if nu < self.numerics.nu_void {
                continue;
            }
            let cs = cell_stress(&m, &self.physics.friction, nu, th, rate, mu_max);
            if let Some(k) = cs.kinetic {
                f.kin_viscosity[c] = k.shear_viscosity;
                f.kin_bulk[c] = k.bulk_viscosity;
                f.conductivity[c] = k.conductivity;
                f.dissipation[c] = k.dissipation_coeff;
            }
            if cs.capped {
                capped += 1;
            }
            f.pressure[c] = cs.pressure;
            f.frictional_pressure[c] = cs.frictional_pressure;
            f.viscosity[c] = cs.viscosity;
            f.lambda[c] = cs.lambda;
        }
        self.stats.mu_capped_cells = capped;
        let model = &self.physics.friction;
        self.frozen = (0..n)
            .map(|c| model.freeze(f.theta[c], f.rate[c]))
            .collect();
        self.fields = f;
    }

    /// Convective step limit, s: faces whose donor cell is empty carry no mass and do not
    /// limit the step.
    fn convective_dt(&self) -> f64 {
        let g = &self.grid;
        let mut dt = f64::INFINITY;
        for a in 0..3 {
            for (f, &u) in self.state.vel[a].iter().enumerate() {
                if u == 0.0 {
                    continue;
                }
                let ijk = g.face_ijk(a, f);
                let donor = if u > 0.0 {
                    g.face_lo_cell(a, ijk)
                } else {
                    g.face_hi_cell(a, ijk)
                }
                .map(|q| g.cell(q));
                let Some(donor) = donor else { continue };
                if self.state.nu[donor] < self.numerics.nu_void {
                    continue;
                }
                let k = ijk[2].min(g.n[2] - 1);
                let h = if a == 2 { g.dz[k] } else { g.size(a, 0) };
                dt = dt.min(h / u.abs());
            }
        }
        self.numerics.cfl * dt
    }

    /// Advances one accepted step (retrying smaller steps as needed); returns dt taken.
    pub fn step(&mut self) -> Result<f64, SolverError> {
        let mut dt = self
            .numerics
            .dt_max
            .min(self.convective_dt())
            .min(1.25 * self.dt)
            .min(self.dt_ceiling);
        if let Some(frac) = self.numerics.cooling_fraction {
            dt = dt.min(frac * self.cooling_time());
        }
        loop {
            match self.try_step(dt) {
                Ok(new_state) => {
                    self.state = new_state;
                    self.dt = dt;
                    self.dt_ceiling =
                        (self.dt_ceiling * self.numerics.ceiling_relax).min(self.numerics.dt_max);
                    self.stats.steps += 1;
                    self.stats.dt_min_used = self.stats.dt_min_used.min(dt);
                    self.stats.dt_max_used = self.stats.dt_max_used.max(dt);
                    self.stats.max_nu = self
                        .state
                        .nu
                        .iter()
                        .fold(self.stats.max_nu, |a, &b| a.max(b));
                    self.update_fields();
                    return Ok(dt);
                }
                Err((cell, quantity)) => {
                    self.stats.rejected_steps += 1;
                    if self.numerics.rejection_ceiling < 1.0 {
                        self.dt_ceiling = self.numerics.rejection_ceiling * dt;
                    }
                    self.stats.last_rejection = format!(
                        "{quantity} in cell {:?} at dt {dt:.2e}",
                        self.grid.cell_ijk(cell)
                    );
                    dt *= 0.5;
                    if dt < self.numerics.dt_min || quantity.starts_with("NaN") {
                        let ijk = self.grid.cell_ijk(cell);
                        return Err(SolverError::Failed {
                            time: self.state.time,
                            cell: ijk,
                            z: self.grid.centre(2, ijk[2]),
                            quantity,
                            dt,
                        });
                    }
                }
            }
        }
    }

    /// Shortest local Haff cooling time 3ρν/(γ_coeff √Θ), s.
    fn cooling_time(&self) -> f64 {
        let rho = self.physics.material.rho_s;
        (0..self.grid.cells())
            .filter(|&c| self.state.nu[c] > self.numerics.nu_void)
            .map(|c| {
                3.0 * rho * self.state.nu[c]
                    / (self.fields.dissipation[c] * self.state.theta[c].sqrt()).max(1e-300)
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// A step's volume fractions are finite, non-negative and below `numerics.nu_reject`;
    /// else the first offending cell.
    fn check_volume_fraction(&self, nu_new: &[f64]) -> Result<(), (usize, String)> {
        let n = self.grid.cells();
        for c in 0..n {
            let v = nu_new[c];
            if !v.is_finite() {
                return Err((c, "NaN volume fraction".into()));
            }
            if v < -1e-12 {
                return Err((c, format!("negative volume fraction {v:.3e}")));
            }
            if v > self.numerics.nu_reject {
                return Err((
                    c,
                    format!("volume fraction {v:.4} above numerics.nu_reject"),
                ));
            }
        }
        Ok(())
    }

    /// No cell loses more than its content in one step (outflow Courant number ≤ 1).
    fn check_outflow_courant(&self, vel: &[Vec<f64>; 3], dt: f64) -> Result<(), (usize, String)> {
        let g = &self.grid;
        let n = g.cells();
        for c in 0..n {
            let ijk = g.cell_ijk(c);
            let vol = g.volume(ijk);
            let mut out = 0.0;
            for a in 0..3 {
                let area = g.face_area(a, ijk[2]);
                out += (-vel[a][g.face(a, ijk)]).max(0.0) * area;
                out += vel[a][g.face(a, g.cell_hi_face(a, ijk))].max(0.0) * area;
            }
            if out * dt / vol > 1.0 {
                return Err((c, "outflow Courant number above 1".into()));
            }
        }
        Ok(())
    }

    /// The mass that left through the bottom and crossed the plate's orifice in this
    /// step, kg (the same upwind ν^n as the continuity update).
    fn add_boundary_mass_fluxes(&self, st: &mut State, nu_n: &[f64], dt: f64) {
        let g = &self.grid;
        let rho = self.physics.material.rho_s;
        for j in 0..g.n[1] {
            for i in 0..g.n[0] {
                let area = g.dx * g.dy;
                let w0 = st.vel[2][g.face(2, [i, j, 0])];
                if w0 < 0.0 {
                    st.mass_out += rho * dt * nu_n[g.cell([i, j, 0])] * (-w0) * area;
                }
                if let Some(p) = g.plate {
                    let w = st.vel[2][g.face(2, [i, j, p])];
                    let up = if w < 0.0 {
                        nu_n[g.cell([i, j, p])]
                    } else {
                        nu_n[g.cell([i, j, p - 1])]
                    };
                    st.mass_through_orifice -= rho * dt * up * w * area;
                }
            }
        }
    }

    /// One step of size dt from the current state; Err((cell, quantity)) rejects it.
    fn try_step(&mut self, dt: f64) -> Result<State, (usize, String)> {
        let g = self.grid.clone();
        let n = g.cells();
        let nu_n = self.state.nu.clone();
        // the pressure the current velocities correspond to
        let mut p_used: Vec<f64> = (0..n)
            .map(|c| self.pressure_and_slope(c, nu_n[c]).0)
            .collect();
        let mut vel = self.state.vel.clone();
        let mut nu_new = nu_n.clone();
        let mut nu_prev_outer: Option<Vec<f64>> = None;
        let cflux = (self.physics.convection == Convection::MfixConservative)
            .then(|| self.mass_fluxes(&nu_n));
        let msys = [0, 1, 2].map(|a| self.assemble_momentum(a, dt, &nu_n, cflux.as_ref()));
        let ap = [0, 1, 2].map(|a| msys[a].ap.clone());
        // the faces the pressure correction moves, fixed for the step (a_P is)
        let corr: Vec<CorrectionFace> = self
            .correction_faces(&ap)
            .map(|(ff, l, r)| CorrectionFace {
                axis: ff.axis,
                face: ff.face,
                l,
                r,
                area: ff.area,
                area_over_ap: ff.area / ap[ff.axis][ff.face],
            })
            .collect();
        // the correction faces of each axis (corr is in flux_faces' axis-major order)
        assert!(
            corr.is_sorted_by_key(|cf| cf.axis),
            "correction faces out of axis order"
        );
        let corr_by_axis: [std::ops::Range<usize>; 3] = [0, 1, 2].map(|a| {
            corr.partition_point(|cf| cf.axis < a)..corr.partition_point(|cf| cf.axis <= a)
        });
        // solved outflow faces (`Outflow::MfixPressure`): moved by the bottom cell's
        // correction alone, the ghost cell's being 0
        let outflow_corr = self.outflow_correction_faces(&ap, &nu_n);
        let outflow_fixed = &msys[2].fixed;
        let surface = self.surface_plan(&nu_n);
        let sys = Stencil::banded(n, &g.cell_strides());
        let slots: Option<Vec<(usize, usize)>> = if self.own_band_slots {
            corr.iter().map(|cf| sys.band_slot(cf.l, cf.r)).collect()
        } else {
            None
        };
        let mut newton = NewtonScratch {
            sys,
            slots,
            rhs: vec![0.0; n],
            correction: vec![0.0; n],
            // the upwind ν^n A²/a_P of each correction face for either sign of its velocity
            upwind_coupling: corr
                .iter()
                .map(|cf| {
                    [
                        nu_n[cf.l] * cf.area * cf.area_over_ap,
                        nu_n[cf.r] * cf.area * cf.area_over_ap,
                    ]
                })
                .collect(),
            p_at: vec![0.0; n],
            tangent: vec![0.0; n],
        };
        let mut surface_values = Vec::with_capacity(surface.len());
        let mut converged = false;
        let mut last_change = f64::INFINITY;
        let mut previous_change = f64::INFINITY;
        let mut inner_ok = false;
        let nm = self.numerics;
        for outer in 0..nm.max_outer + nm.outer_retry {
            // retries only for a step that would otherwise be rejected, only while its
            // Newton iterations converge and its outer iterations contract (CSS's often
            // do not: `reference/speed-history/continuum.md`)
            let worth_retrying =
                inner_ok && last_change >= nm.outer_accept && last_change < previous_change;
            if outer >= nm.max_outer && !worth_retrying {
                break;
            }
            self.stats.outer_iterations += 1;
            if outer >= nm.max_outer {
                self.stats.outer_retries += 1;
            }
            let momentum_tol = match nm.first_outer_momentum_tol {
                Some(tol) if outer == 0 => tol,
                _ => nm.momentum_tol,
            };
            // `CrossTerms::OuterIterate`: the cross terms from this outer iteration's
            // starting velocities, all three before any component is solved
            let mut cross_rhs = [0, 1, 2].map(|a| {
                let m = &msys[a];
                (!m.cross.is_empty()).then(|| {
                    let mut r = m.rhs.clone();
                    for ct in &m.cross {
                        ct.add_to(&vel, &m.fixed, &mut r);
                    }
                    r
                })
            });
            for a in 0..3 {
                let (u, iterations) = self.solve_momentum(
                    &msys[a],
                    cross_rhs[a].take().unwrap_or_else(|| msys[a].rhs.clone()),
                    a,
                    (&nu_n, &p_used, &vel),
                    momentum_tol,
                );
                vel[a] = u;
                self.stats.linear_iterations += iterations as u64;
                self.stats.momentum_linear_iterations += iterations as u64;
            }
            Self::extrapolate_surface(&surface, &mut vel, &mut surface_values);
            self.apply_outflow(&mut vel, outflow_fixed);
            // Newton iterations on the stiff P(ν) with the momentum coefficients fixed
            inner_ok = false;
            let mut nu_cur = self.advect_nu(&nu_n, &vel, dt);
            for _ in 0..self.numerics.max_inner {
                if newton.slots.is_none() {
                    newton.sys.clear_off_diagonal();
                }
                self.pressures_and_slopes(&nu_cur, &mut newton.p_at, &mut newton.tangent);
                for c in 0..n {
                    let v = self.cell_volume[c];
                    let (p, tangent) = (newton.p_at[c], newton.tangent[c]);
                    let k = self.numerics.newton_slope.slope(tangent, p, p_used[c]);
                    let d = v / (dt * k.max(1e-6));
                    newton.sys.diag[c] = d;
                    newton.rhs[c] = d * (p - p_used[c]);
                }
                for (u_axis, range) in vel.iter().zip(&corr_by_axis) {
                    for i in range.clone() {
                        let cf = &corr[i];
                        let [c_lo, c_hi] = newton.upwind_coupling[i];
                        let c = if u_axis[cf.face] >= 0.0 { c_lo } else { c_hi };
                        match &newton.slots {
                            Some(slots) => newton.sys.set_band_coupling(slots[i], cf.l, cf.r, c),
                            None if c > 0.0 => newton.sys.couple(cf.l, cf.r, c),
                            None => {}
                        }
                    }
                }
                for oc in &outflow_corr {
                    if vel[2][oc.face] < 0.0 {
                        newton.sys.diag[oc.cell] += oc.coupling;
                    }
                }
                let pc = &mut newton.correction;
                pc.fill(0.0);
                // relative tolerance `pressure_tol` (1e-3, an inexact Newton step): the
                // Newton loop and the outer iterations converge ν anyway
                let s = self.linear_solve(&newton.sys, &newton.rhs, pc, nm.pressure_tol, 2000);
                self.stats.linear_iterations += s.iterations as u64;
                self.stats.pressure_linear_iterations += s.iterations as u64;
                self.stats.newton_iterations += 1;
                for (u_axis, range) in vel.iter_mut().zip(&corr_by_axis) {
                    for cf in &corr[range.clone()] {
                        u_axis[cf.face] += cf.area_over_ap * (pc[cf.l] - pc[cf.r]);
                    }
                }
                for oc in &outflow_corr {
                    vel[2][oc.face] -= oc.area_over_ap * pc[oc.cell];
                }
                for c in 0..n {
                    p_used[c] += pc[c];
                }
                Self::extrapolate_surface(&surface, &mut vel, &mut surface_values);
                self.apply_outflow(&mut vel, outflow_fixed);
                self.advect_nu_into(&nu_n, &vel, dt, &mut nu_new);
                let change = (0..n)
                    .map(|c| (nu_new[c] - nu_cur[c]).abs())
                    .fold(0.0, f64::max);
                if change < self.numerics.inner_tol {
                    inner_ok = true;
                    break;
                }
                nu_cur.clone_from(&nu_new);
            }
            if inner_ok && let Some(prev) = &nu_prev_outer {
                let change = (0..n)
                    .map(|c| (nu_new[c] - prev[c]).abs())
                    .fold(0.0, f64::max);
                previous_change = last_change;
                last_change = change;
                if change < self.numerics.outer_tol {
                    converged = true;
                    break;
                }
            }
            nu_prev_outer = Some(nu_new.clone());
        }
        self.check_volume_fraction(&nu_new)?;
        if !converged && inner_ok && last_change < self.numerics.outer_accept {
            // mass and pressure are consistent (inner Newton converged); the momentum
            // coupling is within outer_accept: accepted and counted
            self.stats.outer_unconverged_steps += 1;
            converged = true;
        }
        if !converged {
            let c = (0..n)
                .max_by(|&a, &b| nu_new[a].total_cmp(&nu_new[b]))
                .unwrap_or(0);
            return Err((c, "outer iterations did not converge".into()));
        }
        // outflow CFL check on the accepted velocities (upwind positivity)
        self.check_outflow_courant(&vel, dt)?;
        let mut st = State {
            time: self.state.time + dt,
            nu: nu_new,
            theta: self.state.theta.clone(),
            vel,
            mass_through_orifice: self.state.mass_through_orifice,
            mass_out: self.state.mass_out,
        };
        self.add_boundary_mass_fluxes(&mut st, &nu_n, dt);
        self.granular_temperature(&mut st, dt)
            .map_err(|c| (c, "NaN granular temperature".to_string()))?;
        Ok(st)
    }

    /// Interior faces whose velocity the pressure correction moves (a_P > 0), with the
    /// cells on either side.
    fn correction_faces<'a>(
        &'a self,
        ap: &'a [Vec<f64>; 3],
    ) -> impl Iterator<Item = (&'a FluxFace, usize, usize)> + 'a {
        self.flux_faces
            .iter()
            .filter_map(move |ff| match (ff.lo, ff.hi) {
                (Some(l), Some(r)) if ff.interior && ap[ff.axis][ff.face] > 0.0 => Some((ff, l, r)),
                _ => None,
            })
    }

    /// A face with an empty cell on one side (the free surface, the front of the jet) takes
    /// the velocity of the next face inside the occupied cell (zero gradient): material can
    /// move into empty cells, and no spurious shear appears at the surface. An occupied
    /// cell with empty cells on both sides along the axis (a lone cell: one cell thick)
    /// has two such faces that would each take the other's value; both take their mean, so
    /// the rule does not depend on which face is visited first (the in-place sweep before
    /// 2026-12-17 did; it was not what broke the silo's mirror symmetry, which was the
    /// convection sign, and changing it left `tfm-silo-quick` byte-identical). Both sides
    /// empty: 0. Otherwise None (an unknown of the momentum equation). Reads `vel` only:
    /// callers apply the values after computing all of them.
    fn surface_value(
        &self,
        a: usize,
        ijk: [usize; 3],
        nu: &[f64],
        vel: &[Vec<f64>; 3],
    ) -> Option<f64> {
        let rule = self.surface_rule(a, ijk, nu)?;
        Some(rule.value(&vel[a], self.grid.face(a, ijk)))
    }

    /// The rule of [`Self::surface_value`] at one face for a given ν: which velocities it
    /// reads. It depends on ν only, so a step lists it once ([`Self::surface_plan`]).
    fn surface_rule(&self, a: usize, ijk: [usize; 3], nu: &[f64]) -> Option<SurfaceRule> {
        let g = &self.grid;
        let void = self.numerics.nu_void;
        let (l, r) = (g.face_lo_cell(a, ijk)?, ijk);
        let (el, er) = (nu[g.cell(l)] < void, nu[g.cell(r)] < void);
        // the next face inside the occupied cell (0 at a wall or outflow face); the mean of
        // the two where the cell beyond it is empty too (a lone cell)
        let inner = |side: i32| {
            g.face_neighbour(a, ijk, a, side)
                .filter(|&q| g.face_kind(a, q) == FaceKind::Interior)
                .map_or(SurfaceRule::Zero, |q| {
                    let beyond = if side > 0 {
                        g.face_hi_cell(a, q)
                    } else {
                        g.face_lo_cell(a, q)
                    };
                    match beyond {
                        Some(c) if nu[g.cell(c)] < void => SurfaceRule::MeanWithOwn(g.face(a, q)),
                        _ => SurfaceRule::Take(g.face(a, q)),
                    }
                })
        };
        match (el, er) {
            (false, false) => None,
            (true, true) => Some(SurfaceRule::Zero),
            (true, false) => Some(inner(1)),
            (false, true) => Some(inner(-1)),
        }
    }

    /// The interior faces with an empty cell on either side at ν (the step's ν^n) and
    /// their [`SurfaceRule`]s: listed once per step instead of testing every face at each
    /// of the step's re-extrapolations (7 % of the samples on the paper S&S silo).
    fn surface_plan(&self, nu: &[f64]) -> Vec<SurfaceFace> {
        let void = self.numerics.nu_void;
        self.flux_faces
            .iter()
            .filter(|ff| ff.interior)
            .filter_map(|ff| {
                let (l, r) = (ff.lo?, ff.hi?);
                if nu[l] >= void && nu[r] >= void {
                    return None; // both occupied: an unknown
                }
                let rule = self.surface_rule(ff.axis, ff.ijk, nu)?;
                Some(SurfaceFace {
                    axis: ff.axis,
                    face: ff.face,
                    rule,
                })
            })
            .collect()
    }

    /// Re-applies [`Self::surface_value`] on the faces of `plan` after a correction: every
    /// value from the velocities before the sweep, then all applied (order-independent).
    fn extrapolate_surface(plan: &[SurfaceFace], vel: &mut [Vec<f64>; 3], values: &mut Vec<f64>) {
        values.clear();
        values.extend(plan.iter().map(|s| s.rule.value(&vel[s.axis], s.face)));
        for (s, &v) in plan.iter().zip(values.iter()) {
            vel[s.axis][s.face] = v;
        }
    }

    /// w on the outflow faces that are not solved (`fixed`, by w face: all of them with
    /// [`Outflow::ZeroGradient`], those under an empty cell with
    /// [`Outflow::MfixPressure`]): zero gradient, outflow only.
    fn apply_outflow(&self, vel: &mut [Vec<f64>; 3], fixed: &[bool]) {
        let g = &self.grid;
        if g.bottom != FaceKind::Outflow {
            return;
        }
        for j in 0..g.n[1] {
            for i in 0..g.n[0] {
                let f0 = g.face(2, [i, j, 0]);
                if fixed[f0] {
                    let w1 = vel[2][g.face(2, [i, j, 1])];
                    vel[2][f0] = w1.min(0.0);
                }
            }
        }
    }

    /// The solved outflow faces of [`Outflow::MfixPressure`] (a_P > 0), with what the
    /// pressure correction needs: the ghost cell's correction is 0, so the face moves by
    /// (A / a_P)(0 − p'_cell) and the cell's Newton row gains ν A² / a_P on its diagonal
    /// while the solids leave (MFIX 21.3 `model/conv_source_epp.f` lines 236-250).
    fn outflow_correction_faces(&self, ap: &[Vec<f64>; 3], nu_n: &[f64]) -> Vec<OutflowCorrection> {
        if self.physics.outflow != Outflow::MfixPressure {
            return Vec::new();
        }
        self.flux_faces
            .iter()
            .filter(|ff| ff.axis == 2 && !ff.interior && ff.lo.is_none())
            .filter_map(|ff| {
                let cell = ff.hi?;
                let a_p = ap[2][ff.face];
                (a_p > 0.0).then(|| OutflowCorrection {
                    face: ff.face,
                    cell,
                    area_over_ap: ff.area / a_p,
                    coupling: nu_n[cell] * ff.area * ff.area / a_p,
                })
            })
            .collect()
    }

    /// ν^{n+1} = ν^n − dt/V Σ ν_up u·n A (eq 4, upwind ν^n): conservative by construction.
    fn advect_nu(&self, nu_n: &[f64], vel: &[Vec<f64>; 3], dt: f64) -> Vec<f64> {
        let mut nu = Vec::with_capacity(nu_n.len());
        self.advect_nu_into(nu_n, vel, dt, &mut nu);
        nu
    }

    /// [`Self::advect_nu`] into `nu` (its allocation reused).
    fn advect_nu_into(&self, nu_n: &[f64], vel: &[Vec<f64>; 3], dt: f64, nu: &mut Vec<f64>) {
        nu.clear();
        nu.extend_from_slice(nu_n);
        // axis by axis, each in face order: the flux_faces order, so every cell receives
        // its contributions in the same order (the same bits)
        for (u_axis, faces) in vel.iter().zip(&self.advect_faces) {
            for ff in faces {
                let u = u_axis[ff.face as usize];
                if u == 0.0 {
                    continue;
                }
                let up = if u > 0.0 { ff.lo } else { ff.hi };
                if up == NO_CELL {
                    continue;
                }
                let flux = nu_n[up as usize] * u * ff.area * dt; // m³ of solid toward +axis
                if ff.lo != NO_CELL {
                    nu[ff.lo as usize] -= flux * ff.inv_vol_lo;
                }
                if ff.hi != NO_CELL {
                    nu[ff.hi as usize] += flux * ff.inv_vol_hi;
                }
            }
        }
    }

    /// Wall shear coefficient c such that the wall force is −c A u_P (Johnson-Jackson
    /// collisional slip plus linearised Coulomb friction, through the half cell `h2`).
    fn wall_coefficient(&self, cells: &[usize], u_p: f64, h2: f64) -> f64 {
        let m = &self.physics.material;
        let jj = &self.physics.walls;
        let k = cells.len() as f64;
        let avg = |v: &Vec<f64>| cells.iter().map(|&c| v[c]).sum::<f64>() / k;
        let nu = cells.iter().map(|&c| self.state.nu[c]).sum::<f64>() / k;
        let th = avg(&self.state.theta);
        let g0 = avg(&self.fields.g0);
        let pf = avg(&self.fields.frictional_pressure);
        let mu = avg(&self.fields.viscosity);
        let c_slip = jj.slip_coefficient(m.rho_s, nu, g0, th)
            + pf * jj.delta.tan() / u_p.abs().max(self.numerics.slip_floor);
        if mu <= 0.0 {
            return 0.0;
        }
        c_slip * mu / (mu + c_slip * h2)
    }

    /// The mass flux through every face of each component at the step's start, kg/s: ρ ν
    /// of the upwind cell × u × the face's area over the faces that carry mass
    /// (`flux_faces`; 0 elsewhere); what [`Convection::MfixConservative`] interpolates to
    /// the momentum control volumes. Once per step, for the three components' systems.
    fn mass_fluxes(&self, nu_n: &[f64]) -> [Vec<f64>; 3] {
        let rho = self.physics.material.rho_s;
        let old = &self.state.vel;
        let mut flux = [0, 1, 2].map(|b| vec![0.0; self.grid.faces(b)]);
        for ff in &self.flux_faces {
            let u = old[ff.axis][ff.face];
            let donor = if u > 0.0 { ff.lo } else { ff.hi };
            if let Some(c) = donor {
                flux[ff.axis][ff.face] = rho * nu_n[c] * u * ff.area;
            }
        }
        flux
    }

    /// [`Convection::MfixConservative`] at face f of component a: the six faces' entering
    /// mass fluxes times (u_f − u_upstream), N (the force the rhs loses).
    fn conservative_convection(
        &self,
        a: usize,
        f: usize,
        face: &InteriorFace,
        flux: &[Vec<f64>; 3],
    ) -> f64 {
        let u = &self.state.vel[a];
        (0..3)
            .map(|b| {
                let (flux_lo, flux_hi) = if b == a {
                    // the control volume's faces along a are the centres of cells l and r
                    let lo =
                        face.upwind[a][0].map_or(0.0, |q| 0.5 * (flux[a][q.face] + flux[a][f]));
                    let hi =
                        face.upwind[a][1].map_or(0.0, |q| 0.5 * (flux[a][f] + flux[a][q.face]));
                    (lo, hi)
                } else {
                    // along b: half of each cell's b-face on either side
                    let [lo_l, hi_l, lo_r, hi_r] = face.average[b];
                    (
                        0.5 * (flux[b][lo_l] + flux[b][lo_r]),
                        0.5 * (flux[b][hi_l] + flux[b][hi_r]),
                    )
                };
                let nb = |k: usize| face.upwind[b][k].map(|q| u[q.face]);
                entering_flux_force(flux_lo, flux_hi, u[f], nb(0), nb(1))
            })
            .sum()
    }

    /// (U·∇) u_a at face `f` of component `a`, explicit first-order upwind on the old
    /// velocities; the other components are averaged from the four faces around.
    fn upwind_convection(&self, a: usize, f: usize, face: &InteriorFace) -> f64 {
        let old = &self.state.vel;
        let mut conv = 0.0;
        for b in 0..3 {
            let ub = if b == a {
                old[a][f]
            } else {
                let [lo_l, hi_l, lo_r, hi_r] = face.average[b];
                0.25 * (old[b][lo_l] + old[b][hi_l] + old[b][lo_r] + old[b][hi_r])
            };
            if ub == 0.0 {
                continue;
            }
            // the upwind face lies against the flow: the one below for u_b > 0
            if let Some(q) = face.upwind[b][if ub > 0.0 { 0 } else { 1 }] {
                // u_b ∂u_a/∂x_b upwind: |u_b| (u_f − u_up) / dist for either sign of u_b.
                // Until 2026-12-17 this was multiplied by sign(u_b), which reversed the term
                // wherever u_b < 0 (the silo's downward flow, the left half's inward flow):
                // the step was not mirror-equivariant and a round-off asymmetry grew ×4 per
                // step (README: "The convection fix of 2026-12-17"; tests/tfm.rs
                // `a_silo_step_is_mirror_equivariant`).
                conv += ub.abs() * (old[a][f] - old[a][q.face]) / q.dist;
            }
        }
        conv
    }

    /// Normal viscous couplings of component `a` through cell centres: 2 μ_c A / Δ_c.
    fn add_normal_viscous_couplings(
        &self,
        a: usize,
        sys: &mut Stencil,
        links: &mut Vec<(usize, usize, f64)>,
        fixed: &[bool],
    ) {
        let fl = &self.fields;
        for nc in &self.momentum_plans[a].normal {
            let coef = 2.0 * fl.viscosity[nc.cell] * nc.area / nc.size;
            couple_or_link(sys, links, fixed, nc.f0, nc.f1, coef);
        }
    }

    /// Tangential viscous couplings of component `a` through interior edges, μ_e A_e / dist,
    /// with the explicit cross terms μ_e ∂u_b/∂x_a.
    fn add_edge_viscous_couplings(
        &self,
        a: usize,
        sys: &mut Stencil,
        links: &mut Vec<(usize, usize, f64)>,
        fixed: &[bool],
        rhs: &mut [f64],
        cross: &mut Vec<CrossTerm>,
    ) {
        let fl = &self.fields;
        let old = &self.state.vel;
        let per_outer = self.numerics.cross_terms == CrossTerms::OuterIterate;
        let g = &self.grid;
        let harmonic = self.physics.edge_viscosity == EdgeViscosity::MfixHarmonic;
        for e in &self.momentum_plans[a].edges {
            let mu = e.cells.map(|c| fl.viscosity[c]);
            let mu_e = if harmonic {
                let h = |c: usize, axis: usize| g.size(axis, g.cell_ijk(c)[axis]);
                let [l, r, ..] = e.cells;
                mfix_edge_viscosity(mu, e.cells.map(|c| h(c, e.b)), [h(l, a), h(r, a)])
            } else {
                mu.iter().sum::<f64>() / 4.0
            };
            couple_or_link(sys, links, fixed, e.f, e.gf, mu_e * e.edge_area / e.dist);
            // cross term μ_e ∂u_b/∂x_a at the edge
            if per_outer {
                cross.push(CrossTerm {
                    f: e.f,
                    gf: e.gf,
                    c: mu_e / e.ha * e.edge_area,
                    b: e.b,
                    hi: e.cross_r,
                    lo: e.cross_l,
                });
                continue;
            }
            let (ub_r, ub_l) = (old[e.b][e.cross_r], old[e.b][e.cross_l]);
            let tau = mu_e * (ub_r - ub_l) / e.ha * e.edge_area;
            if !fixed[e.f] {
                rhs[e.f] += tau;
            }
            if !fixed[e.gf] {
                rhs[e.gf] -= tau;
            }
        }
    }

    /// The momentum system of component `a` for this step: everything but the pressure
    /// and the values of fixed faces, which change between outer iterations (the matrix,
    /// the explicit terms and the wall coefficients use the old velocity and are fixed;
    /// with [`CrossTerms::OuterIterate`] the cross terms are listed for each outer
    /// iteration to evaluate instead).
    /// `cflux`: the step's [`Self::mass_fluxes`] with [`Convection::MfixConservative`].
    fn assemble_momentum(
        &self,
        a: usize,
        dt: f64,
        nu_n: &[f64],
        cflux: Option<&[Vec<f64>; 3]>,
    ) -> MomentumSystem {
        let g = &self.grid;
        let nf = g.faces(a);
        let rho = self.physics.material.rho_s;
        let fl = &self.fields;
        let u_old = &self.state.vel[a];
        // explicit terms (convection, cross terms, wall slip speed) use the old velocity
        let old = &self.state.vel;
        let mut sys = Stencil::banded(nf, &g.face_strides(a));
        let mut rhs = vec![0.0; nf];
        let mut fixed = vec![false; nf];
        let mut links = Vec::new();
        let mut lr = vec![(0, 0); nf];
        let mut p_area = vec![0.0; nf];
        // SIMPLEC: the correction uses a_P − Σ a_nb = inertia + wall friction
        let mut ap_c = vec![0.0; nf];
        let void = self.numerics.nu_void;
        let plan = &self.momentum_plans[a];
        for f in 0..nf {
            fixed[f] = plan.interior[f].is_none_or(|q| nu_n[q.l] < void || nu_n[q.r] < void);
        }
        for f in 0..nf {
            if fixed[f] {
                sys.diag[f] = 1.0;
                continue;
            }
            let face = plan.interior[f]
                .as_ref()
                .expect("an unknown face is interior");
            let (l, r) = (face.l, face.r);
            lr[f] = (l, r);
            let ha = face.ha;
            let area = face.ext[0] * face.ext[1];
            p_area[f] = area;
            let vol = ha * area;
            let nu_f = 0.5 * (nu_n[l] + nu_n[r]);
            let inertia = rho * nu_f.max(self.numerics.nu_void) * vol / dt;
            sys.diag[f] += inertia;
            ap_c[f] += inertia;
            rhs[f] += inertia * u_old[f];
            rhs[f] += rho * nu_f * vol * self.physics.gravity[a];
            // ∂(λ ∇·v)/∂x_a, explicit (−∂P/∂x_a is added per outer iteration)
            let trd = |c: usize| {
                let d = &fl.strain[c];
                d[0] + d[4] + d[8]
            };
            rhs[f] += (fl.lambda[r] * trd(r) - fl.lambda[l] * trd(l)) * area;
            match self.physics.pressure_force {
                PressureForce::OpenfoamAlphaGradient
                    if !self.physics.friction.is_whole_stress() =>
                {
                    rhs[f] += self.theta_gradient_force_coefficient(l, r, nu_n)
                        * (fl.theta[r] - fl.theta[l])
                        * area;
                }
                PressureForce::OpenfoamFaceSlope => {
                    rhs[f] += self.face_slope_defect(l, r, nu_n) * area;
                }
                _ => {}
            }
            // convection, explicit first-order upwind: −ρ ν_f V (U·∇) u
            if let Some(flux) = cflux {
                rhs[f] -= self.conservative_convection(a, f, face, flux);
            } else {
                let conv = self.upwind_convection(a, f, face);
                rhs[f] -= rho * nu_f * vol * conv;
            }
            // wall edges, in the plan's order (b1, −), (b1, +), (b2, −), (b2, +)
            for (k, (bi, side)) in [(0, -1), (0, 1), (1, -1), (1, 1)].into_iter().enumerate() {
                if !face.friction_wall[k] {
                    continue;
                }
                let edge_area = ha * face.ext[1 - bi];
                let h2 = 0.5 * face.ext[bi];
                if let Some(mw) = self.physics.moving_walls {
                    // no slip: μ (u − U_wall) / h2 through the half cell
                    let cw = 0.5 * (fl.viscosity[l] + fl.viscosity[r]) / h2;
                    sys.diag[f] += cw * edge_area;
                    ap_c[f] += cw * edge_area;
                    rhs[f] += cw * edge_area * mw.velocity(a, others(a)[bi], side);
                } else {
                    let cw = self.wall_coefficient(&[l, r], old[a][f], h2);
                    sys.diag[f] += cw * edge_area;
                    ap_c[f] += cw * edge_area;
                }
            }
        }
        self.add_normal_viscous_couplings(a, &mut sys, &mut links, &fixed);
        let mut cross = Vec::new();
        self.add_edge_viscous_couplings(a, &mut sys, &mut links, &fixed, &mut rhs, &mut cross);
        let ap = (0..nf)
            .map(|f| {
                if fixed[f] {
                    0.0
                } else if self.numerics.simplec {
                    ap_c[f]
                } else {
                    sys.diag[f]
                }
            })
            .collect();
        MomentumSystem {
            sys,
            rhs,
            fixed,
            links,
            lr,
            p_area,
            ap,
            cross,
        }
    }

    /// The coefficient C_f of P_s = C(ν) Θ + P_f at the face between cells `l` and `r`,
    /// C = ρ ν (1 + 4 η ν g0) at the face's mean ν, kg/m³ (the Θ-gradient force that
    /// OpenFOAM's pPrime form leaves out is C_f ∇Θ: [`PressureForce`]).
    fn theta_gradient_force_coefficient(&self, l: usize, r: usize, nu_n: &[f64]) -> f64 {
        let m = &self.physics.material;
        let nu_f = 0.5 * (nu_n[l] + nu_n[r]);
        closures::kinetic_pressure(m, nu_f, 1.0)
    }

    /// OpenFOAM's face force less the native one per unit area, Pa, between cells `l` and
    /// `r` at ν^n ([`PressureForce::OpenfoamFaceSlope`]): −P'_f (ν_r − ν_l) − (P_l − P_r),
    /// P'_f = ½ (∂P_s/∂ν|_l + ∂P_s/∂ν|_r) at each cell's Θ and frozen strain rate.
    fn face_slope_defect(&self, l: usize, r: usize, nu_n: &[f64]) -> f64 {
        let (p_l, k_l) = self.pressure_and_slope(l, nu_n[l]);
        let (p_r, k_r) = self.pressure_and_slope(r, nu_n[r]);
        (p_r - p_l) - 0.5 * (k_l + k_r) * (nu_n[r] - nu_n[l])
    }

    /// Solves the momentum system of component `a` with the pressure `p_used` and the
    /// fixed faces' current values, from `rhs`: the system's right-hand side without the
    /// pressure (with this outer iteration's cross terms under
    /// [`CrossTerms::OuterIterate`]); returns the velocities and the CG iterations.
    fn solve_momentum(
        &self,
        m: &MomentumSystem,
        mut rhs: Vec<f64>,
        a: usize,
        (nu_n, p_used, vel): (&[f64], &[f64], &[Vec<f64>; 3]),
        tol: f64,
    ) -> (Vec<f64>, usize) {
        let plan = &self.momentum_plans[a];
        let nf = m.fixed.len();
        let mut u = vel[a].clone();
        for f in 0..nf {
            if m.fixed[f] {
                let ijk = plan.ijk[f];
                let v = match plan.kind[f] {
                    FaceKind::Outflow => vel[a][f],
                    FaceKind::Interior => self.surface_value(a, ijk, nu_n, vel).unwrap_or(0.0),
                    _ => 0.0,
                };
                u[f] = v;
                rhs[f] = v;
            } else {
                let (l, r) = m.lr[f];
                rhs[f] += (p_used[l] - p_used[r]) * m.p_area[f];
            }
        }
        for &(row, ff, c) in &m.links {
            rhs[row] += c * u[ff];
        }
        // relative tolerance `tol`: `momentum_tol` (1e-7; 1e-10 until 2026-12-16) or, in a
        // step's first outer iteration, `first_outer_momentum_tol`; unlike the pressure
        // correction's, a looser `momentum_tol` moves the rate (`Numerics::pressure_tol`)
        let s = self.linear_solve(&m.sys, &rhs, &mut u, tol, 4000);
        (u, s.iterations)
    }

    /// Granular temperature of the new state; Err(cell) on a NaN.
    fn granular_temperature(&mut self, st: &mut State, dt: f64) -> Result<(), usize> {
        let g = &self.grid;
        let n = g.cells();
        let m = self.physics.material;
        let th_min = self.numerics.theta_min;
        let fl = &self.fields;
        match self.physics.theta_model {
            ThetaModel::None => return Ok(()),
            ThetaModel::Algebraic => {
                for c in 0..n {
                    let d = &fl.strain[c];
                    let tr = d[0] + d[4] + d[8];
                    let dd: f64 = d.iter().map(|x| x * x).sum();
                    st.theta[c] = algebraic_temperature(&m, st.nu[c], tr, dd).max(th_min);
                }
            }
            ThetaModel::Pde => {
                let rho = m.rho_s;
                let eta = m.eta();
                let mut sys = Stencil::banded(n, &g.cell_strides());
                let mut rhs = vec![0.0; n];
                let th_n = &self.state.theta;
                // cells whose Θ is fixed by MFIX's Schaeffer rule (none by default)
                let onset = match self.physics.frictional_theta {
                    FrictionalTheta::Solved => None,
                    FrictionalTheta::MfixSchaefferZero => self.physics.friction.sharp_onset(),
                };
                let pinned = |c: usize| onset.is_some_and(|o| st.nu[c] > o);
                for c in 0..n {
                    let ijk = g.cell_ijk(c);
                    let vol = g.volume(ijk);
                    let nu = st.nu[c];
                    if nu < self.numerics.nu_void {
                        sys.diag[c] = 1.0;
                        rhs[c] = th_n[c];
                        continue;
                    }
                    if pinned(c) {
                        sys.diag[c] = 1.0;
                        rhs[c] = MFIX_SMALL_THETA;
                        continue;
                    }
                    let cap = 1.5 * rho * nu * vol / dt;
                    sys.diag[c] += cap;
                    rhs[c] += cap * th_n[c];
                    // convection, explicit upwind (non-conservative form)
                    let v = fl.velocity[c];
                    let mut adv = 0.0;
                    for b in 0..3 {
                        if v[b] == 0.0 {
                            continue;
                        }
                        let q = g.cell_neighbour(ijk, b, if v[b] > 0.0 { -1 } else { 1 });
                        if let Some(q) = q {
                            let dist = if v[b] > 0.0 {
                                g.centre_span(b, q[b], ijk[b])
                            } else {
                                g.centre_span(b, ijk[b], q[b])
                            };
                            adv += v[b].abs() * (th_n[c] - th_n[g.cell(q)]) / dist;
                        }
                    }
                    rhs[c] -= 1.5 * rho * nu * vol * adv;
                    // production τ_k:∇v = −P_s ∇·v + η μ_b (∇·v)² + 2 μ_s S:S
                    let d = &fl.strain[c];
                    let tr = d[0] + d[4] + d[8];
                    let dd: f64 = d.iter().map(|x| x * x).sum();
                    let ss = (dd - tr * tr / 3.0).max(0.0);
                    let ps_over_theta = rho * nu * (1.0 + 4.0 * eta * nu * fl.g0[c]);
                    if tr < 0.0 {
                        rhs[c] += vol * (-ps_over_theta * th_n[c] * tr);
                    } else {
                        sys.diag[c] += vol * ps_over_theta * tr;
                    }
                    rhs[c] +=
                        vol * (eta * fl.kin_bulk[c] * tr * tr + 2.0 * fl.kin_viscosity[c] * ss);
                    // dissipation, linearised implicitly
                    sys.diag[c] += vol * fl.dissipation[c] * th_n[c].max(0.0).sqrt();
                    // Johnson-Jackson wall flux (eq 11) on wall faces of this cell
                    for b in 0..3 {
                        for side in [0usize, 1] {
                            let fijk = if side == 0 {
                                ijk
                            } else {
                                g.cell_hi_face(b, ijk)
                            };
                            if g.face_kind(b, fijk) != FaceKind::Wall
                                || self.physics.moving_walls.is_some()
                            {
                                continue; // moving walls are adiabatic
                            }
                            if self.physics.plate == PlateWall::Frictionless
                                && b == 2
                                && g.plate == Some(fijk[2])
                            {
                                continue; // the frictionless plate is adiabatic
                            }
                            let area = g.face_area(b, ijk[2]);
                            let slip2: f64 = (0..3).filter(|&t| t != b).map(|t| v[t] * v[t]).sum();
                            let jj = &self.physics.walls;
                            let cs = jj.slip_coefficient(rho, nu, fl.g0[c], th_n[c]);
                            rhs[c] += area * cs * slip2;
                            let dw = jj.wall_dissipation_coeff(rho, nu, fl.g0[c]);
                            sys.diag[c] += area * dw * th_n[c].max(0.0).sqrt();
                        }
                    }
                }
                // conduction between neighbouring occupied cells
                let active: Vec<bool> = (0..n)
                    .map(|c| st.nu[c] >= self.numerics.nu_void && !pinned(c))
                    .collect();
                add_cell_diffusion(g, &fl.conductivity, &active, &mut sys);
                let mut th = th_n.clone();
                let s = self.linear_solve(&sys, &rhs, &mut th, self.numerics.theta_tol, 4000);
                self.stats.linear_iterations += s.iterations as u64;
                self.stats.theta_linear_iterations += s.iterations as u64;
                let mut floored = 0;
                for c in 0..n {
                    if pinned(c) {
                        th[c] = MFIX_SMALL_THETA; // exactly, not to the solver's tolerance
                    }
                    if !th[c].is_finite() {
                        return Err(c);
                    }
                    if th[c] < th_min {
                        th[c] = th_min;
                        floored += 1;
                    }
                }
                self.stats.theta_floored_cells = floored;
                st.theta = th;
            }
        }
        Ok(())
    }
}

/// The stress coefficients of a cell (τ = (−P + λ ∇·v) I + 2 μ D, paper eqs 4-9): kinetic
/// theory (unless the model is the whole stress) plus the frictional model, at ν, Θ (m²/s²)
/// and the strain-rate invariants; what the solver uses in every cell and the a-priori
/// assessment (`tfm::a_priori`) evaluates on DEM states.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CellStress {
    /// P, Pa.
    pub pressure: f64,
    pub frictional_pressure: f64,
    /// μ, Pa·s.
    pub viscosity: f64,
    /// λ, Pa·s.
    pub lambda: f64,
    /// The kinetic-theory coefficients, where they apply.
    pub kinetic: Option<closures::Kinetic>,
    /// The frictional viscosity reached `mu_max`.
    pub capped: bool,
}

pub fn cell_stress<F: FrictionalModel>(
    m: &Material,
    friction: &F,
    nu: f64,
    theta: f64,
    rate: StrainRate,
    mu_max: f64,
) -> CellStress {
    let (mut p, mut mu, mut lam) = (0.0, 0.0, 0.0);
    let mut kin = None;
    if !friction.is_whole_stress() {
        let k = kinetic(m, nu, theta);
        p += k.pressure;
        mu += k.shear_viscosity;
        lam += k.lambda;
        kin = Some(k);
    }
    let fs = friction.stress_at(nu, theta, rate, mu_max);
    p += fs.pressure;
    mu += fs.viscosity;
    lam -= 2.0 / 3.0 * fs.viscosity;
    CellStress {
        pressure: p,
        frictional_pressure: fs.pressure,
        viscosity: mu,
        lambda: lam,
        kinetic: kin,
        capped: fs.viscosity >= mu_max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tfm::friction::{KineticOnly, test_models};

    /// Mass entering a control volume carries its neighbour's velocity in; leaving, it
    /// carries the volume's own, which the continuity term cancels: only entering faces
    /// exert a force, F (u − u_upstream), and a wall side none.
    #[test]
    fn only_entering_mass_fluxes_exert_a_convective_force() {
        // mass enters from below (F_lo > 0) and leaves at the top (F_hi > 0)
        assert_eq!(
            entering_flux_force(2.0, 3.0, 1.0, Some(0.25), Some(4.0)),
            2.0 * 0.75
        );
        // enters from above (F_hi < 0) and leaves at the bottom (F_lo < 0)
        assert_eq!(
            entering_flux_force(-2.0, -3.0, 1.0, Some(4.0), Some(0.5)),
            3.0 * 0.5
        );
        // enters from both sides
        assert_eq!(
            entering_flux_force(1.0, -1.0, 1.0, Some(0.0), Some(3.0)),
            1.0 - 2.0
        );
        // leaves on both sides: no force; a wall below: nothing from there
        assert_eq!(
            entering_flux_force(-1.0, 1.0, 1.0, Some(0.0), Some(3.0)),
            0.0
        );
        assert_eq!(entering_flux_force(5.0, 0.0, 1.0, None, Some(3.0)), 0.0);
        // uniform velocity: no force whatever the fluxes
        assert_eq!(
            entering_flux_force(2.0, -7.0, 0.3, Some(0.3), Some(0.3)),
            0.0
        );
    }

    /// A lone occupied cell at the bottom of a column, empty above, at rest and nearly
    /// cold (Θ 10⁻⁸ m²/s²: the viscosity and the wall slip almost nil, no frictional
    /// pressure below the onset). The face above it takes 0 (the free surface rule), so the
    /// zero-gradient outflow holds the cell's solids up for ever; MFIX's pressure outflow
    /// solves its face with no pressure difference, and after one step from rest the
    /// solids leave at the free-fall speed g dt.
    fn lone_bottom_cell_after_one_step(outflow: Outflow) -> (f64, f64) {
        let grid = test_grid([1, 1, 3], FaceKind::Outflow);
        let physics = Physics {
            outflow,
            ..test_physics(KineticOnly)
        };
        let mut s = Solver::new(
            grid,
            physics,
            Numerics::default(),
            vec![0.3, 0.0, 0.0],
            1e-8,
        );
        let dt = 1e-4;
        let st = s.try_step(dt).expect("the step converges");
        (st.vel[2][0], st.nu[0])
    }

    #[test]
    fn mfix_pressure_outflow_lets_a_lone_bottom_cell_fall_freely() {
        let g_dt = 9.81 * 1e-4;
        let (w0, nu0) = lone_bottom_cell_after_one_step(Outflow::ZeroGradient);
        assert_eq!(w0, 0.0, "zero gradient: the face above is at rest");
        assert_eq!(nu0, 0.3);
        let (w0, nu0) = lone_bottom_cell_after_one_step(Outflow::MfixPressure);
        assert!(
            (w0 + g_dt).abs() < 1e-3 * g_dt,
            "outflow speed {w0} m/s, free fall {g_dt} m/s"
        );
        // the mass that left: ν w A dt out of a cell of height dz (upwind ν^n)
        let expected = 0.3 * (1.0 + w0 * 1e-4 / 1e-3);
        assert!(
            (nu0 - expected).abs() < 1e-12,
            "ν {nu0}, expected {expected}"
        );
    }

    /// One step of a Schaeffer bed whose cells alternate about the onset (ν 0.66 and 0.55,
    /// ν_max 0.65) with Θ0 10⁻⁴ m²/s²; returns each cell's new ν and Θ.
    fn schaeffer_bed_after_one_step(rule: FrictionalTheta) -> (Vec<f64>, Vec<f64>) {
        let friction = crate::tfm::friction::Schaeffer {
            phi: 28.5f64.to_radians(),
            prefactor: crate::tfm::friction::schaeffer::SCHAEFFER_PREFACTOR_PA,
            nu_max: 0.65,
        };
        let mut s = solver_with(friction, &[0.66, 0.55]);
        s.physics.frictional_theta = rule;
        let dt = 1e-5;
        let st = s.try_step(dt).expect("the step converges");
        (st.nu, st.theta)
    }

    #[test]
    fn mfix_schaeffer_rule_fixes_theta_past_the_onset_only() {
        let (nu, theta) = schaeffer_bed_after_one_step(FrictionalTheta::MfixSchaefferZero);
        let past = nu.iter().filter(|&&v| v > 0.65).count();
        assert!(
            past > 0 && past < nu.len(),
            "{past} of {} cells past the onset",
            nu.len()
        );
        for (c, (&v, &t)) in nu.iter().zip(&theta).enumerate() {
            if v > 0.65 {
                assert_eq!(t, MFIX_SMALL_THETA, "cell {c}: ν {v}");
            } else {
                assert!(t > 1e-6, "cell {c}: ν {v}, Θ {t} m²/s² (solved, near Θ0)");
            }
        }
        // the native default solves Θ everywhere: nothing is pinned at 10⁻⁸
        let (_, theta) = schaeffer_bed_after_one_step(FrictionalTheta::Solved);
        assert!(theta.iter().all(|&t| t > 1e-6), "{theta:?}");
    }

    /// MFIX's harmonic mean is the series resistance of the two cells, (h_m + h_p) /
    /// (h_m/m + h_p/p), and the edge viscosity nests it across the edge first: a flowing
    /// column beside a stagnant one at the viscosity cap couples through about twice the
    /// smaller viscosity, not half the larger.
    #[test]
    fn mfix_edge_viscosity_is_the_nested_series_resistance() {
        let series = |m: f64, p: f64, hm: f64, hp: f64| (hm + hp) / (hm / m + hp / p);
        assert!(
            (mfix_harmonic_mean(1.0, 3.0, 1.0, 2.0) - series(1.0, 3.0, 1.0, 2.0)).abs() < 1e-12
        );
        assert!((mfix_harmonic_mean(1.0, 3.0, 1.0, 2.0) - 1.8).abs() < 1e-12);
        assert_eq!(mfix_harmonic_mean(0.0, 3.0, 1.0, 1.0), 0.0);
        // uniform viscosity: every mean gives it back
        let uniform = mfix_edge_viscosity([7.0; 4], [1.0, 2.0, 1.0, 2.0], [1.0, 2.0]);
        assert!((uniform - 7.0).abs() < 1e-12);
        // a stagnant zone (100 Pa s) across the edge from a flowing one (1e-3 Pa s)
        let mu = [100.0, 100.0, 1e-3, 1e-3];
        let h = mfix_edge_viscosity(mu, [1.0; 4], [1.0, 1.0]);
        assert!((h - 2.0 * 100.0 * 1e-3 / 100.001).abs() < 1e-12, "{h}");
        // with unequal lengths: the nested means are the weighted mean of 1/μ over the four
        // cells, each weighted by its own share of the lengths across (h_b) and along (h_a)
        let (mu, hb, ha) = ([1.0, 4.0, 9.0, 16.0], [1.0, 1.0, 2.0, 2.0], [1.0, 3.0]);
        let (wb, wa) = ([1.0 / 3.0, 2.0 / 3.0], [1.0 / 4.0, 3.0 / 4.0]);
        let inverse =
            wa[0] * (wb[0] / mu[0] + wb[1] / mu[2]) + wa[1] * (wb[0] / mu[1] + wb[1] / mu[3]);
        let got = mfix_edge_viscosity(mu, hb, ha);
        assert!(
            (got - 1.0 / inverse).abs() < 1e-12,
            "{got} against {}",
            1.0 / inverse
        );
    }

    /// A closed 4 × 3 × 5 box of 1 mm cells holding `nu` cell by cell (Θ = 10⁻⁴ m²/s²).
    /// `n` cells of 1 mm, no plate, the given bottom.
    fn test_grid(n: [usize; 3], bottom: FaceKind) -> Grid {
        Grid {
            n,
            dx: 1e-3,
            dy: 1e-3,
            dz: vec![1e-3; n[2]],
            zf: (0..=n[2]).map(|k| k as f64 * 1e-3).collect(),
            plate: None,
            orifice: vec![false; n[0] * n[1]],
            bottom,
            periodic: [false; 2],
        }
    }

    /// The paper's material and walls, the Θ PDE and every native default, with `friction`.
    fn test_physics<F: FrictionalModel>(friction: F) -> Physics<F> {
        Physics::native(
            closures::paper_material(),
            friction,
            ThetaModel::Pde,
            JohnsonJackson {
                specularity: 0.25,
                e_w: 0.91,
                delta: 12.3f64.to_radians(),
                nu_max: 0.65,
            },
            [0.0, 0.0, -9.81],
        )
    }

    fn solver_with<F: FrictionalModel>(friction: F, nu: &[f64]) -> Solver<F> {
        let grid = test_grid([4, 3, 5], FaceKind::Wall);
        let physics = test_physics(friction);
        let cells = grid.cells();
        let nu = (0..cells).map(|c| nu[c % nu.len()]).collect();
        Solver::new(grid, physics, Numerics::default(), nu, 1e-4)
    }

    /// Each model's two-pass evaluation against the cell-by-cell one, on every branch:
    /// empty, dilute, below and above S&S's ν_min, near and above ν_max, at g0's cap.
    fn passes_match<F: FrictionalModel>(friction: F) {
        let values = [
            0.0, 1e-9, 0.2, 0.45, 0.5, 0.52, 0.58, 0.6, 0.63, 0.6493, 0.6499, 0.65, 0.6502,
        ];
        let s = solver_with(friction, &values);
        let n = s.grid.cells();
        // at the state's ν and at a shifted one (the Newton iterates differ from it)
        for shift in [0.0, 1.3e-3] {
            let nu: Vec<f64> = s.state.nu.iter().map(|v| v + shift).collect();
            let (mut p, mut k) = (vec![f64::NAN; n], vec![f64::NAN; n]);
            s.pressures_and_slopes(&nu, &mut p, &mut k);
            for c in 0..n {
                let (pc, kc) = s.pressure_and_slope(c, nu[c]);
                assert_eq!(
                    (p[c].to_bits(), k[c].to_bits()),
                    (pc.to_bits(), kc.to_bits()),
                    "{}: cell {c} at ν = {}",
                    friction.label(),
                    nu[c]
                );
            }
        }
    }

    #[test]
    fn the_pressure_passes_are_each_cells_pressure_and_slope() {
        passes_match(KineticOnly);
        passes_match(test_models::schaeffer());
        passes_match(test_models::srivastava_sundaresan());
        passes_match(test_models::css());
    }
}
