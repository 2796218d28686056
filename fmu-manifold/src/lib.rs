//! Spool's FracManifold: the discharge manifold of a frac site (issue 19; an
//! addition: the dissertation has no manifold). N pump units (each an engine
//! and a FracDriveline) discharge into one compressible volume that the well
//! drains; the manifold's pressure is the discharge pressure every unit pumps
//! against. `spool_physics::manifold` is the physics; [`fmu::FracManifold`]
//! is its FMI 2.0 co-simulation wrapper.

pub mod fmu;

use spool_fmi::model::{Model, ModelInfo};

spool_fmi::export_fmi2!(crate::fmu::FracManifold);

/// The models this library carries, for packaging.
pub fn models() -> Vec<&'static ModelInfo> {
    vec![fmu::FracManifold::info()]
}
