//! Output safety: where a command may write, checked before any work starts
//! (issue 15; docs/reliability.md).
//!
//! Every command that writes goes through here:
//! - a file output ([`check_file`]) must not be a folder, a device or other special
//!   file, or one of the command's inputs, and its folder must take a new file;
//! - a folder output ([`check_folder`]) must not be `.`, `..`, the working folder or
//!   one of its ancestors, or a folder that holds an input; an existing folder that
//!   holds anything is replaced only with `--force`, and only when tilekit wrote it
//!   (it carries [`MARKER`], or a `kit.json` with tilekit's format tag);
//! - folders are built in a staging folder beside their destination and renamed
//!   into place ([`staging::Staging`]); files are written to a temporary file and
//!   renamed (`crate::files::write_atomically`). Both are removed on every error
//!   path and on Ctrl-C ([`interrupt`]), and stale ones left by dead processes are
//!   removed by the next run into the same place.

pub mod interrupt;
pub mod staging;

use std::path::{Component, Path, PathBuf};

use thiserror::Error;

/// The file that marks a folder as written by tilekit (kit, plates, variants, and
/// staging folders): `--force` replaces only such folders.
pub const MARKER: &str = ".tilekit-output";

/// What [`MARKER`] holds: a line a person who finds the file can read.
pub const MARKER_TEXT: &str = "This folder was written by tilekit. `--force` may replace it.\n";

#[derive(Debug, Error)]
pub enum OutputError {
    #[error("refusing to write {path}: {reason}")]
    Refused { path: PathBuf, reason: String },
    #[error(
        "{path} exists and is not empty; pass --force to replace it (--force replaces only a folder that tilekit wrote)"
    )]
    NotEmpty { path: PathBuf },
    #[error(
        "refusing to replace {path} even with --force: tilekit did not write it (it has no {MARKER} file and no tilekit kit.json; it holds {example}); choose a new or empty folder"
    )]
    NotOurs { path: PathBuf, example: String },
    #[error("{path} exists and is not a folder")]
    NotAFolder { path: PathBuf },
    #[error("cannot write into {folder}: {source}")]
    NotWritable {
        folder: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

fn refused(path: &Path, reason: impl Into<String>) -> OutputError {
    OutputError::Refused {
        path: path.to_path_buf(),
        reason: reason.into(),
    }
}

/// `path` made absolute with `.` and `..` resolved, following symbolic links in the
/// part that exists (so two names of one place compare equal).
pub fn resolve(path: &Path) -> PathBuf {
    let absolute = std::path::absolute(path).unwrap_or_else(|_| path.to_path_buf());
    // The longest existing prefix, canonicalised; the rest appended lexically.
    let mut existing = absolute.clone();
    let mut rest: Vec<std::ffi::OsString> = Vec::new();
    loop {
        if let Ok(mut out) = existing.canonicalize() {
            for part in rest.iter().rev() {
                match Path::new(part).components().next() {
                    Some(Component::ParentDir) => {
                        out.pop();
                    }
                    Some(Component::CurDir) | None => {}
                    _ => out.push(part),
                }
            }
            return out;
        }
        let Some(last) = existing.components().next_back() else {
            return absolute;
        };
        rest.push(last.as_os_str().to_os_string());
        if !existing.pop() {
            return absolute;
        }
    }
}

/// The same file as `other` (equal resolved paths, or the same inode: a hard link).
fn same_file(a: &Path, b: &Path) -> bool {
    if resolve(a) == resolve(b) {
        return true;
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        if let (Ok(x), Ok(y)) = (std::fs::metadata(a), std::fs::metadata(b)) {
            return x.dev() == y.dev() && x.ino() == y.ino();
        }
    }
    false
}

/// The folder a new file at `path` goes into.
pub(crate) fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// The last component of `path` as text, or `fallback` when it has none; staging and
/// temporary names are made from it.
pub(crate) fn name_of(path: &Path, fallback: &str) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| fallback.to_owned())
}

/// Can a new file be made in `folder`? Tried with a probe file, removed at once.
fn check_writable(folder: &Path) -> Result<(), OutputError> {
    match std::fs::metadata(folder) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => {
            return Err(refused(
                folder,
                "it is not a folder, so nothing can be written into it",
            ));
        }
        Err(source) => {
            return Err(OutputError::NotWritable {
                folder: folder.to_path_buf(),
                source,
            });
        }
    }
    let probe = folder.join(format!(".tilekit-probe.{}", std::process::id()));
    match std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
    {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(source) => Err(OutputError::NotWritable {
            folder: folder.to_path_buf(),
            source,
        }),
    }
}

/// What kind of thing is at `path`, for an error message (None when it is a regular
/// file or a folder).
fn special_kind(meta: &std::fs::Metadata) -> Option<&'static str> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let t = meta.file_type();
        if t.is_block_device() || t.is_char_device() {
            return Some("a device");
        }
        if t.is_fifo() {
            return Some("a named pipe");
        }
        if t.is_socket() {
            return Some("a socket");
        }
    }
    if meta.is_file() || meta.is_dir() {
        None
    } else {
        Some("not a regular file")
    }
}

/// May a command write the file `path`, given its `inputs`? Checked before the
/// command computes anything.
pub fn check_file(path: &Path, inputs: &[&Path]) -> Result<(), OutputError> {
    if path.as_os_str().is_empty() {
        return Err(refused(path, "the output path is empty"));
    }
    if let Ok(meta) = std::fs::metadata(path) {
        if meta.is_dir() {
            return Err(refused(path, "it is a folder; give a file name"));
        }
        if let Some(kind) = special_kind(&meta) {
            return Err(refused(
                path,
                format!("it is {kind}; tilekit writes only regular files"),
            ));
        }
    }
    for input in inputs {
        if same_file(path, input) {
            return Err(refused(
                path,
                format!(
                    "it is the input {}; writing it would destroy the input (choose another output name)",
                    input.display()
                ),
            ));
        }
    }
    check_writable(&parent_of(path))
}

/// Does `dir` carry tilekit's mark: [`MARKER`], or a `kit.json` in tilekit's format?
pub fn written_by_tilekit(dir: &Path) -> bool {
    if dir.join(MARKER).is_file() {
        return true;
    }
    // Kits written before the marker existed.
    std::fs::read_to_string(dir.join("kit.json"))
        .ok()
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .is_some_and(|v| v["format"] == crate::blocks::folder::FORMAT)
}

/// May a command write the folder `dir` (replacing it only with `force`), given its
/// `inputs`? Checked before the command computes anything.
pub fn check_folder(dir: &Path, force: bool, inputs: &[&Path]) -> Result<(), OutputError> {
    if dir.as_os_str().is_empty() {
        return Err(refused(dir, "the output path is empty"));
    }
    if matches!(
        dir.components().next_back(),
        Some(Component::CurDir) | Some(Component::ParentDir)
    ) {
        return Err(refused(
            dir,
            "`.` and `..` name folders that hold other things; give the kit a folder of its own, e.g. `-o my-kit`",
        ));
    }
    let resolved = resolve(dir);
    if resolved.parent().is_none() {
        return Err(refused(dir, "it is the root of the file system"));
    }
    if let Ok(cwd) = std::env::current_dir().map(|c| resolve(&c))
        && cwd.starts_with(&resolved)
    {
        return Err(refused(
            dir,
            format!(
                "it is the working folder {} or one of its ancestors",
                cwd.display()
            ),
        ));
    }
    for input in inputs {
        if resolve(input).starts_with(&resolved) {
            return Err(refused(
                dir,
                format!(
                    "it holds the input {}, which replacing the folder would delete",
                    input.display()
                ),
            ));
        }
    }
    match std::fs::symlink_metadata(dir) {
        Err(_) => {}
        Ok(meta) if !meta.is_dir() => {
            return Err(OutputError::NotAFolder {
                path: dir.to_path_buf(),
            });
        }
        Ok(_) => {
            let mut entries = std::fs::read_dir(dir).map_err(|source| OutputError::Io {
                path: dir.to_path_buf(),
                source,
            })?;
            if let Some(first) = entries.next() {
                if !force {
                    return Err(OutputError::NotEmpty {
                        path: dir.to_path_buf(),
                    });
                }
                if !written_by_tilekit(dir) {
                    let example = first
                        .map(|e| e.file_name().to_string_lossy().into_owned())
                        .unwrap_or_else(|_| "entries".to_owned());
                    return Err(OutputError::NotOurs {
                        path: dir.to_path_buf(),
                        example,
                    });
                }
            }
        }
    }
    check_writable(&parent_of(&resolved))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn resolve_names_one_place_one_way() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().canonicalize().unwrap();
        std::fs::create_dir(base.join("a")).unwrap();
        assert_eq!(resolve(&base.join("a/../a/./b")), base.join("a/b"));
        assert_eq!(resolve(&base.join("a/b/..")), base.join("a"));
        assert_eq!(resolve(&base.join("a/x/../y")), base.join("a/y"));
        assert_eq!(resolve(&base.join("a/..")), base);
    }

    #[test]
    fn a_file_output_may_not_be_its_input_a_folder_or_a_device() {
        let dir = tempfile::tempdir().unwrap();
        let input = dir.path().join("in.stl");
        std::fs::write(&input, b"x").unwrap();
        assert!(check_file(&input, &[&input]).is_err());
        let other_name = dir.path().join(".").join("in.stl");
        assert!(check_file(&other_name, &[&input]).is_err());
        let link = dir.path().join("link.stl");
        std::fs::hard_link(&input, &link).unwrap();
        assert!(check_file(&link, &[&input]).is_err());
        assert!(check_file(dir.path(), &[]).is_err());
        assert!(check_file(Path::new("/dev/null"), &[]).is_err());
        assert!(check_file(&dir.path().join("out.gcode"), &[&input]).is_ok());
        assert!(check_file(&dir.path().join("missing/out.gcode"), &[]).is_err());
        // The probe leaves nothing behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
    }

    #[test]
    fn force_replaces_only_a_folder_tilekit_wrote() {
        let dir = tempfile::tempdir().unwrap();
        let kit = dir.path().join("kit");
        std::fs::create_dir(&kit).unwrap();
        assert!(check_folder(&kit, false, &[]).is_ok(), "empty");
        std::fs::write(kit.join("notes.txt"), b"mine").unwrap();
        assert!(matches!(
            check_folder(&kit, false, &[]),
            Err(OutputError::NotEmpty { .. })
        ));
        assert!(matches!(
            check_folder(&kit, true, &[]),
            Err(OutputError::NotOurs { .. })
        ));
        std::fs::write(kit.join(MARKER), MARKER_TEXT).unwrap();
        assert!(check_folder(&kit, true, &[]).is_ok());
        let model = kit.join("model.stl");
        std::fs::write(&model, b"x").unwrap();
        assert!(
            check_folder(&kit, true, &[&model]).is_err(),
            "holds the input"
        );
        assert!(check_folder(Path::new("."), true, &[]).is_err());
        assert!(check_folder(Path::new(".."), true, &[]).is_err());
        assert!(check_folder(Path::new("/"), true, &[]).is_err());
        let cwd = std::env::current_dir().unwrap();
        assert!(check_folder(&cwd, true, &[]).is_err());
        assert!(check_folder(cwd.parent().unwrap(), true, &[]).is_err());
    }
}
