//! A frac site's discharge manifold (issue 19; an addition: the dissertation
//! has no manifold). N pump units discharge into one compressible volume
//! (missile, treating iron, wellhead) that the well drains: the discharge
//! pressure every unit pumps against comes out of the flows, not a
//! schedule. `components` holds the two laws, `plant` wires them into
//! three states, `equipment` reads the volume's data set.

pub mod components;
pub mod equipment;
pub mod plant;

/// The repository's folder of the manifold's data set,
/// `fmu-manifold/resources/`, that the FracManifold FMU packs.
pub fn shipped_data_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fmu-manifold/resources")
}
