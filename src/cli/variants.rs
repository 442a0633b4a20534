//! `tilekit variants KIT_DIR`: the shape variations a kit folder can build (paper
//! Sec. 4.5 and 6): each chosen cut pair shortened by one period and lengthened by
//! 1 … `--max-periods`, and every swap of rigid types with congruent mating faces.
//! Writes `<name>.stl` (the geometric variant), `<name>.png` (the placed printed
//! pieces by type) and `variants.json` into a staging folder renamed into place.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;
use serde::Serialize;

use super::CliError;
use crate::blocks::variants::{self, Variant, VariantKind, Variants};
use crate::blocks::{Kit, folder};
use crate::mesh::{self, Mesh};
use crate::render::{self, Camera, Scene, SceneMesh, palette};

pub const FORMAT: &str = "tilekit-variants";
pub const VERSION: u32 = 1;

#[derive(Debug, Args)]
#[command(
    after_help = "Example:\n  tilekit kit fixtures/bridge.stl -o bridge-kit\n  \
    tilekit variants bridge-kit            # writes bridge-kit/variants/\n\n\
    Every variant is built from the kit's own types only; the extra column says how \
    many more pieces of each type a user must print beyond one kit."
)]
pub struct VariantsArgs {
    /// A kit folder written by `tilekit kit` (kit.json, model.stl, pieces/).
    pub kit: PathBuf,
    /// Folder to write the variants to [default: KIT_DIR/variants].
    #[arg(short, long, value_name = "DIR")]
    pub output: Option<PathBuf>,
    /// Lengthen each cut pair by 1 … N periods (it is always also shortened by one).
    #[arg(long, value_name = "N", default_value_t = 2)]
    pub max_periods: u32,
    /// Replace an existing, non-empty output folder.
    #[arg(long)]
    pub force: bool,
    /// Skip the pictures.
    #[arg(long)]
    pub no_png: bool,
}

#[derive(Serialize)]
struct VariantsFile<'a> {
    format: &'static str,
    version: u32,
    kit: String,
    max_periods: u32,
    #[serde(flatten)]
    variants: &'a Variants,
}

fn input(message: String) -> CliError {
    CliError::Input(message)
}

/// Read the kit folder, naming what is wrong with it.
fn read(dir: &Path) -> Result<(Kit, Mesh), CliError> {
    if !dir.exists() {
        return Err(input(format!("{}: no such folder", dir.display())));
    }
    if !dir.is_dir() {
        return Err(input(format!(
            "{} is not a folder (expected a kit folder written by `tilekit kit`)",
            dir.display()
        )));
    }
    if !dir.join("kit.json").is_file() {
        return Err(input(format!(
            "{} is not a kit folder: {} is missing (write one with `tilekit kit MODEL -o DIR`)",
            dir.display(),
            dir.join("kit.json").display()
        )));
    }
    folder::check_report(dir).map_err(|e| input(format!("kit folder: {e}")))?;
    let (mut kit, _, _) = folder::read_kit(dir).map_err(|e| input(format!("kit folder: {e}")))?;
    // STL gives triangle soup; Manifold wants shared vertices.
    let weld = |m: &Mesh| mesh::weld::weld(m, 1e-6).0;
    for t in &mut kit.types {
        t.solid = weld(&t.solid);
        t.exact = weld(&t.exact);
    }
    let path = dir.join("model.stl");
    let model = mesh::load_model(&path, &mesh::LoadOptions::default())
        .map_err(|source| CliError::Load { path, source })?;
    Ok((kit, model.mesh))
}

pub fn run(args: VariantsArgs) -> Result<ExitCode, CliError> {
    let started = Instant::now();
    let (kit, model) = read(&args.kit)?;
    let out = args
        .output
        .clone()
        .unwrap_or_else(|| args.kit.join("variants"));
    crate::output::check_folder(&out, args.force, &[&args.kit.join("kit.json")])?;

    let found = variants::variants(&kit, &model, args.max_periods, &mut |what| {
        eprintln!("  {what} …");
    })
    .map_err(|e| CliError::Output(format!("variants: {e}")))?;

    let staging = crate::output::staging::Staging::new(&out)?;
    write_all(staging.path(), &kit, &found, &args)?;
    staging.publish(args.force)?;
    print_table(&kit, &found);
    println!(
        "wrote {} ({} variants, {:.1} s)",
        out.display(),
        found.variants.len(),
        started.elapsed().as_secs_f64()
    );
    let failed = found.variants.iter().filter(|v| !v.checks.passed()).count();
    if failed > 0 {
        eprintln!("error: {failed} variant(s) failed their checks (see variants.json)");
        return Ok(ExitCode::from(1));
    }
    Ok(ExitCode::SUCCESS)
}

fn write_all(dir: &Path, kit: &Kit, found: &Variants, args: &VariantsArgs) -> Result<(), CliError> {
    for v in &found.variants {
        let path = dir.join(format!("{}.stl", v.name));
        mesh::io::write_file(&path, &v.solid).map_err(|source| CliError::Write { path, source })?;
        if !args.no_png {
            let image = picture(kit, v, 1000, 750).map_err(CliError::Render)?;
            image
                .save_png(dir.join(format!("{}.png", v.name)))
                .map_err(CliError::Render)?;
        }
    }
    let file = VariantsFile {
        format: FORMAT,
        version: VERSION,
        kit: args.kit.display().to_string(),
        max_periods: args.max_periods,
        variants: found,
    };
    let path = dir.join("variants.json");
    let text = serde_json::to_string_pretty(&file).expect("variants always serialize");
    crate::files::write_atomically(&path, text.as_bytes())
        .map_err(|e| CliError::Output(format!("{}: {e}", path.display())))
}

/// The placed printed pieces coloured by type, three-quarter view.
pub fn picture(
    kit: &Kit,
    v: &Variant,
    width: u32,
    height: u32,
) -> Result<render::Image, render::RenderError> {
    let mut scene = Scene::new();
    for p in &v.placements {
        let mesh = kit.types[p.block_type]
            .solid
            .transformed(p.pose.rotation, p.pose.translation);
        scene.add(SceneMesh::owned(mesh).colour(palette::type_colour(p.block_type)));
    }
    render::render(&scene, &Camera::three_quarter(), width, height)
}

fn print_table(kit: &Kit, found: &Variants) {
    println!(
        "{:<18} {:>7} {:>12} {:>12} {:>9}  {:<6} extra pieces",
        "variant", "pieces", "volume", "expected", "error %", "checks"
    );
    for v in &found.variants {
        let extra: Vec<String> = v
            .counts
            .iter()
            .filter(|c| c.extra != 0)
            .map(|c| format!("{}{:+}", c.name, c.extra))
            .collect();
        println!(
            "{:<18} {:>7} {:>12.1} {:>12.1} {:>+9.4}  {:<6} {}",
            v.name,
            v.placements.len(),
            v.volumes.solid,
            v.volumes.expected,
            v.volumes.error * 100.0,
            if v.checks.passed() { "ok" } else { "FAILED" },
            if extra.is_empty() {
                "none".to_owned()
            } else {
                extra.join(" ")
            }
        );
        if let VariantKind::Swap {
            same_shape: true, ..
        } = v.kind
        {
            println!("  the two types' exact solids are congruent: this swap changes no shape");
        }
        for p in &v.checks.problems {
            println!("  {p}");
        }
    }
    if kit.pairs.is_empty() {
        println!("the kit has no chosen cut pairs: no period variants");
    }
    let s = &found.swaps;
    if s.pairs.is_empty() {
        println!(
            "no two of the {} rigid types have congruent mating faces: no swaps ({} pairs compared)",
            s.rigid_types, s.pairs_tried
        );
    }
}
