//! The governor's speed reference with droop and an external bias (the
//! genset fleet issue; not in the dissertation, whose engines are all
//! isochronous): omega_ref = omega_set + omega_bias - droop omega_rated L,
//! with L the load fraction the governor estimates. Droop makes parallel
//! units share a load in inverse proportion to their droops; the bias is
//! what a load-sharing line or a secondary frequency control adds.

/// A speed reference at one instant. Speeds in rad/s, droop as a fraction
/// of rated speed per unit of load.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct SpeedReference {
    pub setpoint: f64,
    pub bias: f64,
    pub droop: f64,
    pub rated_speed: f64,
}

/// Fixed-point passes for the steady speed: the droop term changes with
/// speed only through the load fraction's maximum torque, a contraction by
/// the droop (at most 0.1) per pass.
const STEADY_PASSES: usize = 30;

impl SpeedReference {
    /// The reference at load fraction `load`, rad/s.
    #[inline]
    pub fn at(&self, load: f64) -> f64 {
        self.setpoint + self.bias - self.droop * self.rated_speed * load
    }

    /// The speed at which an integrating governor settles: the reference at
    /// the load fraction there, `load_at(speed)`.
    pub fn steady_speed(&self, load_at: impl Fn(f64) -> f64) -> f64 {
        let mut w = self.at(0.0);
        if self.droop == 0.0 {
            return w;
        }
        for _ in 0..STEADY_PASSES {
            w = self.at(load_at(w));
        }
        w
    }
}

/// The governor's estimate of its load fraction: a first-order filter, as an
/// engine controller filters the load it schedules gains or droops on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoadEstimate {
    /// Filter time constant, s.
    pub time_constant: f64,
}

impl LoadEstimate {
    /// d(estimate)/dt at load fraction `load`, 1/s.
    #[inline]
    pub fn rate(&self, load: f64, estimate: f64) -> f64 {
        (load - estimate) / self.time_constant
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn droop_lowers_the_steady_speed_in_proportion_to_the_load() {
        let r = SpeedReference {
            setpoint: 188.5,
            bias: 1.0,
            droop: 0.04,
            rated_speed: 199.0,
        };
        assert_eq!(r.at(0.0), 189.5);
        // constant torque of half the maximum at any speed: L = 0.5
        assert!((r.steady_speed(|_| 0.5) - (189.5 - 0.04 * 199.0 * 0.5)).abs() < 1e-12);
        // a maximum torque that falls with speed: L = T / T_max(w)
        let w = r.steady_speed(|w| 3000.0 / (8000.0 - 10.0 * w));
        assert!((w - r.at(3000.0 / (8000.0 - 10.0 * w))).abs() < 1e-9);
    }
}
