//! Slicing a plate through PrusaSlicer's command line, the reference the built-in
//! slicer is compared against: the same [`SliceSettings`] and printer profile become
//! a PrusaSlicer `.ini` config ([`config`]), and [`slice`] runs `prusa-slicer
//! --export-gcode` on a plate 3MF (pieces kept where the plate put them) or a single
//! STL piece (centred on the bed), with a timeout, checking that G-code was written.
//!
//! Written against PrusaSlicer 2.5 (Debian's); every key in the config exists there.

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime};

use thiserror::Error;

use super::settings::{SliceSettings, expand_snippet};
use crate::printer::gcode::fmt;
use crate::printer::profile::{Profile, Protocol};

/// The environment variable naming the PrusaSlicer executable.
pub const ENV_VAR: &str = "TILEKIT_PRUSA_SLICER";

/// How long one slicing run may take before PrusaSlicer is killed.
pub const TIMEOUT: Duration = Duration::from_secs(600);

/// Lines of PrusaSlicer's own output quoted in an error.
const TAIL_LINES: usize = 6;

/// Pieces may overhang the bed by this much (mm) before a plate is refused: the
/// 3MF's text numbers round.
const BED_TOLERANCE: f64 = 0.01;

#[derive(Debug, Error)]
pub enum PrusaError {
    #[error(
        "PrusaSlicer is not installed: set {ENV_VAR} to its executable or put prusa-slicer on PATH"
    )]
    NotInstalled,
    #[error("cannot run PrusaSlicer at {exe}")]
    Start {
        exe: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{exe} --help names no PrusaSlicer version; it printed: {output}")]
    NoVersion { exe: PathBuf, output: String },
    #[error("PrusaSlicer failed on {input} ({status}): {message}")]
    Failed {
        input: PathBuf,
        status: ExitStatus,
        message: String,
    },
    #[error("PrusaSlicer wrote no G-code for {input} ({reason}); its last output: {message}")]
    NothingWritten {
        input: PathBuf,
        reason: String,
        message: String,
    },
    #[error("PrusaSlicer took more than {seconds} s on {input} and was stopped")]
    TimedOut { input: PathBuf, seconds: u64 },
    #[error("{input}: {message}")]
    Input { input: PathBuf, message: String },
    #[error("slice settings: {}", .0.join("; "))]
    Settings(Vec<String>),
    #[error("cannot {what} {path}")]
    Io {
        what: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Where PrusaSlicer is: `$TILEKIT_PRUSA_SLICER` if set, else `prusa-slicer` on PATH.
/// A variable that names nothing runnable gives `None` rather than a quiet fallback
/// to another PrusaSlicer.
pub fn find() -> Option<PathBuf> {
    match std::env::var_os(ENV_VAR) {
        Some(v) if !v.is_empty() => {
            let p = PathBuf::from(v);
            if p.components().count() > 1 {
                executable(&p).then_some(p)
            } else {
                on_path(&p)
            }
        }
        _ => on_path(Path::new("prusa-slicer")),
    }
}

fn on_path(name: &Path) -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .map(|dir| dir.join(name))
        .find(|p| executable(p))
}

fn executable(p: &Path) -> bool {
    let Ok(meta) = std::fs::metadata(p) else {
        return false;
    };
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        meta.is_file() && meta.permissions().mode() & 0o111 != 0
    }
    #[cfg(not(unix))]
    {
        meta.is_file()
    }
}

/// PrusaSlicer's version string (`2.5.0+UNKNOWN`), from the first lines of `--help`.
pub fn version(exe: &Path) -> Result<String, PrusaError> {
    let out = Command::new(exe)
        .arg("--help")
        .stdin(Stdio::null())
        .output()
        .map_err(|source| PrusaError::Start {
            exe: exe.to_path_buf(),
            source,
        })?;
    let text = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    // "PrusaSlicer-2.5.0+UNKNOWN based on Slic3r (with GUI support)"
    text.lines()
        .take(20)
        .find_map(|l| {
            let rest = &l[l.find("PrusaSlicer-")? + "PrusaSlicer-".len()..];
            let v = rest.split_whitespace().next()?;
            v.starts_with(|c: char| c.is_ascii_digit())
                .then(|| v.to_owned())
        })
        .ok_or_else(|| PrusaError::NoVersion {
            exe: exe.to_path_buf(),
            output: last_lines(&text, TAIL_LINES),
        })
}

/// PrusaSlicer's `gcode_flavor` for a profile. Marlin printers get `marlin2`. For
/// s3g the G-code goes through our x3g encoder, which wants RepRap-style commands:
/// the MakerBot flavours (`makerware`, `sailfish`) switch the fan with M126/M127 and
/// pick the tool with M135/M108, which the encoder refuses, while `marlin` (legacy)
/// writes only G0/G1, G21, G90, G92, M82, M104/M109, M106/M107, all of which it knows.
fn flavor(profile: &Profile) -> &'static str {
    match profile.protocol {
        Protocol::Marlin => "marlin2",
        Protocol::S3g => "marlin",
    }
}

/// The bed outline in firmware coordinates, as PrusaSlicer's `bed_shape`.
fn bed_shape(profile: &Profile) -> String {
    let [x0, y0] = profile.bed_min();
    let [x, y, _] = profile.build_volume;
    let (x1, y1) = (x0 + x, y0 + y);
    [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        .iter()
        .map(|&(a, b)| format!("{}x{}", fmt(a), fmt(b)))
        .collect::<Vec<_>>()
        .join(",")
}

/// A G-code snippet as one `.ini` value: PrusaSlicer reads `\n` and `\\` back, and
/// runs the text through its macro language, where `[` and `{` open placeholders;
/// `{"["}` writes a literal one.
fn gcode_value(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.trim_end().chars() {
        match c {
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\r' => {}
            '[' => out.push_str("{\"[\"}"),
            '{' => out.push_str("{\"{\"}"),
            _ => out.push(c),
        }
    }
    out
}

/// The PrusaSlicer `.ini` config text made from our profile and settings. Keys left
/// at PrusaSlicer's defaults would add work of its own (supports, brim, monotonic
/// top fill, cooling slow-downs, M73 lines), so those are set explicitly too.
pub fn config(profile: &Profile, settings: &SliceSettings) -> String {
    let s = settings;
    let width = fmt(s.line_width);
    let print = fmt(profile.speeds.print);
    let fan = fmt((s.fan.clamp(0.0, 1.0) * 100.0).round());
    let bed = if profile.heated_bed {
        fmt(profile.temperatures.bed)
    } else {
        "0".to_owned()
    };
    let nozzle = fmt(profile.temperatures.nozzle);
    let start = expand_snippet(&profile.gcode.start, profile, settings);
    let end = expand_snippet(&profile.gcode.end, profile, settings);
    let keys: Vec<(&str, String)> = vec![
        // The printer.
        ("printer_technology", "FFF".into()),
        ("gcode_flavor", flavor(profile).into()),
        ("bed_shape", bed_shape(profile)),
        ("max_print_height", fmt(profile.build_volume[2])),
        ("z_offset", "0".into()),
        ("nozzle_diameter", fmt(profile.nozzle_diameter)),
        ("filament_diameter", fmt(profile.filament_diameter)),
        ("extrusion_multiplier", "1".into()),
        ("use_relative_e_distances", "0".into()),
        ("use_firmware_retraction", "0".into()),
        ("use_volumetric_e", "0".into()),
        ("machine_limits_usage", "time_estimate_only".into()),
        ("remaining_times", "0".into()),
        ("gcode_comments", "0".into()),
        ("gcode_label_objects", "0".into()),
        ("start_gcode", gcode_value(&start)),
        ("end_gcode", gcode_value(&end)),
        // Per-filament lists: a bare empty value is a list of none, which 2.5 then
        // reads past (random "invalid custom G-code" failures); `""` is one empty.
        ("start_filament_gcode", "\"\"".into()),
        ("end_filament_gcode", "\"\"".into()),
        ("before_layer_gcode", String::new()),
        ("layer_gcode", String::new()),
        ("toolchange_gcode", String::new()),
        ("post_process", String::new()),
        ("thumbnails", String::new()),
        // Layers and extrusion widths.
        ("layer_height", fmt(s.layer_height)),
        ("first_layer_height", fmt(s.first_layer_height)),
        ("variable_layer_height", "0".into()),
        ("extrusion_width", width.clone()),
        ("first_layer_extrusion_width", width.clone()),
        ("perimeter_extrusion_width", width.clone()),
        ("external_perimeter_extrusion_width", width.clone()),
        ("infill_extrusion_width", width.clone()),
        ("solid_infill_extrusion_width", width.clone()),
        ("top_infill_extrusion_width", width.clone()),
        ("support_material_extrusion_width", width),
        // Shells and infill.
        ("perimeters", s.perimeters.to_string()),
        ("top_solid_layers", s.top_layers.to_string()),
        ("bottom_solid_layers", s.bottom_layers.to_string()),
        ("top_solid_min_thickness", "0".into()),
        ("bottom_solid_min_thickness", "0".into()),
        ("fill_density", format!("{}%", fmt(s.infill * 100.0))),
        ("fill_pattern", "rectilinear".into()),
        ("top_fill_pattern", "rectilinear".into()),
        ("bottom_fill_pattern", "rectilinear".into()),
        ("infill_every_layers", "1".into()),
        ("solid_infill_every_layers", "0".into()),
        // The built-in slicer has no "small areas solid" rule; PrusaSlicer's default
        // (70 mm²) filled most of the fence's posts solid (+31 % filament).
        ("solid_infill_below_area", "0".into()),
        ("spiral_vase", "0".into()),
        ("complete_objects", "0".into()),
        ("support_material", "0".into()),
        ("raft_layers", "0".into()),
        ("wipe_tower", "0".into()),
        ("ooze_prevention", "0".into()),
        ("ironing", "0".into()),
        // Retraction: only before travels, no lift, no wipe.
        ("retract_length", fmt(s.retract_length)),
        ("retract_speed", fmt(s.retract_speed)),
        ("deretract_speed", fmt(s.retract_speed)),
        ("retract_before_travel", fmt(s.retract_min_travel)),
        ("retract_lift", "0".into()),
        ("retract_layer_change", "0".into()),
        ("retract_restart_extra", "0".into()),
        ("wipe", "0".into()),
        // Skirt and brim.
        ("skirts", s.skirt_loops.to_string()),
        ("skirt_distance", fmt(s.skirt_distance)),
        ("skirt_height", "1".into()),
        ("draft_shield", "disabled".into()),
        ("min_skirt_length", "0".into()),
        ("brim_width", "0".into()),
        // Temperatures: the same for the first layer, so none change mid-print.
        ("temperature", nozzle.clone()),
        ("first_layer_temperature", nozzle),
        ("bed_temperature", bed.clone()),
        ("first_layer_bed_temperature", bed),
        // Speeds in mm/s, all printing moves at the profile's one print speed.
        ("perimeter_speed", print.clone()),
        ("external_perimeter_speed", print.clone()),
        ("small_perimeter_speed", print.clone()),
        ("infill_speed", print.clone()),
        ("solid_infill_speed", print.clone()),
        ("top_solid_infill_speed", print.clone()),
        ("gap_fill_speed", print.clone()),
        ("bridge_speed", print.clone()),
        ("support_material_speed", print),
        ("travel_speed", fmt(profile.speeds.travel)),
        ("travel_speed_z", "0".into()),
        ("first_layer_speed", fmt(profile.speeds.first_layer)),
        // Fan: off on the first layer, then constant; no layer-time slow-downs.
        ("cooling", "0".into()),
        ("fan_always_on", "1".into()),
        ("min_fan_speed", fan.clone()),
        ("max_fan_speed", fan.clone()),
        ("bridge_fan_speed", fan),
        ("disable_fan_first_layers", "1".into()),
        ("full_fan_speed_layer", "0".into()),
    ];
    let mut text = format!(
        "# PrusaSlicer config written by tilekit for {}\n",
        profile.name.replace('\n', " ")
    );
    for (key, value) in keys {
        text.push_str(key);
        text.push_str(" = ");
        text.push_str(&value);
        text.push('\n');
    }
    text
}

/// A temporary folder removed on drop (tempfile is only a dev-dependency).
struct TempDir(PathBuf);

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

static COUNTER: AtomicU64 = AtomicU64::new(0);

fn unique() -> String {
    format!(
        "{}.{}",
        std::process::id(),
        COUNTER.fetch_add(1, Ordering::Relaxed)
    )
}

/// Removes the temporary G-code beside the output unless it was renamed, and
/// PrusaSlicer's own `.tmp` of it, which a failed export can leave behind.
struct Pending(Option<PathBuf>);

impl Drop for Pending {
    fn drop(&mut self) {
        if let Some(p) = self.0.take() {
            let mut own = p.clone().into_os_string();
            own.push(".tmp");
            let _ = std::fs::remove_file(own);
            let _ = std::fs::remove_file(p);
        }
    }
}

/// Slice `input` (a plate 3MF in plate coordinates 0..X, 0..Y with the pieces placed,
/// or a single STL/OBJ piece, centred on the bed) to G-code at `output`. Returns the
/// seconds it took. On any failure nothing is left at `output`.
pub fn slice(
    exe: &Path,
    input: &Path,
    profile: &Profile,
    settings: &SliceSettings,
    output: &Path,
) -> Result<f64, PrusaError> {
    slice_with_timeout(exe, input, profile, settings, output, TIMEOUT)
}

/// [`slice`] with a chosen timeout.
pub fn slice_with_timeout(
    exe: &Path,
    input: &Path,
    profile: &Profile,
    settings: &SliceSettings,
    output: &Path,
    timeout: Duration,
) -> Result<f64, PrusaError> {
    let began = Instant::now();
    let problems = settings.problems(profile);
    if !problems.is_empty() {
        return Err(PrusaError::Settings(problems));
    }
    let io = |what: &'static str, path: &Path| {
        let path = path.to_path_buf();
        move |source| PrusaError::Io { what, path, source }
    };
    let input_abs = std::path::absolute(input).map_err(io("find", input))?;
    if !input_abs.is_file() {
        return Err(PrusaError::Input {
            input: input.to_path_buf(),
            message: "no such file".to_owned(),
        });
    }
    let center = placement(&input_abs, input, profile)?;

    let work = TempDir(std::env::temp_dir().join(format!("tilekit-prusa-{}", unique())));
    std::fs::create_dir(&work.0).map_err(io("create", &work.0))?;
    let ini = work.0.join("config.ini");
    std::fs::write(&ini, config(profile, settings)).map_err(io("write", &ini))?;
    let datadir = work.0.join("datadir");
    std::fs::create_dir(&datadir).map_err(io("create", &datadir))?;

    // PrusaSlicer writes beside the output; the rename below is the only way a file
    // appears at `output`, so a failed or half run leaves nothing there.
    let output_abs = std::path::absolute(output).map_err(io("find", output))?;
    let dir = output_abs
        .parent()
        .map(Path::to_path_buf)
        .unwrap_or_else(|| PathBuf::from("."));
    let name = output_abs
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".to_owned());
    let temp = dir.join(format!(".{name}.{}.prusa.gcode", unique()));
    let mut pending = Pending(Some(temp.clone()));
    let started = SystemTime::now();

    let mut cmd = Command::new(exe);
    // --datadir: no presets or settings of whoever runs this. --load: our config,
    // which outranks any config inside a 3MF. --center then --dont-arrange: move
    // the whole plate as one (or centre the piece) and keep every piece's XY, since
    // without --dont-arrange PrusaSlicer re-packs a 3MF's objects around the bed
    // centre. No --merge or --duplicate (the plate already holds every copy), one
    // input and one export per run, so the single -o is unambiguous.
    cmd.arg("--datadir")
        .arg(&datadir)
        .arg("--loglevel")
        .arg("2")
        .arg("--load")
        .arg(&ini)
        .arg("--center")
        .arg(format!("{},{}", fmt(center[0]), fmt(center[1])))
        .arg("--dont-arrange")
        .arg("--export-gcode")
        .arg("--output")
        .arg(&temp)
        .arg(&input_abs)
        .current_dir(&work.0)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped());
    let run = run_with_timeout(cmd, timeout).map_err(|source| PrusaError::Start {
        exe: exe.to_path_buf(),
        source,
    })?;
    let log = format!("{}\n{}", run.stdout, run.stderr);
    let Some(status) = run.status else {
        return Err(PrusaError::TimedOut {
            input: input.to_path_buf(),
            seconds: timeout.as_secs(),
        });
    };
    if !status.success() {
        return Err(PrusaError::Failed {
            input: input.to_path_buf(),
            status,
            message: message(&log),
        });
    }
    let nothing = |reason: String| PrusaError::NothingWritten {
        input: input.to_path_buf(),
        reason,
        message: message(&log),
    };
    let meta = std::fs::metadata(&temp).map_err(|_| nothing(format!("no {}", temp.display())))?;
    if meta.len() == 0 {
        return Err(nothing("the file is empty".to_owned()));
    }
    // Coarse file-system clocks: allow two seconds.
    if meta
        .modified()
        .is_ok_and(|m| m + Duration::from_secs(2) < started)
    {
        return Err(nothing("the file is older than this run".to_owned()));
    }
    let text = std::fs::read_to_string(&temp).map_err(io("read", &temp))?;
    if !has_extrusion(&text) {
        return Err(nothing("the file has no extruding G1 moves".to_owned()));
    }
    std::fs::rename(&temp, &output_abs).map_err(io("write", output))?;
    pending.0 = None;
    Ok(began.elapsed().as_secs_f64())
}

/// The `--center` point for `input`, in firmware coordinates. A plate 3MF keeps its
/// layout: its pieces' box centre moved by the bed's origin (and the plate refused
/// when a piece is off the bed). Anything else is one piece for the bed's middle.
fn placement(input_abs: &Path, input: &Path, profile: &Profile) -> Result<[f64; 2], PrusaError> {
    let [x0, y0] = profile.bed_min();
    let [bx, by, bz] = profile.build_volume;
    let is_3mf = input_abs
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("3mf"));
    if !is_3mf {
        return Ok([x0 + bx / 2.0, y0 + by / 2.0]);
    }
    let bad = |message: String| PrusaError::Input {
        input: input.to_path_buf(),
        message,
    };
    let mesh = crate::mesh::io::read_file(input_abs).map_err(|e| bad(e.to_string()))?;
    let bbox = mesh
        .bounding_box()
        .ok_or_else(|| bad("the plate has no pieces".to_owned()))?;
    let (lo, hi) = (bbox.min, bbox.max);
    let t = BED_TOLERANCE;
    if lo.x < -t || lo.y < -t || hi.x > bx + t || hi.y > by + t || hi.z - lo.z > bz + t {
        return Err(bad(format!(
            "its pieces span x {}..{}, y {}..{}, height {} mm, outside the {} bed of {} × {} × {} mm \
             (plate coordinates run 0..X, 0..Y; was the plate made for another printer?)",
            fmt(lo.x),
            fmt(hi.x),
            fmt(lo.y),
            fmt(hi.y),
            fmt(hi.z - lo.z),
            profile.name,
            fmt(bx),
            fmt(by),
            fmt(bz)
        )));
    }
    let c = bbox.center();
    Ok([c.x + x0, c.y + y0])
}

/// Whether the G-code has at least one G1 that moves in X or Y while extruding.
fn has_extrusion(text: &str) -> bool {
    text.lines().any(|l| {
        let code = l.split(';').next().unwrap_or("");
        let mut words = code.split_whitespace();
        words.next() == Some("G1") && {
            let rest: Vec<&str> = words.collect();
            rest.iter().any(|w| w.starts_with('E'))
                && rest
                    .iter()
                    .any(|w| w.starts_with('X') || w.starts_with('Y'))
        }
    })
}

/// PrusaSlicer's own words for a failure: its lines naming an error, then its last
/// lines (progress and trace lines left out), each once.
fn message(log: &str) -> String {
    let lines: Vec<String> = log.lines().filter_map(clean_line).collect();
    let mut picked: Vec<&str> = lines
        .iter()
        .filter(|l| l.to_ascii_lowercase().contains("error"))
        .map(String::as_str)
        .collect();
    for l in lines.iter().skip(lines.len().saturating_sub(TAIL_LINES)) {
        if !picked.contains(&l.as_str()) {
            picked.push(l);
        }
    }
    if picked.is_empty() {
        "(it printed nothing)".to_owned()
    } else {
        picked.join(" | ")
    }
}

/// One output line without the log prefix (`[time] [thread] [error]   `), or
/// `None` for noise: blank, trace/debug/info logging, `NN => step` progress.
fn clean_line(line: &str) -> Option<String> {
    let mut l = line.trim();
    let mut level = "";
    while let Some(rest) = l.strip_prefix('[') {
        let Some(end) = rest.find(']') else { break };
        level = &rest[..end];
        l = rest[end + 1..].trim_start();
    }
    if l.is_empty() || matches!(level, "trace" | "debug" | "info") {
        return None;
    }
    if let Some((n, _)) = l.split_once(" => ")
        && n.trim().parse::<u32>().is_ok()
    {
        return None;
    }
    let shown = match level {
        "error" | "warning" | "fatal" => format!("{level}: {l}"),
        _ => l.to_owned(),
    };
    Some(shown)
}

fn last_lines(text: &str, n: usize) -> String {
    let lines: Vec<&str> = text.lines().filter(|l| !l.trim().is_empty()).collect();
    lines[lines.len().saturating_sub(n)..].join(" | ")
}

/// Read a pipe to its end on a thread.
fn drain<R: Read + Send + 'static>(pipe: Option<R>) -> std::thread::JoinHandle<String> {
    std::thread::spawn(move || {
        let mut bytes = Vec::new();
        if let Some(mut p) = pipe {
            let _ = p.read_to_end(&mut bytes);
        }
        String::from_utf8_lossy(&bytes).into_owned()
    })
}

struct Run {
    /// `None` when the timeout killed it.
    status: Option<ExitStatus>,
    stdout: String,
    stderr: String,
}

/// Run `cmd`, reading both pipes on threads (a full pipe would stall it), and kill
/// it once `timeout` has passed.
fn run_with_timeout(mut cmd: Command, timeout: Duration) -> std::io::Result<Run> {
    let mut child = cmd.spawn()?;
    let out = drain(child.stdout.take());
    let err = drain(child.stderr.take());
    let deadline = Instant::now() + timeout;
    let status = loop {
        if let Some(s) = child.try_wait()? {
            break Some(s);
        }
        if Instant::now() >= deadline {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    Ok(Run {
        status,
        stdout: out.join().unwrap_or_default(),
        stderr: err.join().unwrap_or_default(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_lines_lose_prefixes_and_progress() {
        let log = "[2026-12-14 01:16:12.8] [0x7f] [trace]   Initializing\n\
                   [2026-12-14 01:16:12.8] [0x7f] [error]   stl_open: empty file: a.stl\n\
                   10 => Processing triangulated mesh\n\
                   a.stl: Loading of a model file failed.\n";
        assert_eq!(
            message(log),
            "error: stl_open: empty file: a.stl | a.stl: Loading of a model file failed."
        );
    }

    #[test]
    fn snippets_become_one_line_with_macros_escaped() {
        assert_eq!(
            gcode_value("M117 [a] {b}\nG28 \\\n"),
            "M117 {\"[\"}a] {\"{\"}b}\\nG28 \\\\"
        );
    }
}
