//! What a model provides to the kit: its description and its equations'
//! life cycle. A model knows nothing about FMI calls.

use crate::logger::Logger;
use crate::variables::{Values, Var, VarTable};
use std::path::Path;

/// The static description of a model: what `modelDescription.xml` and the
/// documentation are generated from.
pub struct ModelInfo {
    pub identifier: &'static str,
    /// One line for `modelDescription.xml`.
    pub description: &'static str,
    /// Longer documentation (HTML paragraphs): sources, calibration. The
    /// equations are written once per component in
    /// `spool_model_description::equations`.
    pub documentation: &'static str,
    pub variables: &'static [Var],
    /// Files under `resources/` the model reads at instantiation, with the
    /// folder in the repository that holds them.
    pub resources: &'static [&'static str],
    pub default_start: f64,
    pub default_stop: f64,
    pub default_step: f64,
}

impl ModelInfo {
    /// The indexed variable table (built per instance: the kit keeps no
    /// global state). A table that fails its checks is a bug in the model's
    /// source, caught by every model's unit test.
    pub fn table(&self) -> Result<VarTable, String> {
        VarTable::new(self.variables).map_err(|e| format!("model {}: {e}", self.identifier))
    }

    pub fn guid(&self) -> Result<String, String> {
        Ok(self.table()?.guid(self.identifier))
    }
}

/// Why a model's step did not complete, as the FMI status it maps onto.
#[derive(Debug, Clone, PartialEq)]
pub enum StepError {
    /// The request cannot be met or the model is broken: `fmi2Error`, and
    /// the instance is unusable (the message says why).
    Failed(String),
    /// The step stopped short of its end at `reached` with the instance still
    /// valid there (its state and outputs are those at `reached`):
    /// `fmi2Discard`, with `fmi2LastSuccessfulTime` = `reached`. The host may
    /// read the outputs, restore a saved state and retry with a shorter step,
    /// or terminate.
    Discarded { reached: f64, message: String },
}

impl StepError {
    /// A step that stopped: `Discarded` at `reached` when the model is still
    /// valid there, else `Failed`.
    pub fn stopped(reached: Option<f64>, message: String) -> Self {
        match reached {
            Some(reached) => StepError::Discarded { reached, message },
            None => StepError::Failed(message),
        }
    }
}

impl From<String> for StepError {
    fn from(message: String) -> Self {
        StepError::Failed(message)
    }
}

impl From<&str> for StepError {
    fn from(message: &str) -> Self {
        StepError::Failed(message.to_string())
    }
}

/// A co-simulation model. The kit validates every value before the model sees
/// it (types, ranges, finiteness, causality), so a model only does physics.
pub trait Model: Send + 'static {
    fn info() -> &'static ModelInfo
    where
        Self: Sized;

    /// Reads the model's maps from `resources`; `start` holds the start values.
    fn instantiate(resources: &Path, start: &Values) -> Result<Self, String>
    where
        Self: Sized;

    /// The host's relative tolerance from `fmi2SetupExperiment` (checked by
    /// the kit; None: the host gave none), before the model's solver is
    /// built: a model with one takes it instead of its own
    /// (`IntegratorOptions::at_tolerance`). FMI lets a co-simulation FMU
    /// ignore it, as a model without a solver does.
    fn use_tolerance(&mut self, _tolerance: Option<f64>) {}

    /// Solves for the steady operating point at the current inputs and
    /// parameters (every state, controller integrators included) and writes
    /// the outputs. An infeasible point is an error that says why.
    fn initialize(&mut self, time: f64, values: &mut Values, log: &Logger) -> Result<(), String>;

    /// Refuses values that each lie in their range but that the model cannot
    /// run with together (a flow on a pump port not in use), with a message
    /// that says which and why. The kit asks at `fmi2ExitInitializationMode`
    /// and before every step, not on a read in initialization mode: a host
    /// may still be setting values there, in any order.
    fn check_values(&self, _values: &Values) -> Result<(), String> {
        Ok(())
    }

    /// Advances from `time` to `end` with inputs held, then writes the outputs.
    fn do_step(
        &mut self,
        time: f64,
        end: f64,
        values: &mut Values,
        log: &Logger,
    ) -> Result<(), StepError>;

    /// Recomputes the outputs at the current state after the host set
    /// inputs between steps (outputs that depend directly on an input, as
    /// declared in `ModelStructure`, must show the new input at once). The kit
    /// calls it lazily, before the first get after a set.
    fn refresh_outputs(&mut self, _values: &mut Values) -> Result<(), String> {
        Ok(())
    }

    /// Appends everything needed to continue bit for bit.
    fn save(&self, out: &mut Vec<f64>);

    /// Restores from what `save` wrote; `values` are the restored variables.
    fn restore(&mut self, data: &[f64], values: &Values) -> Result<(), String>;
}
