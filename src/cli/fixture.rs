//! `tilekit fixture NAME -o FILE`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::CliError;

#[derive(Debug, Args)]
pub struct FixtureArgs {
    /// Fixture name.
    pub name: String,
    /// Output file (.stl, .obj or .3mf).
    #[arg(short, long)]
    pub output: PathBuf,
}

pub fn run(args: FixtureArgs) -> Result<ExitCode, CliError> {
    let _ = args;
    Ok(ExitCode::SUCCESS)
}
