//! Tolerances, limits and the method of an integrator, checked before use.

use super::IntegratorError;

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

/// Which of diffsol's methods an [`Integrator`] runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// Variable-order BDF (orders 1-5): the fewest right-hand sides per unit of time on stiff,
    /// smooth trajectories. A restart ([`Integrator::reset`]) begins again at order 1 with a
    /// small first step.
    #[default]
    Bdf,
    /// Tsitouras 5(4), an explicit seven-stage Runge-Kutta pair with a free error estimate
    /// (first same as last): no Jacobian and no Newton iteration, for a non-stiff model whose
    /// step is set by accuracy. It carries no history between steps, so a restart keeps the
    /// step size the solver had reached: the method for a model that restarts often, at every
    /// event.
    Tsit45,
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

    /// These options at a host's relative tolerance (FMI's `fmi2SetupExperiment`), or as they
    /// are without one. Every absolute tolerance scales with it, so each stays the same
    /// fraction of its state's scale as the model chose.
    pub fn at_tolerance(mut self, rtol: Option<f64>) -> Self {
        if let Some(r) = rtol {
            let k = r / self.rtol;
            self.atol.iter_mut().for_each(|a| *a *= k);
            self.rtol = r;
        }
        self
    }
}

pub(super) fn validate_options(n: usize, opts: &IntegratorOptions) -> Result<(), IntegratorError> {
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
