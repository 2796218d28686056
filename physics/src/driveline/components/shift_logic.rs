//! Lock-up clutch logic and gear selector (dissertation section 4.2, Figures
//! 4-14 and 4-15, with the section 4.3 timings): a change of the commanded
//! gear unlocks the converter at once, the new ratio engages `engage_delay`
//! (0.5 s) later, and the clutch relocks `relock_delay` (1 s) after the
//! command.
//!
//! A pure function of the time since the last command: [`ShiftState`] holds
//! only the last command's time and its from- and to-gears, so the engaged gear
//! and the lock at any time t are exact whatever step sequence the caller
//! takes (an integrator may evaluate at any t past the command). The events
//! are discontinuities: [`ShiftState::next_event_after`] tells the caller
//! where to stop and restart its integrator.
//!
//! Before any command the clutch is as the `start_locked` parameter says and
//! stays so (an unlocked start keeps slipping until a gear command has run
//! its course), so that a steady start with held inputs stays put.

use serde::{Deserialize, Serialize};

/// Number of gears.
pub const GEARS: usize = 8;

/// The timings of the logic.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ShiftLogic {
    /// Time from a gear command to the new ratio, s. Section 4.3: 0.5.
    pub engage_delay: f64,
    /// Time from a gear command to the relocked clutch (t_1 of section 4.2), s.
    /// Section 4.3: 1.0. Must not be shorter than `engage_delay`.
    pub relock_delay: f64,
}

impl Default for ShiftLogic {
    fn default() -> Self {
        ShiftLogic {
            engage_delay: 0.5,
            relock_delay: 1.0,
        }
    }
}

impl ShiftLogic {
    pub fn validate(&self) -> Result<(), String> {
        if !(self.engage_delay.is_finite() && self.engage_delay >= 0.0) {
            return Err(format!(
                "engage_delay is {}, must be finite and >= 0",
                self.engage_delay
            ));
        }
        if !(self.relock_delay.is_finite() && self.relock_delay >= self.engage_delay) {
            return Err(format!(
                "relock_delay is {}, must be finite and >= engage_delay ({})",
                self.relock_delay, self.engage_delay
            ));
        }
        Ok(())
    }
}

/// What the logic remembers: the last command (if any) and the start lock.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ShiftState {
    /// Time of the last change of the commanded gear; None before the first.
    pub command_time: Option<f64>,
    /// Gear engaged when the last command came (1..=8).
    pub from_gear: u8,
    /// Commanded gear (1..=8).
    pub to_gear: u8,
    /// Lock before any command (the `start_locked` parameter).
    pub start_locked: bool,
}

/// Clamp a gear number into 1..=8.
pub fn clamp_gear(gear: i64) -> u8 {
    gear.clamp(1, GEARS as i64) as u8
}

impl ShiftState {
    /// At the start: `gear` engaged, clutch locked or not, no command yet.
    pub fn new(gear: i64, start_locked: bool) -> Self {
        let g = clamp_gear(gear);
        ShiftState {
            command_time: None,
            from_gear: g,
            to_gear: g,
            start_locked,
        }
    }

    /// The commanded gear at time `t`: a change starts a shift (from the gear
    /// engaged at `t`); the same gear again changes nothing. Returns whether it
    /// was a change.
    pub fn command(&mut self, logic: &ShiftLogic, t: f64, gear: i64) -> bool {
        let g = clamp_gear(gear);
        if g == self.to_gear {
            return false;
        }
        self.from_gear = self.gear_at(logic, t);
        self.to_gear = g;
        self.command_time = Some(t);
        true
    }

    /// Gear engaged at `t` (Figure 4-15: the new ratio after `engage_delay`).
    #[inline]
    pub fn gear_at(&self, logic: &ShiftLogic, t: f64) -> u8 {
        match self.command_time {
            Some(tc) if t - tc < logic.engage_delay => self.from_gear,
            _ => self.to_gear,
        }
    }

    /// Lock-up clutch engaged at `t` (Figure 4-14: open from the command until
    /// `relock_delay` after it).
    #[inline]
    pub fn locked_at(&self, logic: &ShiftLogic, t: f64) -> bool {
        match self.command_time {
            Some(tc) => t - tc >= logic.relock_delay,
            None => self.start_locked,
        }
    }

    /// The first discontinuity (new ratio, relock) strictly after `t`, if any.
    pub fn next_event_after(&self, logic: &ShiftLogic, t: f64) -> Option<f64> {
        let tc = self.command_time?;
        [tc + logic.engage_delay, tc + logic.relock_delay]
            .into_iter()
            .find(|e| *e > t)
    }

    /// The state this one settles to with no further command.
    pub fn settled(&self) -> ShiftState {
        ShiftState {
            command_time: None,
            from_gear: self.to_gear,
            to_gear: self.to_gear,
            start_locked: self.start_locked || self.command_time.is_some(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn upshift_timing() {
        let l = ShiftLogic::default();
        let mut s = ShiftState::new(2, true);
        assert!(s.locked_at(&l, 0.0));
        assert_eq!(s.gear_at(&l, 100.0), 2);
        assert!(s.command(&l, 31.0, 3));
        assert!(!s.command(&l, 31.2, 3), "same gear again is no change");
        assert!(!s.locked_at(&l, 31.0));
        assert_eq!(s.gear_at(&l, 31.0), 2);
        assert_eq!(s.gear_at(&l, 31.4999), 2);
        assert_eq!(s.gear_at(&l, 31.5), 3);
        assert!(!s.locked_at(&l, 31.9999));
        assert!(s.locked_at(&l, 32.0));
        assert_eq!(s.next_event_after(&l, 31.0), Some(31.5));
        assert_eq!(s.next_event_after(&l, 31.5), Some(32.0));
        assert_eq!(s.next_event_after(&l, 32.0), None);
        let settled = s.settled();
        assert_eq!(
            (settled.gear_at(&l, 0.0), settled.locked_at(&l, 0.0)),
            (3, true)
        );
    }

    #[test]
    fn unlocked_start_and_a_command_during_a_shift() {
        let l = ShiftLogic::default();
        let mut s = ShiftState::new(1, false);
        assert!(!s.locked_at(&l, 50.0));
        s.command(&l, 10.0, 2);
        s.command(&l, 10.2, 3); // before 2nd engaged: shifts from 1st
        assert_eq!(s.gear_at(&l, 10.6), 1);
        assert_eq!(s.gear_at(&l, 10.7), 3);
        assert!(!s.locked_at(&l, 11.1));
        assert!(s.locked_at(&l, 11.2));
        assert_eq!(clamp_gear(12), 8);
        assert_eq!(clamp_gear(-3), 1);
    }
}
