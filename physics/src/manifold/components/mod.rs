//! The manifold's components, one law each, SI ports (additions: the
//! dissertation has no manifold).

pub mod discharge_volume;
pub mod well;
