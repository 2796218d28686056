//! The FMU side every state-based engine shares, written once: the held
//! inputs, the crankshaft port in both `shaft_mode`s, the steady start, the
//! stall latch, and the integrator with its state snapshot. A model supplies
//! its plant through [`EnginePlant`] and its variable table; [`EngineFmu`]
//! is then its `spool_fmi::model::Model`.

use std::path::Path;

use spool_fmi::declared::{self, Declared};
use spool_fmi::logger::Logger;
use spool_fmi::model::{Model, ModelInfo, StepError};
use spool_fmi::units::{LBFFT_PER_NM, RPM_PER_RAD_S};
use spool_fmi::variables::Values;
use spool_numerics::held::Held;
use spool_numerics::integrator::{
    Integrator, IntegratorOptions, IntegratorSnapshot, Method, OdeSystem,
};
use spool_numerics::state_words::{StateReader, StateWriter};

use crate::engine_port::{self as port, PortVars, ShaftMode};
use spool_physics::engine::components::crankshaft::Crankshaft;
use spool_physics::engine::components::speed_reference::SpeedReference;

/// What the shared part asks of an engine's plant.
pub trait EnginePlant: Send + Sync + Sized + 'static {
    /// The maps the plant reads, loaded once at instantiation.
    type Maps: Send + 'static;
    /// The parameter set the model's parameters fill.
    type Params: 'static;
    /// What the plant reports at a state (for its outputs).
    type Outputs: 'static;

    fn info() -> &'static ModelInfo;
    /// The model's variables, each with where it is read or written (the
    /// port's variables are the adapter's).
    fn table() -> &'static [Declared<Self::Params, Self::Outputs>];
    fn load_maps(resources: &Path) -> Result<Self::Maps, String>;
    /// The plant for the fixed parameters now in `values`.
    fn build(maps: &Self::Maps, values: &Values) -> Result<Self, String>;

    fn dim(&self) -> usize;
    /// Index of the crankshaft speed in the state vector.
    fn omega_index(&self) -> usize;
    /// Absolute tolerance of each state.
    fn atol(&self) -> Vec<f64>;
    /// Relative tolerance of the integrator.
    fn rtol(&self) -> f64 {
        1e-6
    }
    /// The longest internal step the solver may take (a dead time needs one
    /// no longer than itself).
    fn max_internal_step(&self) -> Option<f64> {
        None
    }
    /// Takes the tunable parameters and the model's own inputs now in
    /// `values` (before each step and after a set between steps); the plant
    /// is built once, at the start. Returns whether an input that steps (an
    /// assist's command) has changed: the solver then restarts, since a
    /// multistep method's history does not hold across a jump in the rates.
    fn tune(&self, _values: &Values) -> bool {
        false
    }
    /// Where the model keeps `speed_bias` and `droop`.
    const SHARING: port::SharingVars;
    /// The speed the governor's droop is a fraction of, rad/s.
    fn rated_speed(&self) -> f64;
    /// The maximum brake torque at `omega`, N.m: a steady load fraction is
    /// the load torque over it.
    fn max_torque(&self, omega: f64) -> f64;
    /// The steady crankshaft speed in shaft_mode 0 for the port's inputs:
    /// the governor's reference at the load fraction there (the setpoint
    /// plus the bias for an isochronous governor).
    fn steady_speed(&self, port: &PortInputs) -> f64 {
        port.speed_reference(self.rated_speed())
            .steady_speed(|w| port.load_torque / self.max_torque(w).max(1e-9))
    }
    /// Every state at the steady point of `speed` and `load_torque`.
    fn steady_state(&self, speed: f64, load_torque: f64) -> Result<Vec<f64>, String>;
    /// A plant with memory (a delay line) starts its history at `(t, y)`.
    fn start_history(&self, _t: f64, _y: &[f64]) {}
    /// A plant with memory records the accepted state `(t, y)`.
    fn accept_step(&self, _t: f64, _y: &[f64]) {}
    /// Appends the plant's memory to a snapshot.
    fn save_history(&self, _out: &mut StateWriter) {}
    /// Reads back the memory `save_history` wrote.
    fn restore_history(&self, _data: &mut StateReader) -> Result<(), String> {
        Ok(())
    }
    /// The right-hand side at time `t`; the crankshaft's derivative is the
    /// port's (it overwrites `dy[omega_index]`). Returns the outputs at `y`.
    fn rhs(&self, t: f64, y: &[f64], port: &PortInputs, dy: &mut [f64]) -> Self::Outputs;
    fn outputs(&self, t: f64, y: &[f64], port: &PortInputs) -> Self::Outputs;
    fn brake_torque(out: &Self::Outputs) -> f64;
}

/// Largest state vector an engine may have (the stack buffer of the port).
pub const MAX_STATES: usize = 20;

/// What the port hands the plant: the inputs held over the step and the
/// stall latch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PortInputs {
    pub speed_setpoint: f64,
    pub speed_bias: f64,
    pub droop: f64,
    pub load_torque: f64,
    pub stalled: bool,
}

impl PortInputs {
    /// The governor's speed reference law for an engine of `rated_speed`.
    pub fn speed_reference(&self, rated_speed: f64) -> SpeedReference {
        SpeedReference {
            setpoint: self.speed_setpoint,
            bias: self.speed_bias,
            droop: self.droop,
            rated_speed,
        }
    }

    /// The speed the governor regulates to at its load-fraction estimate
    /// `load`. A stalled engine's controller has shut it down: a reference
    /// of zero drives a speed governor to its closed limit.
    pub fn commanded_speed(&self, rated_speed: f64, load: f64) -> f64 {
        if self.stalled {
            0.0
        } else {
            self.speed_reference(rated_speed).at(load)
        }
    }
}

/// How far a declared rating may exceed what the engine makes at its rated
/// speed (the 3 % of a sized engine's check).
const RATING_TOLERANCE: f64 = 0.03;

/// A rating above what the engine makes at its rated speed is a user's error:
/// say what the engine makes and how to get the rating asked for.
fn check_rating<P: EnginePlant>(plant: &P, rated_power: f64) -> Result<(), String> {
    let w = plant.rated_speed();
    let most = plant.max_torque(w) * w;
    if rated_power > most * (1.0 + RATING_TOLERANCE) {
        return Err(format!(
            "rated_power {:.0} kW is more than this engine makes at rated_speed {:.0} rpm ({:.0} kW at its maximum torque); lower rated_power, or build an engine for it (DieselEngine: turbo_sizing 1 with its displacement; GasEngine: engine_size 1)",
            rated_power / 1e3,
            w * RPM_PER_RAD_S,
            most / 1e3
        ));
    }
    Ok(())
}

/// Inputs and parameters the right-hand side reads, held over a step.
#[derive(Debug, Clone, Copy)]
struct PortHeld {
    port: PortInputs,
    shaft_speed: f64,
    inertia: f64,
    mode: ShaftMode,
}

impl PortHeld {
    fn new(p: &PortVars, r: &port::SharingVars, v: &Values, stalled: bool) -> PortHeld {
        PortHeld {
            port: PortInputs {
                speed_setpoint: v.real(p.speed_setpoint),
                speed_bias: v.real(r.speed_bias),
                droop: v.real(r.droop),
                load_torque: v.real(p.load_torque),
                stalled,
            },
            shaft_speed: v.real(p.shaft_speed),
            inertia: v.real(p.shaft_inertia),
            mode: ShaftMode::from_values(v, p.shaft_mode),
        }
    }
}

/// The plant with the port around it, on the kit's integrator.
struct System<P> {
    plant: P,
    held: Held<PortHeld>,
}

impl<P: EnginePlant> System<P> {
    /// Holds the port's inputs now in `values` for the next evaluations,
    /// keeping the stall latch; returns what it holds.
    fn hold(&self, values: &Values) -> PortHeld {
        self.held.update(|h| {
            *h = PortHeld::new(&port::PORT, &P::SHARING, values, h.port.stalled);
            *h
        })
    }

    /// The plant's view of the state: in shaft_mode 1 the crankshaft turns at
    /// the imposed shaft speed (its state is held inert).
    fn view(&self, h: &PortHeld, y: &[f64]) -> [f64; MAX_STATES] {
        let n = self.plant.dim();
        let mut yp = [0.0; MAX_STATES];
        yp[..n].copy_from_slice(&y[..n]);
        if h.mode == ShaftMode::SpeedDriven {
            yp[self.plant.omega_index()] = h.shaft_speed;
        }
        yp
    }

    fn outputs(&self, t: f64, y: &[f64]) -> (P::Outputs, PortHeld, f64) {
        let h = self.held.get();
        let yp = self.view(&h, y);
        let n = self.plant.dim();
        let out = self.plant.outputs(t, &yp[..n], &h.port);
        (out, h, yp[self.plant.omega_index()])
    }
}

impl<P: EnginePlant> OdeSystem for System<P> {
    fn dim(&self) -> usize {
        self.plant.dim()
    }

    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        let h = self.held.get();
        let yp = self.view(&h, y);
        let n = self.plant.dim();
        let out = self.plant.rhs(t, &yp[..n], &h.port, &mut dy[..n]);
        let w = self.plant.omega_index();
        dy[w] = match h.mode {
            // the crankshaft at the inertia set now (shaft_inertia is
            // tunable; the plant was built with the one at the start)
            ShaftMode::Integrated => Crankshaft { inertia: h.inertia }.acceleration_at(
                yp[w],
                P::brake_torque(&out),
                h.port.load_torque,
            ),
            ShaftMode::SpeedDriven => 0.0,
        };
    }

    fn accepted(&self, t: f64, y: &[f64]) {
        self.plant.accept_step(t, y);
    }
}

/// An engine plant as an FMU model.
pub struct EngineFmu<P: EnginePlant> {
    maps: P::Maps,
    integrator: Option<Integrator<System<P>>>,
    /// A stepping input changed since the last step (seen by a refresh).
    restart: bool,
    /// The host's relative tolerance, if it set one.
    tolerance: Option<f64>,
}

fn options<P: EnginePlant>(plant: &P, tolerance: Option<f64>) -> IntegratorOptions {
    IntegratorOptions {
        rtol: plant.rtol(),
        atol: plant.atol(),
        max_internal_step: plant.max_internal_step(),
        max_steps_per_advance: 1_000_000,
        method: Method::Bdf,
    }
    .at_tolerance(tolerance)
}

impl<P: EnginePlant> EngineFmu<P> {
    fn new_integrator(
        &self,
        plant: P,
        held: PortHeld,
        t: f64,
        y: &[f64],
    ) -> Result<Integrator<System<P>>, String> {
        if plant.dim() > MAX_STATES {
            return Err(format!(
                "the plant has {} states; at most {MAX_STATES} are supported",
                plant.dim()
            ));
        }
        let opts = options(&plant, self.tolerance);
        let system = System {
            plant,
            held: Held::new(held),
        };
        Integrator::new(system, t, y, opts).map_err(|e| e.to_string())
    }

    fn write_outputs(&self, values: &mut Values) -> Result<(), String> {
        let int = self
            .integrator
            .as_ref()
            .ok_or("the model was not initialized")?;
        let p = port::PORT;
        let (out, h, speed) = int.system().outputs(int.time(), int.state());
        let speed = speed.max(0.0);
        let brake = P::brake_torque(&out);
        values.set_real(p.engine_speed, speed);
        values.set_real(p.brake_torque, brake);
        values.set_real(p.mechanical_power, brake * speed);
        values.set_boolean(p.stalled, h.port.stalled);
        declared::write_outputs(P::table(), &out, values);
        match values.reals.iter().position(|x| !x.is_finite()) {
            Some(i) => Err(format!("output with value reference {i} became non-finite")),
            None => Ok(()),
        }
    }
}

impl<P: EnginePlant> Model for EngineFmu<P> {
    fn info() -> &'static ModelInfo {
        P::info()
    }

    fn instantiate(resources: &Path, _start: &Values) -> Result<Self, String> {
        Ok(EngineFmu {
            maps: P::load_maps(resources)?,
            integrator: None,
            restart: false,
            tolerance: None,
        })
    }

    fn use_tolerance(&mut self, tolerance: Option<f64>) {
        self.tolerance = tolerance;
    }

    fn initialize(&mut self, time: f64, values: &mut Values, log: &Logger) -> Result<(), String> {
        let p = port::PORT;
        let plant = P::build(&self.maps, values)?;
        check_rating(&plant, values.real(P::SHARING.rated_power))?;
        let held = PortHeld::new(&p, &P::SHARING, values, false);
        let load = held.port.load_torque;
        // The steady point: speed error zero at the speed the shaft turns at.
        let speed = match held.mode {
            ShaftMode::Integrated => plant.steady_speed(&held.port),
            ShaftMode::SpeedDriven => held.shaft_speed,
        };
        let stall_speed = values.real(p.stall_speed);
        let y = if speed <= stall_speed {
            Err(format!(
                "the steady speed is at or below stall_speed ({:.0} rpm)",
                stall_speed * RPM_PER_RAD_S
            ))
        } else {
            plant.steady_state(speed, load)
        }
        .map_err(|e| {
            format!(
                "no steady operating point at {:.0} rpm and load_torque {:.0} N.m ({:.0} lbf.ft): {e}",
                speed * RPM_PER_RAD_S,
                load,
                load * LBFFT_PER_NM
            )
        })?;
        plant.start_history(time, &y);
        self.integrator = Some(self.new_integrator(plant, held, time, &y)?);
        self.write_outputs(values)?;
        log.event(&format!(
            "steady start at {:.1} rpm, {:.0} N.m",
            speed * RPM_PER_RAD_S,
            load
        ));
        Ok(())
    }

    fn do_step(
        &mut self,
        time: f64,
        end: f64,
        values: &mut Values,
        log: &Logger,
    ) -> Result<(), StepError> {
        let p = port::PORT;
        let int = self
            .integrator
            .as_mut()
            .ok_or("the model was not initialized")?;
        let changed = int.system().plant.tune(values);
        if std::mem::take(&mut self.restart) || changed {
            let y = int.state().to_vec();
            int.reset(time, &y).map_err(|e| e.to_string())?;
        }
        let h = int.system().hold(values);
        let was_stalled = h.port.stalled;
        let stall_speed = values.real(p.stall_speed);
        let omega = int.system().plant.omega_index();
        let mut stalled_now = was_stalled;
        let advanced = int.advance_to(end, |_, y| {
            let w = match h.mode {
                ShaftMode::Integrated => y[omega],
                ShaftMode::SpeedDriven => h.shaft_speed,
            };
            stalled_now |= w < stall_speed;
        });
        if let Err(e) = advanced {
            let reached = int.stopped_short(&e);
            let message = format!("integration from {time} s to {end} s failed: {e}");
            if reached.is_some() {
                self.write_outputs(values)?;
            }
            return Err(StepError::stopped(reached, message));
        }
        if stalled_now && !was_stalled {
            int.system().held.update(|h| h.port.stalled = true);
            log.event(&format!(
                "engine stalled before t = {end} s (speed below stall_speed {:.0} rpm): shut down",
                stall_speed * RPM_PER_RAD_S
            ));
            // The controller switched: restart the solver from here.
            let y = int.state().to_vec();
            int.reset(end, &y).map_err(|e| e.to_string())?;
        }
        Ok(self.write_outputs(values)?)
    }

    fn refresh_outputs(&mut self, values: &mut Values) -> Result<(), String> {
        if let Some(int) = &self.integrator {
            self.restart |= int.system().plant.tune(values);
            int.system().hold(values);
        }
        self.write_outputs(values)
    }

    fn save(&self, out: &mut Vec<f64>) {
        let mut w = StateWriter::new(out);
        w.flag(self.integrator.is_some());
        if let Some(int) = &self.integrator {
            w.flag(int.system().held.get().port.stalled);
            int.system().plant.save_history(&mut w);
            int.snapshot().write(&mut w);
        }
    }

    fn restore(&mut self, data: &[f64], values: &Values) -> Result<(), String> {
        let p = port::PORT;
        let what = format!("the saved {} state", P::info().identifier);
        let mut r = StateReader::new(data, &what);
        if !r.flag()? {
            self.integrator = None;
            return r.finish();
        }
        let held = PortHeld::new(&p, &P::SHARING, values, r.flag()?);
        // Restored into a fresh instance (saved after initialization): a
        // plant built from the restored parameters.
        let fresh = match self.integrator {
            Some(_) => None,
            None => Some(P::build(&self.maps, values)?),
        };
        let plant = match (&fresh, &self.integrator) {
            (Some(plant), _) => plant,
            (None, Some(int)) => &int.system().plant,
            (None, None) => return Err("no plant to restore into".into()),
        };
        plant.tune(values);
        plant.restore_history(&mut r)?;
        let snap = IntegratorSnapshot::read(&mut r).map_err(|e| e.to_string())?;
        r.finish()?;
        match fresh {
            Some(plant) => {
                self.integrator =
                    Some(self.new_integrator(plant, held, snap.time(), snap.state())?)
            }
            None => {
                if let Some(int) = &self.integrator {
                    int.system().held.set(held);
                }
            }
        }
        let int = self.integrator.as_mut().ok_or("no integrator")?;
        int.restore(&snap).map_err(|e| e.to_string())
    }
}
