//! The FMU's `resources/` folder: where it is (from the resource-location URI
//! the host passes) and how a model reads its JSON maps from it.

use std::os::unix::ffi::OsStringExt;
use std::path::{Path, PathBuf};

use percent_encoding::percent_decode_str;
use serde::de::DeserializeOwned;

/// The local folder a `file:` URI names. Accepts `file:///abs`, `file:/abs`,
/// `file://localhost/abs`, percent-encoded bytes (spaces, non-ASCII), with or
/// without a trailing slash; a plain absolute path is taken as it is, since
/// some hosts pass one.
pub fn dir_from_uri(uri: &str) -> Result<PathBuf, String> {
    let path = if let Some(rest) = uri.strip_prefix("file:") {
        if let Some(after) = rest.strip_prefix("//") {
            // Authority part: empty or localhost.
            let (host, path) = after.split_at(after.find('/').unwrap_or(after.len()));
            if !(host.is_empty() || host.eq_ignore_ascii_case("localhost")) {
                return Err(format!(
                    "resource location {uri:?} names host {host:?}; only local files (file:///path or file://localhost/path) are supported"
                ));
            }
            path
        } else {
            rest
        }
    } else if uri.starts_with('/') {
        uri
    } else {
        return Err(format!(
            "resource location {uri:?} is not a file: URI (expected file:///absolute/path)"
        ));
    };
    if !path.starts_with('/') {
        return Err(format!("resource location {uri:?} is not an absolute path"));
    }
    let bytes: Vec<u8> = percent_decode_str(path).collect();
    let mut dir = PathBuf::from(std::ffi::OsString::from_vec(bytes));
    // A trailing slash is harmless for PathBuf but keep the canonical form.
    if dir.as_os_str().len() > 1 && dir.as_os_str().as_encoded_bytes().ends_with(b"/") {
        dir = dir.components().collect();
    }
    Ok(dir)
}

/// Reads and parses one JSON resource; every failure names the file.
pub fn load_json<T: DeserializeOwned>(dir: &Path, file: &str) -> Result<T, String> {
    let path = dir.join(file);
    let text = std::fs::read_to_string(&path)
        .map_err(|e| format!("cannot read resource {}: {e}", path.display()))?;
    parse_json(&text, &path.display().to_string())
}

/// Parses JSON text of a resource named `what` (for the message).
pub fn parse_json<T: DeserializeOwned>(text: &str, what: &str) -> Result<T, String> {
    serde_json::from_str(text).map_err(|e| format!("resource {what} is not a valid map: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_uri_form_names_the_same_folder() {
        let want = PathBuf::from("/tmp/a b/résumé/resources");
        for uri in [
            "file:///tmp/a%20b/r%C3%A9sum%C3%A9/resources",
            "file:///tmp/a%20b/r%C3%A9sum%C3%A9/resources/",
            "file:/tmp/a%20b/r%C3%A9sum%C3%A9/resources",
            "file://localhost/tmp/a%20b/r%C3%A9sum%C3%A9/resources/",
            "file://LOCALHOST/tmp/a%20b/r%C3%A9sum%C3%A9/resources",
            "file:///tmp/a b/résumé/resources",
            "/tmp/a b/résumé/resources",
        ] {
            assert_eq!(dir_from_uri(uri).unwrap(), want, "{uri}");
        }
    }

    #[test]
    fn remote_and_relative_locations_are_refused() {
        assert!(
            dir_from_uri("file://server/share")
                .unwrap_err()
                .contains("host")
        );
        assert!(
            dir_from_uri("http://x/y")
                .unwrap_err()
                .contains("not a file")
        );
        assert!(
            dir_from_uri("file:relative/path")
                .unwrap_err()
                .contains("absolute")
        );
        assert!(dir_from_uri("").is_err());
    }

    #[test]
    fn json_errors_name_the_file() {
        let dir = std::env::temp_dir();
        let err = load_json::<serde_json::Value>(&dir, "no-such-map.json").unwrap_err();
        assert!(err.contains("no-such-map.json"), "{err}");
        let err = parse_json::<Vec<f64>>("[1, 2,", "m.json").unwrap_err();
        assert!(err.contains("m.json"), "{err}");
    }
}
