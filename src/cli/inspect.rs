//! `tilekit inspect MODEL`.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::CliError;

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// Model file (.stl, .obj or .3mf), millimetres.
    pub model: PathBuf,
}

pub fn run(args: InspectArgs) -> Result<ExitCode, CliError> {
    let _ = args;
    Ok(ExitCode::SUCCESS)
}
