//! Command line: argument parsing and composition of stages. No work lives here.

mod analyze;
mod fixture;
mod inspect;
mod instructions;
mod kit;
mod plate;
mod print;
mod printer_sim;
mod progress;
mod render;
mod search_progress;
mod simplify;
mod slice;
mod variants;
mod x3g;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, Parser, Subcommand};
use thiserror::Error;

use crate::mesh;

/// tilekit: turn a 3D model into a print-ready construction kit.
#[derive(Debug, Parser)]
#[command(name = "tilekit", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Load a model, validate it and count its features (regions, lines, corners).
    Inspect(inspect::InspectArgs),
    /// Find the model's r-symmetric corners and cut its surface into r-microtiles:
    /// report the tiles, their types and the tile graph (paper Sec. 3).
    Analyze(analyze::AnalyzeArgs),
    /// The whole job: turn a model into a checked construction kit in one folder
    /// (pieces as STL and 3MF, assembly, OpenSCAD script, report, pictures).
    Kit(kit::KitArgs),
    /// Build the shape variations a kit folder allows from its own pieces: each cut
    /// pair shortened and lengthened by whole periods, and swaps of rigid types with
    /// congruent mating faces (Sec. 4.5, 6); STL, pictures and variants.json.
    Variants(variants::VariantsArgs),
    /// Draw a kit folder's assembly booklet as a PDF: cover, print sheet per plate,
    /// parts list, and numbered steps in the kit's checked assembly order.
    Instructions(instructions::InstructionsArgs),
    /// Simplify a tile graph into a few block types that keep the model's
    /// variability: global cuts, joint edge collapses, tile replacement and a search
    /// over the paper's cost (Sec. 4).
    Simplify(simplify::SimplifyArgs),
    /// Draw a model to a PNG picture, optionally with its planar regions coloured.
    Render(render::RenderArgs),
    /// Build one of the bundled test models as a closed solid and write it to a file.
    Fixture(fixture::FixtureArgs),
    /// Lay out every piece a kit needs on the printer's build plates: a print
    /// orientation per type, copies per instance, as few plates as possible (3MF
    /// per plate, counts, report).
    Plate(plate::PlateArgs),
    /// Slice a plate (or one piece) to G-code for a printer: layers, perimeters,
    /// infill, solid top and bottom, skirt, retraction; the built-in slicer or
    /// PrusaSlicer; for a MakerBot also the .x3g.
    Slice(slice::SliceArgs),
    /// Stream a G-code job to a printer over a serial port (Marlin or MakerBot s3g).
    Print(print::PrintArgs),
    /// Encode a G-code job as an x3g file for a MakerBot Replicator 2.
    X3g(x3g::X3gArgs),
    /// Run a simulated printer on a pseudo-terminal (prints its device path).
    PrinterSim(printer_sim::PrinterSimArgs),
}

/// How to read a model; shared by every command that takes one.
#[derive(Debug, Clone, Args)]
pub struct LoadArgs {
    /// Weld, reorient, drop degenerate triangles and fill simple holes instead of
    /// refusing a broken model; every change is reported.
    #[arg(long)]
    pub repair: bool,
    /// Multiply all coordinates by this factor (STL has no units; mm are assumed).
    #[arg(long, value_name = "FACTOR")]
    pub scale: Option<f64>,
    /// Scale uniformly so that the model is this tall along z, in mm.
    #[arg(long, value_name = "MM")]
    pub fit_height: Option<f64>,
}

impl LoadArgs {
    pub fn options(&self) -> mesh::LoadOptions {
        mesh::LoadOptions {
            repair: self.repair,
            scale: self.scale,
            fit_height: self.fit_height,
            ..Default::default()
        }
    }
}

/// Everything that can stop a command, with the file it concerns.
#[derive(Debug, Error)]
pub enum CliError {
    #[error("cannot load {path}")]
    Load {
        path: PathBuf,
        #[source]
        source: mesh::LoadError,
    },
    #[error("cannot write {path}")]
    Write {
        path: PathBuf,
        #[source]
        source: mesh::WriteError,
    },
    #[error("cannot build fixture {name}")]
    Fixture {
        name: String,
        #[source]
        source: crate::fixtures::FixtureError,
    },
    #[error(transparent)]
    Pipeline(crate::pipeline::PipelineError),
    #[error("tile graph")]
    TileGraph(#[source] crate::tiles::json::TileGraphError),
    #[error("grammar simplification failed")]
    Grammar(#[source] crate::grammar::GrammarError),
    #[error("grammar file")]
    GrammarFile(#[source] crate::grammar::json::GrammarFileError),
    #[error("cannot draw the picture")]
    Render(#[source] crate::render::RenderError),
    #[error("{0}")]
    Output(String),
    /// Input the user must fix (e.g. a folder that is not a kit).
    #[error("{0}")]
    Input(String),
    #[error(transparent)]
    Printer(crate::printer::PrintError),
    /// An output place refused before any work (src/output): the user must choose
    /// another.
    #[error(transparent)]
    Destination(#[from] crate::output::OutputError),
}

impl CliError {
    /// Exit status: 2 for input the user must fix, 1 for everything else.
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::Load { .. } | CliError::Input(_) | CliError::Destination(_) => 2,
            CliError::Pipeline(crate::pipeline::PipelineError::Radius { .. }) => 2,
            CliError::Printer(e) => e.exit_code(),
            _ => 1,
        }
    }

    fn hint(&self) -> Option<&'static str> {
        match self {
            CliError::Load { source, .. } => source.hint(),
            CliError::Printer(e) => e.hint(),
            _ => None,
        }
    }
}

/// Print an error and its causes, one per line, then a hint when there is one.
pub fn print_error(error: &CliError) {
    eprintln!("error: {error}");
    let mut source = std::error::Error::source(error);
    while let Some(cause) = source {
        eprintln!("  caused by: {cause}");
        source = cause.source();
    }
    if let Some(hint) = error.hint() {
        eprintln!("hint: {hint}");
    }
}

/// An error and its causes on one line ("a: b: c"), for a report.
pub fn error_chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        text.push_str(": ");
        text.push_str(&cause.to_string());
        source = cause.source();
    }
    text
}

pub fn run(cli: Cli) -> Result<ExitCode, CliError> {
    // Ctrl-C removes what is half-written; `print` stops the printer safely itself,
    // and the simulator writes nothing but its log.
    if !matches!(cli.command, Command::Print(_) | Command::PrinterSim(_)) {
        crate::output::interrupt::install();
    }
    match cli.command {
        Command::Inspect(args) => inspect::run(args),
        Command::Fixture(args) => fixture::run(args),
        Command::Analyze(args) => analyze::run(args),
        Command::Kit(args) => kit::run(args),
        Command::Variants(args) => variants::run(args),
        Command::Instructions(args) => instructions::run(args),
        Command::Render(args) => render::run(args),
        Command::Simplify(args) => simplify::run(args),
        Command::Plate(args) => plate::run(args),
        Command::Slice(args) => slice::run(args),
        Command::Print(args) => print::run(args),
        Command::X3g(args) => x3g::run(args),
        Command::PrinterSim(args) => printer_sim::run(args),
    }
}
