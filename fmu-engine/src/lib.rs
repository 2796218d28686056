//! Spool's engine FMUs: the models, the components they share, and the FMI
//! exports of the one shared library that carries them (an instance is matched
//! to its model by the GUID in its modelDescription.xml).

pub mod diesel_engine;
pub mod engine_fmu;
pub mod engine_port;
pub mod gas_engine;
pub mod load_estimated;
pub mod simplified_diesel;

use spool_fmi::model::{Model, ModelInfo};

spool_fmi::export_fmi2!(
    crate::simplified_diesel::SimplifiedDiesel,
    crate::diesel_engine::DieselEngine,
    crate::gas_engine::GasEngine,
);

/// The models this library carries, for packaging.
pub fn models() -> Vec<&'static ModelInfo> {
    vec![
        simplified_diesel::SimplifiedDiesel::info(),
        diesel_engine::DieselEngine::info(),
        gas_engine::GasEngine::info(),
    ]
}

#[cfg(test)]
mod tests {
    /// A table that fails the kit's checks (a value reference used twice, a
    /// start outside its range) is a bug in the model's source.
    #[test]
    fn every_variable_table_is_valid() {
        for info in super::models() {
            info.table().unwrap();
        }
    }
}
