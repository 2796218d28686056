//! The engines: their components, what both state-based plants wire the same
//! way (`common`) and how they read their maps (`maps`), the two-stage diesel
//! (`diesel`, chapter 2), the lean-burn gas engine (`gas`, chapter 3), the
//! transfer-function diesel of power-system studies (`simplified`, Figure
//! 2-1) the turbocharger sizing of chapter 5 and the engines of any size it
//! gives (`series`).

pub mod common;
pub mod components;
pub mod diesel;
pub mod gas;
pub mod maps;
pub mod plant;
pub mod series;
pub mod simplified;
pub mod turbo_sizing;

/// The repository's folder of the engine maps, `fmu-engine/resources/`, that
/// the engine FMUs pack (for tests and tools; an FMU reads its own copy).
pub fn shipped_maps_dir() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../fmu-engine/resources")
}
