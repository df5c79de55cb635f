//! Concrete arm models implementing [`ArmDynamics`](crate::ArmDynamics).
//!
//! - [`planar`]: the rigid serial planar arm of n links with a tip payload;
//!   n = 2 is the paper's arm (65)–(70).

pub mod planar;
