//! A variable declared once, with where the model reads or writes it: its
//! value reference, description, unit and range (the [`Var`]) and the field
//! of the model's parameter set it fills or the field of the model's result
//! it shows. Adding a parameter or an output is then one row of a table;
//! the kit derives the variable table, the reading of the parameters and the
//! writing of the outputs from it.

use crate::variables::{BoolVar, IntVar, RealVar, Values, Var, VarType};

/// Where the model meets a variable. `P` is the model's parameter set, `O`
/// what it computes at a state.
pub enum Access<P, O> {
    /// Read or written by the adapter around the model (a port's variables,
    /// a switch that picks the parameter set), through its value reference.
    Adapter,
    /// A parameter that fills a field of `P` when the model is built.
    Param(fn(&mut P, f64)),
    /// An output that shows a field of `O`.
    Output(fn(&O) -> f64),
}

/// One row of a model's table.
pub struct Declared<P, O> {
    pub var: Var,
    pub access: Access<P, O>,
}

impl<P, O> Declared<P, O> {
    pub const fn adapter(var: Var) -> Self {
        Declared {
            var,
            access: Access::Adapter,
        }
    }

    pub const fn param(var: Var, fill: fn(&mut P, f64)) -> Self {
        Declared {
            var,
            access: Access::Param(fill),
        }
    }

    pub const fn output(var: Var, show: fn(&O) -> f64) -> Self {
        Declared {
            var,
            access: Access::Output(show),
        }
    }
}

/// The variables of a table, in its order, for [`crate::model::ModelInfo`]:
/// `static VARIABLES: [Var; TABLE.len()] = declared::variables(TABLE);`.
pub const fn variables<P, O, const N: usize>(table: &[Declared<P, O>]) -> [Var; N] {
    assert!(table.len() == N, "the array length must be the table's");
    let mut out = [PLACEHOLDER; N];
    let mut i = 0;
    while i < N {
        out[i] = table[i].var;
        i += 1;
    }
    out
}

const PLACEHOLDER: Var = Var::real(RealVar(u32::MAX), "", "");

/// A variable's value as a number (an Integer as is, a Boolean as 0 or 1).
fn value(values: &Values, v: &Var) -> f64 {
    match v.ty {
        VarType::Real => values.real(RealVar(v.vr)),
        VarType::Integer => f64::from(values.integer(IntVar(v.vr))),
        VarType::Boolean => f64::from(u8::from(values.boolean(BoolVar(v.vr)))),
    }
}

/// Fills `params` from every parameter of the table.
pub fn read_params<P, O>(table: &[Declared<P, O>], values: &Values, params: &mut P) {
    for d in table {
        if let Access::Param(fill) = d.access {
            fill(params, value(values, &d.var));
        }
    }
}

/// Writes every output of the table from `result` (a Boolean is true where
/// the number is not 0; an Integer is rounded).
pub fn write_outputs<P, O>(table: &[Declared<P, O>], result: &O, values: &mut Values) {
    for d in table {
        if let Access::Output(show) = d.access {
            let x = show(result);
            match d.var.ty {
                VarType::Real => values.set_real(RealVar(d.var.vr), x),
                VarType::Integer => values.set_integer(IntVar(d.var.vr), x.round() as i32),
                VarType::Boolean => values.set_boolean(BoolVar(d.var.vr), x != 0.0),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::variables::VarTable;

    #[derive(Default)]
    struct Params {
        gain: f64,
        stages: u32,
    }
    struct Result {
        y: f64,
        on: bool,
    }

    const TABLE: &[Declared<Params, Result>] = &[
        Declared::param(Var::real(RealVar(0), "gain", "g").fixed(), |p, x| {
            p.gain = x
        }),
        Declared::output(Var::real(RealVar(1), "y", "y").output(), |r| r.y),
        Declared::param(
            Var::integer(IntVar(0), "stages", "n")
                .fixed()
                .start(1.0)
                .range(1.0, 2.0),
            |p, x| p.stages = x as u32,
        ),
        Declared::output(Var::boolean(BoolVar(0), "on", "b").output(), |r| {
            f64::from(u8::from(r.on))
        }),
        Declared::adapter(Var::real(RealVar(2), "u", "u").input()),
    ];
    static VARIABLES: [Var; TABLE.len()] = variables(TABLE);

    #[test]
    fn one_row_declares_reads_and_writes_a_variable() {
        let table = VarTable::new(&VARIABLES).unwrap();
        assert_eq!(
            VARIABLES.map(|v| v.name),
            ["gain", "y", "stages", "on", "u"]
        );
        let mut values = table.start_values();
        values.set_real(RealVar(0), 2.5);
        values.set_integer(IntVar(0), 2);
        let mut p = Params::default();
        read_params(TABLE, &values, &mut p);
        assert_eq!((p.gain, p.stages), (2.5, 2));
        write_outputs(TABLE, &Result { y: -1.0, on: true }, &mut values);
        assert_eq!(values.real(RealVar(1)), -1.0);
        assert!(values.boolean(BoolVar(0)));
        assert_eq!(values.real(RealVar(2)), 0.0);
    }
}
