//! The integrator against closed forms, stiff systems, events and snapshots.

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
    for method in [Method::Bdf, Method::Tsit45] {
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
    let mut coarse = Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, opts.clone()).unwrap();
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
    let mut integ = Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, stiff_opts(1e-6)).unwrap();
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

#[test]
fn tsit45_matches_analytic_and_bdf_on_a_mildly_stiff_system() {
    let w = 2.0 * std::f64::consts::PI;
    let mut opts = IntegratorOptions::new(1e-9, vec![1e-11, 1e-10]);
    opts.method = Method::Tsit45;
    let mut integ = Integrator::new(Oscillator { w }, 0.0, &[1.0, 0.0], opts).unwrap();
    for i in 1..=20 {
        let t = 0.25 * i as f64;
        integ.advance_to(t, |_, _| {}).unwrap();
        let x = integ.state()[0];
        assert!((x - (w * t).cos()).abs() < 1e-6, "t = {t}: x = {x}");
    }
    // the stiff system (eigenvalues down to a few hundred per second): an explicit method gets
    // there too, held to stable steps by its error test, and agrees with BDF
    let mut explicit = stiff_opts(1e-7);
    explicit.method = Method::Tsit45;
    let (mut a, mut b) = (
        Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, stiff_opts(1e-7)).unwrap(),
        Integrator::new(StiffSix::default(), 0.0, &STIFF_Y0, explicit).unwrap(),
    );
    a.advance_to(30.0, |_, _| {}).unwrap();
    b.advance_to(30.0, |_, _| {}).unwrap();
    let err = weighted_err(b.state(), a.state(), &stiff_opts(1e-5));
    assert!(err < 1.0, "Tsit45 vs BDF: {err} tolerances apart");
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
    for method in [Method::Bdf, Method::Tsit45] {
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
