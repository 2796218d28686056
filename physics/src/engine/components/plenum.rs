//! Adiabatic plenum: a constant-volume chamber with no heat transfer
//! (dissertation section 2.2.4, equations 18-19, Table 2-4; Appendix II section
//! 9.2). Used for the compressor interstage, the exhaust manifold and the
//! turbine interstage.
//!
//! Ports: inlet mass flow (kg/s) at inlet temperature (K), outlet mass flow
//! (kg/s) leaving at the plenum temperature; states pressure (Pa) and
//! temperature (K). A flow that reverses is taken at the plenum temperature
//! both ways (upwind for a reversed inflow; a reversed outflow enters at the
//! plenum's own temperature, the downstream one not being a port: the
//! error is the temperature difference of two adjacent volumes, during a
//! compressor's deep surge only).

use super::gas::{GasProperties, P_FLOOR, T_FLOOR};

/// A constant-volume adiabatic chamber.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdiabaticPlenum {
    /// Volume V_i, m^3.
    pub volume: f64,
    pub gas: GasProperties,
}

impl AdiabaticPlenum {
    /// (dP/dt, dT/dt) from eqs. 18 and 19 with Q_in = m_in c_p T_in and
    /// Q_out = m_out c_p T:
    /// dP/dt = R / (V c_v) (Q_in - Q_out),
    /// dT/dt = T / P (dP/dt - R T (m_in - m_out) / V).
    #[inline]
    pub fn derivatives(&self, p: f64, t: f64, m_in: f64, t_in: f64, m_out: f64) -> (f64, f64) {
        let g = self.gas;
        let p = p.max(P_FLOOR);
        let t = t.max(T_FLOOR);
        // A reversed inflow (m_in < 0: a compressor's backflow beyond surge)
        // carries the plenum's own gas out, upwind.
        let t_in = if m_in >= 0.0 { t_in } else { t };
        let q_in = m_in * g.cp * t_in.max(T_FLOOR);
        let q_out = m_out * g.cp * t;
        let dp = g.r / (self.volume * g.cv()) * (q_in - q_out); // eq. 19
        let dt = t / p * (dp - g.r * t * (m_in - m_out) / self.volume); // eq. 18
        (dp, dt)
    }

    /// Gas mass held, kg.
    pub fn mass(&self, p: f64, t: f64) -> f64 {
        p * self.volume / (self.gas.r * t.max(T_FLOOR))
    }
}
