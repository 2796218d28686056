//! Reading map files: small helpers over `serde_json::Value` that turn every
//! problem into a [`MapError`] naming the file and the field. Nothing here
//! panics on malformed input.

use super::table::{MapError, Table1D, Table2D};
use serde_json::Value;

/// Parse the text of a map file.
pub fn parse(file: &str, text: &str) -> Result<Value, MapError> {
    serde_json::from_str(text)
        .map_err(|e| MapError::new(file, "(document)", format!("not valid JSON: {e}")))
}

/// Follow a dotted path (`surge_line.c0.values`).
pub fn field<'a>(file: &str, root: &'a Value, path: &str) -> Result<&'a Value, MapError> {
    let mut v = root;
    for part in path.split('.') {
        v = v
            .get(part)
            .ok_or_else(|| MapError::new(file, path, format!("missing (no `{part}`)")))?;
    }
    Ok(v)
}

pub fn string(file: &str, root: &Value, path: &str) -> Result<String, MapError> {
    field(file, root, path)?
        .as_str()
        .map(str::to_string)
        .ok_or_else(|| MapError::new(file, path, "must be a string"))
}

/// Check a `kind` field if the document has one.
pub fn expect_kind(file: &str, root: &Value, kinds: &[&str]) -> Result<(), MapError> {
    if let Some(k) = root.get("kind") {
        let k = k
            .as_str()
            .ok_or_else(|| MapError::new(file, "kind", "must be a string"))?;
        if !kinds.contains(&k) {
            return Err(MapError::new(
                file,
                "kind",
                format!("is `{k}`, expected one of {kinds:?}"),
            ));
        }
    }
    Ok(())
}

pub fn vector(file: &str, root: &Value, path: &str) -> Result<Vec<f64>, MapError> {
    let arr = field(file, root, path)?
        .as_array()
        .ok_or_else(|| MapError::new(file, path, "must be an array of numbers"))?;
    arr.iter()
        .enumerate()
        .map(|(i, v)| {
            v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                MapError::new(file, path, format!("element {i} is not a finite number"))
            })
        })
        .collect()
}

pub fn matrix(file: &str, root: &Value, path: &str) -> Result<Vec<Vec<f64>>, MapError> {
    let arr = field(file, root, path)?
        .as_array()
        .ok_or_else(|| MapError::new(file, path, "must be an array of rows"))?;
    arr.iter()
        .enumerate()
        .map(|(i, row)| {
            let r = row
                .as_array()
                .ok_or_else(|| MapError::new(file, path, format!("row {i} is not an array")))?;
            r.iter()
                .enumerate()
                .map(|(j, v)| {
                    v.as_f64().filter(|x| x.is_finite()).ok_or_else(|| {
                        MapError::new(
                            file,
                            path,
                            format!("element [{i}][{j}] is not a finite number"),
                        )
                    })
                })
                .collect()
        })
        .collect()
}

/// Multiplier from a unit string to SI, for the units map files may use.
pub fn unit_factor(
    file: &str,
    path: &str,
    unit: &str,
    allowed: &[(&str, f64)],
) -> Result<f64, MapError> {
    allowed
        .iter()
        .find(|(u, _)| *u == unit)
        .map(|(_, f)| *f)
        .ok_or_else(|| {
            let names: Vec<&str> = allowed.iter().map(|(u, _)| *u).collect();
            MapError::new(file, path, format!("unit `{unit}` is not one of {names:?}"))
        })
}

/// Speed units accepted in map files (to rad/s).
pub const SPEED_UNITS: &[(&str, f64)] = &[("rad/s", 1.0), ("rpm", std::f64::consts::PI / 30.0)];
/// Torque units accepted in map files (to N.m).
pub const TORQUE_UNITS: &[(&str, f64)] = &[("N.m", 1.0), ("lbf.ft", 1.355_817_948_331_400_4)];

pub fn table1(file: &str, path: &str, x: Vec<f64>, y: Vec<f64>) -> Result<Table1D, MapError> {
    Table1D::new(x, y).map_err(|e| MapError::new(file, path, e))
}

pub fn table2(
    file: &str,
    path: &str,
    x: Vec<f64>,
    y: Vec<f64>,
    z: Vec<Vec<f64>>,
) -> Result<Table2D, MapError> {
    Table2D::new(x, y, z).map_err(|e| MapError::new(file, path, e))
}

/// Check every value lies in [lo, hi].
pub fn check_range(file: &str, path: &str, v: &[f64], lo: f64, hi: f64) -> Result<(), MapError> {
    if let Some((i, x)) = v
        .iter()
        .enumerate()
        .find(|(_, x)| !(**x >= lo && **x <= hi))
    {
        return Err(MapError::new(
            file,
            path,
            format!("element {i} = {x} is outside [{lo}, {hi}]"),
        ));
    }
    Ok(())
}
