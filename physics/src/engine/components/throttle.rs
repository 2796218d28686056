//! Throttle: a variable-area pneumatic orifice between the intercooler and the
//! intake manifold of the gas engine (dissertation section 3.1.1, equations
//! 29-33, Figure 3-2; Appendix II section 9.6), after the variable area
//! orifice of the Simscape pneumatic library the dissertation used [36].
//!
//! - Area from a position table, A = A_max f(x_T), x_T from 0 (closed) to 1
//!   (wide open); the table holds the open-area fraction f (a butterfly
//!   valve's 1 - cos(theta) / cos(theta_0) plus a leakage floor, see
//!   `gas_throttle_area.json`), A_max = pi D^2 / 4 from the bore diameter.
//! - Constant discharge coefficient C_D.
//! - Three regimes chosen by the pressure ratio B = p_d / p_u (eq. 29-32):
//!   choked below B_cr (eq. 30), subsonic between B_cr and the laminar limit
//!   B_lam (eq. 31), laminar above B_lam (eq. 32), where the flow is linear in
//!   the pressure difference. The dissertation prints eq. 32 without the
//!   factor (p_u - p_d) and writes its condition as P_u / P_d > B_lam; the
//!   Simscape orifice it cites has the factor and the condition
//!   p_d / p_u > B_lam, which is what makes eq. 32 meet eq. 31 at B_lam (both
//!   give C_D A p_u sqrt(2 gamma / (R T_u (gamma - 1)) (B_lam^(2/gamma) -
//!   B_lam^((gamma+1)/gamma)))), so the flow is continuous in the pressures
//!   and its slope stays finite at zero pressure difference.
//! - Energy carried from the upstream volume Q = m c_p T_u (eq. 33).
//! - Flow in either direction: when the downstream pressure is the higher one
//!   the roles swap and the mass flow is negative (from b to a).
//!
//! Ports: position (1), pressures (Pa) and temperatures (K) on both sides in;
//! signed mass flow (kg/s, positive from side a to side b), the upstream
//! temperature (K) and the energy flow (W) out.

use super::gas::{GasProperties, P_FLOOR, T_FLOOR};
use spool_numerics::json;
use spool_numerics::table::{MapError, Table1D};

/// Open-area fraction against throttle position (0 closed .. 1 wide open).
#[derive(Debug, Clone, PartialEq)]
pub struct ThrottleAreaTable {
    table: Table1D,
}

impl ThrottleAreaTable {
    /// Read a `throttle_area` file: `position.values` (from 0 to 1),
    /// `area_fraction.unit` = `1`, `area_fraction.values` in [0, 1],
    /// non-decreasing (the valve never closes as it opens).
    pub fn from_json(name: &str, text: &str) -> Result<Self, MapError> {
        let v = json::parse(name, text)?;
        json::expect_kind(name, &v, &["throttle_area"])?;
        let x = json::vector(name, &v, "position.values")?;
        if x.first() != Some(&0.0) || x.last() != Some(&1.0) {
            return Err(MapError::new(
                name,
                "position.values",
                "must run from 0 (closed) to 1 (wide open)",
            ));
        }
        let u = json::string(name, &v, "area_fraction.unit")?;
        if u != "1" {
            return Err(MapError::new(
                name,
                "area_fraction.unit",
                format!("is `{u}`, expected `1` (fraction of the bore area)"),
            ));
        }
        let f = json::vector(name, &v, "area_fraction.values")?;
        json::check_range(name, "area_fraction.values", &f, 0.0, 1.0)?;
        if let Some(i) = (1..f.len()).find(|&i| f[i] < f[i - 1]) {
            return Err(MapError::new(
                name,
                "area_fraction.values",
                format!("must not decrease: [{i}] = {} follows {}", f[i], f[i - 1]),
            ));
        }
        Ok(ThrottleAreaTable {
            table: json::table1(name, "area_fraction.values", x, f)?,
        })
    }

    /// Open-area fraction at position `x` (clamped to [0, 1]).
    #[inline]
    pub fn fraction(&self, x: f64) -> f64 {
        self.table.eval(x)
    }

    pub fn table(&self) -> &Table1D {
        &self.table
    }
}

/// Which equation gave the flow.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum OrificeRegime {
    /// p_d / p_u < B_cr (eq. 30).
    Choked,
    /// B_cr <= p_d / p_u <= B_lam (eq. 31).
    #[default]
    Subsonic,
    /// p_d / p_u > B_lam (eq. 32).
    Laminar,
}

/// What the throttle passes at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct ThrottleFlow {
    /// Mass flow from side a to side b, kg/s (negative: from b to a).
    pub mass_flow: f64,
    /// Temperature of the gas entering the orifice (the upstream side's), K.
    pub upstream_temperature: f64,
    /// Energy flow Q = m c_p T_u (eq. 33), W, with the sign of the mass flow.
    pub energy_flow: f64,
    /// Effective flow area C_D A, m^2.
    pub effective_area: f64,
    /// Downstream over upstream pressure, in (0, 1].
    pub pressure_ratio: f64,
    pub regime: OrificeRegime,
}

/// The variable-area orifice.
#[derive(Debug, Clone, PartialEq)]
pub struct Throttle {
    /// Open-area fraction against position.
    pub area: ThrottleAreaTable,
    /// Bore (wide-open) area A_max, m^2.
    pub max_area: f64,
    /// Discharge coefficient C_D, 1 (constant, section 3.1.1).
    pub discharge_coefficient: f64,
    /// Laminar limit B_lam of p_d / p_u, in (B_cr, 1).
    pub laminar_ratio: f64,
    /// Gas passed (air).
    pub gas: GasProperties,
}

/// Open-area fraction against position of a valve whose area is linear in
/// its opening (a poppet's curtain area pi D lift up to lift = D / 4).
const LINEAR_AREA: &str = r#"{"kind":"throttle_area","position":{"values":[0,1]},
    "area_fraction":{"unit":"1","values":[0,1]}}"#;

impl Throttle {
    /// A valve of bore `diameter` (m) with a linear area and discharge
    /// coefficient `discharge_coefficient` passing `gas`: the wastegate and
    /// the air assist's valve.
    pub fn linear_valve(
        diameter: f64,
        discharge_coefficient: f64,
        gas: GasProperties,
    ) -> Result<Throttle, String> {
        let area = ThrottleAreaTable::from_json("linear valve area (built in)", LINEAR_AREA)
            .map_err(|e| e.to_string())?;
        let valve = Throttle {
            area,
            max_area: std::f64::consts::PI / 4.0 * diameter * diameter,
            discharge_coefficient,
            laminar_ratio: 0.999,
            gas,
        };
        valve.validate()?;
        Ok(valve)
    }

    /// Critical pressure ratio B_cr = (2 / (gamma + 1))^(gamma / (gamma - 1))
    /// (eq. 29).
    #[inline]
    pub fn critical_ratio(&self) -> f64 {
        let g = self.gas.gamma();
        (2.0 / (g + 1.0)).powf(g / (g - 1.0))
    }

    /// Flow area A = A_max f(x_T), m^2 (position clamped to [0, 1]).
    #[inline]
    pub fn area(&self, position: f64) -> f64 {
        self.max_area * self.area.fraction(position)
    }

    /// Mass flow per unit effective area and unit upstream pressure, at
    /// pressure ratio `b` = p_d / p_u in (0, 1] (eqs. 30-32), s/m:
    /// multiply by C_D A p_u.
    #[inline]
    fn flux(&self, b: f64, t_u: f64) -> (f64, OrificeRegime) {
        let g = self.gas.gamma();
        let r = self.gas.r;
        let bcr = self.critical_ratio();
        let sub = |b: f64| {
            let s = b.powf(2.0 / g) - b.powf((g + 1.0) / g);
            (2.0 * g / (r * t_u * (g - 1.0)) * s.max(0.0)).sqrt()
        };
        if b < bcr {
            // eq. 30
            (
                (g / (r * t_u) * bcr.powf((g + 1.0) / g)).sqrt(),
                OrificeRegime::Choked,
            )
        } else if b <= self.laminar_ratio {
            (sub(b), OrificeRegime::Subsonic) // eq. 31
        } else {
            // eq. 32 with the factor (p_u - p_d) / p_u = 1 - b
            let bl = self.laminar_ratio;
            (sub(bl) * (1.0 - b) / (1.0 - bl), OrificeRegime::Laminar)
        }
    }

    /// Flow through the throttle at `position` between side a (p_a, T_a; the
    /// intercooler) and side b (p_b, T_b; the intake manifold).
    #[inline]
    pub fn evaluate(&self, position: f64, p_a: f64, t_a: f64, p_b: f64, t_b: f64) -> ThrottleFlow {
        let p_a = p_a.max(P_FLOOR);
        let p_b = p_b.max(P_FLOOR);
        let (p_u, t_u, p_d, sign) = if p_a >= p_b {
            (p_a, t_a.max(T_FLOOR), p_b, 1.0)
        } else {
            (p_b, t_b.max(T_FLOOR), p_a, -1.0)
        };
        let cda = self.discharge_coefficient * self.area(position);
        let b = p_d / p_u;
        let (flux, regime) = self.flux(b, t_u);
        let m = sign * cda * p_u * flux;
        ThrottleFlow {
            mass_flow: m,
            upstream_temperature: t_u,
            energy_flow: m * self.gas.cp * t_u, // eq. 33
            effective_area: cda,
            pressure_ratio: b,
            regime,
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        self.gas.validate()?;
        if !(self.max_area.is_finite() && self.max_area > 0.0) {
            return Err(format!(
                "throttle bore area {} m^2 must be finite and > 0",
                self.max_area
            ));
        }
        if !(self.discharge_coefficient.is_finite()
            && self.discharge_coefficient > 0.0
            && self.discharge_coefficient <= 1.0)
        {
            return Err(format!(
                "throttle discharge coefficient {} must lie in (0, 1]",
                self.discharge_coefficient
            ));
        }
        let bcr = self.critical_ratio();
        if !(self.laminar_ratio.is_finite() && self.laminar_ratio > bcr && self.laminar_ratio < 1.0)
        {
            return Err(format!(
                "throttle laminar pressure ratio {} must lie in ({bcr:.4}, 1)",
                self.laminar_ratio
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn throttle() -> Throttle {
        let text = r#"{"kind":"throttle_area","position":{"values":[0,1]},
            "area_fraction":{"unit":"1","values":[0.01,1]}}"#;
        Throttle {
            area: ThrottleAreaTable::from_json("t.json", text).unwrap(),
            max_area: 0.01,
            discharge_coefficient: 0.8,
            laminar_ratio: 0.999,
            gas: GasProperties::AIR,
        }
    }

    #[test]
    fn regimes_meet_continuously_and_flow_reverses() {
        let t = throttle();
        let bcr = t.critical_ratio();
        assert!((bcr - 0.5283).abs() < 0.003, "air: B_cr about 0.528, {bcr}");
        let pu = 2e5;
        for b in [bcr, t.laminar_ratio] {
            let lo = t.evaluate(1.0, pu, 320.0, pu * (b - 1e-9), 320.0);
            let hi = t.evaluate(1.0, pu, 320.0, pu * (b + 1e-9), 320.0);
            assert_ne!(lo.regime, hi.regime);
            assert!((lo.mass_flow - hi.mass_flow).abs() < 1e-5 * lo.mass_flow);
        }
        let z = t.evaluate(1.0, pu, 320.0, pu, 320.0);
        assert_eq!(z.mass_flow, 0.0);
        let f = t.evaluate(0.5, pu, 320.0, 1.5e5, 400.0);
        let r = t.evaluate(0.5, 1.5e5, 400.0, pu, 320.0);
        assert!(f.mass_flow > 0.0 && (f.mass_flow + r.mass_flow).abs() < 1e-12);
        assert_eq!(r.upstream_temperature, 320.0);
        // choked flow is independent of the downstream pressure
        let a = t.evaluate(1.0, pu, 320.0, 0.2 * pu, 320.0);
        let b = t.evaluate(1.0, pu, 320.0, 0.4 * pu, 320.0);
        assert_eq!(a.mass_flow, b.mass_flow);
        assert_eq!(a.regime, OrificeRegime::Choked);
        assert!((a.energy_flow - a.mass_flow * 1011.0 * 320.0).abs() < 1e-9);
    }
}
