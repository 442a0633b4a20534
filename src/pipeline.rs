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
    #[error(
        "r = {} mm is not usable on this model (diagonal {diagonal:.1} mm): {reason}", short(*.radius)
    )]
    Radius {
        radius: f64,
        diagonal: f64,
        reason: String,
    },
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

/// The most surface samples the analysis may take (the tile stage samples the
/// whole surface at r/8). Measured: about 100 bytes of peak memory per sample
/// (the tower at --radius-rel 0.005, 8.6 million samples, peaked at 864 MB), so
/// this keeps the analysis near the 2 GB the issue allows; at the default r the
/// fixtures need about half a million.
pub const MAX_SURFACE_SAMPLES: f64 = 15e6;

/// Peak memory per surface sample, bytes (see [`MAX_SURFACE_SAMPLES`]).
const BYTES_PER_SAMPLE: f64 = 100.0;

/// A number for a message: 4 decimals, or 3 significant digits and an exponent when
/// that would show nothing or too much.
fn short(v: f64) -> String {
    if v != 0.0 && !(1e-3..1e6).contains(&v.abs()) {
        format!("{v:.3e}")
    } else {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    }
}

/// Refuse an r that cannot work before anything is allocated: not a positive
/// number, larger than the model, or so small that sampling the surface at r/8
/// would exhaust the machine (`--radius 1e-9` asked for gigabytes).
pub fn check_radius(model: &Model, radius: f64) -> Result<(), PipelineError> {
    let diagonal = model.tolerances.diagonal;
    let fail = |reason: String| PipelineError::Radius {
        radius,
        diagonal,
        reason,
    };
    if !(radius.is_finite() && radius > 0.0) {
        return Err(fail("r must be a positive length".to_owned()));
    }
    if radius > 0.5 * diagonal {
        return Err(fail(format!(
            "r is more than half the model's size, so every corner's neighbourhood is the whole model; use --radius-rel ≤ 0.5 (the default is {})",
            crate::config::ToleranceConfig::default().radius_rel
        )));
    }
    let spacing_rel = TileConfig::with_radius(radius).spacing_rel;
    let spacing = radius * spacing_rel;
    let area = model.mesh.surface_area();
    let samples = area / (spacing * spacing);
    if samples > MAX_SURFACE_SAMPLES {
        let least = (area / MAX_SURFACE_SAMPLES).sqrt() / spacing_rel;
        return Err(fail(format!(
            "it would need about {} million surface samples and {} GB of memory, more than the {:.0} million allowed; use --radius-rel ≥ {:.2e} (r ≥ {:.3} mm)",
            short(samples / 1e6),
            short(samples * BYTES_PER_SAMPLE / 1e9),
            MAX_SURFACE_SAMPLES / 1e6,
            least / diagonal,
            least
        )));
    }
    Ok(())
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
    check_radius(model, radius)?;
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
        None,
        &mut progress::ignore,
        &|_| {},
    )
}

/// [`simplify`], with the global cuts' counter passed to `progress`
/// (`"cuts: directions"`) and the search's progress to `search` a few times a second.
/// `material`: the tiles' material estimates ([`tile_material`]) when the caller
/// has them already (for C_P; made here when the cost counts it and they are not
/// given).
pub fn simplify_with_progress(
    model: &Model,
    features: &Features,
    graph: &crate::tiles::TileGraph,
    config: crate::grammar::GrammarConfig,
    material: Option<&[f64]>,
    progress: Progress,
    search: &(dyn Fn(&crate::grammar::SearchProgress) + Sync),
) -> Result<(crate::cuts::GlobalCuts, crate::grammar::Grammar), crate::grammar::GrammarError> {
    let radius = graph_radius(model, graph);
    let cuts = crate::cuts::find_cuts_with_progress(
        &model.mesh,
        features,
        graph,
        &model.tolerances,
        &crate::cuts::CutConfig::with_radius(radius),
        progress,
    );
    let matcher = surface_matcher(model, features, graph);
    let made;
    let material = match material {
        Some(m) => Some(m),
        None if config.cost.alpha_p > 0.0 => {
            // About 2 s on the largest corpus model: say so.
            progress("tile material estimates", 0, 1);
            made = tile_material(model, graph);
            progress("tile material estimates", 1, 1);
            Some(made.as_slice())
        }
        None => None,
    };
    let grammar =
        simplifier_for(graph, &cuts, &matcher, config, material)?.run_with_progress(search);
    Ok((cuts, grammar))
}

/// The tiles' material estimates for C_P ([`crate::tiles::material`]), at the
/// blocks' primitive radius.
pub fn tile_material(model: &Model, graph: &crate::tiles::TileGraph) -> Vec<f64> {
    let reach = crate::blocks::primitive_radius(graph_radius(model, graph));
    crate::tiles::material::node_material(&model.mesh, graph, reach)
}

/// The simplifier [`simplify`] runs, and the kit stage's growth rounds evaluate
/// with: with the tiles' material estimates when the cost counts C_P (α_P > 0)
/// and they are given.
pub fn simplifier_for<'a>(
    graph: &'a crate::tiles::TileGraph,
    cuts: &'a crate::cuts::GlobalCuts,
    matcher: &'a crate::grammar::SurfaceMatcher<'_>,
    config: crate::grammar::GrammarConfig,
    material: Option<&[f64]>,
) -> Result<crate::grammar::Simplifier<'a>, crate::grammar::GrammarError> {
    use crate::grammar::{ShapeMatcher, Simplifier};
    let counts_printability = config.cost.alpha_p > 0.0;
    let simplifier = Simplifier::new(graph, cuts, Some(matcher as &dyn ShapeMatcher), config)?;
    match material {
        Some(m) if counts_printability => simplifier.with_material(m),
        _ => Ok(simplifier),
    }
}

/// The surface matcher tile replacement compares shapes with, as [`simplify`]
/// makes it: the kit stage's growth rounds evaluate grammars with the same one.
pub fn surface_matcher<'m>(
    model: &'m Model,
    features: &'m Features,
    graph: &crate::tiles::TileGraph,
) -> crate::grammar::SurfaceMatcher<'m> {
    let tolerances = crate::grammar::ApproxTolerances::for_diagonal(model.tolerances.diagonal);
    crate::grammar::SurfaceMatcher::new(
        &model.mesh,
        features,
        graph_radius(model, graph),
        tolerances,
    )
}

/// The neighbourhood radius the graph was computed at (2 % of the model's diagonal
/// for a graph that does not say).
fn graph_radius(model: &Model, graph: &crate::tiles::TileGraph) -> f64 {
    graph
        .model
        .as_ref()
        .map(|m| m.radius)
        .unwrap_or(model.tolerances.diagonal * 0.02)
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
    /// A line on what a round came to (the pair choice's verdicts).
    fn note(&mut self, _what: &str) {}
}

/// Why [`cut_and_check`] cut the kit again.
#[derive(Debug, Clone, PartialEq)]
pub enum Recut {
    /// These rigid grammar types (labels) broke the printability rule: these
    /// connection classes were collapsed too, growing each into a neighbour.
    Grown {
        types: Vec<String>,
        classes: Vec<u32>,
    },
    /// These rigid grammar types were stuck in the assembly: kept in the slabs.
    Stuck(Vec<u32>),
    /// This cut pair's planes left slippable parts (these types) that break the
    /// printability rule: not cut along.
    DroppedPair { pair: u32, parts: Vec<String> },
    /// These slippable parts fit the printer in no orientation: split along this
    /// global cut plane too.
    PrintSplit { plane: u32, parts: Vec<String> },
    /// These rigid types (labels) were nubs, kept in the slabs: the kit passed
    /// without them too, with fewer printed parts and no more types
    /// ([`crate::blocks::BlockConfig::nubs_by_parts`]).
    Nubs {
        types: Vec<String>,
        before: (usize, usize),
        after: (usize, usize),
    },
    /// The kit passed without this cut pair too, with fewer printed parts and no
    /// more types ([`crate::blocks::BlockConfig::pairs_by_parts`]).
    FewerParts {
        pair: u32,
        /// Printed parts and types with the pair, then without it.
        before: (usize, usize),
        after: (usize, usize),
    },
}

/// What [`cut_and_check`] ends with.
pub struct CheckedKit {
    pub kit: crate::blocks::Kit,
    pub report: crate::check::KitReport,
    /// The block configuration of the last round.
    pub config: crate::blocks::BlockConfig,
    /// The grammar the kit was cut from: the input's, grown where its rigid
    /// types could not be printed.
    pub grammar: crate::grammar::Simplified,
    /// Why each round after the first was cut.
    pub recuts: Vec<Recut>,
}

/// Cut the kit and check it (stages 7 and 8), and change the decomposition where
/// the kit cannot be built, then cut and check again (issue 14: the tool changes
/// the decomposition itself rather than ship what cannot be built):
///
/// 1. while rigid types break the printability rule, and `grow` is given, collapse
///    for each the class that joins it to its largest rigid or line neighbour
///    ([`crate::grammar::Simplifier::growth_classes`]), so that a window's corners
///    become the window ([`MAX_GROWTH_ROUNDS`] at most). What still breaks the rule
///    stays in the slabs (the blocks stage's "do not separate");
/// 2. while rigid types are stuck in the assembly, keep them in the slabs;
/// 3. while a cut pair's planes leave slippable parts that cannot be printed, drop
///    that pair, as long as each drop takes failures away (else the kit before the
///    drop is the result).
///
/// The last two only join pieces; there are at most [`MAX_STUCK_ROUNDS`] plus one
/// per cut pair of them.
///
/// 4. once the kit passes, leave out each cut pair that only adds printed parts
///    ([`fewer_parts`]).
pub fn cut_and_check(
    input: &crate::blocks::KitInput,
    config: &crate::blocks::BlockConfig,
    check: &crate::check::CheckConfig,
    grow: Option<&crate::grammar::Simplifier>,
    rounds: &mut dyn KitRounds,
) -> Result<CheckedKit, crate::blocks::BlockError> {
    // The rigid pieces do not change from round to round unless the grammar grows:
    // cut once per grammar.
    let mut rigid = crate::blocks::RigidCache::default();
    let checked = decomposition_rounds(input, config, check, grow, rounds, &mut rigid)?;
    let checked = fewer_nubs(input, check, rounds, &mut rigid, checked)?;
    fewer_parts(input, check, rounds, &mut rigid, checked)
}

/// Whether step 4 of [`cut_and_check`] may rework this kit: the step is `on`, the
/// pieces are tiles (a cut-cells kit has no rigid types or choice of pairs), and
/// the kit passes (the changes are only taken by a kit that passes too).
fn reworkable(checked: &CheckedKit, on: bool) -> bool {
    on && checked.config.mode == crate::blocks::PieceMode::Tiles && checked.report.passed()
}

/// A kit's printed parts and types.
fn parts_and_types(kit: &crate::blocks::Kit, report: &crate::check::KitReport) -> (usize, usize) {
    (report.assembly_parts.len(), kit.types.len())
}

/// Does a kit of `after` (parts, types) beat one of `before`: fewer printed parts
/// and no more types?
fn fewer(after: (usize, usize), before: (usize, usize)) -> bool {
    after.0 < before.0 && after.1 <= before.1
}

/// Step 4 of [`cut_and_check`], first half: nubs kept in the slabs. A rigid type
/// whose parts each keep the printability rule but are below
/// [`crate::blocks::NUB_VOLUME_FACTOR`] times its least volume is a crumb that
/// passes (the corpus Tudor house's 40 corner nubs of 36 mm³, the brick fence's 36
/// mortar-crossing balls of 54–80 mm³ at ×3): pressed into a socket of a slab, it
/// carries nothing, and it is one more part to print, pick up and place. Once the
/// kit passes, all nub types are kept in the slabs at once, and that kit is taken
/// when it passes too with fewer printed parts and no more types.
fn fewer_nubs(
    input: &crate::blocks::KitInput,
    check: &crate::check::CheckConfig,
    rounds: &mut dyn KitRounds,
    rigid: &mut crate::blocks::RigidCache,
    mut checked: CheckedKit,
) -> Result<CheckedKit, crate::blocks::BlockError> {
    let Some(rule) = checked.config.print_rule else {
        return Ok(checked);
    };
    if !reworkable(&checked, checked.config.nubs_by_parts) {
        return Ok(checked);
    }
    let bound = crate::blocks::NUB_VOLUME_FACTOR * rule.min_volume;
    let nubs: Vec<u32> = checked
        .kit
        .types
        .iter()
        .filter(|t| t.kind == crate::blocks::BlockKind::Rigid && t.volume < bound)
        .filter_map(|t| t.grammar_type)
        .collect();
    if nubs.is_empty() {
        return Ok(checked);
    }
    let labels: Vec<String> = nubs
        .iter()
        .map(|&t| checked.grammar.types[t as usize].label.clone())
        .collect();
    let before = parts_and_types(&checked.kit, &checked.report);
    rounds.again(&format!(
        "the kit passes with {} printed parts of {} types: trying it with its nubs ({}, under {bound:.0} mm³ each) kept in the slabs",
        before.0,
        before.1,
        labels.join(", ")
    ));
    let mut config = checked.config.clone();
    config.nubs.extend(nubs.iter().copied());
    let round_input = crate::blocks::KitInput {
        simplified: &checked.grammar,
        ..*input
    };
    let (kit, report) = cut_round(&round_input, &config, check, rounds, rigid)?;
    let after = parts_and_types(&kit, &report);
    if report.passed() && fewer(after, before) {
        rounds.note(&format!(
            "nubs kept in the slabs: {} printed parts of {} types, against {} of {}",
            after.0, after.1, before.0, before.1
        ));
        checked.recuts.push(Recut::Nubs {
            types: labels,
            before,
            after,
        });
        checked.kit = kit;
        checked.report = report;
        checked.config = config;
    } else {
        rounds.note(&format!(
            "with the nubs kept in: {} printed parts of {} types{}: cut out as before",
            after.0,
            after.1,
            if report.passed() {
                ""
            } else {
                ", and it fails its checks"
            }
        ));
    }
    Ok(checked)
}

/// Steps 1–3 of [`cut_and_check`].
fn decomposition_rounds(
    input: &crate::blocks::KitInput,
    config: &crate::blocks::BlockConfig,
    check: &crate::check::CheckConfig,
    grow: Option<&crate::grammar::Simplifier>,
    rounds: &mut dyn KitRounds,
    rigid: &mut crate::blocks::RigidCache,
) -> Result<CheckedKit, crate::blocks::BlockError> {
    let mut config = config.clone();
    let mut recuts = Vec::new();
    let mut grammar = input.simplified.clone();
    let mut growth_rounds = 0;
    let mut growing = grow.is_some();
    let mut idle_rounds = 0;
    let mut best_grown: Option<(KitMerit, crate::grammar::Simplified)> = None;
    let mut ungrown: Option<(crate::blocks::Kit, crate::check::KitReport)> = None;
    let mut before_drop: Option<(
        crate::blocks::Kit,
        crate::check::KitReport,
        crate::blocks::BlockConfig,
    )> = None;
    loop {
        let round_input = crate::blocks::KitInput {
            simplified: &grammar,
            ..*input
        };
        let (kit, report) = cut_round(&round_input, &config, check, rounds, rigid)?;
        let done = |kit, report, config, grammar, recuts| {
            Ok(CheckedKit {
                kit,
                report,
                config,
                grammar,
                recuts,
            })
        };
        if config.mode == crate::blocks::PieceMode::Cuts {
            return done(kit, report, config, grammar, recuts);
        }
        // A dropped cut pair costs variants: keep the drop only when it took
        // failures away (the brick fence's base lost all its pairs and still
        // failed on a single 301 mm piece).
        if let Some((kit_before, report_before, config_before)) = before_drop.take()
            && report.failures.len() >= report_before.failures.len()
        {
            recuts.pop();
            return done(kit_before, report_before, config_before, grammar, recuts);
        }
        // Growth comes first: the later rounds name grammar types, which growing
        // renumbers. It goes on while it pays: rounds that add no printed rigid
        // piece are allowed only [`GROWTH_PATIENCE`] in a row (a window takes two),
        // and when growing never gave one, the kit goes back to the search's
        // grammar (a corpus tower's keep grew for 7 rounds into 9 slabs, against 3).
        let mut kit = kit;
        let mut report = report;
        if let Some(simplifier) = grow
            && growing
        {
            let merit_now = KitMerit::of(&kit, &report);
            match &best_grown {
                Some((best, _)) if merit_now <= *best => idle_rounds += 1,
                _ => {
                    best_grown = Some((merit_now, grammar.clone()));
                    idle_rounds = 0;
                }
            }
            // The types that cannot be printed, then those stuck in the assembly.
            let mut wanting: Vec<u32> = kit
                .absorbed
                .iter()
                .filter(|a| !a.stuck)
                .map(|a| a.grammar_type)
                .collect();
            for t in crate::check::kit::stuck_rigid_types(&kit, &report) {
                if !wanting.contains(&t) {
                    wanting.push(t);
                }
            }
            let mut classes: Vec<u32> = Vec::new();
            let mut types = Vec::new();
            for &t in &wanting {
                if let Some(c) = simplifier
                    .growth_classes(&grammar, t)
                    .into_iter()
                    .find(|c| !classes.contains(c))
                {
                    classes.push(c);
                    types.push(grammar.types[t as usize].label.clone());
                }
            }
            if classes.is_empty()
                || idle_rounds >= GROWTH_PATIENCE
                || growth_rounds >= MAX_GROWTH_ROUNDS
            {
                growing = false;
                let (best, best_grammar) = best_grown.take().expect("set above");
                let ungrown_merit = ungrown
                    .as_ref()
                    .map_or(KitMerit::default(), |(k, r)| KitMerit::of(k, r));
                if growth_rounds > 0 && best <= ungrown_merit {
                    if let Some((k, r)) = ungrown.take() {
                        kit = k;
                        report = r;
                    }
                    grammar = input.simplified.clone();
                    recuts.retain(|r| !matches!(r, Recut::Grown { .. }));
                    growth_rounds = 0;
                    rounds.again(
                        "growing gave no kit better than the search's grammar (one that passes, or more printed rigid pieces): back to it and its first kit",
                    );
                } else if best > merit_now {
                    // An earlier round was better: cut that one again.
                    grammar = best_grammar;
                    rounds.again("the best grown grammar was an earlier round's: cutting it again");
                    continue;
                }
            } else {
                if growth_rounds == 0 {
                    ungrown = Some((kit, report));
                }
                rounds.again(&format!(
                    "rigid types that cannot be printed or put in ({}): grown into their neighbours",
                    types.join(", ")
                ));
                grammar = simplifier.grown(&grammar, &classes);
                growth_rounds += 1;
                recuts.push(Recut::Grown { types, classes });
                continue;
            }
        }
        if recuts.len()
            >= growth_rounds + MAX_STUCK_ROUNDS + MAX_PRINT_SPLITS + grammar.counted_pairs.len()
        {
            return done(kit, report, config, grammar, recuts);
        }
        let stuck: Vec<u32> = crate::check::kit::stuck_rigid_types(&kit, &report)
            .into_iter()
            .filter(|t| !config.absorb.contains(t))
            .collect();
        let recut = if !stuck.is_empty() {
            let names: Vec<&str> = stuck
                .iter()
                .map(|&t| grammar.types[t as usize].label.as_str())
                .collect();
            rounds.again(&format!(
                "rigid types stuck in the assembly ({}): kept in the slippable pieces",
                names.join(", ")
            ));
            config.absorb.extend(stuck.iter().copied());
            Recut::Stuck(stuck)
        } else if let Some((plane, parts)) =
            crate::check::kit::plane_to_split(&kit, &report, input.cuts, least_slab(&config))
            && config.print_splits.len() < MAX_PRINT_SPLITS
        {
            let at = &input.cuts.planes[plane as usize];
            rounds.again(&format!(
                "{} fit the printer in no orientation: split along plane {plane} too ({:.1} mm along {})",
                parts.join(", "),
                at.offset,
                direction_text(input.cuts.directions[at.direction as usize]),
            ));
            config.print_splits.push(plane);
            Recut::PrintSplit { plane, parts }
        } else if let Some((pair, parts)) = crate::check::kit::pair_to_drop(&kit, &report) {
            rounds.again(&format!(
                "the planes of cut pair {pair} leave slippable parts that break the printability rule ({}): not cut along",
                parts.join(", ")
            ));
            let config_before = config.clone();
            config.skip_pairs.push(pair);
            before_drop = Some((kit, report, config_before));
            Recut::DroppedPair { pair, parts }
        } else {
            return done(kit, report, config, grammar, recuts);
        };
        recuts.push(recut);
    }
}

/// One blocks stage and one check stage.
fn cut_round(
    input: &crate::blocks::KitInput,
    config: &crate::blocks::BlockConfig,
    check: &crate::check::CheckConfig,
    rounds: &mut dyn KitRounds,
    rigid: &mut crate::blocks::RigidCache,
) -> Result<(crate::blocks::Kit, crate::check::KitReport), crate::blocks::BlockError> {
    rounds.begin("blocks");
    let kit = crate::blocks::build_kit_reusing(
        input,
        config,
        &mut |what: &str, d, n| rounds.step(what, d, n),
        rigid,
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
    Ok((kit, report))
}

/// Step 4 of [`cut_and_check`]: the choice of cut pairs by what their slabs come
/// out as (our extension; the paper cuts along every pair its grammar keeps).
///
/// A pair's planes buy variants along its period, and cost parts: the picket
/// fence's rails cut each of its 15 pickets in three (45 parts, against 15), and
/// the house's second pair turns 3 wall slabs into 12. Once the kit passes, each
/// of its pairs but one is left out in turn, with the grammar and the other
/// settings kept, and of the kits that pass with fewer printed parts and no more
/// types the one with the fewest parts is taken; then again, while two pairs or
/// more are left. Two things a kit of blocks must keep:
/// - the pair along which the model repeats most often (its length over the
///   pair's period) always stays: the fence's posts, the castle's long walls. The
///   fence without its post pair is 12 parts, but a fence of one length;
/// - no part may come out larger than half the model, unless one was already:
///   the castle without its short walls' pair is 46 parts against 62, but one of
///   them is three walls and their towers, 53 % of the castle.
fn fewer_parts(
    input: &crate::blocks::KitInput,
    check: &crate::check::CheckConfig,
    rounds: &mut dyn KitRounds,
    rigid: &mut crate::blocks::RigidCache,
    mut checked: CheckedKit,
) -> Result<CheckedKit, crate::blocks::BlockError> {
    if !reworkable(&checked, checked.config.pairs_by_parts) {
        return Ok(checked);
    }
    let largest_part =
        |kit: &crate::blocks::Kit| kit.types.iter().map(|t| t.volume).fold(0.0, f64::max);
    let Some(main) = most_repeated_pair(input.mesh, &checked.kit.pairs) else {
        return Ok(checked);
    };
    while checked.kit.pairs.len() > 1 {
        let before = parts_and_types(&checked.kit, &checked.report);
        let largest_allowed = largest_part(&checked.kit).max(0.5 * checked.kit.volumes.model);
        let round_input = crate::blocks::KitInput {
            simplified: &checked.grammar,
            ..*input
        };
        // The best kit without one pair: (parts, types), the pair, and the kit.
        type Trial = (
            (usize, usize),
            u32,
            (
                crate::blocks::Kit,
                crate::check::KitReport,
                crate::blocks::BlockConfig,
            ),
        );
        let mut best: Option<Trial> = None;
        let candidates: Vec<u32> = checked
            .kit
            .pairs
            .iter()
            .map(|p| p.pair)
            .filter(|&p| p != main)
            .collect();
        for pair in candidates {
            let mut config = checked.config.clone();
            config.skip_pairs.push(pair);
            rounds.again(&format!(
                "the kit passes with {} printed parts of {} types: trying it without cut pair {pair}",
                before.0, before.1
            ));
            let (kit, report) = cut_round(&round_input, &config, check, rounds, rigid)?;
            let after = parts_and_types(&kit, &report);
            let largest = largest_part(&kit);
            let verdict = if !report.passed() {
                "fails its checks".to_owned()
            } else if largest > largest_allowed {
                format!(
                    "has a part of {:.0} % of the model",
                    100.0 * largest / kit.volumes.model
                )
            } else if !fewer(after, before) {
                "no fewer parts, or more types".to_owned()
            } else {
                String::new()
            };
            let better = verdict.is_empty() && best.as_ref().is_none_or(|(b, ..)| after < *b);
            rounds.note(&format!(
                "without cut pair {pair}: {} printed parts of {} types{}",
                after.0,
                after.1,
                if verdict.is_empty() {
                    String::new()
                } else {
                    format!(", but it {verdict}")
                }
            ));
            if better {
                best = Some((after, pair, (kit, report, config)));
            }
        }
        let Some((after, pair, (kit, report, config))) = best else {
            break;
        };
        rounds.note(&format!(
            "cut pair {pair} left out: {} printed parts of {} types, against {} of {}",
            after.0, after.1, before.0, before.1
        ));
        checked.recuts.push(Recut::FewerParts {
            pair,
            before,
            after,
        });
        checked.kit = kit;
        checked.report = report;
        checked.config = config;
    }
    Ok(checked)
}

/// The cut pair along which the model repeats most often: its extent along the
/// pair's normal over the pair's period (the first of equals).
fn most_repeated_pair(
    mesh: &crate::mesh::Mesh,
    pairs: &[crate::blocks::KitCutPair],
) -> Option<u32> {
    let repeats = |p: &crate::blocks::KitCutPair| {
        let (lo, hi) = mesh
            .positions
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), v| {
                let x = v.dot(p.normal);
                (lo.min(x), hi.max(x))
            });
        let period = p.translation.dot(p.normal).abs();
        if period > 0.0 {
            (hi - lo) / period
        } else {
            0.0
        }
    };
    let mut best: Option<(f64, u32)> = None;
    for p in pairs {
        let r = repeats(p);
        if best.is_none_or(|(b, _)| r > b) {
            best = Some((r, p.pair));
        }
    }
    best.map(|(_, pair)| pair)
}

/// An axis by name (`x`, `-z`), any other direction by its components.
pub fn direction_text(d: glam::DVec3) -> String {
    for (name, axis) in [
        ("x", glam::DVec3::X),
        ("y", glam::DVec3::Y),
        ("z", glam::DVec3::Z),
    ] {
        if (d - axis).length() < 1e-9 {
            return name.to_owned();
        }
        if (d + axis).length() < 1e-9 {
            return format!("-{name}");
        }
    }
    format!("({:.3}, {:.3}, {:.3})", d.x, d.y, d.z)
}

/// The thinnest slab a split may leave (0 without a rule).
fn least_slab(config: &crate::blocks::BlockConfig) -> f64 {
    config
        .print_rule
        .map_or(0.0, |rule| rule.least_slab(config.clearance))
}

/// How good a kit of [`cut_and_check`]'s rounds is: one that passes every check
/// beats one that fails (the Tudor house's grown kit passed with 3 slabs and was
/// thrown away for the search grammar's failing one, which had more rigid pieces);
/// among equals, more printed rigid pieces are better.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, PartialOrd, Ord)]
struct KitMerit {
    passed: bool,
    rigid_pieces: usize,
}

impl KitMerit {
    fn of(kit: &crate::blocks::Kit, report: &crate::check::KitReport) -> KitMerit {
        KitMerit {
            passed: report.passed(),
            rigid_pieces: kit.count_instances(crate::blocks::BlockKind::Rigid),
        }
    }
}

/// Growth rounds of [`cut_and_check`]: each grows every unprintable rigid type by
/// one class. A window of the house fixture takes two (its front and back frames).
pub const MAX_GROWTH_ROUNDS: usize = 8;

/// Growth rounds in a row that may add no printed rigid piece before growing stops.
pub const GROWTH_PATIENCE: usize = 2;

/// Print splits [`cut_and_check`] may add (each halves the longest part that does
/// not fit).
pub const MAX_PRINT_SPLITS: usize = 4;

/// Rounds of [`cut_and_check`] for stuck rigid types (each can only free pieces;
/// one sufficed on every model tried).
pub const MAX_STUCK_ROUNDS: usize = 3;

#[cfg(test)]
mod tests {
    use super::KitMerit;

    #[test]
    fn a_kit_that_passes_beats_one_with_more_rigid_pieces_that_fails() {
        let passing = KitMerit {
            passed: true,
            rigid_pieces: 0,
        };
        let failing = KitMerit {
            passed: false,
            rigid_pieces: 120,
        };
        assert!(passing > failing);
        assert!(
            KitMerit {
                passed: true,
                rigid_pieces: 8
            } > passing
        );
        assert_eq!(
            KitMerit::default(),
            KitMerit {
                passed: false,
                rigid_pieces: 0
            }
        );
    }
}
