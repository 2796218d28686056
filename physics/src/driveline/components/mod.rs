//! Physical components of the frac driveline (dissertation section 4.1). Each
//! module is one element with its own equations and explicit ports in SI units
//! (rad/s, N.m, Pa gauge, m^3, m^3/s); nothing in here knows how the plant
//! wires them. [`crate::driveline::plant`] puts them into a state vector.
//!
//! Everything here is allocation-free once built and never panics for finite
//! arguments. Within one mode of the pump chambers everything is continuous,
//! so the integrator's finite-difference Jacobian exists; the valves switch
//! the modes at events (`pump_cylinder`).

pub mod check_valve;
pub mod discharge_header;
pub mod orifice;
pub mod pump_cylinder;
pub mod shift_logic;
pub mod torque_converter;
pub mod transmission;
