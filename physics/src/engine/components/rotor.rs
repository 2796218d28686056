//! Turbocharger rotor: the lumped inertia of compressor wheel, shaft and
//! turbine wheel (dissertation equation 17, Appendix II section 9.1), bearing
//! friction neglected.

/// A turbocharger rotor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rotor {
    /// Polar moment of inertia of one rotor, kg m^2.
    pub inertia: f64,
}

impl Rotor {
    /// d omega / dt = (tau_T - tau_C) / I_TC (eq. 17), rad/s^2. Torques are
    /// per rotor (N.m).
    #[inline]
    pub fn acceleration(&self, turbine_torque: f64, compressor_torque: f64) -> f64 {
        (turbine_torque - compressor_torque) / self.inertia
    }
}
