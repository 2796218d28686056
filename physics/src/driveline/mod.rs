//! The hydraulic-fracturing driveline of dissertation chapter 4 (section 4.1,
//! Figures 4-1 and 4-13 to 4-15): the engine speed drives a locking torque
//! converter, an eight-speed transmission, the output shaft and a reduction
//! gear box into a crank-driven quintuplex plunger pump between a constant
//! suction and a constant discharge pressure, with a discharge relief valve
//! back to the suction (an addition). `plant` wires the components;
//! `equipment` reads the converter, valve and relief valve data sets.

pub mod components;
pub mod equipment;
pub mod plant;

/// The repository's folder of the driveline's data sets,
/// `fmu-driveline/resources/`, that the FracDriveline FMU packs.
pub fn shipped_data_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fmu-driveline/resources")
}
