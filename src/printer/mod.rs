//! Stage 11, print: G-code jobs to printers over a serial line (DESIGN.md, "Print
//! side"). Marlin G-code streaming in [`marlin`], MakerBot's s3g packets and x3g
//! files in [`s3g`], printer profiles in [`profile`], the job parser shared by both
//! in [`gcode`], the port behind a trait in [`port`], and the simulated printer the
//! tests talk to in [`sim`] (on a pseudo-terminal from [`pty`]).

pub mod gcode;
pub mod limits;
pub mod marlin;
pub mod port;
pub mod profile;
pub mod pty;
pub mod s3g;
pub mod sim;

use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use thiserror::Error;

/// Ctrl-C as the streaming loops see it: how many times it has been pressed. The
/// first press cancels safely (the rest of the job is dropped, heaters off, the
/// head lifted and parked); a second one stops at once.
#[derive(Debug, Clone, Default)]
pub struct Interrupt(Arc<AtomicUsize>);

impl Interrupt {
    pub fn press(&self) {
        self.0.fetch_add(1, Ordering::SeqCst);
    }

    /// Set the count (the signal watcher copies the handler's count).
    pub fn set(&self, presses: usize) {
        self.0.store(presses, Ordering::SeqCst);
    }

    pub fn presses(&self) -> usize {
        self.0.load(Ordering::SeqCst)
    }

    /// Pressed at least once: cancel.
    pub fn cancelled(&self) -> bool {
        self.presses() >= 1
    }

    /// Pressed twice: stop at once.
    pub fn aborted(&self) -> bool {
        self.presses() >= 2
    }
}

/// Everything that can stop `tilekit print`, `x3g` or `printer-sim`.
#[derive(Debug, Error)]
pub enum PrintError {
    #[error(transparent)]
    Profile(#[from] profile::ProfileError),
    #[error(transparent)]
    Gcode(#[from] gcode::GcodeError),
    #[error(transparent)]
    Port(#[from] port::PortError),
    #[error("printing {path} failed")]
    Stream {
        path: std::path::PathBuf,
        #[source]
        source: marlin::StreamError,
    },
    #[error("printing {path} failed")]
    S3g {
        path: std::path::PathBuf,
        #[source]
        source: s3g::S3gError,
    },
    #[error("cannot encode {path} as x3g")]
    Encode {
        path: std::path::PathBuf,
        #[source]
        source: s3g::EncodeError,
    },
    #[error("cannot write {path}")]
    Write {
        path: std::path::PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error(transparent)]
    FaultSpec(#[from] sim::faults::FaultSpecError),
    #[error("simulated printer")]
    Sim(#[source] sim::SimError),
    #[error(
        "--resume-from is not available for s3g printers (an x3g stream cannot restore the machine state yet)"
    )]
    ResumeS3g,
}

impl PrintError {
    /// 2 for input the user must fix (file, profile, port name), 1 for a printer
    /// or link failure.
    pub fn exit_code(&self) -> u8 {
        match self {
            PrintError::Profile(_)
            | PrintError::Gcode(_)
            | PrintError::Port(_)
            | PrintError::Encode { .. }
            | PrintError::FaultSpec(_)
            | PrintError::ResumeS3g => 2,
            PrintError::Stream {
                source: marlin::StreamError::Port(_) | marlin::StreamError::ResumeBeyondEnd { .. },
                ..
            } => 2,
            _ => 1,
        }
    }

    pub fn hint(&self) -> Option<&'static str> {
        match self {
            PrintError::Port(p) => p.hint(),
            PrintError::Stream {
                source: marlin::StreamError::Port(p),
                ..
            } => p.hint(),
            PrintError::Stream {
                source: marlin::StreamError::NeverAnswered { .. },
                ..
            } => {
                Some("check --baud and --protocol against the printer, and that it is switched on")
            }
            _ => None,
        }
    }
}
