//! Engine friction: a torque linear in speed (dissertation equation 27 and
//! Appendix I section 8.5, after Ferguson & Kirkpatrick figure 6-1), set by the
//! friction power at low idle and at rated speed; linear interpolation and
//! extrapolation between them.

use serde::{Deserialize, Serialize};

/// Linear friction torque tau_F(omega).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LinearFriction {
    /// Friction power at low idle, W.
    pub power_idle: f64,
    /// Low idle speed, rad/s.
    pub speed_idle: f64,
    /// Friction power at rated speed, W.
    pub power_rated: f64,
    /// Rated speed, rad/s.
    pub speed_rated: f64,
}

/// Speed over which the friction torque reverses sign through zero, rad/s.
pub const FRICTION_SMOOTHING: f64 = 1.0;

impl LinearFriction {
    /// Friction torque opposing rotation, N.m: linear through
    /// (omega_idle, P_idle / omega_idle) and (omega_rated, P_rated / omega_rated),
    /// never negative, and taken smoothly through zero at rest
    /// (multiplied by tanh(omega / 1 rad/s)) so it opposes the motion.
    #[inline]
    pub fn torque(&self, omega: f64) -> f64 {
        let ti = self.power_idle / self.speed_idle;
        let tr = self.power_rated / self.speed_rated;
        let w = omega.abs();
        let t = (ti + (tr - ti) * (w - self.speed_idle) / (self.speed_rated - self.speed_idle))
            .max(0.0);
        t * (omega / FRICTION_SMOOTHING).tanh()
    }

    pub fn validate(&self) -> Result<(), String> {
        let ok = [
            self.power_idle,
            self.speed_idle,
            self.power_rated,
            self.speed_rated,
        ]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
            && self.speed_rated > self.speed_idle;
        if ok {
            Ok(())
        } else {
            Err(format!(
                "friction powers and speeds must be positive with rated speed above idle: {self:?}"
            ))
        }
    }
}
