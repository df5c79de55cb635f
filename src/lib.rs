//! hydro: prescribed-performance RISE-NN control of hydraulic manipulators
//! (Deng et al., IEEE TSMC 2022).
//!
//! The umbrella crate: [`core`] is the `no_std` controller (hydro-core),
//! [`sim`] the plant, closed loop and scenarios (hydro-sim). The
//! command-line program `hydro` lives in `src/main.rs`.

pub use hydro_core as core;
pub use hydro_sim as sim;
