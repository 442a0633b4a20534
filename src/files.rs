//! Writing output files so that a failure never leaves half a file behind.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Write `bytes` to a new temporary file beside `path`, flush it to disk, then rename
/// it over `path`. On any failure (and on Ctrl-C, `crate::output::interrupt`) the
/// temporary file is removed and `path` is left as it was.
pub fn write_atomically(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    write_all_atomically(&[(path, bytes)])
}

/// Write several files so that either all of them are replaced or none: every one
/// goes to a temporary file first, and only when all are on disk are they renamed
/// into place (an `.x3g` that cannot be written leaves the old `.gcode` too).
pub fn write_all_atomically(files: &[(&Path, &[u8])]) -> std::io::Result<()> {
    let mut temps: Vec<PathBuf> = Vec::new();
    let result = (|| {
        for (path, bytes) in files {
            let temp = temporary_beside(path);
            temps.push(temp.clone());
            crate::output::interrupt::register(&temp);
            // Only a file created here may be removed on failure.
            let mut file = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&temp)?;
            file.write_all(bytes)?;
            file.sync_all()?;
        }
        crate::output::interrupt::critical(|| {
            for ((path, _), temp) in files.iter().zip(&temps) {
                std::fs::rename(temp, path)?;
            }
            Ok(())
        })
    })();
    for temp in &temps {
        if result.is_err() {
            let _ = std::fs::remove_file(temp);
        }
        crate::output::interrupt::unregister(temp);
    }
    result
}

/// A temporary file name beside `path`, `.NAME.<pid>.<n>.tmp`; leftovers of dead
/// processes with the same NAME are removed on the way.
fn temporary_beside(path: &Path) -> PathBuf {
    // Distinguishes concurrent writes from one process; the pid separates processes.
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let dir = crate::output::parent_of(path);
    let name = crate::output::name_of(path, "output");
    remove_stale_temporaries(&dir, &name);
    dir.join(format!(
        ".{name}.{}.{}.tmp",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    ))
}

fn remove_stale_temporaries(dir: &Path, name: &str) {
    let prefix = format!(".{name}.");
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(pid) = file
            .strip_prefix(&prefix)
            .and_then(|r| r.strip_suffix(".tmp"))
            .and_then(|r| r.split_once('.'))
            .filter(|(_, n)| n.parse::<u64>().is_ok())
            .and_then(|(pid, _)| pid.parse::<u32>().ok())
        else {
            continue;
        };
        if pid != std::process::id() && !crate::output::staging::process_alive(pid) {
            let _ = std::fs::remove_file(entry.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_the_target_and_leaves_no_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.txt");
        std::fs::write(&path, b"old").unwrap();
        write_atomically(&path, b"new").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"new");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_failed_second_file_leaves_the_first_untouched() {
        let dir = tempfile::tempdir().unwrap();
        let gcode = dir.path().join("job.gcode");
        std::fs::write(&gcode, b"old").unwrap();
        let x3g = dir.path().join("missing").join("job.x3g");
        assert!(write_all_atomically(&[(&gcode, b"new"), (&x3g, b"x")]).is_err());
        assert_eq!(std::fs::read(&gcode).unwrap(), b"old");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn temporaries_of_dead_processes_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let stale = dir.path().join(".out.txt.9999999.0.tmp");
        let unrelated = dir.path().join(".other.txt.9999999.0.tmp");
        std::fs::write(&stale, b"x").unwrap();
        std::fs::write(&unrelated, b"x").unwrap();
        write_atomically(&dir.path().join("out.txt"), b"new").unwrap();
        assert!(!stale.exists());
        assert!(
            unrelated.exists(),
            "another file's temporary: not this write's business"
        );
    }

    #[test]
    fn a_missing_folder_is_an_error_and_writes_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("missing").join("out.txt");
        assert!(write_atomically(&path, b"x").is_err());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }
}
