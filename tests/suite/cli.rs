//! The `tilekit` binary: exit codes, messages and output of each subcommand.

use std::path::Path;
use std::process::{Command, Output};

use glam::DVec3;
use tilekit::mesh::{Mesh, io};

use crate::common::cube;

fn tilekit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tilekit"))
        .args(args)
        .output()
        .expect("tilekit runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn write(dir: &Path, name: &str, mesh: &Mesh) -> String {
    let path = dir.join(name);
    io::write_file(&path, mesh).expect("write test mesh");
    path.to_string_lossy().into_owned()
}

#[test]
fn inspect_reports_a_valid_cube() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "cube.stl", &cube(10.0));
    let out = tilekit(&["inspect", &path]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("valid closed solid"), "{stdout}");
    assert!(stdout.contains("volume:         1000.000 mm³"), "{stdout}");
    assert!(
        stdout.contains("corners:        8 (8 line ends"),
        "{stdout}"
    );
}

#[test]
fn inspect_json_has_every_figure() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "cube.3mf", &cube(10.0));
    let out = tilekit(&["inspect", &path, "--json"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    assert_eq!(report["valid"], true);
    assert_eq!(report["triangles"], 12);
    assert_eq!(report["bodies"].as_array().map(Vec::len), Some(1));
    assert_eq!(report["regions"], 6);
    assert_eq!(report["feature_lines"], 12);
    assert_eq!(report["corners"]["total"], 8);
    let diagonal = report["diagonal"].as_f64().unwrap();
    assert!((diagonal - 300f64.sqrt()).abs() < 1e-9);
    assert!((report["default_radius"].as_f64().unwrap() - 0.02 * diagonal).abs() < 1e-9);
    assert!((report["area"].as_f64().unwrap() - 600.0).abs() < 1e-9);
}

#[test]
fn inspect_refuses_a_hole_with_exit_2_and_names_it() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = cube(10.0);
    mesh.triangles.pop();
    let path = write(dir.path(), "holey.obj", &mesh);
    let out = tilekit(&["inspect", &path]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("3 boundary edges (holes), first at"),
        "{stderr}"
    );
    assert!(stderr.contains("--repair"), "{stderr}");
    // JSON mode also carries the verdict and defects.
    let out = tilekit(&["inspect", &path, "--json"]);
    assert_eq!(out.status.code(), Some(2));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON verdict");
    assert_eq!(report["valid"], false);
    assert_eq!(report["defects"][0]["kind"], "boundary-edge");
    assert_eq!(report["defects"][0]["count"], 3);
}

#[test]
fn inspect_repair_says_what_it_changed() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = cube(10.0);
    mesh.triangles[3].swap(1, 2);
    mesh.triangles.pop();
    let path = write(dir.path(), "broken.stl", &mesh);
    let out = tilekit(&["inspect", &path, "--repair"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("repaired:       filled 1 holes with 1 triangles"),
        "{stdout}"
    );
    assert!(
        stdout.contains("repaired:       flipped 1 triangles"),
        "{stdout}"
    );
    assert!(stdout.contains("volume:         1000.000 mm³"), "{stdout}");
}

#[test]
fn inspect_scales_and_fits_height() {
    let dir = tempfile::tempdir().unwrap();
    let path = write(dir.path(), "cube.stl", &cube(1.0));
    let out = tilekit(&["inspect", &path, "--json", "--scale", "25.4"]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((report["volume"].as_f64().unwrap() - 25.4f64.powi(3)).abs() < 1e-6);
    let out = tilekit(&["inspect", &path, "--json", "--fit-height", "40"]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!((report["bounding_box"]["size"][2].as_f64().unwrap() - 40.0).abs() < 1e-9);
    let out = tilekit(&["inspect", &path, "--scale=-1"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("positive finite"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn inspect_names_missing_unknown_and_malformed_files() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.stl");
    let out = tilekit(&["inspect", &missing.to_string_lossy()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("nope.stl"),
        "{}",
        text(&out.stderr)
    );

    let unknown = dir.path().join("model.ply");
    std::fs::write(&unknown, b"ply\n").unwrap();
    let out = tilekit(&["inspect", &unknown.to_string_lossy()]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("unknown mesh format"),
        "{}",
        text(&out.stderr)
    );

    let truncated = dir.path().join("cut.stl");
    let bytes = io::write_bytes(&cube(1.0), io::FileFormat::Stl).unwrap();
    std::fs::write(&truncated, &bytes[..bytes.len() - 20]).unwrap();
    let out = tilekit(&["inspect", &truncated.to_string_lossy()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("truncated"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn inspect_reports_several_bodies() {
    let dir = tempfile::tempdir().unwrap();
    let mut mesh = cube(1.0);
    mesh.append(&cube(1.0).translated(DVec3::new(3.0, 0.0, 0.0)));
    let path = write(dir.path(), "two.stl", &mesh);
    let out = tilekit(&["inspect", &path, "--json"]);
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["bodies"].as_array().map(Vec::len), Some(2));
    assert_eq!(report["corners"]["total"], 16);
}

#[test]
fn analyze_writes_a_tile_graph_and_a_picture() {
    let dir = tempfile::tempdir().unwrap();
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/window-wall.stl");
    let json = dir.path().join("tiles.json");
    let png = dir.path().join("tiles.png");
    let out = tilekit(&[
        "analyze",
        &model.to_string_lossy(),
        "-o",
        &json.to_string_lossy(),
        "--png",
        &png.to_string_lossy(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("rigid tiles:        104 of 3 types"),
        "{stdout}"
    );
    assert!(stdout.contains("time:"), "{stdout}");
    let graph = tilekit::tiles::json::read_tile_graph(&json).expect("analyze writes a valid graph");
    assert_eq!(graph.nodes.len(), 104 + 104 + 14);
    let bytes = std::fs::read(&png).unwrap();
    assert_eq!(&bytes[1..4], b"PNG");
}

/// Run tilekit with standard error on a pseudo-terminal, where the progress lines
/// are drawn: its exit status, standard output and what it wrote to the terminal.
fn tilekit_on_a_terminal(args: &[&str]) -> (std::process::ExitStatus, String, String) {
    use std::io::Read;
    use std::os::unix::fs::OpenOptionsExt;
    use std::process::Stdio;
    use std::time::Duration;

    let pty = tilekit::printer::pty::Pty::open().expect("a pseudo-terminal");
    let terminal = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .custom_flags(libc::O_NOCTTY)
        .open(pty.path())
        .expect("the terminal side opens");
    let mut child = Command::new(env!("CARGO_BIN_EXE_tilekit"))
        .args(args)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::from(terminal))
        .spawn()
        .expect("tilekit runs");
    let mut stdout = child.stdout.take().expect("piped");
    let stdout = std::thread::spawn(move || {
        let mut text = String::new();
        stdout.read_to_string(&mut text).map(|_| text)
    });
    // Read the terminal while it runs: a full terminal buffer would block it.
    let mut written = Vec::new();
    let mut buf = [0u8; 4096];
    let status = loop {
        let exited = child.try_wait().expect("wait for tilekit");
        while let Ok(n @ 1..) = pty.read(&mut buf) {
            written.extend_from_slice(&buf[..n]);
        }
        if let Some(status) = exited {
            break status;
        }
        pty.wait_readable(Duration::from_millis(50));
    };
    let stdout = stdout.join().unwrap().expect("standard output reads");
    (status, stdout, text(&written))
}

/// Issue 13, "Progress": on a terminal the analysis stages redraw a counter that
/// names the stage, with done/of, and clear it before the report; with `--quiet`, or
/// when standard error is not a terminal, nothing is drawn. The brick fence (1620
/// corners) takes a second or two: long enough for several frames of each stage.
#[test]
fn analyze_draws_a_counter_per_stage_on_a_terminal_and_clears_it() {
    let model = crate::slivers::corpus()
        .into_iter()
        .find(|p| p.ends_with("fence-brick-base.stl"))
        .expect("fence-brick-base in the corpus");
    let model = model.to_string_lossy();
    let dir = tempfile::tempdir().unwrap();
    let json = dir.path().join("tiles.json");
    let json = json.to_string_lossy();

    let (status, stdout, terminal) = tilekit_on_a_terminal(&["analyze", &model, "-o", &json]);
    assert!(status.success(), "{terminal}");
    assert!(stdout.contains("1620 corners"), "{stdout}");
    let frames: Vec<&str> = terminal
        .split('\r')
        .map(|f| f.trim_end_matches("\x1b[K"))
        .filter(|f| !f.is_empty())
        .collect();
    let symmetry: Vec<&str> = frames
        .iter()
        .copied()
        .filter(|f| f.starts_with("  symmetry: corners ["))
        .collect();
    assert!(!symmetry.is_empty(), "no symmetry counter in {terminal:?}");
    for f in &symmetry {
        assert!(f.contains("/1620, "), "{f}");
    }
    assert!(
        frames.iter().any(|f| f.starts_with("  tiles: ")),
        "no tiles counter in {terminal:?}"
    );
    assert!(
        frames
            .iter()
            .any(|f| f.starts_with(&format!("  writing {json} …"))),
        "no line while the graph is written in {terminal:?}"
    );
    // Every line is cleared again: the terminal ends on an empty line.
    assert!(terminal.ends_with("\r\x1b[K"), "{terminal:?}");

    let (status, _, terminal) = tilekit_on_a_terminal(&["analyze", &model, "--quiet"]);
    assert!(status.success());
    assert_eq!(terminal, "", "--quiet draws nothing");
    let out = tilekit(&["analyze", &model]);
    assert!(out.status.success());
    assert_eq!(text(&out.stderr), "", "no terminal, no progress lines");
}

#[test]
fn analyze_takes_an_absolute_or_relative_radius_and_refuses_a_bad_one() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/fence.stl");
    let model = model.to_string_lossy();
    // r = 6 mm: 2r exceeds the 10 mm post width, so middle-post junctions see the
    // rail on the other side and split from the end posts' (tests/suite/symmetry.rs).
    let out = tilekit(&["analyze", &model, "--radius", "6"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("r = 6.000 mm"),
        "{}",
        text(&out.stdout)
    );
    let out = tilekit(&["analyze", &model, "--radius-rel", "0.01"]);
    assert!(
        text(&out.stdout).contains("(1.00 % of the diagonal"),
        "{}",
        text(&out.stdout)
    );
    // Refused before any work, exit 2: not positive, larger than the model, or so
    // small that the surface samples would exhaust the machine (issue 15).
    for (flag, needle) in [
        ("--radius=-2", "r must be a positive length"),
        ("--radius-rel=1e6", "more than half the model's size"),
        ("--radius=1e-9", "million surface samples"),
    ] {
        let out = tilekit(&["analyze", &model, flag]);
        assert_eq!(out.status.code(), Some(2), "{flag}: {}", text(&out.stderr));
        assert!(
            text(&out.stderr).contains(needle),
            "{flag}: {}",
            text(&out.stderr)
        );
    }
    let out = tilekit(&["analyze", &model, "--radius=1e-9"]);
    assert!(
        text(&out.stderr).contains("use --radius-rel ≥"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn simplify_writes_a_grammar_that_reads_back() {
    let dir = tempfile::tempdir().unwrap();
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/bridge.stl");
    let tiles = dir.path().join("bridge-tiles.json");
    let grammar = dir.path().join("bridge-grammar.json");
    let out = tilekit(&[
        "analyze",
        fixture.to_str().unwrap(),
        "-o",
        tiles.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = tilekit(&[
        "simplify",
        tiles.to_str().unwrap(),
        "--unsafe",
        "-o",
        grammar.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report = text(&out.stdout);
    for row in [
        "rigid pieces",
        "rigid types",
        "C_R",
        "C_C",
        "C_O",
        "C_GC",
        "alive cut pairs",
    ] {
        assert!(report.contains(row), "{row} missing from\n{report}");
    }
    let (graph, cuts, g) = tilekit::grammar::json::read_grammar(&grammar).unwrap();
    assert_eq!(graph.nodes.len(), g.initial.pieces.len());
    assert_eq!(g.best.summary.n_cuts, 1, "the bridge's arch period");
    assert!(!cuts.pairs.is_empty());
}

#[test]
fn simplify_names_a_missing_model() {
    let dir = tempfile::tempdir().unwrap();
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/fence.stl");
    let copy = dir.path().join("fence.stl");
    std::fs::copy(&fixture, &copy).unwrap();
    let tiles = dir.path().join("tiles.json");
    let out = tilekit(&[
        "analyze",
        copy.to_str().unwrap(),
        "-o",
        tiles.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    std::fs::remove_file(&copy).unwrap();
    let grammar = dir.path().join("grammar.json");
    let out = tilekit(&[
        "simplify",
        tiles.to_str().unwrap(),
        "-o",
        grammar.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    let err = text(&out.stderr);
    assert!(
        err.contains("cannot be found") && err.contains("--model"),
        "{err}"
    );
    assert!(!grammar.exists(), "nothing written on failure");
}

/// Off a terminal (a log, a pipe), `kit` prints its stage lines as plain text: no
/// carriage returns or erase-line codes, which belong to the counters on a terminal.
#[test]
fn kit_stage_lines_off_a_terminal_are_plain_text() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/fence.stl");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("kit");
    let run = tilekit(&[
        "kit",
        &model.to_string_lossy(),
        "-o",
        &out.to_string_lossy(),
        "--segments",
        "8",
    ]);
    let stderr = text(&run.stderr);
    let stages: Vec<&str> = stderr.lines().filter(|l| l.starts_with('[')).collect();
    assert!(
        stages.iter().any(|l| l.starts_with("[1/8] load ")),
        "{stderr}"
    );
    assert!(
        stages.iter().any(|l| l.starts_with("[4/8] blocks ")),
        "{stderr}"
    );
    assert!(
        stages.iter().any(|l| l.starts_with("[8/8] booklet ")),
        "{stderr}"
    );
    assert!(
        !stderr.contains('\x1b') && !stderr.contains('\r'),
        "{stderr:?}"
    );
}
