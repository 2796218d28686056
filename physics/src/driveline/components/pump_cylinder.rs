//! One crank-driven plunger of the frac pump (dissertation sections 4.1.3 and
//! 4.1.4, Figures 4-8 to 4-10): the slider-crank displacement and torque of
//! equations 44 to 48, a compressible chamber (the Simscape variable hydraulic
//! chamber [38]) and an inlet and an outlet [`CheckValve`].
//!
//! Ports: the crank angle theta (as cos theta, sin theta; theta = 0 at top
//! dead centre, so the volume grows for theta in (0, pi)) and speed, rad/s;
//! the inlet (suction) and outlet (discharge) pressures and the chamber
//! pressure, Pa gauge (above the atmosphere that acts on the back of the
//! plunger, which is what the P_gage of equation 47 means). Flows in m^3/s,
//! torque in N.m.
//!
//! The chamber (constant bulk modulus E, no cavitation model) obeys
//! dp/dt = E / V (Q_in - Q_out - dV/dt) and is in one of three modes
//! ([`ChamberMode`]):
//!
//! * sealed, both valves shut: dp = -E dV / V, whose solution from the
//!   pressure p0 and volume V0 where the chamber sealed is
//!   p = p0 - E ln(V / V0), exact at any crank speed (compression after
//!   bottom dead centre, re-expansion of the clearance after top dead
//!   centre);
//! * discharging (outlet open) or filling (inlet open): the chamber is at the
//!   manifold pressure plus or minus the open valve's pressure drop at the
//!   displaced flow, p = p_d + dp_out(-dV/dt) or p = p_s - dp_in(dV/dt). This
//!   is the chamber equation's quasi-static limit: with a valve open the
//!   chamber settles in V / (E dQ/dp), about 5 microseconds, against a stroke
//!   of tens of milliseconds.
//!
//! A valve opens when the sealed pressure crosses the manifold pressure plus
//! (outlet) or minus (inlet) its cracking pressure, and shuts when the
//! plunger reverses (the displaced flow changes sign): the events of
//! [`PumpCylinder::events`], where the integrator stops and
//! [`PumpCylinder::switch`] changes the mode. Integrating the chamber
//! equation itself through the microsecond valve transients cost the
//! implicit solver about 40 steps per valve event, 20 events per crank
//! revolution. Shut valves are tight (the leakage a chamber state needed to
//! stay defined when trapped is not needed in closed form).

use super::check_valve::{CheckValve, ValveFlow};
use spool_numerics::state_words::{StateReader, StateWriter};
use std::f64::consts::FRAC_PI_2;

/// Geometry and fluid of one cylinder.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PumpCylinder {
    /// Plunger diameter b, m.
    pub bore: f64,
    /// Crank arm length L1 (half the stroke), m.
    pub crank_radius: f64,
    /// Connecting rod length L2, m (> L1).
    pub rod_length: f64,
    /// Clearance volume V_c at top dead centre, m^3.
    pub clearance_volume: f64,
    /// Effective bulk modulus E of fluid and chamber, Pa.
    pub bulk_modulus: f64,
    /// Suction valve (A = suction manifold, B = chamber).
    pub inlet: CheckValve,
    /// Discharge valve (A = chamber, B = discharge manifold).
    pub outlet: CheckValve,
}

/// Slider-crank kinematics at one crank angle.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Kinematics {
    /// Wrist-pin to crank-centre distance L3, m (eq. 44).
    pub pin_distance: f64,
    /// Chamber volume V, m^3 (eq. 45).
    pub volume: f64,
    /// dV/dtheta, m^3/rad (eq. 46 divided by dtheta/dt).
    pub dvolume_dangle: f64,
}

/// Which valve of a chamber is open.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub enum ChamberMode {
    /// Both valves shut.
    #[default]
    Sealed,
    /// Inlet (suction) valve open: the chamber fills.
    Filling,
    /// Outlet (discharge) valve open: the chamber discharges.
    Discharging,
}

/// The discrete state of one chamber: its mode and, sealed, the pressure
/// and volume it sealed at.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Chamber {
    pub mode: ChamberMode,
    /// Pressure p0 when the chamber sealed, Pa gauge.
    pub sealed_pressure: f64,
    /// Volume V0 when the chamber sealed, m^3.
    pub sealed_volume: f64,
}

impl Chamber {
    /// Writes the chamber into a saved state: mode (0 sealed, 1 filling,
    /// 2 discharging), p0, V0.
    pub fn save(&self, w: &mut StateWriter) {
        w.whole(match self.mode {
            ChamberMode::Sealed => 0,
            ChamberMode::Filling => 1,
            ChamberMode::Discharging => 2,
        });
        w.reals(&[self.sealed_pressure, self.sealed_volume]);
    }

    /// Reads what [`Self::save`] wrote; refuses a mode code other than 0, 1,
    /// 2, a non-finite pressure and a non-finite or negative volume.
    pub fn restore(r: &mut StateReader) -> Result<Self, String> {
        let mode = match r.whole(0, 2)? {
            0 => ChamberMode::Sealed,
            1 => ChamberMode::Filling,
            _ => ChamberMode::Discharging,
        };
        let sealed_pressure = r.real()?;
        let sealed_volume = r.real()?;
        if sealed_volume < 0.0 {
            return Err(r.corrupt(format!("sealed volume {sealed_volume} m3 is negative")));
        }
        Ok(Chamber {
            mode,
            sealed_pressure,
            sealed_volume,
        })
    }
}

/// Margin beyond the opening thresholds, Pa: a chamber whose valve has just
/// shut sits at least this far from reopening, so an event function never
/// starts at zero, even with a zero cracking pressure.
const THRESHOLD_MARGIN: f64 = 1.0;

/// Everything one cylinder does at one state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CylinderFlow {
    /// Chamber pressure, Pa gauge.
    pub pressure: f64,
    /// Chamber volume, m^3.
    pub volume: f64,
    /// dV/dt, m^3/s (eq. 46; negative on the discharge stroke).
    pub volume_rate: f64,
    /// Suction valve flow into the chamber, m^3/s.
    pub inlet: ValveFlow,
    /// Discharge valve flow out of the chamber, m^3/s.
    pub outlet: ValveFlow,
    /// Torque the chamber pressure applies to the crankshaft in the direction
    /// of theta, N.m (eq. 47; negative while pumping: a load).
    pub torque: f64,
}

impl PumpCylinder {
    /// Plunger area A = pi b^2 / 4, m^2.
    #[inline]
    pub fn area(&self) -> f64 {
        std::f64::consts::FRAC_PI_4 * self.bore * self.bore
    }

    /// Swept volume 2 A L1, m^3.
    pub fn swept_volume(&self) -> f64 {
        2.0 * self.area() * self.crank_radius
    }

    /// Equations 44-46 at (cos theta, sin theta).
    #[inline]
    pub fn kinematics(&self, cos_t: f64, sin_t: f64) -> Kinematics {
        let (l1, l2) = (self.crank_radius, self.rod_length);
        let a = self.area();
        let ls = l1 * sin_t;
        // L2 > L1 is validated, so the root is of a positive number
        let root = (l2 * l2 - ls * ls).max(f64::MIN_POSITIVE).sqrt();
        let pin_distance = l1 * cos_t + root; // eq. 44
        let volume = a * (l1 + l2 - pin_distance) + self.clearance_volume; // eq. 45
        let dvolume_dangle = a * (ls + l1 * l1 * sin_t * cos_t / root); // eq. 46
        Kinematics {
            pin_distance,
            volume,
            dvolume_dangle,
        }
    }

    /// Equations 47-48 as printed: the torque of gauge pressure `p_gage` on the
    /// crank at angle `theta`, N.m. Uses trigonometry; [`Self::evaluate`] uses
    /// the identical P_gage dV/dtheta (virtual work), which needs none.
    pub fn torque_eq47(&self, p_gage: f64, theta: f64) -> f64 {
        let (l1, l2) = (self.crank_radius, self.rod_length);
        let beta = (l1 * theta.sin() / l2).asin();
        let theta2 = FRAC_PI_2 - theta - beta; // eq. 48
        p_gage * self.area() * l1 / beta.cos() * theta2.cos() // eq. 47
    }

    /// The cylinder at crank angle (cos, sin), crank speed `omega` (rad/s),
    /// with its chamber's discrete state and the manifold pressures, Pa gauge.
    #[inline]
    pub fn evaluate(
        &self,
        cos_t: f64,
        sin_t: f64,
        omega: f64,
        chamber: &Chamber,
        suction_pressure: f64,
        discharge_pressure: f64,
    ) -> CylinderFlow {
        let (k, volume_rate, pressure) = self.chamber_state(
            cos_t,
            sin_t,
            omega,
            chamber,
            suction_pressure,
            discharge_pressure,
        );
        let shut = ValveFlow::default();
        let (inlet, outlet) = match chamber.mode {
            ChamberMode::Sealed => (shut, shut),
            ChamberMode::Discharging => {
                let q = (-volume_rate).max(0.0);
                (
                    shut,
                    open_flow(&self.outlet, q, pressure - discharge_pressure),
                )
            }
            ChamberMode::Filling => {
                let q = volume_rate.max(0.0);
                (open_flow(&self.inlet, q, suction_pressure - pressure), shut)
            }
        };
        CylinderFlow {
            pressure,
            volume: k.volume,
            volume_rate,
            inlet,
            outlet,
            torque: pressure * k.dvolume_dangle, // eqs. 47-48
        }
    }

    /// The torque of [`Self::evaluate`] alone (what the right-hand side needs).
    #[inline]
    pub fn torque(
        &self,
        cos_t: f64,
        sin_t: f64,
        omega: f64,
        chamber: &Chamber,
        suction_pressure: f64,
        discharge_pressure: f64,
    ) -> f64 {
        let (k, _, p) = self.chamber_state(
            cos_t,
            sin_t,
            omega,
            chamber,
            suction_pressure,
            discharge_pressure,
        );
        p * k.dvolume_dangle
    }

    /// The discharge valve flow of [`Self::evaluate`] alone, m^3/s: the
    /// displaced flow while discharging, else none. It needs no manifold
    /// pressure (an open chamber passes all it displaces), which is what
    /// lets the discharge header be solved before the chamber pressures
    /// (`components::discharge_header`).
    #[inline]
    pub fn discharge_flow(&self, cos_t: f64, sin_t: f64, omega: f64, chamber: &Chamber) -> f64 {
        if chamber.mode != ChamberMode::Discharging {
            return 0.0;
        }
        let volume_rate = self.kinematics(cos_t, sin_t).dvolume_dangle * omega; // eq. 46
        (-volume_rate).max(0.0)
    }

    /// Kinematics, dV/dt and chamber pressure at a crank state.
    #[inline]
    fn chamber_state(
        &self,
        cos_t: f64,
        sin_t: f64,
        omega: f64,
        chamber: &Chamber,
        suction_pressure: f64,
        discharge_pressure: f64,
    ) -> (Kinematics, f64, f64) {
        let k = self.kinematics(cos_t, sin_t);
        let volume_rate = k.dvolume_dangle * omega; // eq. 46
        let pressure = match chamber.mode {
            ChamberMode::Sealed => self.sealed_pressure(&k, chamber),
            ChamberMode::Discharging => {
                discharge_pressure + self.outlet.pressure_drop(-volume_rate)
            }
            ChamberMode::Filling => suction_pressure - self.inlet.pressure_drop(volume_rate),
        };
        (k, volume_rate, pressure)
    }

    /// p0 - E ln(V / V0), both volumes kept above a thousandth of the
    /// clearance volume so that it is finite for any state.
    #[inline]
    fn sealed_pressure(&self, k: &Kinematics, chamber: &Chamber) -> f64 {
        let floor = 1e-3 * self.clearance_volume;
        chamber.sealed_pressure
            - self.bulk_modulus * (k.volume.max(floor) / chamber.sealed_volume.max(floor)).ln()
    }

    /// Chamber pressure above which the outlet opens, Pa.
    pub fn outlet_threshold(&self, discharge_pressure: f64) -> f64 {
        discharge_pressure + self.outlet.cracking_pressure() + THRESHOLD_MARGIN
    }

    /// Chamber pressure below which the inlet opens, Pa.
    pub fn inlet_threshold(&self, suction_pressure: f64) -> f64 {
        suction_pressure - self.inlet.cracking_pressure() - THRESHOLD_MARGIN
    }

    /// The two event functions of the chamber at a crank state: sealed, its
    /// pressure above the outlet threshold and above the inlet threshold (a
    /// valve opens where one changes sign); with a valve open, the flow it
    /// passes (it shuts where the plunger reverses) and a constant. The flow
    /// is taken as A L1 omega sin theta, the displaced flow without the rod's
    /// factor 1 + L1 cos theta / sqrt(L2^2 - L1^2 sin^2 theta), which is
    /// positive (L2 > L1): the same sign and the same zeros, without the
    /// root, at the root finder's many calls per event.
    #[inline]
    pub fn events(
        &self,
        cos_t: f64,
        sin_t: f64,
        omega: f64,
        chamber: &Chamber,
        p_s: f64,
        p_d: f64,
    ) -> [f64; 2] {
        let plunger_flow = || self.area() * self.crank_radius * omega * sin_t;
        match chamber.mode {
            ChamberMode::Sealed => {
                let p = self.sealed_pressure(&self.kinematics(cos_t, sin_t), chamber);
                [
                    p - self.outlet_threshold(p_d),
                    p - self.inlet_threshold(p_s),
                ]
            }
            ChamberMode::Discharging => [-plunger_flow(), 1.0],
            ChamberMode::Filling => [plunger_flow(), 1.0],
        }
    }

    /// The chamber after its event function `which` (0 or 1, see
    /// [`Self::events`]) changed sign at the state `flow` describes.
    pub fn switch(
        &self,
        chamber: &Chamber,
        which: usize,
        flow: &CylinderFlow,
        p_s: f64,
        p_d: f64,
    ) -> Chamber {
        match (chamber.mode, which) {
            (ChamberMode::Sealed, 0) => Chamber {
                mode: ChamberMode::Discharging,
                ..*chamber
            },
            (ChamberMode::Sealed, _) => Chamber {
                mode: ChamberMode::Filling,
                ..*chamber
            },
            (_, _) => self.seal(flow, p_s, p_d),
        }
    }

    /// The chamber sealing at the state `flow` describes, at the pressure
    /// the valve law gave (kept between the thresholds).
    fn seal(&self, flow: &CylinderFlow, p_s: f64, p_d: f64) -> Chamber {
        Chamber {
            mode: ChamberMode::Sealed,
            // max then min, not clamp: never a panic, even for p_d < p_s
            sealed_pressure: flow
                .pressure
                .max(self.inlet_threshold(p_s))
                .min(self.outlet_threshold(p_d)),
            sealed_volume: flow.volume,
        }
    }

    /// The chamber as it must be at this crank state, for a start or after
    /// the manifold pressures or the direction of motion changed between
    /// events: sealed beyond a threshold, that valve opens; open with the
    /// flow reversed, the valve shuts (unchanged if consistent).
    pub fn settle(
        &self,
        cos_t: f64,
        sin_t: f64,
        omega: f64,
        chamber: &Chamber,
        p_s: f64,
        p_d: f64,
    ) -> Chamber {
        let mut c = *chamber;
        // at most sealed -> open -> sealed
        for _ in 0..2 {
            let f = self.evaluate(cos_t, sin_t, omega, &c, p_s, p_d);
            let next = match c.mode {
                ChamberMode::Sealed if f.pressure > self.outlet_threshold(p_d) => Chamber {
                    mode: ChamberMode::Discharging,
                    ..c
                },
                ChamberMode::Sealed if f.pressure < self.inlet_threshold(p_s) => Chamber {
                    mode: ChamberMode::Filling,
                    ..c
                },
                ChamberMode::Discharging if f.volume_rate > 0.0 => self.seal(&f, p_s, p_d),
                ChamberMode::Filling if f.volume_rate < 0.0 => self.seal(&f, p_s, p_d),
                _ => break,
            };
            c = next;
        }
        c
    }

    /// Check every field is in range; names the offending field.
    pub fn validate(&self) -> Result<(), String> {
        for (f, v) in [
            ("plunger_diameter", self.bore),
            ("stroke / 2 (crank radius)", self.crank_radius),
            ("rod_length", self.rod_length),
            ("clearance_volume", self.clearance_volume),
            ("bulk_modulus", self.bulk_modulus),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{f} is {v}, must be a finite number > 0"));
            }
        }
        if self.rod_length <= 1.05 * self.crank_radius {
            return Err(format!(
                "rod_length is {} m, must exceed 1.05 x the crank radius stroke / 2 ({} m)",
                self.rod_length, self.crank_radius
            ));
        }
        Ok(())
    }
}

/// An open valve passing `q` at pressure drop `dp` in steady flow.
fn open_flow(valve: &CheckValve, q: f64, dp: f64) -> ValveFlow {
    let opening = valve.opening(dp);
    ValveFlow {
        flow: q,
        opening,
        area: valve.leakage_area() + (valve.max_area() - valve.leakage_area()) * opening,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn cyl() -> PumpCylinder {
        let v = CheckValve::new("", 5e4, 3e5, 3e-3, 1e-8, 0.7, 1000.0, 1e3).unwrap();
        PumpCylinder {
            bore: 0.1016,
            crank_radius: 0.1016,
            rod_length: 0.508,
            clearance_volume: 1e-3,
            bulk_modulus: 1.5e9,
            inlet: v,
            outlet: v,
        }
    }

    #[test]
    fn dead_centres_and_derivative() {
        let c = cyl();
        let tdc = c.kinematics(1.0, 0.0);
        assert!((tdc.pin_distance - (c.crank_radius + c.rod_length)).abs() < 1e-12);
        assert!((tdc.volume - c.clearance_volume).abs() < 1e-12);
        let bdc = c.kinematics(-1.0, 0.0);
        assert!((bdc.pin_distance - (c.rod_length - c.crank_radius)).abs() < 1e-12);
        assert!((bdc.volume - c.clearance_volume - c.swept_volume()).abs() < 1e-12);
        // eq. 46 against a central difference of eq. 45
        for k in 0..36 {
            let th = k as f64 * 0.1745 + 0.01;
            let h = 1e-6;
            let v = |t: f64| c.kinematics(t.cos(), t.sin()).volume;
            let fd = (v(th + h) - v(th - h)) / (2.0 * h);
            let an = c.kinematics(th.cos(), th.sin()).dvolume_dangle;
            assert!((fd - an).abs() < 1e-9, "theta {th}: {fd} vs {an}");
        }
    }

    #[test]
    fn torque_of_eq47_is_the_virtual_work_form() {
        let c = cyl();
        for k in 0..72 {
            let th = k as f64 * 0.0873 + 0.003;
            let p = 8.27e7;
            let a = c.torque_eq47(p, th);
            let b = p * c.kinematics(th.cos(), th.sin()).dvolume_dangle;
            assert!(
                (a - b).abs() < 1e-9 * p * c.area() * c.crank_radius,
                "{a} vs {b}"
            );
        }
    }

    const P_S: f64 = 4e5;
    const P_D: f64 = 2e7;

    fn at(c: &PumpCylinder, theta: f64, omega: f64, ch: &Chamber) -> CylinderFlow {
        c.evaluate(theta.cos(), theta.sin(), omega, ch, P_S, P_D)
    }

    #[test]
    fn sealed_chamber_follows_the_chamber_equation() {
        // sealed at BDC at the suction pressure, compressed: dp = -E dV / V
        let c = cyl();
        let bdc = at(&c, PI, 10.0, &Chamber::default());
        let ch = Chamber {
            mode: ChamberMode::Sealed,
            sealed_pressure: P_S,
            sealed_volume: bdc.volume,
        };
        let (mut p, mut th) = (P_S, PI);
        let dth = 1e-5;
        while th < PI + 0.3 {
            // integrate dp/dtheta = -E / V dV/dtheta by the midpoint rule
            let k = c.kinematics((th + 0.5 * dth).cos(), (th + 0.5 * dth).sin());
            p -= c.bulk_modulus / k.volume * k.dvolume_dangle * dth;
            th += dth;
        }
        let f = at(&c, th, 10.0, &ch);
        assert!((f.pressure - p).abs() < 1e-6 * p, "{} vs {p}", f.pressure);
        assert!(f.inlet.flow == 0.0 && f.outlet.flow == 0.0);
    }

    #[test]
    fn valves_switch_at_their_events() {
        let c = cyl();
        let omega = 10.0;
        // discharging on the discharge stroke: the chamber sits above p_d by the valve drop
        let open = Chamber {
            mode: ChamberMode::Discharging,
            ..Chamber::default()
        };
        let f = at(&c, 1.5 * PI, omega, &open);
        assert!(f.pressure > P_D + c.outlet.cracking_pressure());
        assert!(
            (f.outlet.flow + f.volume_rate).abs() < 1e-15,
            "all the displaced flow leaves"
        );
        let th = 1.5 * PI;
        assert!(c.events(th.cos(), th.sin(), omega, &open, P_S, P_D)[0] > 0.0);
        // past TDC the flow reverses: the event function changes sign, the valve shuts at the
        // pressure the valve law gave, and the chamber re-expands from there
        let f = at(&c, 1e-3, omega, &open);
        assert!(c.events(1e-3f64.cos(), 1e-3f64.sin(), omega, &open, P_S, P_D)[0] < 0.0);
        let shut = c.switch(&open, 0, &f, P_S, P_D);
        assert_eq!(shut.mode, ChamberMode::Sealed);
        assert_eq!(shut.sealed_pressure, f.pressure);
        let later = at(&c, 0.05, omega, &shut);
        assert!(later.pressure < shut.sealed_pressure);
        // a sealed chamber below the inlet threshold fills; settle finds it
        let low = Chamber {
            sealed_pressure: 0.0,
            ..shut
        };
        assert_eq!(
            c.settle(0.05f64.cos(), 0.05f64.sin(), omega, &low, P_S, P_D)
                .mode,
            ChamberMode::Filling
        );
        // one above the outlet threshold but expanding vents to the discharge and shuts again
        let high = Chamber {
            sealed_pressure: 2.0 * P_D,
            ..shut
        };
        let vented = c.settle(0.05f64.cos(), 0.05f64.sin(), omega, &high, P_S, P_D);
        assert_eq!(vented.mode, ChamberMode::Sealed);
        assert!(vented.sealed_pressure <= c.outlet_threshold(P_D));
        // consistent chambers are left alone
        assert_eq!(c.settle(1.0, 0.0, omega, &shut, P_S, P_D), shut);
    }

    #[test]
    fn chamber_round_trips_through_numbers() {
        let ch = Chamber {
            mode: ChamberMode::Filling,
            sealed_pressure: 1.5e6,
            sealed_volume: 2e-3,
        };
        let round_trip = |c: &Chamber| {
            let mut v = Vec::new();
            c.save(&mut StateWriter::new(&mut v));
            Chamber::restore(&mut StateReader::new(&v, "chamber"))
        };
        assert_eq!(round_trip(&ch), Ok(ch));
        let read = |v: [f64; 3]| Chamber::restore(&mut StateReader::new(&v, "chamber")).is_err();
        assert!(read([3.0, 0.0, 1e-3]));
        assert!(read([0.0, f64::NAN, 1e-3]));
        assert!(read([0.0, 0.0, -1.0]));
        let fresh = Chamber::default();
        assert_eq!(round_trip(&fresh), Ok(fresh));
    }
}
