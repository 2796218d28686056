//! A pure time delay `y(t) = u(t - T)` that is exact on any step sequence:
//! the input's history is resampled onto a fixed grid of T/64 as the solver
//! accepts steps, and read back by linear interpolation. The solver's step is
//! limited to T, so the delayed time always lies in the recorded past.

use spool_numerics::state_words::{StateReader, StateWriter};

/// Grid points per dead time.
const PER_DELAY: usize = 64;
/// Ring length: one dead time of grid points plus margin for interpolation.
const RING: usize = PER_DELAY + 4;

#[derive(Debug, Clone, PartialEq)]
pub struct DeadTime {
    delay: f64,
    dt: f64,
    ring: [f64; RING],
    /// Grid index of the newest grid sample.
    newest: i64,
    /// The latest accepted sample (time, value): between grid points.
    last_t: f64,
    last_v: f64,
}

impl DeadTime {
    /// A delay of `delay` seconds holding `value` for all past time up to `t`.
    pub fn new(delay: f64, t: f64, value: f64) -> DeadTime {
        let dt = if delay > 0.0 {
            delay / PER_DELAY as f64
        } else {
            1.0
        };
        DeadTime {
            delay,
            dt,
            ring: [value; RING],
            newest: (t / dt).floor() as i64,
            last_t: t,
            last_v: value,
        }
    }

    pub fn delay(&self) -> f64 {
        self.delay
    }

    fn slot(k: i64) -> usize {
        k.rem_euclid(RING as i64) as usize
    }

    /// Records an accepted sample; times must not decrease.
    pub fn push(&mut self, t: f64, v: f64) {
        if self.delay <= 0.0 || t <= self.last_t {
            self.last_t = self.last_t.max(t);
            self.last_v = v;
            return;
        }
        let newest = (t / self.dt).floor() as i64;
        // Only the last RING grid points can ever be read again.
        let first = (self.newest + 1).max(newest - RING as i64 + 1);
        for k in first..=newest {
            let g = k as f64 * self.dt;
            let w = ((g - self.last_t) / (t - self.last_t)).clamp(0.0, 1.0);
            self.ring[Self::slot(k)] = self.last_v + w * (v - self.last_v);
        }
        self.newest = self.newest.max(newest);
        self.last_t = t;
        self.last_v = v;
    }

    /// The input one dead time before `t` (`current` is the input now, used
    /// when the delay is zero).
    pub fn output(&self, t: f64, current: f64) -> f64 {
        if self.delay <= 0.0 {
            return current;
        }
        let q = (t - self.delay).min(self.last_t);
        let k = (q / self.dt).floor() as i64;
        let oldest = self.newest - RING as i64 + 2;
        if k < oldest {
            return self.ring[Self::slot(oldest)];
        }
        let (t0, v0) = (k as f64 * self.dt, self.ring[Self::slot(k)]);
        let (t1, v1) = if k < self.newest {
            ((k + 1) as f64 * self.dt, self.ring[Self::slot(k + 1)])
        } else {
            (self.last_t, self.last_v)
        };
        if t1 <= t0 {
            return v0;
        }
        v0 + (q - t0) / (t1 - t0) * (v1 - v0)
    }

    /// Writes the history into a state snapshot.
    pub fn save(&self, w: &mut StateWriter) {
        w.reals(&[self.delay, self.newest as f64, self.last_t, self.last_v]);
        w.reals(&self.ring);
    }

    /// Reads what [`save`](Self::save) wrote.
    pub fn restore(r: &mut StateReader) -> Result<DeadTime, String> {
        let [delay, newest, last_t, last_v] = [r.real()?, r.real()?, r.real()?, r.real()?];
        if delay < 0.0 {
            return Err(r.corrupt(format!("dead time {delay} s is negative")));
        }
        let mut d = DeadTime::new(delay, last_t, last_v);
        d.newest = newest as i64;
        d.ring.copy_from_slice(r.reals(RING)?);
        if d.ring.iter().any(|x| !x.is_finite()) {
            return Err(r.corrupt("the dead-time history holds non-finite values"));
        }
        Ok(d)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sine pushed at irregular step sizes comes back one delay later.
    #[test]
    fn delays_a_smooth_signal_on_any_step_sequence() {
        let f = |t: f64| (3.0 * t).sin();
        for steps in [&[1e-4, 3e-3, 7e-4][..], &[0.024][..], &[0.011, 0.0005][..]] {
            let mut d = DeadTime::new(0.024, 0.0, f(0.0));
            let (mut t, mut i) = (0.0, 0);
            while t < 2.0 {
                t += steps[i % steps.len()];
                i += 1;
                d.push(t, f(t));
                if t > 0.1 {
                    let y = d.output(t, f(t));
                    assert!(
                        (y - f(t - 0.024)).abs() < 2e-4,
                        "t {t}: {y} vs {}",
                        f(t - 0.024)
                    );
                }
            }
        }
    }

    #[test]
    fn holds_the_initial_value_and_passes_through_at_zero_delay() {
        let d = DeadTime::new(0.024, 1.0, 5.0);
        assert_eq!(d.output(1.01, 7.0), 5.0);
        let z = DeadTime::new(0.0, 0.0, 5.0);
        assert_eq!(z.output(1.0, 7.0), 7.0);
    }

    #[test]
    fn snapshot_round_trip_is_exact() {
        let mut d = DeadTime::new(0.024, 0.0, 1.0);
        for i in 1..100 {
            d.push(i as f64 * 1.3e-3, (i as f64).sqrt());
        }
        let mut v = Vec::new();
        d.save(&mut StateWriter::new(&mut v));
        let mut r = StateReader::new(&v, "the saved dead time");
        assert_eq!(DeadTime::restore(&mut r).unwrap(), d);
        r.finish().unwrap();
        let mut short = StateReader::new(&v[..10], "the saved dead time");
        assert!(DeadTime::restore(&mut short).is_err());
    }
}
