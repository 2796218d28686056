//! Reading map files: small helpers over `serde_json::Value` that turn every
//! problem into a [`MapError`] naming the file and the field. Nothing here
//! panics on malformed input.

use std::path::Path;

use crate::table::{MapError, Table1D, Table2D};
use serde::Deserialize;
use serde::de::DeserializeOwned;
use serde_json::Value;
use spool_units::Unit;

/// Reads and parses one JSON file of `dir` into `T`; every failure names the
/// file.
pub fn load_json<T: DeserializeOwned>(dir: &Path, file: &str) -> Result<T, String> {
    let path = dir.join(file);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read resource {}: {e}", path.display()))?;
    parse_json(&text, &path.display().to_string())
}

/// Parses JSON text of a resource named `what` (for the message) into `T`.
pub fn parse_json<T: DeserializeOwned>(text: &str, what: &str) -> Result<T, String> {
    serde_json::from_str(text).map_err(|e| format!("resource {what} is not a valid map: {e}"))
}

/// A number with its unit, as an equipment file writes each value
/// (`{"value": 10.0, "unit": "psi", "source": "..."}`; the source is for
/// people and not read).
#[derive(Debug, Deserialize)]
pub struct Quantity {
    pub value: f64,
    pub unit: String,
}

impl Quantity {
    /// The value in `unit` (read in its own unit or one of its display
    /// units), which must be finite and > 0; an error names the file and
    /// the field.
    pub fn positive_si(&self, file: &str, field: &str, unit: Unit) -> Result<f64, String> {
        let x = unit
            .to_si(self.value, &self.unit)
            .map_err(|e| format!("resource {file}: {field}: {e}"))?;
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(format!(
                "resource {file}: {field} = {} {} must be a finite number > 0",
                self.value, self.unit
            ))
        }
    }
}

/// Checks the `kind` a typed equipment file declares.
pub fn check_kind(file: &str, got: &str, want: &str) -> Result<(), String> {
    if got == want {
        Ok(())
    } else {
        Err(format!(
            "resource {file}: kind is `{got}`, expected `{want}`"
        ))
    }
}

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

/// Multiplier from the unit a file names to `unit` (the unit itself or one
/// of its display units; for units without an offset).
pub fn unit_factor(file: &str, path: &str, name: &str, unit: Unit) -> Result<f64, MapError> {
    unit.to_si(1.0, name)
        .map_err(|e| MapError::new(file, path, e))
}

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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_errors_name_the_file() {
        let dir = std::env::temp_dir();
        let err = load_json::<serde_json::Value>(&dir, "no-such-map.json").unwrap_err();
        assert!(err.contains("no-such-map.json"), "{err}");
        let err = parse_json::<Vec<f64>>("[1, 2,", "m.json").unwrap_err();
        assert!(err.contains("m.json"), "{err}");
    }

    #[test]
    fn quantities_are_read_in_their_unit_and_must_be_positive() {
        let q = |value, unit: &str| Quantity {
            value,
            unit: unit.into(),
        };
        let psi = q(10.0, "psi").positive_si("f.json", "band", spool_units::PASCAL);
        assert!((psi.unwrap() - 10.0 * spool_units::PA_PER_PSI).abs() < 1e-9);
        let e = q(1.0, "atm")
            .positive_si("f.json", "band", spool_units::PASCAL)
            .unwrap_err();
        assert!(
            e.contains("f.json") && e.contains("band") && e.contains("atm"),
            "{e}"
        );
        let e = q(-1.0, "Pa")
            .positive_si("f.json", "band", spool_units::PASCAL)
            .unwrap_err();
        assert!(e.contains("band") && e.contains("> 0"), "{e}");
        assert!(
            check_kind("f.json", "a", "b")
                .unwrap_err()
                .contains("f.json")
        );
    }
}
