//! The variable table: each model declares every variable once, here, and the
//! kit derives value handling, range checks, `modelDescription.xml` and the
//! FMU documentation from it.

use crate::units::{DIMENSIONLESS, Unit};

/// Handle of a Real variable: its value reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RealVar(pub u32);
/// Handle of an Integer variable: its value reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct IntVar(pub u32);
/// Handle of a Boolean variable: its value reference.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoolVar(pub u32);

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Causality {
    Parameter,
    /// A parameter the model computes from the others at initialization
    /// (FMI 2.0 `calculatedParameter`): readable, never set.
    CalculatedParameter,
    Input,
    Output,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Variability {
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

/// One variable of a model, with everything FMI and the documentation need.
#[derive(Debug, Clone, Copy)]
pub struct Var {
    pub name: &'static str,
    pub vr: u32,
    pub ty: VarType,
    pub causality: Causality,
    pub variability: Variability,
    pub description: &'static str,
    pub unit: Unit,
    /// Preferred display unit (one of `unit.display`), if any.
    pub display_unit: Option<&'static str>,
    /// Start value (Booleans: 0 or 1). Outputs carry none in the XML
    /// (`initial="calculated"`); the kit still uses it until initialization.
    pub start: f64,
    pub min: f64,
    pub max: f64,
    /// Inputs this output depends on directly (no state in between).
    pub depends_on: &'static [&'static str],
    /// The inputs and parameters this output's value at the steady start
    /// depends on (`ModelStructure/InitialUnknowns`); `None`: all of them.
    pub initial_depends_on: Option<&'static [&'static str]>,
}

const fn base(name: &'static str, vr: u32, ty: VarType, description: &'static str) -> Var {
    Var {
        name,
        vr,
        ty,
        causality: Causality::Output,
        variability: Variability::Continuous,
        description,
        unit: DIMENSIONLESS,
        display_unit: None,
        start: 0.0,
        min: f64::NEG_INFINITY,
        max: f64::INFINITY,
        depends_on: &[],
        initial_depends_on: None,
    }
}

impl Var {
    pub const fn real(v: RealVar, name: &'static str, description: &'static str) -> Var {
        base(name, v.0, VarType::Real, description)
    }
    pub const fn integer(v: IntVar, name: &'static str, description: &'static str) -> Var {
        Var {
            variability: Variability::Discrete,
            ..base(name, v.0, VarType::Integer, description)
        }
    }
    pub const fn boolean(v: BoolVar, name: &'static str, description: &'static str) -> Var {
        Var {
            variability: Variability::Discrete,
            min: 0.0,
            max: 1.0,
            ..base(name, v.0, VarType::Boolean, description)
        }
    }
    pub const fn input(self) -> Var {
        Var {
            causality: Causality::Input,
            ..self
        }
    }
    pub const fn output(self) -> Var {
        Var {
            causality: Causality::Output,
            ..self
        }
    }
    /// A parameter fixed once the FMU is initialized (structural).
    pub const fn fixed(self) -> Var {
        Var {
            causality: Causality::Parameter,
            variability: Variability::Fixed,
            ..self
        }
    }
    /// A parameter the model computes at initialization from the fixed
    /// parameters (`calculatedParameter`, `initial="calculated"`).
    pub const fn calculated(self) -> Var {
        Var {
            causality: Causality::CalculatedParameter,
            variability: Variability::Fixed,
            ..self
        }
    }
    /// A parameter users may change between communication steps.
    pub const fn tunable(self) -> Var {
        Var {
            causality: Causality::Parameter,
            variability: Variability::Tunable,
            ..self
        }
    }
    pub const fn unit(self, unit: Unit) -> Var {
        Var { unit, ..self }
    }
    pub const fn display(self, display_unit: &'static str) -> Var {
        Var {
            display_unit: Some(display_unit),
            ..self
        }
    }
    pub const fn start(self, start: f64) -> Var {
        Var { start, ..self }
    }
    pub const fn range(self, min: f64, max: f64) -> Var {
        Var { min, max, ..self }
    }
    pub const fn depends_on(self, inputs: &'static [&'static str]) -> Var {
        Var {
            depends_on: inputs,
            ..self
        }
    }

    /// Declares what the output's steady-start value depends on; without
    /// it, every input and parameter. A loop-solving host reads this to
    /// see which initial outputs form an algebraic loop with its inputs.
    pub const fn initially_depends_on(self, knowns: &'static [&'static str]) -> Var {
        Var {
            initial_depends_on: Some(knowns),
            ..self
        }
    }

    /// Whether the model computes its value (an output or a calculated
    /// parameter: `initial="calculated"`, listed in `InitialUnknowns`).
    pub fn is_calculated(&self) -> bool {
        matches!(
            self.causality,
            Causality::Output | Causality::CalculatedParameter
        )
    }

    /// Whether the host gives its value (an input or a parameter: a known of
    /// the initialization).
    pub fn is_known(&self) -> bool {
        matches!(self.causality, Causality::Input | Causality::Parameter)
    }

    /// Whether the host may set this variable in the given phase.
    pub fn settable(&self, phase: SetPhase) -> bool {
        match (self.causality, phase) {
            (Causality::Output | Causality::CalculatedParameter, _) => false,
            (Causality::Input, _) => true,
            (Causality::Parameter, SetPhase::BeforeInitialization) => true,
            (Causality::Parameter, SetPhase::Running) => self.variability == Variability::Tunable,
        }
    }

    /// The allowed range as text for error messages, in SI and display units.
    pub fn range_text(&self) -> String {
        let mut s = format!("[{}, {}] {}", self.min, self.max, self.unit.name);
        if let Some(d) = self
            .display_unit
            .and_then(|n| self.unit.display.iter().find(|d| d.name == n))
        {
            s.push_str(&format!(
                " ([{:.6}, {:.6}] {})",
                d.factor * self.min + d.offset,
                d.factor * self.max + d.offset,
                d.name
            ));
        }
        s
    }
}

/// When a set happens: before `fmi2ExitInitializationMode` every non-output
/// is settable; afterwards only inputs and tunable parameters.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SetPhase {
    BeforeInitialization,
    Running,
}

/// A model's variables, indexed by type and value reference.
#[derive(Debug)]
pub struct VarTable {
    pub vars: &'static [Var],
    reals: Vec<usize>,
    integers: Vec<usize>,
    booleans: Vec<usize>,
}

impl VarTable {
    /// Indexes the table and checks it: dense value references per type,
    /// unique names, start values inside their range, known display units,
    /// dependencies naming inputs.
    pub fn new(vars: &'static [Var]) -> Result<VarTable, String> {
        let mut t = VarTable {
            vars,
            reals: Vec::new(),
            integers: Vec::new(),
            booleans: Vec::new(),
        };
        for (i, v) in vars.iter().enumerate() {
            let list = match v.ty {
                VarType::Real => &mut t.reals,
                VarType::Integer => &mut t.integers,
                VarType::Boolean => &mut t.booleans,
            };
            if v.vr as usize != list.len() {
                return Err(format!(
                    "variable {}: value reference {} is not the next free one ({}) of its type",
                    v.name,
                    v.vr,
                    list.len()
                ));
            }
            list.push(i);
            if vars[..i].iter().any(|w| w.name == v.name) {
                return Err(format!("variable {} is declared twice", v.name));
            }
            if !(v.min <= v.start && v.start <= v.max) {
                return Err(format!(
                    "variable {}: start {} outside {}",
                    v.name,
                    v.start,
                    v.range_text()
                ));
            }
            if let Some(d) = v.display_unit
                && !v.unit.display.iter().any(|u| u.name == d)
            {
                return Err(format!(
                    "variable {}: display unit {d} is not declared for {}",
                    v.name, v.unit.name
                ));
            }
            for dep in v.depends_on {
                if !vars
                    .iter()
                    .any(|w| w.name == *dep && w.causality == Causality::Input)
                {
                    return Err(format!(
                        "variable {}: dependency {dep} is not an input",
                        v.name
                    ));
                }
            }
            for dep in v.initial_depends_on.unwrap_or(&[]) {
                if !v.is_calculated() || !vars.iter().any(|w| w.name == *dep && w.is_known()) {
                    return Err(format!(
                        "variable {}: initial dependency {dep} is not an input or parameter of an output",
                        v.name
                    ));
                }
            }
        }
        Ok(t)
    }

    pub fn get(&self, ty: VarType, vr: u32) -> Option<&'static Var> {
        let list = match ty {
            VarType::Real => &self.reals,
            VarType::Integer => &self.integers,
            VarType::Boolean => &self.booleans,
        };
        list.get(vr as usize).map(|&i| &self.vars[i])
    }

    pub fn count(&self, ty: VarType) -> usize {
        match ty {
            VarType::Real => self.reals.len(),
            VarType::Integer => self.integers.len(),
            VarType::Boolean => self.booleans.len(),
        }
    }

    /// Fresh values holding every variable's start value.
    pub fn start_values(&self) -> Values {
        let pick = |list: &Vec<usize>| list.iter().map(|&i| self.vars[i].start).collect::<Vec<_>>();
        Values {
            reals: pick(&self.reals),
            integers: pick(&self.integers).into_iter().map(|x| x as i32).collect(),
            booleans: pick(&self.booleans).into_iter().map(|x| x != 0.0).collect(),
        }
    }

    /// Unique id of this model's interface, shared by the binary and its
    /// `modelDescription.xml`: a hash of the identifier and the variable table.
    pub fn guid(&self, model_identifier: &str) -> String {
        let mut text = String::from(model_identifier);
        for v in self.vars {
            text.push_str(&format!(
                "|{}:{:?}:{}:{:?}:{:?}:{}:{}",
                v.name, v.ty, v.vr, v.causality, v.variability, v.unit.name, v.start
            ));
        }
        let a = fnv1a(text.as_bytes(), 0xcbf2_9ce4_8422_2325);
        let b = fnv1a(text.as_bytes(), 0x8422_2325_cbf2_9ce4);
        format!(
            "{{{:08x}-{:04x}-{:04x}-{:04x}-{:012x}}}",
            a >> 32,
            (a >> 16) & 0xffff,
            a & 0xffff,
            b >> 48,
            b & 0xffff_ffff_ffff
        )
    }
}

/// FNV-1a: only to derive a stable GUID from text; not a checksum of data.
fn fnv1a(bytes: &[u8], seed: u64) -> u64 {
    bytes.iter().fold(seed, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// The current value of every variable, by type and value reference.
#[derive(Debug, Clone, PartialEq)]
pub struct Values {
    pub reals: Vec<f64>,
    pub integers: Vec<i32>,
    pub booleans: Vec<bool>,
}

impl Values {
    pub fn real(&self, v: RealVar) -> f64 {
        self.reals[v.0 as usize]
    }
    pub fn set_real(&mut self, v: RealVar, x: f64) {
        self.reals[v.0 as usize] = x;
    }
    pub fn integer(&self, v: IntVar) -> i32 {
        self.integers[v.0 as usize]
    }
    pub fn set_integer(&mut self, v: IntVar, x: i32) {
        self.integers[v.0 as usize] = x;
    }
    pub fn boolean(&self, v: BoolVar) -> bool {
        self.booleans[v.0 as usize]
    }
    pub fn set_boolean(&mut self, v: BoolVar, x: bool) {
        self.booleans[v.0 as usize] = x;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::RAD_PER_S;

    const A: RealVar = RealVar(0);
    const B: RealVar = RealVar(1);
    static GOOD: &[Var] = &[
        Var::real(A, "a", "an input")
            .input()
            .unit(RAD_PER_S)
            .display("rpm")
            .start(1.0)
            .range(0.0, 2.0),
        Var::real(B, "b", "an output").depends_on(&["a"]),
    ];

    #[test]
    fn table_indexes_by_type_and_reference() {
        let t = VarTable::new(GOOD).unwrap();
        assert_eq!(t.get(VarType::Real, 1).unwrap().name, "b");
        assert!(t.get(VarType::Real, 2).is_none());
        assert!(t.get(VarType::Integer, 0).is_none());
        assert_eq!(t.start_values().reals, vec![1.0, 0.0]);
    }

    #[test]
    fn table_rejects_gaps_duplicates_and_bad_starts() {
        static GAP: &[Var] = &[Var::real(RealVar(1), "a", "")];
        static DUP: &[Var] = &[Var::real(A, "a", ""), Var::real(B, "a", "")];
        static START: &[Var] = &[Var::real(A, "a", "").start(5.0).range(0.0, 1.0)];
        static DEP: &[Var] = &[Var::real(A, "a", "").depends_on(&["zz"])];
        static INIT_DEP: &[Var] = &[
            Var::real(A, "a", "").input(),
            Var::real(B, "b", "").initially_depends_on(&["b"]),
        ];
        assert!(VarTable::new(GAP).unwrap_err().contains("next free"));
        assert!(VarTable::new(DUP).unwrap_err().contains("twice"));
        assert!(VarTable::new(START).unwrap_err().contains("outside"));
        assert!(VarTable::new(DEP).unwrap_err().contains("not an input"));
        assert!(
            VarTable::new(INIT_DEP)
                .unwrap_err()
                .contains("initial dependency b")
        );
    }

    #[test]
    fn guid_is_stable_and_changes_with_the_table() {
        let t = VarTable::new(GOOD).unwrap();
        let g = t.guid("M");
        assert_eq!(g, t.guid("M"));
        assert_ne!(g, t.guid("N"));
        assert_eq!(g.len(), 38);
    }

    #[test]
    fn settable_follows_causality_and_phase() {
        let p = Var::real(A, "p", "").fixed();
        let q = Var::real(A, "q", "").tunable();
        assert!(p.settable(SetPhase::BeforeInitialization));
        assert!(!p.settable(SetPhase::Running));
        assert!(q.settable(SetPhase::Running));
        assert!(!GOOD[1].settable(SetPhase::BeforeInitialization));
    }

    #[test]
    fn range_text_shows_display_units() {
        assert!(GOOD[0].range_text().contains("rpm"));
    }
}
