//! The transfer-function diesel of power-system studies (dissertation Figure
//! 2-1: the SimPowerSystems Diesel Engine Governor, after Yeager & Willis
//! 1993), the baseline of Table 2-3.
//!
//! The per-unit speed error e = (omega_ref - omega) / omega_set (the
//! reference with its droop is the caller's, `components::speed_reference`)
//! drives the electric control box (1 + T3 s) / (1 + T1 s + T1 T2
//! s^2) and the actuator K (1 + T4 s) / (s (1 + T5 s)(1 + T6 s)), whose
//! integrator (the per-unit torque) is clamped to its limits (clamping
//! anti-windup). After the engine's dead time the per-unit torque times the
//! maximum torque acts on the crankshaft (the delay line is
//! `components::dead_time`; the crankshaft is the caller's).
//!
//! States: control box (x1, x2), actuator lead-lag (x3, x4), the actuator
//! integrator (per-unit torque) and the crankshaft speed.

/// Index of the per-unit torque (the actuator integrator) in the state.
pub const X_TORQUE: usize = 4;
/// Index of the crankshaft speed in the state.
pub const X_SPEED: usize = 5;
/// Number of states.
pub const DIM: usize = 6;

/// The governor, actuator and torque limit (the default is all zeros: the
/// FMU fills every field from its parameters).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SimplifiedGovernor {
    /// Torque of 1 per unit, N.m.
    pub max_torque: f64,
    /// Actuator gain K, per-unit torque per second per per-unit speed error.
    pub gain: f64,
    /// Time constants T1 .. T6, s.
    pub t: [f64; 6],
    /// Limits of the actuator integrator, per unit.
    pub limit_max: f64,
    pub limit_min: f64,
}

impl SimplifiedGovernor {
    /// The per-unit torque demand at the integrator, within its limits.
    #[inline]
    pub fn torque_pu(&self, y: &[f64]) -> f64 {
        y[X_TORQUE].clamp(self.limit_min, self.limit_max)
    }

    /// Every state at the steady point of `speed` and `load_torque`; a load
    /// outside the torque limits has none.
    pub fn steady_state(&self, speed: f64, load_torque: f64) -> Result<[f64; DIM], String> {
        let load_pu = load_torque / self.max_torque;
        if load_pu > self.limit_max || load_pu < self.limit_min {
            return Err(format!(
                "the load is outside the engine's torque range [{:.1}, {:.1}] N.m \
                 (torque_limit_min/max times max_torque)",
                self.limit_min * self.max_torque,
                self.limit_max * self.max_torque
            ));
        }
        let mut y = [0.0; DIM];
        y[X_TORQUE] = load_pu;
        y[X_SPEED] = speed;
        Ok(y)
    }

    /// The rates of the governor's states (all but the crankshaft's) at
    /// crankshaft speed `speed`, regulating to `reference` (per unit of
    /// `speed_setpoint`).
    pub fn rates(
        &self,
        y: &[f64],
        reference: f64,
        speed_setpoint: f64,
        speed: f64,
        dy: &mut [f64],
    ) {
        let [t1, t2, t3, t4, t5, t6] = self.t;
        let e = (reference - speed) / speed_setpoint;
        let u1 = y[0] + t3 * y[1];
        let u2 = y[2] + t4 * y[3];
        dy[0] = y[1];
        dy[1] = (e - y[0] - t1 * y[1]) / (t1 * t2);
        dy[2] = y[3];
        dy[3] = (u1 - y[2] - (t5 + t6) * y[3]) / (t5 * t6);
        let di = self.gain * u2;
        // Clamping anti-windup: the integrator stops at its limits.
        dy[X_TORQUE] = if (y[X_TORQUE] >= self.limit_max && di > 0.0)
            || (y[X_TORQUE] <= self.limit_min && di < 0.0)
        {
            0.0
        } else {
            di
        };
    }
}
