//! A model's variable table turned into `modelDescription.xml` (FMI 2.0,
//! co-simulation) and `documentation/index.html`, so that neither is written
//! by hand and both always agree with the binary.

pub mod equations;
mod html;
mod xml;

pub use html::documentation_html;
pub use xml::model_description_xml;

use spool_fmi::units::Unit;
use spool_fmi::variables::Var;

/// The distinct units a model's variables use, in first-use order.
pub(crate) fn units_of(vars: &[Var]) -> Vec<Unit> {
    let mut out: Vec<Unit> = Vec::new();
    for v in vars {
        if v.ty == spool_fmi::variables::VarType::Real && !out.iter().any(|u| u.name == v.unit.name)
        {
            out.push(v.unit);
        }
    }
    out
}

/// The indices of the knowns `output`'s initial value depends on: those it
/// declares, or every input and parameter (the steady start is solved from
/// all of them).
pub(crate) fn knowns(vars: &[Var], output: &Var) -> Vec<usize> {
    vars.iter()
        .enumerate()
        .filter(|(_, v)| {
            v.is_known()
                && output
                    .initial_depends_on
                    .is_none_or(|d| d.contains(&v.name))
        })
        .map(|(i, _)| i + 1)
        .collect()
}
