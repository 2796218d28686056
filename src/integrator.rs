//! Placeholder: the adapter over diffsol is being written.
