//! The integrator every Spool model runs on: an adapter over diffsol's BDF solver.
//!
//! Why it looks the way it does:
//!
//! * One `Bdf` solver lives for the whole simulation. It borrows the `OdeSolverProblem`, so both
//!   are owned together in a `self_cell` (no `Box::leak`, no `unsafe`).
//! * The Jacobian is a dense forward-difference Jacobian of [`OdeSystem::rhs`], computed column by
//!   column in [`NonLinearOpJacobian::jacobian_inplace`]. The equations are handed to diffsol
//!   directly (not through `OdeBuilder`), and `jacobian_sparsity()` is `None`, so diffsol never
//!   probes the right-hand side with NaNs to guess a sparsity pattern (models branch on states).
//! * FMI's get/set FMU state must continue bit for bit, but diffsol keeps history a caller cannot
//!   read or write (the BDF difference table is `pub(crate)`, and so are the equal-step counter,
//!   the Jacobian age and the Newton rate estimate). So [`Integrator::snapshot`] and
//!   [`Integrator::restore`] both mark the solver for a restart, and the next
//!   [`Integrator::advance_to`] rebuilds it from `(t, h, y, dy)` alone, first order, with a fresh
//!   Jacobian. Both paths then start from identical data and stay identical. A run that never
//!   takes a snapshot is never restarted.
//! * diffsol has no maximum step option. [`IntegratorOptions::max_internal_step`] is enforced
//!   with stop times: when the step the solver is about to take is longer than the limit, a stop
//!   time is set at `t + max_internal_step`, which makes diffsol rescale its history to land
//!   exactly there (changing `h` through `state_mut` would throw the history away instead).
//! * Steady stepping does not allocate (`numerics/tests/integrator_alloc.rs` checks it): the only
//!   late allocation diffsol made was the LU's pivot list growing the first time a Jacobian
//!   needed row swaps, so every new solver first factorises a matrix that needs all of them.

use std::any::Any;
use std::fmt;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use diffsol::error::OdeSolverError;
use diffsol::ode_solver::state::StateCommon;
use diffsol::{
    Bdf, BdfState, ConstantOp, DenseMatrix, DiffsolError, NalgebraContext, NalgebraLU, NalgebraMat,
    NalgebraVec, NonLinearOp, NonLinearOpJacobian, OdeEquations, OdeEquationsRef, OdeSolverConfig,
    OdeSolverMethod, OdeSolverOptions, OdeSolverProblem, OdeSolverState, OdeSolverStopReason, Op,
    RkState, Sdirk, StateRef, StateRefMut, Tableau, UnitCallable, Vector,
};
use self_cell::self_cell;

/// A set of first-order ODEs. The right-hand side reads only `&self`: whatever a model changes
/// between communication steps (inputs, held discrete values, delay-line history) lives behind
/// interior mutability the model owns (atomics or a Mutex), so the system must be Send + Sync.
pub trait OdeSystem: Send + Sync + 'static {
    fn dim(&self) -> usize;
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]);

    /// Number of event functions (see [`Self::events`]); none by default.
    fn event_count(&self) -> usize {
        0
    }

    /// Event functions g_k(t, y), k < [`Self::event_count`]: an event is where one of them
    /// changes sign. [`Integrator::advance_to_event`] stops there, located on the solver's
    /// interpolant, so that a model can switch a discrete mode and restart.
    fn events(&self, _t: f64, _y: &[f64], _g: &mut [f64]) {}

    /// Called after every accepted internal step (and at a located event),
    /// before the caller's `on_step`: a system with memory (a delay line)
    /// records its history here.
    fn accepted(&self, _t: f64, _y: &[f64]) {}
}

/// Where [`Integrator::advance_to_event`] stopped: event function `index` changed sign at `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub t: f64,
    pub index: usize,
}

/// Tolerances and limits of an [`Integrator`].
#[derive(Clone, Debug)]
pub struct IntegratorOptions {
    /// Relative tolerance, in (0, 1).
    pub rtol: f64,
    /// Absolute tolerance, one per state (scale-aware: states range from 1e-3 to 1e6), > 0.
    pub atol: Vec<f64>,
    /// The solver never steps further than this (e.g. a dead time), if set; > 0.
    pub max_internal_step: Option<f64>,
    /// Guard against an endless advance: at most this many accepted steps per `advance_to`.
    pub max_steps_per_advance: usize,
    /// The integration method.
    pub method: Method,
}

/// Which of diffsol's implicit methods an [`Integrator`] runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// Variable-order BDF (orders 1-5): the fewest right-hand sides per unit of time on stiff,
    /// smooth trajectories. A restart ([`Integrator::reset`]) begins again at order 1 with a
    /// small first step.
    #[default]
    Bdf,
    /// ESDIRK34, a four-stage, third-order, L-stable singly diagonally implicit Runge-Kutta
    /// method. It carries no history between steps, so a restart keeps the step size the
    /// solver had reached: the method for a model that restarts often, at every event.
    Esdirk34,
}

impl IntegratorOptions {
    /// Options with no step limit and a generous step budget, so callers only state tolerances.
    pub fn new(rtol: f64, atol: Vec<f64>) -> Self {
        Self {
            rtol,
            atol,
            max_internal_step: None,
            max_steps_per_advance: 100_000,
            method: Method::Bdf,
        }
    }
}

/// Why the integrator could not do what was asked. Every variant says where it happened, so a
/// user can tell which part of the model to look at.
#[derive(Debug, Clone, PartialEq)]
pub enum IntegratorError {
    /// An argument or option is unusable (wrong length, non-positive tolerance, ...).
    InvalidArgument(String),
    /// `advance_to` was asked to go back in time.
    TimeBackwards { t: f64, t_end: f64 },
    /// A state became NaN or infinite after an accepted step.
    NonFiniteState { t: f64, index: usize },
    /// The right-hand side returned NaN or infinity and the solver could not step around it.
    NonFiniteRhs {
        t: f64,
        index: usize,
        detail: String,
    },
    /// The step size fell to the resolution of `t`.
    StepSizeUnderflow { t: f64 },
    /// The error test failed too often within one step.
    ErrorTestFailures { t: f64, failures: usize },
    /// The Newton iteration failed to converge too often within one step.
    NewtonFailures { t: f64, failures: usize },
    /// `max_steps_per_advance` accepted steps did not reach `t_end`.
    TooManySteps { t: f64, t_end: f64, steps: usize },
    /// A snapshot could not be decoded or does not fit this integrator.
    BadSnapshot(String),
    /// Any other solver failure, including a panic caught inside the solver or the model.
    Solver { t: f64, message: String },
}

impl fmt::Display for IntegratorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidArgument(msg) => write!(f, "invalid integrator argument: {msg}"),
            Self::TimeBackwards { t, t_end } => write!(
                f,
                "cannot integrate backwards: asked for t = {t_end} but the integrator is at t = {t}"
            ),
            Self::NonFiniteState { t, index } => write!(
                f,
                "state {index} became non-finite at t = {t}; check the model equations for a \
                 division by zero or an overflow in the derivative of that state"
            ),
            Self::NonFiniteRhs { t, index, detail } => write!(
                f,
                "the derivative of state {index} was non-finite at t = {t} and the solver could \
                 not step around it ({detail}); check the model for a square root or logarithm \
                 of a negative value, or a division by zero"
            ),
            Self::StepSizeUnderflow { t } => write!(
                f,
                "step size underflow at t = {t}: the model is discontinuous or singular there; \
                 restart the integrator with reset() after a discontinuous change, or loosen \
                 the tolerances"
            ),
            Self::ErrorTestFailures { t, failures } => write!(
                f,
                "the error test failed {failures} times in one step at t = {t}; the model \
                 probably jumps there without a reset()"
            ),
            Self::NewtonFailures { t, failures } => write!(
                f,
                "the Newton iteration failed {failures} times in one step at t = {t}; the model \
                 is probably discontinuous or its derivative is not smooth there"
            ),
            Self::TooManySteps { t, t_end, steps } => write!(
                f,
                "{steps} internal steps did not reach t = {t_end} (stopped at t = {t}); raise \
                 max_steps_per_advance or look for chattering in the model"
            ),
            Self::BadSnapshot(msg) => write!(f, "cannot restore integrator snapshot: {msg}"),
            Self::Solver { t, message } => write!(f, "integrator failed at t = {t}: {message}"),
        }
    }
}

impl std::error::Error for IntegratorError {}

type M = NalgebraMat<f64>;
type V = NalgebraVec<f64>;

/// `sqrt(f64::EPSILON)`, the usual relative increment of a forward difference.
const SQRT_EPS: f64 = 1.490_116_119_384_765_6e-8;

/// Work vectors of the finite-difference Jacobian, behind a Mutex so that the equations stay
/// `Sync` (the solver holds `&Equations`, and the integrator must be `Send`).
struct FdScratch {
    x: Vec<f64>,
    f0: Vec<f64>,
    f1: Vec<f64>,
}

/// The equations as diffsol sees them: the model plus what the Jacobian needs.
struct Equations {
    system: Arc<dyn OdeSystem>,
    n: usize,
    /// Number of event functions of the system.
    nevents: usize,
    ctx: NalgebraContext,
    /// `atol / rtol` per state: the magnitude below which a state counts as small, so that the
    /// difference increment stays meaningful for states near zero.
    typical: Vec<f64>,
    y0: Vec<f64>,
    scratch: Mutex<FdScratch>,
    nonfinite_seen: AtomicBool,
    nonfinite_at: Mutex<(f64, usize)>,
    /// While set, the Jacobian is a scaled cyclic permutation instead of the model's, whose LU
    /// needs the most row swaps possible (n - 1). Factorising it once when a solver is built
    /// grows the LU's pivot list to its final capacity, so no later factorisation allocates.
    warm_up_lu: AtomicBool,
}

impl Equations {
    /// Evaluates the model and notes the first non-finite output, so that a solver failure it
    /// causes can be reported as what it is.
    fn eval(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.system.rhs(t, y, dy);
        if let Some(index) = dy.iter().position(|v| !v.is_finite()) {
            self.note_nonfinite(t, index);
        }
    }

    fn note_nonfinite(&self, t: f64, index: usize) {
        if !self.nonfinite_seen.swap(true, Ordering::Relaxed) {
            *self
                .nonfinite_at
                .lock()
                .unwrap_or_else(PoisonError::into_inner) = (t, index);
        }
    }

    fn take_nonfinite(&self) -> Option<(f64, usize)> {
        if self.nonfinite_seen.swap(false, Ordering::Relaxed) {
            Some(
                *self
                    .nonfinite_at
                    .lock()
                    .unwrap_or_else(PoisonError::into_inner),
            )
        } else {
            None
        }
    }
}

impl Op for Equations {
    type T = f64;
    type V = V;
    type M = M;
    type C = NalgebraContext;
    fn context(&self) -> &NalgebraContext {
        &self.ctx
    }
    fn nstates(&self) -> usize {
        self.n
    }
    fn nout(&self) -> usize {
        self.n
    }
    fn nparams(&self) -> usize {
        0
    }
}

/// The right-hand side operator diffsol calls.
struct RhsOp<'a>(&'a Equations);

/// The initial condition operator; diffsol only needs it to exist, since the integrator builds
/// its own solver states.
struct InitOp<'a>(&'a Equations);

/// The event functions as diffsol's root operator.
struct EventOp<'a>(&'a Equations);

impl NonLinearOp for EventOp<'_> {
    fn call_inplace(&self, x: &V, t: f64, y: &mut V) {
        self.0
            .system
            .events(t, x.batch_as_slice(0), y.batch_as_mut_slice(0));
    }
}

/// `Op` for an operator over the equations, with `$nout` (a field of `Equations`) outputs.
macro_rules! delegate_op {
    ($ty:ident, $nout:ident) => {
        impl Op for $ty<'_> {
            type T = f64;
            type V = V;
            type M = M;
            type C = NalgebraContext;
            fn context(&self) -> &NalgebraContext {
                &self.0.ctx
            }
            fn nstates(&self) -> usize {
                self.0.n
            }
            fn nout(&self) -> usize {
                self.0.$nout
            }
            fn nparams(&self) -> usize {
                0
            }
        }
    };
}
delegate_op!(RhsOp, n);
delegate_op!(InitOp, n);
delegate_op!(EventOp, nevents);

impl NonLinearOp for RhsOp<'_> {
    fn call_inplace(&self, x: &V, t: f64, y: &mut V) {
        self.0.eval(t, x.batch_as_slice(0), y.batch_as_mut_slice(0));
    }
}

impl NonLinearOpJacobian for RhsOp<'_> {
    /// `J v` by one forward difference along `v`, its increment scaled per state like the
    /// Jacobian's. BDF with a dense LU does not use this, but diffsol's trait needs it.
    fn jac_mul_inplace(&self, x: &V, t: f64, v: &V, y: &mut V) {
        let eq = self.0;
        let xs = x.batch_as_slice(0);
        let vs = v.batch_as_slice(0);
        let out = y.batch_as_mut_slice(0);
        let vmax = vs
            .iter()
            .zip(xs.iter().zip(&eq.typical))
            .map(|(v, (x, s))| v.abs() / x.abs().max(*s))
            .fold(0.0, f64::max);
        if vmax == 0.0 || !vmax.is_finite() {
            out.fill(0.0);
            return;
        }
        let sigma = SQRT_EPS / vmax;
        let mut guard = eq.scratch.lock().unwrap_or_else(PoisonError::into_inner);
        let FdScratch { x: xp, f0, f1 } = &mut *guard;
        eq.eval(t, xs, f0);
        for ((p, x), v) in xp.iter_mut().zip(xs).zip(vs) {
            *p = x + sigma * v;
        }
        eq.eval(t, xp, f1);
        for ((o, a), b) in out.iter_mut().zip(f1.iter()).zip(f0.iter()) {
            *o = (a - b) / sigma;
        }
    }

    /// The dense Jacobian by forward differences, one column per state (n + 1 evaluations).
    /// Overriding this keeps diffsol from assembling it out of `jac_mul` calls.
    fn jacobian_inplace(&self, x: &V, t: f64, y: &mut M) {
        let eq = self.0;
        let n = eq.n;
        if eq.warm_up_lu.load(Ordering::Relaxed) {
            // J = K P with P the cyclic shift: I - c J pivots on every column but the last
            for j in 0..n {
                for i in 0..n {
                    let v = if i == (j + 1) % n { 1e20 } else { 0.0 };
                    y.set_index(i, j, v);
                }
            }
            return;
        }
        let xs = x.batch_as_slice(0);
        let mut guard = eq.scratch.lock().unwrap_or_else(PoisonError::into_inner);
        let FdScratch { x: xp, f0, f1 } = &mut *guard;
        eq.eval(t, xs, f0);
        xp.copy_from_slice(xs);
        for j in 0..n {
            let xj = xs[j];
            // an increment that is exactly representable, so the quotient has no extra error
            let inc = (xj + SQRT_EPS * xj.abs().max(eq.typical[j])) - xj;
            xp[j] = xj + inc;
            eq.eval(t, xp, f1);
            xp[j] = xj;
            for i in 0..n {
                y.set_index(i, j, (f1[i] - f0[i]) / inc);
            }
        }
    }
}

impl ConstantOp for InitOp<'_> {
    fn call_inplace(&self, _t: f64, y: &mut V) {
        y.batch_as_mut_slice(0).copy_from_slice(&self.0.y0);
    }
}

impl<'a> OdeEquationsRef<'a> for Equations {
    type Mass = &'a UnitCallable<M>;
    type Rhs = RhsOp<'a>;
    type Root = EventOp<'a>;
    type Init = InitOp<'a>;
    type Out = &'a UnitCallable<M>;
    type Reset = &'a UnitCallable<M>;
}

impl OdeEquations for Equations {
    fn rhs(&self) -> RhsOp<'_> {
        RhsOp(self)
    }
    fn mass(&self) -> Option<&UnitCallable<M>> {
        None
    }
    fn root(&self) -> Option<EventOp<'_>> {
        (self.nevents > 0).then_some(EventOp(self))
    }
    fn out(&self) -> Option<&UnitCallable<M>> {
        None
    }
    fn reset(&self) -> Option<&UnitCallable<M>> {
        None
    }
    fn init(&self) -> InitOp<'_> {
        InitOp(self)
    }
    fn set_params(&mut self, _p: &V) {}
    fn get_params(&self, _p: &mut V) {}
}

type Problem = OdeSolverProblem<Equations>;
type BdfSolver<'a> = Bdf<'a, Equations, NalgebraLU<f64>>;
type SdirkSolver<'a> = Sdirk<'a, Equations, NalgebraLU<f64>>;

/// The solver of one [`Method`]. One lives per integrator, so the variants' difference in size
/// (about 700 bytes) is not worth a box and its indirection on every call.
#[allow(clippy::large_enum_variant)]
enum Solver<'a> {
    Bdf(BdfSolver<'a>),
    Esdirk(SdirkSolver<'a>),
}

impl Solver<'_> {
    fn state(&self) -> StateRef<'_, V> {
        match self {
            Solver::Bdf(s) => s.state(),
            Solver::Esdirk(s) => s.state(),
        }
    }

    fn state_mut(&mut self) -> StateRefMut<'_, V> {
        match self {
            Solver::Bdf(s) => s.state_mut(),
            Solver::Esdirk(s) => s.state_mut(),
        }
    }
}

self_cell!(
    /// The problem and the solver that borrows it, owned together.
    struct SolverCell {
        owner: Problem,

        #[not_covariant]
        dependent: Solver,
    }
);

/// Everything needed to continue bit for bit: time, next step size, state and its derivative
/// estimate. The solver's deeper history is deliberately not part of it (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct IntegratorSnapshot {
    t: f64,
    h: f64,
    y: Vec<f64>,
    dy: Vec<f64>,
}

impl IntegratorSnapshot {
    /// Identifies the encoding, so a snapshot of another layout is refused, not misread.
    const FORMAT: f64 = 1.0;
    const HEADER: usize = 4;

    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn state(&self) -> &[f64] {
        &self.y
    }

    /// Number of f64s [`Self::to_f64s`] appends.
    pub fn encoded_len(&self) -> usize {
        Self::HEADER + 2 * self.y.len()
    }

    /// Appends the snapshot to `out` (it does not clear it, so a model can append its own
    /// state around it): `[format, n, t, h, y[0..n], dy[0..n]]`.
    pub fn to_f64s(&self, out: &mut Vec<f64>) {
        out.reserve(self.encoded_len());
        out.extend_from_slice(&[Self::FORMAT, self.y.len() as f64, self.t, self.h]);
        out.extend_from_slice(&self.y);
        out.extend_from_slice(&self.dy);
    }

    /// Decodes exactly what [`Self::to_f64s`] wrote; use [`Self::encoded_len_at`] to find where
    /// it ends inside a longer buffer.
    pub fn from_f64s(data: &[f64]) -> Result<Self, IntegratorError> {
        let len = Self::encoded_len_at(data)?;
        if data.len() != len {
            return Err(IntegratorError::BadSnapshot(format!(
                "expected {len} values, got {}",
                data.len()
            )));
        }
        let n = (len - Self::HEADER) / 2;
        let (t, h) = (data[2], data[3]);
        let y = data[Self::HEADER..Self::HEADER + n].to_vec();
        let dy = data[Self::HEADER + n..].to_vec();
        if !(t.is_finite() && h > 0.0 && h.is_finite()) {
            return Err(IntegratorError::BadSnapshot(format!(
                "time {t} or step size {h} is not usable"
            )));
        }
        if let Some(i) = y.iter().chain(&dy).position(|v| !v.is_finite()) {
            return Err(IntegratorError::BadSnapshot(format!(
                "value {i} of the state is not finite"
            )));
        }
        Ok(Self { t, h, y, dy })
    }

    /// The length of the snapshot encoded at the start of `data`, read from its header.
    pub fn encoded_len_at(data: &[f64]) -> Result<usize, IntegratorError> {
        if data.len() < Self::HEADER {
            return Err(IntegratorError::BadSnapshot(format!(
                "{} values are too few for a header",
                data.len()
            )));
        }
        if data[0] != Self::FORMAT {
            return Err(IntegratorError::BadSnapshot(format!(
                "unknown format tag {}",
                data[0]
            )));
        }
        let n = data[1];
        if !(n >= 0.0 && n.fract() == 0.0 && n < (1u64 << 32) as f64) {
            return Err(IntegratorError::BadSnapshot(format!(
                "state count {n} is not a count"
            )));
        }
        Ok(Self::HEADER + 2 * n as usize)
    }
}

/// An integrator for one [`OdeSystem`], advanced one communication step at a time.
pub struct Integrator<S: OdeSystem> {
    system: Arc<S>,
    cell: SolverCell,
    method: Method,
    n: usize,
    rtol: f64,
    atol: Vec<f64>,
    max_internal_step: Option<f64>,
    max_steps_per_advance: usize,
    /// Set by `snapshot`, `restore` and solver failures: the next `advance_to` rebuilds the
    /// solver from `(t, h, y, dy)`. Atomic because `snapshot` takes `&self`.
    restart_pending: AtomicBool,
    /// Work vectors for the initial step heuristic of `reset`, so it does not allocate.
    work_f0: Vec<f64>,
    work_y1: Vec<f64>,
    work_f1: Vec<f64>,
    /// The state at the last event found, interpolated by the solver.
    event_y: V,
}

impl<S: OdeSystem> Integrator<S> {
    pub fn new(
        system: S,
        t0: f64,
        y0: &[f64],
        opts: IntegratorOptions,
    ) -> Result<Self, IntegratorError> {
        let n = system.dim();
        validate_options(n, &opts)?;
        check_point(n, t0, y0)?;
        let system = Arc::new(system);
        let ctx = NalgebraContext::default();
        let IntegratorOptions {
            rtol,
            atol,
            max_internal_step,
            max_steps_per_advance,
            method,
        } = opts;

        let mut f0 = vec![0.0; n];
        system.rhs(t0, y0, &mut f0);
        if let Some(index) = f0.iter().position(|v| !v.is_finite()) {
            return Err(IntegratorError::NonFiniteRhs {
                t: t0,
                index,
                detail: "at the initial state".into(),
            });
        }
        let mut work_y1 = vec![0.0; n];
        let mut work_f1 = vec![0.0; n];
        let h0 = clamp_step(
            initial_step(
                &*system,
                t0,
                y0,
                &f0,
                &atol,
                rtol,
                &mut work_y1,
                &mut work_f1,
            ),
            max_internal_step,
        );

        let eqn = Equations {
            system: system.clone(),
            n,
            nevents: system.event_count(),
            ctx,
            typical: atol.iter().map(|a| a / rtol).collect(),
            y0: y0.to_vec(),
            scratch: Mutex::new(FdScratch {
                x: vec![0.0; n],
                f0: vec![0.0; n],
                f1: vec![0.0; n],
            }),
            nonfinite_seen: AtomicBool::new(false),
            nonfinite_at: Mutex::new((t0, 0)),
            warm_up_lu: AtomicBool::new(false),
        };
        let ode_options = OdeSolverOptions {
            // diffsol counts steps over the solver's whole life; the per-advance budget is ours
            max_number_timesteps: usize::MAX,
            ..OdeSolverOptions::default()
        };
        let problem = OdeSolverProblem {
            eqn,
            rtol,
            atol: V::from_vec(atol.clone(), ctx),
            t0,
            h0,
            integrate_out: false,
            sens_rtol: None,
            sens_atol: None,
            out_rtol: None,
            out_atol: None,
            param_rtol: None,
            param_atol: None,
            adjoint_rtol: None,
            adjoint_atol: None,
            ic_options: Default::default(),
            ode_options,
        };
        let cell = SolverCell::try_new(problem, |problem| {
            new_solver(problem, method, t0, h0, y0, &f0)
        })?;
        Ok(Self {
            system,
            cell,
            method,
            n,
            rtol,
            atol,
            max_internal_step,
            max_steps_per_advance,
            restart_pending: AtomicBool::new(false),
            work_f0: f0,
            work_y1,
            work_f1,
            event_y: V::zeros(n, ctx),
        })
    }

    pub fn system(&self) -> &S {
        &self.system
    }

    pub fn time(&self) -> f64 {
        self.cell.with_dependent(|_, solver| solver.state().t)
    }

    /// y at [`Self::time`].
    pub fn state(&self) -> &[f64] {
        self.cell
            .with_dependent(|_, solver| solver.state().y.batch_as_slice(0))
    }

    /// Integrates to exactly t_end with error control. Calls `on_step(t, y)` after every accepted
    /// internal step (models use it to append delay-line history and to detect stalls). Event
    /// functions, if the system has any, are not stopped at.
    pub fn advance_to(
        &mut self,
        t_end: f64,
        on_step: impl FnMut(f64, &[f64]),
    ) -> Result<(), IntegratorError> {
        self.advance(t_end, false, on_step).map(|_| ())
    }

    /// Like [`Self::advance_to`], but stops at the first sign change of an event function
    /// ([`OdeSystem::events`]) before t_end and returns it. The solver itself has then stepped
    /// past the event: the state at the event is [`Self::event_state`], and the caller continues
    /// with [`Self::reset`] at the event's time (after switching whatever the event switches).
    /// `on_step` sees the event point instead of the step that passed it.
    pub fn advance_to_event(
        &mut self,
        t_end: f64,
        on_step: impl FnMut(f64, &[f64]),
    ) -> Result<Option<Event>, IntegratorError> {
        self.advance(t_end, true, on_step)
    }

    /// The state at the event the last [`Self::advance_to_event`] returned.
    pub fn event_state(&self) -> &[f64] {
        self.event_y.batch_as_slice(0)
    }

    fn advance(
        &mut self,
        t_end: f64,
        stop_at_events: bool,
        mut on_step: impl FnMut(f64, &[f64]),
    ) -> Result<Option<Event>, IntegratorError> {
        if !t_end.is_finite() {
            return Err(IntegratorError::InvalidArgument(format!(
                "t_end = {t_end} is not finite"
            )));
        }
        let t = self.time();
        if t_end < t {
            return Err(IntegratorError::TimeBackwards { t, t_end });
        }
        if t_end == t {
            return Ok(None);
        }
        if self.restart_pending.load(Ordering::Relaxed) {
            self.rebuild()?;
            self.restart_pending.store(false, Ordering::Relaxed);
        }
        let mut result = self.attempt(t_end, stop_at_events, &mut on_step);
        for h in RETRY_STEPS {
            // A failed step (Newton or error test) where the state is near a kink of the
            // right-hand side (a saturation, a map edge): restart from the last accepted point
            // with a tiny first step and a fresh Jacobian before giving up.
            if !matches!(&result, Err((Failure::Solver(_), None))) {
                break;
            }
            self.rebuild_with_step(h)?;
            result = self.attempt(t_end, stop_at_events, &mut on_step);
        }
        match result {
            Ok(event) => Ok(event),
            Err((failure, nonfinite)) => {
                let err = match (failure, nonfinite) {
                    (Failure::Solver(e), Some((t, index))) => IntegratorError::NonFiniteRhs {
                        t,
                        index,
                        detail: e.to_string(),
                    },
                    (Failure::Solver(e), None) => e,
                    (Failure::Clean(e), _) => return Err(e),
                };
                self.restart_pending.store(true, Ordering::Relaxed);
                Err(err)
            }
        }
    }

    /// Restarts from (t, y) after a discontinuity (a state reset, a stall latch), reusing the
    /// solver: diffsol drops to first order from `y` and `f(t, y)` on the next step, with a
    /// fresh initial step size. Does not allocate.
    pub fn reset(&mut self, t: f64, y: &[f64]) -> Result<(), IntegratorError> {
        check_point(self.n, t, y)?;
        self.system.rhs(t, y, &mut self.work_f0);
        if let Some(index) = self.work_f0.iter().position(|v| !v.is_finite()) {
            return Err(IntegratorError::NonFiniteRhs {
                t,
                index,
                detail: "at the state given to reset()".into(),
            });
        }
        let h = clamp_step(
            initial_step(
                &*self.system,
                t,
                y,
                &self.work_f0,
                &self.atol,
                self.rtol,
                &mut self.work_y1,
                &mut self.work_f1,
            ),
            self.max_internal_step,
        );
        let h = match self.method {
            Method::Bdf => h,
            // a one-step method restarts at full order: the step it had reached fits better than
            // the heuristic's cautious guess, and its error test rejects it if not
            Method::Esdirk34 => {
                let current = self.cell.with_dependent(|_, s| s.state().h);
                if current.is_finite() && current > h {
                    clamp_step(current, self.max_internal_step)
                } else {
                    h
                }
            }
        };
        let f0 = &self.work_f0;
        self.cell.with_dependent_mut(|_, solver| {
            let state = solver.state_mut();
            state.y.batch_as_mut_slice(0).copy_from_slice(y);
            state.dy.batch_as_mut_slice(0).copy_from_slice(f0);
            *state.t = t;
            *state.h = h;
        });
        Ok(())
    }

    /// Everything needed to continue bit for bit. Taking one makes the next `advance_to`
    /// restart the solver from this point, exactly as `restore` of it would.
    pub fn snapshot(&self) -> IntegratorSnapshot {
        self.restart_pending.store(true, Ordering::Relaxed);
        self.cell.with_dependent(|_, solver| {
            let s = solver.state();
            IntegratorSnapshot {
                t: s.t,
                h: s.h,
                y: s.y.batch_as_slice(0).to_vec(),
                dy: s.dy.batch_as_slice(0).to_vec(),
            }
        })
    }

    /// Returns to a snapshot of this system (from this or another integrator of the same model).
    pub fn restore(&mut self, snap: &IntegratorSnapshot) -> Result<(), IntegratorError> {
        if snap.y.len() != self.n || snap.dy.len() != self.n {
            return Err(IntegratorError::BadSnapshot(format!(
                "snapshot has {} states, the system has {}",
                snap.y.len(),
                self.n
            )));
        }
        self.cell.with_dependent_mut(|_, solver| {
            let state = solver.state_mut();
            state.y.batch_as_mut_slice(0).copy_from_slice(&snap.y);
            state.dy.batch_as_mut_slice(0).copy_from_slice(&snap.dy);
            *state.t = snap.t;
            *state.h = snap.h;
        });
        self.restart_pending.store(true, Ordering::Relaxed);
        Ok(())
    }

    /// One try at reaching `t_end` from where the solver is.
    fn attempt(
        &mut self,
        t_end: f64,
        stop_at_events: bool,
        on_step: &mut impl FnMut(f64, &[f64]),
    ) -> Attempt {
        let limits = Limits {
            hmax: self.max_internal_step,
            max_steps: self.max_steps_per_advance,
            stop_at_events,
        };
        let event_y = &mut self.event_y;
        let system = &*self.system;
        let mut on_step = |t: f64, y: &[f64]| {
            system.accepted(t, y);
            on_step(t, y);
        };
        self.cell.with_dependent_mut(|problem, solver| {
            problem.eqn.take_nonfinite();
            match solver {
                Solver::Bdf(s) => advance_solver(s, t_end, limits, event_y, &mut on_step),
                Solver::Esdirk(s) => advance_solver(s, t_end, limits, event_y, &mut on_step),
            }
            .map_err(|e| (e, problem.eqn.take_nonfinite()))
        })
    }

    /// A fresh solver at the last accepted point, with first step `h`.
    fn rebuild_with_step(&mut self, h: f64) -> Result<(), IntegratorError> {
        self.cell.with_dependent_mut(|_, solver| {
            *solver.state_mut().h = h;
        });
        self.rebuild()
    }

    /// Replaces the solver by a fresh one at its own `(t, h, y, dy)`, so that nothing of its
    /// hidden history survives. Allocates; runs only after a snapshot, restore or failure.
    fn rebuild(&mut self) -> Result<(), IntegratorError> {
        let (hmax, method) = (self.max_internal_step, self.method);
        let (rtol, atol) = (self.rtol, &self.atol);
        let (y1, f1) = (&mut self.work_y1, &mut self.work_f1);
        let system = &*self.system;
        self.cell.with_dependent_mut(|problem, solver| {
            let s = solver.state();
            let (t, y, dy) = (s.t, s.y.batch_as_slice(0), s.dy.batch_as_slice(0));
            if let Some(index) = y.iter().chain(dy).position(|v| !v.is_finite()) {
                // after a failure the caller has to reset() or restore() first
                return Err(IntegratorError::NonFiniteState {
                    t,
                    index: index % y.len(),
                });
            }
            let h = if s.h > 0.0 && s.h.is_finite() {
                s.h
            } else {
                initial_step(system, t, y, dy, atol, rtol, y1, f1)
            };
            let fresh = new_solver(problem, method, t, clamp_step(h, hmax), y, dy)?;
            *solver = fresh;
            Ok(())
        })
    }
}

/// What one try at an advance gives: the event it stopped at, if any, or the failure with the
/// first non-finite right-hand side seen on the way (time, state index).
type Attempt = Result<Option<Event>, (Failure, Option<(f64, usize)>)>;

/// How far one advance may go.
#[derive(Clone, Copy)]
struct Limits {
    hmax: Option<f64>,
    max_steps: usize,
    stop_at_events: bool,
}

/// What went wrong in an advance: `Clean` leaves the solver usable as it is (a step budget ran
/// out between steps); `Solver` means it failed inside a step and must be rebuilt.
enum Failure {
    Clean(IntegratorError),
    Solver(IntegratorError),
}

/// The stepping loop of `advance_to`. Allocation-free in steady stepping.
fn advance_solver<'a>(
    solver: &mut impl OdeSolverMethod<'a, Equations>,
    t_end: f64,
    limits: Limits,
    event_y: &mut V,
    on_step: &mut impl FnMut(f64, &[f64]),
) -> Result<Option<Event>, Failure> {
    let Limits {
        hmax,
        max_steps,
        stop_at_events,
    } = limits;
    {
        // the minimum step diffsol allows is absolute; make it the resolution of t
        let t = solver.state().t;
        *solver.config_mut().as_base_mut().minimum_timestep =
            (8.0 * f64::EPSILON * t.abs().max(t_end.abs())).max(f64::EPSILON);
    }
    // the stop time diffsol holds, as far as this loop has set it
    let mut stop: Option<f64> = None;
    let mut steps = 0usize;
    loop {
        let (t, h) = {
            let s = solver.state();
            (s.t, s.h)
        };
        if t > t_end {
            // diffsol lands on a stop time exactly; past it, the state is not at t_end
            return Err(Failure::Solver(IntegratorError::Solver {
                t,
                message: format!("the solver stepped past the stop time {t_end}"),
            }));
        }
        if t == t_end {
            return Ok(None);
        }
        let target = match hmax {
            Some(hm) if h > hm && t + hm < t_end => t + hm,
            _ => t_end,
        };
        if stop != Some(target) {
            match solver.set_stop_time(target) {
                Ok(()) => stop = Some(target),
                // diffsol has moved t onto a target within roundoff of it
                Err(DiffsolError::OdeSolverError(OdeSolverError::StopTimeAtCurrentTime)) => {
                    if target == t_end {
                        return Ok(None);
                    }
                    return Err(Failure::Solver(IntegratorError::StepSizeUnderflow { t }));
                }
                Err(e) => return Err(Failure::Solver(map_error(e, t))),
            }
        }
        if steps >= max_steps {
            return Err(Failure::Clean(IntegratorError::TooManySteps {
                t,
                t_end,
                steps,
            }));
        }
        let reason = match catch_unwind(AssertUnwindSafe(|| solver.step())) {
            Ok(Ok(reason)) => reason,
            Ok(Err(e)) => return Err(Failure::Solver(map_error(e, t))),
            Err(payload) => {
                return Err(Failure::Solver(IntegratorError::Solver {
                    t,
                    message: format!("panic during a step: {}", panic_message(&*payload)),
                }));
            }
        };
        steps += 1;
        match reason {
            OdeSolverStopReason::TstopReached => stop = None,
            OdeSolverStopReason::RootFound(t_event, index) if stop_at_events => {
                // the root finder may place an event at the stop time a rounding error beyond it
                let t_event = t_event.min(t_end);
                solver
                    .interpolate_inplace(t_event, event_y)
                    .map_err(|e| Failure::Solver(map_error(e, t)))?;
                let y = event_y.batch_as_slice(0);
                if let Some(index) = y.iter().position(|v| !v.is_finite()) {
                    return Err(Failure::Solver(IntegratorError::NonFiniteState {
                        t: t_event,
                        index,
                    }));
                }
                on_step(t_event, y);
                return Ok(Some(Event { t: t_event, index }));
            }
            // a root ends diffsol's step before its stop-time bookkeeping (the Runge-Kutta
            // methods would step past it next): set the stop time again
            OdeSolverStopReason::RootFound(..) => stop = None,
            _ => {}
        }
        let s = solver.state();
        let y = s.y.batch_as_slice(0);
        if let Some(index) = y.iter().position(|v| !v.is_finite()) {
            return Err(Failure::Solver(IntegratorError::NonFiniteState {
                t: s.t,
                index,
            }));
        }
        on_step(s.t, y);
    }
}

/// Re-evaluates the solver's Jacobian and refactorises its Newton matrix (diffsol does both when
/// a state is set).
fn refresh_jacobian<'a>(solver: &mut impl OdeSolverMethod<'a, Equations>) {
    let state = solver.state_clone();
    solver.set_state(state);
}

/// A solver of `method` at `(t, h, y, dy)` (BDF at first order), with a fresh Jacobian and its
/// work space sized.
fn new_solver<'a>(
    problem: &'a Problem,
    method: Method,
    t: f64,
    h: f64,
    y: &[f64],
    dy: &[f64],
) -> Result<Solver<'a>, IntegratorError> {
    let ctx = problem.eqn.ctx;
    let empty = || V::zeros(0, ctx);
    let common = StateCommon {
        y: V::from_vec(y.to_vec(), ctx),
        dy: V::from_vec(dy.to_vec(), ctx),
        g: empty(),
        dg: empty(),
        s: empty(),
        ds: empty(),
        sg: empty(),
        dsg: empty(),
        t,
        h,
    };
    let built = catch_unwind(AssertUnwindSafe(|| {
        // built with the warm-up Jacobian, then refreshed with the model's
        problem.eqn.warm_up_lu.store(true, Ordering::Relaxed);
        match method {
            Method::Bdf => Bdf::new(
                problem,
                BdfState::new_from_common(common),
                NalgebraLU::default(),
            )
            .map(|mut s| {
                problem.eqn.warm_up_lu.store(false, Ordering::Relaxed);
                refresh_jacobian(&mut s);
                Solver::Bdf(s)
            }),
            Method::Esdirk34 => Sdirk::new(
                problem,
                RkState::new_from_common(common),
                Tableau::esdirk34(),
                NalgebraLU::default(),
            )
            .map(|mut s| {
                // Sdirk::new leaves the factorisation to the first Jacobian update: make that
                // one the warm-up's
                refresh_jacobian(&mut s);
                problem.eqn.warm_up_lu.store(false, Ordering::Relaxed);
                refresh_jacobian(&mut s);
                Solver::Esdirk(s)
            }),
        }
    }));
    problem.eqn.warm_up_lu.store(false, Ordering::Relaxed);
    match built {
        Ok(solver) => solver.map_err(|e| map_error(e, t)),
        Err(payload) => Err(IntegratorError::Solver {
            t,
            message: format!(
                "panic while setting up the solver: {}",
                panic_message(&*payload)
            ),
        }),
    }
}

fn map_error(e: DiffsolError, t: f64) -> IntegratorError {
    match e {
        DiffsolError::OdeSolverError(OdeSolverError::StepSizeTooSmall { time }) => {
            IntegratorError::StepSizeUnderflow { t: time }
        }
        DiffsolError::OdeSolverError(OdeSolverError::TooManyErrorTestFailures {
            time,
            num_failures,
        }) => IntegratorError::ErrorTestFailures {
            t: time,
            failures: num_failures,
        },
        DiffsolError::OdeSolverError(OdeSolverError::TooManyNonlinearSolverFailures {
            time,
            num_failures,
        }) => IntegratorError::NewtonFailures {
            t: time,
            failures: num_failures,
        },
        other => IntegratorError::Solver {
            t,
            message: other.to_string(),
        },
    }
}

fn panic_message(payload: &(dyn Any + Send)) -> &str {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s
    } else {
        "non-string panic payload"
    }
}

fn validate_options(n: usize, opts: &IntegratorOptions) -> Result<(), IntegratorError> {
    let bad = |msg: String| Err(IntegratorError::InvalidArgument(msg));
    if n == 0 {
        return bad("the system has no states".into());
    }
    if !(opts.rtol > 0.0 && opts.rtol < 1.0) {
        return bad(format!("rtol = {} must be in (0, 1)", opts.rtol));
    }
    if opts.atol.len() != n {
        return bad(format!(
            "atol has {} entries, the system has {n} states",
            opts.atol.len()
        ));
    }
    if let Some(i) = opts.atol.iter().position(|a| !(*a > 0.0 && a.is_finite())) {
        return bad(format!(
            "atol[{i}] = {} must be positive and finite",
            opts.atol[i]
        ));
    }
    if let Some(h) = opts.max_internal_step
        && !(h > 0.0 && h.is_finite())
    {
        return bad(format!(
            "max_internal_step = {h} must be positive and finite"
        ));
    }
    if opts.max_steps_per_advance == 0 {
        return bad("max_steps_per_advance must be at least 1".into());
    }
    Ok(())
}

fn check_point(n: usize, t: f64, y: &[f64]) -> Result<(), IntegratorError> {
    if y.len() != n {
        return Err(IntegratorError::InvalidArgument(format!(
            "the state has {} entries, the system has {n} states",
            y.len()
        )));
    }
    if !t.is_finite() {
        return Err(IntegratorError::InvalidArgument(format!(
            "t = {t} is not finite"
        )));
    }
    if let Some(index) = y.iter().position(|v| !v.is_finite()) {
        return Err(IntegratorError::NonFiniteState { t, index });
    }
    Ok(())
}

/// First steps of the retries after a failed step, s.
const RETRY_STEPS: [f64; 2] = [1e-6, 1e-9];

fn clamp_step(h: f64, hmax: Option<f64>) -> f64 {
    match hmax {
        Some(hm) => h.min(hm),
        None => h,
    }
}

/// The first step size of Hairer, Nørsett & Wanner (Solving ODEs I, II.4), for order 1, as
/// diffsol computes it, but on slices and scratch so that `reset` does not allocate.
#[allow(clippy::too_many_arguments)]
fn initial_step(
    system: &dyn OdeSystem,
    t: f64,
    y: &[f64],
    f0: &[f64],
    atol: &[f64],
    rtol: f64,
    y1: &mut [f64],
    f1: &mut [f64],
) -> f64 {
    let rms = |v: &mut dyn Iterator<Item = f64>| {
        let (sum, count) = v.fold((0.0, 0usize), |(s, c), x| (s + x * x, c + 1));
        (sum / count.max(1) as f64).sqrt()
    };
    let w = |i: usize| atol[i] + rtol * y[i].abs();
    let d0 = rms(&mut (0..y.len()).map(|i| y[i] / w(i)));
    let d1 = rms(&mut (0..y.len()).map(|i| f0[i] / w(i)));
    let h0 = if d0 < 1e-5 || d1 < 1e-5 {
        1e-6
    } else {
        0.01 * d0 / d1
    };
    for ((p, y), f) in y1.iter_mut().zip(y).zip(f0) {
        *p = y + h0 * f;
    }
    system.rhs(t + h0, y1, f1);
    let d2 = rms(&mut (0..y.len()).map(|i| (f1[i] - f0[i]) / w(i))) / h0;
    let max_d = d1.max(d2);
    let h1 = if !max_d.is_finite() {
        h0
    } else if max_d < 1e-15 {
        (h0 * 1e-3).max(1e-6)
    } else {
        (0.01 / max_d).sqrt()
    };
    (100.0 * h0).min(h1)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    /// y' = -k y
    struct Decay {
        k: f64,
    }
    impl OdeSystem for Decay {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = -self.k * y[0];
        }
    }

    /// x'' = -w^2 x
    struct Oscillator {
        w: f64,
    }
    impl OdeSystem for Oscillator {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -self.w * self.w * y[0];
        }
    }

    /// Van der Pol (mu = 100) driving two linear lags and two states far from unit scale; it
    /// records whether it ever saw a NaN input (which sparsity probing would feed it).
    #[derive(Default)]
    pub(super) struct StiffSix {
        saw_nan: AtomicBool,
        calls: AtomicU64,
    }
    impl OdeSystem for StiffSix {
        fn dim(&self) -> usize {
            6
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            self.calls.fetch_add(1, Ordering::Relaxed);
            if y.iter().any(|v| v.is_nan()) {
                self.saw_nan.store(true, Ordering::Relaxed);
            }
            let mu = 100.0;
            dy[0] = y[1];
            dy[1] = mu * (1.0 - y[0] * y[0]) * y[1] - y[0];
            dy[2] = (y[0] - y[2]) / 0.05;
            dy[3] = (y[2] - y[3]) / 2.0;
            // a pressure-like state around 1e6 and a small flow-like one around 1e-3
            let branch = if y[0] > 0.0 { 1.2 } else { 0.8 };
            dy[4] = (1.0e6 * branch - y[4]) / 0.3;
            dy[5] = (1.0e-3 * (1.0 + 0.5 * y[3]) - y[5]) / 0.01;
        }
    }
    pub(super) const STIFF_Y0: [f64; 6] = [1.5, 0.0, 1.5, 1.5, 1.0e6, 1.0e-3];
    pub(super) fn stiff_opts(rtol: f64) -> IntegratorOptions {
        let scale = [1.0, 1.0, 1.0, 1.0, 1.0e6, 1.0e-3];
        IntegratorOptions::new(rtol, scale.iter().map(|s| s * rtol).collect())
    }

    fn weighted_err(a: &[f64], b: &[f64], opts: &IntegratorOptions) -> f64 {
        a.iter()
            .zip(b)
            .zip(&opts.atol)
            .map(|((a, b), atol)| (a - b).abs() / (atol + opts.rtol * b.abs()))
            .fold(0.0, f64::max)
    }

    #[test]
    fn integrator_is_send() {
        fn assert_send<T: Send>() {}
        assert_send::<Integrator<StiffSix>>();
    }

    #[test]
    fn exponential_decay_matches_analytic() {
        let k = 2.0;
        let opts = IntegratorOptions::new(1e-8, vec![1e-12]);
        let mut integ = Integrator::new(Decay { k }, 0.0, &[1.0], opts).unwrap();
        for i in 1..=10 {
            let t = 0.5 * i as f64;
            integ.advance_to(t, |_, _| {}).unwrap();
            assert_eq!(integ.time(), t);
            let exact = (-k * t).exp();
            let rel = (integ.state()[0] - exact).abs() / exact;
            assert!(rel < 1e-6, "t = {t}: relative error {rel:e}");
        }
    }

    #[test]
    fn oscillator_matches_analytic() {
        let w = 2.0 * std::f64::consts::PI; // period 1 s
        let opts = IntegratorOptions::new(1e-9, vec![1e-11, 1e-10]);
        let mut integ = Integrator::new(Oscillator { w }, 0.0, &[1.0, 0.0], opts).unwrap();
        for i in 1..=20 {
            let t = 0.25 * i as f64;
            integ.advance_to(t, |_, _| {}).unwrap();
            let (x, v) = (integ.state()[0], integ.state()[1]);
            assert!((x - (w * t).cos()).abs() < 1e-5, "t = {t}: x = {x}");
            assert!((v + w * (w * t).sin()).abs() < 1e-5 * w, "t = {t}: v = {v}");
        }
    }

    #[test]
    fn on_step_sees_every_accepted_step_and_ends_at_t_end() {
        let opts = IntegratorOptions::new(1e-6, vec![1e-9]);
        let mut integ = Integrator::new(Decay { k: 1.0 }, 0.0, &[1.0], opts).unwrap();
        let mut times = Vec::new();
        integ
            .advance_to(3.0, |t, y| {
                assert_eq!(y.len(), 1);
                times.push(t);
            })
            .unwrap();
        assert!(times.len() > 5);
        assert!(times.windows(2).all(|w| w[1] > w[0]));
        assert_eq!(*times.last().unwrap(), 3.0);
    }

    #[test]
    fn max_internal_step_is_never_exceeded() {
        let hmax = 0.05;
        let mut opts = IntegratorOptions::new(1e-6, vec![1e-9]);
        opts.max_internal_step = Some(hmax);
        // a decay to zero, where the solver would otherwise take steps of many seconds
        let mut integ = Integrator::new(Decay { k: 1.0 }, 0.0, &[1.0], opts).unwrap();
        let mut last = 0.0;
        let mut count = 0;
        for t_end in [0.01, 0.5, 3.0, 40.0] {
            integ
                .advance_to(t_end, |t, _| {
                    assert!(
                        t - last <= hmax * (1.0 + 1e-12),
                        "step {} > {hmax}",
                        t - last
                    );
                    last = t;
                    count += 1;
                })
                .unwrap();
        }
        assert_eq!(last, 40.0);
        assert!(count >= (40.0 / hmax) as usize, "only {count} steps");
        assert!((integ.state()[0] - (-40.0f64).exp()).abs() < 1e-9);
    }

    #[test]
    fn reset_restarts_from_the_given_point() {
        let k = 1.5;
        let opts = IntegratorOptions::new(1e-8, vec![1e-12]);
        let mut integ = Integrator::new(Decay { k }, 0.0, &[1.0], opts).unwrap();
        integ.advance_to(1.0, |_, _| {}).unwrap();
        integ.reset(1.0, &[4.0]).unwrap();
        assert_eq!(integ.state(), &[4.0]);
        integ.advance_to(2.0, |_, _| {}).unwrap();
        let exact = 4.0 * (-k).exp();
        assert!((integ.state()[0] - exact).abs() / exact < 1e-6);
    }

    #[test]
    fn snapshot_restore_is_bit_identical() {
        let opts = stiff_opts(1e-6);
        let mut integ = Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, opts.clone()).unwrap();
        // run into the nonlinear part with uneven communication steps
        let mut t = 0.0;
        for dt in [0.1, 0.37, 1.0, 2.5, 0.001, 5.0, 13.0] {
            t += dt;
            integ.advance_to(t, |_, _| {}).unwrap();
        }
        let snap = integ.snapshot();
        let mut encoded = Vec::new();
        snap.to_f64s(&mut encoded);
        assert_eq!(encoded.len(), snap.encoded_len());

        let run = |integ: &mut Integrator<StiffSix>| {
            let mut trace = Vec::new();
            for i in 1..=40 {
                integ
                    .advance_to(t + 0.25 * i as f64, |t, y| {
                        trace.push(t.to_bits());
                        trace.extend(y.iter().map(|v| v.to_bits()));
                    })
                    .unwrap();
            }
            trace
        };
        let first = run(&mut integ);
        integ.restore(&snap).unwrap();
        assert_eq!(integ.time(), t);
        let second = run(&mut integ);
        assert_eq!(first, second, "restore did not reproduce the run");

        // a different integrator, with a different history, restored from the serialized form
        let decoded = IntegratorSnapshot::from_f64s(&encoded).unwrap();
        assert_eq!(decoded, snap);
        let mut other = Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, opts).unwrap();
        other.advance_to(0.3, |_, _| {}).unwrap();
        other.restore(&decoded).unwrap();
        let third = run(&mut other);
        assert_eq!(first, third, "restore into another integrator differs");
    }

    #[test]
    fn snapshot_restore_with_reset_in_between_is_bit_identical() {
        for method in [Method::Bdf, Method::Esdirk34] {
            let mut opts = stiff_opts(1e-6);
            opts.method = method;
            let mut integ = Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, opts).unwrap();
            integ.advance_to(7.0, |_, _| {}).unwrap();
            let snap = integ.snapshot();
            let mut kicked = integ.state().to_vec();
            kicked[3] += 0.5;
            let run = |integ: &mut Integrator<StiffSix>| {
                integ.reset(7.0, &kicked).unwrap();
                integ.advance_to(9.0, |_, _| {}).unwrap();
                integ
                    .state()
                    .iter()
                    .map(|v| v.to_bits())
                    .collect::<Vec<_>>()
            };
            let first = run(&mut integ);
            integ.restore(&snap).unwrap();
            assert_eq!(first, run(&mut integ), "{method:?}");
        }
    }

    #[test]
    fn communication_step_size_does_not_change_the_answer() {
        let opts = stiff_opts(1e-6);
        let mut reference =
            Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, stiff_opts(1e-11)).unwrap();
        let mut coarse =
            Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, opts.clone()).unwrap();
        let mut fine = Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, opts.clone()).unwrap();
        // compare on a 1 s grid: 1 s communication steps against 1 ms ones, and both against a
        // tight reference, in units of the tolerance (1 = atol + rtol |y|)
        let mut worst = [0.0f64; 3];
        for second in 1..=60 {
            let t_end = second as f64;
            reference.advance_to(t_end, |_, _| {}).unwrap();
            coarse.advance_to(t_end, |_, _| {}).unwrap();
            for ms in 1..=1000 {
                let t = if ms == 1000 {
                    t_end
                } else {
                    (second - 1) as f64 + ms as f64 * 1e-3
                };
                fine.advance_to(t, |_, _| {}).unwrap();
            }
            let r = reference.state();
            let errs = [
                weighted_err(coarse.state(), r, &opts),
                weighted_err(fine.state(), r, &opts),
                weighted_err(coarse.state(), fine.state(), &opts),
            ];
            for (w, e) in worst.iter_mut().zip(errs) {
                *w = w.max(e);
            }
        }
        assert!(
            reference.state()[0] < -1.0,
            "the relaxation jump did not happen"
        );
        let r = reference.state();
        let at_end = [
            weighted_err(coarse.state(), r, &opts),
            weighted_err(fine.state(), r, &opts),
            weighted_err(coarse.state(), fine.state(), &opts),
        ];
        // at t = 60 s both runs are within a few tolerance units of the reference and of each
        // other; just after the jump near t = 22.5 s the 1 s run lags by about 0.3 ms, which is
        // a couple of hundred tolerance units in the states that follow the jump
        assert!(at_end.iter().all(|e| *e < 5.0), "at t = 60: {at_end:?}");
        assert!(
            worst.iter().all(|e| *e < 1e3),
            "worst on the grid: {worst:?}"
        );
    }

    #[test]
    fn never_probes_the_model_with_nan() {
        let mut integ =
            Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, stiff_opts(1e-6)).unwrap();
        integ.advance_to(30.0, |_, _| {}).unwrap();
        assert!(!integ.system().saw_nan.load(Ordering::Relaxed));
        assert!(integ.system().calls.load(Ordering::Relaxed) > 0);
    }

    /// Returns NaN from t = 1 on.
    struct NanAfterOne;
    impl OdeSystem for NanAfterOne {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = if t > 1.0 { f64::NAN } else { -y[0] };
        }
    }

    /// y' = y^2 blows up at t = 1.
    struct BlowUp;
    impl OdeSystem for BlowUp {
        fn dim(&self) -> usize {
            1
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[0] * y[0];
        }
    }

    #[test]
    fn non_finite_rhs_is_an_error() {
        let opts = IntegratorOptions::new(1e-6, vec![1e-9]);
        let mut integ = Integrator::new(NanAfterOne, 0.0, &[1.0], opts).unwrap();
        let err = integ.advance_to(2.0, |_, _| {}).unwrap_err();
        match &err {
            IntegratorError::NonFiniteRhs { t, index, .. } => {
                assert!(*t > 1.0 && *t < 2.0);
                assert_eq!(*index, 0);
            }
            other => panic!("unexpected error {other:?}"),
        }
        assert!(err.to_string().contains("state 0"));
        // the integrator stays usable: it stopped before the bad region
        assert!(integ.time() <= 1.0 + 1e-9);
        assert!(integ.state()[0].is_finite());
    }

    #[test]
    fn blow_up_is_an_error() {
        let opts = IntegratorOptions::new(1e-6, vec![1e-9]);
        let mut integ = Integrator::new(BlowUp, 0.0, &[1.0], opts).unwrap();
        let err = integ.advance_to(2.0, |_, _| {}).unwrap_err();
        let t = match err {
            IntegratorError::StepSizeUnderflow { t }
            | IntegratorError::ErrorTestFailures { t, .. }
            | IntegratorError::NewtonFailures { t, .. }
            | IntegratorError::NonFiniteState { t, .. }
            | IntegratorError::NonFiniteRhs { t, .. } => t,
            other => panic!("unexpected error {other:?}"),
        };
        assert!(t > 0.9 && t <= 1.0 + 1e-6, "failed at t = {t}");
    }

    #[test]
    fn too_many_steps_is_an_error_and_recoverable() {
        let mut opts = IntegratorOptions::new(1e-6, vec![1e-9]);
        opts.max_internal_step = Some(0.1);
        opts.max_steps_per_advance = 5;
        let mut integ = Integrator::new(Decay { k: 1.0 }, 0.0, &[1.0], opts).unwrap();
        let err = integ.advance_to(10.0, |_, _| {}).unwrap_err();
        assert!(
            matches!(
                err,
                IntegratorError::TooManySteps {
                    steps: 5,
                    t_end: 10.0,
                    ..
                }
            ),
            "{err:?}"
        );
        let t = integ.time();
        assert!(t > 0.0 && t < 10.0);
        // a shorter advance from where it stopped works
        integ.advance_to(t + 0.002, |_, _| {}).unwrap();
        assert!((integ.state()[0] - (-(t + 0.002)).exp()).abs() < 1e-6);
    }

    #[test]
    fn bad_arguments_are_errors() {
        let ok = || IntegratorOptions::new(1e-6, vec![1e-9]);
        let mut opts = ok();
        opts.atol = vec![];
        assert!(Integrator::new(Decay { k: 1.0 }, 0.0, &[1.0], opts).is_err());
        let mut opts = ok();
        opts.rtol = 0.0;
        assert!(Integrator::new(Decay { k: 1.0 }, 0.0, &[1.0], opts).is_err());
        assert!(Integrator::new(Decay { k: 1.0 }, 0.0, &[1.0, 2.0], ok()).is_err());
        assert!(Integrator::new(Decay { k: 1.0 }, 0.0, &[f64::NAN], ok()).is_err());
        let mut integ = Integrator::new(Decay { k: 1.0 }, 0.0, &[1.0], ok()).unwrap();
        integ.advance_to(1.0, |_, _| {}).unwrap();
        assert!(matches!(
            integ.advance_to(0.5, |_, _| {}),
            Err(IntegratorError::TimeBackwards { .. })
        ));
        assert!(integ.advance_to(f64::INFINITY, |_, _| {}).is_err());
        integ.advance_to(1.0, |_, _| {}).unwrap();
        assert!(IntegratorSnapshot::from_f64s(&[1.0, 2.0]).is_err());
        assert!(IntegratorSnapshot::from_f64s(&[7.0, 1.0, 0.0, 0.1, 1.0, 1.0]).is_err());
        assert!(IntegratorSnapshot::from_f64s(&[1.0, 1.0, 0.0, 0.1, 1.0]).is_err());
        let two = Integrator::new(Oscillator { w: 1.0 }, 0.0, &[1.0, 0.0], ok2()).unwrap();
        assert!(integ.restore(&two.snapshot()).is_err());
    }

    fn ok2() -> IntegratorOptions {
        IntegratorOptions::new(1e-6, vec![1e-9, 1e-9])
    }

    fn esdirk(mut o: IntegratorOptions) -> IntegratorOptions {
        o.method = Method::Esdirk34;
        o
    }

    #[test]
    fn esdirk_matches_analytic_and_handles_stiffness() {
        let w = 2.0 * std::f64::consts::PI;
        let opts = esdirk(IntegratorOptions::new(1e-9, vec![1e-11, 1e-10]));
        let mut integ = Integrator::new(Oscillator { w }, 0.0, &[1.0, 0.0], opts).unwrap();
        for i in 1..=20 {
            let t = 0.25 * i as f64;
            integ.advance_to(t, |_, _| {}).unwrap();
            let x = integ.state()[0];
            assert!((x - (w * t).cos()).abs() < 1e-5, "t = {t}: x = {x}");
        }
        // the stiff system: the same answer as BDF within the tolerances of both
        let (mut a, mut b) = (
            Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, stiff_opts(1e-7)).unwrap(),
            Integrator::new(
                StiffSix::default(),
                0.0,
                &STIFF_Y0,
                esdirk(stiff_opts(1e-7)),
            )
            .unwrap(),
        );
        a.advance_to(30.0, |_, _| {}).unwrap();
        b.advance_to(30.0, |_, _| {}).unwrap();
        let err = weighted_err(b.state(), a.state(), &stiff_opts(1e-5));
        assert!(err < 1.0, "ESDIRK vs BDF: {err} tolerances apart");
    }

    /// A ball dropped from 1 m (g = 10), bouncing with restitution 1/2: the
    /// event is the floor, x = 0.
    struct Ball;
    impl OdeSystem for Ball {
        fn dim(&self) -> usize {
            2
        }
        fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
            dy[0] = y[1];
            dy[1] = -10.0;
        }
        fn event_count(&self) -> usize {
            1
        }
        fn events(&self, _t: f64, y: &[f64], g: &mut [f64]) {
            g[0] = y[0];
        }
    }

    #[test]
    fn events_are_located_and_restarted_from() {
        for method in [Method::Bdf, Method::Esdirk34] {
            let mut opts = IntegratorOptions::new(1e-9, vec![1e-12, 1e-12]);
            opts.method = method;
            let mut integ = Integrator::new(Ball, 0.0, &[1.0, 0.0], opts).unwrap();
            // first impact at sqrt(2 h / g), at speed sqrt(2 g h); each bounce lasts
            // 2 v / g and halves v
            let (mut t_hit, mut v) = ((0.2f64).sqrt(), (20.0f64).sqrt());
            let mut last_on_step = 0.0;
            for _ in 0..8 {
                let ev = integ
                    .advance_to_event(3.0, |t, _| last_on_step = t)
                    .unwrap()
                    .unwrap_or_else(|| panic!("{method:?}: no impact before t = 3 after {t_hit}"));
                assert_eq!(ev.index, 0);
                assert!(
                    (ev.t - t_hit).abs() < 1e-7,
                    "{method:?}: impact at {} vs {t_hit}",
                    ev.t
                );
                assert_eq!(last_on_step, ev.t, "on_step ends at the event");
                let y = integ.event_state().to_vec();
                assert!(y[0].abs() < 1e-7 && (y[1] + v).abs() < 1e-6, "{y:?}");
                v *= 0.5;
                // just above the floor: an event function that starts at zero has no sign
                integ.reset(ev.t, &[1e-12, v]).unwrap();
                t_hit += 2.0 * v / 10.0;
            }
            // without stopping, the same system passes through the floor
            let mut opts = IntegratorOptions::new(1e-9, vec![1e-12, 1e-12]);
            opts.method = method;
            let mut free = Integrator::new(Ball, 0.0, &[1.0, 0.0], opts).unwrap();
            free.advance_to(1.0, |_, _| {}).unwrap();
            assert!(
                (free.state()[0] - (1.0 - 5.0)).abs() < 1e-6,
                "{method:?}: {:?}",
                free.state()
            );
        }
    }
}
