//! Slicing (`src/slice`): the built-in slicer against PrusaSlicer on the same plates.
//! Every fixture's kit is built once through `pipeline::kit` (clearance from the
//! printer profile, as `tilekit kit --printer` does; not timed) and planned onto the
//! plates of the Prusa i3 MK3S through `plate::plan` (5 mm apart, `tilekit plate`'s
//! default). Each plate's 3MF (`PlatePlan::plate_3mf`) goes to a temporary folder, and
//! that one file is sliced by both: the built-in slicer (read back with
//! `mesh::io::read_file_objects`, `slice::slice_plate` with
//! `SliceSettings::for_profile`, the G-code written out; median of 3 runs, the
//! reading and writing included) and PrusaSlicer (`slice::prusa::slice` with the
//! config made from the same settings; 1 run, process start to G-code on disk).
//! Per plate: pieces, height, layers and filament volume (mm³) read back from each
//! slicer's G-code (`slice::stats::gcode_stats`), their ratios prusa / ours, and the
//! slicing seconds. Prints a markdown table.
//! `TILEKIT_BENCH_FIXTURES=fence,tower` picks fixtures. Without PrusaSlicer
//! (`prusa-slicer` on PATH or `$TILEKIT_PRUSA_SLICER`) its columns are left empty
//! and a note says so.
//! Run: `cargo bench --bench slice` (about 10 minutes on 2 cores, most of it
//! PrusaSlicer).

use std::path::{Path, PathBuf};
use std::time::Instant;

use glam::DVec3;
use tilekit::blocks::BlockConfig;
use tilekit::grammar::GrammarConfig;
use tilekit::mesh::Mesh;
use tilekit::plate::{self, PieceType};
use tilekit::printer::gcode::parse_job;
use tilekit::printer::profile::{self, Profile};
use tilekit::slice::stats::{filament_volume, gcode_stats};
use tilekit::slice::{self, SliceSettings, prusa};
use tilekit::{mesh, pipeline};

const FIXTURES: [&str; 6] = ["fence", "tower", "bridge", "window-wall", "house", "castle"];
const PRINTER: &str = "prusa-i3-mk3s";
/// `tilekit plate --spacing` unless told otherwise.
const SPACING: f64 = 5.0;
/// Runs of the built-in slicer per plate (the median is reported).
const OURS_RUNS: usize = 3;

/// What one slicer made of a plate, read back from its G-code.
struct Outcome {
    layers: usize,
    filament_mm3: f64,
    seconds: f64,
}

struct Row {
    fixture: String,
    plate: usize,
    plates: usize,
    pieces: usize,
    height: f64,
    ours: Outcome,
    /// `None` without PrusaSlicer; `Err` when it failed on this plate.
    prusa: Option<Result<Outcome, String>>,
}

/// The pieces `tilekit kit --printer` would hand to the plate step for fixture
/// `name`: each type's printed solid with its instance count.
fn kit_types(name: &str, printer: &Profile) -> Vec<PieceType> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(format!("{name}.stl"));
    let model = mesh::load_model(&path, &Default::default())
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let blocks = BlockConfig {
        clearance: printer.clearance,
        ..BlockConfig::default()
    };
    let run = pipeline::kit(
        &model,
        model.tolerances.radius,
        GrammarConfig::default(),
        &blocks,
    )
    .unwrap_or_else(|e| panic!("{name}: kit: {e}"));
    run.kit
        .types
        .into_iter()
        .map(|t| PieceType {
            count: t.instances.len(),
            name: t.name,
            mesh: t.solid,
        })
        .collect()
}

/// Layers and filament volume of a G-code text.
fn read_back(label: &str, text: &str, printer: &Profile) -> (usize, f64) {
    let job = parse_job(label, text).unwrap_or_else(|e| panic!("{label}: G-code: {e}"));
    let stats = gcode_stats(&job);
    (
        stats.layers,
        filament_volume(stats.filament_mm, printer.filament_diameter),
    )
}

/// The built-in slicer on `input` as `tilekit slice` runs it: read the plate, bring
/// its bottom to z = 0, slice, write the G-code to `output`.
fn slice_ours(input: &Path, output: &Path, printer: &Profile, settings: &SliceSettings) -> String {
    let objects =
        mesh::io::read_file_objects(input).unwrap_or_else(|e| panic!("{}: {e}", input.display()));
    let bottom = objects
        .iter()
        .filter_map(Mesh::bounding_box)
        .map(|b| b.min.z)
        .fold(f64::INFINITY, f64::min);
    let lift = DVec3::new(0.0, 0.0, if bottom.is_finite() { -bottom } else { 0.0 });
    let objects: Vec<Mesh> = objects.iter().map(|o| o.translated(lift)).collect();
    let source = input
        .file_name()
        .map_or(String::new(), |n| n.to_string_lossy().into_owned());
    let sliced = slice::slice_plate(&objects, printer, settings, &source, &|_, _| {})
        .unwrap_or_else(|e| panic!("{}: built-in slicer: {e}", input.display()));
    std::fs::write(output, &sliced.gcode).unwrap_or_else(|e| panic!("{}: {e}", output.display()));
    sliced.gcode
}

fn measure_ours(
    input: &Path,
    output: &Path,
    printer: &Profile,
    settings: &SliceSettings,
) -> Outcome {
    let mut times = Vec::with_capacity(OURS_RUNS);
    let mut gcode = String::new();
    for _ in 0..OURS_RUNS {
        let started = Instant::now();
        gcode = slice_ours(input, output, printer, settings);
        times.push(started.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let (layers, filament_mm3) = read_back(&output.display().to_string(), &gcode, printer);
    Outcome {
        layers,
        filament_mm3,
        seconds: times[times.len() / 2],
    }
}

fn measure_prusa(
    exe: &Path,
    input: &Path,
    output: &Path,
    printer: &Profile,
    settings: &SliceSettings,
) -> Result<Outcome, String> {
    let seconds = prusa::slice(exe, input, printer, settings, output).map_err(|e| e.to_string())?;
    let text = std::fs::read_to_string(output).map_err(|e| format!("{}: {e}", output.display()))?;
    let (layers, filament_mm3) = read_back(&output.display().to_string(), &text, printer);
    Ok(Outcome {
        layers,
        filament_mm3,
        seconds,
    })
}

/// Plan `name`'s kit onto plates, write each plate's 3MF into `dir` and slice it
/// with both slicers.
fn measure_fixture(
    name: &str,
    printer: &Profile,
    settings: &SliceSettings,
    exe: Option<&PathBuf>,
    dir: &Path,
    rows: &mut Vec<Row>,
) {
    let started = Instant::now();
    let types = kit_types(name, printer);
    let plan = plate::plan(&types, printer.build_volume, SPACING)
        .unwrap_or_else(|e| panic!("{name}: plates: {e}"));
    eprintln!(
        "{name}: kit and {} plate(s) in {:.1} s",
        plan.packing.plates,
        started.elapsed().as_secs_f64()
    );
    for k in 0..plan.packing.plates {
        let stem = format!("{name}-plate-{}", k + 1);
        let input = dir.join(format!("{stem}.3mf"));
        let bytes = plan
            .plate_3mf(k)
            .unwrap_or_else(|e| panic!("{stem}: 3MF: {e}"));
        std::fs::write(&input, bytes).unwrap_or_else(|e| panic!("{}: {e}", input.display()));
        let placed = plan.on_plate(k);
        let height = placed
            .iter()
            .map(|p| plan.types[plan.item_types[p.item]].orientation.height)
            .fold(0.0, f64::max);
        let ours = measure_ours(
            &input,
            &dir.join(format!("{stem}.ours.gcode")),
            printer,
            settings,
        );
        eprintln!(
            "  {stem}: built-in {} layers, {:.0} mm³, {:.2} s",
            ours.layers, ours.filament_mm3, ours.seconds
        );
        let prusa = exe.map(|exe| {
            let outcome = measure_prusa(
                exe,
                &input,
                &dir.join(format!("{stem}.prusa.gcode")),
                printer,
                settings,
            );
            match &outcome {
                Ok(o) => eprintln!(
                    "  {stem}: PrusaSlicer {} layers, {:.0} mm³, {:.1} s",
                    o.layers, o.filament_mm3, o.seconds
                ),
                Err(e) => eprintln!("  {stem}: PrusaSlicer failed: {e}"),
            }
            outcome
        });
        rows.push(Row {
            fixture: name.to_owned(),
            plate: k + 1,
            plates: plan.packing.plates,
            pieces: placed.len(),
            height,
            ours,
            prusa,
        });
    }
}

fn print_table(rows: &[Row], prusa_version: Option<&str>) {
    println!(
        "| kit, plate | pieces | height (mm) | layers ours | layers prusa | filament ours (mm³) | filament prusa (mm³) | prusa / ours | ours (s) | prusa (s) | prusa / ours |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for r in rows {
        let (layers, filament, ratio, seconds, speed) = match &r.prusa {
            Some(Ok(p)) => (
                p.layers.to_string(),
                format!("{:.0}", p.filament_mm3),
                format!("{:.3}", p.filament_mm3 / r.ours.filament_mm3),
                format!("{:.1}", p.seconds),
                format!("{:.1}×", p.seconds / r.ours.seconds),
            ),
            Some(Err(_)) => {
                let failed = "failed".to_owned();
                let dash = "–".to_owned();
                (failed, dash.clone(), dash.clone(), dash.clone(), dash)
            }
            None => {
                let dash = "–".to_owned();
                (dash.clone(), dash.clone(), dash.clone(), dash.clone(), dash)
            }
        };
        println!(
            "| {} {}/{} | {} | {:.1} | {} | {} | {:.0} | {} | {} | {:.2} | {} | {} |",
            r.fixture,
            r.plate,
            r.plates,
            r.pieces,
            r.height,
            r.ours.layers,
            layers,
            r.ours.filament_mm3,
            filament,
            ratio,
            r.ours.seconds,
            seconds,
            speed
        );
    }
    println!();
    match prusa_version {
        Some(v) => println!("PrusaSlicer {v}; built-in: median of {OURS_RUNS} runs."),
        None => println!(
            "PrusaSlicer is not installed (no prusa-slicer on PATH, {} unset): its columns \
             are empty; built-in: median of {OURS_RUNS} runs.",
            prusa::ENV_VAR
        ),
    }
    for r in rows {
        if let Some(Err(e)) = &r.prusa {
            println!("PrusaSlicer failed on {} plate {}: {e}", r.fixture, r.plate);
        }
    }
}

fn main() {
    let printer = profile::load(PRINTER, &profile::default_dir()).expect("printer profile");
    let settings = SliceSettings::for_profile(&printer);
    let chosen: Vec<String> = match std::env::var("TILEKIT_BENCH_FIXTURES") {
        Ok(list) => list
            .split(',')
            .map(str::trim)
            .filter(|s| !s.is_empty())
            .map(str::to_owned)
            .collect(),
        Err(_) => FIXTURES.iter().map(|s| s.to_string()).collect(),
    };
    let exe = prusa::find();
    let version = exe
        .as_ref()
        .map(|exe| prusa::version(exe).unwrap_or_else(|e| panic!("{}: {e}", exe.display())));
    match (&exe, &version) {
        (Some(exe), Some(v)) => eprintln!("PrusaSlicer {v} at {}", exe.display()),
        _ => eprintln!("PrusaSlicer not found: only the built-in slicer runs"),
    }
    let dir = tempfile::tempdir().expect("temporary folder");
    let mut rows = Vec::new();
    for name in &chosen {
        measure_fixture(
            name,
            &printer,
            &settings,
            exe.as_ref(),
            dir.path(),
            &mut rows,
        );
    }
    print_table(&rows, version.as_deref());
}
