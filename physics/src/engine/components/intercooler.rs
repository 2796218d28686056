//! Intercooler and intake manifold as one isothermal volume (dissertation
//! section 2.2.5, equation 20; Appendix II section 9.3): the cooler holds the
//! gas at a set temperature, its pressure drop is neglected.
//!
//! Ports: inlet and outlet mass flows (kg/s); state pressure (Pa); the
//! temperature is a parameter (K).

use super::gas::GasProperties;

/// Constant-temperature chamber (intercooler + intake manifold).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IsothermalPlenum {
    /// Volume V_2, m^3 (cooler core, piping and manifold together).
    pub volume: f64,
    /// Held temperature T_2, K.
    pub temperature: f64,
    pub gas: GasProperties,
}

impl IsothermalPlenum {
    /// dP_2/dt = (m_in - m_out) R T_2 / V_2 (eq. 20), Pa/s.
    #[inline]
    pub fn pressure_rate(&self, m_in: f64, m_out: f64) -> f64 {
        (m_in - m_out) * self.gas.r * self.temperature / self.volume
    }

    /// Density at pressure p, kg/m^3 (eq. 24).
    #[inline]
    pub fn density(&self, p: f64) -> f64 {
        p / (self.gas.r * self.temperature)
    }
}
