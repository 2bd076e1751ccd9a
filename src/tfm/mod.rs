//! Native two-fluid (continuum) solver: paper section 3. Numerics only: no files, no
//! case format (the case layer builds `Physics` and `Numerics`).
//!
//! `closures` holds the constitutive models as pure functions, `grid` the staggered mesh,
//! `face_plan` the momentum systems' fixed geometry, `solver` the finite-volume discretisation
//! and time step, `linsolve` the conjugate gradients.

// Cell, face and edge ids index several arrays at once throughout the discretisation.
#![allow(clippy::needless_range_loop)]

pub mod a_priori;
pub mod closures;
pub mod face_plan;
pub mod friction;
pub mod grid;
pub mod linsolve;
pub mod solver;

/// Whether this CPU runs the solver's AVX2 paths (the conjugate gradients' AVX2 build,
/// `linsolve::pcg_with`; the kinetic pressures' vector pass,
/// `closures::kinetic_pressures_and_slopes`): AVX2, checked once, then cached by the
/// standard library. Both give the baseline code's bits.
pub fn vector_isa_detected() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}
