//! Staging folders: a folder output is built in `.NAME.<pid>.partial` beside its
//! destination and renamed into place when complete, so a failed or interrupted run
//! never leaves half a folder, and an existing output is kept until the new one is
//! whole.

use std::path::{Path, PathBuf};

use super::{MARKER, MARKER_TEXT, OutputError, check_folder, interrupt, name_of, parent_of};

/// A folder being written; removed when dropped unless [`Staging::publish`]ed.
#[derive(Debug)]
pub struct Staging {
    path: PathBuf,
    dest: PathBuf,
    published: bool,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> OutputError + '_ {
    move |source| OutputError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Is process `pid` running? (On other systems than Unix: assumed so.)
pub fn process_alive(pid: u32) -> bool {
    #[cfg(unix)]
    {
        // SAFETY: signal 0 only asks whether the process exists.
        let r = unsafe { libc::kill(pid as libc::pid_t, 0) };
        r == 0 || std::io::Error::last_os_error().raw_os_error() != Some(libc::ESRCH)
    }
    #[cfg(not(unix))]
    {
        let _ = pid;
        true
    }
}

/// Leftovers of runs into `dest` whose process is gone: `.NAME.<pid>.partial` and
/// `.NAME.<pid>.old` folders beside it that carry the marker. Removed; their count.
pub fn remove_stale(dest: &Path) -> usize {
    let parent = parent_of(dest);
    let Some(name) = dest.file_name().map(|n| n.to_string_lossy().into_owned()) else {
        return 0;
    };
    let prefix = format!(".{name}.");
    let Ok(entries) = std::fs::read_dir(&parent) else {
        return 0;
    };
    let mut removed = 0;
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&prefix) else {
            continue;
        };
        let Some(pid) = rest
            .strip_suffix(".partial")
            .or_else(|| rest.strip_suffix(".old"))
            .and_then(|p| p.parse::<u32>().ok())
        else {
            continue;
        };
        let path = entry.path();
        if pid != std::process::id()
            && !process_alive(pid)
            && path.join(MARKER).is_file()
            && std::fs::remove_dir_all(&path).is_ok()
        {
            removed += 1;
        }
    }
    removed
}

impl Staging {
    /// A fresh staging folder for `dest` (stale ones of dead runs removed first),
    /// carrying the marker.
    pub fn new(dest: &Path) -> Result<Staging, OutputError> {
        remove_stale(dest);
        let name = name_of(dest, "output");
        let path = parent_of(dest).join(format!(".{name}.{}.partial", std::process::id()));
        if path.exists() {
            std::fs::remove_dir_all(&path).map_err(io(&path))?;
        }
        interrupt::register(&path);
        let staging = Staging {
            path,
            dest: dest.to_path_buf(),
            published: false,
        };
        std::fs::create_dir_all(&staging.path).map_err(io(&staging.path))?;
        std::fs::write(staging.path.join(MARKER), MARKER_TEXT).map_err(io(&staging.path))?;
        Ok(staging)
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Move the finished folder into place. An existing destination (checked again:
    /// empty, or written by tilekit and `force`) is set aside first and removed only
    /// once the new folder is in place; if the rename fails, it is put back.
    pub fn publish(mut self, force: bool) -> Result<(), OutputError> {
        check_folder(&self.dest, force, &[])?;
        let name = name_of(&self.dest, "output");
        let aside = parent_of(&self.dest).join(format!(".{name}.{}.old", std::process::id()));
        let (path, dest) = (self.path.clone(), self.dest.clone());
        interrupt::critical(|| {
            let had_old = dest.exists();
            if had_old {
                std::fs::rename(&dest, &aside).map_err(io(&dest))?;
            }
            if let Err(source) = std::fs::rename(&path, &dest) {
                if had_old {
                    let _ = std::fs::rename(&aside, &dest);
                }
                return Err(OutputError::Io { path: dest, source });
            }
            Ok::<bool, OutputError>(had_old)
        })
        .map(|had_old| {
            self.published = true;
            interrupt::unregister(&self.path);
            if had_old {
                let _ = std::fs::remove_dir_all(&aside);
            }
        })
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.published {
            let _ = std::fs::remove_dir_all(&self.path);
            interrupt::unregister(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dropped_staging_folder_leaves_nothing() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("kit");
        {
            let staging = Staging::new(&dest).unwrap();
            std::fs::write(staging.path().join("a.txt"), b"x").unwrap();
        }
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    #[test]
    fn publishing_replaces_a_marked_folder_and_keeps_the_marker() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("kit");
        let first = Staging::new(&dest).unwrap();
        std::fs::write(first.path().join("a.txt"), b"1").unwrap();
        first.publish(false).unwrap();
        assert!(dest.join(MARKER).is_file());
        let second = Staging::new(&dest).unwrap();
        std::fs::write(second.path().join("b.txt"), b"2").unwrap();
        assert!(matches!(
            second.publish(false),
            Err(OutputError::NotEmpty { .. })
        ));
        assert!(dest.join("a.txt").is_file(), "the old folder is kept");
        let third = Staging::new(&dest).unwrap();
        std::fs::write(third.path().join("b.txt"), b"2").unwrap();
        third.publish(true).unwrap();
        assert!(dest.join("b.txt").is_file() && !dest.join("a.txt").exists());
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn stale_folders_of_dead_runs_are_removed() {
        let dir = tempfile::tempdir().unwrap();
        let dest = dir.path().join("kit");
        // A pid above the kernel's pid_max (at most 2^22) is never alive.
        let dead = dir.path().join(".kit.9999999.partial");
        std::fs::create_dir(&dead).unwrap();
        std::fs::write(dead.join(MARKER), MARKER_TEXT).unwrap();
        let unmarked = dir.path().join(".kit.9999998.partial");
        std::fs::create_dir(&unmarked).unwrap();
        let staging = Staging::new(&dest).unwrap();
        assert!(!dead.exists(), "removed");
        assert!(unmarked.exists(), "not tilekit's: kept");
        drop(staging);
    }
}
