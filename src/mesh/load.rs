//! Load: read a file, weld within ε, validate (or repair), and hand later stages a
//! [`Model`] that is guaranteed to be a closed, oriented solid.

use std::fmt;
use std::path::Path;

use serde::Serialize;
use thiserror::Error;

use super::io::{self, ReadError};
use super::repair::{self, RepairReport};
use super::slivers;
use super::topology;
use super::validate::{self, Defect, DefectKind, ValidationTolerances};
use super::{BoundingBox, Mesh};
use crate::config::{ToleranceConfig, Tolerances};

/// How to load a model.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Weld, reorient and fill simple holes instead of refusing the model.
    pub repair: bool,
    /// Multiply all coordinates (STL carries no units; millimetres are assumed).
    pub scale: Option<f64>,
    /// Scale uniformly so the model is this tall along z, in mm (after `scale`).
    pub fit_height: Option<f64>,
    pub tolerances: ToleranceConfig,
}

/// One connected solid of the model.
#[derive(Debug, Clone, Serialize)]
pub struct Body {
    pub triangles: usize,
    pub volume: f64,
    pub area: f64,
}

/// A welded, validated closed solid in millimetres.
#[derive(Debug, Clone)]
pub struct Model {
    pub mesh: Mesh,
    pub bounding_box: BoundingBox,
    pub tolerances: Tolerances,
    pub bodies: Vec<Body>,
    /// Changes `--repair` made (empty without repair or when none were needed).
    pub repairs: Vec<String>,
    /// What loading changed without being asked, because it does not change the solid
    /// (e.g. "removed 12 slivers ..."; see [`super::slivers`]). Not errors.
    pub notes: Vec<String>,
}

impl Model {
    pub fn volume(&self) -> f64 {
        self.bodies.iter().map(|b| b.volume).sum()
    }

    pub fn area(&self) -> f64 {
        self.bodies.iter().map(|b| b.area).sum()
    }
}

/// The model is not a valid solid: every defect found.
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidMesh {
    pub defects: Vec<Defect>,
    /// What repair changed before the remaining defects were found.
    pub repairs: Vec<String>,
    /// What the sliver pass removed before the remaining defects were found.
    pub notes: Vec<String>,
}

impl fmt::Display for InvalidMesh {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "not a closed, consistently oriented solid:")?;
        for defect in &self.defects {
            write!(f, "\n  - {defect}")?;
        }
        if !self.repairs.is_empty() {
            write!(f, "\n  (after repair: {})", self.repairs.join("; "))?;
        }
        if !self.notes.is_empty() {
            write!(f, "\n  (after {})", self.notes.join("; "))?;
        }
        Ok(())
    }
}

#[derive(Debug, Error)]
pub enum LoadError {
    #[error(transparent)]
    Read(#[from] ReadError),
    #[error("the model has no triangles")]
    Empty,
    #[error("{0}")]
    Invalid(InvalidMesh),
    #[error("triangle refers to vertex {index}, but there are only {vertices} vertices")]
    BadIndex { index: u32, vertices: usize },
    #[error("--scale and --fit-height need a positive finite value, got {value}")]
    BadScale { value: f64 },
}

impl LoadError {
    /// A short suggestion for the user, when there is one.
    pub fn hint(&self) -> Option<&'static str> {
        match self {
            LoadError::Invalid(invalid) if invalid.repairs.is_empty() => {
                let repairable = invalid.defects.iter().any(|d| {
                    matches!(
                        d.kind,
                        DefectKind::BoundaryEdge
                            | DefectKind::FlippedTriangle
                            | DefectKind::InsideOutBody
                            | DefectKind::DegenerateTriangle
                    )
                });
                repairable.then_some("try --repair to weld, reorient and fill simple holes")
            }
            _ => None,
        }
    }

    /// The defects, when the model was read but is not a valid solid.
    pub fn defects(&self) -> &[Defect] {
        match self {
            LoadError::Invalid(invalid) => &invalid.defects,
            _ => &[],
        }
    }
}

/// Read, weld and validate a model file.
pub fn load_model(path: &Path, options: &LoadOptions) -> Result<Model, LoadError> {
    let mesh = io::read_file(path)?;
    model_from_mesh(mesh, options)
}

/// Weld and validate (or repair) a mesh already in memory.
pub fn model_from_mesh(mesh: Mesh, options: &LoadOptions) -> Result<Model, LoadError> {
    if mesh.triangles.is_empty() {
        return Err(LoadError::Empty);
    }
    if let Some(bad) = mesh
        .triangles
        .iter()
        .flatten()
        .find(|&&v| v as usize >= mesh.positions.len())
    {
        // Readers guarantee valid indices; this guards in-memory callers.
        return Err(LoadError::BadIndex {
            index: *bad,
            vertices: mesh.positions.len(),
        });
    }
    let mut mesh = mesh.compacted();
    apply_scale(&mut mesh, options)?;

    // The size ε and r derive from: the smallest enclosing ball's diameter, which
    // does not change when the model is turned (see mesh/extent.rs).
    let size = super::extent::model_size(&mesh);
    let tolerances = Tolerances::for_diagonal(size, &options.tolerances);
    let check = ValidationTolerances {
        epsilon: tolerances.epsilon,
    };

    let non_finite = validate::validate(&mesh, &check);
    if non_finite
        .iter()
        .any(|d| d.kind == DefectKind::NonFiniteVertex)
    {
        return Err(LoadError::Invalid(InvalidMesh {
            defects: non_finite,
            repairs: Vec::new(),
            notes: Vec::new(),
        }));
    }

    // Slivers (zero-area caps and needles, many made by the weld itself) go without
    // --repair: removing them topologically leaves the same closed solid.
    let welded = slivers::weld_and_remove_slivers(&mesh, &check);
    let (mut mesh, merged, mut slivers) = (welded.mesh, welded.merged, welded.slivers);
    let mut report = RepairReport::default();
    if options.repair {
        // Merging exact copies is what every reader does anyway; only count real welds.
        report.welded_vertices = merged;
        repair::repair(&mut mesh, &check, &mut report);
        // A fill may close a hole on collinear vertices; leave no sliver behind.
        slivers.add(slivers::remove_slivers(&mut mesh, &check));
    }
    mesh = mesh.compacted();
    let repairs = report.lines();
    let notes: Vec<String> = slivers.note().into_iter().collect();
    let defects = validate::validate(&mesh, &check);
    if !defects.is_empty() {
        return Err(LoadError::Invalid(InvalidMesh {
            defects,
            repairs,
            notes,
        }));
    }

    let edges = topology::edge_uses(&mesh);
    let (body_of, count) = topology::bodies(&mesh, &edges);
    // Counted in one pass: once per body over every triangle was quadratic in the
    // body count (100 000 small bodies took minutes).
    let mut triangles_of = vec![0usize; count];
    for &b in &body_of {
        triangles_of[b as usize] += 1;
    }
    let bodies = validate::body_measures(&mesh, &body_of, count)
        .into_iter()
        .enumerate()
        .map(|(b, (volume, area))| Body {
            triangles: triangles_of[b],
            volume,
            area,
        })
        .collect();
    let bounding_box = mesh.bounding_box().ok_or(LoadError::Empty)?;
    Ok(Model {
        mesh,
        bounding_box,
        tolerances,
        bodies,
        repairs,
        notes,
    })
}

fn apply_scale(mesh: &mut Mesh, options: &LoadOptions) -> Result<(), LoadError> {
    let check = |value: f64| {
        if value > 0.0 && value.is_finite() {
            Ok(value)
        } else {
            Err(LoadError::BadScale { value })
        }
    };
    if let Some(s) = options.scale {
        let s = check(s)?;
        *mesh = mesh.scaled(s);
    }
    if let Some(h) = options.fit_height {
        let h = check(h)?;
        let height = mesh
            .positions
            .iter()
            .filter(|p| p.is_finite())
            .map(|p| p.z)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), z| {
                (lo.min(z), hi.max(z))
            });
        let current = height.1 - height.0;
        if current > 0.0 && current.is_finite() {
            *mesh = mesh.scaled(h / current);
        }
    }
    Ok(())
}
