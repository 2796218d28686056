//! A 1-D lookup table, linear interpolation, clamped at both ends.
//!
//! The engine crate has the same table (`fmu_engine::components::table`), but
//! that crate's library exports the engine FMUs' `fmi2*` symbols, which would
//! collide with this crate's own exports once it is an FMU: so this crate keeps
//! its own copy of the one table it needs.

/// y = f(x), linear between breakpoints, clamped outside them (never
/// extrapolates; a NaN argument reads the first breakpoint).
#[derive(Debug, Clone, PartialEq)]
pub struct Table1D {
    x: Vec<f64>,
    y: Vec<f64>,
}

impl Table1D {
    /// Checks that the axis is finite and strictly increasing with at least
    /// two points, and that there is one finite value per breakpoint.
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Result<Self, String> {
        if x.len() < 2 {
            return Err(format!("needs at least 2 breakpoints, has {}", x.len()));
        }
        if y.len() != x.len() {
            return Err(format!(
                "has {} values for {} breakpoints",
                y.len(),
                x.len()
            ));
        }
        if let Some(i) = x.iter().chain(&y).position(|v| !v.is_finite()) {
            return Err(format!("entry {i} is not a finite number"));
        }
        if let Some(i) = (1..x.len()).find(|&i| x[i] <= x[i - 1]) {
            return Err(format!(
                "breakpoints must be strictly increasing: [{i}] = {} follows {}",
                x[i],
                x[i - 1]
            ));
        }
        Ok(Table1D { x, y })
    }

    /// The interpolated value at `x`, clamped to the table's range.
    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let p = &self.x;
        let n = p.len();
        if x.is_nan() || x <= p[0] {
            return self.y[0];
        }
        if x >= p[n - 1] {
            return self.y[n - 1];
        }
        let k = p.partition_point(|&v| v <= x).clamp(1, n - 1);
        let i = k - 1;
        let w = ((x - p[i]) / (p[i + 1] - p[i])).clamp(0.0, 1.0);
        self.y[i] + w * (self.y[i + 1] - self.y[i])
    }

    pub fn breakpoints(&self) -> &[f64] {
        &self.x
    }

    pub fn values(&self) -> &[f64] {
        &self.y
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn interpolates_and_clamps() {
        let t = Table1D::new(vec![0.0, 1.0, 3.0], vec![0.0, 10.0, 30.0]).unwrap();
        assert_eq!(t.eval(0.5), 5.0);
        assert_eq!(t.eval(2.0), 20.0);
        assert_eq!(t.eval(-1.0), 0.0);
        assert_eq!(t.eval(9.0), 30.0);
        assert_eq!(t.eval(f64::NAN), 0.0);
        assert!(Table1D::new(vec![0.0, 0.0], vec![1.0, 2.0]).is_err());
        assert!(Table1D::new(vec![0.0, 1.0], vec![1.0]).is_err());
        assert!(Table1D::new(vec![0.0, f64::NAN], vec![1.0, 2.0]).is_err());
    }
}
