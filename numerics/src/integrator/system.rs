//! What a model hands the integrator: its equations and event functions.

/// A set of first-order ODEs. The right-hand side reads only `&self`: whatever a model changes
/// between communication steps (inputs, held discrete values, delay-line history) lives behind
/// interior mutability the model owns (atomics or a Mutex), so the system must be Send + Sync.
pub trait OdeSystem: Send + Sync + 'static {
    fn dim(&self) -> usize;
    fn rhs(&self, t: f64, y: &[f64], dy: &mut [f64]);

    /// Number of event functions (see [`Self::events`]); none by default.
    fn event_count(&self) -> usize {
        0
    }

    /// Event functions g_k(t, y), k < [`Self::event_count`]: an event is where one of them
    /// changes sign. [`Integrator::advance_to_event`] stops there, located on the solver's
    /// interpolant, so that a model can switch a discrete mode and restart.
    fn events(&self, _t: f64, _y: &[f64], _g: &mut [f64]) {}

    /// Called after every accepted internal step (and at a located event),
    /// before the caller's `on_step`: a system with memory (a delay line)
    /// records its history here.
    fn accepted(&self, _t: f64, _y: &[f64]) {}
}

/// Where [`Integrator::advance_to_event`] stopped: event function `index` changed sign at `t`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Event {
    pub t: f64,
    pub index: usize,
}
