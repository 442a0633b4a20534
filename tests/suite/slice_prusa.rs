//! Slicing through PrusaSlicer's command line (`tilekit::slice::prusa`): layer
//! counts, temperatures and bed bounds read back from the G-code with our own parser,
//! placed plates keeping their layout on corner and centred beds, the MakerBot job
//! through the x3g encoder, every config key taking effect, and the failures
//! (bad input, nothing written, a hung run). Without PrusaSlicer these tests skip,
//! except in CI (`CI` set), where it must be installed.

use std::path::{Path, PathBuf};
use std::time::Duration;

use glam::{DAffine3, DMat3, DVec3};
use tilekit::mesh::io::threemf::{BuildItem, PackageObject, write_package};
use tilekit::printer::gcode::{MachineState, parse_job};
use tilekit::printer::profile::{self, Profile};
use tilekit::slice::SliceSettings;
use tilekit::slice::prusa::{self, PrusaError};

use crate::printer::{text, tilekit};

/// PrusaSlicer, or `None` (after saying so) when it is missing outside CI.
fn prusa_slicer() -> Option<PathBuf> {
    match prusa::find() {
        Some(p) => Some(p),
        None if std::env::var_os("CI").is_some() => {
            panic!(
                "CI is set but PrusaSlicer is missing: {}",
                PrusaError::NotInstalled
            )
        }
        None => {
            eprintln!(
                "skipped: PrusaSlicer not found ({})",
                PrusaError::NotInstalled
            );
            None
        }
    }
}

fn load(name: &str) -> Profile {
    profile::load(name, &profile::default_dir()).unwrap()
}

fn write_cube_stl(path: &Path, side: f64) {
    let stl = crate::files::binary_stl(&crate::common::cube(side), b"cube");
    std::fs::write(path, stl).unwrap();
}

/// A plate 3MF as `tilekit plate` writes it: one object (a `side` mm cube at the
/// origin) placed by one build item per offset.
fn write_plate(path: &Path, side: f64, offsets: &[[f64; 2]]) {
    let cube = crate::common::cube(side);
    let objects = [PackageObject::new("cube", &cube)];
    let items: Vec<BuildItem> = offsets
        .iter()
        .map(|&[x, y]| BuildItem {
            object: 0,
            transform: Some(DAffine3::from_mat3_translation(
                DMat3::IDENTITY,
                DVec3::new(x, y, 0.0),
            )),
        })
        .collect();
    std::fs::write(path, write_package(&objects, &items).unwrap()).unwrap();
}

/// Slice `input` for `printer` with the default settings; the G-code text.
fn slice(exe: &Path, input: &Path, printer: &str, dir: &Path) -> String {
    let profile = load(printer);
    let settings = SliceSettings::for_profile(&profile);
    let output = dir.join(format!("{printer}.gcode"));
    let seconds = prusa::slice(exe, input, &profile, &settings, &output)
        .unwrap_or_else(|e| panic!("slicing {} failed: {e}", input.display()));
    assert!(seconds > 0.0);
    std::fs::read_to_string(&output).unwrap()
}

/// What the G-code does, replayed through our parser and machine state.
struct Replay {
    /// Every extruding XY move's end point.
    extrusions: Vec<[f64; 3]>,
    /// Every position a move goes to.
    positions: Vec<[f64; 3]>,
}

fn replay(gcode: &str) -> Replay {
    let job = parse_job("prusa.gcode", gcode).unwrap();
    let mut state = MachineState::default();
    let mut out = Replay {
        extrusions: Vec::new(),
        positions: Vec::new(),
    };
    for c in &job.commands {
        let before = state.clone();
        state.apply(c);
        let (letter, code) = c.code();
        if letter != 'G' || !(code == 0.0 || code == 1.0) {
            continue;
        }
        let p = [state.x, state.y, state.z];
        if c.has('X') || c.has('Y') || c.has('Z') {
            out.positions.push(p);
        }
        if state.e > before.e + 1e-9 && (state.x != before.x || state.y != before.y) {
            out.extrusions.push(p);
        }
    }
    out
}

/// Distinct heights (to 1 µm) of the extruding moves: the printed layers.
fn layer_count(r: &Replay) -> usize {
    let mut z: Vec<i64> = r
        .extrusions
        .iter()
        .map(|p| (p[2] * 1000.0).round() as i64)
        .collect();
    z.sort_unstable();
    z.dedup();
    z.len()
}

/// The XY box (min x, min y, max x, max y) of the extrusions whose x lies in `x`,
/// above the first layer (the skirt's only layer).
fn box_in(r: &Replay, x: std::ops::Range<f64>) -> [f64; 4] {
    let mut b = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    for p in r
        .extrusions
        .iter()
        .filter(|p| x.contains(&p[0]) && p[2] > 0.3)
    {
        b = [
            b[0].min(p[0]),
            b[1].min(p[1]),
            b[2].max(p[0]),
            b[3].max(p[1]),
        ];
    }
    b
}

fn assert_near_box(got: [f64; 4], want: [f64; 4], what: &str) {
    // Extrusion centres run half a line inside the outline: well within 1 mm.
    for i in 0..4 {
        assert!(
            (got[i] - want[i]).abs() <= 1.0,
            "{what}: extrusions span {got:?}, the piece is at {want:?}"
        );
    }
}

fn assert_inside(r: &Replay, lo: [f64; 3], hi: [f64; 3]) {
    assert!(!r.positions.is_empty());
    for p in &r.positions {
        for i in 0..3 {
            assert!(
                p[i] >= lo[i] - 1e-6 && p[i] <= hi[i] + 1e-6,
                "move to {p:?} leaves the build volume {lo:?}..{hi:?}"
            );
        }
    }
}

#[test]
fn a_cube_for_marlin_has_its_layers_and_temperatures_and_stays_on_the_bed() {
    let Some(exe) = prusa_slicer() else { return };
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("cube.stl");
    write_cube_stl(&stl, 20.0);
    let gcode = slice(&exe, &stl, "marlin-generic", dir.path());
    let r = replay(&gcode);
    // 20 mm of 0.2 mm layers.
    assert_eq!(layer_count(&r), 100);
    let top = r.extrusions.iter().map(|p| p[2]).fold(0.0, f64::max);
    assert!((top - 20.0).abs() < 1e-6, "top layer at {top}");
    assert_inside(&r, [0.0, 0.0, 0.0], [200.0, 200.0, 200.0]);
    // A single piece is centred on the 200 × 200 bed.
    assert_near_box(
        box_in(&r, 85.0..115.0),
        [90.0, 90.0, 110.0, 110.0],
        "the centred cube",
    );
    let job = parse_job("prusa.gcode", &gcode).unwrap();
    let has = |name: &str, s: f64| {
        job.commands
            .iter()
            .any(|c| c.name() == name && c.get('S') == Some(s))
    };
    assert!(has("M104", 210.0) && has("M109", 210.0), "nozzle 210 °C");
    assert!(has("M140", 60.0) && has("M190", 60.0), "bed 60 °C");
    // PrusaSlicer sets no temperature of its own: every one is the profile's.
    for c in &job.commands {
        if matches!(c.name().as_str(), "M104" | "M109") {
            assert!(matches!(c.get('S'), Some(210.0) | Some(0.0)), "{}", c.text);
        }
    }
    // The fan: off for the first layer, full after it.
    assert!(has("M106", 255.0), "fan at 100 %");
}

#[test]
fn every_config_key_is_the_one_prusaslicer_used() {
    let Some(exe) = prusa_slicer() else { return };
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("cube.stl");
    write_cube_stl(&stl, 10.0);
    for printer in ["marlin-generic", "makerbot-replicator-2"] {
        let profile = load(printer);
        let ini = prusa::config(&profile, &SliceSettings::for_profile(&profile));
        let gcode = slice(&exe, &stl, printer, dir.path());
        // PrusaSlicer lists the config it sliced with at the end of the G-code: a
        // misspelt key or a value it read differently shows up here.
        let footer: std::collections::HashSet<&str> =
            gcode.lines().filter_map(|l| l.strip_prefix("; ")).collect();
        let mut keys = std::collections::HashSet::new();
        for line in ini.lines().filter(|l| !l.starts_with('#')) {
            let (key, _) = line.split_once(" = ").unwrap();
            assert!(keys.insert(key), "{key} twice in the config");
            if key == "printer_technology" {
                continue; // not echoed
            }
            assert!(
                footer.contains(line) || footer.contains(line.trim_end()),
                "{printer}: PrusaSlicer did not slice with {line:?}"
            );
        }
        assert!(ini.contains("use_relative_e_distances = 0\n"));
        assert!(ini.contains("fill_density = 20%\n"));
    }
    // Our placeholders are filled in before PrusaSlicer sees the snippets.
    let mb = load("makerbot-replicator-2");
    let ini = prusa::config(&mb, &SliceSettings::for_profile(&mb));
    assert!(ini.contains("bed_shape = -142.5x-76.5,142.5x-76.5,142.5x76.5,-142.5x76.5\n"));
    assert!(ini.contains("\\nM104 S230 T0\\n") && !ini.contains("{nozzle}"));
    assert!(ini.contains("\nbed_temperature = 0\n"), "no heated bed");
}

#[test]
fn a_placed_plate_keeps_its_pieces_where_the_plate_put_them() {
    let Some(exe) = prusa_slicer() else { return };
    let dir = tempfile::tempdir().unwrap();
    let plate = dir.path().join("plate-1.3mf");
    // Off-centre and unevenly placed, so that re-centring or re-arranging shows.
    write_plate(&plate, 10.0, &[[20.0, 30.0], [150.0, 100.0]]);
    for (printer, [x0, y0]) in [
        ("marlin-generic", [0.0, 0.0]),
        ("makerbot-replicator-2", [-142.5, -76.5]),
    ] {
        let r = replay(&slice(&exe, &plate, printer, dir.path()));
        assert_eq!(layer_count(&r), 50, "{printer}");
        assert_near_box(
            box_in(&r, x0 + 19.0..x0 + 31.0),
            [x0 + 20.0, y0 + 30.0, x0 + 30.0, y0 + 40.0],
            &format!("{printer}, first cube"),
        );
        assert_near_box(
            box_in(&r, x0 + 149.0..x0 + 161.0),
            [x0 + 150.0, y0 + 100.0, x0 + 160.0, y0 + 110.0],
            &format!("{printer}, second cube"),
        );
        // Nothing printed anywhere else but the skirt around both.
        let stray = r.extrusions.iter().find(|p| {
            let (x, y) = (p[0] - x0, p[1] - y0);
            !((14.0..166.0).contains(&x) && (24.0..116.0).contains(&y))
        });
        assert!(stray.is_none(), "{printer}: extrusion at {stray:?}");
    }
}

#[test]
fn a_plate_for_a_larger_printer_or_bad_settings_are_refused_before_slicing() {
    // No PrusaSlicer needed: the plate is checked against the bed first.
    let dir = tempfile::tempdir().unwrap();
    let plate = dir.path().join("plate-1.3mf");
    // Fits a 200 mm bed, not the Replicator's 153 mm depth.
    write_plate(&plate, 10.0, &[[20.0, 30.0], [150.0, 170.0]]);
    let output = dir.path().join("out.gcode");
    let mb = load("makerbot-replicator-2");
    let e = prusa::slice(
        Path::new("/nonexistent/prusa-slicer"),
        &plate,
        &mb,
        &SliceSettings::for_profile(&mb),
        &output,
    )
    .unwrap_err();
    assert!(matches!(e, PrusaError::Input { .. }), "{e:?}");
    assert!(
        e.to_string()
            .contains("outside the MakerBot Replicator 2 bed"),
        "{e}"
    );
    assert!(!output.exists());
    // So are settings the nozzle cannot print, naming the setting.
    let mut thick = SliceSettings::for_profile(&mb);
    thick.layer_height = 0.5;
    let small = dir.path().join("small.3mf");
    write_plate(&small, 10.0, &[[20.0, 30.0]]);
    let e = prusa::slice(
        Path::new("/nonexistent/prusa-slicer"),
        &small,
        &mb,
        &thick,
        &output,
    )
    .unwrap_err();
    assert!(e.to_string().contains("layer height 0.5 mm"), "{e}");
    assert!(!output.exists());
}

#[test]
fn makerbot_gcode_encodes_as_x3g_and_stays_on_the_centred_bed() {
    let Some(exe) = prusa_slicer() else { return };
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("cube.stl");
    write_cube_stl(&stl, 20.0);
    let gcode = slice(&exe, &stl, "makerbot-replicator-2", dir.path());
    let r = replay(&gcode);
    assert_eq!(layer_count(&r), 100);
    assert_inside(&r, [-142.5, -76.5, 0.0], [142.5, 76.5, 155.0]);
    // Centred on X0 Y0, the Replicator's origin.
    assert_near_box(
        box_in(&r, -15.0..15.0),
        [-10.0, -10.0, 10.0, 10.0],
        "the centred cube",
    );
    let profile = load("makerbot-replicator-2");
    let job = parse_job("prusa.gcode", &gcode).unwrap();
    let commands = tilekit::printer::s3g::x3g::encode(&job, profile.s3g.as_ref().unwrap(), "cube")
        .unwrap_or_else(|e| panic!("the x3g encoder refused PrusaSlicer's G-code: {e}"));
    // Command 155 is a queued move: one per G1 at least for the layers.
    let moves = commands.iter().filter(|c| c[0] == 155).count();
    assert!(moves > 1000, "{moves} moves");
    // Absolute E throughout: M83 would make the encoder add E up as relative.
    assert!(!job.commands.iter().any(|c| c.name() == "M83"));
    // And the command does the same from the file.
    let gcode_path = dir.path().join("makerbot-replicator-2.gcode");
    let x3g = dir.path().join("cube.x3g");
    let out = tilekit()
        .arg("x3g")
        .arg(&gcode_path)
        .arg("-o")
        .arg(&x3g)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(std::fs::metadata(&x3g).unwrap().len() > 10_000);
}

#[test]
fn a_file_that_is_not_a_mesh_is_an_error_and_leaves_no_output() {
    let Some(exe) = prusa_slicer() else { return };
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("garbage.stl");
    std::fs::write(&bad, "this is not a mesh, only a sentence\n").unwrap();
    let output = dir.path().join("out.gcode");
    let profile = load("marlin-generic");
    let e = prusa::slice(
        &exe,
        &bad,
        &profile,
        &SliceSettings::for_profile(&profile),
        &output,
    )
    .unwrap_err();
    let message = e.to_string();
    assert!(matches!(e, PrusaError::Failed { .. }), "{e:?}");
    // PrusaSlicer's own words, naming the file.
    assert!(
        message.contains("garbage.stl") && message.contains("failed"),
        "{message}"
    );
    assert!(!output.exists());
    // Nothing half-written beside it either.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

/// A stand-in for PrusaSlicer: a shell script running `body`.
#[cfg(unix)]
fn fake_slicer(dir: &Path, body: &str) -> PathBuf {
    use std::os::unix::fs::PermissionsExt;
    let path = dir.join("fake-prusa-slicer");
    std::fs::write(&path, format!("#!/bin/sh\n{body}\n")).unwrap();
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o755)).unwrap();
    path
}

#[cfg(unix)]
#[test]
fn a_run_that_exits_0_without_gcode_is_an_error_naming_the_input() {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("cube.stl");
    write_cube_stl(&stl, 10.0);
    let profile = load("marlin-generic");
    let settings = SliceSettings::for_profile(&profile);
    let output = dir.path().join("out.gcode");
    // Exit 0, having written nothing; then a file without a single extrusion.
    let silent = fake_slicer(dir.path(), "echo 'Slicing result exported'; exit 0");
    let e = prusa::slice(&silent, &stl, &profile, &settings, &output).unwrap_err();
    assert!(matches!(e, PrusaError::NothingWritten { .. }), "{e:?}");
    let message = e.to_string();
    assert!(
        message.contains("cube.stl") && message.contains("Slicing result exported"),
        "{message}"
    );
    assert!(!output.exists());
    let empty = fake_slicer(
        dir.path(),
        // The path after --output.
        "while [ \"$1\" != --output ]; do shift; done; printf 'G28\\nG1 Z5\\n' > \"$2\"",
    );
    let e = prusa::slice(&empty, &stl, &profile, &settings, &output).unwrap_err();
    assert!(e.to_string().contains("no extruding G1"), "{e}");
    assert!(!output.exists());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[cfg(unix)]
#[test]
fn a_run_past_the_timeout_is_stopped() {
    let dir = tempfile::tempdir().unwrap();
    let stl = dir.path().join("cube.stl");
    write_cube_stl(&stl, 10.0);
    let profile = load("marlin-generic");
    let hung = fake_slicer(dir.path(), "exec sleep 60");
    let output = dir.path().join("out.gcode");
    let began = std::time::Instant::now();
    let e = prusa::slice_with_timeout(
        &hung,
        &stl,
        &profile,
        &SliceSettings::for_profile(&profile),
        &output,
        Duration::from_millis(500),
    )
    .unwrap_err();
    assert!(matches!(e, PrusaError::TimedOut { .. }), "{e:?}");
    assert!(began.elapsed() < Duration::from_secs(20));
    assert!(!output.exists());
}

#[test]
fn the_version_comes_from_prusaslicer_itself() {
    let Some(exe) = prusa_slicer() else { return };
    let v = prusa::version(&exe).unwrap();
    let mut parts = v.split(['.', '+', '-']);
    let major: u32 = parts.next().unwrap().parse().unwrap();
    let _minor: u32 = parts.next().unwrap().parse().unwrap();
    assert!(major >= 2, "{v}");
    let fake = tempfile::tempdir().unwrap();
    #[cfg(unix)]
    {
        let not_prusa = fake_slicer(fake.path(), "echo 'Usage: something else'");
        let e = prusa::version(&not_prusa).unwrap_err();
        assert!(e.to_string().contains("something else"), "{e}");
    }
}
