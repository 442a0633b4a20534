//! Benchmark: symmetry (corner classes) and tiles (r-microtiles and the tile graph).
//!
//! 1. Every bundled fixture at its default r.
//! 2. The house with 1×, 2×, 4× and 8× the windows (the building grows with the grid,
//!    r fixed at the default house's 3.8 mm), to show how the cost grows.
//!
//! Each case runs in a child process of this benchmark so that its peak memory
//! (`ru_maxrss`) is its own. Run with `cargo bench --bench analyze`; figures go to
//! docs/performance.md.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use tilekit::fixtures::{HouseParams, WindowGrid};
use tilekit::mesh::{LoadOptions, Mesh, io, model_from_mesh};
use tilekit::pipeline;

fn median(mut times: Vec<Duration>) -> Duration {
    times.sort();
    times[times.len() / 2]
}

/// Peak resident memory of this process so far, MiB.
fn peak_mib() -> f64 {
    // SAFETY: getrusage only writes into the struct we pass.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut usage) };
    usage.ru_maxrss as f64 / 1024.0
}

/// House with `factor`× the default 4 × 3 windows per face.
fn house(factor: usize) -> Mesh {
    let (columns, floors) = match factor {
        1 => (4, 3),
        2 => (8, 3),
        4 => (8, 6),
        _ => (16, 6),
    };
    let defaults = HouseParams::default();
    let params = HouseParams {
        width: 35.0 * columns as f64,
        height: 125.0 / 3.0 * floors as f64,
        windows: WindowGrid {
            columns,
            floors,
            ..defaults.windows
        },
        ..defaults
    };
    tilekit::fixtures::house(&params).expect("house parameters are valid")
}

/// One case, in this process: prints a table row.
fn run_case(case: &str) {
    let (label, mesh, radius) = if let Some(factor) = case.strip_prefix("house×") {
        let factor: usize = factor.parse().expect("house factor");
        (
            format!("house, {}× windows", factor),
            house(factor),
            Some(3.8013),
        )
    } else {
        let path = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("fixtures")
            .join(format!("{case}.stl"));
        (
            case.to_owned(),
            io::read_file(&path).expect("fixture file"),
            None,
        )
    };
    let model = model_from_mesh(mesh, &LoadOptions::default()).expect("valid solid");
    let r = radius.unwrap_or(model.tolerances.radius);
    let (mut sym_times, mut tile_times, mut last) = (Vec::new(), Vec::new(), None);
    for _ in 0..3 {
        let analysis = pipeline::analyze(&model, r).expect("pipeline");
        let time_of = |stage: &str| {
            let seconds = analysis
                .times
                .iter()
                .find(|(s, _)| *s == stage)
                .map_or(0.0, |t| t.1);
            Duration::from_secs_f64(seconds)
        };
        sym_times.push(time_of("symmetry"));
        tile_times.push(time_of("tiles"));
        last = Some(analysis);
    }
    let Some(pipeline::Analysis {
        features: f,
        symmetry: s,
        tiling: t,
        ..
    }) = last
    else {
        return;
    };
    let (sym, til) = (
        median(sym_times).as_secs_f64() * 1e3,
        median(tile_times).as_secs_f64() * 1e3,
    );
    println!(
        "| {label} | {} | {} | {} | {sym:.1} | {} | {til:.1} | {:.1} | {:.0} |",
        f.corners.len(),
        s.classes.len(),
        s.stats.comparisons,
        t.graph.nodes.len(),
        sym + til,
        peak_mib()
    );
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    if let Some(case) = args.first() {
        run_case(case);
        return;
    }
    println!(
        "| model | corners | classes | comparisons | symmetry (ms) | tiles | tiles (ms) | total (ms) | peak memory (MiB) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    let me = std::env::current_exe().expect("benchmark binary");
    let cases = tilekit::fixtures::NAMES
        .iter()
        .map(|n| n.to_string())
        .chain([1, 2, 4, 8].map(|k| format!("house×{k}")));
    for case in cases {
        let out = Command::new(&me).arg(&case).output().expect("run case");
        print!("{}", String::from_utf8_lossy(&out.stdout));
        if !out.status.success() {
            eprintln!("{case} failed: {}", String::from_utf8_lossy(&out.stderr));
        }
    }
}
