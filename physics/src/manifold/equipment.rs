//! The manifold's equipment data set, one JSON resource read at
//! instantiation (`manifold.json`): the compressible volume, its bulk
//! modulus and the well law's laminar blend pressure, each value with its
//! unit and source. A user models other iron by replacing the file; a
//! missing, truncated or inconsistent file is an error that names it and
//! the field.
//!
//! The well (closure pressure, friction coefficient) is set per stage, so
//! those are FMU parameters instead, and the volume and bulk modulus live
//! here only: one source of truth each.

use std::path::Path;

use serde::Deserialize;
use spool_numerics::json::{Quantity, check_kind, load_json, parse_json};
use spool_units::{METRE3, PASCAL};

// The file as written; its `description` and `source` texts are for people.
#[derive(Debug, Deserialize)]
struct ManifoldFile {
    kind: String,
    volume: Quantity,
    bulk_modulus: Quantity,
    laminar_blend_pressure: Quantity,
}

/// The manifold's iron and fluid, SI: see `manifold.json`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ManifoldEquipment {
    /// Compressible volume between the pumps and the well, m^3.
    pub volume: f64,
    /// Effective bulk modulus of the fluid and the iron, Pa.
    pub bulk_modulus: f64,
    /// |p - p_well| below which the well's flow law is laminar, Pa.
    pub laminar_blend_pressure: f64,
}

const FILE: &str = "manifold.json";

impl ManifoldEquipment {
    /// The files under `resources/`, for packaging.
    pub const FILES: [&'static str; 1] = [FILE];

    /// Reads and checks `manifold.json` in `dir`.
    pub fn from_dir(dir: &Path) -> Result<ManifoldEquipment, String> {
        Self::from_file(load_json(dir, FILE)?)
    }

    /// The data set as the repository ships it (compiled in from the file
    /// the FMU packs), for the library's defaults and its tests.
    pub fn shipped() -> ManifoldEquipment {
        parse_json(
            include_str!("../../../fmu-manifold/resources/manifold.json"),
            FILE,
        )
        .and_then(Self::from_file)
        // The shipped file is checked by this crate's tests.
        .unwrap_or_else(|e| panic!("the shipped manifold data is invalid: {e}"))
    }

    fn from_file(f: ManifoldFile) -> Result<ManifoldEquipment, String> {
        check_kind(FILE, &f.kind, "manifold")?;
        Ok(ManifoldEquipment {
            volume: f.volume.positive_si(FILE, "volume", METRE3)?,
            bulk_modulus: f.bulk_modulus.positive_si(FILE, "bulk_modulus", PASCAL)?,
            laminar_blend_pressure: f.laminar_blend_pressure.positive_si(
                FILE,
                "laminar_blend_pressure",
                PASCAL,
            )?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs;

    fn folder(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("spool-manifold-{name}-{}", std::process::id()));
        fs::create_dir_all(&d).unwrap();
        fs::copy(super::super::shipped_data_dir().join(FILE), d.join(FILE)).unwrap();
        d
    }

    #[test]
    fn the_shipped_file_read_from_a_folder_equals_the_compiled_in_one() {
        let d = folder("same");
        let e = ManifoldEquipment::shipped();
        assert_eq!(ManifoldEquipment::from_dir(&d).unwrap(), e);
        assert_eq!((e.volume, e.bulk_modulus), (3.0, 1.5e9));
        assert!((e.laminar_blend_pressure - 10.0 * spool_units::PA_PER_PSI).abs() < 1e-9);
        fs::remove_dir_all(d).unwrap();
    }

    #[test]
    fn missing_truncated_and_inconsistent_files_name_the_file_and_field() {
        let d = folder("bad");
        let text = fs::read_to_string(d.join(FILE)).unwrap();
        let read = |content: Option<&str>| {
            match content {
                Some(c) => fs::write(d.join(FILE), c).unwrap(),
                None => fs::remove_file(d.join(FILE)).unwrap(),
            }
            ManifoldEquipment::from_dir(&d).unwrap_err()
        };
        let e = read(Some(&text[..text.len() / 2]));
        assert!(e.contains(FILE), "{e}");
        let e = read(Some(&text.replace("\"m3\"", "\"ft3\"")));
        assert!(
            e.contains(FILE) && e.contains("volume") && e.contains("ft3"),
            "{e}"
        );
        let e = read(Some(&text.replace("1.5e9", "-1.5e9")));
        assert!(e.contains("bulk_modulus") && e.contains("> 0"), "{e}");
        let e = read(None);
        assert!(e.contains(FILE), "{e}");
        fs::remove_dir_all(d).unwrap();
    }
}
