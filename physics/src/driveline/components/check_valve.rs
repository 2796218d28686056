//! Hydraulic check valve (dissertation section 4.1.4, after the Simscape
//! hydraulic check valve [39]): flow from port A to port B once the pressure
//! difference dp = p_A - p_B exceeds a cracking pressure.
//!
//! Shut (dp below cracking) the valve leaks through a small area, with the
//! orifice law regularised at the transition pressure p_tr,
//!
//!   Q = C_d A_leak sqrt(2 / rho) dp / sqrt(|dp| + p_tr),
//!
//! turbulent for |dp| >> p_tr, laminar (linear) below it, so a trapped
//! chamber stays well defined (Simscape's leakage idea; it regularises with
//! (dp^2 + p_tr^2)^(1/4) instead). Open, the opening is quasi-static (no
//! poppet mass) and, as in Simscape's check valve, the area rises linearly
//! from the leakage area at cracking to the full area at cracking +
//! `opening_band`, with the turbulent law
//!
//!   Q = C_d A(dp) sqrt(2 dp / rho)
//!
//! (the law of [`super::orifice`]). In sqrt(dp) that flow is a cubic, so its
//! inverse, the pressure drop at a given flow ([`CheckValve::pressure_drop`],
//! what an open chamber follows), is a few Newton steps on a polynomial.

use super::orifice::Orifice;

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
    /// The orifice law, C_d sqrt(2 / rho).
    orifice: Orifice,
    band: Band,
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
        let mut valve = CheckValve {
            cracking_pressure,
            opening_band,
            max_area,
            leakage_area,
            discharge_coefficient,
            density,
            transition_pressure,
            orifice: Orifice::new(discharge_coefficient, density),
            band: Band::EMPTY,
        };
        valve.band = Band::new(&valve);
        Ok(valve)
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

    /// Opening fraction at dp = p_A - p_B: 0 up to cracking, rising
    /// linearly to 1 at cracking + band.
    #[inline]
    pub fn opening(&self, dp: f64) -> f64 {
        ((dp - self.cracking_pressure) / self.opening_band).clamp(0.0, 1.0)
    }

    /// Flow from A to B at p_A, p_B.
    #[inline]
    pub fn flow(&self, p_a: f64, p_b: f64) -> ValveFlow {
        let dp = p_a - p_b;
        if dp <= self.cracking_pressure {
            let reg = (dp.abs() + self.transition_pressure).sqrt();
            return ValveFlow {
                flow: self.orifice.gain() * self.leakage_area * dp / reg,
                opening: 0.0,
                area: self.leakage_area,
            };
        }
        let opening = self.opening(dp);
        let area = self.leakage_area + (self.max_area - self.leakage_area) * opening;
        ValveFlow {
            flow: self.orifice.flow(area, dp),
            opening,
            area,
        }
    }

    /// The pressure difference p_A - p_B (Pa, >= 0) at which the valve passes
    /// `flow` (m^3/s from A to B; 0 for a flow <= 0): the inverse of
    /// [`Self::flow`], which increases strictly with the pressure difference.
    pub fn pressure_drop(&self, flow: f64) -> f64 {
        if flow <= 0.0 || !flow.is_finite() {
            return 0.0;
        }
        let b = &self.band;
        if flow <= b.q_crack {
            // leakage: Q^2 (dp + p_tr) = (g A dp)^2, a quadratic in dp
            let k = self.orifice.pressure_drop(self.leakage_area, flow);
            return 0.5 * (k + (k * k + 4.0 * k * self.transition_pressure).sqrt());
        }
        if flow >= b.q_full {
            return self.orifice.pressure_drop(self.max_area, flow);
        }
        // in the band, with x = sqrt(dp): x^3 + a x - k Q = 0; x(Q) from the
        // table by cubic Hermite interpolation (C1, within 1e-6 of the exact
        // pressure drop: under 0.5 Pa)
        let u = (flow - b.q_crack) * b.inv_dq;
        let i = (u as usize).min(BAND_INTERVALS - 1);
        let s = u - i as f64;
        let (x0, x1) = (b.x[i], b.x[i + 1]);
        let (d0, d1) = (b.dxdu[i], b.dxdu[i + 1]);
        let (s2, s3) = (s * s, s * s * s);
        let x = (2.0 * s3 - 3.0 * s2 + 1.0) * x0
            + (s3 - 2.0 * s2 + s) * d0
            + (3.0 * s2 - 2.0 * s3) * x1
            + (s3 - s2) * d1;
        x * x
    }
}

/// Intervals of the table of sqrt(dp) against flow across the opening band.
const BAND_INTERVALS: usize = 256;

/// The flow law inside the opening band, precomputed by [`CheckValve::new`]
/// for [`CheckValve::pressure_drop`]: there, with x = sqrt(dp), the flow Q
/// solves the cubic x^3 + a x - k Q = 0, increasing and convex in x on
/// [sqrt(cracking), sqrt(cracking + band)].
#[derive(Debug, Clone, Copy, PartialEq)]
struct Band {
    /// Flow at cracking (leakage law) and fully open, m^3/s.
    q_crack: f64,
    q_full: f64,
    /// The cubic's coefficients.
    a: f64,
    k: f64,
    /// Inverse of the table step in flow, 1/(m^3/s).
    inv_dq: f64,
    /// x and its derivative per table step, dx/dQ dq, at q_crack + j dq,
    /// j = 0 ..= BAND_INTERVALS.
    x: [f64; BAND_INTERVALS + 1],
    dxdu: [f64; BAND_INTERVALS + 1],
}

impl Band {
    /// A placeholder until [`Band::new`] fills the table.
    const EMPTY: Band = Band {
        q_crack: 0.0,
        q_full: 0.0,
        a: 0.0,
        k: 0.0,
        inv_dq: 0.0,
        x: [0.0; BAND_INTERVALS + 1],
        dxdu: [0.0; BAND_INTERVALS + 1],
    };

    /// The table of `valve`'s band, from its flow law.
    fn new(valve: &CheckValve) -> Self {
        let (c, band) = (valve.cracking_pressure, valve.opening_band);
        let full = c + band;
        let da = valve.max_area - valve.leakage_area;
        let mut b = Band {
            q_crack: valve.flow(c, 0.0).flow,
            q_full: valve.flow(full, 0.0).flow,
            a: valve.leakage_area * band / da - c,
            k: band / (valve.orifice.gain() * da),
            ..Band::EMPTY
        };
        let dq = (b.q_full - b.q_crack) / BAND_INTERVALS as f64;
        b.inv_dq = 1.0 / dq;
        let (lo, hi) = (c.sqrt(), full.sqrt());
        for j in 0..=BAND_INTERVALS {
            let q = b.q_crack + j as f64 * dq;
            // Newton from the upper end: monotone on an increasing convex cubic
            let mut x = hi;
            for _ in 0..200 {
                let next =
                    (x - (x * x * x + b.a * x - b.k * q) / (3.0 * x * x + b.a)).clamp(lo, hi);
                let done = (next - x).abs() <= 1e-15 * x;
                x = next;
                if done {
                    break;
                }
            }
            b.x[j] = x;
            b.dxdu[j] = b.k / (3.0 * x * x + b.a) * dq;
        }
        b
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
    fn pressure_drop_inverts_the_flow_law() {
        let v = valve();
        assert_eq!(v.pressure_drop(0.0), 0.0);
        assert_eq!(v.pressure_drop(-1.0), 0.0);
        // below cracking (leakage), in the band, fully open
        for dp in [10.0, 5e4, 1e5, 1.01e5, 1.5e5, 2.9e5, 3e5, 4e5, 1e7] {
            let q = v.flow(dp, 0.0).flow;
            let back = v.pressure_drop(q);
            assert!((back - dp).abs() < 3e-7 * dp, "{dp}: {back}");
        }
        // densely across the band, for the frac valve (10 psi cracking, 50 psi band): within
        // 1e-6, and increasing
        let psi = 6894.757;
        let v = CheckValve::new("", 10.0 * psi, 50.0 * psi, 3e-3, 1e-8, 0.7, 1000.0, 1e3).unwrap();
        let (mut last, mut worst) = (0.0, 0.0f64);
        for k in 0..=20_000 {
            let dp = (10.0 + 50.0 * k as f64 / 20_000.0) * psi;
            let back = v.pressure_drop(v.flow(dp, 0.0).flow);
            worst = worst.max((back - dp).abs() / dp);
            assert!(back > last);
            last = back;
        }
        assert!(worst < 1e-6, "worst relative error {worst:e}");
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
        assert!((q / expected - 1.0).abs() < 1e-12, "{q} vs {expected}");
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
