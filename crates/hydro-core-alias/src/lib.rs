//! The package `hydro-core` of this workspace: an alias of the controller
//! crate, published as `hydro-rise-core` (library `hydro_core`), so that
//! `cargo build -p hydro-core --no-default-features --target
//! thumbv7em-none-eabihf` still builds the controller for `no_std`. It
//! re-exports the whole crate and adds nothing; depend on `hydro-rise-core`.
#![no_std]
#![deny(missing_docs)]

pub use hydro_core::*;
