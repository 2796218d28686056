//! Crankshaft: the rotating inertia of engine, flywheel and whatever the test
//! cell or driven machine adds (dissertation equation 28).

/// The crankshaft.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crankshaft {
    /// Total polar moment of inertia J, kg m^2.
    pub inertia: f64,
}

impl Crankshaft {
    /// d omega / dt = (tau_B - tau_load) / J (eq. 28), rad/s^2: smooth, as
    /// the steady-state solvers need it.
    #[inline]
    pub fn acceleration(&self, brake_torque: f64, load_torque: f64) -> f64 {
        (brake_torque - load_torque) / self.inertia
    }

    /// Eq. 28 for a shaft that can stop, at speed `speed`: a stopped engine
    /// is not driven backwards by its load (what the FMUs integrate).
    #[inline]
    pub fn acceleration_at(&self, speed: f64, brake_torque: f64, load_torque: f64) -> f64 {
        let dw = self.acceleration(brake_torque, load_torque);
        if speed <= 0.0 && dw < 0.0 { 0.0 } else { dw }
    }
}
