//! Turbocharger compressor from the generic non-dimensional, surge-normalized
//! map (dissertation section 2.2.1, equations 9-13; Appendix I section 8.2,
//! equations 66-69; chapter 5, equations 51-53).
//!
//! Ports: inlet pressure and temperature, outlet pressure (Pa, K), rotor speed
//! (rad/s) in; mass flow (kg/s, all parallel units together), outlet
//! temperature (K), torque on one rotor (N.m) and power (W) out.
//!
//! Edge behaviour:
//! - `P_idx` (eq. 67) is clamped to [0, 1]; at surge (P_idx = 1) the map's
//!   flow is zero (it rolls off to zero there, section 5.1.3);
//! - beyond surge (PR above PR_surge(c0), a deep surge: a rotor slowing under
//!   a pressurized manifold, after a stall) the gas flows back through the
//!   wheel like a restriction: phi = -`restriction_coefficient`
//!   (PR - PR_surge), no work is done. PR_surge is 1 at rest, so a stopped
//!   rotor lets the volume behind it empty to the inlet pressure. This is an
//!   addition: the maps end at the surge line, and without it the manifold
//!   of a stopped engine kept its boost for ever;
//! - below a pressure ratio of 1 (the engine pulling the compressor outlet
//!   below its inlet) the wheel passes flow like a restriction:
//!   phi = phi(0, c0) + `restriction_coefficient` (1 - PR), no work is done and
//!   the outlet temperature equals the inlet temperature;
//! - speeds are used as |omega|; the torque divides by max(|omega|, `OMEGA_MIN`).

use super::gas::{GasProperties, P_FLOOR, T_FLOOR};
use spool_numerics::json;
use spool_numerics::table::{MapError, Table1D, Table2D};

/// Speed floor used in torque = power / speed, rad/s.
pub const OMEGA_MIN: f64 = 10.0;

/// The generic compressor map: surge line PR_surge(c0) (Table 8-1), mass-flow
/// coefficient and isentropic efficiency on (P_idx, c0) (Tables 8-2, 8-3).
#[derive(Debug, Clone, PartialEq)]
pub struct CompressorMap {
    /// PR_surge(c0).
    pub surge: Table1D,
    /// phi(P_idx, c0), eq. 66.
    pub flow: Table2D,
    /// eta(P_idx, c0).
    pub efficiency: Table2D,
}

impl CompressorMap {
    /// Read a map file (`compressor_map.json` layout: `surge_line.c0.values`,
    /// `surge_line.pr_surge.values`, `p_idx.values`, `c0.values`,
    /// `flow_coefficient.values` and `efficiency.values` with rows along
    /// P_idx). Errors name the file and the field.
    pub fn from_json(name: &str, text: &str) -> Result<Self, MapError> {
        let v = json::parse(name, text)?;
        json::expect_kind(name, &v, &["compressor_map"])?;
        let sc0 = json::vector(name, &v, "surge_line.c0.values")?;
        let spr = json::vector(name, &v, "surge_line.pr_surge.values")?;
        json::check_range(name, "surge_line.pr_surge.values", &spr, 1.0, 100.0)?;
        let surge = json::table1(name, "surge_line", sc0, spr)?;
        let pidx = json::vector(name, &v, "p_idx.values")?;
        let c0 = json::vector(name, &v, "c0.values")?;
        if pidx.first() != Some(&0.0) || pidx.last() != Some(&1.0) {
            return Err(MapError::new(
                name,
                "p_idx.values",
                "must run from 0 to 1 (PR = 1 to surge)",
            ));
        }
        let phi = json::matrix(name, &v, "flow_coefficient.values")?;
        for (i, r) in phi.iter().enumerate() {
            json::check_range(name, &format!("flow_coefficient.values[{i}]"), r, 0.0, 10.0)?;
        }
        let eta = json::matrix(name, &v, "efficiency.values")?;
        for (i, r) in eta.iter().enumerate() {
            json::check_range(name, &format!("efficiency.values[{i}]"), r, 0.01, 1.0)?;
        }
        let flow = json::table2(
            name,
            "flow_coefficient.values",
            pidx.clone(),
            c0.clone(),
            phi,
        )?;
        let efficiency = json::table2(name, "efficiency.values", pidx, c0, eta)?;
        Ok(CompressorMap {
            surge,
            flow,
            efficiency,
        })
    }
}

/// One compressor stage: the generic map scaled by wheel diameter and the
/// number of identical compressors in parallel (eqs. 59, 66).
#[derive(Debug, Clone, PartialEq)]
pub struct Compressor {
    pub map: CompressorMap,
    /// Wheel diameter D_C, m.
    pub diameter: f64,
    /// Number of turbochargers in parallel N_TC (the flow is split among them).
    pub parallel: f64,
    /// Gas handled (air).
    pub gas: GasProperties,
    /// Flow coefficient per unit pressure deficit below PR = 1, and of the
    /// backflow per unit of pressure ratio beyond surge (edge behaviour, see
    /// the module doc), 1.
    pub restriction_coefficient: f64,
}

/// What a compressor does at one operating point.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CompressorFlow {
    /// Total mass flow through all parallel units, kg/s.
    pub mass_flow: f64,
    /// Outlet temperature, K (eq. 12/69).
    pub outlet_temperature: f64,
    /// Torque absorbed from one rotor, N.m (eq. 13/68).
    pub torque: f64,
    /// Power absorbed by one unit, W.
    pub power: f64,
    /// Isentropic efficiency.
    pub efficiency: f64,
    /// Surge-normalized pressure index, eq. 9/67 (clamped to [0, 1]).
    pub p_idx: f64,
    /// Tip Mach number, eq. 10.
    pub c0: f64,
    /// Pressure ratio p_out / p_in.
    pub pressure_ratio: f64,
    /// Mass-flow coefficient, eq. 66.
    pub flow_coefficient: f64,
}

impl Compressor {
    /// Evaluate the compressor (eqs. 9-13, 66-69).
    #[inline]
    pub fn evaluate(&self, p_in: f64, t_in: f64, p_out: f64, omega: f64) -> CompressorFlow {
        let p_in = p_in.max(P_FLOOR);
        let t_in = t_in.max(T_FLOOR);
        let p_out = p_out.max(P_FLOOR);
        let w = omega.abs();
        let pr = p_out / p_in;
        let c0 = w * self.diameter / self.gas.sound_speed(t_in); // eq. 10
        let pr_surge = self.map.surge.eval(c0).max(1.0);
        let k = self.restriction_coefficient;
        let (p_idx, extra) = if pr <= 1.0 {
            (0.0, k * (1.0 - pr))
        } else if pr >= pr_surge {
            (1.0, -k * (pr - pr_surge))
        } else {
            ((pr - 1.0) / (pr_surge - 1.0), 0.0) // eq. 9/67
        };
        let phi = self.map.flow.eval(p_idx, c0) + extra;
        let eta = self.map.efficiency.eval(p_idx, c0).max(0.01);
        let per_unit = phi * self.diameter * self.diameter * p_in / (self.gas.r * t_in).sqrt(); // eq. 11/66
        let mass_flow = self.parallel * per_unit;
        // Work is done on forward flow only: a restriction (PR < 1) and the
        // backflow beyond surge take none.
        let rise = if pr > 1.0 && phi >= 0.0 {
            pr.powf(self.gas.kappa()) - 1.0
        } else {
            0.0
        };
        let outlet_temperature = t_in * (1.0 + rise / eta); // eq. 12/69
        let power = per_unit * self.gas.cp * t_in * rise / eta;
        let torque = power / w.max(OMEGA_MIN); // eq. 13/68
        CompressorFlow {
            mass_flow,
            outlet_temperature,
            torque,
            power,
            efficiency: eta,
            p_idx,
            c0,
            pressure_ratio: pr,
            flow_coefficient: phi,
        }
    }

    /// Rotor speed (rad/s) at which the surge pressure ratio equals
    /// `pr_surge` at inlet temperature `t_in` (bisection on the surge line;
    /// used for initial guesses and sizing).
    pub fn speed_for_surge_ratio(&self, pr_surge: f64, t_in: f64) -> f64 {
        let ax = self.map.surge.axis();
        let (mut lo, mut hi) = (ax.first(), ax.last());
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if self.map.surge.eval(mid) < pr_surge {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi) * self.gas.sound_speed(t_in) / self.diameter
    }
}
