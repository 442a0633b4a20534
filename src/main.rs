//! The `tilekit` binary: parse arguments, run, print errors for people.

use std::process::ExitCode;

use clap::Parser;

fn main() -> ExitCode {
    restore_default_sigpipe();
    let cli = tilekit::cli::Cli::parse();
    match tilekit::cli::run(cli) {
        Ok(code) => code,
        Err(error) => {
            tilekit::cli::print_error(&error);
            ExitCode::from(error.exit_code())
        }
    }
}

/// Rust ignores SIGPIPE, so printing into a closed pipe (`tilekit inspect … | head`)
/// would panic. Restore the default: the process ends quietly, like other tools.
fn restore_default_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first thing in main, before any other thread exists; setting a
    // signal's disposition to the default has no other effect.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}
