//! `cargo run -p xtask -- fmus`: builds each FMU library in release mode and
//! packages one `dist/<modelIdentifier>.fmu` per model, with the generated
//! `modelDescription.xml`, the binary, the model's JSON maps and its
//! documentation. Archives are reproducible (fixed timestamps, sorted entries).

use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use spool_fmi::model::ModelInfo;
use zip::write::SimpleFileOptions;

const VERSION: &str = env!("CARGO_PKG_VERSION");

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives in the workspace")
        .to_path_buf()
}

/// One FMU crate: its cargo package, library file, resource folder, models,
/// and the folder under the repository its FMUs go to.
struct Library {
    package: &'static str,
    lib_file: &'static str,
    resources: &'static str,
    models: fn() -> Vec<&'static ModelInfo>,
    dist: &'static str,
}

const LIBRARIES: &[Library] = &[
    Library {
        package: "fmu-engine",
        lib_file: "libfmu_engine.so",
        resources: "fmu-engine/resources",
        models: fmu_engine::models,
        dist: "dist",
    },
    Library {
        package: "fmu-driveline",
        lib_file: "libfmu_driveline.so",
        resources: "fmu-driveline/resources",
        models: fmu_driveline::models,
        dist: "dist",
    },
    Library {
        package: "fmu-manifold",
        lib_file: "libfmu_manifold.so",
        resources: "fmu-manifold/resources",
        models: fmu_manifold::models,
        dist: "dist",
    },
    // Not a product: the benchmarks' measure of host overhead.
    Library {
        package: "fmu-trivial",
        lib_file: "libfmu_trivial.so",
        resources: "examples/trivial-fmu/resources",
        models: fmu_trivial::models,
        dist: "dist/bench",
    },
];

fn build(package: &str) -> Result<(), String> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let status = Command::new(cargo)
        .args(["build", "--release", "-p", package])
        .current_dir(root())
        .status()
        .map_err(|e| format!("cannot run cargo: {e}"))?;
    if status.success() {
        Ok(())
    } else {
        Err(format!("cargo build --release -p {package} failed"))
    }
}

fn package(lib: &Library, info: &ModelInfo, dist: &Path) -> Result<PathBuf, String> {
    let root = root();
    let target = std::env::var("CARGO_TARGET_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|_| root.join("target"));
    let so = fs::read(target.join("release").join(lib.lib_file))
        .map_err(|e| format!("cannot read the built library {}: {e}", lib.lib_file))?;
    let xml = spool_model_description::model_description_xml(info, VERSION)?;
    let html = spool_model_description::documentation_html(info, VERSION)?;
    let mut entries: Vec<(String, Vec<u8>)> = vec![
        ("modelDescription.xml".into(), xml.into_bytes()),
        (format!("binaries/linux64/{}.so", info.identifier), so),
        ("documentation/index.html".into(), html.into_bytes()),
    ];
    for r in info.resources {
        let path = root.join(lib.resources).join(r);
        let data =
            fs::read(&path).map_err(|e| format!("cannot read resource {}: {e}", path.display()))?;
        entries.push((format!("resources/{r}"), data));
    }
    if info.resources.is_empty() {
        // Hosts pass a resources/ location whether or not a model reads maps.
        entries.push((
            "resources/README.txt".into(),
            format!("{} reads no map.\n", info.identifier).into_bytes(),
        ));
    }
    entries.sort_by(|a, b| a.0.cmp(&b.0));
    let out = dist.join(format!("{}.fmu", info.identifier));
    // Written beside and renamed into place, so that a simulation reading the
    // FMU while it is rebuilt never sees half an archive.
    let partial = dist.join(format!(".{}.fmu.partial", info.identifier));
    let file = fs::File::create(&partial)
        .map_err(|e| format!("cannot write {}: {e}", partial.display()))?;
    let mut zip = zip::ZipWriter::new(file);
    let opts = SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Deflated)
        .last_modified_time(zip::DateTime::default())
        .unix_permissions(0o644);
    for (name, data) in entries {
        zip.start_file(name, opts).map_err(|e| e.to_string())?;
        zip.write_all(&data).map_err(|e| e.to_string())?;
    }
    zip.finish().map_err(|e| e.to_string())?;
    fs::rename(&partial, &out).map_err(|e| format!("cannot write {}: {e}", out.display()))?;
    Ok(out)
}

fn fmus() -> Result<(), String> {
    for lib in LIBRARIES {
        let dist = root().join(lib.dist);
        fs::create_dir_all(&dist).map_err(|e| e.to_string())?;
        build(lib.package)?;
        for info in (lib.models)() {
            let out = package(lib, info, &dist)?;
            println!("packaged {}", out.display());
        }
    }
    Ok(())
}

fn main() -> ExitCode {
    let task = std::env::args().nth(1).unwrap_or_default();
    let result = match task.as_str() {
        "fmus" => fmus(),
        _ => Err("usage: cargo run -p xtask -- fmus".into()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("xtask: {e}");
            ExitCode::FAILURE
        }
    }
}
