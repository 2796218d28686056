//! Compressed-air boost (dissertation section 4.4, Figures 4-20 and 4-21,
//! proposed there as future work; an addition): air from a storage tank
//! into the intake manifold through a valve, during a transient.
//!
//! - Tank: a rigid volume V whose air stays at the tank temperature T_t
//!   (isothermal: a steel receiver's walls hold their temperature through a
//!   blowdown of seconds better than an adiabatic expansion assumes, and it
//!   is the simpler bound), p_t = m_t R T_t / V.
//! - Valve: the throttle's orifice (eqs. 29-32, `components::throttle`:
//!   choked, subsonic and laminar flow) with a linear area, from the tank to
//!   the intake manifold, behind a non-return valve: air never flows back
//!   into the tank. As the tank's pressure falls to the manifold's the flow
//!   falls smoothly to zero, so an empty tank stops assisting on its own.
//!
//! Ports: valve command (0..1), tank mass (kg), intake manifold pressure
//! and temperature (Pa, K) in; mass flow into the manifold (kg/s), the tank's
//! pressure (Pa) out.

use serde::Deserialize;
use spool_numerics::json::{Quantity, check_kind, parse_json};
use spool_numerics::table::MapError;
use spool_units::{DIMENSIONLESS, METRE};

use super::gas::GasProperties;
use super::throttle::Throttle;

/// The tank as specified.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AirTank {
    /// Volume V, m^3.
    pub volume: f64,
    /// Pressure at the start, Pa absolute.
    pub initial_pressure: f64,
    /// Temperature T_t of the air in it, K.
    pub temperature: f64,
}

/// The engines' default tank [E]: 0.5 m^3 at 30 bar and 298 K, an engine
/// room's air-start receiver (they are charged to about 30 bar).
pub const DEFAULT_TANK: AirTank = AirTank {
    volume: 0.5,
    initial_pressure: 30e5,
    temperature: 298.15,
};

impl AirTank {
    /// Air mass at pressure `p`, kg.
    #[inline]
    pub fn mass_at(&self, p: f64) -> f64 {
        p * self.volume / (GasProperties::AIR.r * self.temperature)
    }

    /// Pressure of `mass` kg of air in the tank, Pa.
    #[inline]
    pub fn pressure(&self, mass: f64) -> f64 {
        mass.max(0.0) * GasProperties::AIR.r * self.temperature / self.volume
    }

    pub fn validate(&self) -> Result<(), String> {
        for (name, v) in [
            ("volume", self.volume),
            ("initial_pressure", self.initial_pressure),
            ("temperature", self.temperature),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("air tank {name} = {v} must be > 0"));
            }
        }
        Ok(())
    }
}

/// The valve's data, one JSON resource (`gas_air_assist_valve.json`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirValveData {
    /// Bore diameter at full opening, m.
    pub diameter: f64,
    /// Discharge coefficient C_D.
    pub discharge_coefficient: f64,
}

#[derive(Debug, Deserialize)]
struct AirValveFile {
    kind: String,
    diameter: Quantity,
    discharge_coefficient: Quantity,
}

impl AirValveData {
    /// Read from the file's text; errors name the file and the field.
    pub fn from_json(name: &str, text: &str) -> Result<Self, MapError> {
        let bad = |field: &str| {
            let field = field.to_string();
            move |m: String| MapError::new(name, &field, m)
        };
        let f: AirValveFile = parse_json(text, name).map_err(bad("(file)"))?;
        check_kind(name, &f.kind, "valve").map_err(bad("kind"))?;
        let cd = f
            .discharge_coefficient
            .positive_si(name, "discharge_coefficient", DIMENSIONLESS)
            .map_err(bad("discharge_coefficient"))?;
        if cd > 1.0 {
            return Err(MapError::new(
                name,
                "discharge_coefficient",
                format!("{cd} must not exceed 1"),
            ));
        }
        Ok(AirValveData {
            diameter: f
                .diameter
                .positive_si(name, "diameter", METRE)
                .map_err(bad("diameter"))?,
            discharge_coefficient: cd,
        })
    }
}

/// The tank and its valve into the intake manifold.
#[derive(Debug, Clone, PartialEq)]
pub struct AirAssist {
    pub tank: AirTank,
    pub valve: Throttle,
}

/// What the air assist does at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AirAssistFlow {
    /// Air into the intake manifold, kg/s (>= 0: the non-return valve).
    pub mass_flow: f64,
    /// Tank pressure, Pa.
    pub tank_pressure: f64,
}

impl AirAssist {
    pub fn new(tank: AirTank, valve: &AirValveData) -> Result<Self, String> {
        tank.validate()?;
        let valve = Throttle::linear_valve(
            valve.diameter,
            valve.discharge_coefficient,
            GasProperties::AIR,
        )
        .map_err(|m| format!("air assist valve: {m}"))?;
        Ok(AirAssist { tank, valve })
    }

    /// Air in the tank at the start, kg.
    pub fn initial_mass(&self) -> f64 {
        self.tank.mass_at(self.tank.initial_pressure)
    }

    /// The flow at valve command `command` (clamped to [0, 1]; not finite:
    /// shut) with `mass` kg in the tank, into a manifold at (`p2`, `t2`).
    #[inline]
    pub fn evaluate(&self, command: f64, mass: f64, p2: f64, t2: f64) -> AirAssistFlow {
        let tank_pressure = self.tank.pressure(mass);
        let position = if command.is_finite() {
            command.clamp(0.0, 1.0)
        } else {
            0.0
        };
        let mass_flow = if position > 0.0 && tank_pressure > p2 {
            self.valve
                .evaluate(position, tank_pressure, self.tank.temperature, p2, t2)
                .mass_flow
                .max(0.0)
        } else {
            0.0
        };
        AirAssistFlow {
            mass_flow,
            tank_pressure,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn assist() -> AirAssist {
        let valve = AirValveData {
            diameter: 0.05,
            discharge_coefficient: 0.8,
        };
        AirAssist::new(DEFAULT_TANK, &valve).unwrap()
    }

    #[test]
    fn flows_into_the_manifold_only_while_the_tank_is_above_it() {
        let a = assist();
        let m0 = a.initial_mass();
        assert!((a.tank.pressure(m0) - 30e5).abs() < 1e-6);
        let open = a.evaluate(1.0, m0, 1.5e5, 320.0);
        // choked from 30 bar (eq. 30): C_D A p0 sqrt(gamma / (R T0)) (2 / (gamma + 1))^3 = 11.03 kg/s
        assert!((open.mass_flow / 11.03 - 1.0).abs() < 0.01, "{open:?}");
        assert!(a.evaluate(0.5, m0, 1.5e5, 320.0).mass_flow < open.mass_flow);
        assert_eq!(a.evaluate(0.0, m0, 1.5e5, 320.0).mass_flow, 0.0);
        assert_eq!(a.evaluate(f64::NAN, m0, 1.5e5, 320.0).mass_flow, 0.0);
        // an emptied tank (at the manifold's pressure) gives nothing and takes nothing back
        let empty = a.tank.mass_at(1.5e5);
        assert_eq!(a.evaluate(1.0, empty, 1.5e5, 320.0).mass_flow, 0.0);
        assert_eq!(a.evaluate(1.0, empty, 2.0e5, 320.0).mass_flow, 0.0);
        let nearly = a.evaluate(1.0, 1.0001 * empty, 1.5e5, 320.0);
        assert!(nearly.mass_flow > 0.0 && nearly.mass_flow < 0.05 * open.mass_flow);
    }

    #[test]
    fn a_bad_valve_file_names_its_field() {
        let e = AirValveData::from_json(
            "v.json",
            r#"{"kind":"valve","diameter":{"value":-1,"unit":"m"},"discharge_coefficient":{"value":0.8,"unit":"1"}}"#,
        )
        .unwrap_err();
        assert_eq!(e.field, "diameter");
    }
}
