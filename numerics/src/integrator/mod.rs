//! The integrator every Spool model runs on: an adapter over diffsol's BDF and Tsitouras 5(4)
//! solvers. Its parts: `system` (what a model provides), `options`, `error`,
//! `equations` (the model as diffsol sees it, with the finite-difference Jacobian), `snapshot`
//! (what a restored run continues from); this module holds the integrator and its stepping loop.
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

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use diffsol::error::OdeSolverError;
use diffsol::ode_solver::state::StateCommon;
use diffsol::{
    Bdf, BdfState, DiffsolError, ExplicitRk, NalgebraContext, NalgebraLU, OdeSolverConfig,
    OdeSolverMethod, OdeSolverOptions, OdeSolverProblem, OdeSolverState, OdeSolverStopReason,
    RkState, StateRef, StateRefMut, Tableau, Vector,
};
use self_cell::self_cell;

mod equations;
mod error;
mod options;
mod snapshot;
mod system;

use equations::{Equations, FdScratch, V};
pub use error::IntegratorError;
use error::{map_error, panic_message};
use options::validate_options;
pub use options::{IntegratorOptions, Method};
pub use snapshot::IntegratorSnapshot;
pub use system::{Event, OdeSystem};

type Problem = OdeSolverProblem<Equations>;
type BdfSolver<'a> = Bdf<'a, Equations, NalgebraLU<f64>>;
type ExplicitSolver<'a> = ExplicitRk<'a, Equations>;

/// The solver of one [`Method`]. One lives per integrator, so the variants' difference in size
/// (about 700 bytes) is not worth a box and its indirection on every call.
#[allow(clippy::large_enum_variant)]
enum Solver<'a> {
    Bdf(BdfSolver<'a>),
    Tsit45(ExplicitSolver<'a>),
}

impl Solver<'_> {
    fn state(&self) -> StateRef<'_, V> {
        match self {
            Solver::Bdf(s) => s.state(),
            Solver::Tsit45(s) => s.state(),
        }
    }

    fn state_mut(&mut self) -> StateRefMut<'_, V> {
        match self {
            Solver::Bdf(s) => s.state_mut(),
            Solver::Tsit45(s) => s.state_mut(),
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

    /// Where an `advance_to` that failed with `e` left a usable state: the
    /// time of the last accepted step, if `e` leaves one and it is finite.
    pub fn stopped_short(&self, e: &IntegratorError) -> Option<f64> {
        (e.leaves_valid_state() && self.state().iter().all(|y| y.is_finite())).then(|| self.time())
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
            Method::Tsit45 => {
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
                Solver::Tsit45(s) => advance_solver(s, t_end, limits, event_y, &mut on_step),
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
            Method::Tsit45 => {
                ExplicitRk::new(problem, RkState::new_from_common(common), Tableau::tsit45())
                    .map(Solver::Tsit45)
            }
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
mod tests;
