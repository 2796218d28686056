//! `spool-turbo`: see the library's documentation and `spool-turbo --help`.

use std::process::ExitCode;

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match spool_turbo::run(&args) {
        Ok((out, err)) => {
            if !err.is_empty() {
                eprintln!("{err}");
            }
            if !out.is_empty() {
                println!("{out}");
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("spool-turbo: error: {e}");
            ExitCode::from(2)
        }
    }
}
