//! The stages from a loaded model to its tile graph, composed in order (DESIGN.md,
//! "Pipeline", stages 2–4), with the time each took. The command line, the benchmarks
//! and the tests all run the stages through here, so they run the same thing.

use std::time::Instant;

use thiserror::Error;

use crate::features::{self, Features};
use crate::mesh::Model;
use crate::symmetry::{self, Symmetry, SymmetryConfig, SymmetryError};
use crate::tiles::{self, TileConfig, TileError, Tiling};

#[derive(Debug, Error)]
pub enum PipelineError {
    #[error("symmetry analysis failed")]
    Symmetry(#[source] SymmetryError),
    #[error("cutting the surface into tiles failed")]
    Tiles(#[source] TileError),
}

/// Features, symmetry and tiles of one model at one radius.
pub struct Analysis {
    pub features: Features,
    pub symmetry: Symmetry,
    pub tiling: Tiling,
    /// Seconds per stage, in pipeline order.
    pub times: Vec<(&'static str, f64)>,
}

/// Run features → symmetry → tiles on `model` with neighbourhood radius `radius` (mm).
pub fn analyze(model: &Model, radius: f64) -> Result<Analysis, PipelineError> {
    let mut times = Vec::with_capacity(3);
    let started = Instant::now();
    let features = features::extract(&model.mesh, &model.tolerances);
    times.push(("features", started.elapsed().as_secs_f64()));
    let started = Instant::now();
    let symmetry = symmetry::analyze(
        &model.mesh,
        &features,
        &model.tolerances,
        &SymmetryConfig::with_radius(radius),
    )
    .map_err(PipelineError::Symmetry)?;
    times.push(("symmetry", started.elapsed().as_secs_f64()));
    let started = Instant::now();
    let tiling = tiles::build_tile_graph(
        &model.mesh,
        &features,
        &symmetry,
        &model.tolerances,
        &TileConfig::with_radius(radius),
    )
    .map_err(PipelineError::Tiles)?;
    times.push(("tiles", started.elapsed().as_secs_f64()));
    Ok(Analysis {
        features,
        symmetry,
        tiling,
        times,
    })
}
