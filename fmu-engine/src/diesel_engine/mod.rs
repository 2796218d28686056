//! The two-stage turbocharged state-based diesel of dissertation chapter 2.
//! `plant` holds the equations (components wired into a state vector).

pub mod plant;
pub use plant::*;
