//! `tilekit simplify TILES.json`: global cuts, then grammar simplification (paper
//! Sec. 4) — a Table-1 row on screen, the grammar JSON and a picture.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Args;

use super::progress::Counter;
use super::{CliError, LoadArgs};
use crate::cuts::GlobalCuts;
use crate::features::{self, Features};
use crate::grammar::{
    self, ApproxTolerances, BoxMatcher, CostConfig, Grammar, GrammarConfig, Operations, SearchKind,
    ShapeMatcher, Simplifier,
};
use crate::mesh::{self, Model};
use crate::pipeline;
use crate::render;
use crate::tiles::{self, TileGraph};

#[derive(Debug, Args)]
pub struct SimplifyArgs {
    /// Tile graph from `tilekit analyze -o`, or a hand-labelled abstract graph.
    pub tiles: PathBuf,
    /// The model the graph was computed from [default: the file named in the graph,
    /// looked up as given and next to the graph file]. Abstract graphs have none.
    #[arg(long, value_name = "MODEL")]
    pub model: Option<PathBuf>,
    #[command(flatten)]
    pub load: LoadArgs,
    /// n_target: the number of non-redundant global cut pairs to keep.
    #[arg(long = "cuts", value_name = "N", default_value_t = 2)]
    pub n_target: usize,
    /// α_R, the weight of the redundancy term C_R (lower merges more).
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    pub alpha_r: f64,
    /// α_SA: C_R is not counted below this.
    #[arg(long, value_name = "X", default_value_t = 0.05)]
    pub alpha_sa: f64,
    /// Search strategy.
    #[arg(long, value_enum, default_value_t = SearchKind::Anneal)]
    pub search: SearchKind,
    /// Seed of the random choices; the same seed gives the same result.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Random search: number of series [default: N_C, the number of rigid types].
    #[arg(long, value_name = "N")]
    pub series: Option<usize>,
    /// Tile replacement with approximate matching (Sec. 4.2.2) [default: on].
    #[arg(long, overrides_with = "no_replace")]
    pub replace: bool,
    /// Exact types only: no tile replacement.
    #[arg(long)]
    pub no_replace: bool,
    /// Unsafe: merge neighbouring tiles of the same type (Sec. 4.4).
    #[arg(long)]
    pub merge_same_type: bool,
    /// Unsafe: collapse classes whose edges form cycles (Sec. 4.4).
    #[arg(long)]
    pub collapse_cycles: bool,
    /// Unsafe: collapse rigid tiles with the 1-slippable stretches between them
    /// (Sec. 4.4).
    #[arg(long)]
    pub collapse_lines: bool,
    /// Ours: also collapse rigid tiles with the line stretches and planar parts no
    /// larger than this many r next to them, so that a block spans the short
    /// stretches and small faces between its corners (0: none, as in the paper).
    #[arg(long, value_name = "R", default_value_t = 0.0)]
    pub collapse_spans: f64,
    /// All three unsafe operations at once (as the paper's own experiments use).
    #[arg(long = "unsafe")]
    pub unsafe_operations: bool,
    /// Count the overlap term C_O [default: yes for graphs from a model, no for
    /// abstract graphs, as in the paper's Fig. 12].
    #[arg(long, value_name = "BOOL")]
    pub overlap_term: Option<bool>,
    /// Count the global-cut term C_GC [default: as for --overlap-term].
    #[arg(long, value_name = "BOOL")]
    pub cut_term: Option<bool>,
    /// Stop the search after this many seconds and use the best grammar found so far
    /// (the report says when it did); 0: no limit.
    #[arg(long, value_name = "SECONDS", default_value = "60", value_parser = super::search_progress::parse_time_limit)]
    pub time_limit: f64,
    /// Distinct good solutions to keep in the output.
    #[arg(long, value_name = "N", default_value_t = 5)]
    pub keep: usize,
    /// Write the simplified grammar as JSON (docs/formats.md).
    #[arg(short, long, value_name = "GRAMMAR.json")]
    pub output: Option<PathBuf>,
    /// Draw the model with every piece coloured by its simplified type.
    #[arg(long, value_name = "PICTURE.png")]
    pub png: Option<PathBuf>,
    /// No progress lines.
    #[arg(long, short)]
    pub quiet: bool,
}

impl SimplifyArgs {
    fn config(&self, abstract_graph: bool) -> GrammarConfig {
        GrammarConfig {
            // No printer here: every period counts (kit passes its printable least).
            min_period: 0.0,
            cost: CostConfig {
                alpha_r: self.alpha_r,
                alpha_sa: self.alpha_sa,
                n_target: self.n_target,
                overlap: self.overlap_term.unwrap_or(!abstract_graph),
                cuts: self.cut_term.unwrap_or(!abstract_graph),
                // The paper's cost: no printer here, so no printability term.
                alpha_p: 0.0,
                min_material: 0.0,
            },
            operations: Operations {
                replace: !self.no_replace,
                merge_same_type: self.merge_same_type || self.unsafe_operations,
                collapse_cycles: self.collapse_cycles || self.unsafe_operations,
                collapse_lines: self.collapse_lines || self.unsafe_operations,
                collapse_spans: self.collapse_spans,
            },
            search: self.search,
            seed: self.seed,
            keep: self.keep,
            series: self.series,
            time_limit: super::search_progress::time_limit(self.time_limit),
            max_evaluations: None,
        }
    }
}

/// The model behind a graph, with its features.
pub struct Source {
    pub path: PathBuf,
    pub model: Model,
    pub features: Features,
}

/// Everything `simplify` computed.
pub struct Simplification {
    pub graph: TileGraph,
    pub source: Option<Source>,
    pub cuts: GlobalCuts,
    pub grammar: Grammar,
}

fn find_model(args: &SimplifyArgs, graph: &TileGraph) -> Result<Option<PathBuf>, CliError> {
    if let Some(path) = &args.model {
        return Ok(Some(path.clone()));
    }
    let Some(model) = &graph.model else {
        return Ok(None);
    };
    let Some(file) = &model.file else {
        return Err(CliError::Output(format!(
            "{} comes from a model but does not name its file; pass --model MODEL",
            args.tiles.display()
        )));
    };
    let given = PathBuf::from(file);
    let beside = args
        .tiles
        .parent()
        .map(|dir| dir.join(&given))
        .unwrap_or_else(|| given.clone());
    for candidate in [&given, &beside] {
        if candidate.is_file() {
            return Ok(Some(candidate.clone()));
        }
    }
    Err(CliError::Output(format!(
        "{} was computed from {file}, which cannot be found (looked at {} and {}); pass \
         --model MODEL",
        args.tiles.display(),
        given.display(),
        beside.display()
    )))
}

pub fn simplify(args: &SimplifyArgs) -> Result<Simplification, CliError> {
    let mut counter = Counter::new(args.quiet, "  ");
    // A large model's graph file takes seconds to read and check.
    counter.label(&format!("reading {}", args.tiles.display()));
    let graph = tiles::json::read_tile_graph(&args.tiles);
    counter.clear();
    let graph = graph.map_err(CliError::TileGraph)?;
    let source = match find_model(args, &graph)? {
        None => None,
        Some(path) => {
            let model =
                mesh::load_model(&path, &args.load.options()).map_err(|source| CliError::Load {
                    path: path.clone(),
                    source,
                })?;
            if let Some(m) = &graph.model {
                let d = model.tolerances.diagonal;
                if (d - m.diagonal).abs() > 1e-6 * m.diagonal.max(1.0) {
                    return Err(CliError::Output(format!(
                        "{} has a size (smallest enclosing ball diameter) of {d:.4} mm but the tile graph was \
                         computed for {:.4} mm; load it with the same --scale / --fit-height \
                         as `analyze`",
                        path.display(),
                        m.diagonal
                    )));
                }
            }
            let features = features::extract(&model.mesh, &model.tolerances);
            Some(Source {
                path,
                model,
                features,
            })
        }
    };
    let config = args.config(graph.model.is_none());
    let quiet = args.quiet;
    let search = |p: &grammar::SearchProgress| {
        if !quiet {
            super::search_progress::draw(p, "  ")
        }
    };
    let simplified = match (&source, &graph.model) {
        (Some(s), Some(_)) => pipeline::simplify_with_progress(
            &s.model,
            &s.features,
            &graph,
            config,
            None,
            &mut |what, done, of| counter.step(what, done, of),
            &search,
        ),
        _ => {
            // An abstract graph: no cuts, and shapes compared by their boxes.
            let cuts = GlobalCuts::default();
            let diagonal = mesh::BoundingBox::around(
                graph
                    .nodes
                    .iter()
                    .flat_map(|n| [n.bounds.min, n.bounds.max]),
            )
            .map_or(0.0, |b| b.diagonal());
            let matcher = BoxMatcher {
                tolerances: ApproxTolerances::for_diagonal(diagonal),
            };
            Simplifier::new(&graph, &cuts, Some(&matcher as &dyn ShapeMatcher), config)
                .map(|s| s.run_with_progress(&search))
                .map(|g| (cuts, g))
        }
    };
    counter.clear();
    if !quiet {
        super::search_progress::clear();
    }
    let (cuts, grammar) = simplified.map_err(CliError::Grammar)?;
    Ok(Simplification {
        graph,
        source,
        cuts,
        grammar,
    })
}

pub fn run(args: SimplifyArgs) -> Result<ExitCode, CliError> {
    let inputs: Vec<&std::path::Path> = std::iter::once(args.tiles.as_path())
        .chain(args.model.as_deref())
        .collect();
    for path in args.output.iter().chain(&args.png) {
        crate::output::check_file(path, &inputs)?;
    }
    let s = simplify(&args)?;
    print_report(&args, &s);
    if let Some(path) = &args.output {
        grammar::json::write_grammar(path, &s.graph, &s.cuts, &s.grammar)
            .map_err(CliError::GrammarFile)?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &args.png {
        let Some(source) = &s.source else {
            return Err(CliError::Output(
                "--png needs a model; an abstract graph has no surface to draw".to_owned(),
            ));
        };
        let image = picture(source, &s, 1200, 900)?;
        image.save_png(path).map_err(CliError::Render)?;
        println!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn print_report(args: &SimplifyArgs, s: &Simplification) {
    let g = &s.grammar;
    let (a, b) = (&g.initial.summary, &g.best.summary);
    println!("{}", args.tiles.display());
    if s.source.is_some() {
        println!(
            "  global cuts:        {} planes in {} directions, {} symmetric pairs ({} non-redundant), {:.0} ms",
            s.cuts.planes.len(),
            s.cuts.directions.len(),
            s.cuts.pairs.len(),
            a.n_cuts,
            s.cuts.seconds * 1e3
        );
    }
    let ratio = |x: f64, y: f64| {
        if y > 0.0 {
            format!("{:.1}×", x / y)
        } else {
            "–".into()
        }
    };
    println!(
        "                      {:>10} {:>10} {:>8}",
        "initial", "optimized", "reduction"
    );
    println!(
        "  rigid pieces        {:>10} {:>10} {:>8}",
        a.rigid_pieces,
        b.rigid_pieces,
        ratio(a.rigid_pieces as f64, b.rigid_pieces as f64)
    );
    println!(
        "  rigid types         {:>10} {:>10} {:>8}",
        a.rigid_types,
        b.rigid_types,
        ratio(a.rigid_types as f64, b.rigid_types as f64)
    );
    println!(
        "  slippable pieces    {:>10} {:>10}",
        a.slippable_pieces, b.slippable_pieces
    );
    println!(
        "  slippable types     {:>10} {:>10}",
        a.slippable_types, b.slippable_types
    );
    for (name, x, y) in [
        ("C_R (redundancy)", a.cost.redundancy, b.cost.redundancy),
        ("C_C (complexity)", a.cost.complexity, b.cost.complexity),
        ("C_O (overlap)", a.cost.overlap, b.cost.overlap),
        ("C_GC (cuts)", a.cost.cuts, b.cost.cuts),
    ] {
        println!("  {name:<18}  {x:>10.3} {y:>10.3}");
    }
    println!(
        "  cost                {:>10.3} {:>10.3} {:>8}",
        a.cost.total,
        b.cost.total,
        ratio(a.cost.total, b.cost.total)
    );
    println!(
        "  alive cut pairs     {:>10} {:>10}   (non-redundant: {} → {}, target {})",
        a.alive_pairs, b.alive_pairs, a.n_cuts, b.n_cuts, g.config.cost.n_target
    );
    println!(
        "  collapsed classes   {:>10} of {} eligible ({} connection classes)",
        g.best.collapsed_classes.len(),
        g.search.eligible_classes,
        s.graph.connection_classes.len()
    );
    if g.best.types.iter().any(|t| !t.replaced.is_empty()) {
        let replaced: usize = g
            .best
            .types
            .iter()
            .flat_map(|t| &t.replaced)
            .map(|r| r.instances)
            .sum();
        println!(
            "  replacement         {replaced} pieces replaced, largest deviation {:.4} mm, {:.1} % of area unmatched",
            g.best.deviation.distance,
            100.0 * g.best.deviation.unmatched_area
        );
    }
    println!(
        "  search              {} (seed {}), {} evaluations, {:.3} s",
        g.search.kind.name(),
        g.search.seed,
        g.search.evaluations,
        g.search.seconds
    );
    if g.search.timed_out {
        println!(
            "  time limit          the search stopped at its limit of {:.0} s; the best grammar \
             found until then is used (raise --time-limit, or 0 for none, to search longer)",
            g.search.time_limit.unwrap_or(0.0)
        );
    }
}

/// The model with every piece coloured by its simplified type (slippable pieces grey).
fn picture(
    source: &Source,
    s: &Simplification,
    width: u32,
    height: u32,
) -> Result<render::Image, CliError> {
    let radius = s
        .graph
        .model
        .as_ref()
        .map(|m| m.radius)
        .unwrap_or(source.model.tolerances.radius);
    let analysis = pipeline::analyze(&source.model, radius).map_err(CliError::Pipeline)?;
    if analysis.tiling.graph.nodes.len() != s.graph.nodes.len() {
        return Err(CliError::Output(format!(
            "{} no longer gives the tile graph's {} tiles (it gives {}); rerun analyze",
            source.path.display(),
            s.graph.nodes.len(),
            analysis.tiling.graph.nodes.len()
        )));
    }
    let best = &s.grammar.best;
    let mut piece_of_tile = vec![0u32; s.graph.nodes.len()];
    for (k, p) in best.pieces.iter().enumerate() {
        for &m in &p.members {
            piece_of_tile[m as usize] = k as u32;
        }
    }
    let colours = super::analyze::kind_colours(best.types.iter().map(|t| t.kind));
    super::analyze::picture_by_node(
        &source.model,
        &analysis.features,
        &analysis.tiling,
        radius,
        |node| colours[best.pieces[piece_of_tile[node as usize] as usize].piece_type as usize],
        width,
        height,
    )
    .map_err(CliError::Render)
}
