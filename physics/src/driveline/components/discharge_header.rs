//! The pump's discharge header with its relief (bleed-off) valve: an
//! addition to the dissertation's pump, which discharges straight into a
//! constant pressure.
//!
//! The five discharge valves discharge into the header, at pressure p_h. The
//! header connects to the well (the discharge line, at p_d) through a check
//! valve, taken as ideal (no cracking pressure, no pressure drop: the
//! cylinders' own discharge valves carry those), so flow reaches the well
//! only with p_h >= p_d; and to the suction (p_s) through the relief valve,
//! an orifice of area A = u A_max (u the relief command, 0 shut .. 1 fully
//! open, A_max the valve's bore area) that passes
//!
//!   Q_r = C_d A sqrt(2 (p_h - p_s) / rho)
//!
//! (the law of [`super::orifice`]). The header has no volume, so its mass
//! balance is algebraic: Q_pump = Q_well + Q_r, with Q_well >= 0 and
//! Q_well = 0 unless p_h = p_d. Q_pump, the sum of the discharge valves'
//! flows, does not depend on p_h: a discharging chamber passes its displaced
//! flow, whatever the pressure downstream (the quasi-static chamber of
//! [`super::pump_cylinder`]); p_h sets the chamber pressures and where the
//! discharge valves open. The balance therefore has one solution in closed
//! form ([`ReliefValve::header`]):
//!
//! * the relief at p_d passes no more than the pump: p_h = p_d, the relief
//!   takes Q_r(p_d) and the well the rest (with the relief shut: p_h = p_d
//!   exactly, all of the pump flow to the well);
//! * it would pass more: the check valve shuts, Q_well = 0, and p_h falls
//!   to where the relief passes all of the pump flow,
//!   p_h = p_s + rho / 2 (Q_pump / (C_d A))^2 < p_d.
//!
//! p_h is continuous in Q_pump across the two cases. Q_pump jumps where a
//! discharge valve opens, and p_h with it (upwards: the chamber that opened
//! adds its flow); the zero header volume makes that jump instantaneous.

use super::orifice::Orifice;

/// The relief valve between the discharge header and the suction. Built by
/// [`ReliefValve::new`], which checks the ranges.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReliefValve {
    /// Flow area fully open, m^2.
    max_area: f64,
    orifice: Orifice,
}

/// The discharge header at one pump flow.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct HeaderFlow {
    /// Header pressure p_h, Pa gauge.
    pub pressure: f64,
    /// Flow to the well through the check valve, m^3/s.
    pub well_flow: f64,
    /// Flow through the relief valve back to the suction, m^3/s.
    pub relief_flow: f64,
}

impl HeaderFlow {
    /// The header with the relief shut: at the discharge pressure, all of
    /// the pump flow to the well.
    #[inline]
    pub fn shut(discharge_pressure: f64, pump_flow: f64) -> Self {
        HeaderFlow {
            pressure: discharge_pressure,
            well_flow: pump_flow,
            relief_flow: 0.0,
        }
    }
}

impl ReliefValve {
    /// A relief valve of bore `bore` (m; area pi bore^2 / 4 fully open),
    /// discharge coefficient C_d, in a fluid of density rho (kg/m^3).
    pub fn new(bore: f64, discharge_coefficient: f64, density: f64) -> Result<Self, String> {
        for (f, v) in [
            ("relief_bore", bore),
            ("relief_discharge_coefficient", discharge_coefficient),
            ("fluid_density", density),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{f} is {v}, must be a finite number > 0"));
            }
        }
        Ok(ReliefValve {
            max_area: std::f64::consts::FRAC_PI_4 * bore * bore,
            orifice: Orifice::new(discharge_coefficient, density),
        })
    }

    /// Flow area fully open, m^2.
    pub fn max_area(&self) -> f64 {
        self.max_area
    }

    /// Flow area at `command` (clamped to 0 .. 1; NaN: shut), m^2.
    #[inline]
    pub fn area(&self, command: f64) -> f64 {
        if command > 0.0 {
            command.min(1.0) * self.max_area
        } else {
            0.0
        }
    }

    /// Flow through the valve at `command` and pressure drop `dp` (Pa;
    /// none for dp <= 0: the header never falls below the suction), m^3/s.
    #[inline]
    pub fn flow(&self, command: f64, dp: f64) -> f64 {
        self.orifice.flow(self.area(command), dp.max(0.0))
    }

    /// The header (see the module) at relief `command`, pump flow
    /// `pump_flow` (m^3/s, the sum of the discharge valve flows; < 0 taken
    /// as 0), suction and discharge pressures p_s, p_d (Pa gauge).
    #[inline]
    pub fn header(&self, command: f64, pump_flow: f64, p_s: f64, p_d: f64) -> HeaderFlow {
        let area = self.area(command);
        if area <= 0.0 {
            return HeaderFlow::shut(p_d, pump_flow);
        }
        let q = pump_flow.max(0.0);
        let at_discharge = self.orifice.flow(area, (p_d - p_s).max(0.0));
        if at_discharge <= q {
            HeaderFlow {
                pressure: p_d,
                well_flow: q - at_discharge,
                relief_flow: at_discharge,
            }
        } else {
            HeaderFlow {
                // below p_d by the case; min only against rounding
                pressure: (p_s + self.orifice.pressure_drop(area, q)).min(p_d),
                well_flow: 0.0,
                relief_flow: q,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const P_S: f64 = 4e5;
    const P_D: f64 = 8e7;

    fn valve() -> ReliefValve {
        ReliefValve::new(0.0762, 0.7, 1000.0).unwrap()
    }

    #[test]
    fn bad_values_are_named() {
        let e = ReliefValve::new(0.0, 0.7, 1e3).unwrap_err();
        assert!(e.contains("relief_bore"), "{e}");
        let e = ReliefValve::new(0.05, f64::NAN, 1e3).unwrap_err();
        assert!(e.contains("relief_discharge_coefficient"), "{e}");
    }

    #[test]
    fn shut_the_header_is_at_the_discharge_pressure_exactly() {
        let v = valve();
        for u in [0.0, -1.0, f64::NAN] {
            let h = v.header(u, 0.0123, P_S, P_D);
            assert_eq!(h, HeaderFlow::shut(P_D, 0.0123));
            assert_eq!(h.pressure.to_bits(), P_D.to_bits());
        }
        assert_eq!(v.area(2.0), v.max_area());
    }

    #[test]
    fn the_flows_balance_and_the_pressure_is_continuous_and_monotone() {
        let v = valve();
        let q = 0.02;
        // the command at which the relief at p_d passes exactly the pump flow
        let u_edge = q / v.flow(1.0, P_D - P_S);
        let mut last = f64::INFINITY;
        for k in 0..=2000 {
            let u = 2.0 * u_edge * k as f64 / 2000.0;
            let h = v.header(u, q, P_S, P_D);
            assert!(h.well_flow >= 0.0 && h.relief_flow >= 0.0);
            assert!(
                (h.well_flow + h.relief_flow - q).abs() <= 1e-15 * q,
                "{u}: {h:?}"
            );
            // the relief passes its flow at the header pressure
            let r = v.flow(u, h.pressure - P_S);
            assert!((r - h.relief_flow).abs() <= 1e-12 * q, "{u}: {r} vs {h:?}");
            assert!(h.pressure <= last && h.pressure <= P_D && h.pressure > P_S);
            if h.pressure < P_D {
                assert_eq!(h.well_flow, 0.0);
            }
            // continuous: no step of more than the slope allows
            if last.is_finite() {
                assert!(last - h.pressure < 0.01 * (P_D - P_S), "jump at {u}");
            }
            last = h.pressure;
        }
        // fully open the header falls almost to the suction
        let open = v.header(1.0, q, P_S, P_D);
        assert!(open.pressure - P_S < 1e5, "{open:?}");
    }
}
