//! Turbocharger rotor: the lumped inertia of compressor wheel, shaft and
//! turbine wheel (dissertation equation 17, Appendix II section 9.1), with
//! the bearing friction the turbine map cannot count.
//!
//! Equation 17 neglects bearing friction: the turbine map's efficiency is
//! measured net of it. That holds while the turbine drives the rotor
//! against its bearings; when the gas stops (a stalled engine) the map's
//! torque falls to zero with the flow while the bearings still brake the
//! rotor, which then never ran down. The friction is viscous, tau_b =
//! I_TC omega / T_rundown (a rotor with no gas flow loses speed with the
//! time constant T_rundown), and the part of it the turbine's torque does
//! not cover, max(0, tau_b - tau_T), acts on the rotor. Where the turbine
//! drives (every steady operating point of the engines here) equation 17 is
//! unchanged. An addition; T_rundown is an estimate (see the engines'
//! `turbo_rundown_time`).

/// A turbocharger rotor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotor {
    /// Polar moment of inertia of one rotor, kg m^2.
    pub inertia: f64,
    /// Time constant of the rotor's viscous coast-down with no gas flow, s.
    pub rundown_time: f64,
}

impl Rotor {
    /// d omega / dt = (tau_T - tau_C - max(0, tau_b - tau_T)) / I_TC
    /// (eq. 17 and the uncovered bearing friction), rad/s^2. Torques are
    /// per rotor (N.m), `omega` in rad/s.
    #[inline]
    pub fn acceleration(&self, turbine_torque: f64, compressor_torque: f64, omega: f64) -> f64 {
        let bearing = self.inertia * omega.abs() / self.rundown_time;
        let uncovered = (bearing - turbine_torque).max(0.0) * omega.signum();
        (turbine_torque - compressor_torque - uncovered) / self.inertia
    }
}

/// Default coast-down time constant, s: an estimate. With it the QSK50's
/// high-pressure rotor loses I omega^2 / T = 3.2 kW to its bearings at its
/// rated speed (6736 rad/s), 2 % of its turbine's power there (163 kW), in
/// the range of journal-bearing losses of turbochargers of that size.
pub const TURBO_RUNDOWN_TIME: f64 = 60.0;
