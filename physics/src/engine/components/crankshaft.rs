//! Crankshaft: the rotating inertia of engine, flywheel and whatever the test
//! cell or driven machine adds (dissertation equation 28).

/// The crankshaft.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crankshaft {
    /// Total polar moment of inertia J, kg m^2.
    pub inertia: f64,
}

impl Crankshaft {
    /// d omega / dt = (tau_B - tau_load) / J (eq. 28), rad/s^2.
    #[inline]
    pub fn acceleration(&self, brake_torque: f64, load_torque: f64) -> f64 {
        (brake_torque - load_torque) / self.inertia
    }
}
