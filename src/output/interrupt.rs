//! Ctrl-C (and SIGTERM) for the commands that write files: what is half-written is
//! removed, and the command exits 130 saying "interrupted, nothing written".
//!
//! Every staging folder and temporary file is registered here while it exists
//! ([`register`], [`unregister`]). The handler runs on a thread of its own (the
//! `ctrlc` crate), takes the registry's lock, removes what it holds and ends the
//! process. Renaming outputs into place runs under the same lock
//! ([`critical`]), so an interrupt lands either before a rename (and the old output
//! is kept) or after it (and the new one is complete), never between.
//!
//! `tilekit print` does not use this: it stops the printer safely itself
//! (src/cli/print.rs).

use std::path::{Path, PathBuf};
use std::sync::Mutex;

static REGISTRY: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());

/// Exit status after an interrupt (128 + SIGINT, as shells report it).
pub const EXIT_INTERRUPTED: i32 = 130;

/// Note `path` (a staging folder or a temporary file) as half-written until
/// [`unregister`]ed.
pub fn register(path: &Path) {
    lock().push(path.to_path_buf());
}

/// `path` is complete (renamed into place) or removed.
pub fn unregister(path: &Path) {
    let mut list = lock();
    if let Some(i) = list.iter().position(|p| p == path) {
        list.swap_remove(i);
    }
}

/// Run `f` (renames into place) where no interrupt can cut it in two.
pub fn critical<T>(f: impl FnOnce() -> T) -> T {
    let _guard = lock();
    f()
}

fn lock() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    // A panic elsewhere while holding the lock leaves a usable list.
    REGISTRY.lock().unwrap_or_else(|e| e.into_inner())
}

/// Install the handler (once per process; later calls do nothing). Commands that
/// write files call this first.
pub fn install() {
    // An error means a handler is installed already (e.g. twice in tests).
    let _ = ctrlc::set_handler(|| {
        let list = lock();
        for path in list.iter() {
            if path.is_dir() {
                let _ = std::fs::remove_dir_all(path);
            } else {
                let _ = std::fs::remove_file(path);
            }
        }
        eprintln!("\ninterrupted, nothing written");
        // Not `std::process::exit`: other threads may be inside Manifold's C++ code,
        // and running static destructors under them can crash on the way out.
        #[cfg(unix)]
        // SAFETY: _exit ends the process at once; nothing after it runs.
        unsafe {
            libc::_exit(EXIT_INTERRUPTED)
        }
        #[cfg(not(unix))]
        std::process::exit(EXIT_INTERRUPTED)
    });
}
