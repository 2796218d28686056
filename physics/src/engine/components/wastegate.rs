//! Wastegate: a turbine bypass valve and its boost controller, for the gas
//! engine's throttled intake (an addition to dissertation section 3.1, which
//! does not describe how the boost is controlled; see `GasParams` for the
//! modelling choice).
//!
//! - Valve: a variable-area pneumatic orifice from the exhaust manifold to the
//!   turbine train's outlet (the stack at ambient pressure), in parallel with
//!   the turbine(s). It is the throttle's orifice (`components::throttle`,
//!   eqs. 29-32: choked, subsonic and laminar regimes, constant discharge
//!   coefficient) with exhaust-gas properties and an open area linear in the
//!   position (`Throttle::linear_valve`).
//! - Controller: a PI on the throttle pressure ratio r = p_2 / p_1 (intake
//!   manifold over compressor outlet), output the valve position saturated to
//!   [0, 1] (0 closed .. 1 wide open), with the shared [`Pid`]'s clamping
//!   anti-windup. The error is e = r_set - r: while the throttle drops more
//!   than the margin 1 - r_set the valve opens, the turbine loses flow and the
//!   compressor outlet falls to just above the intake manifold. Its
//!   integrator x_wg is a state of the plant (d x_wg / dt = k_i e, frozen
//!   while saturated and driven further into saturation).
//!
//! Ports: position command in (from the controller), exhaust manifold
//! pressure and temperature, outlet pressure (Pa, K); bypass mass flow (kg/s,
//! negative when the outlet pressure is the higher one) out.

use super::gas::GasProperties;
use super::governor::{GovernorGains, Pid, PidOutput};
use super::throttle::{Throttle, ThrottleFlow};

/// The boost controller: PI on the throttle pressure ratio p_2 / p_1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoostController {
    /// Setpoint r_set of p_2 / p_1, in (0, 1): 1 - r_set is the throttle
    /// pressure-drop margin the controller holds while the valve is open.
    pub pressure_ratio_setpoint: f64,
    /// Proportional gain, valve position per unit pressure ratio.
    pub kp: f64,
    /// Integral gain, valve position per unit pressure ratio per s.
    pub ki: f64,
    /// Override gain k_o: pressure-ratio error per unit of the speed
    /// governor's throttle demand beyond wide open. Split range: once the
    /// throttle has no more to give, more air can only come from more
    /// boost, so the demand the throttle cannot meet closes the valve
    /// through this controller's own integrator. 0 disables it.
    pub override_gain: f64,
}

impl BoostController {
    fn gains(&self) -> GovernorGains {
        GovernorGains {
            kp: self.kp,
            ki: self.ki,
            kd: 0.0,
        }
    }

    /// The shared PID without its derivative path (the filter constant only
    /// has to be valid; kd = 0).
    const PID: Pid = Pid {
        derivative_filter: 1.0,
    };

    /// Error e = r_set - p_2 / p_1 - k_o max(0, u - 1) (positive: the
    /// throttle drops more than the margin, open the valve), with u the
    /// speed governor's unsaturated throttle demand.
    #[inline]
    pub fn error(&self, p1: f64, p2: f64, throttle_demand: f64) -> f64 {
        self.pressure_ratio_setpoint
            - p2 / p1
            - self.override_gain * (throttle_demand - 1.0).max(0.0)
    }

    /// Valve position command in [0, 1] from the error and the integrator.
    #[inline]
    pub fn output(&self, error: f64, integrator: f64) -> PidOutput {
        Self::PID.output(&self.gains(), error, integrator, 0.0, 0.0, 0.0, 1.0)
    }

    /// Integrator rate with clamping anti-windup, 1/s.
    #[inline]
    pub fn integrator_rate(&self, error: f64, out: &PidOutput) -> f64 {
        Self::PID.integrator_rate(&self.gains(), error, out)
    }

    pub fn validate(&self) -> Result<(), String> {
        let r = self.pressure_ratio_setpoint;
        if !(r.is_finite() && r > 0.0 && r < 1.0) {
            return Err(format!(
                "boost pressure-ratio setpoint {r} must lie in (0, 1)"
            ));
        }
        if !(self.kp.is_finite() && self.kp >= 0.0) {
            return Err(format!("boost controller kp = {} must be >= 0", self.kp));
        }
        if !(self.override_gain.is_finite() && self.override_gain >= 0.0) {
            return Err(format!(
                "boost override gain = {} must be >= 0",
                self.override_gain
            ));
        }
        if !(self.ki.is_finite() && self.ki > 0.0) {
            return Err(format!(
                "boost controller ki = {} must be > 0 (a steady state needs integral action)",
                self.ki
            ));
        }
        Ok(())
    }
}

/// The turbine bypass valve with its controller.
#[derive(Debug, Clone, PartialEq)]
pub struct Wastegate {
    /// The orifice (eqs. 29-32) with exhaust-gas properties.
    pub valve: Throttle,
    pub controller: BoostController,
}

/// What the wastegate does at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WastegateFlow {
    /// Controller output (position, demand, saturation flags).
    pub command: PidOutput,
    /// Controller error r_set - p_2 / p_1.
    pub error: f64,
    /// Flow through the valve.
    pub flow: ThrottleFlow,
}

impl Wastegate {
    /// A valve of equivalent bore `diameter` (m; all parallel units together)
    /// with discharge coefficient `discharge_coefficient` passing `gas`.
    pub fn new(
        diameter: f64,
        discharge_coefficient: f64,
        gas: GasProperties,
        controller: BoostController,
    ) -> Result<Self, String> {
        let valve = Throttle::linear_valve(diameter, discharge_coefficient, gas)
            .map_err(|m| format!("wastegate: {m}"))?;
        controller.validate()?;
        Ok(Wastegate { valve, controller })
    }

    /// Controller and valve at compressor outlet `p1`, intake manifold `p2`,
    /// integrator `x_wg`, the speed governor's throttle demand, exhaust
    /// manifold (`p3`, `t3`) and outlet (`p_out`, `t_out`).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn evaluate(
        &self,
        p1: f64,
        p2: f64,
        x_wg: f64,
        throttle_demand: f64,
        p3: f64,
        t3: f64,
        p_out: f64,
        t_out: f64,
    ) -> WastegateFlow {
        let error = self.controller.error(p1, p2, throttle_demand);
        let command = self.controller.output(error, x_wg);
        let flow = if command.output > 0.0 {
            self.valve.evaluate(command.output, p3, t3, p_out, t_out)
        } else {
            ThrottleFlow {
                upstream_temperature: t3,
                pressure_ratio: 1.0,
                ..Default::default()
            }
        };
        WastegateFlow {
            command,
            error,
            flow,
        }
    }

    /// Integrator rate, 1/s.
    #[inline]
    pub fn integrator_rate(&self, f: &WastegateFlow) -> f64 {
        self.controller.integrator_rate(f.error, &f.command)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn gate() -> Wastegate {
        Wastegate::new(
            0.05,
            0.8,
            GasProperties::EXHAUST,
            BoostController {
                pressure_ratio_setpoint: 0.95,
                kp: 2.0,
                ki: 1.0,
                override_gain: 4.0,
            },
        )
        .unwrap()
    }

    #[test]
    fn opens_on_a_large_throttle_drop_and_shuts_on_a_small_one() {
        let g = gate();
        let open = g.evaluate(2.0e5, 1.5e5, 0.2, 0.5, 2.0e5, 800.0, 1.0e5, 298.0);
        assert!(open.error > 0.0 && open.command.output > 0.2 && open.flow.mass_flow > 0.0);
        assert!(g.integrator_rate(&open) > 0.0);
        let shut = g.evaluate(2.0e5, 1.99e5, 0.0, 0.5, 2.0e5, 800.0, 1.0e5, 298.0);
        assert_eq!(shut.command.output, 0.0);
        assert_eq!(shut.flow.mass_flow, 0.0);
        assert!(shut.command.saturated_low);
        assert_eq!(g.integrator_rate(&shut), 0.0, "clamping anti-windup");
    }

    #[test]
    fn a_throttle_demand_beyond_wide_open_closes_the_valve() {
        let g = gate();
        let at = |demand| g.evaluate(2.0e5, 1.5e5, 0.8, demand, 2.0e5, 800.0, 1.0e5, 298.0);
        // within the throttle's range the override does nothing
        assert_eq!(at(0.5), at(1.0));
        // beyond it the error falls by k_o (u - 1): the valve closes and so does its integrator
        let beyond = at(1.1);
        assert!((at(1.0).error - beyond.error - 4.0 * 0.1).abs() < 1e-12);
        assert!(beyond.command.output < at(1.0).command.output);
        assert!(g.integrator_rate(&beyond) < 0.0);
    }
}
