//! G-code jobs as the printer link sees them: comments and blank lines stripped,
//! every command checked, the machine state (position, temperatures, modes) after
//! any command, and an estimate of each command's duration from its own moves.
//!
//! Both protocols read jobs through this module: Marlin sends the cleaned text, the
//! x3g encoder turns the parsed words into s3g commands.

use std::path::{Path, PathBuf};

use thiserror::Error;

/// One command of a job.
#[derive(Debug, Clone, PartialEq)]
pub struct Command {
    /// 1-based line in the source file.
    pub line: usize,
    /// The command as sent: comment removed, surrounding space trimmed.
    pub text: String,
    /// Letter, value pairs in order (`G1 X10 F3000` → G 1, X 10, F 3000). A letter
    /// without a number (`G28 X`) has value `None`.
    pub words: Vec<(char, Option<f64>)>,
}

impl Command {
    /// The value of the first word with this letter, if it has one.
    pub fn get(&self, letter: char) -> Option<f64> {
        self.words
            .iter()
            .find(|(l, _)| *l == letter)
            .and_then(|(_, v)| *v)
    }

    /// Whether a word with this letter is present (with or without a value).
    pub fn has(&self, letter: char) -> bool {
        self.words.iter().any(|(l, _)| *l == letter)
    }

    /// The command word, e.g. `("G", 1.0)` or `("M", 104.0)`; `T` tool changes too.
    pub fn code(&self) -> (char, f64) {
        let (l, v) = self.words[0];
        (l, v.unwrap_or(0.0))
    }

    /// `G1`, `M104`, `M862.3`: the command word as text.
    pub fn name(&self) -> String {
        let (l, v) = self.code();
        if v.fract() == 0.0 {
            format!("{l}{}", v as i64)
        } else {
            format!("{l}{v}")
        }
    }
}

/// A parsed job: its commands and where they came from.
#[derive(Debug, Clone)]
pub struct Job {
    pub path: Option<PathBuf>,
    pub commands: Vec<Command>,
    /// Estimated seconds from the start to the end of each command.
    pub cumulative_seconds: Vec<f64>,
}

/// One bad line.
#[derive(Debug, Clone, PartialEq)]
pub struct LineFault {
    pub line: usize,
    pub text: String,
    pub problem: String,
}

#[derive(Debug, Error)]
pub enum GcodeError {
    #[error("cannot read {path}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} is not G-code: {reason}")]
    NotGcode { path: String, reason: String },
    #[error("{path}: {count} bad line(s), nothing was sent:{}", list_faults(.faults))]
    BadLines {
        path: String,
        count: usize,
        /// The first few faults, in file order.
        faults: Vec<LineFault>,
    },
}

fn list_faults(faults: &[LineFault]) -> String {
    faults
        .iter()
        .map(|f| format!("\n  line {}: {} ({:?})", f.line, f.problem, f.text))
        .collect()
}

/// G and M codes tilekit knows and passes on. Anything else is refused before a
/// byte is sent, so a typo cannot stop a print half-way.
const KNOWN_G: &[f64] = &[
    0.0, 1.0, 2.0, 3.0, 4.0, 10.0, 11.0, 20.0, 21.0, 28.0, 29.0, 80.0, 90.0, 91.0, 92.0, 161.0,
    162.0,
];
const KNOWN_M: &[f64] = &[
    0.0, 1.0, 17.0, 18.0, 73.0, 82.0, 83.0, 84.0, 104.0, 105.0, 106.0, 107.0, 108.0, 109.0, 110.0,
    114.0, 115.0, 117.0, 118.0, 126.0, 127.0, 132.0, 133.0, 134.0, 135.0, 140.0, 155.0, 190.0,
    201.0, 202.0, 203.0, 204.0, 205.0, 206.0, 207.0, 220.0, 221.0, 400.0, 486.0, 500.0, 501.0,
    502.0, 503.0, 900.0, 907.0,
];
/// Commands whose parameters may be bare letters: G28 X (home X), G29's flags,
/// MakerBot's G161/G162 X Y (home to min/max) and M132 X Y (recall home offsets),
/// M17/M18/M84 X (motors on/off).
const BARE_G: &[f64] = &[28.0, 29.0, 161.0, 162.0];
const BARE_M: &[f64] = &[17.0, 18.0, 84.0, 132.0];
/// Prusa's dotted checks (M862.1 nozzle, M862.3 model, …) pass through as a family.
const KNOWN_M_FAMILIES: &[f64] = &[862.0];
/// Commands whose rest of line is free text (messages), not words.
const TEXT_COMMANDS: &[f64] = &[117.0, 118.0];

/// Strip a comment (`;` to the end, `( … )` in line) and surrounding space.
pub fn strip_comment(raw: &str) -> String {
    let mut out = String::with_capacity(raw.len());
    let mut depth = 0usize;
    for c in raw.chars() {
        match c {
            ';' if depth == 0 => break,
            '(' => depth += 1,
            ')' if depth > 0 => depth -= 1,
            _ if depth == 0 => out.push(c),
            _ => {}
        }
    }
    out.trim().to_owned()
}

/// Parse one cleaned, non-empty command.
pub fn parse_command(line: usize, text: &str) -> Result<Command, LineFault> {
    let fault = |problem: String| LineFault {
        line,
        text: text.to_owned(),
        problem,
    };
    let bytes = text.as_bytes();
    // The character (not the byte) at byte `i`, and its column in characters.
    let unexpected = |i: usize| {
        let c = text[i..].chars().next().unwrap_or('?');
        let column = text[..i].chars().count() + 1;
        fault(format!("unexpected character {c:?} at column {column}"))
    };
    let mut words = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        let c = bytes[i] as char;
        if c.is_ascii_whitespace() {
            i += 1;
            continue;
        }
        if !c.is_ascii_alphabetic() {
            return Err(unexpected(i));
        }
        let letter = c.to_ascii_uppercase();
        i += 1;
        let start = i;
        // Rust prints infinity and NaN as `inf` and `NaN`: `Einf` would otherwise
        // read as the words E, I, N and F, and reach the printer.
        let rest = text[start..].to_ascii_lowercase();
        if rest.starts_with("inf") || rest.starts_with("nan") {
            return Err(fault(format!(
                "{letter} has no finite number ({:?})",
                &text[start..(start + 3).min(text.len())]
            )));
        }
        while i < bytes.len() && matches!(bytes[i], b'0'..=b'9' | b'.' | b'-' | b'+') {
            i += 1;
        }
        let number = &text[start..i];
        let value = if number.is_empty() {
            None
        } else {
            match number.parse::<f64>() {
                Ok(v) if v.is_finite() => Some(v),
                _ => return Err(fault(format!("malformed number {number:?} after {letter}"))),
            }
        };
        if i < bytes.len() && !(bytes[i] as char).is_ascii_whitespace() {
            let next = bytes[i] as char;
            if !next.is_ascii_alphabetic() {
                return Err(unexpected(i));
            }
        }
        words.push((letter, value));
        // A message command takes the rest of the line as text.
        if words.len() == 1 && letter == 'M' && value.is_some_and(|v| TEXT_COMMANDS.contains(&v)) {
            break;
        }
    }
    let Some(&(letter, value)) = words.first() else {
        return Err(fault("empty command".to_owned()));
    };
    match (letter, value) {
        ('G', Some(v)) if KNOWN_G.contains(&v) => {}
        ('M', Some(v)) if KNOWN_M.contains(&v) || KNOWN_M_FAMILIES.contains(&v.trunc()) => {}
        ('T', Some(v)) if v >= 0.0 && v.fract() == 0.0 => {}
        ('G' | 'M', Some(v)) => {
            return Err(fault(format!("unknown command {letter}{v}")));
        }
        ('G' | 'M' | 'T', None) => {
            return Err(fault(format!("{letter} without a number")));
        }
        _ => {
            return Err(fault(format!(
                "a command starts with G, M or T, not {letter:?}"
            )));
        }
    }
    // `G1 X` or `G1 X1O` (a letter O for a zero): a parameter without a number is
    // an axis flag only where the command takes flags (home these axes, disable
    // these motors); anywhere else Marlin reads it as 0 and moves there.
    let takes_flags = match (letter, value) {
        ('G', Some(v)) => BARE_G.contains(&v),
        ('M', Some(v)) => BARE_M.contains(&v),
        _ => false,
    };
    if !takes_flags && let Some((bare, _)) = words[1..].iter().find(|(_, v)| v.is_none()) {
        return Err(fault(format!("{bare} has no number")));
    }
    Ok(Command {
        line,
        text: text.to_owned(),
        words,
    })
}

/// At most this many bad lines are listed in an error.
const FAULTS_SHOWN: usize = 10;

/// Parse a job from text. `name` is used in messages.
pub fn parse_job(name: &str, text: &str) -> Result<Job, GcodeError> {
    // A byte-order mark (Windows editors write one) is not part of the first line.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text.contains('\0') {
        return Err(GcodeError::NotGcode {
            path: name.to_owned(),
            reason: "it contains NUL bytes (a binary file?)".to_owned(),
        });
    }
    let mut commands = Vec::new();
    let mut faults = Vec::new();
    let mut count = 0usize;
    for (i, raw) in text.lines().enumerate() {
        let cleaned = strip_comment(raw);
        if cleaned.is_empty() {
            continue;
        }
        match parse_command(i + 1, &cleaned) {
            Ok(c) => commands.push(c),
            Err(f) => {
                count += 1;
                if faults.len() < FAULTS_SHOWN {
                    faults.push(f);
                }
            }
        }
    }
    if commands.is_empty() && count > 0 {
        return Err(GcodeError::NotGcode {
            path: name.to_owned(),
            reason: format!(
                "none of its {count} non-comment lines is a G-code command (first: line {}: {})",
                faults[0].line, faults[0].problem
            ),
        });
    }
    if count > 0 {
        return Err(GcodeError::BadLines {
            path: name.to_owned(),
            count,
            faults,
        });
    }
    if commands.is_empty() {
        return Err(GcodeError::NotGcode {
            path: name.to_owned(),
            reason: "it holds no commands: an empty job prints nothing".to_owned(),
        });
    }
    let cumulative_seconds = estimate_times(&commands);
    Ok(Job {
        path: None,
        commands,
        cumulative_seconds,
    })
}

/// What a job may ask of a printer (from its profile: [`super::profile::Profile::job_limits`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JobLimits {
    /// Highest hot-end and bed temperatures, °C.
    pub nozzle_max: f64,
    pub bed_max: f64,
    /// The build volume in machine coordinates, widened by the profile's margin.
    pub min: [f64; 3],
    pub max: [f64; 3],
    /// Tools T0 … T(extruders − 1).
    pub extruders: u32,
}

/// Refuse a job that asks what the printer cannot do, before anything is sent or
/// encoded: the hot end above `nozzle_max` or the bed above `bed_max` (or either
/// below 0: `M104 S99999` would otherwise go out as 65 535 °C in x3g), a tool it
/// does not have, or a move outside the build volume and its margin.
///
/// Moves are checked per axis where the job's coordinates are the machine's: once
/// the axis is homed or moved to an absolute position, and until a `G92` sets it
/// (a job that redefines its coordinates is not second-guessed). A move relative to
/// an unknown start is not checked either, nor are arcs (G2/G3: tilekit's slicer
/// writes none).
pub fn check_job(job: &Job, name: &str, limits: &JobLimits) -> Result<(), GcodeError> {
    let mut faults = Vec::new();
    let mut count = 0;
    let mut fault = |c: &Command, problem: String| {
        count += 1;
        if faults.len() < FAULTS_SHOWN {
            faults.push(LineFault {
                line: c.line,
                text: c.text.clone(),
                problem,
            });
        }
    };
    let mut state = MachineState::default();
    const AXES: [char; 3] = ['X', 'Y', 'Z'];
    let mut known = [false; 3];
    let mut shifted = [false; 3];
    for c in &job.commands {
        let (letter, code) = c.code();
        let heater = match (letter, code) {
            ('M', 104.0) | ('M', 109.0) => Some(("hot end", limits.nozzle_max)),
            ('M', 140.0) | ('M', 190.0) => Some(("bed", limits.bed_max)),
            _ => None,
        };
        if let Some((what, limit)) = heater {
            for word in ['S', 'R'] {
                if let Some(t) = c.get(word)
                    && !(0.0..=limit).contains(&t)
                {
                    fault(
                        c,
                        format!(
                            "{t} °C for the {what} is outside 0 to {limit} °C, the printer profile's limit"
                        ),
                    );
                }
            }
        }
        let tool = match (letter, code) {
            ('T', t) => Some(t),
            ('M', 104.0 | 109.0 | 106.0 | 107.0) => c.get('T'),
            _ => None,
        };
        if let Some(t) = tool
            && t >= limits.extruders as f64
        {
            fault(
                c,
                format!(
                    "tool T{t} does not exist: the printer profile has {} extruder{} (T0{})",
                    limits.extruders,
                    if limits.extruders == 1 { "" } else { "s" },
                    if limits.extruders > 1 {
                        format!(" … T{}", limits.extruders - 1)
                    } else {
                        String::new()
                    }
                ),
            );
        }
        state.apply(c);
        let after = [state.x, state.y, state.z];
        match (letter, code as i64) {
            ('G', 0 | 1) => {
                for (k, axis) in AXES.into_iter().enumerate() {
                    if c.has(axis) && state.absolute {
                        known[k] = true;
                    }
                    if c.has(axis) && known[k] && !shifted[k] {
                        let v = after[k];
                        if !(limits.min[k]..=limits.max[k]).contains(&v) {
                            fault(
                                c,
                                format!(
                                    "{axis} moves to {} mm, outside the build volume ({} to {} mm with the profile's margin)",
                                    fmt(v),
                                    fmt(limits.min[k]),
                                    fmt(limits.max[k])
                                ),
                            );
                        }
                    }
                }
            }
            ('G', 28 | 161 | 162) => {
                let all = !AXES.iter().any(|&a| c.has(a));
                for (k, axis) in AXES.into_iter().enumerate() {
                    if all || c.has(axis) {
                        // MakerBot's G161/G162 home to an end stop whose position the
                        // job then declares with G92; Marlin's G28 puts the axis at 0.
                        known[k] = code as i64 == 28;
                    }
                }
            }
            ('G', 92) => {
                let all = !AXES.iter().any(|&a| c.has(a)) && !c.has('E');
                for (k, axis) in AXES.into_iter().enumerate() {
                    if all || c.has(axis) {
                        shifted[k] = true;
                    }
                }
            }
            _ => {}
        }
    }
    if count > 0 {
        return Err(GcodeError::BadLines {
            path: name.to_owned(),
            count,
            faults,
        });
    }
    Ok(())
}

/// Read and parse a job file.
pub fn read_job(path: &Path) -> Result<Job, GcodeError> {
    let bytes = std::fs::read(path).map_err(|source| GcodeError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let name = path.display().to_string();
    let text = String::from_utf8(bytes).map_err(|e| GcodeError::NotGcode {
        path: name.clone(),
        reason: format!(
            "it is not text (invalid UTF-8 at byte {})",
            e.utf8_error().valid_up_to()
        ),
    })?;
    let mut job = parse_job(&name, &text)?;
    job.path = Some(path.to_path_buf());
    Ok(job)
}

/// The machine state a job has built up: what a resumed print must restore.
#[derive(Debug, Clone, PartialEq)]
pub struct MachineState {
    /// Logical position (after G92 offsets), mm; E in mm of filament.
    pub x: f64,
    pub y: f64,
    pub z: f64,
    pub e: f64,
    /// Feedrate in mm/min.
    pub feedrate: f64,
    pub absolute: bool,
    pub absolute_e: bool,
    pub nozzle: f64,
    pub bed: f64,
    /// Fan PWM 0–255.
    pub fan: f64,
    /// Whether any homing command has run.
    pub homed: bool,
}

impl Default for MachineState {
    fn default() -> Self {
        MachineState {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            e: 0.0,
            feedrate: 1500.0,
            absolute: true,
            absolute_e: true,
            nozzle: 0.0,
            bed: 0.0,
            fan: 0.0,
            homed: false,
        }
    }
}

impl MachineState {
    /// Apply one command; returns the estimated seconds it takes.
    pub fn apply(&mut self, c: &Command) -> f64 {
        let (letter, code) = c.code();
        match (letter, code as i64) {
            ('G', 0 | 1) => {
                if let Some(f) = c.get('F')
                    && f > 0.0
                {
                    self.feedrate = f;
                }
                let target = |cur: f64, v: Option<f64>, abs: bool| match v {
                    Some(v) if abs => v,
                    Some(v) => cur + v,
                    None => cur,
                };
                let (nx, ny, nz) = (
                    target(self.x, c.get('X'), self.absolute),
                    target(self.y, c.get('Y'), self.absolute),
                    target(self.z, c.get('Z'), self.absolute),
                );
                let ne = target(self.e, c.get('E'), self.absolute && self.absolute_e);
                let d =
                    ((nx - self.x).powi(2) + (ny - self.y).powi(2) + (nz - self.z).powi(2)).sqrt();
                let d = if d > 0.0 { d } else { (ne - self.e).abs() };
                (self.x, self.y, self.z, self.e) = (nx, ny, nz, ne);
                d / (self.feedrate / 60.0)
            }
            ('G', 4) => c
                .get('P')
                .map(|ms| ms / 1000.0)
                .or(c.get('S'))
                .unwrap_or(0.0),
            ('G', 28 | 161 | 162) => {
                self.homed = true;
                for (axis, value) in [('X', &mut self.x), ('Y', &mut self.y), ('Z', &mut self.z)] {
                    if !(c.has('X') || c.has('Y') || c.has('Z')) || c.has(axis) {
                        *value = 0.0;
                    }
                }
                10.0
            }
            ('G', 90) => {
                self.absolute = true;
                self.absolute_e = true;
                0.0
            }
            ('G', 91) => {
                self.absolute = false;
                0.0
            }
            ('G', 92) => {
                let none = !(c.has('X') || c.has('Y') || c.has('Z') || c.has('E'));
                for (axis, value) in [
                    ('X', &mut self.x),
                    ('Y', &mut self.y),
                    ('Z', &mut self.z),
                    ('E', &mut self.e),
                ] {
                    if let Some(v) = c.get(axis) {
                        *value = v;
                    } else if none {
                        *value = 0.0;
                    }
                }
                0.0
            }
            ('M', 82) => {
                self.absolute_e = true;
                0.0
            }
            ('M', 83) => {
                self.absolute_e = false;
                0.0
            }
            ('M', 104 | 109) => {
                if let Some(s) = c.get('S') {
                    self.nozzle = s;
                }
                0.0
            }
            ('M', 140 | 190) => {
                if let Some(s) = c.get('S') {
                    self.bed = s;
                }
                0.0
            }
            ('M', 106) => {
                self.fan = c.get('S').unwrap_or(255.0);
                0.0
            }
            ('M', 107) => {
                self.fan = 0.0;
                0.0
            }
            _ => 0.0,
        }
    }

    /// The state after the first `count` commands.
    pub fn after(commands: &[Command], count: usize) -> MachineState {
        let mut s = MachineState::default();
        for c in &commands[..count.min(commands.len())] {
            s.apply(c);
        }
        s
    }

    /// G-code that brings a freshly reset printer to this state without homing: the
    /// head is assumed to be where the job left it, so G92 declares that position.
    pub fn restore_gcode(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.bed > 0.0 {
            out.push(format!("M140 S{}", fmt(self.bed)));
        }
        if self.nozzle > 0.0 {
            out.push(format!("M104 S{}", fmt(self.nozzle)));
        }
        if self.bed > 0.0 {
            out.push(format!("M190 S{}", fmt(self.bed)));
        }
        if self.nozzle > 0.0 {
            out.push(format!("M109 S{}", fmt(self.nozzle)));
        }
        out.push(format!(
            "G92 X{} Y{} Z{} E{}",
            fmt(self.x),
            fmt(self.y),
            fmt(self.z),
            fmt(self.e)
        ));
        out.push(if self.absolute { "G90" } else { "G91" }.to_owned());
        out.push(if self.absolute_e { "M82" } else { "M83" }.to_owned());
        if self.fan > 0.0 {
            out.push(format!("M106 S{}", fmt(self.fan)));
        }
        out.push(format!("G1 F{}", fmt(self.feedrate)));
        out
    }
}

/// A number in G-code: at most 5 decimals, no trailing zeros.
pub fn fmt(v: f64) -> String {
    fmt_places(v, 5)
}

/// A number in G-code: at most `places` decimals, no trailing zeros.
pub fn fmt_places(v: f64, places: usize) -> String {
    let s = format!("{v:.places$}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".to_owned()
    } else {
        s.to_owned()
    }
}

fn estimate_times(commands: &[Command]) -> Vec<f64> {
    let mut state = MachineState::default();
    let mut total = 0.0;
    commands
        .iter()
        .map(|c| {
            total += state.apply(c);
            total
        })
        .collect()
}

/// XOR of all bytes: the checksum Marlin expects after `*`.
pub fn checksum(line: &str) -> u8 {
    line.bytes().fold(0, |a, b| a ^ b)
}

/// `N{n} {text}*{checksum}`.
pub fn numbered(n: u64, text: &str) -> String {
    let body = format!("N{n} {text}");
    let cs = checksum(&body);
    format!("{body}*{cs}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn comments_and_blank_lines_go_and_numbers_are_checked() {
        let job = parse_job(
            "t",
            "; header\n\nG1 X10 Y5 F3000 ; move\nM117 Hello (world) 1;2\n(c) G28 X\n",
        )
        .unwrap();
        let texts: Vec<&str> = job.commands.iter().map(|c| c.text.as_str()).collect();
        assert_eq!(texts, ["G1 X10 Y5 F3000", "M117 Hello  1", "G28 X"]);
        assert_eq!(job.commands[0].line, 3);
        assert_eq!(job.commands[2].words, vec![('G', Some(28.0)), ('X', None)]);
        let e = parse_job("t", "G1 X1\nG1 X1..2\nM999\nhello\n").unwrap_err();
        let s = e.to_string();
        assert!(s.contains("3 bad line(s)"), "{s}");
        assert!(
            s.contains("line 2: malformed number \"1..2\" after X"),
            "{s}"
        );
        assert!(s.contains("line 3: unknown command M999"), "{s}");
        assert!(s.contains("line 4: a command starts with G, M or T"), "{s}");
    }

    #[test]
    fn checksums_match_marlin() {
        // Reference values computed by hand: XOR over "N1 G28".
        assert_eq!(numbered(1, "G28"), format!("N1 G28*{}", checksum("N1 G28")));
        assert_eq!(checksum("N0 M110 N0"), 125);
    }

    #[test]
    fn state_follows_modes_and_g92() {
        let job = parse_job(
            "t",
            "M104 S210\nM140 S60\nG28\nG1 X10 Y10 Z0.2 F1200\nG91\nG1 X5 E1\nG90\nG92 E0\nM106 S128\n",
        )
        .unwrap();
        let s = MachineState::after(&job.commands, job.commands.len());
        assert_eq!((s.x, s.y, s.z, s.e), (15.0, 10.0, 0.2, 0.0));
        assert_eq!(
            (s.nozzle, s.bed, s.fan, s.feedrate),
            (210.0, 60.0, 128.0, 1200.0)
        );
        assert!(s.homed && s.absolute);
    }

    fn limits() -> JobLimits {
        JobLimits {
            nozzle_max: 300.0,
            bed_max: 120.0,
            min: [-10.0, -10.0, -10.0],
            max: [210.0, 210.0, 210.0],
            extruders: 1,
        }
    }

    fn problems(text: &str) -> Vec<(usize, String)> {
        let job = parse_job("t", text).unwrap();
        match check_job(&job, "t", &limits()) {
            Ok(()) => Vec::new(),
            Err(GcodeError::BadLines { faults, .. }) => {
                faults.into_iter().map(|f| (f.line, f.problem)).collect()
            }
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn a_parameter_needs_a_number_except_where_it_is_a_flag() {
        // Issue 16: `G1 X1O` (the letter O for a zero) and `G1 X` went out as they
        // were, and Marlin reads the bare letter as 0.
        for (job, bare) in [("G1 X1O", 'O'), ("G1 X", 'X'), ("M104 S", 'S')] {
            let e = parse_job("t", &format!("G28\n{job}\n"))
                .unwrap_err()
                .to_string();
            assert!(e.contains(&format!("line 2: {bare} has no number")), "{e}");
        }
        // Homing and motor commands take axis flags.
        let job = parse_job("t", "G28 X Y\nM84 X E\nM18\nG161 X Y F2500\nG28 O\n").unwrap();
        assert_eq!(job.commands.len(), 5);
    }

    #[test]
    fn a_byte_order_mark_is_not_part_of_the_first_command() {
        let job = parse_job("t", "\u{feff}G28\nG1 X1\n").unwrap();
        assert_eq!(job.commands[0].text, "G28");
        // Elsewhere a character that is not ASCII is named as itself, not by a byte.
        let e = parse_job("t", "G28\nG1 X1 ° \n").unwrap_err().to_string();
        assert!(e.contains("unexpected character '°' at column 7"), "{e}");
    }

    #[test]
    fn moves_tools_and_temperatures_are_checked_against_the_profile() {
        assert!(problems("G28\nG1 X10 Y10 Z0.2\nG1 X200 Y-5\nG4 S1\nG4 P500\n").is_empty());
        let found =
            problems("G28\nG1 X100000\nG1 Y-20\nG91\nG1 Z220\nG90\nT9\nM104 T1 S200\nM140 S130\n");
        let lines: Vec<usize> = found.iter().map(|f| f.0).collect();
        assert_eq!(lines, [2, 3, 5, 7, 8, 9], "{found:?}");
        assert!(
            found[0]
                .1
                .contains("X moves to 100000 mm, outside the build volume (-10 to 210 mm")
        );
        assert!(
            found[2].1.contains("Z moves to 220 mm"),
            "relative moves add up"
        );
        assert!(
            found[3]
                .1
                .contains("tool T9 does not exist: the printer profile has 1 extruder")
        );
        assert!(found[5].1.contains("130 °C for the bed"));
    }

    #[test]
    fn moves_are_not_checked_where_the_job_redefines_or_does_not_know_its_coordinates() {
        // Relative from an unknown start; after G92 (MakerBot jobs declare their
        // end-stop position so); MakerBot's homing to the maximum.
        assert!(problems("G91\nG1 X500\n").is_empty());
        assert!(problems("G28\nG92 X-300\nG1 X-290\n").is_empty());
        assert!(problems("G162 X Y\nG92 X152 Y75\nG1 X150\n").is_empty());
        // G92 E0 leaves the axes checked.
        assert_eq!(problems("G28\nG92 E0\nG1 X-50\n").len(), 1);
    }
}
