//! The stages from a loaded model to its tile graph, composed in order (DESIGN.md,
//! "Pipeline", stages 2–4), with the time each took. The command line, the benchmarks
//! and the tests all run the stages through here, so they run the same thing. The
//! `_with_progress` entry points pass each stage's counters on (see
//! [`crate::progress`]); the plain ones ignore them and compute the same.

use std::time::Instant;

use thiserror::Error;

use crate::features::{self, Features};
use crate::mesh::Model;
use crate::progress::{self, Progress};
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
    analyze_with_progress(model, radius, &mut progress::ignore)
}

/// [`analyze`], with the symmetry and tile stages' counters passed to `progress`
/// (`"symmetry: corners"`, then the `"tiles: …"` steps). Features take milliseconds
/// even on the largest corpus model and report nothing.
pub fn analyze_with_progress(
    model: &Model,
    radius: f64,
    progress: Progress,
) -> Result<Analysis, PipelineError> {
    let mut times = Vec::with_capacity(3);
    let started = Instant::now();
    let features = features::extract(&model.mesh, &model.tolerances);
    times.push(("features", started.elapsed().as_secs_f64()));
    let started = Instant::now();
    let symmetry = symmetry::analyze_with_progress(
        &model.mesh,
        &features,
        &model.tolerances,
        &SymmetryConfig::with_radius(radius),
        progress,
    )
    .map_err(PipelineError::Symmetry)?;
    times.push(("symmetry", started.elapsed().as_secs_f64()));
    let started = Instant::now();
    let tiling = tiles::build_tile_graph_with_progress(
        &model.mesh,
        &features,
        &symmetry,
        &model.tolerances,
        &TileConfig::with_radius(radius),
        progress,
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

/// Global cuts and grammar simplification of a graph computed from `model` (stages
/// 5–6), as `tilekit simplify` and `tilekit kit` run them.
pub fn simplify(
    model: &Model,
    features: &Features,
    graph: &crate::tiles::TileGraph,
    config: crate::grammar::GrammarConfig,
) -> Result<(crate::cuts::GlobalCuts, crate::grammar::Grammar), crate::grammar::GrammarError> {
    simplify_with_progress(
        model,
        features,
        graph,
        config,
        &mut progress::ignore,
        &|_| {},
    )
}

/// [`simplify`], with the global cuts' counter passed to `progress`
/// (`"cuts: directions"`) and the search's progress to `search` a few times a second.
pub fn simplify_with_progress(
    model: &Model,
    features: &Features,
    graph: &crate::tiles::TileGraph,
    config: crate::grammar::GrammarConfig,
    progress: Progress,
    search: &(dyn Fn(&crate::grammar::SearchProgress) + Sync),
) -> Result<(crate::cuts::GlobalCuts, crate::grammar::Grammar), crate::grammar::GrammarError> {
    use crate::grammar::{ApproxTolerances, ShapeMatcher, Simplifier, SurfaceMatcher};
    let radius = graph
        .model
        .as_ref()
        .map(|m| m.radius)
        .unwrap_or(model.tolerances.diagonal * 0.02);
    let cuts = crate::cuts::find_cuts_with_progress(
        &model.mesh,
        features,
        graph,
        &model.tolerances,
        &crate::cuts::CutConfig::with_radius(radius),
        progress,
    );
    let tolerances = ApproxTolerances::for_diagonal(model.tolerances.diagonal);
    let matcher = SurfaceMatcher::new(&model.mesh, features, radius, tolerances);
    let grammar = Simplifier::new(graph, &cuts, Some(&matcher as &dyn ShapeMatcher), config)?
        .run_with_progress(search);
    Ok((cuts, grammar))
}

/// Everything from a loaded model to its kit (stages 2–7), for tests and benchmarks;
/// `tilekit kit` runs the same stages one by one to report each.
pub struct KitRun {
    pub features: Features,
    pub graph: crate::tiles::TileGraph,
    pub cuts: crate::cuts::GlobalCuts,
    pub grammar: crate::grammar::Grammar,
    pub kit: crate::blocks::Kit,
}

#[derive(Debug, Error)]
pub enum KitRunError {
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    #[error("grammar simplification failed")]
    Grammar(#[source] crate::grammar::GrammarError),
    #[error("cutting blocks failed")]
    Blocks(#[source] crate::blocks::BlockError),
}

pub fn kit(
    model: &Model,
    radius: f64,
    grammar: crate::grammar::GrammarConfig,
    blocks: &crate::blocks::BlockConfig,
) -> Result<KitRun, KitRunError> {
    let analysis = analyze(model, radius)?;
    let graph = analysis.tiling.graph;
    let (cuts, grammar) =
        simplify(model, &analysis.features, &graph, grammar).map_err(KitRunError::Grammar)?;
    let input = crate::blocks::KitInput {
        mesh: &model.mesh,
        features: &analysis.features,
        graph: &graph,
        cuts: &cuts,
        simplified: &grammar.best,
    };
    let kit = crate::blocks::build_kit(&input, blocks, &mut progress::ignore)
        .map_err(KitRunError::Blocks)?;
    Ok(KitRun {
        features: analysis.features,
        graph,
        cuts,
        grammar,
        kit,
    })
}
