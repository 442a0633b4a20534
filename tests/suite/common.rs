//! Small meshes built in code, and running `tilekit kit` and reading what it
//! writes, shared by the test modules.

use std::path::Path;
use std::process::{Command, Output};

use glam::DVec3;
use tilekit::mesh::Mesh;

/// `tilekit kit MODEL -o OUT ARGS…`, run to its end.
pub fn run_kit(model: &Path, out: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_tilekit"))
        .arg("kit")
        .arg(model)
        .arg("-o")
        .arg(out)
        .args(args)
        .output()
        .unwrap()
}

/// `tilekit variants KIT -o OUT --max-periods N --no-png`, which must succeed; its
/// variants.json.
pub fn run_variants(kit: &Path, out: &Path, max_periods: u32) -> serde_json::Value {
    let run = Command::new(env!("CARGO_BIN_EXE_tilekit"))
        .arg("variants")
        .arg(kit)
        .arg("-o")
        .arg(out)
        .args(["--max-periods", &max_periods.to_string(), "--no-png"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{}: {stderr}", kit.display());
    read_json(&out.join("variants.json"))
}

/// A JSON file a command wrote (kit.json, report.json, variants.json), parsed; the
/// test fails naming the file when it is missing or not JSON.
pub fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// An axis-aligned cube [0, s]³ with outward triangles (12 triangles, 8 vertices).
pub fn cube(s: f64) -> Mesh {
    let p = |x: u32, y: u32, z: u32| DVec3::new(x as f64 * s, y as f64 * s, z as f64 * s);
    let positions = vec![
        p(0, 0, 0),
        p(1, 0, 0),
        p(1, 1, 0),
        p(0, 1, 0),
        p(0, 0, 1),
        p(1, 0, 1),
        p(1, 1, 1),
        p(0, 1, 1),
    ];
    let triangles = vec![
        [0, 2, 1],
        [0, 3, 2], // bottom (z = 0), facing down
        [4, 5, 6],
        [4, 6, 7], // top
        [0, 1, 5],
        [0, 5, 4], // front (y = 0)
        [1, 2, 6],
        [1, 6, 5], // right (x = s)
        [2, 3, 7],
        [2, 7, 6], // back (y = s)
        [3, 0, 4],
        [3, 4, 7], // left (x = 0)
    ];
    Mesh::new(positions, triangles)
}
