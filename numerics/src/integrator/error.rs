//! What can go wrong in an integration, and diffsol's errors and panics turned into it.

use std::any::Any;
use std::fmt;

use diffsol::DiffsolError;
use diffsol::error::OdeSolverError;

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

impl IntegratorError {
    /// A failure of the solver's stepping (step size, error test, Newton,
    /// step budget), after which the integrator still holds the state of
    /// its last accepted step: the caller may stop there and go on later.
    pub fn leaves_valid_state(&self) -> bool {
        matches!(
            self,
            Self::StepSizeUnderflow { .. }
                | Self::ErrorTestFailures { .. }
                | Self::NewtonFailures { .. }
                | Self::TooManySteps { .. }
                | Self::NonFiniteRhs { .. }
                | Self::Solver { .. }
        )
    }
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

pub(super) fn map_error(e: DiffsolError, t: f64) -> IntegratorError {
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

pub(super) fn panic_message(payload: &(dyn Any + Send)) -> &str {
    if let Some(s) = payload.downcast_ref::<&str>() {
        s
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s
    } else {
        "non-string panic payload"
    }
}
