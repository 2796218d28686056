//! Electric turbocharger assist (dissertation section 4.4, Figure 4-19,
//! proposed there as future work; an addition): an electric machine on the
//! high-pressure rotor through a one-way clutch, commanded in electrical
//! power, that spins the rotor up ahead of a transient.
//!
//! - The machine draws P_e = min(P_cmd, P_rated) and gives the rotor
//!   P_s = eta P_e; at rotor speeds below its base speed (a tenth of the
//!   speed limit) it is torque-limited to the torque it gives there, as a
//!   motor at rated current is.
//! - The one-way clutch: the torque is never negative, so the machine can
//!   only add to the rotor (it never brakes it or takes power from it).
//! - Its controller respects the rotor's speed limit omega_max: the power
//!   fades linearly to zero over the last 2 % below omega_max and is zero at
//!   and above it, so the machine never drives the rotor past it.
//!
//! Ports: command (W, electrical), rotor speed (rad/s) in; torque on the
//! rotor train (N.m, all parallel rotors together), shaft and electrical
//! power (W) out.

use serde::{Deserialize, Serialize};

/// The engines' default machine, idle until commanded: 100 kW [E: electric
/// turbocharger assists for large engines are tens to a few hundred kW;
/// about a third of the 2500 hp gas engine's compressor power at rating],
/// 90 % efficient [E: high-speed permanent-magnet machines with their
/// inverter], its rotor speed limit at a compressor tip speed of 480 m/s
/// [E: just below the top speed line of the generic compressor map, c0 2.79
/// at 298 K, 482 m/s at the tip; aluminium wheels run to 450-550 m/s].
pub const DEFAULT_ASSIST: TurboAssistParams = TurboAssistParams {
    rating: 100e3,
    efficiency: 0.9,
    tip_speed_limit: 480.0,
};

/// The machine as specified: its rating, efficiency and the compressor tip
/// speed its rotor must not exceed (a limit set by the wheel's stress, so
/// one figure for every wheel size).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TurboAssistParams {
    /// Largest electrical power the machine draws, W.
    pub rating: f64,
    /// Electrical-to-shaft efficiency eta, in (0, 1].
    pub efficiency: f64,
    /// Compressor tip speed at the rotor speed limit, m/s.
    pub tip_speed_limit: f64,
}

impl TurboAssistParams {
    /// The machine on a rotor whose compressor wheel has diameter `d` (m):
    /// omega_max = v_tip / (d / 2).
    pub fn on_wheel(&self, d: f64) -> TurboAssist {
        TurboAssist {
            rating: self.rating,
            efficiency: self.efficiency,
            speed_limit: self.tip_speed_limit / (0.5 * d),
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        self.on_wheel(1.0).validate()
    }
}

/// The machine on its rotor, with the rotor's speed limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TurboAssist {
    /// Largest electrical power the machine draws, W.
    pub rating: f64,
    /// Electrical-to-shaft efficiency eta, in (0, 1].
    pub efficiency: f64,
    /// Rotor speed omega_max the assist must not drive the rotor beyond,
    /// rad/s.
    pub speed_limit: f64,
}

/// What the assist does at one instant.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AssistPower {
    /// Torque on the rotor train, N.m (>= 0: the one-way clutch).
    pub torque: f64,
    /// Mechanical power into the rotor, W.
    pub shaft_power: f64,
    /// Electrical power drawn, W.
    pub electrical_power: f64,
}

impl TurboAssist {
    /// Fraction of the speed limit below it over which the power fades out.
    const FADE: f64 = 0.02;
    /// Base speed as a fraction of the speed limit: below it the torque is
    /// held at its value there.
    const BASE: f64 = 0.1;

    /// The assist at commanded electrical power `command` (W; negative and
    /// non-finite commands give nothing) and rotor speed `omega`.
    #[inline]
    pub fn evaluate(&self, command: f64, omega: f64) -> AssistPower {
        let limit = self.speed_limit;
        let fade = ((limit - omega) / (Self::FADE * limit)).clamp(0.0, 1.0);
        let drawn = if command.is_finite() {
            command.clamp(0.0, self.rating)
        } else {
            0.0
        };
        let shaft_asked = self.efficiency * drawn * fade;
        if shaft_asked <= 0.0 {
            return AssistPower::default();
        }
        let torque = shaft_asked / omega.max(Self::BASE * limit);
        let shaft_power = torque * omega.max(0.0);
        AssistPower {
            torque,
            shaft_power,
            electrical_power: shaft_power / self.efficiency,
        }
    }

    pub fn validate(&self) -> Result<(), String> {
        if !(self.rating.is_finite() && self.rating >= 0.0) {
            return Err(format!("rating {} W must be >= 0", self.rating));
        }
        if !(self.efficiency.is_finite() && self.efficiency > 0.0 && self.efficiency <= 1.0) {
            return Err(format!("efficiency {} must lie in (0, 1]", self.efficiency));
        }
        if !(self.speed_limit.is_finite() && self.speed_limit > 0.0) {
            return Err(format!(
                "speed limit {} rad/s must be > 0",
                self.speed_limit
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const M: TurboAssist = TurboAssist {
        rating: 50e3,
        efficiency: 0.9,
        speed_limit: 5000.0,
    };

    #[test]
    fn gives_its_rated_power_and_nothing_at_the_limit() {
        let a = M.evaluate(80e3, 3000.0);
        assert!((a.electrical_power - 50e3).abs() < 1e-9);
        assert!((a.shaft_power - 45e3).abs() < 1e-9);
        assert!((a.torque - 15.0).abs() < 1e-12);
        assert_eq!(M.evaluate(80e3, 5000.0), AssistPower::default());
        assert_eq!(M.evaluate(80e3, 6000.0), AssistPower::default());
        let fading = M.evaluate(80e3, 4950.0);
        assert!(fading.shaft_power > 0.0 && fading.shaft_power < 45e3);
    }

    #[test]
    fn never_brakes_the_rotor() {
        for (command, omega) in [
            (-1e4, 3000.0),
            (1e4, -100.0),
            (f64::NAN, 3000.0),
            (0.0, 0.0),
        ] {
            let a = M.evaluate(command, omega);
            assert!(
                a.torque >= 0.0 && a.shaft_power >= 0.0,
                "{command} {omega}: {a:?}"
            );
        }
        // below the base speed the torque is held, the power falls with speed
        let slow = M.evaluate(50e3, 100.0);
        assert!((slow.torque - 45e3 / 500.0).abs() < 1e-9);
        assert!((slow.shaft_power - 100.0 * slow.torque).abs() < 1e-9);
    }
}
