//! Native two-fluid (continuum) solver: paper section 3.
//!
//! `closures` holds the constitutive models as pure functions, `grid` the staggered mesh,
//! `solver` the finite-volume discretisation and time step, `linsolve` the conjugate
//! gradients, `case` the TOML format and `run` the result writer.

// Cell, face and edge ids index several arrays at once throughout the discretisation.
#![allow(clippy::needless_range_loop)]

pub mod case;
pub mod closures;
pub mod grid;
pub mod linsolve;
pub mod run;
pub mod solver;
