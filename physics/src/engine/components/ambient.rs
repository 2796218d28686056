//! Ambient: the infinite chamber of Appendix I, section 8.1: a source and sink
//! of gas at fixed pressure and temperature.

use serde::{Deserialize, Serialize};

/// An infinite volume at constant pressure and temperature (section 8.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Ambient {
    /// Pressure, Pa.
    pub pressure: f64,
    /// Temperature, K.
    pub temperature: f64,
}

impl Ambient {
    /// ISO 3046 / SAE J1349 standard reference conditions: 100 kPa, 298 K
    /// (the reference the QSK50 data sheets are quoted at).
    pub const ISO: Ambient = Ambient {
        pressure: 100_000.0,
        temperature: 298.0,
    };
}

impl Default for Ambient {
    fn default() -> Self {
        Ambient::ISO
    }
}
