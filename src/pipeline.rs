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

/// What [`cut_and_check`] tells its caller as it goes: each stage's start, its
/// counters and its end, and why it cuts again.
pub trait KitRounds {
    fn begin(&mut self, stage: &'static str);
    fn step(&mut self, what: &str, done: usize, of: usize);
    /// `stage` ended; `detail` is its one-line result.
    fn end(&mut self, stage: &'static str, detail: &str);
    /// The kit is cut again, for `reason`.
    fn again(&mut self, reason: &str);
}

/// Why [`cut_and_check`] cut the kit again.
#[derive(Debug, Clone, PartialEq)]
pub enum Recut {
    /// These rigid grammar types were stuck in the assembly: kept in the slabs.
    Stuck(Vec<u32>),
    /// This cut pair's planes left slippable parts (these types) that break the
    /// printability rule: not cut along.
    DroppedPair { pair: u32, parts: Vec<String> },
}

/// Cut the kit and check it (stages 7 and 8); while rigid types are stuck in the
/// assembly, keep them in the slabs, and while a cut pair's planes leave slippable
/// parts that cannot be printed, drop that pair; then cut and check again (issue 14:
/// the tool changes the decomposition itself rather than ship what cannot be
/// built). Each round can only join pieces, and there are at most
/// [`MAX_STUCK_ROUNDS`] plus one per cut pair. Returns the kit, its report, the
/// block configuration of the last round and the reasons for each round after the
/// first.
pub fn cut_and_check(
    input: &crate::blocks::KitInput,
    config: &crate::blocks::BlockConfig,
    check: &crate::check::CheckConfig,
    rounds: &mut dyn KitRounds,
) -> Result<
    (
        crate::blocks::Kit,
        crate::check::KitReport,
        crate::blocks::BlockConfig,
        Vec<Recut>,
    ),
    crate::blocks::BlockError,
> {
    let mut config = config.clone();
    let mut recuts = Vec::new();
    // The rigid pieces do not change from round to round: cut once.
    let mut rigid = crate::blocks::RigidCache::default();
    loop {
        rounds.begin("blocks");
        let kit = crate::blocks::build_kit_reusing(
            input,
            &config,
            &mut |what: &str, d, n| rounds.step(what, d, n),
            &mut rigid,
        )?;
        rounds.end(
            "blocks",
            &format!(
                "{} pieces of {} types",
                kit.instances.len(),
                kit.types.len()
            ),
        );
        rounds.begin("check");
        let report =
            crate::check::check_kit(&kit, check, &mut |what: &str, d, n| rounds.step(what, d, n));
        rounds.end(
            "check",
            &format!(
                "{} failures, {} warnings",
                report.failures.len(),
                report.warnings.len()
            ),
        );
        if config.mode == crate::blocks::PieceMode::Cuts
            || recuts.len() >= MAX_STUCK_ROUNDS + input.simplified.counted_pairs.len()
        {
            return Ok((kit, report, config, recuts));
        }
        let stuck: Vec<u32> = crate::check::kit::stuck_rigid_types(&kit, &report)
            .into_iter()
            .filter(|t| !config.absorb.contains(t))
            .collect();
        let recut = if !stuck.is_empty() {
            let names: Vec<&str> = stuck
                .iter()
                .map(|&t| input.simplified.types[t as usize].label.as_str())
                .collect();
            rounds.again(&format!(
                "rigid types stuck in the assembly ({}): kept in the slippable pieces",
                names.join(", ")
            ));
            config.absorb.extend(stuck.iter().copied());
            Recut::Stuck(stuck)
        } else if let Some((pair, parts)) = crate::check::kit::pair_to_drop(&kit, &report) {
            rounds.again(&format!(
                "the planes of cut pair {pair} leave slippable parts that break the printability rule ({}): not cut along",
                parts.join(", ")
            ));
            config.skip_pairs.push(pair);
            Recut::DroppedPair { pair, parts }
        } else {
            return Ok((kit, report, config, recuts));
        };
        recuts.push(recut);
    }
}

/// Rounds of [`cut_and_check`] for stuck rigid types (each can only free pieces;
/// one sufficed on every model tried).
pub const MAX_STUCK_ROUNDS: usize = 3;
