//! `documentation/index.html`: what an engineer needs to use the FMU, from
//! the same table as the XML, with the model's equations
//! ([`crate::equations`]). The page is also well-formed XML, so that a test
//! can parse it.

use crate::equations::equations_html;
use spool_fmi::logger::CATEGORIES;
use spool_fmi::model::ModelInfo;
use spool_fmi::variables::{Causality, Var, VarType, Variability};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
}

fn fmt(x: f64) -> String {
    if x.is_infinite() {
        String::new()
    } else {
        format!("{x}")
    }
}

fn in_display(v: &Var, x: f64) -> String {
    match v
        .display_unit
        .and_then(|n| v.unit.display.iter().find(|d| d.name == n))
    {
        Some(d) if x.is_finite() => format!(" ({:.4} {})", d.factor * x + d.offset, d.name),
        _ => String::new(),
    }
}

fn row(v: &Var) -> String {
    let ty = match v.ty {
        VarType::Real => "Real",
        VarType::Integer => "Integer",
        VarType::Boolean => "Boolean",
    };
    let start = if v.is_calculated() {
        match v.initial_depends_on {
            None => "calculated".to_string(),
            Some([]) => "calculated (the same at every start)".to_string(),
            Some(d) => format!("calculated from {}", d.join(", ")),
        }
    } else if v.ty == VarType::Boolean {
        (if v.start != 0.0 { "true" } else { "false" }).to_string()
    } else {
        format!("{}{}", fmt(v.start), in_display(v, v.start))
    };
    let unit = if v.ty == VarType::Real {
        match v.display_unit {
            Some(d) => format!("{} (display {d})", v.unit.name),
            None => v.unit.name.to_string(),
        }
    } else {
        String::new()
    };
    let range = if v.ty == VarType::Boolean {
        String::new()
    } else {
        format!("{} .. {}", fmt(v.min), fmt(v.max))
    };
    format!(
        "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
        esc(v.name),
        ty,
        esc(&unit),
        esc(&start),
        esc(&range),
        v.vr,
        esc(v.description)
    )
}

fn section(title: &str, vars: &[&Var]) -> String {
    if vars.is_empty() {
        return String::new();
    }
    let mut s = format!(
        "<h2>{title}</h2>\n<table>\n<tr><th>name</th><th>type</th><th>unit</th><th>start</th><th>range</th><th>value reference</th><th>description</th></tr>\n"
    );
    for v in vars {
        s.push_str(&row(v));
    }
    s.push_str("</table>\n");
    s
}

/// The whole `documentation/index.html` of a model.
pub fn documentation_html(info: &ModelInfo, version: &str) -> Result<String, String> {
    let guid = info.guid()?;
    let pick =
        |f: &dyn Fn(&Var) -> bool| info.variables.iter().filter(|v| f(v)).collect::<Vec<_>>();
    let inputs = pick(&|v| v.causality == Causality::Input);
    let outputs = pick(&|v| v.causality == Causality::Output);
    let fixed =
        pick(&|v| v.causality == Causality::Parameter && v.variability == Variability::Fixed);
    let tunable =
        pick(&|v| v.causality == Causality::Parameter && v.variability == Variability::Tunable);
    let calculated = pick(&|v| v.causality == Causality::CalculatedParameter);
    let mut s = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head><meta charset=\"utf-8\"/><title>{id}</title>\n<style>body{{font-family:sans-serif;max-width:70em;margin:2em auto;}}table{{border-collapse:collapse;}}td,th{{border:1px solid #ccc;padding:0.2em 0.5em;vertical-align:top;}}th{{background:#eee;}}table.eq td:last-child{{color:#555;font-size:90%;}}</style></head>\n<body>\n<h1>{id}</h1>\n<p>{desc}</p>\n<p>FMI 2.0 co-simulation FMU built by Spool {version}. GUID <code>{guid}</code>. All values are SI inside the FMU; display units are declared for tools that show them.</p>\n{doc}\n{equations}",
        id = esc(info.identifier),
        desc = esc(info.description),
        doc = info.documentation,
        equations = equations_html(info.identifier)?,
    );
    s.push_str(&section("Inputs", &inputs));
    s.push_str(&section("Outputs", &outputs));
    s.push_str(&section(
        "Tunable parameters (may change between steps)",
        &tunable,
    ));
    s.push_str(&section(
        "Fixed parameters (set before initialization)",
        &fixed,
    ));
    s.push_str(&section(
        "Calculated parameters (the model's, readable after initialization)",
        &calculated,
    ));
    s.push_str("<h2>Resources</h2>\n<ul>\n");
    if info.resources.is_empty() {
        s.push_str("<li>none: this model reads no map</li>\n");
    }
    for r in info.resources {
        s.push_str(&format!("<li><code>resources/{}</code></li>\n", esc(r)));
    }
    s.push_str("</ul>\n<h2>Log categories</h2>\n<ul>\n");
    for (n, d) in CATEGORIES {
        s.push_str(&format!("<li><code>{n}</code>: {}</li>\n", esc(d)));
    }
    s.push_str("</ul>\n<h2>Behaviour</h2>\n<ul>\n<li>At <code>fmi2ExitInitializationMode</code> the FMU settles to the steady operating point at the current inputs; an infeasible point is an error that says why.</li>\n<li>Outputs read in initialization mode (between <code>fmi2EnterInitializationMode</code> and <code>fmi2ExitInitializationMode</code>) are those of that steady point at the inputs and parameters set so far, solved at the first such read and again after a later set; the exit starts from the same solution. <code>ModelStructure/InitialUnknowns</code> lists what each output's start value depends on (the start column above), so a host that solves algebraic loops at initialization sees which outputs close a loop.</li>\n<li>Any communication step size: the FMU integrates internally with error control (diffsol). A tolerance given to <code>fmi2SetupExperiment</code> is the solver's relative tolerance (its absolute tolerances scale with it); without one the FMU keeps its own.</li>\n<li>FMU state can be saved, restored and serialized; a restored state continues bit for bit.</li>\n<li>Bad input (NaN, out of range, wrong call order, corrupt state) returns fmi2Error with a message naming the variable and the allowed range.</li>\n</ul>\n</body>\n</html>\n");
    Ok(s)
}
