//! The driveline's equipment data sets, each one JSON resource read at
//! instantiation: the torque converter's characteristic
//! (`torque_converter.json`), the pump's valves and fluid
//! (`pump_valves.json`) and the discharge relief valve
//! (`relief_valve.json`). A user puts in another converter or other valves by
//! replacing a file; every number carries its unit, and a missing, truncated
//! or inconsistent file is an error that names it.
//!
//! The scalars a host sets per instance (plunger diameter, stroke, ratios,
//! cracking pressures, bulk modulus, inertias) are FMU parameters instead:
//! FMI puts their start values in `modelDescription.xml`, so a second copy
//! here would be a second source of truth.

use std::path::Path;

use serde::Deserialize;
use spool_numerics::json::{Quantity, check_kind, load_json, parse_json};
use spool_units::{DIMENSIONLESS, KILOGRAM_PER_METRE3, METRE, METRE2, PASCAL};

use crate::driveline::components::torque_converter::TorqueConverter;

// The files as written. Their `description`, `source` and `replace` texts
// are for people and not read here.

/// A list of numbers with their unit.
#[derive(Debug, Deserialize)]
struct Curve {
    unit: String,
    values: Vec<f64>,
}

#[derive(Debug, Deserialize)]
struct ConverterFile {
    kind: String,
    speed_ratio: Curve,
    torque_ratio: Curve,
    capacity_factor: Curve,
}

#[derive(Debug, Deserialize)]
struct ValvesFile {
    kind: String,
    flow_area: Quantity,
    discharge_coefficient: Quantity,
    inlet_opening_band: Quantity,
    outlet_opening_band: Quantity,
    fluid_density: Quantity,
}

#[derive(Debug, Deserialize)]
struct ReliefFile {
    kind: String,
    bore: Quantity,
    discharge_coefficient: Quantity,
}

/// The converter's characteristic against the speed ratio (Table 4-1's
/// columns): see `torque_converter.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct ConverterCurves {
    pub speed_ratio: Vec<f64>,
    pub torque_ratio: Vec<f64>,
    /// Capacity factor K, rpm / sqrt(lbf.ft) (the unit of converter data
    /// sheets).
    pub capacity_factor: Vec<f64>,
}

/// The pump's check valves and fluid, SI: see `pump_valves.json`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PumpValves {
    /// Flow area fully open, m^2.
    pub flow_area: f64,
    pub discharge_coefficient: f64,
    /// Pressure above cracking at which each valve is fully open, Pa.
    pub inlet_opening_band: f64,
    pub outlet_opening_band: f64,
    /// Fluid density, kg/m^3.
    pub fluid_density: f64,
}

/// The discharge relief valve, SI: see `relief_valve.json`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReliefValveData {
    /// Bore, m: the flow area fully open is pi bore^2 / 4.
    pub bore: f64,
    pub discharge_coefficient: f64,
}

/// Every equipment data set of the driveline.
#[derive(Debug, Clone, PartialEq)]
pub struct Equipment {
    pub converter: ConverterCurves,
    pub valves: PumpValves,
    pub relief: ReliefValveData,
}

const CONVERTER_FILE: &str = "torque_converter.json";
const VALVES_FILE: &str = "pump_valves.json";
const RELIEF_FILE: &str = "relief_valve.json";
/// The unit capacity factors are read in.
const CAPACITY_FACTOR_UNIT: &str = "rpm/sqrt(lbf.ft)";

impl Equipment {
    /// The files under `resources/`, for packaging.
    pub const FILES: [&'static str; 3] = [CONVERTER_FILE, VALVES_FILE, RELIEF_FILE];

    /// Reads and checks every file in `dir`.
    pub fn from_dir(dir: &Path) -> Result<Equipment, String> {
        Equipment::from_files(
            load_json(dir, CONVERTER_FILE)?,
            load_json(dir, VALVES_FILE)?,
            load_json(dir, RELIEF_FILE)?,
        )
    }

    /// The data sets as the repository ships them (compiled in from the same
    /// files the FMU packs), for the library's defaults and its tests.
    pub fn shipped() -> Equipment {
        let parsed = parse_json(
            include_str!("../../../fmu-driveline/resources/torque_converter.json"),
            CONVERTER_FILE,
        )
        .and_then(|c| {
            Ok((
                c,
                parse_json(
                    include_str!("../../../fmu-driveline/resources/pump_valves.json"),
                    VALVES_FILE,
                )?,
                parse_json(
                    include_str!("../../../fmu-driveline/resources/relief_valve.json"),
                    RELIEF_FILE,
                )?,
            ))
        })
        .and_then(|(c, v, r)| Equipment::from_files(c, v, r));
        // The shipped files are checked by this crate's tests.
        parsed.unwrap_or_else(|e| panic!("the shipped equipment data is invalid: {e}"))
    }

    fn from_files(c: ConverterFile, v: ValvesFile, r: ReliefFile) -> Result<Equipment, String> {
        check_kind(CONVERTER_FILE, &c.kind, "torque_converter")?;
        check_kind(VALVES_FILE, &v.kind, "pump_valves")?;
        check_kind(RELIEF_FILE, &r.kind, "relief_valve")?;
        let bad = |file: &str, e: String| format!("resource {file}: {e}");
        let curve = |name: &str, c: &Curve, unit: &str| {
            if c.unit == unit {
                Ok(c.values.clone())
            } else {
                Err(bad(
                    CONVERTER_FILE,
                    format!("{name}: unit `{}` must be `{unit}`", c.unit),
                ))
            }
        };
        let converter = ConverterCurves {
            speed_ratio: curve("speed_ratio", &c.speed_ratio, DIMENSIONLESS.name)?,
            torque_ratio: curve("torque_ratio", &c.torque_ratio, DIMENSIONLESS.name)?,
            capacity_factor: curve("capacity_factor", &c.capacity_factor, CAPACITY_FACTOR_UNIT)?,
        };
        // The curves' own rules (lengths, ranges, order), with typical
        // values for the scalars the FMU's parameters supply.
        TorqueConverter::new(
            &converter.speed_ratio,
            &converter.torque_ratio,
            &converter.capacity_factor,
            1.0,
            1.0,
            1.0,
            1.0,
        )
        .map_err(|e| bad(CONVERTER_FILE, e))?;
        let si = |name: &str, q: &Quantity, unit| q.positive_si(VALVES_FILE, name, unit);
        let valves = PumpValves {
            flow_area: si("flow_area", &v.flow_area, METRE2)?,
            discharge_coefficient: si(
                "discharge_coefficient",
                &v.discharge_coefficient,
                DIMENSIONLESS,
            )?,
            inlet_opening_band: si("inlet_opening_band", &v.inlet_opening_band, PASCAL)?,
            outlet_opening_band: si("outlet_opening_band", &v.outlet_opening_band, PASCAL)?,
            fluid_density: si("fluid_density", &v.fluid_density, KILOGRAM_PER_METRE3)?,
        };
        let relief_si = |name: &str, q: &Quantity, unit| q.positive_si(RELIEF_FILE, name, unit);
        let relief = ReliefValveData {
            bore: relief_si("bore", &r.bore, METRE)?,
            discharge_coefficient: relief_si(
                "discharge_coefficient",
                &r.discharge_coefficient,
                DIMENSIONLESS,
            )?,
        };
        Ok(Equipment {
            converter,
            valves,
            relief,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    fn folder(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("spool-equipment-{name}-{}", std::process::id()));
        fs::create_dir_all(&d).unwrap();
        for f in Equipment::FILES {
            fs::copy(crate::driveline::shipped_data_dir().join(f), d.join(f)).unwrap();
        }
        d
    }

    #[test]
    fn shipped_files_read_from_a_folder_equal_the_compiled_in_ones() {
        let d = folder("same");
        assert_eq!(Equipment::from_dir(&d).unwrap(), Equipment::shipped());
        let v = Equipment::shipped().valves;
        assert!((v.inlet_opening_band - 50.0 * spool_units::PA_PER_PSI).abs() < 1e-6);
        fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn missing_truncated_and_inconsistent_files_name_the_file() {
        let d = folder("bad");
        fs::remove_file(d.join(VALVES_FILE)).unwrap();
        let e = Equipment::from_dir(&d).unwrap_err();
        assert!(e.contains(VALVES_FILE), "{e}");
        let text =
            fs::read_to_string(crate::driveline::shipped_data_dir().join(CONVERTER_FILE)).unwrap();
        fs::write(d.join(CONVERTER_FILE), &text[..text.len() / 2]).unwrap();
        let e = Equipment::from_dir(&d).unwrap_err();
        assert!(e.contains(CONVERTER_FILE), "{e}");
        fs::write(
            d.join(CONVERTER_FILE),
            text.replace("0.85, 0.9", "0.9, 0.85"),
        )
        .unwrap();
        fs::copy(
            crate::driveline::shipped_data_dir().join(VALVES_FILE),
            d.join(VALVES_FILE),
        )
        .unwrap();
        let e = Equipment::from_dir(&d).unwrap_err();
        assert!(e.contains(CONVERTER_FILE), "{e}");
        fs::write(d.join(CONVERTER_FILE), &text).unwrap();
        let valves = fs::read_to_string(d.join(VALVES_FILE)).unwrap();
        fs::write(
            d.join(VALVES_FILE),
            valves.replace("\"kg/m3\"", "\"lb/gal\""),
        )
        .unwrap();
        let e = Equipment::from_dir(&d).unwrap_err();
        assert!(e.contains(VALVES_FILE) && e.contains("lb/gal"), "{e}");
        fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn the_relief_valve_file_is_read_and_checked() {
        let r = Equipment::shipped().relief;
        assert!((r.bore - 3.0 * spool_units::M_PER_INCH).abs() < 1e-12);
        assert_eq!(r.discharge_coefficient, 0.7);
        let d = folder("relief");
        fs::remove_file(d.join(RELIEF_FILE)).unwrap();
        let e = Equipment::from_dir(&d).unwrap_err();
        assert!(e.contains(RELIEF_FILE), "{e}");
        let text =
            fs::read_to_string(crate::driveline::shipped_data_dir().join(RELIEF_FILE)).unwrap();
        for bad in [
            text[..text.len() / 2].to_string(),
            text.replace("\"value\": 0.0762", "\"value\": -0.0762"),
            text.replace("\"unit\": \"m\"", "\"unit\": \"psi\""),
            text.replace("relief_valve\"", "pump_valves\""),
        ] {
            fs::write(d.join(RELIEF_FILE), bad).unwrap();
            let e = Equipment::from_dir(&d).unwrap_err();
            assert!(e.contains(RELIEF_FILE), "{e}");
        }
        fs::remove_dir_all(d).unwrap();
    }
}
