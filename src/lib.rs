//! hydro: prescribed-performance RISE-NN control of hydraulic manipulators.
//!
//! The umbrella crate: re-exports [`hydro_core`] (the `no_std` controller).
//! The command-line program lives in `src/main.rs`.

pub use hydro_core as core;
