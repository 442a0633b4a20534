//! `tilekit inspect MODEL`: load and validate a model, then count its features.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use clap::Args;
use glam::DVec3;
use serde_json::json;

use super::{CliError, LoadArgs};
use crate::features;
use crate::mesh::{self, Model};

#[derive(Debug, Args)]
pub struct InspectArgs {
    /// Model file (.stl, .obj or .3mf), millimetres.
    pub model: PathBuf,
    #[command(flatten)]
    pub load: LoadArgs,
    /// Print the report as JSON on standard output (also for invalid models).
    #[arg(long)]
    pub json: bool,
}

fn vec_json(v: DVec3) -> serde_json::Value {
    json!([v.x, v.y, v.z])
}

pub fn run(args: InspectArgs) -> Result<ExitCode, CliError> {
    let started = Instant::now();
    let model = match mesh::load_model(&args.model, &args.load.options()) {
        Ok(model) => model,
        Err(source) => {
            if args.json && !source.defects().is_empty() {
                let report = json!({
                    "file": args.model,
                    "valid": false,
                    "error": source.to_string(),
                    "defects": source.defects(),
                });
                println!(
                    "{}",
                    serde_json::to_string_pretty(&report).unwrap_or_default()
                );
            }
            return Err(CliError::Load {
                path: args.model,
                source,
            });
        }
    };
    let load_time = started.elapsed();
    let started = Instant::now();
    let features = features::extract(&model.mesh, &model.tolerances);
    let feature_time = started.elapsed();
    let report = InspectReport::new(
        &model,
        &features,
        load_time.as_secs_f64(),
        feature_time.as_secs_f64(),
    );
    if args.json {
        let mut value = report.to_json();
        value["file"] = json!(args.model);
        println!(
            "{}",
            serde_json::to_string_pretty(&value).unwrap_or_default()
        );
    } else {
        println!("{}", args.model.display());
        report.print();
    }
    Ok(ExitCode::SUCCESS)
}

/// What `inspect` reports about a valid model.
pub struct InspectReport<'a> {
    model: &'a Model,
    features: &'a features::Features,
    load_seconds: f64,
    feature_seconds: f64,
}

impl<'a> InspectReport<'a> {
    pub fn new(
        model: &'a Model,
        features: &'a features::Features,
        load_seconds: f64,
        feature_seconds: f64,
    ) -> Self {
        InspectReport {
            model,
            features,
            load_seconds,
            feature_seconds,
        }
    }

    pub fn to_json(&self) -> serde_json::Value {
        let (m, f) = (self.model, self.features);
        json!({
            "valid": true,
            "units": "mm",
            "triangles": m.mesh.triangles.len(),
            "vertices": m.mesh.positions.len(),
            "bodies": m.bodies,
            "bounding_box": {
                "min": vec_json(m.bounding_box.min),
                "max": vec_json(m.bounding_box.max),
                "size": vec_json(m.bounding_box.size()),
            },
            "diagonal": m.tolerances.diagonal,
            "epsilon": m.tolerances.epsilon,
            "default_radius": m.tolerances.radius,
            "volume": m.volume(),
            "area": m.area(),
            "regions": f.regions.len(),
            "feature_lines": f.lines.len(),
            "corners": {
                "total": f.corners.len(),
                "line_ends": f.count_corners(|k| k.line_end),
                "crossings": f.count_corners(|k| k.crossing),
                "t_junctions": f.count_corners(|k| k.t_junction),
            },
            "repairs": m.repairs,
            "notes": m.notes,
            "seconds": { "load": self.load_seconds, "features": self.feature_seconds },
        })
    }

    pub fn print(&self) {
        let (m, f) = (self.model, self.features);
        let b = &m.bounding_box;
        let size = b.size();
        for line in &m.repairs {
            println!("  repaired:       {line}");
        }
        for line in &m.notes {
            println!("  note:           {line}");
        }
        println!("  verdict:        valid closed solid");
        println!(
            "  triangles:      {} ({} vertices)",
            m.mesh.triangles.len(),
            m.mesh.positions.len()
        );
        println!("  bodies:         {}", m.bodies.len());
        println!(
            "  bounding box:   ({:.3}, {:.3}, {:.3}) .. ({:.3}, {:.3}, {:.3}) mm",
            b.min.x, b.min.y, b.min.z, b.max.x, b.max.y, b.max.z
        );
        println!(
            "  size:           {:.3} × {:.3} × {:.3} mm",
            size.x, size.y, size.z
        );
        println!("  diagonal:       {:.3} mm", m.tolerances.diagonal);
        println!("  volume:         {:.3} mm³", m.volume());
        println!("  area:           {:.3} mm²", m.area());
        println!("  ε:              {:.5} mm", m.tolerances.epsilon);
        println!(
            "  default r:      {:.3} mm (2 % of diagonal)",
            m.tolerances.radius
        );
        println!("  planar regions: {}", f.regions.len());
        println!("  feature lines:  {}", f.lines.len());
        println!(
            "  corners:        {} ({} line ends, {} crossings, {} T-junctions)",
            f.corners.len(),
            f.count_corners(|k| k.line_end),
            f.count_corners(|k| k.crossing),
            f.count_corners(|k| k.t_junction)
        );
        println!(
            "  time:           load {:.1} ms, features {:.1} ms",
            self.load_seconds * 1e3,
            self.feature_seconds * 1e3
        );
    }
}
