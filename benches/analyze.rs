//! Benchmark: symmetry (corner classes) and tiles (r-microtiles and the tile graph) on
//! every bundled fixture at the default r. Run with `cargo bench --bench analyze`;
//! figures go to docs/performance.md.

use std::path::Path;
use std::time::{Duration, Instant};

use tilekit::features;
use tilekit::mesh::{LoadOptions, io, model_from_mesh};
use tilekit::symmetry::{self, SymmetryConfig};
use tilekit::tiles::{self, TileConfig};

fn median(mut times: Vec<Duration>) -> Duration {
    times.sort();
    times[times.len() / 2]
}

fn main() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    let runs = 3;
    println!("| model | corners | classes | comparisons | symmetry (ms) | tiles | tiles (ms) |");
    println!("|---|---:|---:|---:|---:|---:|---:|");
    for name in tilekit::fixtures::NAMES {
        let Ok(mesh) = io::read_file(&fixtures.join(format!("{name}.stl"))) else {
            eprintln!("skipping {name}: fixture file missing");
            continue;
        };
        let model = model_from_mesh(mesh, &LoadOptions::default()).expect("fixture is valid");
        let f = features::extract(&model.mesh, &model.tolerances);
        let r = model.tolerances.radius;
        let mut symmetry_times = Vec::new();
        let mut tile_times = Vec::new();
        let mut result = None;
        for _ in 0..runs {
            let start = Instant::now();
            let s = symmetry::analyze(
                &model.mesh,
                &f,
                &model.tolerances,
                &SymmetryConfig::with_radius(r),
            )
            .expect("symmetry");
            symmetry_times.push(start.elapsed());
            let start = Instant::now();
            let t = tiles::build_tile_graph(
                &model.mesh,
                &f,
                &s,
                &model.tolerances,
                &TileConfig::with_radius(r),
            )
            .expect("tiles");
            tile_times.push(start.elapsed());
            result = Some((s, t));
        }
        let Some((s, t)) = result else { continue };
        println!(
            "| {name} | {} | {} | {} | {:.1} | {} | {:.1} |",
            f.corners.len(),
            s.classes.len(),
            s.stats.comparisons,
            median(symmetry_times).as_secs_f64() * 1e3,
            t.graph.nodes.len(),
            median(tile_times).as_secs_f64() * 1e3
        );
    }
}
