//! Turbocharger turbine from the generic non-dimensional map (dissertation
//! section 2.2.2, equations 14-16; Appendix I section 8.3, equations 70-72;
//! chapter 5, equations 54-55).
//!
//! Ports: inlet pressure and temperature, outlet pressure (Pa, K), rotor speed
//! (rad/s) in; mass flow (kg/s, all parallel units), outlet temperature (K),
//! torque on one rotor (N.m) and power (W) out.
//!
//! Edge behaviour: the expansion ratio and the tip Mach number are clamped to
//! the map's axes; at an expansion ratio of 1 or below there is no flow (the
//! map's first row is zero) and no reverse flow; speeds are used as |omega|
//! and the torque divides by max(|omega|, `OMEGA_MIN`).

use super::compressor::OMEGA_MIN;
use super::gas::{GasProperties, P_FLOOR, T_FLOOR};
use spool_numerics::json;
use spool_numerics::table::{MapError, Table2D};

/// The generic turbine map: mass-flow coefficient and isentropic efficiency on
/// (expansion ratio p_in / p_out, c0) (Tables 8-4, 8-5).
#[derive(Debug, Clone, PartialEq)]
pub struct TurbineMap {
    /// phi(ER, c0), eq. 70.
    pub flow: Table2D,
    /// eta(ER, c0).
    pub efficiency: Table2D,
}

impl TurbineMap {
    /// Read a map file (`turbine_map.json` layout: `expansion_ratio.values`,
    /// `c0.values`, `flow_coefficient.values`, `efficiency.values`, rows
    /// along the expansion ratio). Errors name the file and the field.
    pub fn from_json(name: &str, text: &str) -> Result<Self, MapError> {
        let v = json::parse(name, text)?;
        json::expect_kind(name, &v, &["turbine_map"])?;
        let er = json::vector(name, &v, "expansion_ratio.values")?;
        if er.first().is_some_and(|&e| e < 1.0) {
            return Err(MapError::new(
                name,
                "expansion_ratio.values",
                "must start at 1 or above",
            ));
        }
        let c0 = json::vector(name, &v, "c0.values")?;
        let phi = json::matrix(name, &v, "flow_coefficient.values")?;
        for (i, r) in phi.iter().enumerate() {
            json::check_range(name, &format!("flow_coefficient.values[{i}]"), r, 0.0, 10.0)?;
        }
        let eta = json::matrix(name, &v, "efficiency.values")?;
        for (i, r) in eta.iter().enumerate() {
            json::check_range(name, &format!("efficiency.values[{i}]"), r, 0.0, 1.0)?;
        }
        let flow = json::table2(name, "flow_coefficient.values", er.clone(), c0.clone(), phi)?;
        let efficiency = json::table2(name, "efficiency.values", er, c0, eta)?;
        Ok(TurbineMap { flow, efficiency })
    }
}

/// One turbine stage: the generic map scaled by wheel diameter and number of
/// parallel units.
#[derive(Debug, Clone, PartialEq)]
pub struct Turbine {
    pub map: TurbineMap,
    /// Wheel diameter D_T, m.
    pub diameter: f64,
    /// Number of turbochargers in parallel N_TC.
    pub parallel: f64,
    /// Gas handled (exhaust).
    pub gas: GasProperties,
}

/// What a turbine does at one operating point.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TurbineFlow {
    /// Total mass flow through all parallel units, kg/s (eq. 14/70).
    pub mass_flow: f64,
    /// Outlet temperature, K (eq. 16/72).
    pub outlet_temperature: f64,
    /// Torque delivered to one rotor, N.m (eq. 15/71).
    pub torque: f64,
    /// Power delivered by one unit, W.
    pub power: f64,
    pub efficiency: f64,
    /// Expansion ratio p_in / p_out.
    pub expansion_ratio: f64,
    /// Tip Mach number.
    pub c0: f64,
    pub flow_coefficient: f64,
}

impl Turbine {
    /// Evaluate the turbine (eqs. 14-16, 70-72).
    #[inline]
    pub fn evaluate(&self, p_in: f64, t_in: f64, p_out: f64, omega: f64) -> TurbineFlow {
        let p_in = p_in.max(P_FLOOR);
        let t_in = t_in.max(T_FLOOR);
        let p_out = p_out.max(P_FLOOR);
        let w = omega.abs();
        let er = p_in / p_out;
        let c0 = w * self.diameter / self.gas.sound_speed(t_in);
        if er <= 1.0 {
            return TurbineFlow {
                outlet_temperature: t_in,
                efficiency: self.map.efficiency.eval(1.0, c0),
                expansion_ratio: er,
                c0,
                ..Default::default()
            };
        }
        let phi = self.map.flow.eval(er, c0);
        let eta = self.map.efficiency.eval(er, c0).clamp(0.0, 1.0);
        let per_unit = phi * self.diameter * self.diameter * p_in / (self.gas.r * t_in).sqrt();
        let drop = 1.0 - er.powf(-self.gas.kappa());
        let power = eta * per_unit * self.gas.cp * t_in * drop;
        TurbineFlow {
            mass_flow: self.parallel * per_unit,
            outlet_temperature: t_in * (1.0 - eta * drop),
            torque: power / w.max(OMEGA_MIN),
            power,
            efficiency: eta,
            expansion_ratio: er,
            c0,
            flow_coefficient: phi,
        }
    }
}
