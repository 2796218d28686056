//! Diesel governor (dissertation section 2.2.7, Figure 2-6; Appendix II
//! section 9.5, Figures 9-5 and 9-6): a PID on the speed error whose output is
//! the fuel mass flow, with
//! - an upper limit m_f,max = min(m_a / AFR_min, m_f,tau_max(omega)): the smoke
//!   limit from the measured air flow and the maximum-fueling curve;
//! - a lower limit (zero fuel by default);
//! - clamping anti-windup: the integrator stops while the output is saturated
//!   and the error drives it further into saturation (Simulink's "clamping");
//! - proportional, integral and derivative gains scheduled on load,
//!   [G_P, G_I] = f(L) (the dissertation identified one set below and one above
//!   30 % of maximum torque).
//!
//! The gains are a *held* value: the model samples the schedule at the
//! governor's sample instants (see `GainSchedule::gains`) and holds them, like
//! the engine controller does, so the continuous right-hand side stays smooth.
//! The derivative acts on the measured speed through a first-order filter
//! (state x_d, d x_d / dt = N_f (omega - x_d)), so there is no setpoint kick.
//!
//! The PID with variable saturation limits and clamping anti-windup (Figure
//! 9-5) is [`Pid`], written once: the diesel [`Governor`] drives it with fuel
//! limits, the gas engine's [`ThrottleGovernor`] (section 3.1.1, Figure 3-2;
//! Appendix II section 9.6) with the throttle position limits [0, 1].

use serde::{Deserialize, Serialize};
use spool_numerics::json;
use spool_numerics::table::{MapError, Table1D};

/// PID gains on the speed error (rad/s). Units are the output's per rad/s:
/// for the diesel governor (held between governor samples) kg/s per rad/s,
/// per rad/s per s and per rad/s^2; for the throttle governor 1 (throttle
/// position) per rad/s, per rad/s per s and per rad/s^2.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GovernorGains {
    /// Proportional gain, (output) per (rad/s).
    pub kp: f64,
    /// Integral gain, (output) per (rad/s) per s.
    pub ki: f64,
    /// Derivative gain, (output) per (rad/s^2).
    pub kd: f64,
}

/// PID on the speed error with a filtered derivative on the measured speed,
/// variable saturation limits and clamping anti-windup (Appendix II Figure
/// 9-5). Output units are the caller's (fuel mass flow, throttle position).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Pid {
    /// Derivative filter coefficient N_f, 1/s.
    pub derivative_filter: f64,
}

/// A PID's output at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct PidOutput {
    /// Unsaturated output kp e + x_i - kd d(omega)/dt.
    pub demand: f64,
    /// Output clamped to [lower, upper].
    pub output: f64,
    /// The upper limit binds.
    pub saturated_high: bool,
    /// The lower limit binds.
    pub saturated_low: bool,
    /// The limits the output was clamped to.
    pub lower: f64,
    pub upper: f64,
}

impl Pid {
    /// Derivative of the measured speed from the filter state, rad/s^2.
    #[inline]
    pub fn speed_derivative(&self, speed: f64, filter_state: f64) -> f64 {
        self.derivative_filter * (speed - filter_state)
    }

    /// Output with the limits applied (the upper limit wins if they cross).
    /// `error` = setpoint - speed (rad/s).
    #[inline]
    #[allow(clippy::too_many_arguments)]
    pub fn output(
        &self,
        gains: &GovernorGains,
        error: f64,
        integrator: f64,
        speed: f64,
        filter_state: f64,
        lower: f64,
        upper: f64,
    ) -> PidOutput {
        let demand =
            gains.kp * error + integrator - gains.kd * self.speed_derivative(speed, filter_state);
        let saturated_high = demand >= upper;
        let saturated_low = !saturated_high && demand <= lower;
        PidOutput {
            demand,
            output: demand.clamp(lower, upper),
            saturated_high,
            saturated_low,
            lower,
            upper,
        }
    }

    /// Integrator rate with clamping anti-windup: zero while the output is
    /// saturated and the error drives it further into saturation. The rate
    /// fades out smoothly over the last 0.1 % of the output range before the
    /// limit, so that an integrator held at a limit does not make the
    /// right-hand side switch on and off (a sliding mode the solver would
    /// chase with vanishing steps).
    #[inline]
    pub fn integrator_rate(&self, gains: &GovernorGains, error: f64, out: &PidOutput) -> f64 {
        let rate = gains.ki * error;
        let band = 1e-3 * (out.upper - out.lower).abs().max(1e-12);
        let into = if rate > 0.0 {
            (out.demand - (out.upper - band)) / band
        } else if rate < 0.0 {
            ((out.lower + band) - out.demand) / band
        } else {
            0.0
        };
        let x = into.clamp(0.0, 1.0);
        rate * (1.0 - x * x * (3.0 - 2.0 * x))
    }

    /// Derivative-filter state rate, rad/s^2.
    #[inline]
    pub fn filter_rate(&self, speed: f64, filter_state: f64) -> f64 {
        self.speed_derivative(speed, filter_state)
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(self.derivative_filter.is_finite() && self.derivative_filter > 0.0) {
            return Err(format!(
                "derivative_filter = {} must be finite and > 0",
                self.derivative_filter
            ));
        }
        Ok(())
    }
}

/// The gas engine's speed governor (section 3.1.1, Figure 3-2; Appendix II
/// section 9.6): the [`Pid`] on the speed error whose output is the throttle
/// position, saturated to [0, 1] (closed .. wide open) with clamping
/// anti-windup. Its gains are fixed parameters (continuous in the state, no
/// sampling), so the right-hand side needs no governor period.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThrottleGovernor {
    pub pid: Pid,
    /// Gains, 1 per rad/s (per rad/s per s, per rad/s^2).
    pub gains: GovernorGains,
}

impl ThrottleGovernor {
    /// Throttle position command in [0, 1]; `error` = setpoint - speed.
    #[inline]
    pub fn output(&self, error: f64, integrator: f64, speed: f64, filter_state: f64) -> PidOutput {
        self.pid.output(
            &self.gains,
            error,
            integrator,
            speed,
            filter_state,
            0.0,
            1.0,
        )
    }

    /// Integrator rate, 1/s (clamping anti-windup).
    #[inline]
    pub fn integrator_rate(&self, error: f64, out: &PidOutput) -> f64 {
        self.pid.integrator_rate(&self.gains, error, out)
    }

    /// Derivative-filter state rate, rad/s^2.
    #[inline]
    pub fn filter_rate(&self, speed: f64, filter_state: f64) -> f64 {
        self.pid.filter_rate(speed, filter_state)
    }

    pub fn validate(&self) -> Result<(), String> {
        self.pid.validate()?;
        let g = self.gains;
        for (n, v) in [("kp", g.kp), ("kd", g.kd)] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!(
                    "throttle governor {n} = {v} must be finite and >= 0"
                ));
            }
        }
        if !(g.ki.is_finite() && g.ki > 0.0) {
            return Err(format!(
                "throttle governor ki = {} must be finite and > 0 (a steady state needs integral action)",
                g.ki
            ));
        }
        Ok(())
    }
}

/// Gains against load (piecewise linear, clamped at the ends).
#[derive(Debug, Clone, PartialEq)]
pub struct GainSchedule {
    kp: Table1D,
    ki: Table1D,
    kd: Table1D,
}

impl GainSchedule {
    /// Read a `gain_schedule` file: `load.values`, `kp.values`, `ki.values`,
    /// `kd.values` (units kg/s per rad/s, per rad/s per s, per rad/s^2). Gains
    /// must be non-negative; `ki` must be positive (a steady state needs
    /// integral action).
    pub fn from_json(name: &str, text: &str) -> Result<Self, MapError> {
        let v = json::parse(name, text)?;
        json::expect_kind(name, &v, &["gain_schedule"])?;
        let load = json::vector(name, &v, "load.values")?;
        let kp = json::vector(name, &v, "kp.values")?;
        let ki = json::vector(name, &v, "ki.values")?;
        let kd = json::vector(name, &v, "kd.values")?;
        json::check_range(name, "kp.values", &kp, 0.0, 1e3)?;
        json::check_range(name, "ki.values", &ki, 1e-12, 1e3)?;
        json::check_range(name, "kd.values", &kd, 0.0, 1e3)?;
        Ok(GainSchedule {
            kp: json::table1(name, "kp.values", load.clone(), kp)?,
            ki: json::table1(name, "ki.values", load.clone(), ki)?,
            kd: json::table1(name, "kd.values", load, kd)?,
        })
    }

    /// Every gain times `k` (the same schedule for an engine with `k` times
    /// the torque, `engine::series`).
    pub fn scaled(&self, k: f64) -> GainSchedule {
        GainSchedule {
            kp: self.kp.mapped(|_, g| k * g),
            ki: self.ki.mapped(|_, g| k * g),
            kd: self.kd.mapped(|_, g| k * g),
        }
    }

    /// Gains at load `load` (clamped to the schedule's range).
    pub fn gains(&self, load: f64) -> GovernorGains {
        GovernorGains {
            kp: self.kp.eval(load),
            ki: self.ki.eval(load),
            kd: self.kd.eval(load),
        }
    }
}

/// Governor parameters that are not scheduled.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Governor {
    /// Minimum air-fuel ratio R_min of the smoke limit, 1.
    pub afr_min: f64,
    /// Lower fuel limit, kg/s.
    pub fuel_min: f64,
    /// Derivative filter coefficient N_f, 1/s.
    pub derivative_filter: f64,
}

/// The fuel limits at one instant, kg/s.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct FuelLimits {
    /// Smoke limit m_a / AFR_min.
    pub smoke: f64,
    /// Maximum-fueling curve at the current speed.
    pub max_fueling: f64,
    /// min(smoke, max_fueling), never below the lower limit.
    pub upper: f64,
    /// Lower limit.
    pub lower: f64,
}

/// The governor's output at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct GovernorOutput {
    /// Unsaturated PID output, kg/s.
    pub demand: f64,
    /// Fuel mass flow after the limits, kg/s.
    pub fuel: f64,
    /// The upper limit binds.
    pub saturated_high: bool,
    /// The lower limit binds.
    pub saturated_low: bool,
    /// The smoke limit is the binding upper limit.
    pub smoke_limited: bool,
    /// The fuel limits the output was clamped to, kg/s.
    pub lower: f64,
    pub upper: f64,
}

impl Governor {
    fn pid(&self) -> Pid {
        Pid {
            derivative_filter: self.derivative_filter,
        }
    }

    /// Upper and lower fuel limits (section 2.2.7).
    #[inline]
    pub fn limits(&self, air_flow: f64, max_fueling: f64) -> FuelLimits {
        let smoke = air_flow.max(0.0) / self.afr_min;
        let upper = smoke.min(max_fueling).max(self.fuel_min);
        FuelLimits {
            smoke,
            max_fueling,
            upper,
            lower: self.fuel_min,
        }
    }

    /// Derivative of the measured speed from the filter state, rad/s^2.
    #[inline]
    pub fn speed_derivative(&self, speed: f64, filter_state: f64) -> f64 {
        self.pid().speed_derivative(speed, filter_state)
    }

    /// PID output with the limits applied. `error` = setpoint - speed (rad/s).
    #[inline]
    pub fn output(
        &self,
        gains: &GovernorGains,
        error: f64,
        integrator: f64,
        speed: f64,
        filter_state: f64,
        limits: &FuelLimits,
    ) -> GovernorOutput {
        let o = self.pid().output(
            gains,
            error,
            integrator,
            speed,
            filter_state,
            limits.lower,
            limits.upper,
        );
        GovernorOutput {
            demand: o.demand,
            fuel: o.output,
            saturated_high: o.saturated_high,
            saturated_low: o.saturated_low,
            smoke_limited: o.saturated_high
                && limits.smoke <= limits.max_fueling
                && limits.smoke > limits.lower,
            lower: o.lower,
            upper: o.upper,
        }
    }

    /// Integrator rate with clamping anti-windup, kg/s per s.
    #[inline]
    pub fn integrator_rate(&self, gains: &GovernorGains, error: f64, out: &GovernorOutput) -> f64 {
        let o = PidOutput {
            demand: out.demand,
            output: out.fuel,
            saturated_high: out.saturated_high,
            saturated_low: out.saturated_low,
            lower: out.lower,
            upper: out.upper,
        };
        self.pid().integrator_rate(gains, error, &o)
    }

    /// Derivative-filter state rate, rad/s^2.
    #[inline]
    pub fn filter_rate(&self, speed: f64, filter_state: f64) -> f64 {
        self.pid().filter_rate(speed, filter_state)
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(self.afr_min.is_finite() && self.afr_min > 1.0) {
            return Err(format!(
                "afr_min = {} must be a finite number above 1",
                self.afr_min
            ));
        }
        if !(self.fuel_min.is_finite() && self.fuel_min >= 0.0) {
            return Err(format!(
                "fuel_min = {} must be finite and >= 0",
                self.fuel_min
            ));
        }
        self.pid().validate()
    }
}
