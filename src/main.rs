//! The `tilekit` binary: parse arguments, run, print errors for people.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    let cli = tilekit::cli::Cli::parse();
    match tilekit::cli::run(cli) {
        Ok(code) => code,
        Err(error) => {
            tilekit::cli::print_error(&error);
            ExitCode::from(error.exit_code())
        }
    }
}
