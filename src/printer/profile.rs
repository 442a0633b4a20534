//! Printer profiles: one TOML file per printer in `printer-profiles/`, with
//! single-parent `inherits` (DESIGN.md, "Print side"; schema in
//! `printer-profiles/README.md`).
//!
//! A profile is read as a TOML table, merged onto its parent's table (the child's
//! keys win, nested tables merge key by key), and only then turned into the typed
//! [`Profile`]. Unknown keys are refused by serde (`deny_unknown_fields`), so a typo
//! is an error that names the key instead of a setting silently ignored.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;

/// Which wire protocol the printer speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Protocol {
    /// Marlin-style G-code lines with line numbers and checksums.
    Marlin,
    /// MakerBot's binary s3g packets (x3g commands).
    S3g,
}

impl std::fmt::Display for Protocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Protocol::Marlin => "marlin",
            Protocol::S3g => "s3g",
        })
    }
}

/// A printer: what it can build and how to talk to it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Profile {
    /// Parent profile name (file stem in the same folder); its keys apply unless
    /// this file sets them.
    #[serde(default)]
    pub inherits: Option<String>,
    /// Human-readable printer name.
    pub name: String,
    /// Wire protocol: "marlin" or "s3g".
    pub protocol: Protocol,
    /// Serial speed in baud.
    pub baud: u32,
    /// Build volume [x, y, z] in mm.
    pub build_volume: [f64; 3],
    /// Where the firmware's X0 Y0 is on the bed: `"corner"` (front left, most
    /// Marlin printers) or `"center"` (MakerBot).
    #[serde(default)]
    pub bed_origin: BedOrigin,
    /// Nozzle diameter in mm.
    pub nozzle_diameter: f64,
    /// Filament diameter in mm.
    pub filament_diameter: f64,
    /// Whether the printer has a heated bed.
    pub heated_bed: bool,
    /// Clearance between mating kit surfaces, per side, in mm.
    pub clearance: f64,
    /// How far past the build volume a job's moves may reach, in mm (purge lines
    /// drawn just off the bed, a park position): `print` and `x3g` refuse moves
    /// beyond it.
    #[serde(default = "default_move_margin")]
    pub move_margin: f64,
    /// Extruders (tools T0 … T(n−1)); a job that selects another is refused.
    #[serde(default = "default_extruders")]
    pub extruders: u32,
    #[serde(default)]
    pub temperatures: Temperatures,
    #[serde(default)]
    pub speeds: Speeds,
    #[serde(default)]
    pub gcode: GcodeSnippets,
    #[serde(default)]
    pub marlin: MarlinSettings,
    /// The printability rule for kit parts ([`crate::check::PrintRule`]); each key
    /// left out takes its default from the nozzle.
    #[serde(default)]
    pub parts: PartRules,
    /// Machine constants for the x3g encoder; required when `protocol = "s3g"`.
    #[serde(default)]
    pub s3g: Option<S3gMachine>,
}

/// `[parts]`: what a printed kit part must be (issue 14's printability rule).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartRules {
    /// Narrowest width of a part, mm (default max(3, 6 × nozzle)).
    pub min_extent: Option<f64>,
    /// Least volume of a part, mm³ (default 30).
    pub min_volume: Option<f64>,
    /// Thinnest wall, mm (default 2 × nozzle).
    pub min_wall: Option<f64>,
    /// Largest fraction of a part's surface that may be thinner (default 0.01).
    pub thin_allowance: Option<f64>,
}

impl Profile {
    /// The printability rule: the profile's `[parts]` over the nozzle's defaults.
    pub fn print_rule(&self) -> crate::check::PrintRule {
        let defaults = crate::check::PrintRule::for_nozzle(self.nozzle_diameter);
        let p = &self.parts;
        crate::check::PrintRule {
            min_extent: p.min_extent.unwrap_or(defaults.min_extent),
            min_volume: p.min_volume.unwrap_or(defaults.min_volume),
            min_wall: p.min_wall.unwrap_or(defaults.min_wall),
            thin_allowance: p.thin_allowance.unwrap_or(defaults.thin_allowance),
        }
    }
}

/// Where the firmware's X0 Y0 lies on the bed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BedOrigin {
    /// The front-left corner: the bed spans 0..X, 0..Y.
    #[default]
    Corner,
    /// The middle: the bed spans −X/2..X/2, −Y/2..Y/2.
    Center,
}

fn default_move_margin() -> f64 {
    10.0
}

fn default_extruders() -> u32 {
    1
}

impl Profile {
    /// What a job sent to this printer may ask of it.
    pub fn job_limits(&self) -> super::gcode::JobLimits {
        let [x0, y0] = self.bed_min();
        let m = self.move_margin;
        let [sx, sy, sz] = self.build_volume;
        super::gcode::JobLimits {
            nozzle_max: self.temperatures.nozzle_max,
            bed_max: self.temperatures.bed_max,
            min: [x0 - m, y0 - m, -m],
            max: [x0 + sx + m, y0 + sy + m, sz + m],
            extruders: self.extruders,
        }
    }

    /// The firmware coordinates of the bed's front-left corner: plate coordinates
    /// (0..X, 0..Y) plus this are machine coordinates.
    pub fn bed_min(&self) -> [f64; 2] {
        match self.bed_origin {
            BedOrigin::Corner => [0.0, 0.0],
            BedOrigin::Center => [-self.build_volume[0] / 2.0, -self.build_volume[1] / 2.0],
        }
    }
}

/// Temperatures in °C.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Temperatures {
    /// Hot end while printing.
    pub nozzle: f64,
    /// Bed while printing (ignored without a heated bed).
    pub bed: f64,
    /// The hottest the hot end may be set to; `tilekit print` and the x3g encoder
    /// refuse a job that asks for more (default 300 °C, PTFE-lined hot ends stop
    /// near 260 °C, all-metal ones near 300 °C).
    #[serde(default = "default_nozzle_max")]
    pub nozzle_max: f64,
    /// The hottest the bed may be set to (default 120 °C).
    #[serde(default = "default_bed_max")]
    pub bed_max: f64,
}

fn default_nozzle_max() -> f64 {
    300.0
}

fn default_bed_max() -> f64 {
    120.0
}

impl Default for Temperatures {
    fn default() -> Self {
        Temperatures {
            nozzle: 210.0,
            bed: 60.0,
            nozzle_max: default_nozzle_max(),
            bed_max: default_bed_max(),
        }
    }
}

/// Speeds in mm/s.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Speeds {
    /// Printing moves.
    pub print: f64,
    /// Travel moves.
    pub travel: f64,
    /// First layer.
    pub first_layer: f64,
}

impl Default for Speeds {
    fn default() -> Self {
        Speeds {
            print: 50.0,
            travel: 120.0,
            first_layer: 20.0,
        }
    }
}

/// G-code the slicer and the print command add around a job.
#[derive(Debug, Clone, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct GcodeSnippets {
    /// Before the first layer (homing, heating, purge).
    #[serde(default)]
    pub start: String,
    /// After the last layer.
    #[serde(default)]
    pub end: String,
    /// Sent when a print is cancelled (Ctrl-C): heaters off, fan off, motors off.
    #[serde(default = "default_cancel")]
    pub cancel: String,
}

fn default_cancel() -> String {
    "M104 S0\nM140 S0\nM107\nM84\n".to_owned()
}

/// How the Marlin link is driven.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MarlinSettings {
    /// Lines sent ahead without an `ok` (the firmware's command buffer, BUFSIZE).
    pub buffer_lines: usize,
    /// Bytes the firmware's serial receive buffer holds (RX_BUFFER_SIZE).
    pub rx_buffer_bytes: usize,
    /// Seconds without any reply before re-synchronizing with M105.
    pub timeout_s: f64,
    /// Seconds to wait for the firmware after opening the port.
    pub connect_timeout_s: f64,
    /// Seconds a vanished port may take to come back before the job stops.
    pub reconnect_grace_s: f64,
    /// What the first Ctrl-C sends at once beside M108, for the firmware's
    /// emergency parser.
    #[serde(default)]
    pub emergency_stop: EmergencyStop,
}

/// `marlin.emergency_stop`: sent with M108 the moment a print is cancelled.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
pub enum EmergencyStop {
    /// Quick stop: the planned moves are dropped, the printer stays up.
    #[default]
    M410,
    /// Kill: heaters and motors off at once; the board needs a reset.
    M112,
    /// Nothing beyond M108 (a firmware without an emergency parser).
    #[serde(rename = "none")]
    Nothing,
}

impl EmergencyStop {
    /// The command, or "" for none.
    pub fn gcode(self) -> &'static str {
        match self {
            EmergencyStop::M410 => "M410",
            EmergencyStop::M112 => "M112",
            EmergencyStop::Nothing => "",
        }
    }
}

impl Default for MarlinSettings {
    fn default() -> Self {
        MarlinSettings {
            buffer_lines: 4,
            rx_buffer_bytes: 128,
            timeout_s: 10.0,
            connect_timeout_s: 10.0,
            reconnect_grace_s: 30.0,
            emergency_stop: EmergencyStop::default(),
        }
    }
}

/// One axis of a MakerBot-class machine, as the x3g encoder needs it.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct S3gAxis {
    /// Steps per mm.
    pub steps_per_mm: f64,
    /// Fastest feedrate in mm/min.
    pub max_feedrate: f64,
    /// Homing feedrate in mm/min (linear axes only).
    #[serde(default)]
    pub home_feedrate: f64,
    /// Endstop at the axis maximum (true) or minimum (false).
    #[serde(default)]
    pub endstop_max: bool,
}

/// Machine constants for x3g encoding (steps, feedrates, homing).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct S3gMachine {
    pub x: S3gAxis,
    pub y: S3gAxis,
    pub z: S3gAxis,
    /// The extruder, driven as the A axis.
    pub a: S3gAxis,
    /// Homing timeout in seconds.
    pub home_timeout_s: u16,
    /// Whether the machine has a heated build platform (M140/M190 are refused
    /// otherwise, as GPX does).
    pub heated_platform: bool,
}

/// Everything that can be wrong with a profile.
#[derive(Debug, Error)]
pub enum ProfileError {
    #[error("no printer profile named {name:?} in {dir} (known: {known})")]
    UnknownProfile {
        name: String,
        dir: PathBuf,
        known: String,
    },
    #[error("cannot read printer profile {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("printer profile {path} is not valid TOML: {message}")]
    Syntax { path: PathBuf, message: String },
    #[error("printer profile {path}: {message}")]
    Schema { path: PathBuf, message: String },
    #[error("printer profile {path} inherits {parent:?}, which does not exist in {dir}")]
    UnknownParent {
        path: PathBuf,
        parent: String,
        dir: PathBuf,
    },
    #[error("printer profiles inherit in a cycle: {chain}")]
    Cycle { chain: String },
    #[error("printer profile {path} uses protocol s3g but has no [s3g] machine table")]
    MissingS3g { path: PathBuf },
    #[error("printer profile {}{}: `{key}` = {value} is out of range: it must be {range}", .path.display(), .line.map(|l| format!(", line {l}")).unwrap_or_default())]
    OutOfRange {
        path: PathBuf,
        /// Where the key is set; None for a default.
        line: Option<usize>,
        key: String,
        value: f64,
        range: String,
    },
}

/// The folder with the bundled profiles: `$TILEKIT_PROFILES`, else
/// `printer-profiles/` beside the working directory, else the source tree's.
pub fn default_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("TILEKIT_PROFILES") {
        return PathBuf::from(dir);
    }
    let local = PathBuf::from("printer-profiles");
    if local.is_dir() {
        return local;
    }
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("printer-profiles")
}

/// Names of the profiles in `dir` (file stems of `*.toml`), sorted.
pub fn list(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| {
            let p = e.path();
            (p.extension().is_some_and(|x| x == "toml"))
                .then(|| p.file_stem().map(|s| s.to_string_lossy().into_owned()))
                .flatten()
        })
        .collect();
    names.sort();
    names
}

/// Load a profile by name (a file stem in `dir`) or by path (anything with a `/`
/// or ending in `.toml`).
pub fn load(name_or_path: &str, dir: &Path) -> Result<Profile, ProfileError> {
    let path = if name_or_path.contains('/') || name_or_path.ends_with(".toml") {
        PathBuf::from(name_or_path)
    } else {
        let path = dir.join(format!("{name_or_path}.toml"));
        if !path.is_file() {
            return Err(ProfileError::UnknownProfile {
                name: name_or_path.to_owned(),
                dir: dir.to_path_buf(),
                known: list(dir).join(", "),
            });
        }
        path
    };
    load_path(&path)
}

/// Load a profile file, following `inherits` through its folder.
pub fn load_path(path: &Path) -> Result<Profile, ProfileError> {
    let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
    let mut chain: Vec<(PathBuf, toml::Table)> = Vec::new();
    let mut seen = BTreeSet::new();
    let mut current = path.to_path_buf();
    loop {
        let key = current
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        if !seen.insert(key.clone()) {
            let mut names: Vec<String> = chain
                .iter()
                .map(|(p, _)| {
                    p.file_stem()
                        .unwrap_or_default()
                        .to_string_lossy()
                        .into_owned()
                })
                .collect();
            names.push(key);
            return Err(ProfileError::Cycle {
                chain: names.join(" → "),
            });
        }
        let table = read_table(&current)?;
        let parent = match table.get("inherits") {
            None => None,
            Some(toml::Value::String(s)) => Some(s.clone()),
            Some(other) => {
                return Err(ProfileError::Schema {
                    path: current,
                    message: format!(
                        "`inherits` must be a profile name, not {}",
                        other.type_str()
                    ),
                });
            }
        };
        chain.push((current.clone(), table));
        match parent {
            None => break,
            Some(parent) => {
                let next = dir.join(format!("{parent}.toml"));
                if !next.is_file() {
                    return Err(ProfileError::UnknownParent {
                        path: current,
                        parent,
                        dir,
                    });
                }
                current = next;
            }
        }
    }
    // Merge from the root ancestor down, so each child overrides its parent.
    let mut merged = toml::Table::new();
    for (_, table) in chain.iter().rev() {
        merge(&mut merged, table.clone());
    }
    let profile: Profile =
        Profile::deserialize(toml::Value::Table(merged)).map_err(|e| ProfileError::Schema {
            path: path.to_path_buf(),
            message: e.to_string().trim().to_owned(),
        })?;
    let p = &profile.parts;
    for (key, value, zero_ok) in [
        ("parts.min_extent", p.min_extent, false),
        ("parts.min_volume", p.min_volume, false),
        ("parts.min_wall", p.min_wall, false),
        ("parts.thin_allowance", p.thin_allowance, true),
    ] {
        if let Some(v) = value
            && (!v.is_finite() || v < 0.0 || (v == 0.0 && !zero_ok) || (zero_ok && v > 1.0))
        {
            return Err(ProfileError::Schema {
                path: path.to_path_buf(),
                message: if zero_ok {
                    format!("`{key}` must be a fraction from 0 to 1, got {v}")
                } else {
                    format!("`{key}` must be a positive number, got {v}")
                },
            });
        }
    }
    if profile.protocol == Protocol::S3g && profile.s3g.is_none() {
        return Err(ProfileError::MissingS3g {
            path: path.to_path_buf(),
        });
    }
    let files: Vec<PathBuf> = chain.iter().map(|(p, _)| p.clone()).collect();
    super::limits::check(&profile, &files)?;
    Ok(profile)
}

fn read_table(path: &Path) -> Result<toml::Table, ProfileError> {
    let text = std::fs::read_to_string(path).map_err(|source| ProfileError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    text.parse::<toml::Table>()
        .map_err(|e| ProfileError::Syntax {
            path: path.to_path_buf(),
            message: e.to_string().trim().to_owned(),
        })
}

/// Child keys override the parent's; tables merge recursively.
fn merge(base: &mut toml::Table, child: toml::Table) {
    for (key, value) in child {
        match (base.get_mut(&key), value) {
            (Some(toml::Value::Table(b)), toml::Value::Table(c)) => merge(b, c),
            (_, v) => {
                base.insert(key, v);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) {
        std::fs::write(dir.join(format!("{name}.toml")), text).unwrap();
    }

    const BASE: &str = r#"
name = "base"
protocol = "marlin"
baud = 115200
build_volume = [200.0, 200.0, 200.0]
nozzle_diameter = 0.4
filament_diameter = 1.75
heated_bed = true
clearance = 0.15
"#;

    #[test]
    fn a_child_overrides_its_parent_key_by_key() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "base", BASE);
        write(
            dir.path(),
            "child",
            "inherits = \"base\"\nname = \"child\"\n[marlin]\nbuffer_lines = 8\nrx_buffer_bytes = 256\ntimeout_s = 5.0\nconnect_timeout_s = 5.0\nreconnect_grace_s = 5.0\n",
        );
        let p = load("child", dir.path()).unwrap();
        assert_eq!(p.name, "child");
        assert_eq!(p.baud, 115200);
        assert_eq!(p.marlin.buffer_lines, 8);
    }

    #[test]
    fn unknown_keys_parents_and_cycles_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "base", &format!("{BASE}\nnozle = 0.6\n"));
        let e = load("base", dir.path()).unwrap_err().to_string();
        assert!(e.contains("nozle"), "{e}");
        write(
            dir.path(),
            "orphan",
            "inherits = \"nobody\"\nname = \"x\"\n",
        );
        let e = load("orphan", dir.path()).unwrap_err().to_string();
        assert!(e.contains("\"nobody\", which does not exist"), "{e}");
        write(dir.path(), "a", "inherits = \"b\"\n");
        write(dir.path(), "b", "inherits = \"a\"\n");
        let e = load("a", dir.path()).unwrap_err().to_string();
        assert!(e.contains("cycle: a → b → a"), "{e}");
        let e = load("missing", dir.path()).unwrap_err().to_string();
        assert!(e.contains("no printer profile named \"missing\""), "{e}");
    }

    #[test]
    fn the_parts_rule_defaults_from_the_nozzle_and_is_checked() {
        let dir = tempfile::tempdir().unwrap();
        write(dir.path(), "base", BASE);
        let rule = load("base", dir.path()).unwrap().print_rule();
        assert_eq!(rule, crate::check::PrintRule::for_nozzle(0.4));
        assert_eq!((rule.min_extent, rule.min_wall), (3.0, 0.8));
        // A 0.8 mm nozzle: 6 nozzles are wider than 3 mm; a key set overrides.
        write(
            dir.path(),
            "big",
            "inherits = \"base\"\nnozzle_diameter = 0.8\n[parts]\nmin_volume = 50.0\n",
        );
        let rule = load("big", dir.path()).unwrap().print_rule();
        assert!((rule.min_extent - 4.8).abs() < 1e-12);
        assert_eq!((rule.min_volume, rule.min_wall), (50.0, 1.6));
        for (key, value) in [
            ("min_extent", "0.0"),
            ("min_volume", "-1.0"),
            ("min_wall", "nan"),
            ("thin_allowance", "1.5"),
        ] {
            write(
                dir.path(),
                "bad",
                &format!("inherits = \"base\"\n[parts]\n{key} = {value}\n"),
            );
            let e = load("bad", dir.path()).unwrap_err().to_string();
            assert!(e.contains(&format!("parts.{key}")), "{e}");
        }
        write(
            dir.path(),
            "typo",
            "inherits = \"base\"\n[parts]\nmin_vol = 5.0\n",
        );
        let e = load("typo", dir.path()).unwrap_err().to_string();
        assert!(e.contains("min_vol"), "{e}");
    }
}
