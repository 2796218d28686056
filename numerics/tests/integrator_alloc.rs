//! Counts heap allocations per 1 ms `advance_to` once the integrator is warmed up.
//!
//! The counting allocator (crate `alloc-count`) only counts on the thread that switched it on,
//! so the test harness (output capture, other threads) does not disturb the numbers.

use spool_numerics::integrator::{Integrator, IntegratorOptions, Method, OdeSystem};

use alloc_count::count_allocations;

#[global_allocator]
static GLOBAL: alloc_count::Counting = alloc_count::Counting;

/// Van der Pol (mu = 100) with two lags and two far-from-unit-scale states: stiff, nonlinear,
/// with a relaxation jump near t = 22.5 s and an `if` on a state.
struct StiffSix;

impl OdeSystem for StiffSix {
    fn dim(&self) -> usize {
        6
    }
    fn rhs(&self, _t: f64, y: &[f64], dy: &mut [f64]) {
        let mu = 100.0;
        dy[0] = y[1];
        dy[1] = mu * (1.0 - y[0] * y[0]) * y[1] - y[0];
        dy[2] = (y[0] - y[2]) / 0.05;
        dy[3] = (y[2] - y[3]) / 2.0;
        let branch = if y[0] > 0.0 { 1.2 } else { 0.8 };
        dy[4] = (1.0e6 * branch - y[4]) / 0.3;
        dy[5] = (1.0e-3 * (1.0 + 0.5 * y[3]) - y[5]) / 0.01;
    }
}

fn integrator(max_internal_step: Option<f64>) -> Integrator<StiffSix> {
    integrator_with(max_internal_step, Method::Bdf)
}

fn integrator_with(max_internal_step: Option<f64>, method: Method) -> Integrator<StiffSix> {
    let rtol = 1e-6;
    let scale = [1.0, 1.0, 1.0, 1.0, 1.0e6, 1.0e-3];
    let mut opts = IntegratorOptions::new(rtol, scale.iter().map(|s| s * rtol).collect());
    opts.max_internal_step = max_internal_step;
    opts.method = method;
    let y0 = [1.5, 0.0, 1.5, 1.5, 1.0e6, 1.0e-3];
    Integrator::new(StiffSix, 0.0, &y0, opts).expect("valid problem")
}

/// Advances in 1 ms communication steps from `from_ms` to `to_ms` and returns the allocations
/// per call and the number of accepted internal steps.
fn per_call(integ: &mut Integrator<StiffSix>, from_ms: u32, to_ms: u32) -> (f64, usize) {
    let mut steps = 0usize;
    let allocs = count_allocations(|| {
        for ms in from_ms + 1..=to_ms {
            integ
                .advance_to(f64::from(ms) * 1e-3, |_, _| steps += 1)
                .expect("advance succeeds");
        }
    });
    (allocs as f64 / f64::from(to_ms - from_ms), steps)
}

#[test]
fn advance_to_does_not_allocate_in_steady_stepping() {
    for (hmax, method) in [
        (None, Method::Bdf),
        (Some(0.4e-3), Method::Bdf),
        (None, Method::Tsit45),
    ] {
        let mut integ = integrator_with(hmax, method);
        // warm-up: the first steps size the solver's work vectors
        let (warm, _) = per_call(&mut integ, 0, 100);
        // steady stepping through the slow phase, the relaxation jump and beyond
        let (steady, steps) = per_call(&mut integ, 100, 60_000);
        eprintln!(
            "{method:?}, max_internal_step {hmax:?}: warm-up {warm:.2} allocations per 1 ms advance_to, \
             then {steady} per call over 59 900 calls ({steps} internal steps)"
        );
        assert_eq!(steady, 0.0, "advance_to allocated in steady stepping");
    }
}

#[test]
fn snapshot_and_restore_allocations_are_bounded() {
    // a snapshot makes the next advance rebuild the solver, which allocates; this records how
    // much, so that a change in diffsol shows up here
    let mut integ = integrator(None);
    per_call(&mut integ, 0, 1000);
    let mut snap = None;
    let taking = count_allocations(|| snap = Some(integ.snapshot()));
    let (after_snapshot, _) = per_call(&mut integ, 1000, 1001);
    let (steady, _) = per_call(&mut integ, 1001, 1100);
    let snap = snap.expect("snapshot taken");
    let restoring = count_allocations(|| integ.restore(&snap).expect("restore succeeds"));
    eprintln!(
        "snapshot: {taking} allocations, first advance after it: {after_snapshot}, \
         restore: {restoring}, steady afterwards: {steady}"
    );
    assert_eq!(steady, 0.0);
    assert_eq!(restoring, 0);
    assert!(taking <= 2 && after_snapshot < 100.0);
}
