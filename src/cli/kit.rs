//! `tilekit kit MODEL -o DIR`: the whole job. load → features → symmetry → tiles →
//! cuts → simplify → blocks → check → variants, with progress per stage, a summary
//! table, and the kit folder written at once (a temporary folder renamed into place).

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;

use super::{CliError, LoadArgs};
use crate::blocks::{self, BlockConfig, BlockKind, Kit, KitInput, PieceMode, folder};
use crate::grammar::{CostConfig, GrammarConfig, Operations, SearchKind};
use crate::mesh;
use crate::pipeline;
use crate::printer::profile;

#[derive(Debug, Args)]
pub struct KitArgs {
    /// Model file (.stl, .obj or .3mf), millimetres.
    pub model: PathBuf,
    /// The kit folder to write (must not exist or be empty, unless --force).
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Replace an existing, non-empty kit folder.
    #[arg(long)]
    pub force: bool,
    #[command(flatten)]
    pub load: LoadArgs,
    /// Printer profile (a name in printer-profiles/ or a .toml path): its clearance,
    /// nozzle and build volume.
    #[arg(long, value_name = "NAME", default_value = "marlin-generic")]
    pub printer: String,
    /// Neighbourhood radius r as a fraction of the bounding-box diagonal [default: 0.02].
    #[arg(long, value_name = "FRACTION")]
    pub radius_rel: Option<f64>,
    /// n_target: the number of non-redundant global cut pairs to keep.
    #[arg(long = "cuts", value_name = "N", default_value_t = 2)]
    pub n_target: usize,
    /// α_R, the weight of the redundancy term C_R (lower merges more).
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    pub alpha_r: f64,
    /// α_SA: C_R is not counted below this.
    #[arg(long, value_name = "X", default_value_t = 0.05)]
    pub alpha_sa: f64,
    /// Seed of the search's random choices; the same seed gives the same kit.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Search strategy.
    #[arg(long, value_enum, default_value_t = SearchKind::Anneal)]
    pub search: SearchKind,
    /// All three unsafe simplifications (Sec. 4.4): fewer pieces, fewer variations.
    #[arg(long = "unsafe")]
    pub unsafe_operations: bool,
    /// `tiles`: a piece per simplified tile group (Sec. 5); `cuts`: split the model
    /// along its global cuts only (Sec. 6, Fig. 16).
    #[arg(long, value_enum, default_value_t = PieceMode::Tiles)]
    pub pieces: PieceMode,
    /// Plate thickness t: how deep planar patches reach into the model, mm
    /// [default: r].
    #[arg(long, value_name = "MM")]
    pub thickness: Option<f64>,
    /// Gap per side at mating surfaces, mm [default: the printer profile's].
    #[arg(long, value_name = "MM")]
    pub clearance: Option<f64>,
    /// Segments around the balls and cylinders the pieces are cut with (more: smoother
    /// mating surfaces, slower cutting).
    #[arg(long, value_name = "N", default_value_t = blocks::shape::Resolution::default().segments)]
    pub segments: u32,
    /// No progress lines.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Stage lines on standard error: a line per stage with its time, and a redrawn
/// counter for long stages on a terminal.
struct Stages {
    quiet: bool,
    tty: bool,
    total: usize,
    current: usize,
    started: Instant,
    last_draw: Instant,
}

impl Stages {
    fn new(quiet: bool, total: usize) -> Stages {
        // SAFETY: isatty only inspects the descriptor.
        let tty = unsafe { libc::isatty(2) } == 1;
        Stages {
            quiet,
            tty,
            total,
            current: 0,
            started: Instant::now(),
            last_draw: Instant::now(),
        }
    }

    fn begin(&mut self, name: &str) {
        self.current += 1;
        self.started = Instant::now();
        if !self.quiet && self.tty {
            eprint!("\r[{}/{}] {name} …\x1b[K", self.current, self.total);
        }
    }

    fn step(&mut self, what: &str, done: usize, of: usize) {
        if self.quiet || !self.tty || self.last_draw.elapsed().as_millis() < 100 {
            return;
        }
        self.last_draw = Instant::now();
        let width = 24;
        let filled = if of == 0 { width } else { done * width / of };
        eprint!(
            "\r[{}/{}] {what} [{}{}] {done}/{of}\x1b[K",
            self.current,
            self.total,
            "#".repeat(filled),
            "-".repeat(width - filled)
        );
        let _ = std::io::stderr().flush();
    }

    fn end(&mut self, name: &str, detail: &str) -> f64 {
        let seconds = self.started.elapsed().as_secs_f64();
        if !self.quiet {
            let lead = if self.tty { "\r" } else { "" };
            eprintln!(
                "{lead}[{}/{}] {name:<10} {seconds:>7.2} s  {detail}\x1b[K",
                self.current, self.total
            );
        }
        seconds
    }
}

pub fn run(args: KitArgs) -> Result<ExitCode, CliError> {
    folder::check_destination(&args.output, args.force).map_err(kit_folder)?;
    let printer = profile::load(&args.printer, &profile::default_dir())
        .map_err(|e| CliError::Output(format!("printer profile: {e}")))?;
    let mut stages = Stages::new(args.quiet, 9);

    stages.begin("load");
    let model =
        mesh::load_model(&args.model, &args.load.options()).map_err(|source| CliError::Load {
            path: args.model.clone(),
            source,
        })?;
    stages.end(
        "load",
        &format!(
            "{} triangles, {:.1} mm diagonal",
            model.mesh.triangles.len(),
            model.tolerances.diagonal
        ),
    );
    let radius = args
        .radius_rel
        .map(|rel| rel * model.tolerances.diagonal)
        .unwrap_or(model.tolerances.radius);

    stages.begin("analysis");
    let analysis = pipeline::analyze(&model, radius).map_err(CliError::Pipeline)?;
    let mut graph = analysis.tiling.graph.clone();
    if let Some(m) = graph.model.as_mut() {
        m.file = Some(args.model.display().to_string());
    }
    stages.end(
        "analysis",
        &format!(
            "r = {radius:.2} mm, {} tiles, {} rigid types",
            graph.nodes.len(),
            graph.count_types(crate::tiles::TileKind::Rigid)
        ),
    );

    stages.begin("simplify");
    let config = GrammarConfig {
        cost: CostConfig {
            alpha_r: args.alpha_r,
            alpha_sa: args.alpha_sa,
            n_target: args.n_target,
            overlap: true,
            cuts: true,
        },
        operations: Operations {
            replace: true,
            merge_same_type: args.unsafe_operations,
            collapse_cycles: args.unsafe_operations,
            collapse_lines: args.unsafe_operations,
        },
        search: args.search,
        seed: args.seed,
        keep: 5,
        series: None,
    };
    let (cuts, grammar) = pipeline::simplify(&model, &analysis.features, &graph, config)
        .map_err(CliError::Grammar)?;
    let best = &grammar.best.summary;
    stages.end(
        "simplify",
        &format!(
            "{} rigid pieces of {} types, cost {:.3}, {} cut pairs",
            best.rigid_pieces, best.rigid_types, best.cost.total, best.n_cuts
        ),
    );

    stages.begin("blocks");
    let block_config = BlockConfig {
        mode: args.pieces,
        thickness: args.thickness,
        clearance: args.clearance.unwrap_or(printer.clearance),
        resolution: blocks::shape::Resolution {
            segments: args.segments.max(8),
        },
    };
    let input = KitInput {
        mesh: &model.mesh,
        features: &analysis.features,
        graph: &graph,
        cuts: &cuts,
        simplified: &grammar.best,
    };
    let kit = {
        let mut progress = |what: &str, done: usize, of: usize| stages.step(what, done, of);
        blocks::build_kit(&input, &block_config, &mut progress)
    }
    .map_err(|e| CliError::Output(format!("cutting blocks: {e}")))?;
    stages.end(
        "blocks",
        &format!("{} pieces of {} types", kit.instances.len(), kit.types.len()),
    );

    // Everything goes into a staging folder first, renamed into place at the end.
    let staging = folder::staging_folder(&args.output).map_err(kit_folder)?;
    let written = folder::write_kit_files(
        &staging,
        &kit,
        &model.mesh,
        Some(&args.model.display().to_string()),
    )
    .map_err(kit_folder)
    .and_then(|()| {
        blocks::export::write_exports(&staging, &kit, &model.mesh)
            .map_err(|e| CliError::Output(format!("kit exports: {e}")))
    })
    .and_then(|()| folder::publish(&staging, &args.output, args.force).map_err(kit_folder));
    if let Err(e) = written {
        let _ = std::fs::remove_dir_all(&staging);
        return Err(e);
    }
    print_summary(&kit);
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

fn print_summary(kit: &Kit) {
    println!(
        "{:<6} {:<6} {:>5} {:>10} {:>26}",
        "type", "kind", "count", "volume", "size (mm)"
    );
    for t in &kit.types {
        println!(
            "{:<6} {:<6} {:>5} {:>10.1} {:>8.1} × {:>5.1} × {:>5.1}",
            t.name,
            format!("{:?}", t.kind).to_lowercase(),
            t.instances.len(),
            t.volume,
            t.size.x,
            t.size.y,
            t.size.z
        );
    }
    let v = &kit.volumes;
    println!(
        "volumes: model {:.1}, covered {:.1}, pieces exact {:.1} ({:+.3} %), with clearance {:.1}, overlaps {:.3}",
        v.model,
        v.covered,
        v.pieces_exact,
        (v.pieces_exact - v.covered) / v.covered * 100.0,
        v.pieces,
        v.overlaps
    );
    let failed: Vec<_> = kit
        .instances
        .iter()
        .enumerate()
        .filter(|(_, i)| !i.congruence.holds())
        .collect();
    println!(
        "congruence: {} of {} instances hold",
        kit.instances.len() - failed.len(),
        kit.instances.len()
    );
    for (i, inst) in failed.iter().take(10) {
        println!(
            "  instance {i} of {}: {:?}",
            kit.types[inst.block_type].name, inst.congruence
        );
    }
    let _ = BlockKind::Rigid;
}

fn kit_folder(e: folder::KitFolderError) -> CliError {
    CliError::Output(format!("kit folder: {e}"))
}
