//! `tilekit instructions KIT_DIR -o FILE.pdf`: the assembly booklet of a kit
//! folder (`src/instructions`): cover, print sheets, parts list and numbered steps.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;

use super::CliError;
use super::progress::Counter;
use crate::blocks::folder;
use crate::check::KitReport;
use crate::instructions::{self, BookInput, BookletFigures, Paper};
use crate::printer::profile;

#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  tilekit kit fixtures/castle.stl -o castle-kit\n  \
    tilekit instructions castle-kit -o castle.pdf --paper letter --force\n\n\
    `tilekit kit` writes KIT_DIR/instructions.pdf itself (A4); this command draws it \
    again, on other paper or for another printer's plates. The text is in DejaVu Sans \
    (Debian's fonts-dejavu-core), or the TrueType font $TILEKIT_FONT names."
)]
pub struct InstructionsArgs {
    /// A kit folder written by `tilekit kit` (kit.json, report.json, pieces/), whose
    /// checks passed.
    pub kit: PathBuf,
    /// The PDF to write [default: KIT_DIR/instructions.pdf].
    #[arg(short, long, value_name = "FILE.pdf")]
    pub output: Option<PathBuf>,
    /// Paper size.
    #[arg(long, value_enum, default_value_t = Paper::A4)]
    pub paper: Paper,
    /// Printer profile whose build plates the print sheets show (as `tilekit plate`).
    #[arg(long, value_name = "PROFILE", default_value = "marlin-generic")]
    pub printer: String,
    /// The booklet of one variant the kit builds instead of the kit's own (a name
    /// `tilekit variants` lists, such as `pair0-longer-1`; one or two periods
    /// longer, one shorter, swaps): its own parts list, plates and steps, in an
    /// assembly order computed for it.
    #[arg(long, value_name = "NAME")]
    pub variant: Option<String>,
    /// Replace an existing file.
    #[arg(long)]
    pub force: bool,
    /// No progress lines.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(args: InstructionsArgs) -> Result<ExitCode, CliError> {
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| args.kit.join("instructions.pdf"));
    if output.extension().and_then(|e| e.to_str()) != Some("pdf") {
        return Err(CliError::Input(format!(
            "{}: the booklet is a PDF; name the file FILE.pdf",
            output.display()
        )));
    }
    if output.exists() && !args.force {
        return Err(CliError::Input(format!(
            "{} exists (--force replaces it)",
            output.display()
        )));
    }
    let not_a_kit = |e: folder::KitFolderError| {
        CliError::Input(format!("{}: not a kit folder: {e}", args.kit.display()))
    };
    if !folder::check_report(&args.kit).map_err(not_a_kit)? {
        return Err(CliError::Input(format!(
            "{} failed its checks (see its report.json): a booklet would show how to build what cannot be built",
            args.kit.display()
        )));
    }
    let (kit, model, source) = folder::read_kit(&args.kit).map_err(not_a_kit)?;
    let report = read_checks(&args.kit)?;
    let printer = profile::load(&args.printer, &profile::default_dir())
        .map_err(|e| CliError::Printer(e.into()))?;
    let font = instructions::pdf::find_font()
        .map_err(|e| CliError::Output(format!("instructions: {}", super::error_chain(&e))))?;
    let mut title = title_of(source.as_deref(), &args.kit);
    let mut counter = Counter::new(args.quiet, "");
    let (kit, report, with_variants) = match &args.variant {
        None => (kit, report, true),
        Some(name) => {
            let (variant_kit, variant_report) =
                variant_booklet_kit(&kit, &model, report, name, &mut counter)?;
            title = format!("{title}: {name}");
            (variant_kit, variant_report, false)
        }
    };
    // The plates as `tilekit kit` lays them out for this printer.
    let plates = crate::plate::plan(
        &crate::plate::kit_pieces(&kit),
        printer.build_volume,
        super::plate::DEFAULT_SPACING,
    )
    .ok();
    let figures = write_booklet(
        &kit,
        &model,
        &report,
        plates.as_ref(),
        &printer.name,
        &title,
        &args.kit,
        &output,
        args.paper,
        &font,
        with_variants,
        &mut |what, done, of| counter.step(what, done, of),
    )?;
    counter.clear();
    print_figures(&output, &figures);
    Ok(ExitCode::SUCCESS)
}

/// The kit a variant is, and its check report with an assembly order computed for
/// it (`blocks::variants::as_kit`, `check::kit::kit_assembly`). A variant whose
/// checks fail, or whose parts cannot all go in, is refused.
fn variant_booklet_kit(
    kit: &crate::blocks::Kit,
    model: &crate::mesh::Mesh,
    mut report: KitReport,
    name: &str,
    counter: &mut Counter,
) -> Result<(crate::blocks::Kit, KitReport), CliError> {
    let found = crate::blocks::variants::variants(kit, model, 2, &mut |what| {
        counter.label(&format!("variants: {what}"))
    })
    .map_err(|e| CliError::Output(format!("variants: {e}")))?;
    let Some(variant) = found.variants.iter().find(|v| v.name == name) else {
        let names: Vec<&str> = found.variants.iter().map(|v| v.name.as_str()).collect();
        return Err(CliError::Input(format!(
            "the kit builds no variant {name:?}; it builds: {}",
            if names.is_empty() {
                "none".to_owned()
            } else {
                names.join(", ")
            }
        )));
    };
    if !variant.checks.passed() {
        return Err(CliError::Input(format!(
            "variant {name} failed its checks: {}",
            variant.checks.problems.join("; ")
        )));
    }
    let variant_kit = crate::blocks::variants::as_kit(kit, variant);
    let (parts, order) = crate::check::kit::kit_assembly(&variant_kit, &mut |what, done, of| {
        counter.step(what, done, of)
    });
    match &order {
        Some(o) if o.complete() => {}
        Some(o) => {
            return Err(CliError::Input(format!(
                "variant {name}: {} of its printed parts cannot be put in by a straight motion",
                o.stuck.len()
            )));
        }
        None => {
            return Err(CliError::Input(format!(
                "variant {name}: no assembly order could be computed"
            )));
        }
    }
    report.assembly_parts = parts;
    report.assembly = order;
    Ok((variant_kit, report))
}

/// The model's name for the cover: the source file's stem, else the folder's name.
pub fn title_of(source: Option<&str>, dir: &Path) -> String {
    source
        .map(Path::new)
        .and_then(|p| p.file_stem())
        .or_else(|| dir.file_name())
        .map_or_else(|| "kit".to_owned(), |s| s.to_string_lossy().into_owned())
}

/// The check report in a kit folder's report.json.
fn read_checks(dir: &Path) -> Result<KitReport, CliError> {
    let path = dir.join("report.json");
    let bad = |problem: String| CliError::Input(format!("{}: {problem}", path.display()));
    let text = std::fs::read_to_string(&path).map_err(|e| bad(e.to_string()))?;
    let value: serde_json::Value = serde_json::from_str(&text).map_err(|e| bad(e.to_string()))?;
    serde_json::from_value(value["checks"].clone())
        .map_err(|e| bad(format!("its \"checks\" are not a check report: {e}")))
}

/// Draw the booklet and write it to `output` at once (a temporary file renamed
/// into place), in `font`, with the kit's build plates (none: the kit has none).
/// `kit_dir`: where the sliced plates' G-code would be (`plates/plate-K.gcode`).
#[allow(clippy::too_many_arguments)]
pub fn write_booklet(
    kit: &crate::blocks::Kit,
    model: &crate::mesh::Mesh,
    report: &KitReport,
    plates: Option<&crate::plate::PlatePlan>,
    printer: &str,
    title: &str,
    kit_dir: &Path,
    output: &Path,
    paper: Paper,
    font: &Path,
    with_variants: bool,
    progress: crate::progress::Progress,
) -> Result<BookletFigures, CliError> {
    let gcode = (0..plates.map_or(0, |p| p.packing.plates))
        .map(|k| {
            let name = format!("plate-{}.gcode", k + 1);
            kit_dir
                .join("plates")
                .join(&name)
                .is_file()
                .then(|| format!("plates/{name}"))
        })
        .collect();
    // The variants the booklet shows: one period shorter and longer along each
    // cut pair, and the swaps (`tilekit variants --max-periods 1`).
    let variants = if with_variants {
        crate::blocks::variants::variants(kit, model, 1, &mut |what| {
            progress(&format!("variants: {what}"), 0, 1)
        })
        .map(|v| v.variants)
        .map_err(|e| CliError::Output(format!("instructions: variants: {e}")))?
    } else {
        Vec::new()
    };
    let input = BookInput {
        title,
        kit,
        report,
        plates,
        gcode,
        printer,
        clearance: kit.config.clearance,
        variants: &variants,
    };
    let booklet_error = |e: instructions::InstructionsError| {
        CliError::Output(format!("instructions: {}", super::error_chain(&e)))
    };
    let booklet = instructions::plan(&input).map_err(booklet_error)?;
    let (bytes, figures) =
        instructions::write_pdf(&input, &booklet, paper, font, progress).map_err(booklet_error)?;
    crate::files::write_atomically(output, &bytes)
        .map_err(|e| CliError::Output(format!("{}: {e}", output.display())))?;
    Ok(figures)
}

pub fn print_figures(output: &Path, figures: &BookletFigures) {
    println!(
        "wrote {}: {} pages, {} steps, pictures at {:.0} dpi or more{}",
        output.display(),
        figures.pages,
        figures.cameras.len(),
        figures.min_dpi,
        if figures.arrows > 0 {
            format!(", {} arrows for parts that go in sideways", figures.arrows)
        } else {
            String::new()
        }
    );
}
