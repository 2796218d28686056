//! The FMU's `resources/` folder: where it is, from the resource-location URI
//! the host passes (the maps in it are read with `spool_numerics::json`).

use std::os::unix::ffi::OsStringExt;
use std::path::PathBuf;

use percent_encoding::percent_decode_str;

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
}
