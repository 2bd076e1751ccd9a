//! Native discrete element solver: soft spheres with the contact laws of the paper's
//! appendix (eqs A.1-A.8), walls with an orifice, periodic boundaries, gravity.
//!
//! Numerics only: nothing in this module touches files or processes.
//!
//! * `contact`  — contact laws (linear, Hertzian, Hertz-Mindlin) behind one trait.
//! * `walls`    — planes and the orifice plate.
//! * `pair_kernel` — the pair forces, scalar, AVX2 and AVX-512 (bitwise equal).
//! * `system`   — particles, neighbour list, the time step (one orchestrator).
//! * `silo`     — the paper's fill-then-discharge scene.

pub mod contact;
pub mod pair_kernel;
pub mod shear;
pub mod silo;
pub mod system;
pub mod walls;

/// 3-vector in reduced units.
pub type V3 = nalgebra::Vector3<f64>;

pub use contact::{
    ContactModel, HertzMindlin, HertzianSpringDashpot, LinearSpringDashpot, TangentialCap,
};
pub use pair_kernel::PairKernel;
pub use system::{Domain, LeesEdwards, Particles, RemovalEvent, System, SystemConfig};
pub use walls::{Orifice, OrificeShape, Wall, WallShape};
