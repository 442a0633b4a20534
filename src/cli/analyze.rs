//! `tilekit analyze MODEL`: load → features → symmetry → tiles, a report of the
//! r-microtiles and their graph, the tile-graph JSON and a picture.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;

use super::progress::Counter;
use super::{CliError, LoadArgs};
use crate::features::Features;
use crate::mesh::{self, Model, remesh};
use crate::pipeline;
use crate::render::{self, Camera, Scene, SceneMesh, palette};
use crate::symmetry::Symmetry;
use crate::tiles::{self, TileKind, Tiling};

#[derive(Debug, Args)]
pub struct AnalyzeArgs {
    /// Model file (.stl, .obj or .3mf), millimetres.
    pub model: PathBuf,
    #[command(flatten)]
    pub load: LoadArgs,
    /// Neighbourhood radius r in mm.
    #[arg(long, value_name = "MM", conflicts_with = "radius_rel")]
    pub radius: Option<f64>,
    /// Neighbourhood radius r as a fraction of the model's size (the diameter of its smallest enclosing ball; for a box, its diagonal) [default: 0.02].
    #[arg(long, value_name = "FRACTION")]
    pub radius_rel: Option<f64>,
    /// Write the tile graph as JSON (docs/formats.md).
    #[arg(short, long, value_name = "TILES.json")]
    pub output: Option<PathBuf>,
    /// Draw the model with every tile coloured by its type.
    #[arg(long, value_name = "PICTURE.png")]
    pub png: Option<PathBuf>,
    /// List every type, not just a summary.
    #[arg(long)]
    pub verbose: bool,
    /// No progress lines.
    #[arg(long, short)]
    pub quiet: bool,
}

/// The loaded model and everything the pipeline computed from it.
pub struct Analysis {
    pub model: Model,
    pub features: Features,
    pub symmetry: Symmetry,
    pub tiling: Tiling,
    /// (stage, seconds), load first.
    pub times: Vec<(&'static str, f64)>,
}

pub fn analyze(args: &AnalyzeArgs) -> Result<Analysis, CliError> {
    let started = Instant::now();
    let model =
        mesh::load_model(&args.model, &args.load.options()).map_err(|source| CliError::Load {
            path: args.model.clone(),
            source,
        })?;
    let load_time = started.elapsed().as_secs_f64();
    let radius = match (args.radius, args.radius_rel) {
        (Some(mm), _) => mm,
        (None, Some(rel)) => rel * model.tolerances.diagonal,
        (None, None) => model.tolerances.radius,
    };
    let mut counter = Counter::new(args.quiet, "  ");
    let analysed = pipeline::analyze_with_progress(&model, radius, &mut |what, done, of| {
        counter.step(what, done, of)
    });
    counter.clear();
    let pipeline::Analysis {
        features,
        symmetry,
        mut tiling,
        times: stage_times,
    } = analysed.map_err(CliError::Pipeline)?;
    if let Some(m) = tiling.graph.model.as_mut() {
        m.file = Some(args.model.display().to_string());
    }
    let mut times = vec![("load", load_time)];
    times.extend(stage_times);
    Ok(Analysis {
        model,
        features,
        symmetry,
        tiling,
        times,
    })
}

pub fn run(args: AnalyzeArgs) -> Result<ExitCode, CliError> {
    for path in args.output.iter().chain(&args.png) {
        crate::output::check_file(path, &[&args.model])?;
    }
    let analysis = analyze(&args)?;
    print_report(&args, &analysis);
    // A large model's graph and picture take seconds each: say which is being made.
    let mut counter = Counter::new(args.quiet, "  ");
    if let Some(path) = &args.output {
        counter.label(&format!("writing {}", path.display()));
        let written = tiles::json::write_tile_graph(path, &analysis.tiling.graph);
        counter.clear();
        written.map_err(CliError::TileGraph)?;
        println!("wrote {}", path.display());
    }
    if let Some(path) = &args.png {
        counter.label(&format!("drawing {}", path.display()));
        let drawn = tile_picture(&analysis, 1200, 900).and_then(|image| image.save_png(path));
        counter.clear();
        drawn.map_err(CliError::Render)?;
        println!("wrote {}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}

fn print_report(args: &AnalyzeArgs, a: &Analysis) {
    let g = &a.tiling.graph;
    let radius = a.symmetry.radius;
    println!("{}", args.model.display());
    println!(
        "  r = {radius:.3} mm ({:.2} % of the diagonal {:.2} mm), ε = {:.4} mm",
        100.0 * radius / a.model.tolerances.diagonal,
        a.model.tolerances.diagonal,
        a.model.tolerances.epsilon
    );
    println!(
        "  features:           {} regions, {} lines, {} corners",
        a.features.regions.len(),
        a.features.lines.len(),
        a.features.corners.len()
    );
    for (kind, name) in [
        (TileKind::Rigid, "rigid tiles:       "),
        (TileKind::OneSlippable, "1-slippable tiles: "),
        (TileKind::TwoSlippable, "2-slippable tiles: "),
    ] {
        println!(
            "  {name} {} of {} types",
            g.count_nodes(kind),
            g.count_types(kind)
        );
        let mut listed: Vec<(usize, &tiles::TileType)> = g
            .types
            .iter()
            .enumerate()
            .filter(|(_, t)| t.kind == kind)
            .collect();
        listed.sort_by(|x, y| y.1.instances.cmp(&x.1.instances).then(x.0.cmp(&y.0)));
        let shown = if args.verbose {
            listed.len()
        } else {
            listed.len().min(8)
        };
        for (k, t) in &listed[..shown] {
            if t.kind == TileKind::TwoSlippable {
                // Planar parts have no fixed size: their total area says more.
                let total: f64 = g
                    .nodes
                    .iter()
                    .filter(|n| n.tile_type as usize == *k)
                    .map(|n| n.area)
                    .sum();
                println!(
                    "      {:<5} {:>5} tiles, {:>9.2} mm² in all",
                    t.label, t.instances, total
                );
            } else {
                println!(
                    "      {:<5} {:>5} tiles, {:>9.2} mm² each",
                    t.label, t.instances, t.area
                );
            }
        }
        if shown < listed.len() {
            println!(
                "      … {} more types (--verbose lists all)",
                listed.len() - shown
            );
        }
    }
    println!(
        "  edges:              {} in {} connection classes (largest: {:?})",
        g.edges.len(),
        g.connection_classes.len(),
        &g.connection_class_sizes()[..g.connection_classes.len().min(6)]
    );
    let times: Vec<String> = a
        .times
        .iter()
        .map(|(stage, s)| format!("{stage} {:.1} ms", s * 1e3))
        .collect();
    println!("  time:               {}", times.join(", "));
    if let Some(mib) = peak_memory_mib() {
        println!("  peak memory:        {mib:.0} MiB");
    }
}

/// The model with every tile coloured by its type: rigid types in the palette's
/// colours, 1-slippable profiles and 2-slippable parts in neutral greys (Fig. 3).
pub fn tile_picture(
    a: &Analysis,
    width: u32,
    height: u32,
) -> Result<render::Image, render::RenderError> {
    let g = &a.tiling.graph;
    let colours = kind_colours(g.types.iter().map(|t| t.kind));
    picture_by_node(
        &a.model,
        &a.features,
        &a.tiling,
        a.symmetry.radius,
        |node| colours[g.nodes[node as usize].tile_type as usize],
        width,
        height,
    )
}

/// A colour per type: rigid types from the palette by index, each 1-slippable type its
/// own neutral grey, 2-slippable types the lightest grey.
pub fn kind_colours(kinds: impl Iterator<Item = TileKind>) -> Vec<[u8; 3]> {
    let mut grey = 0;
    kinds
        .enumerate()
        .map(|(k, kind)| match kind {
            TileKind::Rigid => palette::type_colour(k),
            TileKind::OneSlippable => {
                grey += 1;
                palette::neutral_grey(grey)
            }
            TileKind::TwoSlippable => palette::neutral_grey(0),
        })
        .collect()
}

/// The model with every surface point coloured by `colour_of_node` of the tile that
/// owns it.
pub fn picture_by_node(
    model: &Model,
    features: &Features,
    tiling: &Tiling,
    radius: f64,
    colour_of_node: impl Fn(u32) -> [u8; 3],
    width: u32,
    height: u32,
) -> Result<render::Image, render::RenderError> {
    let (fine, parent) = remesh::split_for_display(&model.mesh, radius / 8.0);
    let colours = (0..fine.triangles.len())
        .map(|t| {
            let [p, q, r] = fine.corners(t);
            let region = features.region_of_triangle[parent[t] as usize];
            tiling
                .node_at((p + q + r) / 3.0, region)
                .map(&colour_of_node)
                .unwrap_or(palette::DEFAULT_MESH)
        })
        .collect();
    // The finely split copy carries the colours; the model's own mesh draws the
    // outlines (the split copy has T-junctions, which would show as edges).
    let scene = Scene::new()
        .with(
            SceneMesh::owned(fine)
                .triangle_colours(colours)
                .outline(false)
                .colour_edges(false),
        )
        .with(SceneMesh::new(&model.mesh).surface(false));
    render::render(&scene, &Camera::three_quarter(), width, height)
}

/// Peak resident memory of this process so far, MiB (Linux and other Unixes).
pub(super) fn peak_memory_mib() -> Option<f64> {
    #[cfg(unix)]
    {
        // SAFETY: getrusage only writes into the struct passed to it.
        let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
        if unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) } == 0 {
            return Some(usage.ru_maxrss as f64 / 1024.0);
        }
    }
    None
}
