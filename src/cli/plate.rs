//! `tilekit plate`: every piece a kit needs, oriented and packed onto the printer's
//! build plates (`src/plate`), written as one 3MF per plate with the counts.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Args;
use serde::Serialize;

use super::CliError;
use crate::blocks::folder;
use crate::plate::{self, PieceType, PlatePlan, TypeSummary};
use crate::printer::profile;

/// Millimetres between pieces on a plate unless told otherwise.
pub const DEFAULT_SPACING: f64 = 5.0;

#[derive(Debug, Args)]
pub struct PlateArgs {
    /// A kit folder written by `tilekit kit` (every type, as many copies as it has
    /// instances), or piece files (STL, OBJ, 3MF; one copy each).
    #[arg(required = true, value_name = "KIT_DIR|PIECE")]
    pub inputs: Vec<PathBuf>,
    /// Printer profile: a name in printer-profiles/ or a .toml path (its build
    /// volume is the plate).
    #[arg(long, default_value = "marlin-generic", value_name = "PROFILE")]
    pub printer: String,
    /// Output folder: plate-1.3mf, plate-1.png, plate-2.3mf, …, counts.txt and
    /// report.json.
    #[arg(short, long, value_name = "DIR")]
    pub output: PathBuf,
    /// Millimetres kept between pieces on a plate.
    #[arg(long, default_value_t = DEFAULT_SPACING, value_name = "MM")]
    pub spacing: f64,
    /// Extra copies of every type (for pieces that break or get lost).
    #[arg(long, default_value_t = 0, value_name = "N")]
    pub spares: usize,
    /// Replace an existing, non-empty output folder.
    #[arg(long)]
    pub force: bool,
}

#[derive(Serialize)]
struct PlateReport<'a> {
    format: &'static str,
    version: u32,
    printer: &'a str,
    plate_size_mm: [f64; 2],
    spacing_mm: f64,
    plates: usize,
    lower_bound: usize,
    utilization: f64,
    types: Vec<TypeSummary>,
    /// Per plate: the type of each piece on it.
    contents: Vec<Vec<&'a str>>,
    /// Filament for every piece, from the pieces' volumes (solid).
    filament_mm3: f64,
    filament_m: f64,
}

/// The most spare pieces per type (a kit's types have tens of pieces, not millions).
const MAX_SPARES: usize = 1000;

pub fn run(args: PlateArgs) -> Result<ExitCode, CliError> {
    if args.spares > MAX_SPARES {
        return Err(CliError::Input(format!(
            "--spares {} is more than {MAX_SPARES} spare pieces per type",
            args.spares
        )));
    }
    if !(args.spacing.is_finite() && args.spacing >= 0.0 && args.spacing <= 100.0) {
        return Err(CliError::Input(format!(
            "--spacing must be a distance from 0 to 100 mm, not {}",
            args.spacing
        )));
    }
    let printer = profile::load(&args.printer, &profile::default_dir())
        .map_err(|e| CliError::Printer(e.into()))?;
    let inputs: Vec<&std::path::Path> = args.inputs.iter().map(|p| p.as_path()).collect();
    crate::output::check_folder(&args.output, args.force, &inputs)?;
    let types = pieces(&args)?;
    let plan = plate::plan(&types, printer.build_volume, args.spacing)
        .map_err(|e| CliError::Input(e.to_string()))?;

    let staging = crate::output::staging::Staging::new(&args.output)?;
    write(
        staging.path(),
        &plan,
        &printer.name,
        printer.filament_diameter,
    )?;
    staging.publish(args.force)?;
    print_summary(&plan, &printer.name);
    println!("wrote {}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

/// The piece types to print, from a kit folder or from piece files.
fn pieces(args: &PlateArgs) -> Result<Vec<PieceType>, CliError> {
    if let [dir] = args.inputs.as_slice()
        && dir.is_dir()
    {
        let not_a_kit = |e| CliError::Input(format!("{}: not a kit folder: {e}", dir.display()));
        if !folder::check_report(dir).map_err(not_a_kit)? {
            eprintln!(
                "note: {} is a kit that failed its checks (see its report.json)",
                dir.display()
            );
        }
        let (kit, _, _) = folder::read_kit(dir).map_err(not_a_kit)?;
        let mut pieces = plate::kit_pieces(&kit);
        for p in &mut pieces {
            p.count += args.spares;
        }
        return Ok(pieces);
    }
    let mut out: Vec<PieceType> = Vec::new();
    for path in &args.inputs {
        if path.is_dir() {
            return Err(CliError::Input(format!(
                "{}: a kit folder is given alone, not among piece files",
                path.display()
            )));
        }
        let mesh = crate::mesh::io::read_file(path)
            .map_err(|e| CliError::Input(format!("{}: {e}", path.display())))?;
        let stem = path
            .file_stem()
            .map_or("piece".to_owned(), |s| s.to_string_lossy().into_owned());
        // Two files of one name get told apart by their order.
        let name = if out.iter().any(|t| t.name == stem) {
            format!("{stem}-{}", out.len() + 1)
        } else {
            stem
        };
        out.push(PieceType {
            name,
            mesh,
            count: 1 + args.spares,
        });
    }
    Ok(out)
}

/// Write the plate files of `plan` into `dir` (which exists).
pub(super) fn write(
    dir: &Path,
    plan: &PlatePlan,
    printer: &str,
    filament_d: f64,
) -> Result<(), CliError> {
    for k in 0..plan.packing.plates {
        let path = dir.join(format!("plate-{}.3mf", k + 1));
        let bytes = plan.plate_3mf(k).map_err(|source| CliError::Write {
            path: path.clone(),
            source,
        })?;
        crate::files::write_atomically(&path, &bytes)
            .map_err(|e| CliError::Output(format!("{}: {e}", path.display())))?;
        let path = dir.join(format!("plate-{}.png", k + 1));
        plate::plate_picture(plan, k, 900)
            .and_then(|image| image.save_png(&path))
            .map_err(CliError::Render)?;
    }
    let types = plan.summaries();
    let volume: f64 = types.iter().map(|t| t.volume_mm3 * t.count as f64).sum();
    let filament_area = std::f64::consts::PI * 0.25 * filament_d * filament_d;
    let contents: Vec<Vec<&str>> = (0..plan.packing.plates)
        .map(|k| {
            plan.on_plate(k)
                .iter()
                .map(|p| plan.types[plan.item_types[p.item]].name.as_str())
                .collect()
        })
        .collect();
    let report = PlateReport {
        format: "tilekit-plates",
        version: 1,
        printer,
        plate_size_mm: [plan.plate_size.x, plan.plate_size.y],
        spacing_mm: plan.spacing,
        plates: plan.packing.plates,
        lower_bound: plan.packing.lower_bound,
        utilization: plan.packing.utilization,
        filament_mm3: volume,
        filament_m: volume / filament_area / 1000.0,
        types,
        contents,
    };
    let text = serde_json::to_string_pretty(&report).expect("a report serializes");
    let path = dir.join("report.json");
    crate::files::write_atomically(&path, text.as_bytes())
        .map_err(|e| CliError::Output(format!("{}: {e}", path.display())))?;
    let path = dir.join("counts.txt");
    crate::files::write_atomically(&path, counts_text(plan).as_bytes())
        .map_err(|e| CliError::Output(format!("{}: {e}", path.display())))?;
    Ok(())
}

/// What to print, type by type, and on how many plates.
fn counts_text(plan: &PlatePlan) -> String {
    let mut s = String::new();
    for t in &plan.types {
        s += &format!(
            "{:<8} ×{:<4} height {:6.1} mm  overhang {:8.1} mm²\n",
            t.name, t.count, t.orientation.height, t.orientation.overhang_area
        );
    }
    s += &format!(
        "{} pieces on {} plate(s) (lower bound {}), footprints cover {:.0} % of the plates\n",
        plan.item_types.len(),
        plan.packing.plates,
        plan.packing.lower_bound,
        plan.packing.utilization * 100.0
    );
    s
}

fn print_summary(plan: &PlatePlan, printer: &str) {
    println!(
        "{} × {} mm plates ({printer}), {} mm apart:",
        plan.plate_size.x, plan.plate_size.y, plan.spacing
    );
    print!("{}", counts_text(plan));
}
