//! Spool's physics: the engines of dissertation chapters 2, 3 and 5, the
//! frac driveline of chapter 4 and the frac site's discharge manifold (an
//! addition). Each component is one module with its own
//! equations and explicit SI ports; the plants wire them into a state vector.
//! Nothing here knows FMI: the FMU crates put the plants behind the kit.

pub mod driveline;
pub mod engine;
pub mod manifold;
