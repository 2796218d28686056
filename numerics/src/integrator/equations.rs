//! The model's equations as diffsol sees them, with the dense finite-difference Jacobian and
//! the event functions.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, PoisonError};

use diffsol::{
    ConstantOp, DenseMatrix, NalgebraContext, NalgebraMat, NalgebraVec, NonLinearOp,
    NonLinearOpJacobian, OdeEquations, OdeEquationsRef, Op, UnitCallable,
};

use super::OdeSystem;

pub(super) type M = NalgebraMat<f64>;
pub(super) type V = NalgebraVec<f64>;

/// `sqrt(f64::EPSILON)`, the usual relative increment of a forward difference.
pub(super) const SQRT_EPS: f64 = 1.490_116_119_384_765_6e-8;

/// Work vectors of the finite-difference Jacobian, behind a Mutex so that the equations stay
/// `Sync` (the solver holds `&Equations`, and the integrator must be `Send`).
pub(super) struct FdScratch {
    pub(super) x: Vec<f64>,
    pub(super) f0: Vec<f64>,
    pub(super) f1: Vec<f64>,
}

/// The equations as diffsol sees them: the model plus what the Jacobian needs.
pub(super) struct Equations {
    pub(super) system: Arc<dyn OdeSystem>,
    pub(super) n: usize,
    /// Number of event functions of the system.
    pub(super) nevents: usize,
    pub(super) ctx: NalgebraContext,
    /// `atol / rtol` per state: the magnitude below which a state counts as small, so that the
    /// difference increment stays meaningful for states near zero.
    pub(super) typical: Vec<f64>,
    pub(super) y0: Vec<f64>,
    pub(super) scratch: Mutex<FdScratch>,
    pub(super) nonfinite_seen: AtomicBool,
    pub(super) nonfinite_at: Mutex<(f64, usize)>,
    /// While set, the Jacobian is a scaled cyclic permutation instead of the model's, whose LU
    /// needs the most row swaps possible (n - 1). Factorising it once when a solver is built
    /// grows the LU's pivot list to its final capacity, so no later factorisation allocates.
    pub(super) warm_up_lu: AtomicBool,
}

impl Equations {
    /// Evaluates the model and notes the first non-finite output, so that a solver failure it
    /// causes can be reported as what it is.
    pub(super) fn eval(&self, t: f64, y: &[f64], dy: &mut [f64]) {
        self.system.rhs(t, y, dy);
        if let Some(index) = dy.iter().position(|v| !v.is_finite()) {
            self.note_nonfinite(t, index);
        }
    }

    pub(super) fn note_nonfinite(&self, t: f64, index: usize) {
        if !self.nonfinite_seen.swap(true, Ordering::Relaxed) {
            *self
                .nonfinite_at
                .lock()
                .unwrap_or_else(PoisonError::into_inner) = (t, index);
        }
    }

    pub(super) fn take_nonfinite(&self) -> Option<(f64, usize)> {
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
pub(super) struct RhsOp<'a>(&'a Equations);

/// The initial condition operator; diffsol only needs it to exist, since the integrator builds
/// its own solver states.
pub(super) struct InitOp<'a>(&'a Equations);

/// The event functions as diffsol's root operator.
pub(super) struct EventOp<'a>(&'a Equations);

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
