//! Reading a plant's map set from its files (an FMU's `resources/`, or the
//! repository's `fmu-engine/resources/`): written once, whichever plant's
//! set, so every set reports an unreadable or malformed file the same way.

use spool_numerics::table::MapError;
use std::path::Path;

/// A plant's maps, each read from a named file.
pub trait MapSet: Sized {
    /// Read every map through `text(file_name)`, which returns the file's
    /// text or the error naming the file.
    fn read(text: &mut dyn FnMut(&str) -> Result<String, MapError>) -> Result<Self, MapError>;

    /// Load every map through `read(file_name)`, which returns the file's
    /// text or a message saying why it could not be read. Errors name the file
    /// and the field.
    fn load(mut read: impl FnMut(&str) -> Result<String, String>) -> Result<Self, MapError> {
        Self::read(&mut |name| read(name).map_err(|m| MapError::new(name, "(file)", m)))
    }

    /// Load every map from a folder (an FMU's `resources/`).
    fn from_dir(dir: &Path) -> Result<Self, MapError> {
        Self::load(|name| {
            let path = dir.join(name);
            std::fs::read_to_string(&path)
                .map_err(|e| format!("cannot read {}: {e}", path.display()))
        })
    }

    /// The maps as shipped in the repository's `fmu-engine/resources/`
    /// (tests and tools; an FMU reads its own `resources/`).
    fn shipped() -> Result<Self, MapError> {
        Self::from_dir(&super::shipped_maps_dir())
    }
}
