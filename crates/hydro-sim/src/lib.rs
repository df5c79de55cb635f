//! hydro-sim: the hydraulic-manipulator plant, integrators and the closed-loop
//! runner (work in progress; see the hydro-sim issue).
#![forbid(unsafe_code)]

pub use hydro_core;
