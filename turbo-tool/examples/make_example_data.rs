//! Write the synthetic example data set, `turbo-tool/examples/compressor_example.csv`
//! and `turbine_example.csv`, from the generic maps' fitted forms
//! (`spool_turbo::synthetic`): `cargo run -p spool-turbo --example make_example_data`.

use spool_turbo::synthetic;
use std::path::Path;
use std::process::ExitCode;

fn main() -> ExitCode {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let files = synthetic::compressor_form()
        .map(|f| synthetic::compressor_csv(&f))
        .and_then(|c| synthetic::turbine_form().map(|f| (c, synthetic::turbine_csv(&f))));
    let (compressor, turbine) = match files {
        Ok(x) => x,
        Err(e) => {
            eprintln!("make_example_data: {e}");
            return ExitCode::FAILURE;
        }
    };
    for (name, text) in [
        ("compressor_example.csv", compressor),
        ("turbine_example.csv", turbine),
    ] {
        let p = dir.join(name);
        if let Err(e) = std::fs::write(&p, text) {
            eprintln!("make_example_data: cannot write {}: {e}", p.display());
            return ExitCode::FAILURE;
        }
        println!("wrote {}", p.display());
    }
    ExitCode::SUCCESS
}
