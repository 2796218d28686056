//! Combustion and torque production (dissertation section 2.2.6, equations
//! 21-26; Appendix I sections 8.4 and 8.5, equations 73-75): the combustor
//! intake (speed-density air flow) and the combustor exhaust (exhaust flow and
//! temperature, indicated torque), and the speed/load maps they read.
//!
//! Load L is brake torque over the maximum torque at the current speed
//! (eqs. 21-22); the maps are indexed by speed and load and clamp at their
//! edges (a load below the first breakpoint reads the first row, and so on).

use super::gas::{GasProperties, T_FLOOR};
use spool_numerics::json;
use spool_numerics::table::{MapError, Table1D, Table2D};
use spool_units::{RAD_PER_S, Unit};
use std::f64::consts::PI;

/// A map indexed by engine speed (rad/s) and load (1), e.g. Tables 8-6 to 8-8.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedLoadMap {
    table: Table2D, // rows: load, columns: speed (rad/s)
}

impl SpeedLoadMap {
    /// Read a `speed_load_map` file: `speed.unit` (`rpm` or `rad/s`),
    /// `speed.values`, `load.values`, `values.unit` (checked against
    /// `value_units`), `values.data` with rows along load. Values must lie in
    /// [lo, hi].
    pub fn from_json(
        name: &str,
        text: &str,
        value_units: &[&str],
        lo: f64,
        hi: f64,
    ) -> Result<Self, MapError> {
        let v = json::parse(name, text)?;
        json::expect_kind(name, &v, &["speed_load_map"])?;
        let su = json::string(name, &v, "speed.unit")?;
        let f = json::unit_factor(name, "speed.unit", &su, RAD_PER_S)?;
        let speed: Vec<f64> = json::vector(name, &v, "speed.values")?
            .iter()
            .map(|s| s * f)
            .collect();
        let load = json::vector(name, &v, "load.values")?;
        let vu = json::string(name, &v, "values.unit")?;
        if !value_units.contains(&vu.as_str()) {
            return Err(MapError::new(
                name,
                "values.unit",
                format!("is `{vu}`, expected one of {value_units:?}"),
            ));
        }
        let data = json::matrix(name, &v, "values.data")?;
        for (i, r) in data.iter().enumerate() {
            json::check_range(name, &format!("values.data[{i}]"), r, lo, hi)?;
        }
        Ok(SpeedLoadMap {
            table: json::table2(name, "values.data", load, speed, data)?,
        })
    }

    /// Value at engine speed `omega` (rad/s) and load `load` (clamped).
    #[inline]
    pub fn eval(&self, omega: f64, load: f64) -> f64 {
        self.table.eval(load, omega)
    }

    pub fn table(&self) -> &Table2D {
        &self.table
    }
}

/// A curve against engine speed, e.g. the maximum torque (Table 8-9) or the
/// maximum fueling of the governor.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedCurve {
    table: Table1D, // speed in rad/s
}

impl SpeedCurve {
    /// Read a `curve` file: `speed.unit`, `speed.values`, `values.unit`,
    /// `values.data` in `unit` or one of its display units. Values must lie
    /// in [lo, hi] after conversion.
    pub fn from_json(
        name: &str,
        text: &str,
        unit: Unit,
        lo: f64,
        hi: f64,
    ) -> Result<Self, MapError> {
        let v = json::parse(name, text)?;
        json::expect_kind(name, &v, &["curve"])?;
        let su = json::string(name, &v, "speed.unit")?;
        let f = json::unit_factor(name, "speed.unit", &su, RAD_PER_S)?;
        let speed: Vec<f64> = json::vector(name, &v, "speed.values")?
            .iter()
            .map(|s| s * f)
            .collect();
        let vu = json::string(name, &v, "values.unit")?;
        let g = json::unit_factor(name, "values.unit", &vu, unit)?;
        let data: Vec<f64> = json::vector(name, &v, "values.data")?
            .iter()
            .map(|x| x * g)
            .collect();
        json::check_range(name, "values.data", &data, lo, hi)?;
        Ok(SpeedCurve {
            table: json::table1(name, "values.data", speed, data)?,
        })
    }

    /// Value at engine speed `omega`, rad/s (clamped to the curve's range).
    #[inline]
    pub fn eval(&self, omega: f64) -> f64 {
        self.table.eval(omega)
    }

    pub fn table(&self) -> &Table1D {
        &self.table
    }

    /// The same speed axis with each value replaced by `f(omega, value)`
    /// (an engine of another size, `engine::series`).
    pub fn mapped(&self, f: impl Fn(f64, f64) -> f64) -> SpeedCurve {
        SpeedCurve {
            table: self.table.mapped(f),
        }
    }
}

/// Combustor intake: the engine as a volumetric pump (Appendix I 8.4).
#[derive(Debug, Clone, PartialEq)]
pub struct CombustorIntake {
    /// Total displacement N_c V_d, m^3.
    pub displacement: f64,
    /// Crank revolutions per cycle n (2 for a four-stroke).
    pub revolutions_per_cycle: f64,
    /// Volumetric efficiency eta_v(N, L) (Table 8-6).
    pub volumetric_efficiency: SpeedLoadMap,
}

impl CombustorIntake {
    /// Air mass flow into the cylinders, kg/s:
    /// m_a = eta_v rho N_c V_d omega / (2 pi n) (eq. 73; eq. 23 with N in rpm).
    /// Zero at and below zero speed (no reverse pumping).
    #[inline]
    pub fn air_mass_flow(&self, density: f64, omega: f64, load: f64) -> f64 {
        let w = omega.max(0.0);
        let ev = self.volumetric_efficiency.eval(w, load);
        ev * density.max(0.0) * self.displacement * w / (2.0 * PI * self.revolutions_per_cycle)
    }

    /// The manifold pressure at which the cylinders draw `air` kg/s at
    /// `omega`, `load` and manifold temperature `temperature` (eq. 73
    /// inverted, the density taken as air's): a starting guess of the boost.
    pub fn manifold_pressure_for(&self, air: f64, omega: f64, load: f64, temperature: f64) -> f64 {
        let ev = self.volumetric_efficiency.eval(omega, load);
        let per_pascal = ev * self.displacement * omega
            / (2.0 * PI * self.revolutions_per_cycle)
            / (GasProperties::AIR.r * temperature);
        air / per_pascal.max(1e-9)
    }
}

/// Combustor exhaust: exhaust flow and temperature and the indicated torque
/// (Appendix I 8.5).
#[derive(Debug, Clone, PartialEq)]
pub struct CombustorExhaust {
    /// Lower heating value of the fuel, J/kg.
    pub lhv: f64,
    /// Indicated thermal efficiency eta_th(N, L) (Table 8-8).
    pub thermal_efficiency: SpeedLoadMap,
    /// Exhaust temperature T_exh(N, L), K (Table 8-7).
    pub exhaust_temperature: SpeedLoadMap,
    /// Speed below which the torque divides by this floor instead, rad/s.
    pub speed_floor: f64,
}

impl CombustorExhaust {
    /// Exhaust mass flow m_exh = m_a + m_f (eqs. 25, 74), kg/s.
    #[inline]
    pub fn exhaust_mass_flow(&self, air: f64, fuel: f64) -> f64 {
        air + fuel
    }

    /// Exhaust temperature at speed and load, K (Table 8-7, eq. 75).
    #[inline]
    pub fn exhaust_temperature(&self, omega: f64, load: f64) -> f64 {
        self.exhaust_temperature
            .eval(omega.abs(), load)
            .max(T_FLOOR)
    }

    /// Indicated torque tau_S = eta_th m_f LHV / omega (eq. 26), N.m; the
    /// speed is floored at `speed_floor` so the torque stays finite at rest.
    #[inline]
    pub fn indicated_torque(&self, fuel: f64, omega: f64, load: f64) -> f64 {
        let eta = self.thermal_efficiency.eval(omega.abs(), load);
        eta * fuel * self.lhv / omega.abs().max(self.speed_floor)
    }

    /// The fuel flow, kg/s, that yields `torque` at `omega` and `load` by the
    /// thermal-efficiency map (eq. 26 inverted): a starting guess of the
    /// fuel.
    pub fn fuel_for(&self, torque: f64, omega: f64, load: f64) -> f64 {
        let eta = self.thermal_efficiency.eval(omega, load);
        torque * omega / (eta * self.lhv)
    }
}

/// Engine load L = tau_B / tau_max(N) (eqs. 21-22).
#[inline]
pub fn load_fraction(brake_torque: f64, max_torque: f64) -> f64 {
    brake_torque / max_torque.max(1.0)
}

/// Air-fuel ratio m_a / m_f, capped at 1000 (and 1000 with the fuel cut) so
/// it stays finite and plottable.
#[inline]
pub fn air_fuel_ratio(air: f64, fuel: f64) -> f64 {
    if fuel > 1e-9 {
        (air / fuel).min(1000.0)
    } else {
        1000.0
    }
}
