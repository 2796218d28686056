//! Spool's FMI 2.0 co-simulation kit: everything an FMU needs that is not
//! physics. A model implements [`model::Model`]; the [`export_fmi2!`] macro
//! turns a list of models into the C entry points of one shared library.

pub mod integrator;
