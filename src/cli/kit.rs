//! `tilekit kit MODEL -o DIR`: the whole job. load → features → symmetry → tiles →
//! cuts → simplify → blocks → check → variants, with progress per stage, a summary
//! table, and the kit folder written at once (a temporary folder renamed into place).

use std::io::IsTerminal;
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;

use super::progress::Counter;
use super::{CliError, LoadArgs};
use serde::Serialize;

use crate::blocks::{self, BlockConfig, BlockKind, Kit, KitInput, PieceMode, folder};
use crate::check::{CheckConfig, KitReport};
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
    /// Neighbourhood radius r as a fraction of the model's size (the diameter of its smallest enclosing ball; for a box, its diagonal) [default: 0.02]. `auto`: cut a kit at each of --radius-candidates and keep the one that passes every check with the most cut pairs, then the fewest printed parts, then the fewest types (report.json's radius_choice says what each came to).
    #[arg(long, value_name = "FRACTION|auto", value_parser = parse_radius_rel)]
    pub radius_rel: Option<RadiusRel>,
    /// The fractions `--radius-rel auto` tries, in order.
    #[arg(long, value_name = "FRACTIONS", value_delimiter = ',', default_values_t = DEFAULT_RADIUS_CANDIDATES)]
    pub radius_candidates: Vec<f64>,
    /// n_target: the number of non-redundant global cut pairs the search aims for
    /// [default: 2]. Given, it is also the most cut pairs the kit is cut along: the
    /// search may leave more alive when nothing kills them (`--cuts 1` on the house
    /// fixture: 3 wall slabs instead of 12). Without it the kit is cut along every
    /// pair the grammar counts, less those whose slabs cannot be printed.
    #[arg(long = "cuts", value_name = "N")]
    pub n_target: Option<usize>,
    /// α_R, the weight of the redundancy term C_R (lower merges more).
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    pub alpha_r: f64,
    /// α_SA: C_R is not counted below this.
    #[arg(long, value_name = "X", default_value_t = 0.05)]
    pub alpha_sa: f64,
    /// α_P, the weight of the printability term C_P (ours): the rigid pieces whose
    /// estimated material is below the printer profile's least part volume, over
    /// the rigid tiles, so that the search merges crumbs into printable groups. 0
    /// leaves it out (the paper's cost).
    #[arg(long, value_name = "X", default_value_t = 1.0)]
    pub alpha_p: f64,
    /// Seed of the search's random choices; the same seed gives the same kit.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Search strategy.
    #[arg(long, value_enum, default_value_t = SearchKind::Anneal)]
    pub search: SearchKind,
    /// Stop the grammar search after this many seconds and use the best grammar found
    /// so far (the report says when it did); 0: no limit.
    #[arg(long, value_name = "SECONDS", default_value = "60", value_parser = super::search_progress::parse_time_limit)]
    pub time_limit: f64,
    /// All three unsafe simplifications (Sec. 4.4): fewer pieces, fewer variations.
    #[arg(long = "unsafe")]
    pub unsafe_operations: bool,
    /// Let the search also collapse rigid tiles with the line stretches and planar
    /// parts no larger than this many r next to them (their boxes' diagonals), so
    /// that a piece spans the short stretches and small faces between its corners:
    /// a window recess with its reveals and bottom. 0: none, as in the paper.
    #[arg(long, value_name = "R", default_value_t = 0.0)]
    pub collapse_spans: f64,
    /// `tiles`: a piece per simplified tile group (Sec. 5); `cuts`: split the model
    /// along its global cuts only (Sec. 6, Fig. 16).
    #[arg(long, value_enum, default_value_t = PieceMode::Tiles)]
    pub pieces: PieceMode,
    /// Cut the slabs only along each cut pair's own two planes. By default the kit
    /// is also cut one period further out from a pair's planes, as far as the model
    /// repeats and an end slab stays at least a period long, so that every period
    /// is a slab of one type (more parts, fewer types).
    #[arg(long)]
    pub no_period_slabs: bool,
    /// Cut along every cut pair the grammar counts. By default, once the kit
    /// passes, a pair is left out when the kit without it passes too with fewer
    /// printed parts and no more types (the pair the model repeats along most
    /// always stays, and no part may grow past half the model): fewer parts to
    /// print and glue, but no variants along the pair left out.
    #[arg(long)]
    pub every_pair: bool,
    /// Cut out every printable rigid type. By default, once the kit passes, the
    /// rigid types whose parts are each below three times the profile's least part
    /// volume (nubs, such as a brick fence's mortar crossings) are kept in the slabs
    /// when the kit without them passes too with fewer printed parts and no more
    /// types.
    #[arg(long)]
    pub keep_nubs: bool,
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
    /// When a check fails, write the kit anyway, into DIR-failed, to look at what
    /// failed. Without it a kit that fails its checks writes nothing (exit 1).
    #[arg(long)]
    pub keep_failed: bool,
    /// No progress lines.
    #[arg(long, short)]
    pub quiet: bool,
}

/// `--radius-rel`: a fraction of the model's size, or `auto`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum RadiusRel {
    Fraction(f64),
    Auto,
}

fn parse_radius_rel(text: &str) -> Result<RadiusRel, String> {
    if text.eq_ignore_ascii_case("auto") {
        return Ok(RadiusRel::Auto);
    }
    text.parse::<f64>().map(RadiusRel::Fraction).map_err(|_| {
        format!("`{text}` is neither a fraction of the model's size (0.02) nor `auto`")
    })
}

/// What `--radius-rel auto` tries: the default 2 % and a step either side, up to the
/// 4 % at which the house fixture's window corners see each other (issue 14).
const DEFAULT_RADIUS_CANDIDATES: [f64; 4] = [0.015, 0.02, 0.03, 0.04];

/// Where `--keep-failed` writes a kit that failed its checks: DIR-failed, beside DIR.
pub fn failed_folder(dir: &std::path::Path) -> std::path::PathBuf {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "kit".to_owned());
    dir.with_file_name(format!("{name}-failed"))
}

/// Stage lines on standard error: a line per stage with its time, and a redrawn
/// counter for long stages on a terminal.
struct Stages {
    quiet: bool,
    tty: bool,
    total: usize,
    current: usize,
    started: Instant,
    counter: Counter,
}

impl Stages {
    fn new(quiet: bool, total: usize) -> Stages {
        let tty = std::io::stderr().is_terminal();
        Stages {
            quiet,
            tty,
            total,
            current: 0,
            started: Instant::now(),
            counter: Counter::new(quiet, ""),
        }
    }

    fn begin(&mut self, name: &str) {
        self.current += 1;
        self.started = Instant::now();
        self.counter
            .start(&format!("[{}/{}] ", self.current, self.total));
        if !self.quiet && self.tty {
            eprint!("\r[{}/{}] {name} …\x1b[K", self.current, self.total);
            let _ = std::io::stderr().flush();
        }
    }

    fn step(&mut self, what: &str, done: usize, of: usize) {
        self.counter.step(what, done, of);
    }

    /// A part of a stage that has no count.
    fn label(&mut self, what: &str) {
        self.counter.label(what);
    }

    fn end(&mut self, name: &str, detail: &str) -> f64 {
        let seconds = self.started.elapsed().as_secs_f64();
        if !self.quiet {
            // Over a counter's line on a terminal; plain text in a log.
            let (lead, clear) = if self.tty { ("\r", "\x1b[K") } else { ("", "") };
            eprintln!(
                "{lead}[{}/{}] {name:<10} {seconds:>7.2} s  {detail}{clear}",
                self.current, self.total
            );
        }
        seconds
    }
}

/// The kit's blocks and check stages as `pipeline::cut_and_check` runs them: a
/// stage line each, their figures in the report, and a line when it cuts again
/// (the stage numbers repeat).
struct StageRounds<'a, R: FnMut(&'static str, f64)> {
    stages: &'a mut Stages,
    record: &'a mut R,
    quiet: bool,
    /// Whether a round has begun: the next `blocks` takes the same numbers again.
    started: bool,
}

impl<R: FnMut(&'static str, f64)> pipeline::KitRounds for StageRounds<'_, R> {
    fn begin(&mut self, stage: &'static str) {
        if stage == "blocks" && self.started {
            self.stages.current -= 2;
        }
        self.started = true;
        self.stages.begin(stage);
    }

    fn step(&mut self, what: &str, done: usize, of: usize) {
        self.stages.step(what, done, of);
    }

    fn end(&mut self, stage: &'static str, detail: &str) {
        let seconds = self.stages.end(stage, detail);
        (self.record)(stage, seconds);
    }

    fn again(&mut self, reason: &str) {
        if !self.quiet {
            eprintln!("      {reason}: cutting again");
        }
    }

    fn note(&mut self, what: &str) {
        if !self.quiet {
            eprintln!("      {what}");
        }
    }
}

/// One stage's figures for the report.
#[derive(Debug, Clone, Serialize)]
struct StageFigures {
    stage: &'static str,
    seconds: f64,
    /// Peak resident memory of the process when the stage ended, MiB.
    peak_mib: Option<f64>,
}

fn stage_figures(stage: &'static str, seconds: f64) -> StageFigures {
    StageFigures {
        stage,
        seconds,
        peak_mib: super::analyze::peak_memory_mib(),
    }
}

/// `report.json`: DESIGN.md "Figures every run reports", and the checks.
#[derive(Debug, Serialize)]
struct Report<'a> {
    format: &'static str,
    version: u32,
    model: String,
    radius: f64,
    /// What `--radius-rel auto` tried and why it kept `radius` (none: r was given
    /// or the default).
    radius_choice: Option<&'a RadiusChoice>,
    printer: &'a str,
    passed: bool,
    grammar: GrammarFigures<'a>,
    kit: KitFigures,
    /// The cut pairs of the grammar the kit was not cut along, and why.
    cut_pairs_left_out: &'a [LeftOutPair],
    checks: &'a KitReport,
    /// Parts per plate and the largest part's print time (none without plates).
    builder: Option<&'a BuilderFigures>,
    /// What the model itself, at the size it was cut, breaks of the printability
    /// rule, and the least scale tried at which it would not (none when it keeps it).
    model_too_fine: Option<&'a crate::check::ScaleHint>,
    stages: &'a [StageFigures],
}

#[derive(Debug, Serialize)]
struct BuilderFigures {
    /// Printed parts on each plate, in plate order.
    parts_per_plate: Vec<usize>,
    largest_part: Option<LargestPart>,
}

#[derive(Debug, Serialize)]
struct LargestPart {
    name: String,
    volume: f64,
    /// The built-in slicer's estimate at its defaults (`None`: it could not slice
    /// the part, and `error` says why).
    estimate: Option<crate::slice::PrintEstimate>,
    error: Option<String>,
}

fn builder_figures(
    kit: &Kit,
    plan: &crate::plate::PlatePlan,
    printer: &crate::printer::profile::Profile,
) -> BuilderFigures {
    let mut parts_per_plate = vec![0; plan.packing.plates];
    for placement in &plan.packing.placements {
        if let Some(count) = parts_per_plate.get_mut(placement.plate) {
            *count += 1;
        }
    }
    let largest_part = kit
        .types
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.volume.total_cmp(&b.1.volume))
        .and_then(|(k, t)| plan.types.get(k).map(|p| (t, p)))
        .map(|(t, oriented)| {
            let settings = crate::slice::SliceSettings::for_profile(printer);
            let estimate = crate::slice::print_estimate(&oriented.oriented, printer, &settings);
            LargestPart {
                name: t.name.clone(),
                volume: t.volume,
                error: estimate.as_ref().err().map(|e| e.to_string()),
                estimate: estimate.ok(),
            }
        });
    BuilderFigures {
        parts_per_plate,
        largest_part,
    }
}

fn print_builder(builder: &BuilderFigures) {
    let plates: Vec<String> = builder
        .parts_per_plate
        .iter()
        .enumerate()
        .map(|(k, n)| format!("plate {}: {n} parts", k + 1))
        .collect();
    println!("plates: {}", plates.join(", "));
    if let Some(part) = &builder.largest_part {
        match (&part.estimate, &part.error) {
            (Some(e), _) => {
                let minutes = (e.seconds / 60.0).round() as u64;
                println!(
                    "largest part: {} ({:.1} cm³), about {}h{:02} to print and {:.1} cm³ of filament (built-in slicer, its defaults, {} layers)",
                    part.name,
                    part.volume / 1000.0,
                    minutes / 60,
                    minutes % 60,
                    e.filament_mm3 / 1000.0,
                    e.layers
                );
            }
            (None, Some(error)) => println!(
                "largest part: {} ({:.1} cm³), no print time: {error}",
                part.name,
                part.volume / 1000.0
            ),
            (None, None) => {}
        }
    }
}

#[derive(Debug, Serialize)]
struct GrammarFigures<'a> {
    initial: &'a crate::grammar::Summary,
    best: &'a crate::grammar::Summary,
    /// The grammar the kit was cut from: the search's best, grown where its rigid
    /// types could not be printed (`pipeline::cut_and_check`).
    cut_from: &'a crate::grammar::Summary,
    /// What the search did: evaluations, seconds, the time limit and whether it hit it.
    search: &'a crate::grammar::SearchReport,
}

#[derive(Debug, Serialize)]
struct KitFigures {
    rigid_pieces: usize,
    rigid_types: usize,
    slippable_pieces: usize,
    slippable_types: usize,
    cut_pairs: usize,
    slippable_variants: u64,
    volumes: blocks::KitVolumes,
    types: Vec<TypeFigures>,
}

/// A counted cut pair the kit is not cut along (`pipeline::Recut`).
#[derive(Debug, Serialize)]
struct LeftOutPair {
    pair: u32,
    /// `unprintable-slabs`: its planes left slippable parts that break the
    /// printability rule; `fewer-parts`: the kit without it passed with fewer
    /// printed parts and no more types.
    why: &'static str,
    /// The slippable parts that broke the rule (`unprintable-slabs`).
    parts: Vec<String>,
    /// Printed parts and types with the pair, and without it (`fewer-parts`).
    with: Option<(usize, usize)>,
    without: Option<(usize, usize)>,
}

fn left_out_pairs(recuts: &[pipeline::Recut]) -> Vec<LeftOutPair> {
    recuts
        .iter()
        .filter_map(|r| match r {
            pipeline::Recut::DroppedPair { pair, parts } => Some(LeftOutPair {
                pair: *pair,
                why: "unprintable-slabs",
                parts: parts.clone(),
                with: None,
                without: None,
            }),
            pipeline::Recut::FewerParts {
                pair,
                before,
                after,
            } => Some(LeftOutPair {
                pair: *pair,
                why: "fewer-parts",
                parts: Vec::new(),
                with: Some(*before),
                without: Some(*after),
            }),
            _ => None,
        })
        .collect()
}

#[derive(Debug, Serialize)]
struct TypeFigures {
    name: String,
    kind: BlockKind,
    count: usize,
    volume: f64,
    size: [f64; 3],
}

fn kit_figures(kit: &Kit) -> KitFigures {
    let slippable = [BlockKind::Bar, BlockKind::Plate, BlockKind::Cell];
    KitFigures {
        rigid_pieces: kit.count_instances(BlockKind::Rigid),
        rigid_types: kit.count_types(BlockKind::Rigid),
        slippable_pieces: slippable.iter().map(|&k| kit.count_instances(k)).sum(),
        slippable_types: slippable.iter().map(|&k| kit.count_types(k)).sum(),
        cut_pairs: kit.pairs.len(),
        slippable_variants: kit.slippable_variants,
        volumes: kit.volumes.clone(),
        types: kit
            .types
            .iter()
            .map(|t| TypeFigures {
                name: t.name.clone(),
                kind: t.kind,
                count: t.instances.len(),
                volume: t.volume,
                size: t.size.to_array(),
            })
            .collect(),
    }
}

pub fn run(args: KitArgs) -> Result<ExitCode, CliError> {
    // Where the kit goes, checked before any work (src/output): the model must not
    // be inside it, and --force replaces only a folder tilekit wrote.
    crate::output::check_folder(&args.output, args.force, &[&args.model])?;
    let failed_dir = failed_folder(&args.output);
    if args.keep_failed {
        crate::output::check_folder(&failed_dir, args.force, &[&args.model])?;
    }
    let printer = profile::load(&args.printer, &profile::default_dir())
        .map_err(|e| CliError::Output(format!("printer profile: {e}")))?;
    let mut stages = Stages::new(args.quiet, 8);
    let mut figures: Vec<StageFigures> = Vec::new();

    stages.begin("load");
    let model =
        mesh::load_model(&args.model, &args.load.options()).map_err(|source| CliError::Load {
            path: args.model.clone(),
            source,
        })?;
    figures.push(stage_figures(
        "load",
        stages.end(
            "load",
            &format!(
                "{} triangles, {:.1} mm diagonal",
                model.mesh.triangles.len(),
                model.tolerances.diagonal
            ),
        ),
    ));
    let check_config = CheckConfig::for_printer(printer.nozzle_diameter, printer.build_volume)
        .with_rule(printer.print_rule());
    // The model itself against the rule: when it is too fine at this size, no kit
    // of it can pass, and the person is told the scale that would do.
    let scale_hint = crate::check::scale_hint(
        &model.mesh,
        &check_config.rule,
        check_config.thickness_samples,
    )
    .ok()
    .flatten();
    let (trial, radius_choice) = match args.radius_rel {
        Some(RadiusRel::Auto) => {
            let (trial, choice) =
                choose_radius(&args, &model, &printer, &check_config, &mut stages)?;
            (trial, Some(choice))
        }
        fixed => {
            let radius = match fixed {
                Some(RadiusRel::Fraction(rel)) => rel * model.tolerances.diagonal,
                _ => model.tolerances.radius,
            };
            (
                cut_at(&args, &model, &printer, &check_config, radius, &mut stages)?,
                None,
            )
        }
    };
    let Trial {
        radius,
        grammar,
        checked,
        left_out,
        figures: trial_figures,
    } = trial;
    figures.extend(trial_figures);
    let (kit, report, kit_grammar) = (checked.kit, checked.report, checked.grammar);

    // The pieces on the printer's plates (`tilekit plate` with its defaults). A
    // piece too large for the printer has failed the build-volume check already:
    // then the kit has no plates, and says why.
    stages.begin("plates");
    let types = crate::plate::kit_pieces(&kit);
    let plates = crate::plate::plan(&types, printer.build_volume, super::plate::DEFAULT_SPACING);
    let plates_detail = match &plates {
        Ok(plan) => format!(
            "{} plate(s) of {} (lower bound {})",
            plan.packing.plates, printer.name, plan.packing.lower_bound
        ),
        Err(e) => format!("none: {e}"),
    };
    // What a builder sees before printing: parts per plate, and how long the
    // largest part takes (sliced with the built-in slicer at its defaults).
    let builder = plates.as_ref().ok().map(|plan| {
        stages.label("plates: slicing the largest part for its print time");
        builder_figures(&kit, plan, &printer)
    });
    figures.push(stage_figures(
        "plates",
        stages.end("plates", &plates_detail),
    ));

    // A kit that failed its checks is written only on request, and under another
    // name, so that a folder called DIR always holds a kit that passed.
    if !report.passed() && !args.keep_failed {
        print_summary(&kit, &report, &left_out);
        eprintln!(
            "no kit written: {} check(s) failed (--keep-failed writes it to {} to look at):",
            report.failures.len(),
            failed_dir.display()
        );
        for f in &report.failures {
            eprintln!("  {f}");
        }
        print_scale_hint(scale_hint.as_ref());
        return Ok(ExitCode::from(1));
    }
    let target = if report.passed() {
        args.output.clone()
    } else {
        failed_dir.clone()
    };
    // Everything goes into a staging folder first, renamed into place at the end;
    // report.json last, so that a folder holding it is a finished kit.
    stages.begin("write");
    let staging = crate::output::staging::Staging::new(&target)?;
    let source = args.model.display().to_string();
    // A few seconds on a corpus kit (3 s of the castle keep's 4 s are the exports):
    // say which part is being written.
    stages.label("write: pieces, kit.json, model.stl");
    let written = folder::write_kit_files(staging.path(), &kit, &model.mesh, Some(&source))
        .map_err(kit_folder)
        .and_then(|()| {
            stages.label("write: kit.3mf, assembly.3mf, kit.scad, pictures");
            blocks::export::write_exports(staging.path(), &kit, &model.mesh)
                .map_err(|e| CliError::Output(format!("kit exports: {e}")))
        })
        .and_then(|()| match &plates {
            Ok(plan) => {
                stages.label("write: plates");
                let dir = staging.path().join("plates");
                std::fs::create_dir_all(&dir)
                    .map_err(|e| CliError::Output(format!("{}: {e}", dir.display())))?;
                super::plate::write(&dir, plan, &printer.name, printer.filament_diameter)
            }
            Err(_) => Ok(()),
        })
        .and_then(|()| {
            figures.push(stage_figures(
                "write",
                stages.end("write", &target.display().to_string()),
            ));
            // The booklet, for a kit that passed (one that failed would show how
            // to build what cannot be built).
            if !report.passed() {
                return Ok(());
            }
            stages.begin("booklet");
            let detail = match crate::instructions::pdf::find_font() {
                // No font on this machine: the kit is whole without its booklet.
                Err(e) => {
                    eprintln!("note: no instructions.pdf: {}", super::error_chain(&e));
                    "none".to_owned()
                }
                Ok(font) => {
                    let booklet = super::instructions::write_booklet(
                        &kit,
                        &model.mesh,
                        &report,
                        plates.as_ref().ok(),
                        &printer.name,
                        &super::instructions::title_of(Some(&source), &args.output),
                        staging.path(),
                        &staging.path().join("instructions.pdf"),
                        crate::instructions::Paper::A4,
                        &font,
                        true,
                        &mut |what, done, of| stages.step(what, done, of),
                    )?;
                    format!(
                        "instructions.pdf: {} pages, {} steps",
                        booklet.pages,
                        booklet.cameras.len()
                    )
                }
            };
            figures.push(stage_figures("booklet", stages.end("booklet", &detail)));
            Ok(())
        })
        .and_then(|()| {
            let document = Report {
                format: "tilekit-report",
                version: 1,
                model: source.clone(),
                radius,
                radius_choice: radius_choice.as_ref(),
                printer: &printer.name,
                passed: report.passed(),
                grammar: GrammarFigures {
                    initial: &grammar.initial.summary,
                    best: &grammar.best.summary,
                    cut_from: &kit_grammar.summary,
                    search: &grammar.search,
                },
                kit: kit_figures(&kit),
                cut_pairs_left_out: &left_out,
                checks: &report,
                builder: builder.as_ref(),
                model_too_fine: scale_hint.as_ref(),
                stages: &figures,
            };
            let path = staging.path().join("report.json");
            let text = serde_json::to_string_pretty(&document).expect("a report serializes");
            crate::files::write_atomically(&path, text.as_bytes())
                .map_err(|source| kit_folder(folder::KitFolderError::Io { path, source }))
        })
        .and_then(|()| staging.publish(args.force).map_err(CliError::from));
    // On an error the staging folder is removed as it is dropped.
    written?;

    print_summary(&kit, &report, &left_out);
    if let Some(builder) = &builder {
        print_builder(builder);
    }
    if report.passed() {
        println!(
            "kit written to {}: every check passed",
            args.output.display()
        );
        Ok(ExitCode::SUCCESS)
    } else {
        eprintln!(
            "failed kit written to {} (--keep-failed): {} check(s) failed:",
            target.display(),
            report.failures.len()
        );
        for f in &report.failures {
            eprintln!("  {f}");
        }
        print_scale_hint(scale_hint.as_ref());
        Ok(ExitCode::from(1))
    }
}

/// One radius's kit, cut and checked (stages 2–6), before its plates and files.
struct Trial {
    radius: f64,
    grammar: crate::grammar::Grammar,
    checked: pipeline::CheckedKit,
    left_out: Vec<LeftOutPair>,
    /// Stages 2–6's figures for the report.
    figures: Vec<StageFigures>,
}

/// Stages 2–6 at neighbourhood radius `radius` (mm): analysis, simplify, blocks and
/// check, with the decomposition reworked until the kit can be built.
fn cut_at(
    args: &KitArgs,
    model: &mesh::Model,
    printer: &profile::Profile,
    check_config: &CheckConfig,
    radius: f64,
    stages: &mut Stages,
) -> Result<Trial, CliError> {
    let mut figures: Vec<StageFigures> = Vec::new();
    let mut record =
        |stage: &'static str, seconds: f64| figures.push(stage_figures(stage, seconds));
    stages.begin("analysis");
    let analysis = {
        let mut progress = |what: &str, done: usize, of: usize| stages.step(what, done, of);
        pipeline::analyze_with_progress(model, radius, &mut progress)
    }
    .map_err(CliError::Pipeline)?;
    let mut graph = analysis.tiling.graph.clone();
    if let Some(m) = graph.model.as_mut() {
        m.file = Some(args.model.display().to_string());
    }
    record(
        "features, symmetry, tiles",
        stages.end(
            "analysis",
            &format!(
                "r = {radius:.2} mm, {} tiles, {} rigid types",
                graph.nodes.len(),
                graph.count_types(crate::tiles::TileKind::Rigid)
            ),
        ),
    );

    stages.begin("simplify");
    let config = GrammarConfig {
        cost: CostConfig {
            alpha_r: args.alpha_r,
            alpha_sa: args.alpha_sa,
            n_target: args.n_target.unwrap_or(CostConfig::default().n_target),
            overlap: true,
            cuts: true,
            alpha_p: args.alpha_p,
            min_material: printer.print_rule().min_volume,
        },
        operations: Operations {
            replace: true,
            merge_same_type: args.unsafe_operations,
            collapse_cycles: args.unsafe_operations,
            collapse_lines: args.unsafe_operations,
            collapse_spans: args.collapse_spans,
        },
        search: args.search,
        seed: args.seed,
        keep: 5,
        series: None,
        time_limit: super::search_progress::time_limit(args.time_limit),
        max_evaluations: None,
        // The slab between a counted pair's planes is printed: a period shorter
        // than the rule's smallest extent plus the clearance on both cut faces
        // could only give a crumb (the castle fortress's 3.18 mm crenel period).
        min_period: printer
            .print_rule()
            .least_slab(args.clearance.unwrap_or(printer.clearance)),
    };
    // The tiles' material estimates, made once for the search and the growth
    // rounds (C_P).
    let material = (config.cost.alpha_p > 0.0).then(|| {
        stages.step("tile material estimates", 0, 1);
        let made = pipeline::tile_material(model, &graph);
        stages.step("tile material estimates", 1, 1);
        made
    });
    let (cuts, grammar) = {
        let quiet = args.quiet;
        let prefix = format!("[{}/{}] ", stages.current, stages.total);
        let mut progress = |what: &str, done: usize, of: usize| stages.step(what, done, of);
        pipeline::simplify_with_progress(
            model,
            &analysis.features,
            &graph,
            config,
            material.as_deref(),
            &mut progress,
            &|p| {
                if !quiet {
                    super::search_progress::draw(p, &prefix)
                }
            },
        )
    }
    .map_err(CliError::Grammar)?;
    let best = &grammar.best.summary;
    record(
        "cuts, simplify",
        stages.end(
            "simplify",
            &format!(
                "{} rigid pieces of {} types, cost {:.3}, {} cut pairs{}",
                best.rigid_pieces,
                best.rigid_types,
                best.cost.total,
                best.n_cuts,
                if grammar.search.timed_out {
                    format!(
                        " (search stopped at its {:.0} s limit: best so far)",
                        grammar.search.time_limit.unwrap_or(0.0)
                    )
                } else {
                    String::new()
                }
            ),
        ),
    );

    let block_config = BlockConfig {
        mode: args.pieces,
        thickness: args.thickness,
        clearance: args.clearance.unwrap_or(printer.clearance),
        resolution: blocks::shape::Resolution {
            segments: args.segments.max(8),
        },
        print_rule: Some(printer.print_rule()),
        absorb: Vec::new(),
        nubs: Vec::new(),
        skip_pairs: Vec::new(),
        print_splits: Vec::new(),
        max_pairs: args.n_target,
        period_slabs: !args.no_period_slabs,
        pairs_by_parts: !args.every_pair,
        nubs_by_parts: !args.keep_nubs,
    };
    let input = KitInput {
        mesh: &model.mesh,
        features: &analysis.features,
        graph: &graph,
        cuts: &cuts,
        simplified: &grammar.best,
    };
    // Cut and check, and again while the decomposition can be changed to free stuck
    // pieces or printable slabs (pipeline::cut_and_check).
    let checked = {
        let mut rounds = StageRounds {
            stages,
            record: &mut record,
            quiet: args.quiet,
            started: false,
        };
        // The growth rounds evaluate grammars as the search did: the same graph,
        // cuts, configuration and surface matcher.
        let matcher = pipeline::surface_matcher(model, &analysis.features, &graph);
        let grower = pipeline::simplifier_for(
            &graph,
            &cuts,
            &matcher,
            grammar.config.clone(),
            material.as_deref(),
        )
        .map_err(CliError::Grammar)?;

        pipeline::cut_and_check(
            &input,
            &block_config,
            check_config,
            Some(&grower),
            &mut rounds,
        )
        .map_err(|e| CliError::Output(format!("cutting blocks: {e}")))?
    };
    Ok(Trial {
        radius,
        left_out: left_out_pairs(&checked.recuts),
        checked,
        grammar,
        figures,
    })
}

/// `report.json`'s `radius_choice`: what `--radius-rel auto` tried and kept.
#[derive(Debug, Serialize)]
struct RadiusChoice {
    /// The fraction of the model's size kept.
    chosen: f64,
    /// Why, in words.
    why: String,
    /// Every candidate, in the order tried.
    tried: Vec<RadiusTried>,
    /// All the candidates' stages 2–6 together, s.
    seconds: f64,
}

#[derive(Debug, Serialize)]
struct RadiusTried {
    radius_rel: f64,
    /// r in mm.
    radius: f64,
    /// What its kit came to (none when it could not be cut: `error`).
    passed: Option<bool>,
    failures: Option<usize>,
    printed_parts: Option<usize>,
    types: Option<usize>,
    cut_pairs: Option<usize>,
    error: Option<String>,
    seconds: f64,
}

impl RadiusTried {
    /// How a candidate ranks, lower first: a kit that passes before one that fails;
    /// among those that pass, the most cut pairs (the variations the kit can build),
    /// then the fewest printed parts, then the fewest types; among those that fail,
    /// the fewest failures. Ties go to the fraction nearest the default.
    fn rank(&self) -> Option<(bool, usize, usize, usize, f64)> {
        let default = crate::config::ToleranceConfig::default().radius_rel;
        let near = (self.radius_rel - default).abs();
        match (
            self.passed?,
            self.cut_pairs?,
            self.printed_parts?,
            self.types?,
        ) {
            (true, pairs, parts, types) => Some((false, usize::MAX - pairs, parts, types, near)),
            (false, ..) => Some((true, self.failures?, 0, 0, near)),
        }
    }
}

/// `--radius-rel auto`: stages 2–6 at every candidate fraction, and the best kit
/// by [`RadiusTried::rank`]. Only the best so far is held; a candidate that cannot
/// be cut (an r too small for the model's size) is reported and passed over.
fn choose_radius(
    args: &KitArgs,
    model: &mesh::Model,
    printer: &profile::Profile,
    check_config: &CheckConfig,
    stages: &mut Stages,
) -> Result<(Trial, RadiusChoice), CliError> {
    if args.radius_candidates.is_empty() {
        return Err(CliError::Input(
            "--radius-rel auto needs at least one fraction in --radius-candidates".to_owned(),
        ));
    }
    let started = Instant::now();
    let after_load = stages.current;
    let mut tried: Vec<RadiusTried> = Vec::new();
    let mut best: Option<(usize, Trial)> = None;
    let mut first_error: Option<CliError> = None;
    let count = args.radius_candidates.len();
    for (k, &rel) in args.radius_candidates.iter().enumerate() {
        let radius = rel * model.tolerances.diagonal;
        stages.current = after_load;
        if !args.quiet {
            eprintln!(
                "radius {}/{count}: r = {rel} of the model's size = {radius:.2} mm",
                k + 1
            );
        }
        let begun = Instant::now();
        let mut row = RadiusTried {
            radius_rel: rel,
            radius,
            passed: None,
            failures: None,
            printed_parts: None,
            types: None,
            cut_pairs: None,
            error: None,
            seconds: 0.0,
        };
        match cut_at(args, model, printer, check_config, radius, stages) {
            Ok(trial) => {
                let report = &trial.checked.report;
                row.passed = Some(report.passed());
                row.failures = Some(report.failures.len());
                row.printed_parts = Some(report.assembly_parts.len());
                row.types = Some(trial.checked.kit.types.len());
                row.cut_pairs = Some(trial.checked.kit.pairs.len());
                row.seconds = begun.elapsed().as_secs_f64();
                if !args.quiet {
                    eprintln!(
                        "      r = {rel}: {}, {} printed parts of {} types, {} cut pairs",
                        if report.passed() {
                            "passed".to_owned()
                        } else {
                            format!("{} check(s) failed", report.failures.len())
                        },
                        report.assembly_parts.len(),
                        trial.checked.kit.types.len(),
                        trial.checked.kit.pairs.len()
                    );
                }
                let better = match &best {
                    None => true,
                    Some((at, _)) => row.rank() < tried[*at].rank(),
                };
                tried.push(row);
                if better {
                    best = Some((tried.len() - 1, trial));
                }
            }
            Err(e) => {
                row.error = Some(super::error_chain(&e));
                row.seconds = begun.elapsed().as_secs_f64();
                if !args.quiet {
                    eprintln!("      r = {rel}: no kit: {}", super::error_chain(&e));
                }
                first_error.get_or_insert(e);
                tried.push(row);
            }
        }
    }
    let Some((at, trial)) = best else {
        return Err(first_error.expect("a candidate that failed"));
    };
    let kept = &tried[at];
    let why = if kept.passed == Some(true) {
        format!(
            "of the {} candidates whose kit passed every check, it keeps the most cut pairs ({}), then the fewest printed parts ({}), then the fewest types ({})",
            tried.iter().filter(|t| t.passed == Some(true)).count(),
            kept.cut_pairs.unwrap_or(0),
            kept.printed_parts.unwrap_or(0),
            kept.types.unwrap_or(0)
        )
    } else {
        format!(
            "no candidate's kit passed every check; its kit failed the fewest ({})",
            kept.failures.unwrap_or(0)
        )
    };
    if !args.quiet {
        eprintln!("radius: r = {} kept: {why}", kept.radius_rel);
    }
    let choice = RadiusChoice {
        chosen: kept.radius_rel,
        why,
        seconds: started.elapsed().as_secs_f64(),
        tried,
    };
    Ok((trial, choice))
}

/// After a failed kit: the model itself is too fine for the printer at this size.
fn print_scale_hint(hint: Option<&crate::check::ScaleHint>) {
    let Some(hint) = hint else { return };
    let what: Vec<String> = hint.violations.iter().map(|v| v.to_string()).collect();
    eprintln!(
        "the model itself breaks the printability rule at this size, so no kit of it can keep it: {}",
        what.join("; ")
    );
    match hint.scale {
        Some(s) => {
            eprintln!("  scaled by {s} (--scale {s}) the model keeps the rule, and a kit of it can")
        }
        None => eprintln!(
            "  it does not even scaled by {} (the largest factor tried)",
            crate::check::printability::SCALES
                .last()
                .expect("factors to try")
        ),
    }
}

fn print_summary(kit: &Kit, report: &KitReport, left_out: &[LeftOutPair]) {
    println!(
        "{:<6} {:<6} {:>5} {:>9} {:>22} {:>9} {:>7}  checks",
        "type", "kind", "count", "volume", "size (mm)", "narrowest", "wall"
    );
    for (t, r) in kit.types.iter().zip(&report.types) {
        let verdict = if !r.failures.is_empty() {
            format!("FAIL: {}", r.failures.join("; "))
        } else if !r.warnings.is_empty() {
            format!("ok ({})", r.warnings.join("; "))
        } else {
            "ok".to_owned()
        };
        // What a builder holds: how narrow the part gets and its thinnest wall.
        let wall = r
            .walls
            .as_ref()
            .and_then(|w| w.min_found)
            .map_or("-".to_owned(), |w| format!("{w:.2}"));
        println!(
            "{:<6} {:<6} {:>5} {:>9.1} {:>6.1} × {:>5.1} × {:>5.1} {:>9.2} {:>7}  {verdict}",
            t.name,
            format!("{:?}", t.kind).to_lowercase(),
            t.instances.len(),
            t.volume,
            t.size.x,
            t.size.y,
            t.size.z,
            r.narrowest,
            wall
        );
    }
    // The extremes a builder meets first: the smallest and the largest part.
    let by_volume = |a: &&blocks::BlockType, b: &&blocks::BlockType| a.volume.total_cmp(&b.volume);
    if let (Some(small), Some(large)) = (
        kit.types.iter().min_by(by_volume),
        kit.types.iter().max_by(by_volume),
    ) {
        println!(
            "parts: {} printed; smallest {} ({:.1} mm³, {:.1} × {:.1} × {:.1} mm), largest {} ({:.1} cm³, {:.1} × {:.1} × {:.1} mm)",
            report.assembly_parts.len(),
            small.name,
            small.volume,
            small.size.x,
            small.size.y,
            small.size.z,
            large.name,
            large.volume / 1000.0,
            large.size.x,
            large.size.y,
            large.size.z
        );
    }
    let f = kit_figures(kit);
    println!(
        "pieces: {} rigid of {} types, {} slippable of {} types; {} cut pairs ({} slippable variants)",
        f.rigid_pieces,
        f.rigid_types,
        f.slippable_pieces,
        f.slippable_types,
        f.cut_pairs,
        f.slippable_variants
    );
    for p in left_out {
        match (p.with, p.without) {
            (Some(with), Some(without)) => println!(
                "cut pair {} not cut along: the kit without it has {} printed parts of {} types, against {} of {} (--every-pair cuts along it)",
                p.pair, without.0, without.1, with.0, with.1
            ),
            _ => println!(
                "cut pair {} not cut along: its planes left slippable parts that cannot be printed ({})",
                p.pair,
                p.parts.join(", ")
            ),
        }
    }
    let plain: Vec<String> = kit
        .planes
        .iter()
        .filter(|p| p.pair.is_none())
        .map(|p| {
            format!(
                "{:.1} mm along {}",
                p.offset,
                pipeline::direction_text(p.normal)
            )
        })
        .collect();
    if !plain.is_empty() {
        println!(
            "also split along {} plane(s) of no cut pair, so that every part fits the printer: {}",
            plain.len(),
            plain.join("; ")
        );
    }
    // The crumbs left in the slabs: the first few with their reasons, then a count
    // (a corpus model has hundreds; kit.json lists them all).
    const ABSORBED_SHOWN: usize = 6;
    for a in kit.absorbed.iter().take(ABSORBED_SHOWN) {
        let mut why: Vec<String> = a.violations.iter().map(|v| v.to_string()).collect();
        if a.stuck {
            why.push("cannot be put in by a straight motion".to_owned());
        }
        if a.nub {
            why.push(
                "is a nub: the kit without its pieces passed with fewer parts (--keep-nubs cuts them out)"
                    .to_owned(),
            );
        }
        println!(
            "kept in the slippable pieces: grammar type {} ({} pieces), alone it {}",
            a.name,
            a.pieces,
            why.join("; ")
        );
    }
    if kit.absorbed.len() > ABSORBED_SHOWN {
        let more = &kit.absorbed[ABSORBED_SHOWN..];
        println!(
            "kept in the slippable pieces: {} more grammar types ({} pieces; kit.json lists them under \"absorbed\")",
            more.len(),
            more.iter().map(|a| a.pieces).sum::<usize>()
        );
    }
    let p = &report.partition;
    println!(
        "partition: pieces {:+.3} % of the covered volume ({:.0} % of the model), overlaps {:.4} %, clearance loss {:.1} mm³ — {}",
        p.identity_error * 100.0,
        p.coverage * 100.0,
        p.overlap_fraction * 100.0,
        p.clearance_loss,
        if p.holds { "holds" } else { "FAILS" }
    );
    let congruent = kit
        .instances
        .iter()
        .filter(|i| i.congruence.holds())
        .count();
    println!(
        "congruence: {congruent} of {} instances are their type",
        kit.instances.len()
    );
    match &report.assembly {
        Some(a) => {
            let mut stuck: Vec<usize> = a
                .stuck
                .iter()
                .map(|&p| report.assembly_parts[p].instance)
                .collect();
            stuck.dedup();
            println!(
                "assembly: {} of {} pieces ({} printed parts) go in by a straight motion",
                kit.instances.len() - stuck.len(),
                kit.instances.len(),
                report.assembly_parts.len()
            )
        }
        None => println!("assembly: not computed"),
    }
}

fn kit_folder(e: folder::KitFolderError) -> CliError {
    CliError::Output(format!("kit folder: {e}"))
}
