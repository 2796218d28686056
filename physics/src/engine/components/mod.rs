//! Physical components shared by the engine models (dissertation section 2.2,
//! Appendix I). Each module is one physical element with its own equations and
//! explicit ports in SI units (Pa, K, kg/s, rad/s, N.m); nothing in here knows
//! which engine uses it. The diesel plant (`crate::engine::diesel`) and the gas
//! engine wire them into a state vector.
//!
//! Every map is read from JSON text (`from_json(name, text)`), validated
//! (finite numbers, strictly increasing axes, matching sizes) and looked up with
//! clamped interpolation, so the right-hand sides built from these components
//! never panic and never extrapolate.

pub mod air_assist;
pub mod ambient;
pub mod combustion;
pub mod compressor;
pub mod crankshaft;
pub mod dead_time;
pub mod friction;
pub mod fuel_valve;
pub mod gas;
pub mod governor;
pub mod intercooler;
pub mod plenum;
pub mod rotor;
pub mod speed_reference;
pub mod throttle;
pub mod turbine;
pub mod turbo_assist;
pub mod wastegate;
