//! The compressible volume between the pumps' discharge and the well: the
//! missile, the treating iron and the wellhead, filled with fluid (an
//! addition; the dissertation's pumps discharge into a constant pressure).
//! Its pressure rises with the fluid packed into it against the fluid's and
//! the iron's stiffness.
//!
//! Ports: flow in and flow out (m^3/s); state: gauge pressure (Pa).

/// A constant volume of compressible fluid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DischargeVolume {
    /// Volume V, m^3.
    pub volume: f64,
    /// Effective bulk modulus K of the fluid and the iron around it, Pa.
    pub bulk_modulus: f64,
}

impl DischargeVolume {
    /// dp/dt = (K / V) (Q_in - Q_out).
    #[inline]
    pub fn pressure_rate(&self, q_in: f64, q_out: f64) -> f64 {
        self.bulk_modulus / self.volume * (q_in - q_out)
    }

    /// Hydraulic capacitance C = V / K, m^3/Pa: the fluid one pascal packs in.
    pub fn capacitance(&self) -> f64 {
        self.volume / self.bulk_modulus
    }

    /// Fluid packed in (m^3) as the pressure rose from `from` to `p`:
    /// C (p - from), the integral of `pressure_rate` in closed form.
    pub fn stored_volume(&self, p: f64, from: f64) -> f64 {
        self.capacitance() * (p - from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stored_volume_is_what_the_pressure_rate_packs_in() {
        let v = DischargeVolume {
            volume: 3.0,
            bulk_modulus: 1.5e9,
        };
        // 0.1 m3/s net for 2 s at a constant rate
        let dp = v.pressure_rate(0.3, 0.2) * 2.0;
        assert!((v.stored_volume(1e7 + dp, 1e7) - 0.2).abs() < 1e-12);
        assert_eq!(v.pressure_rate(0.2, 0.2), 0.0);
    }
}
