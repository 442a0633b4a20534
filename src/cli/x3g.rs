//! `tilekit x3g FILE.gcode -o FILE.x3g`: encode a job for a MakerBot Replicator 2.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::CliError;
use crate::files::write_atomically;
use crate::printer::profile::{self, ProfileError};
use crate::printer::{PrintError, gcode, s3g};

#[derive(Debug, Args)]
pub struct X3gArgs {
    /// The job: a G-code file.
    pub file: PathBuf,
    /// Where to write the x3g file.
    #[arg(short, long, value_name = "FILE.x3g")]
    pub output: PathBuf,
    /// Printer profile with an [s3g] machine table.
    #[arg(long, value_name = "PROFILE", default_value = "makerbot-replicator-2")]
    pub printer: String,
}

pub fn run(args: X3gArgs) -> Result<ExitCode, CliError> {
    crate::output::check_file(&args.output, &[&args.file])?;
    encode(&args).map_err(CliError::Printer)
}

fn encode(args: &X3gArgs) -> Result<ExitCode, PrintError> {
    let profile = profile::load(&args.printer, &profile::default_dir())?;
    let limits = profile.job_limits();
    let machine = profile.s3g.ok_or_else(|| ProfileError::MissingS3g {
        path: PathBuf::from(&args.printer),
    })?;
    let job = gcode::read_job(&args.file)?;
    gcode::check_job(&job, &args.file.display().to_string(), &limits)?;
    // The build name the printer shows: the output's stem, as GPX does.
    let name = args
        .output
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    let commands =
        s3g::x3g::encode(&job, &machine, &name).map_err(|source| PrintError::Encode {
            path: args.file.clone(),
            source,
        })?;
    let bytes = s3g::x3g::to_bytes(&commands);
    write_atomically(&args.output, &bytes).map_err(|source| PrintError::Write {
        path: args.output.clone(),
        source,
    })?;
    println!(
        "wrote {} ({} commands, {} bytes)",
        args.output.display(),
        commands.len(),
        bytes.len()
    );
    Ok(ExitCode::SUCCESS)
}
