//! `tilekit render MODEL -o PICTURE.png`: a picture of a model, plain or with its
//! planar regions coloured.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Args, ValueEnum};

use super::{CliError, LoadArgs};
use crate::features;
use crate::mesh;
use crate::render::{self, Camera, Scene, SceneMesh, palette};

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ViewName {
    /// From front-left, above (azimuth −35°, elevation 30°).
    ThreeQuarter,
    /// From the back-right, above (azimuth 145°, elevation 30°).
    Back,
    /// Looking along +y.
    Front,
    /// Looking down −z.
    Top,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Colouring {
    /// One neutral colour.
    Plain,
    /// Every planar region in its own colour (the feature stage's regions).
    Regions,
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    /// Model file (.stl, .obj or .3mf).
    pub model: PathBuf,
    /// Output picture (.png).
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub load: LoadArgs,
    /// Which way to look at the model.
    #[arg(long, value_enum, default_value = "three-quarter")]
    pub view: ViewName,
    /// Azimuth in degrees (overrides --view; 0 looks along +y, positive turns to +x).
    #[arg(long, requires = "elevation", allow_hyphen_values = true)]
    pub azimuth: Option<f64>,
    /// Elevation in degrees above the horizon (with --azimuth).
    #[arg(long, requires = "azimuth", allow_hyphen_values = true)]
    pub elevation: Option<f64>,
    /// How to colour the surface.
    #[arg(long, value_enum, default_value = "regions")]
    pub colour: Colouring,
    /// Picture width in pixels.
    #[arg(long, default_value_t = 1200)]
    pub width: u32,
    /// Picture height in pixels.
    #[arg(long, default_value_t = 900)]
    pub height: u32,
}

pub fn run(args: RenderArgs) -> Result<ExitCode, CliError> {
    crate::output::check_file(&args.output, &[&args.model])?;
    for (flag, value) in [("--azimuth", args.azimuth), ("--elevation", args.elevation)] {
        if let Some(v) = value
            && !(v.is_finite() && v.abs() <= 360.0)
        {
            return Err(CliError::Input(format!(
                "{flag} {v} must be an angle from -360 to 360 degrees"
            )));
        }
    }
    let model =
        mesh::load_model(&args.model, &args.load.options()).map_err(|source| CliError::Load {
            path: args.model.clone(),
            source,
        })?;
    let camera = match (args.azimuth, args.elevation) {
        (Some(azimuth), Some(elevation)) => Camera::orthographic(azimuth, elevation),
        _ => match args.view {
            ViewName::ThreeQuarter => Camera::three_quarter(),
            ViewName::Back => Camera::orthographic(145.0, 30.0),
            ViewName::Front => Camera::front(),
            ViewName::Top => Camera::top(),
        },
    };
    let mut scene_mesh = SceneMesh::new(&model.mesh);
    if args.colour == Colouring::Regions {
        let features = features::extract(&model.mesh, &model.tolerances);
        let colours = features
            .region_of_triangle
            .iter()
            .map(|&r| palette::type_colour(r as usize))
            .collect();
        scene_mesh = scene_mesh.triangle_colours(colours);
    }
    let scene = Scene::new().with(scene_mesh);
    let image =
        render::render(&scene, &camera, args.width, args.height).map_err(CliError::Render)?;
    image.save_png(&args.output).map_err(CliError::Render)?;
    println!(
        "wrote {} ({}×{})",
        args.output.display(),
        args.width,
        args.height
    );
    Ok(ExitCode::SUCCESS)
}
