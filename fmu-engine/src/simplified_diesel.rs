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

use spool_fmi::declared::{self, Declared};
use spool_fmi::model::ModelInfo;
use spool_fmi::units::{DIMENSIONLESS, LBFFT_PER_NM, NEWTON_METRE, RPM_PER_RAD_S, SECOND};
use spool_fmi::variables::{RealVar, Values, Var};
use spool_numerics::held::Held;
use spool_numerics::state_words::{StateReader, StateWriter};
use spool_physics::engine::components::dead_time::DeadTime;
use spool_physics::engine::simplified::{DIM, SimplifiedGovernor, X_SPEED};

use crate::engine_fmu::{EngineFmu, EnginePlant, PortInputs};
use crate::engine_port as port;

/// The dead time, read by the adapter (it fixes the solver's longest step).
const DEAD_TIME: RealVar = RealVar(18);
/// `droop` keeps the value reference it had before every engine gained it.
const SHARING: port::SharingVars = port::SharingVars {
    speed_bias: RealVar(21),
    droop: RealVar(10),
    rated_power: RealVar(22),
    rated_speed: RealVar(23),
};

/// What the steady speed depends on: with droop the load fraction's base,
/// max_torque, too.
const DROOPED_SPEED: &[&str] = port::steady_speed_knowns!("max_torque");

const fn time_constant(
    v: RealVar,
    name: &'static str,
    start: f64,
    min: f64,
    description: &'static str,
) -> Var {
    Var::real(v, name, description)
        .tunable()
        .unit(SECOND)
        .start(start)
        .range(min, 10.0)
}

type Row = Declared<SimplifiedGovernor, SimplifiedOutputs>;

/// Every variable of the FMU, once.
const TABLE: &[Row] = &[
    Row::adapter(port::speed_setpoint()),
    Row::adapter(port::load_torque()),
    Row::adapter(port::shaft_speed()),
    // with droop the steady speed falls with the load
    Row::adapter(port::engine_speed().initially_depends_on(DROOPED_SPEED)),
    Row::adapter(port::brake_torque("engine torque on the crankshaft: governor output after the dead time, times max_torque")),
    Row::adapter(port::mechanical_power().initially_depends_on(DROOPED_SPEED)),
    Row::adapter(port::shaft_inertia(75.0, "rotating inertia on the crankshaft (shaft_mode 0); 75 kg.m2 calibrated with governor_gain and control_box_t3 on the simplified-model columns of Table 2-3 (the test cell's dynamometer); a genset carries about 80-120 kg.m2")),
    Row::adapter(port::stall_speed(600.0 / RPM_PER_RAD_S)),
    Row::output(Var::real(RealVar(8), "governor_output", "per-unit torque demand at the actuator integrator, before the dead time")
        .output().unit(DIMENSIONLESS), |o| o.governor_output),
    Row::param(Var::real(RealVar(9), "max_torque", "torque of 1 per unit: 7000 lbf.ft, the maximum torque at the commanded speed of the dissertation's tests")
        .tunable().unit(NEWTON_METRE).display("lbf.ft").start(7000.0 / LBFFT_PER_NM).range(1.0, 1e6), |g, x| g.max_torque = x),
    Row::adapter(port::droop(SHARING.droop)),
    Row::param(Var::real(RealVar(11), "governor_gain", "actuator gain K (per-unit torque per second per per-unit speed error); 2.75 calibrated with shaft_inertia and control_box_t3 on Table 2-3 (SimPowerSystems' default 40 is unstable on the test cell's inertia)")
        .tunable().unit(DIMENSIONLESS).start(2.75).range(0.001, 1000.0), |g, x| g.gain = x),
    Row::param(time_constant(RealVar(12), "control_box_t1", 0.01, 1e-4, "electric control box time constant T1 (SimPowerSystems default)"), |g, x| g.t[0] = x),
    Row::param(time_constant(RealVar(13), "control_box_t2", 0.02, 1e-4, "electric control box time constant T2 (SimPowerSystems default)"), |g, x| g.t[1] = x),
    Row::param(time_constant(RealVar(14), "control_box_t3", 1.0, 0.0, "electric control box lead time constant T3; 1.0 s calibrated on Table 2-3 so that the speed recovers without overshooting the 1 % band (SimPowerSystems default 0.2 s)"), |g, x| g.t[2] = x),
    Row::param(time_constant(RealVar(15), "actuator_t4", 0.25, 0.0, "actuator lead time constant T4 (SimPowerSystems default)"), |g, x| g.t[3] = x),
    Row::param(time_constant(RealVar(16), "actuator_t5", 0.009, 1e-4, "actuator lag time constant T5 (SimPowerSystems default)"), |g, x| g.t[4] = x),
    Row::param(time_constant(RealVar(17), "actuator_t6", 0.0384, 1e-4, "actuator lag time constant T6 (SimPowerSystems default)"), |g, x| g.t[5] = x),
    Row::adapter(Var::real(DEAD_TIME, "dead_time", "engine dead time TD between actuator and torque (SimPowerSystems default)")
        .fixed().unit(SECOND).start(0.024).range(0.0, 1.0)),
    Row::param(Var::real(RealVar(19), "torque_limit_max", "upper limit of the actuator integrator, per unit of max_torque")
        .tunable().unit(DIMENSIONLESS).start(1.1).range(0.0, 3.0), |g, x| g.limit_max = x),
    Row::param(Var::real(RealVar(20), "torque_limit_min", "lower limit of the actuator integrator, per unit of max_torque")
        .tunable().unit(DIMENSIONLESS).start(0.0).range(-1.0, 1.0), |g, x| g.limit_min = x),
    Row::adapter(port::shaft_mode()),
    Row::adapter(port::speed_bias(SHARING.speed_bias)),
    Row::adapter(port::rated_power(SHARING.rated_power, 7000.0 / LBFFT_PER_NM * port::RPM_1800,
        "rated power, the base of per-unit quantities: max_torque at rated_speed (1789 kW at the defaults); at most max_torque x rated_speed")),
    Row::adapter(port::rated_speed(SHARING.rated_speed, port::RPM_1800,
        "rated speed: the speed droop is a fraction of (1800 rpm, where max_torque is given)")),
    Row::adapter(port::stalled()),
];

static VARIABLES: [Var; TABLE.len()] = declared::variables(TABLE);

static INFO: ModelInfo = ModelInfo {
    identifier: "SimplifiedDiesel",
    description: "Transfer-function diesel engine of power-system studies (governor, actuator, dead time, torque limit): the baseline of dissertation Table 2-3",
    documentation: "<h2>Model</h2>\n<p>Dissertation Figure 2-1 (the SimPowerSystems <em>Diesel Engine Governor</em>, after Yeager &amp; Willis 1993). \
The per-unit speed error e = (omega_ref - engine_speed)/speed_setpoint, with the reference omega_ref = speed_setpoint + speed_bias - droop * rated_speed * governor_output (rated_speed 1800 rpm by default, the speed max_torque is given at), drives the electric control box \
(1 + T3 s)/(1 + T1 s + T1 T2 s<sup>2</sup>) and the actuator K (1 + T4 s)/(s (1 + T5 s)(1 + T6 s)), whose integrator is clamped to \
[torque_limit_min, torque_limit_max] (clamping anti-windup). After the dead time TD the per-unit torque times max_torque acts on the shaft: \
J d(omega)/dt = brake_torque - load_torque.</p>\n<p>The dead time is exact on any step sequence: the actuator output's history is kept on a \
grid of TD/64 and the solver never steps further than TD.</p>\n<p>Calibration: the time constants are SimPowerSystems' defaults but T3 = 1.0 s; K = 2.75, T3 and \
J = 75 kg.m2 reproduce the simplified-model columns of Table 2-3 (20 % torque ramps at 833 lbf.ft/s, 1800 rpm) within 0.5 points of speed \
deviation and 0.5 s of recovery time.</p>\n<p>A stall (speed below stall_speed) cuts the torque; the shaft then coasts under the load and stops at zero speed.</p>\n\
<p>shaft_mode 1 (grid port): shaft_speed drives the governor (the crankshaft state is held, as in every engine FMU) and brake_torque is the output the machine model takes.</p>",
    variables: &VARIABLES,
    resources: &[],
    default_start: 0.0,
    default_stop: 20.0,
    default_step: 0.01,
};

/// The governor's tunable parameters now in `values`.
fn governor(v: &Values) -> SimplifiedGovernor {
    let mut g = SimplifiedGovernor::default();
    declared::read_params(TABLE, v, &mut g);
    g
}

/// What changes between steps: the tunable governor and the dead time's
/// history of the torque demand.
#[derive(Debug)]
struct Memory {
    governor: SimplifiedGovernor,
    delay: DeadTime,
}

/// The transfer-function engine as the engine FMU's plant.
pub struct Simplified {
    dead_time: f64,
    rated_speed: f64,
    memory: Held<Memory>,
}

/// The FMU: the shared engine port around the transfer-function engine.
pub type SimplifiedDiesel = EngineFmu<Simplified>;

/// What the plant reports at a state.
pub struct SimplifiedOutputs {
    brake_torque: f64,
    governor_output: f64,
}

impl Memory {
    fn outputs(&self, t: f64, y: &[f64], port: &PortInputs) -> SimplifiedOutputs {
        let demand = self.governor.torque_pu(y);
        // A stalled engine's fuel is cut: no torque at once.
        let brake_torque = if port.stalled {
            0.0
        } else {
            self.delay.output(t, demand) * self.governor.max_torque
        };
        SimplifiedOutputs {
            brake_torque,
            governor_output: demand,
        }
    }
}

impl EnginePlant for Simplified {
    type Maps = ();
    type Params = SimplifiedGovernor;
    type Outputs = SimplifiedOutputs;

    fn info() -> &'static ModelInfo {
        &INFO
    }

    fn load_maps(_resources: &Path) -> Result<(), String> {
        Ok(())
    }

    fn build(_maps: &(), v: &Values) -> Result<Simplified, String> {
        let dead_time = v.real(DEAD_TIME);
        Ok(Simplified {
            dead_time,
            rated_speed: v.real(SHARING.rated_speed),
            memory: Held::new(Memory {
                governor: governor(v),
                delay: DeadTime::new(dead_time, 0.0, 0.0),
            }),
        })
    }

    fn dim(&self) -> usize {
        DIM
    }

    fn omega_index(&self) -> usize {
        X_SPEED
    }

    fn atol(&self) -> Vec<f64> {
        // Filter states are per unit of speed error (small), the torque state
        // per unit, the speed in rad/s.
        vec![1e-9, 1e-7, 1e-9, 1e-7, 1e-7, 1e-6]
    }

    fn max_internal_step(&self) -> Option<f64> {
        (self.dead_time > 0.0).then_some(self.dead_time)
    }

    fn tune(&self, values: &Values) -> bool {
        self.memory.update(|m| m.governor = governor(values));
        false
    }

    const SHARING: port::SharingVars = SHARING;

    fn rated_speed(&self) -> f64 {
        self.rated_speed
    }

    fn max_torque(&self, _omega: f64) -> f64 {
        self.memory.update(|m| m.governor.max_torque)
    }

    fn steady_state(&self, speed: f64, load_torque: f64) -> Result<Vec<f64>, String> {
        Ok(self
            .memory
            .update(|m| m.governor.steady_state(speed, load_torque))?
            .to_vec())
    }

    fn start_history(&self, t: f64, y: &[f64]) {
        self.memory
            .update(|m| m.delay = DeadTime::new(self.dead_time, t, m.governor.torque_pu(y)));
    }

    fn accept_step(&self, t: f64, y: &[f64]) {
        self.memory.update(|m| {
            let demand = m.governor.torque_pu(y);
            m.delay.push(t, demand);
        });
    }

    fn save_history(&self, w: &mut StateWriter) {
        self.memory.update(|m| m.delay.save(w));
    }

    fn restore_history(&self, r: &mut StateReader) -> Result<(), String> {
        let delay = DeadTime::restore(r)?;
        self.memory.update(|m| m.delay = delay);
        Ok(())
    }

    fn rhs(&self, t: f64, y: &[f64], port: &PortInputs, dy: &mut [f64]) -> SimplifiedOutputs {
        // one lock per evaluation: the right-hand side is the hot path
        self.memory.update(|m| {
            let reference = port
                .speed_reference(self.rated_speed())
                .at(m.governor.torque_pu(y));
            m.governor
                .rates(y, reference, port.speed_setpoint, y[X_SPEED], dy);
            m.outputs(t, y, port)
        })
    }

    fn outputs(&self, t: f64, y: &[f64], port: &PortInputs) -> SimplifiedOutputs {
        self.memory.update(|m| m.outputs(t, y, port))
    }

    fn brake_torque(out: &SimplifiedOutputs) -> f64 {
        out.brake_torque
    }

    fn table() -> &'static [Row] {
        TABLE
    }
}
