//! The state an integrator continues from bit for bit (see the module docs of `integrator`).

use super::IntegratorError;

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

    /// Appends the snapshot to `out` (it does not clear it, so a model can append its own
    /// state around it): `[format, n, t, h, y[0..n], dy[0..n]]`.
    pub fn to_f64s(&self, out: &mut Vec<f64>) {
        out.reserve(self.encoded_len());
        out.extend_from_slice(&[Self::FORMAT, self.y.len() as f64, self.t, self.h]);
        out.extend_from_slice(&self.y);
        out.extend_from_slice(&self.dy);
    }

    /// Decodes exactly what [`Self::to_f64s`] wrote; use [`Self::encoded_len_at`] to find where
    /// it ends inside a longer buffer.
    pub fn from_f64s(data: &[f64]) -> Result<Self, IntegratorError> {
        let len = Self::encoded_len_at(data)?;
        if data.len() != len {
            return Err(IntegratorError::BadSnapshot(format!(
                "expected {len} values, got {}",
                data.len()
            )));
        }
        let n = (len - Self::HEADER) / 2;
        let (t, h) = (data[2], data[3]);
        let y = data[Self::HEADER..Self::HEADER + n].to_vec();
        let dy = data[Self::HEADER + n..].to_vec();
        if !(t.is_finite() && h > 0.0 && h.is_finite()) {
            return Err(IntegratorError::BadSnapshot(format!(
                "time {t} or step size {h} is not usable"
            )));
        }
        if let Some(i) = y.iter().chain(&dy).position(|v| !v.is_finite()) {
            return Err(IntegratorError::BadSnapshot(format!(
                "value {i} of the state is not finite"
            )));
        }
        Ok(Self { t, h, y, dy })
    }

    /// The length of the snapshot encoded at the start of `data`, read from its header.
    pub fn encoded_len_at(data: &[f64]) -> Result<usize, IntegratorError> {
        if data.len() < Self::HEADER {
            return Err(IntegratorError::BadSnapshot(format!(
                "{} values are too few for a header",
                data.len()
            )));
        }
        if data[0] != Self::FORMAT {
            return Err(IntegratorError::BadSnapshot(format!(
                "unknown format tag {}",
                data[0]
            )));
        }
        let n = data[1];
        if !(n >= 0.0 && n.fract() == 0.0 && n < (1u64 << 32) as f64) {
            return Err(IntegratorError::BadSnapshot(format!(
                "state count {n} is not a count"
            )));
        }
        Ok(Self::HEADER + 2 * n as usize)
    }
}
