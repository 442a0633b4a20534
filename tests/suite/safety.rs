//! Output safety (issue 15): no command destroys a user's files. Each case runs the
//! exact command in a temporary folder and checks what must hold afterwards: the
//! user's files kept byte for byte, the error text, the exit code, and nothing
//! half-written left behind.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::time::{Duration, Instant};

use crate::printer::text;

fn tilekit_in(dir: &Path) -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_tilekit"));
    cmd.current_dir(dir);
    cmd
}

/// Run `tilekit ARGS…` in `dir`.
fn run_in(dir: &Path, args: &[&str]) -> Output {
    tilekit_in(dir).args(args).output().unwrap()
}

/// Every file under `dir` (relative path → bytes).
fn snapshot(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap().flatten() {
            let path = entry.path();
            if path.is_dir() {
                stack.push(path);
            } else {
                let bytes = std::fs::read(&path).unwrap();
                out.insert(path.strip_prefix(dir).unwrap().to_path_buf(), bytes);
            }
        }
    }
    out
}

fn fixture(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fixtures")
        .join(name)
}

fn box_stl(path: &Path) {
    let mesh = crate::common::cube(10.0);
    std::fs::write(path, crate::files::binary_stl(&mesh, b"box")).unwrap();
}

/// The command failed with exit 2, naming `needle` in its error, and left `dir`
/// exactly as `before`.
fn refused(out: &Output, needle: &str, dir: &Path, before: &BTreeMap<PathBuf, Vec<u8>>) {
    let stderr = text(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "exit code; stderr: {stderr}");
    assert!(stderr.contains(needle), "{needle:?} not in: {stderr}");
    assert_eq!(&snapshot(dir), before, "files changed; stderr: {stderr}");
}

#[test]
fn kit_force_into_the_models_folder_is_refused_and_keeps_the_model() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path().join("d");
    std::fs::create_dir(&d).unwrap();
    std::fs::copy(fixture("tower.stl"), d.join("model.stl")).unwrap();
    std::fs::write(d.join("notes.txt"), b"my notes").unwrap();
    let before = snapshot(dir.path());
    let out = run_in(dir.path(), &["kit", "d/model.stl", "-o", "d", "--force"]);
    refused(&out, "holds the input d/model.stl", dir.path(), &before);
}

#[test]
fn kit_into_dot_or_dotdot_is_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    let inner = dir.path().join("work");
    std::fs::create_dir(&inner).unwrap();
    std::fs::copy(fixture("tower.stl"), inner.join("tower.stl")).unwrap();
    std::fs::write(dir.path().join("elsewhere.txt"), b"keep").unwrap();
    let before = snapshot(dir.path());
    for (output, force) in [(".", true), (".", false), ("..", true), ("./", true)] {
        let mut cmd = tilekit_in(&inner);
        cmd.args(["kit", "tower.stl", "-o", output]);
        if force {
            cmd.arg("--force");
        }
        let started = Instant::now();
        let out = cmd.output().unwrap();
        refused(&out, "refusing to write", dir.path(), &before);
        assert!(
            started.elapsed() < Duration::from_secs(20),
            "-o {output}: refused only after the work"
        );
    }
    // An ancestor of the working folder, given by its absolute name.
    let out = tilekit_in(&inner)
        .args(["kit", "tower.stl", "--force", "-o"])
        .arg(dir.path())
        .output()
        .unwrap();
    refused(&out, "working folder", dir.path(), &before);
}

#[test]
fn force_replaces_only_a_folder_tilekit_wrote() {
    let dir = tempfile::tempdir().unwrap();
    box_stl(&dir.path().join("box.stl"));
    let plates = dir.path().join("plates");
    std::fs::create_dir(&plates).unwrap();
    std::fs::write(plates.join("notes.txt"), b"mine").unwrap();
    let before = snapshot(dir.path());
    let run = |force: bool| {
        let mut cmd = tilekit_in(dir.path());
        cmd.args(["plate", "box.stl", "-o", "plates"]);
        if force {
            cmd.arg("--force");
        }
        cmd.output().unwrap()
    };
    refused(&run(false), "pass --force", dir.path(), &before);
    refused(&run(true), "tilekit did not write it", dir.path(), &before);
    // A folder tilekit wrote is replaced with --force, and only then.
    std::fs::remove_dir_all(&plates).unwrap();
    let first = run(false);
    assert!(first.status.success(), "{}", text(&first.stderr));
    let written = snapshot(dir.path());
    refused(&run(false), "pass --force", dir.path(), &written);
    let again = run(true);
    assert!(again.status.success(), "{}", text(&again.stderr));
    assert!(plates.join(".tilekit-output").is_file());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        2,
        "box.stl and plates/, no staging left"
    );
}

#[test]
fn a_file_output_that_is_the_input_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    box_stl(&dir.path().join("same.stl"));
    let before = snapshot(dir.path());
    let out = run_in(dir.path(), &["slice", "same.stl", "-o", "same.stl"]);
    refused(&out, "is the input same.stl", dir.path(), &before);
    // Another name for the same file.
    let out = run_in(dir.path(), &["slice", "same.stl", "-o", "./same.stl"]);
    refused(&out, "is the input", dir.path(), &before);

    let sliced = run_in(dir.path(), &["slice", "same.stl", "-o", "j.gcode"]);
    assert!(sliced.status.success(), "{}", text(&sliced.stderr));
    let before = snapshot(dir.path());
    let out = run_in(
        dir.path(),
        &[
            "x3g",
            "j.gcode",
            "-o",
            "j.gcode",
            "--printer",
            "makerbot-replicator-2",
        ],
    );
    refused(&out, "is the input j.gcode", dir.path(), &before);
    let out = run_in(dir.path(), &["analyze", "same.stl", "-o", "same.stl"]);
    refused(&out, "is the input", dir.path(), &before);
}

#[test]
fn a_device_is_never_replaced_by_a_file() {
    let dir = tempfile::tempdir().unwrap();
    box_stl(&dir.path().join("box.stl"));
    let before = snapshot(dir.path());
    for args in [
        &["slice", "box.stl", "-o", "/dev/null"][..],
        &["analyze", "box.stl", "-o", "/dev/null"][..],
        &["render", "box.stl", "-o", "/dev/null"][..],
    ] {
        let out = tilekit_in(dir.path()).args(args).output().unwrap();
        refused(&out, "is a device", dir.path(), &before);
    }
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        let kind = std::fs::metadata("/dev/null").unwrap().file_type();
        assert!(kind.is_char_device(), "/dev/null is still a device");
    }
}

#[test]
fn a_makerbot_slice_whose_x3g_cannot_be_written_keeps_the_old_gcode() {
    let dir = tempfile::tempdir().unwrap();
    box_stl(&dir.path().join("box.stl"));
    std::fs::write(dir.path().join("job.gcode"), b"; the good old job\n").unwrap();
    // The .x3g's place is taken by a folder: it cannot be written.
    std::fs::create_dir(dir.path().join("job.x3g")).unwrap();
    let before = snapshot(dir.path());
    let out = run_in(
        dir.path(),
        &[
            "slice",
            "box.stl",
            "-o",
            "job.gcode",
            "--printer",
            "makerbot-replicator-2",
        ],
    );
    refused(&out, "job.x3g", dir.path(), &before);
    assert_eq!(
        std::fs::read(dir.path().join("job.gcode")).unwrap(),
        b"; the good old job\n"
    );
}

#[test]
fn a_preview_error_leaves_no_gcode() {
    let dir = tempfile::tempdir().unwrap();
    box_stl(&dir.path().join("box.stl"));
    let before = snapshot(dir.path());
    let out = run_in(
        dir.path(),
        &[
            "slice",
            "box.stl",
            "-o",
            "box.gcode",
            "--preview",
            "layer.png",
            "--preview-layer",
            "100000",
        ],
    );
    refused(&out, "--preview-layer 100000", dir.path(), &before);
}

#[test]
fn stale_staging_of_a_dead_run_is_removed_and_an_unfinished_kit_is_no_input() {
    let dir = tempfile::tempdir().unwrap();
    box_stl(&dir.path().join("box.stl"));
    // What a killed run leaves: a marked staging folder with a kit.json but no
    // check report, under a pid that no longer runs (above the kernel's pid_max).
    let stale = dir.path().join(".plates.9999999.partial");
    std::fs::create_dir(&stale).unwrap();
    std::fs::write(stale.join(".tilekit-output"), b"x").unwrap();
    std::fs::write(
        stale.join("kit.json"),
        br#"{"format": "tilekit-kit", "version": 1}"#,
    )
    .unwrap();
    let before = snapshot(dir.path());
    let out = run_in(
        dir.path(),
        &["plate", ".plates.9999999.partial", "-o", "from-partial"],
    );
    refused(&out, "not a finished kit", dir.path(), &before);
    let out = run_in(dir.path(), &["plate", "box.stl", "-o", "plates"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(!stale.exists(), "the dead run's staging folder is removed");
}

/// Run `tilekit ARGS…` in `dir`, send it SIGINT after `delay`, and check that it
/// exited 130 saying so and left `dir` as it was (`files` entries in all).
#[cfg(unix)]
fn interrupt_after(dir: &Path, args: &[&str], delay: Duration, files: usize) {
    let before = snapshot(dir);
    let child = tilekit_in(dir)
        .args(args)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(delay);
    // SAFETY: signalling our own child by its pid.
    unsafe {
        libc::kill(child.id() as libc::pid_t, libc::SIGINT);
    }
    let out = child.wait_with_output().unwrap();
    let stderr = text(&out.stderr);
    assert!(
        !out.status.success(),
        "`{}` finished within {delay:?}; interrupt it earlier",
        args.join(" ")
    );
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted, nothing written"), "{stderr}");
    assert_eq!(snapshot(dir), before, "changed after {delay:?}");
    assert_eq!(std::fs::read_dir(dir).unwrap().count(), files);
}

/// Send SIGINT to a kit run after `delay`; the run must exit 130 saying so, and
/// leave nothing but the user's own files.
#[cfg(unix)]
fn interrupt_kit_after(delay: Duration) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixture("tower.stl"), dir.path().join("tower.stl")).unwrap();
    std::fs::write(dir.path().join("notes.txt"), b"mine").unwrap();
    interrupt_after(
        dir.path(),
        &["kit", "tower.stl", "-o", "kit", "--quiet"],
        delay,
        2,
    );
}

#[cfg(unix)]
#[test]
fn an_interrupted_kit_leaves_only_the_users_files() {
    // At load, in the analysis, and in the simplify or blocks stage (the tower's
    // kit takes about 4 s in a release build when the machine is idle: analysis
    // to 1.4 s, simplify to 2 s, then blocks).
    for ms in [300, 1000, 2500] {
        interrupt_kit_after(Duration::from_millis(ms));
    }
}

/// Send SIGINT to `tilekit slice` after `delay`, with an earlier G-code in place:
/// the run must exit 130 saying so, and leave the folder as it was, the old G-code
/// included.
#[cfg(unix)]
fn interrupt_slice_after(delay: Duration) {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(fixture("house.stl"), dir.path().join("house.stl")).unwrap();
    std::fs::write(
        dir.path().join("house.gcode"),
        b"; the user's earlier slice\n",
    )
    .unwrap();
    // Fine layers and solid infill: about 10 s in the test build.
    interrupt_after(
        dir.path(),
        &[
            "slice",
            "house.stl",
            "-o",
            "house.gcode",
            "--layer-height",
            "0.05",
            "--infill",
            "1",
        ],
        delay,
        2,
    );
}

#[cfg(unix)]
#[test]
fn an_interrupted_slice_keeps_the_earlier_gcode() {
    // At load, and while the layers are planned.
    for ms in [150, 2500] {
        interrupt_slice_after(Duration::from_millis(ms));
    }
}

// ---- Printer profiles: every number checked when loaded --------------------------

/// The bundled generic Marlin profile as a TOML table (no `inherits`).
fn generic_table() -> toml::Table {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("printer-profiles/marlin-generic.toml");
    std::fs::read_to_string(path).unwrap().parse().unwrap()
}

/// Set `key` (dotted: `speeds.print`) in `table`.
fn set(table: &mut toml::Table, key: &str, value: toml::Value) {
    match key.split_once('.') {
        Some((head, rest)) => {
            let inner = table
                .entry(head.to_owned())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()));
            set(inner.as_table_mut().unwrap(), rest, value);
        }
        None => {
            table.insert(key.to_owned(), value);
        }
    }
}

/// Float keys with their allowed range (inclusive; `above`: the low end excluded).
const FLOAT_KEYS: &[(&str, f64, f64, bool)] = &[
    ("nozzle_diameter", 0.1, 2.0, false),
    ("filament_diameter", 1.0, 3.5, false),
    ("clearance", 0.0, 2.0, false),
    ("temperatures.nozzle", 0.0, 300.0, false),
    ("temperatures.bed", 0.0, 120.0, false),
    ("speeds.print", 0.0, 1000.0, true),
    ("speeds.travel", 0.0, 1000.0, true),
    ("speeds.first_layer", 0.0, 1000.0, true),
    ("marlin.timeout_s", 0.0, 3600.0, true),
    ("marlin.connect_timeout_s", 0.0, 3600.0, true),
    ("marlin.reconnect_grace_s", 0.0, 3600.0, false),
];

fn load_table(
    dir: &Path,
    table: &toml::Table,
) -> Result<tilekit::printer::profile::Profile, String> {
    let path = dir.join("p.toml");
    std::fs::write(&path, toml::to_string(table).unwrap()).unwrap();
    tilekit::printer::profile::load_path(&path).map_err(|e| e.to_string())
}

/// Random out-of-range values for every float key: loading fails and the message
/// names the key, the value's file and line, and the range.
#[test]
fn a_profile_number_out_of_range_is_refused_naming_the_key() {
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};
    let dir = tempfile::tempdir().unwrap();
    let mut rng = StdRng::seed_from_u64(15);
    for &(key, min, max, above) in FLOAT_KEYS {
        let mut bad = vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e308, -1.0];
        bad.push(max * rng.random_range(1.01..1e6));
        bad.push(min - rng.random_range(0.001..10.0));
        if above {
            bad.push(min);
        }
        for value in bad {
            let mut table = generic_table();
            set(&mut table, key, toml::Value::Float(value));
            let error = load_table(dir.path(), &table)
                .err()
                .unwrap_or_else(|| panic!("{key} = {value} loaded"));
            assert!(
                error.contains(&format!("`{key}`")),
                "{key} = {value}: {error}"
            );
            assert!(
                error.contains("line "),
                "{key} = {value}: no line in {error}"
            );
            assert!(error.contains("must be"), "{key} = {value}: {error}");
        }
    }
    for (key, value) in [
        ("baud", 0),
        ("marlin.buffer_lines", 0),
        ("marlin.rx_buffer_bytes", 16),
    ] {
        let mut table = generic_table();
        set(&mut table, key, toml::Value::Integer(value));
        let error = load_table(dir.path(), &table).unwrap_err();
        assert!(
            error.contains(&format!("`{key}`")),
            "{key} = {value}: {error}"
        );
    }
    let mut table = generic_table();
    set(
        &mut table,
        "build_volume",
        toml::Value::Array(vec![
            toml::Value::Float(200.0),
            toml::Value::Float(0.0),
            toml::Value::Float(200.0),
        ]),
    );
    let error = load_table(dir.path(), &table).unwrap_err();
    assert!(error.contains("`build_volume[1]`"), "{error}");
    // A value under the limit the profile itself sets.
    let mut table = generic_table();
    set(
        &mut table,
        "temperatures.nozzle_max",
        toml::Value::Float(250.0),
    );
    set(&mut table, "temperatures.nozzle", toml::Value::Float(260.0));
    let error = load_table(dir.path(), &table).unwrap_err();
    assert!(error.contains("nozzle_max = 250"), "{error}");
}

/// Random in-range profiles load, and the built-in slicer's G-code for a cube with
/// them holds only finite numbers (the parser refuses `inf` and `NaN`).
#[test]
fn every_gcode_number_is_finite_for_in_range_profiles() {
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};
    let dir = tempfile::tempdir().unwrap();
    let mut rng = StdRng::seed_from_u64(16);
    let cube = crate::common::cube(8.0).translated(glam::DVec3::new(96.0, 96.0, 0.0));
    let mut checked = 0;
    for case in 0..12 {
        let mut table = generic_table();
        for &(key, min, max, above) in FLOAT_KEYS {
            let low = if above { min + (max - min) * 1e-3 } else { min };
            // Speeds and timeouts near their ends too, not only in the middle.
            let value = match rng.random_range(0..4) {
                0 => low,
                1 => max,
                _ => rng.random_range(low..=max),
            };
            set(&mut table, key, toml::Value::Float(value));
        }
        let profile = load_table(dir.path(), &table).unwrap_or_else(|e| panic!("case {case}: {e}"));
        let mut settings = tilekit::slice::settings::SliceSettings::for_profile(&profile);
        settings.layer_height = (0.5 * profile.nozzle_diameter).max(0.01);
        settings.first_layer_height = settings.layer_height;
        let sliced = tilekit::slice::slice_plate(
            std::slice::from_ref(&cube),
            &profile,
            &settings,
            "cube",
            &|_, _| {},
        );
        let Ok(sliced) = sliced else {
            // A cube too small for a 2 mm nozzle is refused with a reason, not garbage.
            continue;
        };
        checked += 1;
        let job = tilekit::printer::gcode::parse_job("cube.gcode", &sliced.gcode)
            .unwrap_or_else(|e| panic!("case {case}: {e}"));
        for c in &job.commands {
            for (letter, value) in &c.words {
                assert!(
                    value.is_none_or(f64::is_finite),
                    "case {case}: {letter}{value:?} in {}",
                    c.text
                );
            }
        }
    }
    assert!(
        checked >= 6,
        "only {checked} of 12 random profiles sliced the cube"
    );
}

// ---- Inputs that expand: 3MF components and build items, many bodies ------------

fn write_3mf(path: &Path, resources: &str, build: &str) {
    let model = format!(
        "<?xml version=\"1.0\"?>\n<model unit=\"millimeter\" xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\">\n<resources>\n{resources}</resources>\n<build>\n{build}</build>\n</model>\n"
    );
    std::fs::write(path, crate::files::threemf(&model)).unwrap();
}

/// A 1 KB 3MF whose objects double at each of 24 levels (2^24 instances of a cube):
/// refused from the counts before anything is expanded.
#[test]
fn a_3mf_that_doubles_at_every_level_is_refused_before_expanding() {
    let dir = tempfile::tempdir().unwrap();
    let mut resources = crate::files::object_xml(1, &crate::common::cube(1.0));
    for id in 2..=25 {
        resources += &format!(
            "<object id=\"{id}\" type=\"model\"><components><component objectid=\"{p}\"/>\
             <component objectid=\"{p}\" transform=\"1 0 0 0 1 0 0 0 1 0 0 {z}\"/></components></object>\n",
            p = id - 1,
            z = 1u64 << id
        );
    }
    let path = dir.path().join("double.3mf");
    write_3mf(&path, &resources, "<item objectid=\"25\"/>\n");
    let out = run_in(dir.path(), &["inspect", "double.3mf"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("expands to 201326592 triangles in 33554431 object instances"),
        "{}",
        text(&out.stderr)
    );
}

/// 20 000 build items of one cube: every one is a body of its own, and an error
/// after them still names its line (the line counter runs on, it does not restart).
#[test]
fn a_3mf_with_many_build_items_loads_every_body_and_counts_lines() {
    let dir = tempfile::tempdir().unwrap();
    let resources = crate::files::object_xml(1, &crate::common::cube(1.0));
    let items: String = (0..20_000)
        .map(|i| {
            format!(
                "<item objectid=\"1\" transform=\"1 0 0 0 1 0 0 0 1 {} {} 0\"/>\n",
                2 * (i % 200),
                2 * (i / 200)
            )
        })
        .collect();
    let path = dir.path().join("items.3mf");
    write_3mf(&path, &resources, &items);
    let out = run_in(dir.path(), &["inspect", "items.3mf", "--json"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let info: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(info["triangles"], 240_000, "{info}");
    assert_eq!(
        info["bodies"].as_array().map(Vec::len),
        Some(20_000),
        "{info}"
    );
    // An unknown object after all of them: the error names its line.
    let bad = format!("{items}<item objectid=\"7\"/>\n");
    write_3mf(&path, &resources, &bad);
    let out = run_in(dir.path(), &["inspect", "items.3mf"]);
    let stderr = text(&out.stderr);
    let resource_lines = resources.lines().count();
    // XML declaration, <model>, <resources>, the object, </resources>, <build>, items.
    let line = 3 + resource_lines + 2 + 20_000 + 1;
    assert!(
        stderr.contains(&format!("line {line}")),
        "line {line} in {stderr}"
    );
}

/// Numbers that asked for absurd work are refused at once, naming the setting
/// (issue 15: `plate --spares 2147483648` aborted on allocation, `slice
/// --layer-height 1e-6` and `--skirt 1000000` ran).
#[test]
fn absurd_numbers_are_refused_before_any_work() {
    let dir = tempfile::tempdir().unwrap();
    box_stl(&dir.path().join("box.stl"));
    let before = snapshot(dir.path());
    for (args, needle) in [
        (
            &["plate", "box.stl", "-o", "plates", "--spares", "2147483648"][..],
            "--spares 2147483648",
        ),
        (
            &[
                "slice",
                "box.stl",
                "-o",
                "box.gcode",
                "--layer-height",
                "1e-6",
            ][..],
            "layer height",
        ),
        (
            &["slice", "box.stl", "-o", "box.gcode", "--skirt", "1000000"][..],
            "skirt loops 1000000 must be at most 100",
        ),
        (
            &[
                "render",
                "box.stl",
                "-o",
                "box.png",
                "--azimuth",
                "inf",
                "--elevation",
                "30",
            ][..],
            "--azimuth inf",
        ),
    ] {
        let out = tilekit_in(dir.path()).args(args).output().unwrap();
        refused(&out, needle, dir.path(), &before);
    }
}

/// Components chained 10 000 deep: refused at the nesting limit, naming it.
#[test]
fn a_3mf_nested_ten_thousand_deep_is_refused_at_the_limit() {
    let dir = tempfile::tempdir().unwrap();
    let mut resources = crate::files::object_xml(1, &crate::common::cube(1.0));
    for id in 2..=10_001 {
        resources += &format!(
            "<object id=\"{id}\" type=\"model\"><components><component objectid=\"{}\"/></components></object>\n",
            id - 1
        );
    }
    write_3mf(
        &dir.path().join("chain.3mf"),
        &resources,
        "<item objectid=\"10001\"/>\n",
    );
    let out = run_in(dir.path(), &["inspect", "chain.3mf"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(
        text(&out.stderr).contains("nested more than 256 levels deep"),
        "{}",
        text(&out.stderr)
    );
}
