//! The kit folder: what `tilekit kit` writes and `tilekit variants` reads back.
//!
//! - `kit.json`: format `tilekit-kit`, version 1: the parameters, every type (name,
//!   kind, volume, size, instances), every instance (type, pose, tile-graph members,
//!   volumes, congruence), the cut planes and chosen cut pairs, the volumes of the
//!   partition identity, and the checks (docs/formats.md);
//! - `model.stl`: the loaded model (welded, in mm), which `kit.scad` cuts;
//! - `pieces/<type>.stl`: the printed solid of each type, in the type's frame;
//! - `pieces/exact/<type>.stl`: the same without clearance (what variants are built
//!   from: pieces that touch exactly);
//! - `kit.3mf`, `assembly.3mf`, `kit.scad`, `assembly.png`, `pieces/<type>.png`: the
//!   exports ([`super::export`]), written by `tilekit kit` into the same staging
//!   folder.
//!
//! The folder is written in a staging folder beside its destination and renamed into
//! place (`crate::output::staging`), so a failed run never leaves half a kit.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::Kit;
use crate::mesh::{self, Mesh};

pub const FORMAT: &str = "tilekit-kit";
pub const VERSION: u32 = 1;

#[derive(Debug, Error)]
pub enum KitFolderError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Mesh {
        path: PathBuf,
        #[source]
        source: mesh::WriteError,
    },
    #[error("{path}: cannot read the mesh: {source}")]
    ReadMesh {
        path: PathBuf,
        #[source]
        source: mesh::io::ReadError,
    },
    #[error("{path}: not a kit description: {problem}")]
    Format { path: PathBuf, problem: String },
    #[error(
        "{dir} is not a finished kit: it has no check report (report.json); a kit that tilekit was still writing, or whose run stopped, is never used"
    )]
    Unfinished { dir: PathBuf },
}

/// `kit.json` as written: a header and the kit.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct KitFile<T> {
    pub format: String,
    pub version: u32,
    /// The model file the kit was made from, as given.
    pub source: Option<String>,
    #[serde(flatten)]
    pub kit: T,
}

fn write_mesh(path: PathBuf, mesh: &Mesh) -> Result<(), KitFolderError> {
    mesh::io::write_file(&path, mesh).map_err(|source| KitFolderError::Mesh { path, source })
}

/// Write `kit.json`, `model.stl` and the pieces into `dir` (which exists).
pub fn write_kit_files(
    dir: &Path,
    kit: &Kit,
    model: &Mesh,
    source: Option<&str>,
) -> Result<(), KitFolderError> {
    let exact = dir.join("pieces").join("exact");
    std::fs::create_dir_all(&exact).map_err(|source| KitFolderError::Io {
        path: exact.clone(),
        source,
    })?;
    write_mesh(dir.join("model.stl"), model)?;
    for t in &kit.types {
        write_mesh(dir.join("pieces").join(format!("{}.stl", t.name)), &t.solid)?;
        write_mesh(exact.join(format!("{}.stl", t.name)), &t.exact)?;
    }
    let file = KitFile {
        format: FORMAT.to_owned(),
        version: VERSION,
        source: source.map(str::to_owned),
        kit,
    };
    let path = dir.join("kit.json");
    let text = serde_json::to_string_pretty(&file).expect("a kit always serializes");
    crate::files::write_atomically(&path, text.as_bytes())
        .map_err(|source| KitFolderError::Io { path, source })
}

/// The kit in `dir` was finished: `tilekit kit` wrote its check report
/// (`report.json`, format `tilekit-report`), the last file it writes. Whether every
/// check passed.
pub fn check_report(dir: &Path) -> Result<bool, KitFolderError> {
    let report = std::fs::read_to_string(dir.join("report.json"))
        .ok()
        .and_then(|text| serde_json::from_str::<serde_json::Value>(&text).ok())
        .filter(|v| v["format"] == "tilekit-report");
    match report {
        Some(v) => Ok(v["passed"].as_bool().unwrap_or(false)),
        None => Err(KitFolderError::Unfinished {
            dir: dir.to_path_buf(),
        }),
    }
}

/// Read a kit folder back: the kit (with each type's printed and exact solids) and
/// the model.
pub fn read_kit(dir: &Path) -> Result<(Kit, Mesh, Option<String>), KitFolderError> {
    let path = dir.join("kit.json");
    let text = std::fs::read_to_string(&path).map_err(|source| KitFolderError::Io {
        path: path.clone(),
        source,
    })?;
    let file: KitFile<Kit> = serde_json::from_str(&text).map_err(|e| KitFolderError::Format {
        path: path.clone(),
        problem: e.to_string(),
    })?;
    if file.format != FORMAT || file.version != VERSION {
        return Err(KitFolderError::Format {
            path,
            problem: format!(
                "format {:?} version {}, expected {FORMAT:?} version {VERSION}",
                file.format, file.version
            ),
        });
    }
    let mut kit = file.kit;
    let read = |path: PathBuf| {
        mesh::io::read_file(&path).map_err(|source| KitFolderError::ReadMesh { path, source })
    };
    for t in &mut kit.types {
        t.solid = read(dir.join("pieces").join(format!("{}.stl", t.name)))?;
        t.exact = read(
            dir.join("pieces")
                .join("exact")
                .join(format!("{}.stl", t.name)),
        )?;
    }
    let model = read(dir.join("model.stl"))?;
    Ok((kit, model, file.source))
}
