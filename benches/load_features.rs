//! Benchmark: load (read + weld + validate) and feature extraction on every bundled
//! fixture, and on the castle re-triangulated to 2×–64× its triangles, to show
//! that feature extraction grows about linearly with the triangle count.
//!
//! Run with `cargo bench --bench load_features`; figures go to docs/performance.md.

use std::path::Path;
use std::time::{Duration, Instant};

use tilekit::features;
use tilekit::mesh::{LoadOptions, Model, io, model_from_mesh, remesh};

/// Median wall time of `runs` calls.
fn median_time(runs: usize, mut f: impl FnMut()) -> Duration {
    let mut times: Vec<Duration> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed()
        })
        .collect();
    times.sort();
    times[runs / 2]
}

fn ms(d: Duration) -> f64 {
    d.as_secs_f64() * 1e3
}

/// Time feature extraction on a loaded model and print its table row.
fn print_row(label: &str, load: Duration, model: &Model, runs: usize) {
    let feature = median_time(runs, || {
        features::extract(&model.mesh, &model.tolerances);
    });
    let n = model.mesh.triangles.len();
    println!(
        "| {label} | {n} | {:.2} | {:.2} | {:.1} |",
        ms(load),
        ms(feature),
        ms(feature) * 1e6 / n as f64
    );
}

fn main() {
    let fixtures = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures");
    let runs = 7;
    println!("| model | triangles | load (ms) | features (ms) | features ns / triangle |");
    println!("|---|---:|---:|---:|---:|");
    let mut castle = None;
    for name in tilekit::fixtures::NAMES {
        let path = fixtures.join(format!("{name}.stl"));
        let Ok(bytes) = std::fs::read(&path) else {
            eprintln!(
                "skipping {name}: {} missing (see fixtures/README.md)",
                path.display()
            );
            continue;
        };
        let load = median_time(runs, || {
            let mesh = io::read_bytes(&bytes, io::FileFormat::Stl).expect("fixture reads");
            model_from_mesh(mesh, &LoadOptions::default()).expect("fixture is valid");
        });
        let mesh = io::read_bytes(&bytes, io::FileFormat::Stl).expect("fixture reads");
        let model =
            model_from_mesh(mesh.clone(), &LoadOptions::default()).expect("fixture is valid");
        print_row(name, load, &model, runs);
        if *name == "castle" {
            castle = Some(model.mesh.clone());
        }
    }
    let Some(castle) = castle else { return };
    // Two kinds of denser castles: uneven (largest triangle split at its centroid
    // until there are factor× as many) and even (every edge split at its midpoint,
    // which also puts new vertices on every feature line).
    let mut dense_castles = Vec::new();
    for factor in [2usize, 5, 10] {
        dense_castles.push((
            format!("castle ×{factor} (centroid splits)"),
            remesh::refine_to(&castle, castle.triangles.len() * factor),
        ));
    }
    let mut even = castle.clone();
    for level in 1..=3 {
        even = remesh::split_at_midpoints(&even);
        dense_castles.push((
            format!("castle ×{} (midpoint splits)", 4usize.pow(level)),
            even.clone(),
        ));
    }
    for (label, dense) in dense_castles {
        let load = median_time(3, || {
            model_from_mesh(dense.clone(), &LoadOptions::default())
                .expect("refined castle is valid");
        });
        let model = model_from_mesh(dense.clone(), &LoadOptions::default())
            .expect("refined castle is valid");
        print_row(&label, load, &model, 3);
    }
}
