//! The turbulent orifice law of the pump's hydraulics, written once: the
//! check valves' flow ([`super::check_valve`]) and the discharge relief
//! valve's ([`super::discharge_header`]),
//!
//!   Q = C_d A sqrt(2 dp / rho),
//!
//! with its inverse dp = rho / 2 (Q / (C_d A))^2. Pressures in Pa, areas in
//! m^2, flows in m^3/s.

/// The law's constant C_d sqrt(2 / rho) for one discharge coefficient and
/// fluid density.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Orifice {
    gain: f64,
}

impl Orifice {
    /// An orifice of discharge coefficient C_d (> 0) in a fluid of density
    /// rho (kg/m^3, > 0); the caller checks the ranges.
    pub fn new(discharge_coefficient: f64, density: f64) -> Self {
        Orifice {
            gain: discharge_coefficient * (2.0 / density).sqrt(),
        }
    }

    /// C_d sqrt(2 / rho), m^3/s per m^2 per sqrt(Pa).
    #[inline]
    pub fn gain(&self) -> f64 {
        self.gain
    }

    /// Flow through `area` at the pressure drop `dp` (>= 0), m^3/s.
    #[inline]
    pub fn flow(&self, area: f64, dp: f64) -> f64 {
        self.gain * area * dp.sqrt()
    }

    /// Pressure drop at which `area` passes `flow`, Pa: the inverse of
    /// [`Self::flow`].
    #[inline]
    pub fn pressure_drop(&self, area: f64, flow: f64) -> f64 {
        (flow / (self.gain * area)).powi(2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flow_and_pressure_drop_are_inverse() {
        let o = Orifice::new(0.7, 1000.0);
        let q = o.flow(1e-3, 4e5);
        let expected = 0.7 * 1e-3 * (2.0 * 4e5 / 1000.0f64).sqrt();
        assert!((q / expected - 1.0).abs() < 1e-15);
        assert!((o.pressure_drop(1e-3, q) / 4e5 - 1.0).abs() < 1e-15);
    }
}
