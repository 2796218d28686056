//! A tiny model for the kit's own tests: a first-order lag
//! `dx/dt = (u - x) / tau`, solved by the real integrator.

use std::path::Path;

use crate::logger::Logger;
use crate::model::{Model, ModelInfo, StepError};
use crate::units::{DIMENSIONLESS, SECOND};
use crate::variables::{BoolVar, IntVar, RealVar, Values, Var};
use spool_numerics::held::Held;
use spool_numerics::integrator::{Integrator, IntegratorOptions, IntegratorSnapshot, OdeSystem};
use std::sync::Arc;

pub const U: RealVar = RealVar(0);
pub const X: RealVar = RealVar(1);
pub const TAU: RealVar = RealVar(2);
pub const X0: RealVar = RealVar(3);
pub const PANIC: BoolVar = BoolVar(0);
pub const MAX_STEPS: IntVar = IntVar(0);

static VARIABLES: &[Var] = &[
    Var::real(U, "u", "input")
        .input()
        .unit(DIMENSIONLESS)
        .start(0.0)
        .range(-10.0, 10.0),
    Var::real(X, "x", "lagged input")
        .output()
        .unit(DIMENSIONLESS),
    Var::real(TAU, "tau", "time constant")
        .tunable()
        .unit(SECOND)
        .start(1.0)
        .range(0.01, 100.0),
    Var::real(X0, "x0", "offset added at start")
        .fixed()
        .unit(DIMENSIONLESS)
        .start(0.0)
        .range(-1.0, 1.0),
    Var::boolean(
        PANIC,
        "panic_in_step",
        "makes the next step panic (tests the C boundary)",
    )
    .input(),
    Var::integer(
        MAX_STEPS,
        "max_steps",
        "the integrator's budget of steps per doStep (a small one makes a long step stop short)",
    )
    .fixed()
    .start(100_000.0)
    .range(1.0, 1e6),
];

pub static INFO: ModelInfo = ModelInfo {
    identifier: "Lag",
    description: "first-order lag for the kit's tests",
    documentation: "",
    variables: VARIABLES,
    resources: &[],
    default_start: 0.0,
    default_stop: 1.0,
    default_step: 0.1,
};

struct Eq {
    held: Arc<Held<(f64, f64)>>,
}

impl OdeSystem for Eq {
    fn dim(&self) -> usize {
        1
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        let (u, tau) = self.held.get();
        dy[0] = (u - y[0]) / tau;
    }
}

pub struct Lag {
    held: Arc<Held<(f64, f64)>>,
    int: Option<Integrator<Eq>>,
    tolerance: Option<f64>,
}

impl Model for Lag {
    fn info() -> &'static ModelInfo {
        &INFO
    }
    fn instantiate(_: &Path, _: &Values) -> Result<Self, String> {
        Ok(Lag {
            held: Arc::new(Held::new((0.0, 1.0))),
            int: None,
            tolerance: None,
        })
    }
    fn use_tolerance(&mut self, tolerance: Option<f64>) {
        self.tolerance = tolerance;
    }
    fn initialize(&mut self, t: f64, v: &mut Values, _: &Logger) -> Result<(), String> {
        self.held.set((v.real(U), v.real(TAU)));
        let x = v.real(U) + v.real(X0);
        if x.abs() > 10.0 {
            return Err(format!(
                "no steady start: u + x0 = {x} is outside [-10, 10]"
            ));
        }
        let eq = Eq {
            held: self.held.clone(),
        };
        let opts = IntegratorOptions {
            max_steps_per_advance: v.integer(MAX_STEPS) as usize,
            ..IntegratorOptions::new(1e-8, vec![1e-10]).at_tolerance(self.tolerance)
        };
        self.int = Some(Integrator::new(eq, t, &[x], opts).map_err(|e| e.to_string())?);
        v.set_real(X, x);
        Ok(())
    }
    /// In range each, refused together: what `check_values` is for.
    fn check_values(&self, v: &Values) -> Result<(), String> {
        if v.real(U) > 9.0 && v.real(X0) > 0.0 {
            return Err(format!(
                "u = {} above 9 with x0 = {} above 0 is refused",
                v.real(U),
                v.real(X0)
            ));
        }
        Ok(())
    }
    fn do_step(&mut self, _t: f64, end: f64, v: &mut Values, _: &Logger) -> Result<(), StepError> {
        assert!(!v.boolean(PANIC), "asked to panic");
        self.held.set((v.real(U), v.real(TAU)));
        let int = self.int.as_mut().ok_or("not initialized")?;
        let advanced = int.advance_to(end, |_, _| {});
        v.set_real(X, int.state()[0]);
        advanced.map_err(|e| StepError::stopped(int.stopped_short(&e), e.to_string()))?;
        Ok(())
    }
    fn save(&self, out: &mut Vec<f64>) {
        if let Some(int) = &self.int {
            int.snapshot().to_f64s(out);
        }
    }
    fn restore(&mut self, data: &[f64], v: &Values) -> Result<(), String> {
        self.held.set((v.real(U), v.real(TAU)));
        let snap = IntegratorSnapshot::from_f64s(data).map_err(|e| e.to_string())?;
        self.int
            .as_mut()
            .ok_or("not initialized")?
            .restore(&snap)
            .map_err(|e| e.to_string())
    }
}
