//! Spool's FracDriveline: the hydraulic-fracturing driveline of dissertation
//! chapter 4 (section 4.1, Figures 4-1 and 4-13 to 4-15).
//! The engine speed drives a locking torque converter, an eight-speed
//! transmission, the output shaft and a reduction gear box into a crank-driven
//! quintuplex plunger pump between a constant suction and a constant discharge
//! pressure, with a discharge relief valve back to the suction. `spool_physics::driveline` is the physics; [`fmu::FracDriveline`]
//! is its FMI 2.0 co-simulation wrapper.

pub mod fmu;

use spool_fmi::model::{Model, ModelInfo};

spool_fmi::export_fmi2!(crate::fmu::FracDriveline);

/// The models this library carries, for packaging.
pub fn models() -> Vec<&'static ModelInfo> {
    vec![fmu::FracDriveline::info()]
}
