//! The transfer-function diesel of power-system studies (dissertation
//! Figure 2-1; the DEGOV family of Yeager & Willis 1993 as in SimPowerSystems'
//! "Diesel Engine Governor"): the baseline the state-based engines are
//! compared against in Table 2-3.
//!
//! Per-unit speed error -> electric control box (1 + T3 s)/(1 + T1 s + T1 T2 s^2)
//! -> actuator K (1 + T4 s)/(s (1 + T5 s)(1 + T6 s)) whose integrator is clamped to
//! [Tmin, Tmax] (the torque limit, independent of speed: the model's known
//! weakness) -> dead time TD -> torque on the shaft inertia J.

use std::path::Path;
use std::sync::{Arc, Mutex, MutexGuard};

use spool_fmi::logger::Logger;
use spool_fmi::model::{Model, ModelInfo};
use spool_fmi::units::{DIMENSIONLESS, LBFFT_PER_NM, NEWTON_METRE, RPM_PER_RAD_S, SECOND};
use spool_fmi::variables::{BoolVar, IntVar, RealVar, Values, Var};
use spool_numerics::integrator::{Integrator, IntegratorOptions, Method, OdeSystem};

use crate::engine_port::{self as port, ShaftMode};
use spool_physics::engine::components::crankshaft::Crankshaft;
use spool_physics::engine::components::dead_time::DeadTime;

// Value references (each variable's properties are in VARIABLES below).
pub const SPEED_SETPOINT: RealVar = RealVar(0);
pub const LOAD_TORQUE: RealVar = RealVar(1);
pub const SHAFT_SPEED: RealVar = RealVar(2);
pub const ENGINE_SPEED: RealVar = RealVar(3);
pub const BRAKE_TORQUE: RealVar = RealVar(4);
pub const MECHANICAL_POWER: RealVar = RealVar(5);
pub const GOVERNOR_OUTPUT: RealVar = RealVar(6);
pub const SHAFT_INERTIA: RealVar = RealVar(7);
pub const MAX_TORQUE: RealVar = RealVar(8);
pub const DROOP: RealVar = RealVar(9);
pub const GOVERNOR_GAIN: RealVar = RealVar(10);
pub const T1: RealVar = RealVar(11);
pub const T2: RealVar = RealVar(12);
pub const T3: RealVar = RealVar(13);
pub const T4: RealVar = RealVar(14);
pub const T5: RealVar = RealVar(15);
pub const T6: RealVar = RealVar(16);
pub const DEAD_TIME: RealVar = RealVar(17);
pub const TORQUE_LIMIT_MAX: RealVar = RealVar(18);
pub const TORQUE_LIMIT_MIN: RealVar = RealVar(19);
pub const STALL_SPEED: RealVar = RealVar(20);
pub const SHAFT_MODE: IntVar = IntVar(0);
pub const STALLED: BoolVar = BoolVar(0);

/// What the steady speed depends on with droop.
const DROOPED_SPEED: &[&str] = &[
    "speed_setpoint",
    "shaft_speed",
    "shaft_mode",
    "load_torque",
    "droop",
    "max_torque",
];

static VARIABLES: &[Var] = &[
    port::speed_setpoint(SPEED_SETPOINT),
    port::load_torque(LOAD_TORQUE),
    port::shaft_speed(SHAFT_SPEED),
    // with droop the steady speed falls with the load
    port::engine_speed(ENGINE_SPEED).initially_depends_on(DROOPED_SPEED),
    port::brake_torque(BRAKE_TORQUE, "engine torque on the crankshaft: governor output after the dead time, times max_torque"),
    port::mechanical_power(MECHANICAL_POWER).initially_depends_on(DROOPED_SPEED),
    Var::real(GOVERNOR_OUTPUT, "governor_output", "per-unit torque demand at the actuator integrator, before the dead time")
        .output().unit(DIMENSIONLESS),
    port::shaft_inertia(SHAFT_INERTIA, 75.0, "rotating inertia on the crankshaft (shaft_mode 0); 75 kg.m2 calibrated with governor_gain and control_box_t3 on the simplified-model columns of Table 2-3 (the test cell's dynamometer); a genset carries about 80-120 kg.m2"),
    Var::real(MAX_TORQUE, "max_torque", "torque of 1 per unit: 7000 lbf.ft, the maximum torque at the commanded speed of the dissertation's tests")
        .tunable().unit(NEWTON_METRE).display("lbf.ft").start(7000.0 / LBFFT_PER_NM).range(1.0, 1e6),
    Var::real(DROOP, "droop", "speed droop (per-unit speed per per-unit torque); 0 is isochronous as in the tests")
        .tunable().unit(DIMENSIONLESS).start(0.0).range(0.0, 0.2),
    Var::real(GOVERNOR_GAIN, "governor_gain", "actuator gain K (per-unit torque per second per per-unit speed error); 2.75 calibrated with shaft_inertia and control_box_t3 on Table 2-3 (SimPowerSystems' default 40 is unstable on the test cell's inertia)")
        .tunable().unit(DIMENSIONLESS).start(2.75).range(0.001, 1000.0),
    Var::real(T1, "control_box_t1", "electric control box time constant T1 (SimPowerSystems default)")
        .tunable().unit(SECOND).start(0.01).range(1e-4, 10.0),
    Var::real(T2, "control_box_t2", "electric control box time constant T2 (SimPowerSystems default)")
        .tunable().unit(SECOND).start(0.02).range(1e-4, 10.0),
    Var::real(T3, "control_box_t3", "electric control box lead time constant T3; 1.0 s calibrated on Table 2-3 so that the speed recovers without overshooting the 1 % band (SimPowerSystems default 0.2 s)")
        .tunable().unit(SECOND).start(1.0).range(0.0, 10.0),
    Var::real(T4, "actuator_t4", "actuator lead time constant T4 (SimPowerSystems default)")
        .tunable().unit(SECOND).start(0.25).range(0.0, 10.0),
    Var::real(T5, "actuator_t5", "actuator lag time constant T5 (SimPowerSystems default)")
        .tunable().unit(SECOND).start(0.009).range(1e-4, 10.0),
    Var::real(T6, "actuator_t6", "actuator lag time constant T6 (SimPowerSystems default)")
        .tunable().unit(SECOND).start(0.0384).range(1e-4, 10.0),
    Var::real(DEAD_TIME, "dead_time", "engine dead time TD between actuator and torque (SimPowerSystems default)")
        .fixed().unit(SECOND).start(0.024).range(0.0, 1.0),
    Var::real(TORQUE_LIMIT_MAX, "torque_limit_max", "upper limit of the actuator integrator, per unit of max_torque")
        .tunable().unit(DIMENSIONLESS).start(1.1).range(0.0, 3.0),
    Var::real(TORQUE_LIMIT_MIN, "torque_limit_min", "lower limit of the actuator integrator, per unit of max_torque")
        .tunable().unit(DIMENSIONLESS).start(0.0).range(-1.0, 1.0),
    port::stall_speed(STALL_SPEED, 600.0 / RPM_PER_RAD_S),
    port::shaft_mode(SHAFT_MODE),
    port::stalled(STALLED),
];

static INFO: ModelInfo = ModelInfo {
    identifier: "SimplifiedDiesel",
    description: "Transfer-function diesel engine of power-system studies (governor, actuator, dead time, torque limit): the baseline of dissertation Table 2-3",
    documentation: "<h2>Model</h2>\n<p>Dissertation Figure 2-1 (the SimPowerSystems <em>Diesel Engine Governor</em>, after Yeager &amp; Willis 1993). \
The per-unit speed error e = (speed_setpoint - engine_speed)/speed_setpoint - droop * governor_output drives the electric control box \
(1 + T3 s)/(1 + T1 s + T1 T2 s<sup>2</sup>) and the actuator K (1 + T4 s)/(s (1 + T5 s)(1 + T6 s)), whose integrator is clamped to \
[torque_limit_min, torque_limit_max] (clamping anti-windup). After the dead time TD the per-unit torque times max_torque acts on the shaft: \
J d(omega)/dt = brake_torque - load_torque.</p>\n<p>The dead time is exact on any step sequence: the actuator output's history is kept on a \
grid of TD/64 and the solver never steps further than TD.</p>\n<p>Calibration: the time constants are SimPowerSystems' defaults but T3 = 1.0 s; K = 2.75, T3 and \
J = 75 kg.m2 reproduce the simplified-model columns of Table 2-3 (20 % torque ramps at 833 lbf.ft/s, 1800 rpm) within 0.5 points of speed \
deviation and 0.5 s of recovery time.</p>\n<p>A stall (speed below stall_speed) cuts the torque; the shaft then coasts under the load and stops at zero speed.</p>\n\
<p>shaft_mode 1 (grid port): the shaft speed state goes away; shaft_speed drives the governor and brake_torque is the output the machine model takes.</p>",
    variables: VARIABLES,
    resources: &[],
    default_start: 0.0,
    default_stop: 20.0,
    default_step: 0.01,
};

/// Parameters and held inputs the right-hand side reads.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Held {
    speed_setpoint: f64,
    load_torque: f64,
    inertia: f64,
    max_torque: f64,
    droop: f64,
    k: f64,
    t: [f64; 6],
    limit_max: f64,
    limit_min: f64,
    stall_speed: f64,
    shaft_speed: f64,
    mode: ShaftMode,
    stalled: bool,
}

impl Held {
    /// The crankshaft speed: the state, or the machine model's in shaft_mode 1.
    fn speed(&self, y: &[f64]) -> f64 {
        match self.mode {
            ShaftMode::Integrated => y[X_SPEED],
            ShaftMode::SpeedDriven => self.shaft_speed,
        }
    }
}

impl Held {
    fn from_values(v: &Values, stalled: bool) -> Held {
        Held {
            speed_setpoint: v.real(SPEED_SETPOINT),
            load_torque: v.real(LOAD_TORQUE),
            inertia: v.real(SHAFT_INERTIA),
            max_torque: v.real(MAX_TORQUE),
            droop: v.real(DROOP),
            k: v.real(GOVERNOR_GAIN),
            t: [T1, T2, T3, T4, T5, T6].map(|r| v.real(r)),
            limit_max: v.real(TORQUE_LIMIT_MAX),
            limit_min: v.real(TORQUE_LIMIT_MIN),
            stall_speed: v.real(STALL_SPEED),
            shaft_speed: v.real(SHAFT_SPEED),
            mode: ShaftMode::from_values(v, SHAFT_MODE),
            stalled,
        }
    }
}

/// What the solver's right-hand side and the model share between steps.
#[derive(Debug)]
struct Shared {
    held: Held,
    delay: DeadTime,
}

// States: control box (x1, x2), actuator lead-lag (x3, x4), actuator
// integrator (per-unit torque), and in shaft_mode 0 the shaft speed.
const X_TORQUE: usize = 4;
const X_SPEED: usize = 5;
const GOVERNOR_STATES: usize = 5;

struct Plant {
    shared: Arc<Mutex<Shared>>,
    dim: usize,
}

fn lock(m: &Mutex<Shared>) -> MutexGuard<'_, Shared> {
    // A panic while locked has already put the instance in the error state.
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl OdeSystem for Plant {
    fn dim(&self) -> usize {
        self.dim
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let s = lock(&self.shared);
        let h = &s.held;
        let [t1, t2, t3, t4, t5, t6] = h.t;
        let torque_pu = y[X_TORQUE].clamp(h.limit_min, h.limit_max);
        let e = (h.speed_setpoint - h.speed(y)) / h.speed_setpoint - h.droop * torque_pu;
        let u1 = y[0] + t3 * y[1];
        let u2 = y[2] + t4 * y[3];
        dy[0] = y[1];
        dy[1] = (e - y[0] - t1 * y[1]) / (t1 * t2);
        dy[2] = y[3];
        dy[3] = (u1 - y[2] - (t5 + t6) * y[3]) / (t5 * t6);
        let di = h.k * u2;
        // Clamping anti-windup: the integrator stops at its limits.
        dy[X_TORQUE] = if (y[X_TORQUE] >= h.limit_max && di > 0.0)
            || (y[X_TORQUE] <= h.limit_min && di < 0.0)
        {
            0.0
        } else {
            di
        };
        let engine = if h.stalled {
            0.0
        } else {
            s.delay.output(t, torque_pu) * h.max_torque
        };
        if h.mode == ShaftMode::Integrated {
            dy[X_SPEED] = Crankshaft { inertia: h.inertia }.acceleration_at(
                y[X_SPEED],
                engine,
                h.load_torque,
            );
        }
    }
}

pub struct SimplifiedDiesel {
    shared: Arc<Mutex<Shared>>,
    integrator: Option<Integrator<Plant>>,
}

fn options(dead_time: f64, dim: usize) -> IntegratorOptions {
    // Filter states are per unit of speed error (small), the torque state
    // per unit, the speed in rad/s.
    let mut atol = vec![1e-9, 1e-7, 1e-9, 1e-7, 1e-7, 1e-6];
    atol.truncate(dim);
    IntegratorOptions {
        rtol: 1e-6,
        atol,
        max_internal_step: (dead_time > 0.0).then_some(dead_time),
        max_steps_per_advance: 1_000_000,
        method: Method::Bdf,
    }
}

impl SimplifiedDiesel {
    fn write_outputs(&self, t: f64, values: &mut Values) {
        let Some(int) = &self.integrator else { return };
        let s = lock(&self.shared);
        let y = int.state();
        let h = &s.held;
        let torque_pu = y[X_TORQUE].clamp(h.limit_min, h.limit_max);
        let brake = if h.stalled {
            0.0
        } else {
            s.delay.output(t, torque_pu) * h.max_torque
        };
        let speed = h.speed(y).max(0.0);
        values.set_real(ENGINE_SPEED, speed);
        values.set_real(BRAKE_TORQUE, brake);
        values.set_real(MECHANICAL_POWER, brake * speed);
        values.set_real(GOVERNOR_OUTPUT, torque_pu);
        values.set_boolean(STALLED, h.stalled);
    }
}

impl Model for SimplifiedDiesel {
    fn info() -> &'static ModelInfo {
        &INFO
    }

    fn instantiate(_resources: &Path, start: &Values) -> Result<Self, String> {
        let held = Held::from_values(start, false);
        Ok(SimplifiedDiesel {
            shared: Arc::new(Mutex::new(Shared {
                held,
                delay: DeadTime::new(start.real(DEAD_TIME), 0.0, 0.0),
            })),
            integrator: None,
        })
    }

    fn initialize(&mut self, time: f64, values: &mut Values, log: &Logger) -> Result<(), String> {
        let held = Held::from_values(values, false);
        let load_pu = held.load_torque / held.max_torque;
        if load_pu > held.limit_max || load_pu < held.limit_min {
            return Err(format!(
                "no steady operating point: load_torque = {:.1} N.m ({:.0} lbf.ft) is outside the engine's torque range \
                 [{:.1}, {:.1}] N.m (torque_limit_min/max times max_torque)",
                held.load_torque,
                held.load_torque * LBFFT_PER_NM,
                held.limit_min * held.max_torque,
                held.limit_max * held.max_torque
            ));
        }
        let speed = match held.mode {
            ShaftMode::Integrated => held.speed_setpoint * (1.0 - held.droop * load_pu),
            ShaftMode::SpeedDriven => held.shaft_speed,
        };
        if speed <= held.stall_speed {
            return Err(format!(
                "no steady operating point: the steady speed {:.1} rad/s ({:.0} rpm) is at or below stall_speed {:.1} rad/s",
                speed,
                speed * RPM_PER_RAD_S,
                held.stall_speed
            ));
        }
        let dim = GOVERNOR_STATES + held.mode.states();
        let mut y0 = vec![0.0; dim];
        y0[X_TORQUE] = load_pu;
        if held.mode == ShaftMode::Integrated {
            y0[X_SPEED] = speed;
        }
        let dead_time = values.real(DEAD_TIME);
        {
            let mut s = lock(&self.shared);
            s.held = held;
            s.delay = DeadTime::new(dead_time, time, load_pu);
        }
        let plant = Plant {
            shared: self.shared.clone(),
            dim,
        };
        self.integrator = Some(
            Integrator::new(plant, time, &y0, options(dead_time, dim))
                .map_err(|e| e.to_string())?,
        );
        self.write_outputs(time, values);
        log.event(&format!(
            "steady start at {:.1} rpm, {:.1} N.m",
            speed * RPM_PER_RAD_S,
            held.load_torque
        ));
        Ok(())
    }

    fn do_step(
        &mut self,
        time: f64,
        end: f64,
        values: &mut Values,
        log: &Logger,
    ) -> Result<(), String> {
        let Some(int) = self.integrator.as_mut() else {
            return Err("the model was not initialized".into());
        };
        let was_stalled = {
            let mut s = lock(&self.shared);
            let stalled = s.held.stalled;
            s.held = Held::from_values(values, stalled);
            stalled
        };
        let shared = &self.shared;
        int.advance_to(end, |t, y| {
            let mut s = lock(shared);
            let pu = y[X_TORQUE].clamp(s.held.limit_min, s.held.limit_max);
            s.delay.push(t, pu);
            if s.held.speed(y) < s.held.stall_speed {
                s.held.stalled = true;
            }
        })
        .map_err(|e| format!("integration from {time} s to {end} s failed: {e}"))?;
        let stalled = lock(&self.shared).held.stalled;
        if stalled && !was_stalled {
            log.event(&format!(
                "engine stalled before t = {end} s (speed below stall_speed)"
            ));
            // The torque source switched off: restart the solver cleanly.
            let y: Vec<f64> = int.state().to_vec();
            int.reset(end, &y).map_err(|e| e.to_string())?;
        }
        self.write_outputs(end, values);
        Ok(())
    }

    fn refresh_outputs(&mut self, values: &mut Values) -> Result<(), String> {
        {
            let mut s = lock(&self.shared);
            let stalled = s.held.stalled;
            s.held = Held::from_values(values, stalled);
        }
        let t = self.integrator.as_ref().map_or(0.0, |i| i.time());
        self.write_outputs(t, values);
        Ok(())
    }

    fn save(&self, out: &mut Vec<f64>) {
        let s = lock(&self.shared);
        out.push(f64::from(u8::from(s.held.stalled)));
        s.delay.save(out);
        match &self.integrator {
            Some(int) => {
                out.push(1.0);
                int.snapshot().to_f64s(out);
            }
            None => out.push(0.0),
        }
    }

    fn restore(&mut self, data: &[f64], values: &Values) -> Result<(), String> {
        let bad = || "the saved SimplifiedDiesel state is incomplete".to_string();
        let stalled = *data.first().ok_or_else(bad)? != 0.0;
        let (delay, n) = DeadTime::restore(&data[1..])?;
        let rest = &data[1 + n..];
        let has_integrator = *rest.first().ok_or_else(bad)? != 0.0;
        {
            let mut s = lock(&self.shared);
            s.held = Held::from_values(values, stalled);
            s.delay = delay;
        }
        if has_integrator {
            let snap = spool_numerics::integrator::IntegratorSnapshot::from_f64s(&rest[1..])
                .map_err(|e| e.to_string())?;
            match self.integrator.as_mut() {
                Some(int) => int.restore(&snap).map_err(|e| e.to_string())?,
                None => {
                    let dim = GOVERNOR_STATES + ShaftMode::from_values(values, SHAFT_MODE).states();
                    let y0 = vec![0.0; dim];
                    let mut int = Integrator::new(
                        Plant {
                            shared: self.shared.clone(),
                            dim,
                        },
                        0.0,
                        &y0,
                        options(values.real(DEAD_TIME), dim),
                    )
                    .map_err(|e| e.to_string())?;
                    int.restore(&snap).map_err(|e| e.to_string())?;
                    self.integrator = Some(int);
                }
            }
        } else {
            self.integrator = None;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variable_table_is_valid() {
        INFO.table().unwrap();
    }
}
