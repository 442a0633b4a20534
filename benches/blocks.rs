//! Block extraction per fixture (Manifold, in-process) against OpenSCAD rendering the
//! same kit's `kit.scad` (every piece, with clearance: `piece = "all"`), measured in
//! the same run, for docs/performance.md. OpenSCAD is stopped after a time limit
//! (600 s unless `TILEKIT_BENCH_OPENSCAD_LIMIT` says otherwise) and reported as
//! "> limit". `TILEKIT_BENCH_FIXTURES=fence,tower` picks fixtures.
//! Run: `cargo bench --bench blocks`.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use tilekit::blocks::{self, BlockConfig, KitInput, export, folder};
use tilekit::grammar::GrammarConfig;
use tilekit::{mesh, pipeline};

const FIXTURES: [&str; 6] = ["fence", "tower", "bridge", "house", "window-wall", "castle"];

/// Run `openscad -o all.stl kit.scad` in `dir`; its time, or `None` past `limit`.
fn openscad(dir: &Path, limit: Duration) -> Option<Result<f64, String>> {
    let started = Instant::now();
    let mut child = match Command::new("openscad")
        .current_dir(dir)
        .args(["-o", "all.stl", "kit.scad"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
    {
        Ok(c) => c,
        Err(e) => return Some(Err(format!("cannot run openscad: {e}"))),
    };
    loop {
        match child.try_wait() {
            Ok(Some(status)) if status.success() => {
                return Some(Ok(started.elapsed().as_secs_f64()));
            }
            Ok(Some(status)) => return Some(Err(format!("openscad failed: {status}"))),
            Ok(None) if started.elapsed() > limit => {
                // Only the child this bench started.
                let _ = child.kill();
                let _ = child.wait();
                return None;
            }
            Ok(None) => std::thread::sleep(Duration::from_millis(200)),
            Err(e) => return Some(Err(e.to_string())),
        }
    }
}

fn main() {
    let limit = std::env::var("TILEKIT_BENCH_OPENSCAD_LIMIT")
        .ok()
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(600.0);
    let chosen: Vec<String> = match std::env::var("TILEKIT_BENCH_FIXTURES") {
        Ok(list) => list.split(',').map(str::to_owned).collect(),
        Err(_) => FIXTURES.iter().map(|s| s.to_string()).collect(),
    };
    println!(
        "{:<12} {:>6} {:>6} {:>10} {:>10} {:>10} {:>12}",
        "fixture", "types", "pieces", "prims", "blocks s", "exports s", "openscad s"
    );
    for name in &chosen {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/{name}.stl"));
        let model = mesh::load_model(&path, &Default::default()).expect("fixture");
        let analysis = pipeline::analyze(&model, model.tolerances.radius).expect("analysis");
        let graph = analysis.tiling.graph.clone();
        let (cuts, grammar) =
            pipeline::simplify(&model, &analysis.features, &graph, GrammarConfig::default())
                .expect("simplify");
        let input = KitInput {
            mesh: &model.mesh,
            features: &analysis.features,
            graph: &graph,
            cuts: &cuts,
            simplified: &grammar.best,
        };
        let started = Instant::now();
        let kit =
            blocks::build_kit(&input, &BlockConfig::default(), &mut |_, _, _| {}).expect("kit");
        let block_seconds = started.elapsed().as_secs_f64();
        let primitives: usize = kit
            .instances
            .iter()
            .map(|i| i.shape.primitive_count())
            .sum();

        let dir = tempfile::tempdir().expect("temporary folder");
        let started = Instant::now();
        folder::write_kit_files(dir.path(), &kit, &model.mesh, None).expect("kit folder");
        export::write_exports(dir.path(), &kit, &model.mesh).expect("exports");
        let export_seconds = started.elapsed().as_secs_f64();

        let scad = match openscad(dir.path(), Duration::from_secs_f64(limit)) {
            Some(Ok(s)) => format!("{s:.1}"),
            Some(Err(e)) => e,
            None => format!("> {limit:.0}"),
        };
        println!(
            "{name:<12} {:>6} {:>6} {primitives:>10} {block_seconds:>10.2} {export_seconds:>10.2} {scad:>12}",
            kit.types.len(),
            kit.instances.len()
        );
    }
}
