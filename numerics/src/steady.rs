//! Solvers for the equations a plant's steady state reduces to, knowing
//! nothing of the plant: a fixed-evaluation secant iteration for an algebraic
//! loop inside a right-hand side, bisection for a monotonic scalar equation,
//! and rhs(y) = 0 for a whole state vector, either by Newton with
//! pseudo-transient continuation ([`solve_steady`]) or by following the
//! implicit-Euler transient ([`settle_steady`]) where Newton cycles.

use nalgebra::{DMatrix, DVector};

/// The fixed point `l = g(l)` by secant steps on `g(l) - l` from `l0`, with a
/// fixed number of evaluations of `g`: an algebraic loop solved this way
/// inside a right-hand side leaves it a smooth, deterministic function of the
/// state (no tolerance test that switches with the state). For a `g` built
/// from piecewise-bilinear maps a few secant steps converge.
pub fn secant_fixed_point(g: impl Fn(f64) -> f64, l0: f64, evaluations: usize) -> f64 {
    let (mut a, mut fa) = (l0, g(l0) - l0);
    let mut b = a + fa;
    for _ in 1..evaluations {
        let fb = g(b) - b;
        let slope = (fb - fa) / (b - a);
        let next = if slope.is_finite() && slope.abs() > 1e-12 {
            b - fb / slope
        } else {
            b + fb
        };
        (a, fa, b) = (b, fb, next);
    }
    b
}

/// The root of `f` in [`lo`, `hi`] by 100 halvings (to the last bit of any
/// bracket), or `None` when `f` is not finite at the ends or does not change
/// sign between them: for a monotonic `f` no derivative is needed.
pub fn bisect(mut lo: f64, mut hi: f64, f: impl Fn(f64) -> f64) -> Option<f64> {
    let (flo, fhi) = (f(lo), f(hi));
    if !(flo.is_finite() && fhi.is_finite()) || flo.signum() == fhi.signum() {
        return None;
    }
    let s = flo.signum();
    for _ in 0..100 {
        let mid = 0.5 * (lo + hi);
        if f(mid).signum() == s {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    Some(0.5 * (lo + hi))
}

/// Solve rhs(y) = 0 from `y0`: pseudo-transient continuation (implicit Euler
/// with a growing pseudo time step) ending in plain Newton iterations, with a
/// finite-difference Jacobian and nalgebra's LU, in variables scaled by
/// `scale`. States flagged in `positive` are kept positive (steps are cut so
/// none loses more than half its value). Returns the state, or the scaled
/// residual reached when it does not converge to `tol`.
pub fn solve_steady(
    y0: Vec<f64>,
    scale: &[f64],
    positive: &[bool],
    tol: f64,
    mut rhs: impl FnMut(&[f64], &mut [f64]),
) -> Result<Vec<f64>, f64> {
    let n = y0.len();
    let mut y = y0;
    let mut f = vec![0.0; n];
    let mut f_new = vec![0.0; n];
    let mut jac = DMatrix::<f64>::zeros(n, n);
    rhs(&y, &mut f);
    let mut r = scaled_norm(&f, scale);
    let mut dt = 1e-3;
    for _iter in 0..400 {
        if !r.is_finite() || r < tol {
            break;
        }
        jacobian(&mut rhs, &y, &f, scale, &mut jac);
        // (I/dt - J) delta = f, in scaled variables
        let mut a = DMatrix::<f64>::zeros(n, n);
        for i in 0..n {
            for j in 0..n {
                a[(i, j)] = -jac[(i, j)] * scale[j] / scale[i];
            }
            a[(i, i)] += 1.0 / dt;
        }
        let b = DVector::from_iterator(n, (0..n).map(|i| f[i] / scale[i]));
        let Some(dz) = a.lu().solve(&b) else {
            dt *= 0.1;
            continue;
        };
        let mut lambda: f64 = 1.0;
        for i in (0..n).filter(|&i| positive[i]) {
            let d = dz[i] * scale[i];
            if d < -0.5 * y[i].abs() {
                lambda = lambda.min(0.5 * y[i].abs() / -d);
            }
        }
        let y_new: Vec<f64> = (0..n).map(|i| y[i] + lambda * dz[i] * scale[i]).collect();
        rhs(&y_new, &mut f_new);
        let r_new = scaled_norm(&f_new, scale);
        if r_new.is_finite() && (r_new < r || dt < 1e3 && r_new < 10.0 * r) {
            let growth = (r / r_new.max(1e-300)).clamp(0.5, 10.0);
            y = y_new;
            std::mem::swap(&mut f, &mut f_new);
            r = r_new;
            dt = (dt * growth).min(1e12);
        } else {
            dt *= 0.2;
            if dt < 1e-12 {
                break;
            }
        }
    }
    converged(y, r, tol)
}

/// Solve rhs(y) = 0 by following the physical transient: implicit Euler in
/// time, each step solved by Newton iterations (finite-difference Jacobian,
/// nalgebra's LU), the step growing while Newton converges quickly and
/// shrinking when it does not, until the scaled residual is below `tol` or
/// `t_max` seconds of model time have passed. Slower than [`solve_steady`]
/// but it goes wherever the dynamics go (through kinks of the maps where a
/// Newton iteration on rhs = 0 alone can cycle). Returns the state, or the
/// scaled residual reached.
pub fn settle_steady(
    y0: Vec<f64>,
    scale: &[f64],
    tol: f64,
    t_max: f64,
    rhs: impl FnMut(&[f64], &mut [f64]),
) -> Result<Vec<f64>, f64> {
    let (y, r) = settle_transient(y0, scale, tol, t_max, rhs);
    converged(y, r, tol)
}

/// [`settle_steady`]'s transient: the state reached and its scaled residual,
/// converged or not (a caller can then tell why the transient did not come
/// to rest, e.g. a saturated controller holding the speed off its setpoint).
pub fn settle_transient(
    y0: Vec<f64>,
    scale: &[f64],
    tol: f64,
    t_max: f64,
    mut rhs: impl FnMut(&[f64], &mut [f64]),
) -> (Vec<f64>, f64) {
    let n = y0.len();
    let mut y = y0;
    let mut f = vec![0.0; n];
    let mut fz = vec![0.0; n];
    rhs(&y, &mut f);
    let mut r = scaled_norm(&f, scale);
    let mut t = 0.0;
    let mut dt = 1e-3;
    let mut jac = DMatrix::<f64>::zeros(n, n);
    while t < t_max && r.is_finite() && r >= tol {
        // Newton on z - y - dt f(z) = 0, in scaled variables
        let mut z = y.clone();
        let mut ok = false;
        for _ in 0..8 {
            rhs(&z, &mut fz);
            let g: Vec<f64> = (0..n)
                .map(|i| (z[i] - y[i] - dt * fz[i]) / scale[i])
                .collect();
            if g.iter().all(|v| v.abs() < 1e-10) {
                ok = true;
                break;
            }
            jacobian(&mut rhs, &z, &fz, scale, &mut jac);
            let mut a = DMatrix::<f64>::zeros(n, n);
            for i in 0..n {
                for j in 0..n {
                    a[(i, j)] = -dt * jac[(i, j)] * scale[j] / scale[i];
                }
                a[(i, i)] += 1.0;
            }
            let b = DVector::from_iterator(n, g.iter().map(|v| -v));
            let Some(dz) = a.lu().solve(&b) else { break };
            for i in 0..n {
                z[i] += dz[i] * scale[i];
            }
            if !z.iter().all(|v| v.is_finite()) {
                break;
            }
        }
        if ok {
            t += dt;
            y = z;
            std::mem::swap(&mut f, &mut fz);
            r = scaled_norm(&f, scale);
            dt = (dt * 1.5).min(10.0);
        } else {
            dt *= 0.3;
            if dt < 1e-9 {
                break;
            }
        }
    }
    (y, r)
}

/// The largest residual component in units of its state's scale: every
/// state converges to the same relative tolerance whatever its magnitude.
fn scaled_norm(f: &[f64], scale: &[f64]) -> f64 {
    f.iter()
        .zip(scale.iter())
        .map(|(a, s)| (a / s).abs())
        .fold(0.0, f64::max)
}

/// A state vector some of whose states are held at their values: the others,
/// the free states, as a shorter vector of their own, so that a steady-state
/// solve or a mode analysis sees only them (a point with a state pinned, a
/// saturated integrator frozen).
pub struct FreeStates {
    free: Vec<usize>,
    full: Vec<f64>,
    dfull: Vec<f64>,
}

impl FreeStates {
    /// `full` with the states at the indices `held` kept at their values.
    pub fn new(full: Vec<f64>, held: &[usize]) -> Self {
        let free = (0..full.len()).filter(|i| !held.contains(i)).collect();
        let dfull = vec![0.0; full.len()];
        FreeStates { free, full, dfull }
    }

    /// The free components of a full-length vector (a state, its scales).
    pub fn free_part(&self, v: &[f64]) -> Vec<f64> {
        self.free.iter().map(|&i| v[i]).collect()
    }

    /// The full state as it stands.
    pub fn full(&self) -> &[f64] {
        &self.full
    }

    /// The full state with the free states at `z`.
    pub fn expand(&mut self, z: &[f64]) -> &[f64] {
        for (k, &i) in self.free.iter().enumerate() {
            self.full[i] = z[k];
        }
        &self.full
    }

    /// The free states' rates at `z` into `dz`: `rhs` of the full state,
    /// its free rows.
    pub fn rhs(&mut self, z: &[f64], dz: &mut [f64], mut rhs: impl FnMut(&[f64], &mut [f64])) {
        self.expand(z);
        rhs(&self.full, &mut self.dfull);
        for (k, &i) in self.free.iter().enumerate() {
            dz[k] = self.dfull[i];
        }
    }
}

/// The slowest-decaying (or fastest-growing) mode of a steady point: the
/// eigenvalue of the Jacobian of `rhs` at `y` with the largest real part, as
/// (real part 1/s, imaginary part rad/s). A steady point is stable when the
/// real part is negative; its magnitude is the decay rate of what a
/// disturbance leaves behind (the linearization holds away from the kinks of
/// saturations and tabulated maps).
pub fn least_damped_mode(
    mut rhs: impl FnMut(&[f64], &mut [f64]),
    y: &[f64],
    scale: &[f64],
) -> (f64, f64) {
    let n = y.len();
    let mut f = vec![0.0; n];
    rhs(y, &mut f);
    let mut jac = DMatrix::zeros(n, n);
    jacobian(&mut rhs, y, &f, scale, &mut jac);
    jac.complex_eigenvalues()
        .iter()
        .map(|e| (e.re, e.im.abs()))
        .fold(
            (f64::NEG_INFINITY, 0.0),
            |a, b| if b.0 > a.0 { b } else { a },
        )
}

/// The forward-difference Jacobian of `rhs` at `y`, where it is `f`, into
/// `jac`: steps of 1e-7 of the state or of its scale, whichever is larger, so
/// a state near zero still gets a step above rounding.
fn jacobian(
    rhs: &mut impl FnMut(&[f64], &mut [f64]),
    y: &[f64],
    f: &[f64],
    scale: &[f64],
    jac: &mut DMatrix<f64>,
) {
    let n = y.len();
    let mut yp = y.to_vec();
    let mut fp = vec![0.0; n];
    for j in 0..n {
        let h = 1e-7 * y[j].abs().max(scale[j]);
        yp[j] = y[j] + h;
        rhs(&yp, &mut fp);
        for i in 0..n {
            jac[(i, j)] = (fp[i] - f[i]) / h;
        }
        yp[j] = y[j];
    }
}

/// The state if its scaled residual `r` is below `tol`, else the residual.
fn converged(y: Vec<f64>, r: f64, tol: f64) -> Result<Vec<f64>, f64> {
    if r.is_finite() && r < tol {
        Ok(y)
    } else {
        Err(r)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn held_states_keep_their_values_and_leave_their_mode_out() {
        // the oscillator with a third state, an integrator of x, held at 3: its rate is never
        // asked for, v' sees it, and the mode is the oscillator's
        let (w, zeta) = (2.0, 0.1);
        let rhs = |y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -w * w * y[0] - 2.0 * zeta * w * y[1] + 0.5 * y[2];
            dy[2] = y[0];
        };
        let mut states = FreeStates::new(vec![1.0, -1.0, 3.0], &[2]);
        assert_eq!(states.free_part(states.full()), vec![1.0, -1.0]);
        let mut dz = [0.0; 2];
        states.rhs(&[0.5, 2.0], &mut dz, rhs);
        assert_eq!(dz, [2.0, -w * w * 0.5 - 2.0 * zeta * w * 2.0 + 1.5]);
        assert_eq!(states.full(), &[0.5, 2.0, 3.0]);
        let (re, im) = least_damped_mode(|z, dz| states.rhs(z, dz, rhs), &[0.0, 0.0], &[1.0, 1.0]);
        assert!((re + zeta * w).abs() < 1e-6, "{re}");
        assert!((im - w * (1.0 - zeta * zeta).sqrt()).abs() < 1e-6, "{im}");
    }

    #[test]
    fn least_damped_mode_of_a_damped_oscillator() {
        // x'' + 2 zeta w x' + w^2 x = 0: eigenvalues -zeta w +- i w sqrt(1 - zeta^2)
        let (w, zeta) = (2.0, 0.1);
        let rhs = |y: &[f64], dy: &mut [f64]| {
            dy[0] = y[1];
            dy[1] = -w * w * y[0] - 2.0 * zeta * w * y[1];
        };
        let (re, im) = least_damped_mode(rhs, &[0.0, 0.0], &[1.0, 1.0]);
        assert!((re + zeta * w).abs() < 1e-6, "{re}");
        assert!((im - w * (1.0 - zeta * zeta).sqrt()).abs() < 1e-6, "{im}");
    }

    #[test]
    fn secant_finds_the_fixed_point_of_a_contraction() {
        let l = secant_fixed_point(|l| 0.5 * l + 0.25, 0.0, 4);
        assert!((l - 0.5).abs() < 1e-12, "{l}");
    }

    #[test]
    fn bisect_brackets_a_root_or_says_none() {
        let r = bisect(0.0, 2.0, |x| x * x - 2.0).unwrap();
        assert!((r - 2f64.sqrt()).abs() < 1e-15, "{r}");
        assert_eq!(bisect(0.0, 1.0, |x| x + 1.0), None);
        assert_eq!(bisect(0.0, 1.0, |_| f64::NAN), None);
    }

    #[test]
    fn both_steady_solvers_reach_the_rest_point_of_a_linear_system() {
        // dy/dt = A (y - y*), stable: rest at y*.
        let rhs = |y: &[f64], dy: &mut [f64]| {
            dy[0] = -2.0 * (y[0] - 3.0) + 0.5 * (y[1] - 1e5);
            dy[1] = -1e3 * (y[1] - 1e5);
        };
        let scale = [1.0, 1e5];
        let y = solve_steady(vec![1.0, 2e5], &scale, &[true, true], 1e-12, rhs).unwrap();
        assert!(
            (y[0] - 3.0).abs() < 1e-9 && (y[1] - 1e5).abs() < 1e-4,
            "{y:?}"
        );
        let y = settle_steady(vec![1.0, 2e5], &scale, 1e-10, 600.0, rhs).unwrap();
        assert!(
            (y[0] - 3.0).abs() < 1e-8 && (y[1] - 1e5).abs() < 1e-3,
            "{y:?}"
        );
    }
}
