//! Benchmark: symmetry (corner classes) and tiles (r-microtiles and the tile graph).
//!
//! 1. Every bundled fixture at its default r.
//! 2. The house series: the house grown with its window grid, from 4 × 3 to 32 × 24
//!    windows per face (200 to 12 296 corners), r fixed at the default house's
//!    3.8 mm, so the building, its area and its corners all grow together. The
//!    log-log slopes of time against corners follow the table.
//!
//! Model files given on the command line are measured instead (each at its default
//! r, 2 % of the diagonal): `cargo bench --bench analyze -- ../shared/corpus/X.stl`.
//!
//! Each case runs in a child process of this benchmark so that its peak memory
//! (`ru_maxrss`) is its own. Run with `cargo bench --bench analyze`; figures go to
//! docs/performance.md ("Symmetry and tiles", "Analysis growth").

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use tilekit::fixtures::{HouseParams, WindowGrid};
use tilekit::mesh::{LoadOptions, Mesh, io, model_from_mesh};
use tilekit::pipeline;

/// Window grids (columns × floors per face) of the house series.
const SERIES: &[(usize, usize)] = &[
    (4, 3),
    (8, 3),
    (8, 6),
    (16, 6),
    (16, 12),
    (24, 16),
    (32, 24),
];

/// The default house's r, kept for the whole series.
const HOUSE_RADIUS: f64 = 3.8013;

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

/// The house with `columns` × `floors` windows per face: the default house's window
/// size and spacing (35 mm of width per column, 125/3 mm of height per floor).
fn house(columns: usize, floors: usize) -> Mesh {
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

fn parse_grid(grid: &str) -> (usize, usize) {
    let (c, f) = grid.split_once('x').expect("house grid COLUMNSxFLOORS");
    (c.parse().expect("columns"), f.parse().expect("floors"))
}

/// One case, in this process: prints a table row.
fn run_case(case: &str) {
    let (label, mesh, radius) = if let Some(grid) = case.strip_prefix("house:") {
        let (columns, floors) = parse_grid(grid);
        (
            format!("house, {columns} × {floors} windows"),
            house(columns, floors),
            Some(HOUSE_RADIUS),
        )
    } else if let Some(file) = case.strip_prefix("file:") {
        let name = Path::new(file)
            .file_name()
            .map_or(file.to_owned(), |n| n.to_string_lossy().into_owned());
        (
            name,
            io::read_file(Path::new(file)).expect("model file"),
            None,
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
    // Three runs (the median) for models that analyse within 5 s, one for larger ones.
    let (mut sym_times, mut tile_times, mut last) = (Vec::new(), Vec::new(), None);
    let mut runs = 3;
    while sym_times.len() < runs {
        // The previous run's results go first, so the peak is one run's.
        drop(last.take());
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
        if (time_of("symmetry") + time_of("tiles")).as_secs_f64() > 5.0 {
            runs = 1;
        }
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
        "| {label} | {} | {} | {} | {sym:.1} | {} | {} | {til:.1} | {:.1} | {:.0} |",
        f.corners.len(),
        s.classes.len(),
        s.stats.comparisons,
        t.graph.nodes.len(),
        t.graph.edges.len(),
        sym + til,
        peak_mib()
    );
}

/// Least-squares slope of ln y against ln x.
fn log_log_slope(points: &[(f64, f64)]) -> f64 {
    let logs: Vec<(f64, f64)> = points.iter().map(|&(x, y)| (x.ln(), y.ln())).collect();
    let n = logs.len() as f64;
    let (mx, my) = (
        logs.iter().map(|p| p.0).sum::<f64>() / n,
        logs.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    sxy / sxx
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".to_owned())
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    // A child: one case.
    if let [case] = args.as_slice() {
        let is_case = case.starts_with("house:")
            || case.starts_with("file:")
            || tilekit::fixtures::NAMES.contains(&case.as_str());
        if is_case {
            run_case(case);
            return;
        }
    }
    println!("load average at the start: {}", load_average());
    println!(
        "| model | corners | classes | comparisons | symmetry (ms) | tiles | edges | tiles (ms) | total (ms) | peak memory (MiB) |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    let me = std::env::current_exe().expect("benchmark binary");
    let cases: Vec<String> = if args.is_empty() {
        tilekit::fixtures::NAMES
            .iter()
            .map(|n| n.to_string())
            .chain(SERIES.iter().map(|(c, f)| format!("house:{c}x{f}")))
            .collect()
    } else {
        args.iter().map(|a| format!("file:{a}")).collect()
    };
    // (corners, symmetry ms, tiles ms, peak MiB) of the house series.
    let mut series: Vec<[f64; 4]> = Vec::new();
    for case in &cases {
        let out = Command::new(&me).arg(case).output().expect("run case");
        let row = String::from_utf8_lossy(&out.stdout);
        print!("{row}");
        if !out.status.success() {
            eprintln!("{case} failed: {}", String::from_utf8_lossy(&out.stderr));
            continue;
        }
        if case.starts_with("house:") {
            let cells: Vec<f64> = row
                .split('|')
                .map(|c| c.trim().parse().unwrap_or(f64::NAN))
                .collect();
            // | label | corners | classes | comparisons | symmetry | tiles | edges | tiles ms | total | peak |
            series.push([cells[2], cells[5], cells[8], cells[10]]);
        }
    }
    println!("load average at the end: {}", load_average());
    if series.len() >= 2 {
        let slope = |from: usize, column: usize| {
            let points: Vec<(f64, f64)> =
                series[from..].iter().map(|r| (r[0], r[column])).collect();
            log_log_slope(&points)
        };
        let total: Vec<[f64; 4]> = series
            .iter()
            .map(|r| [r[0], r[1] + r[2], 0.0, 0.0])
            .collect();
        let total_slope = |from: usize| {
            let points: Vec<(f64, f64)> = total[from..].iter().map(|r| (r[0], r[1])).collect();
            log_log_slope(&points)
        };
        let upper = series.len() / 2;
        println!(
            "house series, log-log slope of time against corners ({} to {} corners): symmetry {:.2}, tiles {:.2}, total {:.2}, peak memory {:.2}",
            series[0][0],
            series[series.len() - 1][0],
            slope(0, 1),
            slope(0, 2),
            total_slope(0),
            slope(0, 3)
        );
        println!(
            "house series, upper half ({} to {} corners): symmetry {:.2}, tiles {:.2}, total {:.2}, peak memory {:.2}",
            series[upper][0],
            series[series.len() - 1][0],
            slope(upper, 1),
            slope(upper, 2),
            total_slope(upper),
            slope(upper, 3)
        );
    }
}
