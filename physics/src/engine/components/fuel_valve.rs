//! Natural-gas fuel valve (dissertation section 3.1.2; Appendix II section
//! 9.7, Figure 9-8): the fuel flow follows the measured air flow at a
//! commanded air-fuel ratio, m_f = m_a / AFR_cmd, saturated between zero and a
//! maximum fueling limit. The dissertation identified AFR_cmd = 27.5 from the
//! QSK60G steady-state data.
//!
//! Ports: measured air mass flow (kg/s) in; fuel mass flow (kg/s) out.

/// Constant air-fuel-ratio fuel valve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FuelValve {
    /// Commanded air-fuel ratio AFR_cmd (mass), 1.
    pub air_fuel_ratio: f64,
    /// Maximum fueling limit, kg/s.
    pub fuel_max: f64,
}

/// The valve's output at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FuelValveOutput {
    /// Unsaturated demand m_a / AFR_cmd, kg/s.
    pub demand: f64,
    /// Fuel mass flow after the limits, kg/s.
    pub fuel: f64,
    /// The maximum fueling limit binds.
    pub limited: bool,
}

impl FuelValve {
    /// Fuel for a measured air flow (section 3.1.2); none once the engine
    /// controller has shut the gas off (`shut_off`, a stalled engine).
    #[inline]
    pub fn fuel(&self, air_flow: f64, shut_off: bool) -> FuelValveOutput {
        let demand = air_flow / self.air_fuel_ratio;
        FuelValveOutput {
            demand,
            fuel: if shut_off {
                0.0
            } else {
                demand.clamp(0.0, self.fuel_max)
            },
            limited: !shut_off && demand > self.fuel_max,
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(self.air_fuel_ratio.is_finite() && self.air_fuel_ratio > 1.0) {
            return Err(format!(
                "air_fuel_ratio = {} must be a finite number above 1",
                self.air_fuel_ratio
            ));
        }
        if !(self.fuel_max.is_finite() && self.fuel_max > 0.0) {
            return Err(format!(
                "fuel_max = {} kg/s must be finite and > 0",
                self.fuel_max
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const VALVE: FuelValve = FuelValve {
        air_fuel_ratio: 27.5,
        fuel_max: 0.1,
    };

    #[test]
    fn follows_air_at_the_commanded_ratio_within_limits() {
        let o = VALVE.fuel(2.2, false);
        assert!((o.fuel - 0.08).abs() < 1e-12 && !o.limited);
        let o = VALVE.fuel(5.0, false);
        assert_eq!(o.fuel, 0.1);
        assert!(o.limited);
        assert_eq!(VALVE.fuel(-1.0, false).fuel, 0.0);
    }

    #[test]
    fn passes_no_gas_once_shut_off() {
        let o = VALVE.fuel(2.2, true);
        assert_eq!((o.fuel, o.limited), (0.0, false));
        assert!(
            (o.demand - 0.08).abs() < 1e-12,
            "the demand is still reported"
        );
    }
}
