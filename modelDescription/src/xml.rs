//! `modelDescription.xml` for FMI 2.0 co-simulation.

use std::io::Cursor;

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, Event};
use spool_fmi::logger::CATEGORIES;
use spool_fmi::model::ModelInfo;
use spool_fmi::variables::{Causality, Var, VarType, Variability};

use crate::{knowns, units_of};

/// `xs:double` text: Rust's shortest round-trip form, which the schema reads.
fn num(x: f64) -> String {
    if x.is_infinite() {
        if x > 0.0 { "INF".into() } else { "-INF".into() }
    } else {
        format!("{x:?}")
    }
}

fn causality(v: &Var) -> &'static str {
    match v.causality {
        Causality::Parameter => "parameter",
        Causality::CalculatedParameter => "calculatedParameter",
        Causality::Input => "input",
        Causality::Output => "output",
    }
}

fn variability(v: &Var) -> &'static str {
    match v.variability {
        Variability::Fixed => "fixed",
        Variability::Tunable => "tunable",
        Variability::Discrete => "discrete",
        Variability::Continuous => "continuous",
    }
}

struct Xml {
    w: Writer<Cursor<Vec<u8>>>,
}

impl Xml {
    fn open(&mut self, name: &str, attrs: &[(&str, String)], empty: bool) -> Result<(), String> {
        let mut e = BytesStart::new(name);
        for (k, v) in attrs {
            e.push_attribute((*k, v.as_str()));
        }
        let ev = if empty {
            Event::Empty(e)
        } else {
            Event::Start(e)
        };
        self.w.write_event(ev).map_err(|e| e.to_string())
    }
    fn close(&mut self, name: &str) -> Result<(), String> {
        self.w
            .write_event(Event::End(BytesEnd::new(name)))
            .map_err(|e| e.to_string())
    }
}

fn type_element(x: &mut Xml, v: &Var) -> Result<(), String> {
    let mut a: Vec<(&str, String)> = Vec::new();
    let has_start = !v.is_calculated();
    let name = match v.ty {
        VarType::Real => {
            a.push(("unit", v.unit.name.to_string()));
            if let Some(d) = v.display_unit {
                a.push(("displayUnit", d.to_string()));
            }
            if has_start {
                a.push(("start", num(v.start)));
            }
            if v.min.is_finite() {
                a.push(("min", num(v.min)));
            }
            if v.max.is_finite() {
                a.push(("max", num(v.max)));
            }
            "Real"
        }
        VarType::Integer => {
            if has_start {
                a.push(("start", format!("{}", v.start as i64)));
            }
            if v.min.is_finite() {
                a.push(("min", format!("{}", v.min as i64)));
            }
            if v.max.is_finite() {
                a.push(("max", format!("{}", v.max as i64)));
            }
            "Integer"
        }
        VarType::Boolean => {
            if has_start {
                a.push((
                    "start",
                    (if v.start != 0.0 { "true" } else { "false" }).into(),
                ));
            }
            "Boolean"
        }
    };
    x.open(name, &a, true)
}

/// The whole `modelDescription.xml` of a model.
pub fn model_description_xml(info: &ModelInfo, version: &str) -> Result<String, String> {
    let table = info.table()?;
    let guid = table.guid(info.identifier);
    let vars = info.variables;
    let mut x = Xml {
        w: Writer::new_with_indent(Cursor::new(Vec::new()), b' ', 2),
    };
    x.w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .map_err(|e| e.to_string())?;
    x.open(
        "fmiModelDescription",
        &[
            ("fmiVersion", "2.0".into()),
            ("modelName", info.identifier.into()),
            ("guid", guid),
            ("description", info.description.into()),
            ("version", version.into()),
            ("generationTool", format!("Spool {version}")),
            ("license", "MIT".into()),
            ("variableNamingConvention", "structured".into()),
            ("numberOfEventIndicators", "0".into()),
        ],
        false,
    )?;
    x.open(
        "CoSimulation",
        &[
            ("modelIdentifier", info.identifier.into()),
            ("needsExecutionTool", "false".into()),
            ("canHandleVariableCommunicationStepSize", "true".into()),
            ("canInterpolateInputs", "false".into()),
            ("maxOutputDerivativeOrder", "0".into()),
            ("canRunAsynchronuously", "false".into()),
            ("canBeInstantiatedOnlyOncePerProcess", "false".into()),
            ("canNotUseMemoryManagementFunctions", "true".into()),
            ("canGetAndSetFMUstate", "true".into()),
            ("canSerializeFMUstate", "true".into()),
            ("providesDirectionalDerivative", "false".into()),
        ],
        true,
    )?;
    x.open("UnitDefinitions", &[], false)?;
    for u in units_of(vars) {
        x.open("Unit", &[("name", u.name.into())], false)?;
        let mut base: Vec<(&str, String)> = Vec::new();
        for (k, e) in [
            ("kg", u.kg),
            ("m", u.m),
            ("s", u.s),
            ("K", u.k),
            ("rad", u.rad),
        ] {
            if e != 0 {
                base.push((k, e.to_string()));
            }
        }
        x.open("BaseUnit", &base, true)?;
        for d in u.display {
            let mut a = vec![("name", d.name.to_string()), ("factor", num(d.factor))];
            if d.offset != 0.0 {
                a.push(("offset", num(d.offset)));
            }
            x.open("DisplayUnit", &a, true)?;
        }
        x.close("Unit")?;
    }
    x.close("UnitDefinitions")?;
    x.open("LogCategories", &[], false)?;
    for (name, description) in CATEGORIES {
        x.open(
            "Category",
            &[
                ("name", (*name).into()),
                ("description", (*description).into()),
            ],
            true,
        )?;
    }
    x.close("LogCategories")?;
    x.open(
        "DefaultExperiment",
        &[
            ("startTime", num(info.default_start)),
            ("stopTime", num(info.default_stop)),
            ("stepSize", num(info.default_step)),
        ],
        true,
    )?;
    x.open("ModelVariables", &[], false)?;
    for (i, v) in vars.iter().enumerate() {
        x.w.write_event(Event::Comment(quick_xml::events::BytesText::new(&format!(
            " index {} ",
            i + 1
        ))))
        .map_err(|e| e.to_string())?;
        x.open(
            "ScalarVariable",
            &[
                ("name", v.name.into()),
                ("valueReference", v.vr.to_string()),
                ("description", v.description.into()),
                ("causality", causality(v).into()),
                ("variability", variability(v).into()),
            ],
            false,
        )?;
        type_element(&mut x, v)?;
        x.close("ScalarVariable")?;
    }
    x.close("ModelVariables")?;
    x.open("ModelStructure", &[], false)?;
    let index_of = |name: &str| vars.iter().position(|v| v.name == name).map(|i| i + 1);
    let outputs: Vec<(usize, &Var)> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .map(|(i, v)| (i + 1, v))
        .collect();
    x.open("Outputs", &[], false)?;
    for (i, v) in &outputs {
        let mut deps: Vec<usize> = v.depends_on.iter().filter_map(|d| index_of(d)).collect();
        deps.sort_unstable();
        x.open(
            "Unknown",
            &[("index", i.to_string()), ("dependencies", join(&deps))],
            true,
        )?;
    }
    x.close("Outputs")?;
    x.open("InitialUnknowns", &[], false)?;
    // outputs and calculated parameters, in index order
    let unknowns = vars.iter().enumerate().filter(|(_, v)| v.is_calculated());
    for (i, v) in unknowns.map(|(i, v)| (i + 1, v)) {
        x.open(
            "Unknown",
            &[
                ("index", i.to_string()),
                ("dependencies", join(&knowns(vars, v))),
            ],
            true,
        )?;
    }
    x.close("InitialUnknowns")?;
    x.close("ModelStructure")?;
    x.close("fmiModelDescription")?;
    String::from_utf8(x.w.into_inner().into_inner()).map_err(|e| e.to_string())
}

fn join(ix: &[usize]) -> String {
    ix.iter()
        .map(|i| i.to_string())
        .collect::<Vec<_>>()
        .join(" ")
}
