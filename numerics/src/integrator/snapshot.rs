//! The state an integrator continues from bit for bit (see the module docs of `integrator`).

use super::IntegratorError;
use crate::state_words::{StateReader, StateWriter};

/// Everything needed to continue bit for bit: time, next step size, state and its derivative
/// estimate. The solver's deeper history is deliberately not part of it (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct IntegratorSnapshot {
    pub(super) t: f64,
    pub(super) h: f64,
    pub(super) y: Vec<f64>,
    pub(super) dy: Vec<f64>,
}

impl IntegratorSnapshot {
    /// Identifies the encoding, so a snapshot of another layout is refused, not misread.
    const FORMAT: f64 = 1.0;
    const HEADER: usize = 4;

    pub fn time(&self) -> f64 {
        self.t
    }

    pub fn state(&self) -> &[f64] {
        &self.y
    }

    /// Number of f64s [`Self::to_f64s`] appends.
    pub fn encoded_len(&self) -> usize {
        Self::HEADER + 2 * self.y.len()
    }

    /// Writes the snapshot as `[format, n, t, h, y[0..n], dy[0..n]]` (a model
    /// writes its own state around it).
    pub fn write(&self, w: &mut StateWriter) {
        w.reserve(self.encoded_len());
        w.reals(&[Self::FORMAT, self.y.len() as f64, self.t, self.h]);
        w.reals(&self.y);
        w.reals(&self.dy);
    }

    /// Reads what [`Self::write`] wrote.
    pub fn read(r: &mut StateReader) -> Result<Self, IntegratorError> {
        let bad = IntegratorError::BadSnapshot;
        let format = r.reals(1).map_err(bad)?[0];
        if format != Self::FORMAT {
            return Err(bad(format!("unknown format tag {format}")));
        }
        let n = r.whole(0, u64::from(u32::MAX)).map_err(bad)? as usize;
        let [t, h] = [r.real().map_err(bad)?, r.real().map_err(bad)?];
        if h <= 0.0 {
            return Err(bad(format!("step size {h} is not usable")));
        }
        let mut vector = |what: &str| -> Result<Vec<f64>, IntegratorError> {
            let v = r.reals(n).map_err(bad)?;
            match v.iter().position(|x| !x.is_finite()) {
                Some(i) => Err(bad(format!("value {i} of the {what} is not finite"))),
                None => Ok(v.to_vec()),
            }
        };
        let y = vector("state")?;
        let dy = vector("state derivative")?;
        Ok(Self { t, h, y, dy })
    }

    /// The snapshot alone in `out` (appended).
    pub fn to_f64s(&self, out: &mut Vec<f64>) {
        self.write(&mut StateWriter::new(out));
    }

    /// Decodes exactly what [`Self::to_f64s`] wrote, nothing more.
    pub fn from_f64s(data: &[f64]) -> Result<Self, IntegratorError> {
        let mut r = StateReader::new(data, "the integrator snapshot");
        let snap = Self::read(&mut r)?;
        r.finish().map_err(IntegratorError::BadSnapshot)?;
        Ok(snap)
    }
}
