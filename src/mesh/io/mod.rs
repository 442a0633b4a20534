//! Reading and writing mesh files: STL (ascii and binary, via `stl_io`), OBJ (via
//! `tobj`) and 3MF (zip + XML core specification). Readers return the triangles as
//! the file states them, unwelded and unvalidated; [`crate::mesh::load`] does the rest.

pub mod obj;
pub mod stl;
pub mod threemf;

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

    // --- STL ---
    #[error(
        "not an STL file: it does not start with \"solid\" (ASCII STL) and its {actual} bytes \
         are too few for a binary STL (at least 84: 80-byte header and triangle count)"
    )]
    StlTooShort { actual: u64 },
    #[error(
        "truncated binary STL: header says {triangles} triangles (needs {needed} bytes), \
         file has {actual} bytes"
    )]
    StlTruncated {
        triangles: u32,
        needed: u64,
        actual: u64,
    },
    #[error(
        "binary STL has trailing bytes: header says {triangles} triangles (needs {needed} \
         bytes), file has {actual} bytes"
    )]
    StlTrailingBytes {
        triangles: u32,
        needed: u64,
        actual: u64,
    },
    #[error("ASCII STL, solid {solid}, facet {facet}: {message}")]
    StlAscii {
        solid: usize,
        facet: usize,
        message: String,
    },

    // --- OBJ ---
    #[error("OBJ line {line}: {message}")]
    ObjLine { line: usize, message: String },
    #[error(
        "OBJ line {line}: face refers to {kind} {index}, but only {defined} {kind}s are \
         defined before it"
    )]
    ObjIndexOutOfRange {
        line: usize,
        kind: &'static str,
        index: i64,
        defined: usize,
    },
    #[error("OBJ: {message}")]
    Obj { message: String },

    // --- 3MF ---
    #[error("not a 3MF file: not a zip archive ({message})")]
    ThreeMfNotZip { message: String },
    #[error("3MF: the package has no model part {part} ({reason})")]
    ThreeMfMissingPart { part: String, reason: String },
    #[error("3MF part {part}: {message}")]
    ThreeMfPart { part: String, message: String },
    #[error("3MF part {part}, line {line}: XML error: {message}")]
    ThreeMfXml {
        part: String,
        line: usize,
        message: String,
    },
    #[error(
        "3MF part {part}, line {line}: <{element}> is missing required attribute \"{attribute}\""
    )]
    ThreeMfMissingAttribute {
        part: String,
        line: usize,
        element: &'static str,
        attribute: &'static str,
    },
    #[error(
        "3MF part {part}, line {line}: <{element}> attribute {attribute}=\"{value}\" is not a \
         valid {}",
        threemf::expected_value(attribute)
    )]
    ThreeMfBadNumber {
        part: String,
        line: usize,
        element: &'static str,
        attribute: &'static str,
        value: String,
    },
    #[error(
        "3MF part {part}, object {object}: triangle {triangle} refers to vertex {index}, \
         but the object has only {vertices} vertices"
    )]
    ThreeMfIndexOutOfRange {
        part: String,
        object: u32,
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    #[error("3MF part {part}: {referrer} refers to object id {object}, which is not defined")]
    ThreeMfUnknownObject {
        part: String,
        object: u32,
        referrer: String,
    },
    #[error("3MF part {part}: components form a cycle: objects {cycle}")]
    ThreeMfComponentCycle { part: String, cycle: String },
    #[error("3MF part {part}, object {object}: {message}")]
    ThreeMfObject {
        part: String,
        object: u32,
        message: String,
    },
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
    #[error("cannot write vertex {vertex}: coordinate {position:?} is not finite")]
    NonFiniteVertex { vertex: usize, position: [f64; 3] },
    #[error(
        "cannot write triangle {triangle}: vertex index {index} is out of range ({vertices} vertices)"
    )]
    BadIndex {
        triangle: usize,
        index: u32,
        vertices: usize,
    },
    #[error("cannot write STL: {triangles} triangles do not fit the 32-bit triangle count")]
    TooManyTriangles { triangles: usize },
    #[error("cannot build the 3MF package: {message}")]
    Package { message: String },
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

/// Read a mesh file as its objects: a 3MF's build items one by one, any other
/// format as one object.
pub fn read_file_objects(path: &Path) -> Result<Vec<Mesh>, ReadError> {
    if FileFormat::from_path(path) != Some(FileFormat::ThreeMf) {
        return Ok(vec![read_file(path)?]);
    }
    let bytes = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if bytes.is_empty() {
        return Err(ReadError::Empty);
    }
    threemf::read_items(&bytes)
}

/// Parse a mesh from bytes in the given format.
pub fn read_bytes(bytes: &[u8], format: FileFormat) -> Result<Mesh, ReadError> {
    if bytes.is_empty() {
        return Err(ReadError::Empty);
    }
    match format {
        FileFormat::Stl => stl::read(bytes),
        FileFormat::Obj => obj::read(bytes),
        FileFormat::ThreeMf => threemf::read(bytes),
    }
}

/// Serialize a mesh in the given format (STL is binary; 3MF has one object).
pub fn write_bytes(mesh: &Mesh, format: FileFormat) -> Result<Vec<u8>, WriteError> {
    match format {
        FileFormat::Stl => stl::write(mesh),
        FileFormat::Obj => {
            check_writable(mesh)?;
            Ok(obj::write(mesh))
        }
        FileFormat::ThreeMf => threemf::write_objects(&[("mesh", mesh)]),
    }
}

/// Write a mesh file, choosing the format by extension. Writes to a temporary file
/// beside the target and renames it, so a failed write leaves nothing half-written.
pub fn write_file(path: &Path, mesh: &Mesh) -> Result<(), WriteError> {
    let format = FileFormat::from_path(path).ok_or_else(|| WriteError::UnknownFormat {
        path: path.to_path_buf(),
    })?;
    let bytes = write_bytes(mesh, format)?;
    write_atomically(path, &bytes)
}

/// Write a 3MF file with several named objects, each its own object and build item
/// (unit millimetre). The extension of `path` is not checked.
pub fn write_3mf_objects(path: &Path, objects: &[(&str, &Mesh)]) -> Result<(), WriteError> {
    let bytes = threemf::write_objects(objects)?;
    write_atomically(path, &bytes)
}

/// Writers index positions and print numbers, so refuse what they cannot represent.
fn check_writable(mesh: &Mesh) -> Result<(), WriteError> {
    if let Some((vertex, p)) = mesh
        .positions
        .iter()
        .enumerate()
        .find(|(_, p)| !p.is_finite())
    {
        return Err(WriteError::NonFiniteVertex {
            vertex,
            position: p.to_array(),
        });
    }
    for (triangle, t) in mesh.triangles.iter().enumerate() {
        if let Some(&index) = t.iter().find(|&&i| i as usize >= mesh.positions.len()) {
            return Err(WriteError::BadIndex {
                triangle,
                index,
                vertices: mesh.positions.len(),
            });
        }
    }
    Ok(())
}

fn write_atomically(path: &Path, bytes: &[u8]) -> Result<(), WriteError> {
    crate::files::write_atomically(path, bytes).map_err(|source| WriteError::Io {
        path: path.to_path_buf(),
        source,
    })
}
