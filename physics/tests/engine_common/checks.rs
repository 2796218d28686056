//! Checks every plant's tests make the same way, whichever plant.

/// `count` states around `y0` that a right-hand side must answer finitely:
/// each component scaled by a random factor in [-1, 3) or, one time in
/// five, replaced by an extreme (zero, signed zero, tiny, huge, negative).
/// The sequence is fixed (xorshift from a fixed seed), so a failure repeats.
pub fn wild_states(y0: &[f64], count: usize) -> impl Iterator<Item = Vec<f64>> + '_ {
    let mut seed = 12345u64;
    let mut rnd = move || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 53) as f64
    };
    let specials = [0.0, -0.0, 1e-300, -1.0, -1e6, 1e12, -1e12, 1e300, -1e300];
    (0..count).map(move |_| {
        let mut y = y0.to_vec();
        for v in y.iter_mut() {
            let r = rnd();
            *v = if r < 0.2 {
                specials[(rnd() * specials.len() as f64) as usize % specials.len()]
            } else {
                *v * (rnd() * 4.0 - 1.0)
            };
        }
        y
    })
}

/// Asserts every rate in `dy` is below `tol` of its state's nominal
/// magnitude: the state is at rest. `at` says where, for the message.
pub fn assert_at_rest(dy: &[f64], nominal: &[f64], names: &[&str], tol: f64, at: &str) {
    for (i, d) in dy.iter().enumerate() {
        assert!(
            (d / nominal[i]).abs() < tol,
            "{at}: state {} not at rest: {d}",
            names[i]
        );
    }
}

/// Asserts the right-hand side `dy` at the state `y` is finite.
pub fn assert_finite_rates(dy: &[f64], y: &[f64]) {
    assert!(
        dy.iter().all(|d| d.is_finite()),
        "rhs not finite at {y:?}: {dy:?}"
    );
}
