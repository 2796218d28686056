//! Which FMI 2.0 co-simulation call is allowed in which state (the standard's
//! state machine, section 4.2.4), as one declarative table.

/// The states of a co-simulation instance that a Spool FMU can be in.
/// (Spool steps synchronously, so `StepInProgress` and `StepCanceled` never occur.)
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
}

/// The calls whose legality depends on the state.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Call {
    SetDebugLogging,
    SetupExperiment,
    EnterInitializationMode,
    ExitInitializationMode,
    Terminate,
    Reset,
    Get,
    Set,
    GetFmuState,
    SetFmuState,
    SerializeFmuState,
    GetDirectionalDerivative,
    SetRealInputDerivatives,
    GetRealOutputDerivatives,
    DoStep,
    CancelStep,
    GetStatus,
}

use State::*;

const ALL: &[State] = &[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
];
const AFTER_INIT: &[State] = &[
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
];

/// The table: a call is legal in exactly the listed states.
const TABLE: &[(Call, &[State])] = &[
    (Call::SetDebugLogging, ALL),
    (Call::SetupExperiment, &[Instantiated]),
    (Call::EnterInitializationMode, &[Instantiated]),
    (Call::ExitInitializationMode, &[InitializationMode]),
    (Call::Terminate, &[StepComplete, StepFailed]),
    (Call::Reset, ALL),
    (Call::Get, AFTER_INIT),
    (Call::Set, &[Instantiated, InitializationMode, StepComplete]),
    (Call::GetFmuState, ALL),
    (Call::SetFmuState, ALL),
    (Call::SerializeFmuState, ALL),
    (Call::GetDirectionalDerivative, AFTER_INIT),
    (
        Call::SetRealInputDerivatives,
        &[Instantiated, InitializationMode, StepComplete],
    ),
    (
        Call::GetRealOutputDerivatives,
        &[StepComplete, StepFailed, Terminated, Error],
    ),
    (Call::DoStep, &[StepComplete]),
    (Call::CancelStep, &[]),
    (Call::GetStatus, &[StepComplete, StepFailed, Terminated]),
];

/// Whether `call` is legal in `state`.
pub fn allowed(call: Call, state: State) -> bool {
    TABLE
        .iter()
        .find(|(c, _)| *c == call)
        .is_some_and(|(_, states)| states.contains(&state))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_call_has_one_row() {
        let calls = [
            Call::SetDebugLogging,
            Call::SetupExperiment,
            Call::EnterInitializationMode,
            Call::ExitInitializationMode,
            Call::Terminate,
            Call::Reset,
            Call::Get,
            Call::Set,
            Call::GetFmuState,
            Call::SetFmuState,
            Call::SerializeFmuState,
            Call::GetDirectionalDerivative,
            Call::SetRealInputDerivatives,
            Call::GetRealOutputDerivatives,
            Call::DoStep,
            Call::CancelStep,
            Call::GetStatus,
        ];
        for c in calls {
            assert_eq!(TABLE.iter().filter(|(k, _)| *k == c).count(), 1, "{c:?}");
        }
    }

    #[test]
    fn the_standard_sequence_is_legal_and_shortcuts_are_not() {
        assert!(allowed(Call::SetupExperiment, Instantiated));
        assert!(allowed(Call::Set, Instantiated));
        assert!(!allowed(Call::Get, Instantiated));
        assert!(!allowed(Call::DoStep, Instantiated));
        assert!(!allowed(Call::DoStep, InitializationMode));
        assert!(allowed(Call::DoStep, StepComplete));
        assert!(!allowed(Call::DoStep, Terminated));
        assert!(!allowed(Call::ExitInitializationMode, StepComplete));
        assert!(!allowed(Call::Set, Terminated));
        assert!(allowed(Call::Get, Error));
        assert!(allowed(Call::SetFmuState, Error));
        assert!(!allowed(Call::CancelStep, StepComplete));
    }
}
