//! Reading and writing mesh files: STL (ascii and binary, via `stl_io`), OBJ (via
//! `tobj`) and 3MF (zip + XML core specification). Readers return the triangles as
//! the file states them, unwelded and unvalidated; [`crate::mesh::load`] does the rest.

use std::path::{Path, PathBuf};

use thiserror::Error;

use super::Mesh;

/// Mesh file formats tilekit reads and writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileFormat {
    Stl,
    Obj,
    ThreeMf,
}

impl FileFormat {
    /// Format from a file name's extension (case-insensitive).
    pub fn from_path(path: &Path) -> Option<FileFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "stl" => Some(FileFormat::Stl),
            "obj" => Some(FileFormat::Obj),
            "3mf" => Some(FileFormat::ThreeMf),
            _ => None,
        }
    }
}

#[derive(Debug, Error)]
pub enum ReadError {
    #[error("cannot read {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: unknown mesh format (expected .stl, .obj or .3mf)")]
    UnknownFormat { path: PathBuf },
    #[error("the file is empty")]
    Empty,
    #[error("malformed {format:?} file: {message}")]
    Malformed { format: FileFormat, message: String },
}

#[derive(Debug, Error)]
pub enum WriteError {
    #[error("cannot write {path}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: unknown mesh format (expected .stl, .obj or .3mf)")]
    UnknownFormat { path: PathBuf },
}

/// Read a mesh file, choosing the format by extension.
pub fn read_file(path: &Path) -> Result<Mesh, ReadError> {
    let format = FileFormat::from_path(path).ok_or_else(|| ReadError::UnknownFormat {
        path: path.to_path_buf(),
    })?;
    let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    read_bytes(&bytes, format)
}

/// Parse a mesh from bytes in the given format.
pub fn read_bytes(bytes: &[u8], format: FileFormat) -> Result<Mesh, ReadError> {
    let _ = (bytes, format);
    todo!("mesh readers")
}

/// Write a mesh file, choosing the format by extension. Writes to a temporary file
/// beside the target and renames it, so a failed write leaves nothing half-written.
pub fn write_file(path: &Path, mesh: &Mesh) -> Result<(), WriteError> {
    let _ = (path, mesh);
    todo!("mesh writers")
}
