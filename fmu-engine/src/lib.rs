//! Spool's engine FMUs.
