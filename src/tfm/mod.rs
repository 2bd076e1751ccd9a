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
