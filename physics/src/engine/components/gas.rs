//! Ideal-gas properties (perfect gas, constant specific heats).
//!
//! The dissertation propagates constant gas properties through each pneumatic
//! network and splits the combustor so that intake and exhaust can differ
//! (Appendix II, section 9.4). Values: Wahlstrom & Eriksson's open diesel-engine
//! model (air R 287, cp 1011; exhaust R 286, cp 1332).

use serde::{Deserialize, Serialize};

/// Constant properties of one gas.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GasProperties {
    /// Specific gas constant R, J/(kg K).
    pub r: f64,
    /// Specific heat at constant pressure c_p, J/(kg K).
    pub cp: f64,
}

impl GasProperties {
    /// Air: R = 287, c_p = 1011 J/(kg K) (gamma = 1.396).
    pub const AIR: GasProperties = GasProperties {
        r: 287.0,
        cp: 1011.0,
    };
    /// Diesel exhaust: R = 286, c_p = 1332 J/(kg K) (gamma = 1.273).
    pub const EXHAUST: GasProperties = GasProperties {
        r: 286.0,
        cp: 1332.0,
    };

    /// Specific heat at constant volume c_v = c_p - R, J/(kg K).
    pub fn cv(&self) -> f64 {
        self.cp - self.r
    }

    /// Ratio of specific heats gamma = c_p / c_v.
    pub fn gamma(&self) -> f64 {
        self.cp / self.cv()
    }

    /// Isentropic exponent (gamma - 1) / gamma = R / c_p.
    pub fn kappa(&self) -> f64 {
        self.r / self.cp
    }

    /// Speed of sound sqrt(gamma R T), m/s (temperature floored at 1 K).
    pub fn sound_speed(&self, t: f64) -> f64 {
        (self.gamma() * self.r * t.max(1.0)).sqrt()
    }

    /// Check the properties are physical (R > 0, c_p > R).
    pub fn validate(&self) -> Result<(), String> {
        if !(self.r.is_finite() && self.cp.is_finite() && self.r > 0.0 && self.cp > self.r) {
            return Err(format!(
                "gas properties R = {} and cp = {} must be finite with 0 < R < cp",
                self.r, self.cp
            ));
        }
        Ok(())
    }
}

/// Lower bound on temperatures used inside square roots and divisions, K.
pub const T_FLOOR: f64 = 50.0;
/// Lower bound on pressures used inside divisions, Pa.
pub const P_FLOOR: f64 = 100.0;
