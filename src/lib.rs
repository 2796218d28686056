//! Spool's FMI 2.0 co-simulation kit: everything an FMU needs that is not
//! physics. A model implements [`model::Model`] and declares its variables in
//! a [`variables::Var`] table; [`export_fmi2!`] turns a list of models into
//! the C entry points of one shared library.

pub mod declared;
pub mod export;
pub mod ffi;
pub mod instance;
pub mod logger;
pub mod model;
pub mod resources;
pub mod snapshot;
pub mod state_table;
#[cfg(test)]
mod testing;
pub use spool_units as units;
pub mod variables;
