//! A value held over an integration interval: the caller sets it between
//! advances (inputs at a communication point, a discrete mode switched at an
//! event) and the right-hand side reads it. It lives beside the integrator
//! because the ODE system is shared (`OdeSystem: Sync`) while the caller
//! changes what the equations read.

use std::sync::{Mutex, MutexGuard, PoisonError};

/// The slot: one value behind a lock the right-hand side takes once per
/// evaluation.
#[derive(Debug, Default)]
pub struct Held<T>(Mutex<T>);

impl<T> Held<T> {
    pub fn new(value: T) -> Self {
        Held(Mutex::new(value))
    }

    /// A panic while the lock was held has already failed the step that
    /// caused it, and the value inside is whole (every write is one
    /// assignment), so a poisoned lock is read as is.
    fn lock(&self) -> MutexGuard<'_, T> {
        self.0.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Replaces the held value.
    pub fn set(&self, value: T) {
        *self.lock() = value;
    }

    /// Changes part of the held value.
    pub fn update<R>(&self, f: impl FnOnce(&mut T) -> R) -> R {
        f(&mut self.lock())
    }
}

impl<T: Copy> Held<T> {
    /// A copy of the held value.
    pub fn get(&self) -> T {
        *self.lock()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holds_what_was_set_and_survives_a_panic_while_locked() {
        let h = Held::new((1.0, 2.0));
        h.set((3.0, 4.0));
        h.update(|v| v.1 = 5.0);
        assert_eq!(h.get(), (3.0, 5.0));
        let _ = std::panic::catch_unwind(|| h.update(|_| panic!("inside")));
        assert_eq!(h.get(), (3.0, 5.0));
    }
}
