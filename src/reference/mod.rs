//! Reference-code drivers: write the same case for an established code, run it as a child
//! process, and parse its output into the types the native backends produce.

pub mod liggghts;
pub mod openfoam;
pub mod stl;
