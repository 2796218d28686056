//! Lookup tables: 1-D and 2-D, linear / bilinear interpolation, clamped.
//!
//! Edge behaviour (documented, and the same everywhere): an argument below the
//! first breakpoint or above the last one is clamped to that breakpoint, so a
//! table never extrapolates; a NaN argument is treated as the lower edge. The
//! lookups never allocate and never panic once a table is built, and building
//! one checks that every axis is finite and strictly increasing with at least
//! two points and that the data is finite and of matching size.

use std::fmt;

/// A map file or field that could not be used: names the file, the field and
/// what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct MapError {
    /// The map's file name (as given to `from_json`).
    pub file: String,
    /// The JSON field, as a path (`flow_coefficient.values`).
    pub field: String,
    /// What is wrong with it.
    pub message: String,
}

impl MapError {
    pub fn new(file: &str, field: &str, message: impl Into<String>) -> Self {
        MapError {
            file: file.to_string(),
            field: field.to_string(),
            message: message.into(),
        }
    }
}

impl fmt::Display for MapError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "map {}: field `{}`: {}",
            self.file, self.field, self.message
        )
    }
}

impl std::error::Error for MapError {}

/// A strictly increasing breakpoint vector.
#[derive(Debug, Clone, PartialEq)]
pub struct Axis {
    points: Vec<f64>,
    /// Where [`Axis::locate`] starts: `guide[b]` is the interval holding the
    /// start of bucket b of `GUIDE_BUCKETS_PER_INTERVAL` x (n - 1) equal
    /// buckets over the axis. A binary search was a third of an engine FMU's
    /// time (perf, on `make bench`'s ramp); from the guide the walk is a step
    /// or two.
    guide: Vec<u32>,
    /// Buckets per unit of the argument.
    scale: f64,
}

/// Guide buckets per breakpoint interval: enough that a bucket rarely spans
/// more than one breakpoint of the uneven map axes.
const GUIDE_BUCKETS_PER_INTERVAL: usize = 4;

impl Axis {
    /// Build an axis, checking it is finite, strictly increasing and has at
    /// least two points.
    pub fn new(points: Vec<f64>) -> Result<Self, String> {
        if points.len() < 2 {
            return Err(format!(
                "needs at least 2 breakpoints, has {}",
                points.len()
            ));
        }
        for (i, p) in points.iter().enumerate() {
            if !p.is_finite() {
                return Err(format!("breakpoint {i} is not a finite number"));
            }
        }
        for i in 1..points.len() {
            if points[i] <= points[i - 1] {
                return Err(format!(
                    "breakpoints must be strictly increasing: [{}] = {} follows [{}] = {}",
                    i,
                    points[i],
                    i - 1,
                    points[i - 1]
                ));
            }
        }
        let buckets = GUIDE_BUCKETS_PER_INTERVAL * (points.len() - 1);
        let scale = buckets as f64 / (points[points.len() - 1] - points[0]);
        let guide = (0..buckets)
            .map(|b| {
                let start = points[0] + b as f64 / scale;
                let i = points
                    .partition_point(|&v| v <= start)
                    .clamp(1, points.len() - 1)
                    - 1;
                u32::try_from(i).unwrap_or(u32::MAX)
            })
            .collect();
        Ok(Axis {
            points,
            guide,
            scale,
        })
    }

    pub fn points(&self) -> &[f64] {
        &self.points
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }

    pub fn first(&self) -> f64 {
        self.points[0]
    }

    pub fn last(&self) -> f64 {
        self.points[self.points.len() - 1]
    }

    /// Interval index `i` and weight `w` in [0, 1] with x = (1 - w) p[i] + w p[i+1],
    /// x clamped to the axis (NaN maps to the lower edge). `i` is the last
    /// breakpoint at or below x whatever the guide says (it only says where
    /// to start looking), so rounding in the bucket cannot move it.
    #[inline]
    pub fn locate(&self, x: f64) -> (usize, f64) {
        let p = &self.points;
        let n = p.len();
        if x.is_nan() || x <= p[0] {
            return (0, 0.0);
        }
        if x >= p[n - 1] {
            return (n - 2, 1.0);
        }
        // `as` saturates, so a bucket past the end is the last one
        let b = (((x - p[0]) * self.scale) as usize).min(self.guide.len() - 1);
        let mut i = (self.guide[b] as usize).min(n - 2);
        while i > 0 && p[i] > x {
            i -= 1;
        }
        while i + 2 < n && p[i + 1] <= x {
            i += 1;
        }
        let w = (x - p[i]) / (p[i + 1] - p[i]);
        (i, w.clamp(0.0, 1.0))
    }
}

/// y = f(x), linear interpolation, clamped at both ends.
#[derive(Debug, Clone, PartialEq)]
pub struct Table1D {
    x: Axis,
    y: Vec<f64>,
}

impl Table1D {
    pub fn new(x: Vec<f64>, y: Vec<f64>) -> Result<Self, String> {
        let x = Axis::new(x).map_err(|e| format!("axis: {e}"))?;
        if y.len() != x.len() {
            return Err(format!(
                "has {} values for {} breakpoints",
                y.len(),
                x.len()
            ));
        }
        if let Some(i) = y.iter().position(|v| !v.is_finite()) {
            return Err(format!("value {i} is not a finite number"));
        }
        Ok(Table1D { x, y })
    }

    #[inline]
    pub fn eval(&self, x: f64) -> f64 {
        let (i, w) = self.x.locate(x);
        self.y[i] + w * (self.y[i + 1] - self.y[i])
    }

    pub fn axis(&self) -> &Axis {
        &self.x
    }

    /// The same breakpoints with each value replaced by `f(x, y)`.
    pub fn mapped(&self, f: impl Fn(f64, f64) -> f64) -> Table1D {
        Table1D {
            x: self.x.clone(),
            y: self
                .x
                .points()
                .iter()
                .zip(&self.y)
                .map(|(&x, &y)| f(x, y))
                .collect(),
        }
    }

    pub fn values(&self) -> &[f64] {
        &self.y
    }

    pub fn min_value(&self) -> f64 {
        self.y.iter().copied().fold(f64::INFINITY, f64::min)
    }

    pub fn max_value(&self) -> f64 {
        self.y.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
}

/// z = f(x, y), bilinear interpolation, each argument clamped to its axis.
/// Data is stored row-major with rows along `x` (z[i][j] at x[i], y[j]).
#[derive(Debug, Clone, PartialEq)]
pub struct Table2D {
    x: Axis,
    y: Axis,
    z: Vec<f64>,
}

impl Table2D {
    /// `rows[i][j]` is the value at (x[i], y[j]).
    pub fn new(x: Vec<f64>, y: Vec<f64>, rows: Vec<Vec<f64>>) -> Result<Self, String> {
        let x = Axis::new(x).map_err(|e| format!("row axis: {e}"))?;
        let y = Axis::new(y).map_err(|e| format!("column axis: {e}"))?;
        if rows.len() != x.len() {
            return Err(format!(
                "has {} rows for {} row breakpoints",
                rows.len(),
                x.len()
            ));
        }
        let mut z = Vec::with_capacity(x.len() * y.len());
        for (i, r) in rows.iter().enumerate() {
            if r.len() != y.len() {
                return Err(format!(
                    "row {i} has {} values for {} column breakpoints",
                    r.len(),
                    y.len()
                ));
            }
            if let Some(j) = r.iter().position(|v| !v.is_finite()) {
                return Err(format!("value [{i}][{j}] is not a finite number"));
            }
            z.extend_from_slice(r);
        }
        Ok(Table2D { x, y, z })
    }

    #[inline]
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        let (i, u) = self.x.locate(x);
        let (j, v) = self.y.locate(y);
        let n = self.y.len();
        let z00 = self.z[i * n + j];
        let z01 = self.z[i * n + j + 1];
        let z10 = self.z[(i + 1) * n + j];
        let z11 = self.z[(i + 1) * n + j + 1];
        let a = z00 + v * (z01 - z00);
        let b = z10 + v * (z11 - z10);
        a + u * (b - a)
    }

    pub fn x_axis(&self) -> &Axis {
        &self.x
    }

    pub fn y_axis(&self) -> &Axis {
        &self.y
    }

    /// The stored value at grid node (i, j).
    pub fn node(&self, i: usize, j: usize) -> f64 {
        self.z[i * self.y.len() + j]
    }

    pub fn min_value(&self) -> f64 {
        self.z.iter().copied().fold(f64::INFINITY, f64::min)
    }

    pub fn max_value(&self) -> f64 {
        self.z.iter().copied().fold(f64::NEG_INFINITY, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn axis_rejects_bad_breakpoints() {
        assert!(Axis::new(vec![1.0]).is_err());
        assert!(Axis::new(vec![0.0, 0.0]).is_err());
        assert!(Axis::new(vec![0.0, 2.0, 1.0]).is_err());
        assert!(Axis::new(vec![0.0, f64::NAN]).is_err());
    }

    /// The guided walk lands where a binary search over the breakpoints does,
    /// for every argument: on, between, near and beyond breakpoints of even
    /// and very uneven axes.
    #[test]
    fn locate_agrees_with_a_binary_search() {
        let searched = |p: &[f64], x: f64| -> (usize, f64) {
            let n = p.len();
            if x.is_nan() || x <= p[0] {
                return (0, 0.0);
            }
            if x >= p[n - 1] {
                return (n - 2, 1.0);
            }
            let i = p.partition_point(|&v| v <= x).clamp(1, n - 1) - 1;
            (i, ((x - p[i]) / (p[i + 1] - p[i])).clamp(0.0, 1.0))
        };
        // a fixed, evenly spread sequence in [0, 1) (fractions of k times the golden ratio)
        let mut k = 0u32;
        let mut uniform = move || {
            k += 1;
            (f64::from(k) * 0.618_033_988_749_894_9).fract()
        };
        for case in 0..200 {
            let n = 2 + case % 40;
            let mut points = vec![-3.0 + 5.0 * uniform()];
            for _ in 1..n {
                // gaps spread over six decades, so buckets hold many breakpoints
                let gap = 10f64.powf(-4.0 + 6.0 * uniform());
                points.push(points[points.len() - 1] + gap);
            }
            let axis = Axis::new(points.clone()).unwrap();
            let (lo, hi) = (points[0], points[n - 1]);
            let mut xs: Vec<f64> = (0..400)
                .map(|_| lo - 0.1 * (hi - lo) + 1.2 * (hi - lo) * uniform())
                .collect();
            for &p in &points {
                xs.extend([p, p.next_up(), p.next_down()]);
            }
            xs.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
            for x in xs {
                let (got, want) = (axis.locate(x), searched(&points, x));
                assert!(
                    got.0 == want.0 && got.1.to_bits() == want.1.to_bits(),
                    "axis {points:?} at {x}: {got:?}, binary search {want:?}"
                );
            }
        }
    }

    #[test]
    fn one_d_interpolates_and_clamps() {
        let t = Table1D::new(vec![0.0, 1.0, 3.0], vec![0.0, 10.0, 30.0]).unwrap();
        assert_eq!(t.eval(0.5), 5.0);
        assert_eq!(t.eval(2.0), 20.0);
        assert_eq!(t.eval(-5.0), 0.0);
        assert_eq!(t.eval(7.0), 30.0);
        assert_eq!(t.eval(f64::NAN), 0.0);
        assert_eq!(t.eval(3.0), 30.0);
    }

    #[test]
    fn two_d_bilinear_and_clamped() {
        let t = Table2D::new(
            vec![0.0, 1.0],
            vec![0.0, 2.0],
            vec![vec![0.0, 2.0], vec![10.0, 12.0]],
        )
        .unwrap();
        assert!((t.eval(0.5, 1.0) - 6.0).abs() < 1e-12);
        assert_eq!(t.eval(-1.0, -1.0), 0.0);
        assert_eq!(t.eval(5.0, 5.0), 12.0);
        assert!(Table2D::new(vec![0.0, 1.0], vec![0.0, 1.0], vec![vec![0.0, 1.0]]).is_err());
        assert!(
            Table2D::new(
                vec![0.0, 1.0],
                vec![0.0, 1.0],
                vec![vec![0.0, 1.0], vec![0.0]]
            )
            .is_err()
        );
    }
}
