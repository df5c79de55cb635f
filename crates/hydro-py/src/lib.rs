//! Python bindings of hydro (skeleton: the bindings are the hydro-py issue).

pub use hydro_sim;
