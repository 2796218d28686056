//! One FMU instance: the state machine, value checks and the error path,
//! generic over the model. The FFI layer turns C calls into these methods.

use std::path::PathBuf;

use crate::logger::{Logger, Status};
use crate::model::{Model, StepError};
use crate::snapshot::Snapshot;
use crate::state_table::{Call, State, allowed};
use crate::variables::{SetPhase, Values, VarTable, VarType};

/// The tightest relative tolerance a host may set: below it a step's error
/// test would ask for more than double precision holds.
pub const MIN_TOLERANCE: f64 = 1e-12;

/// Tolerance for matching the host's communication point to the FMU's time:
/// libcosim counts time in integer nanoseconds.
fn time_tolerance(t: f64) -> f64 {
    1e-8 + 1e-12 * t.abs()
}

/// The calls of the FMI 2.0 co-simulation API, on safe Rust arguments, for
/// whichever model the instance holds.
pub trait Fmi2Api: Send {
    fn log_error(&self, msg: &str);
    /// Puts the instance into the error state (after a caught panic).
    fn poison(&mut self, msg: &str);
    fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status;
    /// `tolerance`: the host's relative tolerance, which the model's solver then uses.
    fn setup_experiment(&mut self, start: f64, stop: Option<f64>, tolerance: Option<f64>)
    -> Status;
    fn enter_initialization_mode(&mut self) -> Status;
    fn exit_initialization_mode(&mut self) -> Status;
    fn terminate(&mut self) -> Status;
    fn reset(&mut self) -> Status;
    fn get(&mut self, ty: VarType, vrs: &[u32], out: &mut [f64]) -> Status;
    fn set(&mut self, ty: VarType, vrs: &[u32], values: &[f64]) -> Status;
    fn get_string(&mut self, vrs: &[u32]) -> Status;
    fn set_string(&mut self, vrs: &[u32]) -> Status;
    fn get_fmu_state(&mut self) -> Result<Snapshot, Status>;
    fn set_fmu_state(&mut self, s: &Snapshot) -> Status;
    fn serialize_fmu_state(&mut self, s: &Snapshot) -> Result<Vec<u8>, Status>;
    fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<Snapshot, Status>;
    /// A call this FMU declares it does not support (directional derivatives,
    /// input derivatives, asynchronous steps); refused with a message.
    fn unsupported(&mut self, call: Call, function: &str) -> Status;
    fn do_step(&mut self, t: f64, h: f64) -> Status;
    fn last_successful_time(&mut self) -> Result<f64, Status>;
    fn terminated(&mut self) -> Result<bool, Status>;
    fn do_step_status(&mut self) -> Result<Status, Status>;
}

pub struct Instance<M: Model> {
    name: String,
    guid: String,
    table: VarTable,
    resources: PathBuf,
    log: Logger,
    state: State,
    values: Values,
    model: M,
    time: f64,
    stop: Option<f64>,
    last_status: Status,
    /// The outputs in `values` are not those of the inputs and parameters
    /// now set: after a set between steps (refresh them), or in
    /// initialization mode (solve the steady start for them).
    outputs_stale: bool,
}

impl<M: Model> Instance<M> {
    /// `fmi2Instantiate` after the FFI layer has checked the arguments.
    pub fn new(
        name: &str,
        guid: &str,
        resources: PathBuf,
        log: Logger,
    ) -> Result<Instance<M>, (Logger, String)> {
        let info = M::info();
        let table = match info.table() {
            Ok(t) => t,
            Err(e) => return Err((log, e)),
        };
        let own = table.guid(info.identifier);
        if guid != own {
            return Err((
                log,
                format!(
                    "fmi2Instantiate: GUID {guid} does not match this {} binary ({own}); \
                     the modelDescription.xml and the binary come from different builds",
                    info.identifier
                ),
            ));
        }
        let values = table.start_values();
        let model = match M::instantiate(&resources, &values) {
            Ok(m) => m,
            Err(e) => return Err((log, format!("fmi2Instantiate: {e}"))),
        };
        Ok(Instance {
            name: name.to_string(),
            guid: own,
            table,
            resources,
            log,
            state: State::Instantiated,
            values,
            model,
            time: 0.0,
            stop: None,
            last_status: Status::Ok,
            outputs_stale: false,
        })
    }

    /// Refuses a call in the wrong state, naming the function and the state.
    fn check(&self, call: Call, function: &str) -> Result<(), Status> {
        if allowed(call, self.state) {
            self.log.trace(|| format!("{}: {function}", self.name));
            Ok(())
        } else {
            self.log.error(&format!(
                "{function}: illegal call sequence: not allowed in state {:?}",
                self.state
            ));
            Err(Status::Error)
        }
    }

    fn fail(&mut self, msg: &str) -> Status {
        self.log.error(msg);
        self.state = State::Error;
        Status::Error
    }

    fn snapshot(&self) -> Snapshot {
        let mut model = Vec::new();
        self.model.save(&mut model);
        Snapshot {
            time: self.time,
            state: self.state,
            values: self.values.clone(),
            model,
        }
    }

    fn shape(&self) -> (usize, usize, usize) {
        (
            self.table.count(VarType::Real),
            self.table.count(VarType::Integer),
            self.table.count(VarType::Boolean),
        )
    }

    /// Whether a get of `vrs` reads a value the model computes (an output or
    /// a calculated parameter: only those need a refresh).
    fn reads_an_output(&self, ty: VarType, vrs: &[u32]) -> bool {
        vrs.iter()
            .any(|vr| self.table.get(ty, *vr).is_some_and(|v| v.is_calculated()))
    }

    fn type_name(ty: VarType) -> &'static str {
        match ty {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
        }
    }
}

impl<M: Model> Fmi2Api for Instance<M> {
    fn log_error(&self, msg: &str) {
        self.log.error(msg);
    }

    fn poison(&mut self, msg: &str) {
        self.fail(msg);
    }

    fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        if let Err(s) = self.check(Call::SetDebugLogging, "fmi2SetDebugLogging") {
            return s;
        }
        match self.log.configure(on, categories) {
            Ok(()) => Status::Ok,
            Err(e) => {
                self.log.error(&format!("fmi2SetDebugLogging: {e}"));
                Status::Error
            }
        }
    }

    fn setup_experiment(
        &mut self,
        start: f64,
        stop: Option<f64>,
        tolerance: Option<f64>,
    ) -> Status {
        if let Err(s) = self.check(Call::SetupExperiment, "fmi2SetupExperiment") {
            return s;
        }
        if !start.is_finite() || stop.is_some_and(|s| !(s.is_finite() && s >= start)) {
            self.log.error(&format!(
                "fmi2SetupExperiment: startTime {start} and stopTime {stop:?} must be finite with stopTime >= startTime"
            ));
            return Status::Error;
        }
        if let Some(tol) = tolerance
            && !(MIN_TOLERANCE..1.0).contains(&tol)
        {
            self.log.error(&format!(
                "fmi2SetupExperiment: tolerance {tol} must be a relative tolerance from {MIN_TOLERANCE:e} to below 1 \
                 (or not defined: the FMU's own)"
            ));
            return Status::Error;
        }
        self.time = start;
        self.stop = stop;
        self.model.use_tolerance(tolerance);
        Status::Ok
    }

    fn enter_initialization_mode(&mut self) -> Status {
        if let Err(s) = self.check(Call::EnterInitializationMode, "fmi2EnterInitializationMode") {
            return s;
        }
        self.state = State::InitializationMode;
        self.outputs_stale = true;
        Status::Ok
    }

    fn exit_initialization_mode(&mut self) -> Status {
        if let Err(s) = self.check(Call::ExitInitializationMode, "fmi2ExitInitializationMode") {
            return s;
        }
        if let Err(e) = self.model.check_values(&self.values) {
            return self.fail(&format!("fmi2ExitInitializationMode: {e}"));
        }
        // A steady start already solved for outputs read in initialization
        // mode, with nothing set since, is the one the FMU starts from.
        if self.outputs_stale
            && let Err(e) = self
                .model
                .initialize(self.time, &mut self.values, &self.log)
        {
            return self.fail(&format!("fmi2ExitInitializationMode: {e}"));
        }
        self.outputs_stale = false;
        self.state = State::StepComplete;
        Status::Ok
    }

    fn terminate(&mut self) -> Status {
        if let Err(s) = self.check(Call::Terminate, "fmi2Terminate") {
            return s;
        }
        self.state = State::Terminated;
        Status::Ok
    }

    fn reset(&mut self) -> Status {
        if let Err(s) = self.check(Call::Reset, "fmi2Reset") {
            return s;
        }
        let values = self.table.start_values();
        match M::instantiate(&self.resources, &values) {
            Ok(m) => {
                self.model = m;
                self.values = values;
                self.state = State::Instantiated;
                self.time = 0.0;
                self.stop = None;
                self.last_status = Status::Ok;
                Status::Ok
            }
            Err(e) => self.fail(&format!("fmi2Reset: {e}")),
        }
    }

    fn get(&mut self, ty: VarType, vrs: &[u32], out: &mut [f64]) -> Status {
        let function = match ty {
            VarType::Real => "fmi2GetReal",
            VarType::Integer => "fmi2GetInteger",
            VarType::Boolean => "fmi2GetBoolean",
        };
        if let Err(s) = self.check(Call::Get, function) {
            return s;
        }
        if self.outputs_stale && self.reads_an_output(ty, vrs) {
            let result = if self.state == State::InitializationMode {
                // The value the FMU will start from, given what is set so far.
                self.model
                    .initialize(self.time, &mut self.values, &self.log)
                    .map_err(|e| format!("{function} in initialization mode: {e}"))
            } else {
                self.model
                    .refresh_outputs(&mut self.values)
                    .map_err(|e| format!("{function}: {e}"))
            };
            if let Err(e) = result {
                return self.fail(&e);
            }
            self.outputs_stale = false;
        }
        for (vr, o) in vrs.iter().zip(out.iter_mut()) {
            *o = match (ty, self.table.get(ty, *vr)) {
                (_, None) => {
                    self.log.error(&format!(
                        "{function}: value reference {vr} is not a {} variable of this FMU",
                        Self::type_name(ty)
                    ));
                    return Status::Error;
                }
                (VarType::Real, Some(_)) => self.values.reals[*vr as usize],
                (VarType::Integer, Some(_)) => f64::from(self.values.integers[*vr as usize]),
                (VarType::Boolean, Some(_)) => {
                    f64::from(u8::from(self.values.booleans[*vr as usize]))
                }
            };
        }
        Status::Ok
    }

    fn set(&mut self, ty: VarType, vrs: &[u32], values: &[f64]) -> Status {
        let function = match ty {
            VarType::Real => "fmi2SetReal",
            VarType::Integer => "fmi2SetInteger",
            VarType::Boolean => "fmi2SetBoolean",
        };
        if let Err(s) = self.check(Call::Set, function) {
            return s;
        }
        let phase = if self.state == State::StepComplete {
            SetPhase::Running
        } else {
            SetPhase::BeforeInitialization
        };
        // Check all first, so a refused call changes nothing.
        for (vr, x) in vrs.iter().zip(values) {
            let Some(v) = self.table.get(ty, *vr) else {
                self.log.error(&format!(
                    "{function}: value reference {vr} is not a {} variable of this FMU",
                    Self::type_name(ty)
                ));
                return Status::Error;
            };
            if !v.settable(phase) {
                self.log.error(&format!(
                    "{function}: {} ({:?}, {:?}) cannot be set {}",
                    v.name,
                    v.causality,
                    v.variability,
                    match phase {
                        SetPhase::BeforeInitialization => "by the host",
                        SetPhase::Running => "after initialization",
                    }
                ));
                return Status::Error;
            }
            if !x.is_finite() {
                self.log.error(&format!(
                    "{function}: {} = {x} is not a finite number; allowed range {}",
                    v.name,
                    v.range_text()
                ));
                return Status::Error;
            }
            if *x < v.min || *x > v.max {
                self.log.error(&format!(
                    "{function}: {} = {x} is out of range; allowed range {}",
                    v.name,
                    v.range_text()
                ));
                return Status::Error;
            }
        }
        self.outputs_stale |= !vrs.is_empty()
            && matches!(self.state, State::InitializationMode | State::StepComplete);
        for (vr, x) in vrs.iter().zip(values) {
            let i = *vr as usize;
            match ty {
                VarType::Real => self.values.reals[i] = *x,
                VarType::Integer => self.values.integers[i] = *x as i32,
                VarType::Boolean => self.values.booleans[i] = *x != 0.0,
            }
        }
        Status::Ok
    }

    fn get_string(&mut self, vrs: &[u32]) -> Status {
        if let Err(s) = self.check(Call::Get, "fmi2GetString") {
            return s;
        }
        if vrs.is_empty() {
            return Status::Ok;
        }
        self.log.error(&format!(
            "fmi2GetString: this FMU has no String variables (value reference {})",
            vrs[0]
        ));
        Status::Error
    }

    fn set_string(&mut self, vrs: &[u32]) -> Status {
        if let Err(s) = self.check(Call::Set, "fmi2SetString") {
            return s;
        }
        if vrs.is_empty() {
            return Status::Ok;
        }
        self.log.error(&format!(
            "fmi2SetString: this FMU has no String variables (value reference {})",
            vrs[0]
        ));
        Status::Error
    }

    fn get_fmu_state(&mut self) -> Result<Snapshot, Status> {
        self.check(Call::GetFmuState, "fmi2GetFMUstate")?;
        Ok(self.snapshot())
    }

    fn set_fmu_state(&mut self, s: &Snapshot) -> Status {
        if let Err(st) = self.check(Call::SetFmuState, "fmi2SetFMUstate") {
            return st;
        }
        if s.values.reals.len() != self.values.reals.len()
            || s.values.integers.len() != self.values.integers.len()
            || s.values.booleans.len() != self.values.booleans.len()
        {
            self.log.error(
                "fmi2SetFMUstate: the state belongs to another model (variable counts differ)",
            );
            return Status::Error;
        }
        match self.model.restore(&s.model, &s.values) {
            Ok(()) => {
                self.values = s.values.clone();
                self.time = s.time;
                self.state = s.state;
                self.outputs_stale = s.state == State::InitializationMode;
                Status::Ok
            }
            Err(e) => {
                self.log.error(&format!("fmi2SetFMUstate: {e}"));
                Status::Error
            }
        }
    }

    fn serialize_fmu_state(&mut self, s: &Snapshot) -> Result<Vec<u8>, Status> {
        self.check(Call::SerializeFmuState, "fmi2SerializeFMUstate")?;
        Ok(s.to_bytes(&self.guid))
    }

    fn deserialize_fmu_state(&mut self, bytes: &[u8]) -> Result<Snapshot, Status> {
        self.check(Call::SerializeFmuState, "fmi2DeSerializeFMUstate")?;
        Snapshot::from_bytes(bytes, &self.guid, self.shape()).map_err(|e| {
            self.log.error(&format!("fmi2DeSerializeFMUstate: {e}"));
            Status::Error
        })
    }

    fn unsupported(&mut self, call: Call, function: &str) -> Status {
        if let Err(s) = self.check(call, function) {
            return s;
        }
        self.log.error(&format!(
            "{function}: not supported by this FMU (see the capability flags in modelDescription.xml)"
        ));
        Status::Error
    }

    fn do_step(&mut self, t: f64, h: f64) -> Status {
        if let Err(s) = self.check(Call::DoStep, "fmi2DoStep") {
            return s;
        }
        if !t.is_finite() || !h.is_finite() || h <= 0.0 {
            self.log.error(&format!(
                "fmi2DoStep: currentCommunicationPoint {t} and communicationStepSize {h} must be finite with a positive step"
            ));
            return Status::Error;
        }
        if (t - self.time).abs() > time_tolerance(self.time) {
            self.log.error(&format!(
                "fmi2DoStep: currentCommunicationPoint {t} s is not the last communication point {} s \
                 (steps must follow each other; restore a saved FMU state to go back)",
                self.time
            ));
            return Status::Error;
        }
        let end = t + h;
        if let Some(stop) = self.stop
            && end > stop + time_tolerance(stop)
        {
            self.log.error(&format!(
                "fmi2DoStep: the step ends at {end} s, after the stopTime {stop} s set in fmi2SetupExperiment"
            ));
            return Status::Error;
        }
        if let Err(e) = self.model.check_values(&self.values) {
            self.last_status = Status::Error;
            return self.fail(&format!("fmi2DoStep at t = {t} s: {e}"));
        }
        match self
            .model
            .do_step(self.time, end, &mut self.values, &self.log)
        {
            Ok(()) => {
                self.time = end;
                self.last_status = Status::Ok;
                self.outputs_stale = false;
                Status::Ok
            }
            Err(StepError::Failed(e)) => {
                self.last_status = Status::Error;
                self.fail(&format!("fmi2DoStep at t = {t} s: {e}"))
            }
            Err(StepError::Discarded { reached, message }) => {
                self.log.warning(&format!(
                    "fmi2DoStep from t = {t} s: stopped at {reached} s, before the step's end {end} s: {message} \
                     (the instance is valid at {reached} s: restore a saved FMU state to retry, or terminate)"
                ));
                self.state = State::StepFailed;
                self.last_status = Status::Discard;
                self.time = reached;
                self.outputs_stale = false;
                Status::Discard
            }
        }
    }

    fn last_successful_time(&mut self) -> Result<f64, Status> {
        self.check(Call::GetStatus, "fmi2GetRealStatus")?;
        Ok(self.time)
    }

    fn terminated(&mut self) -> Result<bool, Status> {
        self.check(Call::GetStatus, "fmi2GetBooleanStatus")?;
        Ok(false)
    }

    fn do_step_status(&mut self) -> Result<Status, Status> {
        self.check(Call::GetStatus, "fmi2GetStatus")?;
        Ok(self.last_status)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::logger::Sink;
    use crate::testing::{INFO, Lag, MAX_STEPS, PANIC, TAU, U, X, X0};
    use std::sync::{Arc, Mutex};

    type Log = Arc<Mutex<Vec<String>>>;

    fn lag() -> (Instance<Lag>, Log) {
        let got: Log = Arc::new(Mutex::new(Vec::new()));
        let g = got.clone();
        let sink: Sink = Box::new(move |_, c, m| g.lock().unwrap().push(format!("{c}: {m}")));
        let guid = INFO.guid().unwrap();
        let i = Instance::<Lag>::new(
            "t",
            &guid,
            PathBuf::from("/"),
            Logger::new(Some(sink), true),
        )
        .map_err(|(_, e)| e)
        .unwrap();
        (i, got)
    }

    fn last(log: &Log) -> String {
        log.lock().unwrap().last().cloned().unwrap_or_default()
    }

    fn running() -> (Instance<Lag>, Log) {
        let (mut i, log) = lag();
        assert_eq!(i.set(VarType::Real, &[U.0], &[2.0]), Status::Ok);
        assert_eq!(i.setup_experiment(0.0, None, None), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        (i, log)
    }

    fn x(i: &mut Instance<Lag>) -> f64 {
        let mut out = [0.0];
        assert_eq!(i.get(VarType::Real, &[X.0], &mut out), Status::Ok);
        out[0]
    }

    #[test]
    fn wrong_guid_is_refused_with_both_guids() {
        let err = Instance::<Lag>::new("t", "{nope}", PathBuf::from("/"), Logger::silent())
            .err()
            .unwrap()
            .1;
        assert!(
            err.contains("{nope}") && err.contains(&INFO.guid().unwrap()),
            "{err}"
        );
    }

    #[test]
    fn illegal_call_sequences_are_refused_and_named() {
        let (mut i, log) = lag();
        assert_eq!(i.do_step(0.0, 0.1), Status::Error);
        assert!(
            last(&log).contains("fmi2DoStep: illegal call sequence"),
            "{}",
            last(&log)
        );
        assert!(last(&log).contains("Instantiated"));
        let mut out = [0.0];
        assert_eq!(i.get(VarType::Real, &[X.0], &mut out), Status::Error);
        assert_eq!(i.exit_initialization_mode(), Status::Error);
        let (mut i, log) = running();
        assert_eq!(i.setup_experiment(0.0, None, None), Status::Error);
        assert!(last(&log).contains("fmi2SetupExperiment"));
        assert_eq!(i.terminate(), Status::Ok);
        assert_eq!(i.do_step(0.0, 0.1), Status::Error);
        assert!(last(&log).contains("Terminated"));
        assert_eq!(i.reset(), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
    }

    #[test]
    fn sets_are_checked_for_range_finiteness_and_causality() {
        let (mut i, log) = lag();
        assert_eq!(i.set(VarType::Real, &[U.0], &[f64::NAN]), Status::Error);
        assert!(
            last(&log).contains("u = NaN") && last(&log).contains("[-10, 10]"),
            "{}",
            last(&log)
        );
        assert_eq!(i.set(VarType::Real, &[TAU.0], &[1e9]), Status::Error);
        assert!(last(&log).contains("tau") && last(&log).contains("out of range"));
        assert_eq!(i.set(VarType::Real, &[X.0], &[1.0]), Status::Error);
        assert!(last(&log).contains("x (Output"));
        assert_eq!(i.set(VarType::Real, &[99], &[1.0]), Status::Error);
        assert!(last(&log).contains("value reference 99"));
        // A refused call changes nothing, even its valid part.
        assert_eq!(
            i.set(VarType::Real, &[U.0, TAU.0], &[3.0, -1.0]),
            Status::Error
        );
        assert_eq!(i.values.reals[U.0 as usize], 0.0);
        let (mut i, log) = running();
        assert_eq!(i.set(VarType::Real, &[X0.0], &[0.5]), Status::Error);
        assert!(last(&log).contains("x0") && last(&log).contains("after initialization"));
        assert_eq!(i.set(VarType::Real, &[TAU.0], &[2.0]), Status::Ok);
        assert_eq!(
            i.set(VarType::Real, &[U.0], &[f64::INFINITY]),
            Status::Error
        );
    }

    /// A host's tolerance outside what a relative tolerance can be is refused
    /// with the reason; one it may set reaches the solver: the lag's error at
    /// 1 s grows from the FMU's own 1e-8 to a loose 1e-3, within ten times
    /// each tolerance.
    #[test]
    fn a_host_tolerance_is_checked_and_reaches_the_solver() {
        for bad in [f64::NAN, f64::INFINITY, 0.0, -1e-4, 1e-13, 1.0] {
            let (mut i, log) = lag();
            assert_eq!(i.setup_experiment(0.0, None, Some(bad)), Status::Error);
            assert!(
                last(&log).contains("fmi2SetupExperiment: tolerance"),
                "{bad}: {}",
                last(&log)
            );
        }
        let error_at_1s = |tolerance: Option<f64>| {
            let (mut i, _) = lag();
            assert_eq!(i.setup_experiment(0.0, None, tolerance), Status::Ok);
            assert_eq!(i.enter_initialization_mode(), Status::Ok);
            assert_eq!(i.exit_initialization_mode(), Status::Ok);
            assert_eq!(i.set(VarType::Real, &[U.0], &[5.0]), Status::Ok);
            assert_eq!(i.do_step(0.0, 1.0), Status::Ok);
            (x(&mut i) - 5.0 * (1.0 - (-1.0f64).exp())).abs() / 5.0
        };
        let (own, loose) = (error_at_1s(None), error_at_1s(Some(1e-3)));
        assert!(own < 1e-7, "{own}");
        assert!(loose > 10.0 * own && loose < 1e-2, "{loose} vs {own}");
    }

    #[test]
    fn a_step_that_stops_short_is_discarded_with_the_time_it_reached() {
        let (mut i, log) = lag();
        assert_eq!(i.set(VarType::Integer, &[MAX_STEPS.0], &[40.0]), Status::Ok);
        assert_eq!(i.setup_experiment(0.0, None, None), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        let saved = i.get_fmu_state().unwrap();
        assert_eq!(i.set(VarType::Real, &[U.0], &[5.0]), Status::Ok);
        // 40 solver steps from a step change do not reach 10 s
        assert_eq!(i.do_step(0.0, 10.0), Status::Discard);
        assert!(last(&log).contains("stopped at"), "{}", last(&log));
        let reached = i.last_successful_time().unwrap();
        assert!(reached > 0.0 && reached < 10.0, "{reached}");
        assert_eq!(i.do_step_status(), Ok(Status::Discard));
        // the outputs are those at the time reached: the lag on its way to 5
        let exact = 5.0 * (1.0 - (-reached).exp());
        assert!((x(&mut i) - exact).abs() < 1e-6, "{} vs {exact}", x(&mut i));
        // no step from a failed one; the host goes back and retries shorter
        assert_eq!(i.do_step(reached, 0.1), Status::Error);
        assert_eq!(i.set_fmu_state(&saved), Status::Ok);
        assert_eq!(i.set(VarType::Real, &[U.0], &[5.0]), Status::Ok);
        assert_eq!(i.do_step(0.0, reached / 2.0), Status::Ok);
        assert_eq!(i.last_successful_time(), Ok(reached / 2.0));
    }

    #[test]
    fn steady_start_holds_and_steps_follow_the_lag() {
        let (mut i, _) = running();
        assert_eq!(x(&mut i), 2.0);
        assert_eq!(i.do_step(0.0, 1.0), Status::Ok);
        assert_eq!(x(&mut i), 2.0);
        assert_eq!(i.set(VarType::Real, &[U.0], &[3.0]), Status::Ok);
        assert_eq!(i.do_step(1.0, 1.0), Status::Ok);
        let want = 3.0 - (-1.0f64).exp();
        assert!((x(&mut i) - want).abs() < 1e-6, "{} vs {want}", x(&mut i));
    }

    #[test]
    fn outputs_in_initialization_mode_are_the_steady_start() {
        let (mut i, _) = lag();
        assert_eq!(i.setup_experiment(0.0, None, None), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.set(VarType::Real, &[U.0, X0.0], &[2.0, 0.5]), Status::Ok);
        assert_eq!(x(&mut i), 2.5);
        // A later set is seen by the next get, and the exit starts from it.
        assert_eq!(i.set(VarType::Real, &[U.0], &[-3.0]), Status::Ok);
        assert_eq!(x(&mut i), -2.5);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        assert_eq!(x(&mut i), -2.5);
        assert_eq!(i.do_step(0.0, 1.0), Status::Ok);
        // x0 offsets the start only: the lag then runs from -2.5 to u.
        let want = -3.0 + 0.5 * (-1.0f64).exp();
        assert!((x(&mut i) - want).abs() < 1e-6, "{} vs {want}", x(&mut i));
        // No steady start at the inputs set: the get says why, like the exit.
        let (mut i, log) = lag();
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.set(VarType::Real, &[U.0, X0.0], &[10.0, 1.0]), Status::Ok);
        let mut out = [0.0];
        assert_eq!(i.get(VarType::Real, &[X.0], &mut out), Status::Error);
        assert!(
            last(&log).contains("fmi2GetReal in initialization mode")
                && last(&log).contains("u + x0 = 11"),
            "{}",
            last(&log)
        );
    }

    #[test]
    fn values_refused_together_fail_the_exit_and_the_step_but_not_a_read() {
        let (mut i, log) = lag();
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.set(VarType::Real, &[U.0, X0.0], &[9.5, 0.2]), Status::Ok);
        assert!((x(&mut i) - 9.7).abs() < 1e-12);
        assert_eq!(i.exit_initialization_mode(), Status::Error);
        assert!(
            last(&log).contains("fmi2ExitInitializationMode") && last(&log).contains("u = 9.5"),
            "{}",
            last(&log)
        );
        let (mut i, log) = lag();
        assert_eq!(i.set(VarType::Real, &[X0.0], &[0.2]), Status::Ok);
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.exit_initialization_mode(), Status::Ok);
        assert_eq!(i.do_step(0.0, 0.1), Status::Ok);
        assert_eq!(i.set(VarType::Real, &[U.0], &[9.5]), Status::Ok);
        assert_eq!(i.do_step(0.1, 0.1), Status::Error);
        assert!(
            last(&log).contains("fmi2DoStep at t = 0.1 s") && last(&log).contains("u = 9.5"),
            "{}",
            last(&log)
        );
    }

    #[test]
    fn reading_a_parameter_in_initialization_mode_solves_nothing() {
        let (mut i, _) = lag();
        assert_eq!(i.enter_initialization_mode(), Status::Ok);
        assert_eq!(i.set(VarType::Real, &[U.0, X0.0], &[10.0, 1.0]), Status::Ok);
        let mut out = [0.0];
        assert_eq!(i.get(VarType::Real, &[TAU.0], &mut out), Status::Ok);
        assert_eq!(out[0], 1.0);
    }

    #[test]
    fn communication_points_must_follow_each_other() {
        let (mut i, log) = running();
        assert_eq!(i.do_step(0.0, 0.1), Status::Ok);
        assert_eq!(i.do_step(0.5, 0.1), Status::Error);
        assert!(last(&log).contains("not the last communication point"));
        // libcosim's integer nanoseconds: a point off by rounding is accepted.
        let (mut i, _) = running();
        assert_eq!(i.do_step(0.0, 0.1), Status::Ok);
        assert_eq!(i.do_step(0.1 + 4e-10, 0.1), Status::Ok);
        assert_eq!(i.do_step(0.2, -1.0), Status::Error);
    }

    #[test]
    fn restored_state_continues_bit_for_bit_also_serialized() {
        let (mut i, _) = running();
        i.set(VarType::Real, &[U.0], &[5.0]);
        i.do_step(0.0, 0.3);
        let s = i.get_fmu_state().unwrap();
        let bytes = i.serialize_fmu_state(&s).unwrap();
        let run = |i: &mut Instance<Lag>| {
            (0..5)
                .map(|k| {
                    i.do_step(0.3 + 0.1 * k as f64, 0.1);
                    x(i)
                })
                .collect::<Vec<_>>()
        };
        let a = run(&mut i);
        assert_eq!(i.set_fmu_state(&s), Status::Ok);
        let b = run(&mut i);
        let s2 = i.deserialize_fmu_state(&bytes).unwrap();
        assert_eq!(i.set_fmu_state(&s2), Status::Ok);
        let c = run(&mut i);
        assert_eq!(
            a.iter().map(|v| v.to_bits()).collect::<Vec<_>>(),
            b.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(a, c);
    }

    #[test]
    fn corrupt_state_is_refused_with_a_message() {
        let (mut i, log) = running();
        let s = i.get_fmu_state().unwrap();
        let mut bytes = i.serialize_fmu_state(&s).unwrap();
        bytes[20] ^= 1;
        assert!(i.deserialize_fmu_state(&bytes).is_err());
        assert!(last(&log).contains("fmi2DeSerializeFMUstate") && last(&log).contains("checksum"));
    }

    #[test]
    fn stop_time_bounds_the_steps() {
        let (mut i, log) = lag();
        i.setup_experiment(0.0, Some(1.0), None);
        i.enter_initialization_mode();
        i.exit_initialization_mode();
        assert_eq!(i.do_step(0.0, 1.0), Status::Ok);
        assert_eq!(i.do_step(1.0, 0.5), Status::Error);
        assert!(last(&log).contains("stopTime"));
    }

    #[test]
    fn a_panic_in_the_model_becomes_an_error_with_its_message() {
        let (i, log) = running();
        let mut comp = Box::new(i) as Box<dyn Fmi2Api>;
        comp.set(VarType::Boolean, &[PANIC.0], &[1.0]);
        let status =
            crate::ffi::guard_api(comp.as_mut(), "fmi2DoStep", |api| api.do_step(0.0, 0.1));
        assert_eq!(status, crate::ffi::fmi2Status::fmi2Error);
        assert!(
            last(&log).contains("panic") && last(&log).contains("asked to panic"),
            "{}",
            last(&log)
        );
        // The instance is now in the error state: no more steps.
        assert_eq!(comp.do_step(0.0, 0.1), Status::Error);
    }
}
