#![allow(dead_code)]
use spool_physics::engine::diesel::*;

pub use spool_units::{NM_PER_LBFFT as LBFT, RAD_S_PER_RPM as RPM};

pub struct RampResult {
    pub max_dev_pct: f64,
    pub recovery_s: Option<f64>,
    pub min_rpm: f64,
    pub stalled: bool,
    pub smoke_time_s: f64,
    pub min_afr: f64,
}

/// Fixed-step RK4 at `h` from the steady state at `from` N.m, ramp to `to` at `rate` N.m/s
/// starting at t = 1 s, governor gains sampled every 10 ms from the load fraction.
pub fn ramp(
    p: &DieselPlant,
    rpm: f64,
    from: f64,
    to: f64,
    rate: f64,
    t_end: f64,
    h: f64,
) -> RampResult {
    let w_set = rpm * RPM;
    let mut inp = p.inputs(w_set, from);
    let mut y = p.steady_state(&inp).expect("steady state");
    let n = p.dim();
    let mut rk4 = Rk4::new(n);
    let load_at = ramp_load(from, to, rate);
    let steps = (t_end / h).round() as usize;
    let gov_every = (0.01 / h).round().max(1.0) as usize;
    let mut watch = SpeedWatch::new(w_set);
    let mut min_w = f64::INFINITY;
    let mut stalled = false;
    let mut smoke = 0.0;
    let mut min_afr = f64::INFINITY;
    for k in 0..steps {
        let t = k as f64 * h;
        if k % gov_every == 0 {
            let o = p.outputs(&y, &inp);
            inp.gains = p.governor_gains(o.load_fraction);
        }
        let mut i1 = inp;
        i1.load_torque = load_at(t);
        let mut i2 = inp;
        i2.load_torque = load_at(t + 0.5 * h);
        let mut i4 = inp;
        i4.load_torque = load_at(t + h);
        rk4.step(|y, i, dy| p.rhs(y, i, dy), (&i1, &i2, &i4), &mut y, h);
        let tn = t + h;
        let w = y[0];
        assert!(
            y.iter().all(|v| v.is_finite()),
            "state not finite at t = {tn}"
        );
        min_w = min_w.min(w);
        if tn >= RAMP_START {
            watch.record(tn, w);
            let o = p.outputs(&y, &i4);
            if o.smoke_limited {
                smoke += h;
            }
            min_afr = min_afr.min(o.air_fuel_ratio);
        }
        if w < p.params().stall_speed {
            stalled = true;
            break;
        }
    }
    RampResult {
        max_dev_pct: watch.max_dev_pct(),
        recovery_s: if stalled { None } else { watch.recovery(t_end) },
        min_rpm: min_w / RPM,
        stalled,
        smoke_time_s: smoke,
        min_afr,
    }
}
pub mod checks;
pub mod corners;

/// When a ramp starts, s (the plant at its steady state before).
pub const RAMP_START: f64 = 1.0;

/// The load torque at time `t` of a ramp from `from` towards `to` at `rate`
/// N.m/s (negative for a ramp down) from `RAMP_START`.
pub fn ramp_load(from: f64, to: f64, rate: f64) -> impl Fn(f64) -> f64 {
    move |t| {
        if t < RAMP_START {
            return from;
        }
        let l = from + (t - RAMP_START) * rate;
        if from <= to { l.min(to) } else { l.max(to) }
    }
}

/// What a ramp does to the engine speed: its largest dip below the setpoint
/// and the last time it was more than 1 % off.
pub struct SpeedWatch {
    w_set: f64,
    max_dev: f64,
    last_out: Option<f64>,
}

impl SpeedWatch {
    pub fn new(w_set: f64) -> Self {
        SpeedWatch {
            w_set,
            max_dev: 0.0,
            last_out: None,
        }
    }

    /// Records the speed `w` at time `t` (during the ramp).
    pub fn record(&mut self, t: f64, w: f64) {
        let dev = (self.w_set - w) / self.w_set;
        self.max_dev = self.max_dev.max(dev);
        if dev.abs() > 0.01 {
            self.last_out = Some(t);
        }
    }

    /// The largest dip below the setpoint, % of it.
    pub fn max_dev_pct(&self) -> f64 {
        100.0 * self.max_dev
    }

    /// Time from the ramp start until the speed stayed within 1 % (0 if it
    /// never left), or `None` if it was still off 0.5 s before `t_end`.
    pub fn recovery(&self, t_end: f64) -> Option<f64> {
        match self.last_out {
            None => Some(0.0),
            Some(t) if t < t_end - 0.5 => Some(t - RAMP_START),
            _ => None,
        }
    }
}

/// Scratch vectors of one classical RK4 step on an `n`-state system.
pub struct Rk4 {
    k: [Vec<f64>; 4],
    yt: Vec<f64>,
}

impl Rk4 {
    pub fn new(n: usize) -> Rk4 {
        Rk4 {
            k: [vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]],
            yt: vec![0.0; n],
        }
    }

    /// Advances `y` by `h` with `rhs(y, inputs, dy)`, the inputs taken at the
    /// start, middle and end of the step.
    pub fn step<I>(
        &mut self,
        rhs: impl Fn(&[f64], &I, &mut [f64]),
        (start, middle, end): (&I, &I, &I),
        y: &mut [f64],
        h: f64,
    ) {
        let n = y.len();
        let [k1, k2, k3, k4] = &mut self.k;
        let yt = &mut self.yt;
        rhs(y, start, k1);
        for i in 0..n {
            yt[i] = y[i] + 0.5 * h * k1[i];
        }
        rhs(yt, middle, k2);
        for i in 0..n {
            yt[i] = y[i] + 0.5 * h * k2[i];
        }
        rhs(yt, middle, k3);
        for i in 0..n {
            yt[i] = y[i] + h * k3[i];
        }
        rhs(yt, end, k4);
        for i in 0..n {
            y[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
}
