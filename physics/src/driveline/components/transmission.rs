//! Simplified transmission (dissertation section 4.1.2, equations 41 to 43,
//! Table 4-2, Figure 4-7; after the Simscape ideal fixed-ratio gear box): a
//! gear ratio G = omega_in / omega_out set by a signal, and a spring and damper
//! on an arbitrary angle phi that make a change of ratio smooth.
//!
//! Ports: input shaft speed omega_in and output shaft speed omega_out, rad/s;
//! the ratio G; the twist phi (a state), rad. Torques in N.m.
//!
//! Sign convention: the dissertation writes dphi/dt = G omega_out - omega_in
//! and tau_in = c dphi/dt + k phi with Simscape's through-variable sign (the
//! torque port S exerts on the box). Here phi is counted the other way round,
//! so that tau_in is the torque the transmission takes from its input shaft
//! and tau_out the torque it delivers to the output shaft, both positive when
//! driving forward:
//!
//!   dphi/dt = omega_in - G omega_out      (eq. 41)
//!   tau_in  = c dphi/dt + k phi           (eq. 42)
//!   tau_out = G tau_in                    (eq. 43)

use serde::{Deserialize, Serialize};

/// The transmission's spring and damper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Transmission {
    /// Spring constant k, N.m/rad. Table 4-2: 1000.
    pub stiffness: f64,
    /// Damping constant c, N.m s/rad. Table 4-2: 50.
    pub damping: f64,
}

/// The transmission at one state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TransmissionFlow {
    /// dphi/dt, rad/s (eq. 41).
    pub twist_rate: f64,
    /// Torque taken from the input shaft, N.m (eq. 42).
    pub input_torque: f64,
    /// Torque delivered to the output shaft, N.m (eq. 43).
    pub output_torque: f64,
}

impl Transmission {
    /// Equations 41-43 at input speed, output speed, ratio and twist.
    #[inline]
    pub fn evaluate(
        &self,
        omega_in: f64,
        omega_out: f64,
        ratio: f64,
        twist: f64,
    ) -> TransmissionFlow {
        let twist_rate = omega_in - ratio * omega_out; // eq. 41
        let input_torque = self.damping * twist_rate + self.stiffness * twist; // eq. 42
        TransmissionFlow {
            twist_rate,
            input_torque,
            output_torque: ratio * input_torque, // eq. 43
        }
    }

    /// The twist at which the transmission carries `input_torque` steadily.
    pub fn steady_twist(&self, input_torque: f64) -> f64 {
        input_torque / self.stiffness
    }

    pub fn validate(&self) -> Result<(), String> {
        for (f, v) in [
            ("transmission_stiffness", self.stiffness),
            ("transmission_damping", self.damping),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{f} is {v}, must be a finite number > 0"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steady_transmission_passes_torque_times_ratio() {
        let t = Transmission {
            stiffness: 1000.0,
            damping: 50.0,
        };
        let phi = t.steady_twist(2000.0);
        let f = t.evaluate(188.0, 188.0 / 3.75, 3.75, phi);
        assert!(f.twist_rate.abs() < 1e-12);
        assert!((f.input_torque - 2000.0).abs() < 1e-9);
        assert!((f.output_torque - 7500.0).abs() < 1e-9);
    }
}
