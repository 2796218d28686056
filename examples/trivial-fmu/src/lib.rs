//! `Trivial`: the smallest complete FMU on the Spool kit, and the one the
//! benchmarks run beside the engines to measure a host's own per-step
//! overhead (SPEC section 7). Its step copies its input to its output. A new
//! model has the same parts: one table declaring each variable once with
//! where the model reads or writes it (`spool_fmi::declared`), a `ModelInfo`,
//! `impl Model`, the export macro and `models()` for packaging (listed in
//! `xtask`).

use std::path::Path;

use spool_fmi::declared::{self, Declared};
use spool_fmi::logger::Logger;
use spool_fmi::model::{Model, ModelInfo, StepError};
use spool_fmi::units::DIMENSIONLESS;
use spool_fmi::variables::{RealVar, Values, Var};

/// The input, read by the model itself.
const U: RealVar = RealVar(0);

/// No parameters; the result of a step is the value of `y`.
type Row = Declared<(), f64>;

const TABLE: &[Row] = &[
    Row::adapter(
        Var::real(U, "u", "input, copied to y")
            .input()
            .unit(DIMENSIONLESS)
            .start(0.0),
    ),
    Row::output(
        Var::real(RealVar(1), "y", "the input of the last step")
            .output()
            .unit(DIMENSIONLESS),
        |y| *y,
    ),
];

static VARIABLES: [Var; TABLE.len()] = declared::variables(TABLE);

static INFO: ModelInfo = ModelInfo {
    identifier: "Trivial",
    description: "do-nothing FMU measuring a host's per-step overhead",
    documentation: "<p>Copies <code>u</code> to <code>y</code> at every step; used by <code>make bench</code>.</p>",
    variables: &VARIABLES,
    resources: &[],
    default_start: 0.0,
    default_stop: 1.0,
    default_step: 0.001,
};

pub struct Trivial;

impl Model for Trivial {
    fn info() -> &'static ModelInfo {
        &INFO
    }
    fn instantiate(_: &Path, _: &Values) -> Result<Self, String> {
        Ok(Trivial)
    }
    fn initialize(&mut self, _: f64, v: &mut Values, _: &Logger) -> Result<(), String> {
        declared::write_outputs(TABLE, &v.real(U), v);
        Ok(())
    }
    fn do_step(&mut self, _: f64, _: f64, v: &mut Values, _: &Logger) -> Result<(), StepError> {
        declared::write_outputs(TABLE, &v.real(U), v);
        Ok(())
    }
    fn save(&self, _: &mut Vec<f64>) {}
    fn restore(&mut self, _: &[f64], _: &Values) -> Result<(), String> {
        Ok(())
    }
}

spool_fmi::export_fmi2!(crate::Trivial);

/// The models this library carries, for packaging.
pub fn models() -> Vec<&'static ModelInfo> {
    vec![Trivial::info()]
}
