//! Hydraulic check valve (dissertation section 4.1.4, after the Simscape
//! hydraulic check valve [39]): flow from port A to port B once the pressure
//! difference p_A - p_B exceeds a cracking pressure.
//!
//! Orifice flow through a pressure-dependent area,
//!
//!   Q = C_d A(dp) sqrt(2 / rho) dp / sqrt(|dp| + p_tr),
//!
//! which is the turbulent orifice law sqrt(2 |dp| / rho) sign(dp) for
//! |dp| >> p_tr and turns laminar (linear in dp) below the transition pressure
//! p_tr, so dQ/d(dp) stays finite and continuous (Simscape regularises with
//! (dp^2 + p_tr^2)^(1/4) instead; this form needs one square root, not two).
//!
//! The opening is quasi-static (no poppet mass), and smoothed so that the
//! Jacobian exists: the area rises from the leakage area at the cracking
//! pressure to the full area at cracking + `opening_band` along the C1
//! smoothstep 3x^2 - 2x^3 (Simscape uses a linear ramp with corners). A closed
//! valve keeps a small leakage area (Simscape's default idea), so a trapped
//! chamber stays well defined.

/// One check valve. Pressures in Pa (any common datum), areas in m^2. Built by
/// [`CheckValve::new`], which checks the ranges and precomputes the constants
/// of the flow law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CheckValve {
    cracking_pressure: f64,
    opening_band: f64,
    max_area: f64,
    leakage_area: f64,
    discharge_coefficient: f64,
    density: f64,
    transition_pressure: f64,
    /// C_d sqrt(2 / rho).
    gain: f64,
}

/// Flow through a check valve at one pressure difference.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ValveFlow {
    /// Volumetric flow from A to B, m^3/s (negative: leakage back).
    pub flow: f64,
    /// Opening fraction 0 (closed) .. 1 (fully open).
    pub opening: f64,
    /// Flow area, m^2.
    pub area: f64,
}

impl CheckValve {
    /// A valve that cracks at `cracking_pressure` (Pa, >= 0), is fully open
    /// `opening_band` (Pa, > 0) above it with `max_area` (m^2), leaks through
    /// `leakage_area` (m^2, in [0, max_area)) when closed, with discharge
    /// coefficient C_d, fluid density rho (kg/m^3) and laminar transition
    /// pressure p_tr (Pa, > 0). `name` prefixes the field names in errors.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        name: &str,
        cracking_pressure: f64,
        opening_band: f64,
        max_area: f64,
        leakage_area: f64,
        discharge_coefficient: f64,
        density: f64,
        transition_pressure: f64,
    ) -> Result<Self, String> {
        for (f, v) in [
            ("opening_band", opening_band),
            ("area", max_area),
            ("discharge_coefficient", discharge_coefficient),
            ("density", density),
            ("transition_pressure", transition_pressure),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name}{f} is {v}, must be a finite number > 0"));
            }
        }
        if !(cracking_pressure.is_finite() && cracking_pressure >= 0.0) {
            return Err(format!(
                "{name}cracking_pressure is {cracking_pressure}, must be finite and >= 0"
            ));
        }
        if !(leakage_area.is_finite() && leakage_area >= 0.0 && leakage_area < max_area) {
            return Err(format!(
                "{name}leakage_area is {leakage_area}, must be >= 0 and below the open area {max_area}"
            ));
        }
        Ok(CheckValve {
            cracking_pressure,
            opening_band,
            max_area,
            leakage_area,
            discharge_coefficient,
            density,
            transition_pressure,
            gain: discharge_coefficient * (2.0 / density).sqrt(),
        })
    }

    /// Cracking pressure p_crack, Pa.
    pub fn cracking_pressure(&self) -> f64 {
        self.cracking_pressure
    }

    /// Pressure above cracking at which the valve is fully open, Pa.
    pub fn opening_band(&self) -> f64 {
        self.opening_band
    }

    /// Open area, m^2.
    pub fn max_area(&self) -> f64 {
        self.max_area
    }

    /// Closed (leakage) area, m^2.
    pub fn leakage_area(&self) -> f64 {
        self.leakage_area
    }

    /// Discharge coefficient C_d.
    pub fn discharge_coefficient(&self) -> f64 {
        self.discharge_coefficient
    }

    /// Fluid density, kg/m^3.
    pub fn density(&self) -> f64 {
        self.density
    }

    /// Opening fraction at dp = p_A - p_B: 0 up to cracking, smoothstep
    /// 3x^2 - 2x^3 to 1 at cracking + band.
    #[inline]
    pub fn opening(&self, dp: f64) -> f64 {
        let x = ((dp - self.cracking_pressure) / self.opening_band).clamp(0.0, 1.0);
        x * x * (3.0 - 2.0 * x)
    }

    /// Flow from A to B at p_A, p_B.
    #[inline]
    pub fn flow(&self, p_a: f64, p_b: f64) -> ValveFlow {
        let dp = p_a - p_b;
        let opening = self.opening(dp);
        let area = self.leakage_area + (self.max_area - self.leakage_area) * opening;
        let reg = (dp.abs() + self.transition_pressure).sqrt();
        ValveFlow {
            flow: self.gain * area * dp / reg,
            opening,
            area,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn valve() -> CheckValve {
        CheckValve::new("", 1e5, 2e5, 1e-3, 1e-9, 0.7, 1000.0, 1e3).unwrap()
    }

    #[test]
    fn bad_values_are_named() {
        let e = CheckValve::new("outlet_valve_", 1e5, 0.0, 1e-3, 0.0, 0.7, 1e3, 1e3).unwrap_err();
        assert!(e.contains("outlet_valve_opening_band"), "{e}");
        assert!(CheckValve::new("", -1.0, 1.0, 1e-3, 0.0, 0.7, 1e3, 1e3).is_err());
        assert!(CheckValve::new("", 1.0, 1.0, 1e-3, 1e-3, 0.7, 1e3, 1e3).is_err());
    }

    #[test]
    fn closed_below_cracking_open_above_band_and_continuous() {
        let v = valve();
        assert_eq!(v.opening(0.5e5), 0.0);
        assert_eq!(v.opening(1e5), 0.0);
        assert!((v.opening(2e5) - 0.5).abs() < 1e-12);
        assert_eq!(v.opening(3e5), 1.0);
        // fully open: the turbulent orifice law
        let q = v.flow(4e5, 0.0).flow;
        let expected = 0.7 * 1e-3 * (2.0 * 4e5 / 1000.0f64).sqrt();
        assert!((q / expected - 1.0).abs() < 2e-3, "{q} vs {expected}");
        // reverse: leakage only
        let back = v.flow(0.0, 1e7).flow;
        assert!(back < 0.0 && back > -1e-6);
        // continuity across the band
        let mut prev = v.flow(0.0, 0.0).flow;
        for k in 1..=4000 {
            let dp = k as f64 * 100.0;
            let q = v.flow(dp, 0.0).flow;
            assert!(q >= prev && q - prev < 2e-4, "jump at {dp}");
            prev = q;
        }
    }
}
