//! Spool's numerics, shared by the physics and the FMUs and knowing neither:
//! the ODE integrator (diffsol's BDF and Tsitouras 5(4) behind one interface, with
//! event location and bit-exact snapshots), the steady-state solvers, the
//! slot for values held over an integration interval, the codec of saved
//! model states, lookup tables, and the reading of JSON maps with errors that
//! name the file and the field.

pub mod held;
pub mod integrator;
pub mod json;
pub mod state_words;
pub mod steady;
pub mod table;
