//! Physical ranges for the numbers of a printer profile, checked when it is loaded
//! (issue 15): a profile that says `filament_diameter = 0` or `print = nan` would
//! otherwise write `Einf` and `FNaN` into G-code and stream them to a printer.
//!
//! Each number must be finite and within the range a real FDM printer can have. An
//! error names the key, its value, the range, and the file and line that set it
//! (the nearest profile in the `inherits` chain that has the key).

use std::path::PathBuf;

use super::profile::{Profile, ProfileError, S3gAxis};

/// One number's allowed range, inclusive; `above` makes the lower end exclusive.
struct Range {
    key: String,
    value: f64,
    min: f64,
    max: f64,
    above: bool,
    unit: &'static str,
}

impl Range {
    fn holds(&self) -> bool {
        self.value.is_finite()
            && self.value <= self.max
            && if self.above {
                self.value > self.min
            } else {
                self.value >= self.min
            }
    }

    fn text(&self) -> String {
        let unit = if self.unit.is_empty() {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        if self.above {
            format!("more than {} and at most {}{unit}", self.min, self.max)
        } else {
            format!("from {} to {}{unit}", self.min, self.max)
        }
    }
}

fn range(key: &str, value: f64, min: f64, max: f64, unit: &'static str) -> Range {
    Range {
        key: key.to_owned(),
        value,
        min,
        max,
        above: false,
        unit,
    }
}

fn positive(key: &str, value: f64, max: f64, unit: &'static str) -> Range {
    Range {
        key: key.to_owned(),
        value,
        min: 0.0,
        max,
        above: true,
        unit,
    }
}

/// The hottest any setting may be, °C (all-metal hot ends reach about 450 °C).
pub const HOTTEST: f64 = 450.0;

fn ranges(p: &Profile) -> Vec<Range> {
    let mut out = vec![
        range("baud", p.baud as f64, 300.0, 4_000_000.0, "baud"),
        range("nozzle_diameter", p.nozzle_diameter, 0.1, 2.0, "mm"),
        range("filament_diameter", p.filament_diameter, 1.0, 3.5, "mm"),
        range("clearance", p.clearance, 0.0, 2.0, "mm"),
        range(
            "temperatures.nozzle",
            p.temperatures.nozzle,
            0.0,
            HOTTEST,
            "°C",
        ),
        range("temperatures.bed", p.temperatures.bed, 0.0, HOTTEST, "°C"),
        range(
            "temperatures.nozzle_max",
            p.temperatures.nozzle_max,
            0.0,
            HOTTEST,
            "°C",
        ),
        range(
            "temperatures.bed_max",
            p.temperatures.bed_max,
            0.0,
            HOTTEST,
            "°C",
        ),
        positive("speeds.print", p.speeds.print, 1000.0, "mm/s"),
        positive("speeds.travel", p.speeds.travel, 1000.0, "mm/s"),
        positive("speeds.first_layer", p.speeds.first_layer, 1000.0, "mm/s"),
        range(
            "marlin.buffer_lines",
            p.marlin.buffer_lines as f64,
            1.0,
            1024.0,
            "lines",
        ),
        // A receive buffer must hold the longest line tilekit sends (96 bytes).
        range(
            "marlin.rx_buffer_bytes",
            p.marlin.rx_buffer_bytes as f64,
            96.0,
            1_048_576.0,
            "bytes",
        ),
        positive("marlin.timeout_s", p.marlin.timeout_s, 3600.0, "s"),
        positive(
            "marlin.connect_timeout_s",
            p.marlin.connect_timeout_s,
            3600.0,
            "s",
        ),
        range(
            "marlin.reconnect_grace_s",
            p.marlin.reconnect_grace_s,
            0.0,
            3600.0,
            "s",
        ),
    ];
    out.push(range("move_margin", p.move_margin, 0.0, 100.0, "mm"));
    out.push(range("extruders", p.extruders as f64, 1.0, 16.0, ""));
    for (i, size) in p.build_volume.iter().enumerate() {
        out.push(range(
            &format!("build_volume[{i}]"),
            *size,
            1.0,
            2000.0,
            "mm",
        ));
    }
    if let Some(s3g) = &p.s3g {
        let axes: [(&str, &S3gAxis); 4] =
            [("x", &s3g.x), ("y", &s3g.y), ("z", &s3g.z), ("a", &s3g.a)];
        for (name, axis) in axes {
            out.push(positive(
                &format!("s3g.{name}.steps_per_mm"),
                axis.steps_per_mm,
                100_000.0,
                "steps/mm",
            ));
            out.push(positive(
                &format!("s3g.{name}.max_feedrate"),
                axis.max_feedrate,
                1_000_000.0,
                "mm/min",
            ));
            out.push(range(
                &format!("s3g.{name}.home_feedrate"),
                axis.home_feedrate,
                0.0,
                1_000_000.0,
                "mm/min",
            ));
        }
    }
    out
}

/// Check every number of `profile`, loaded from `chain` (the file asked for first,
/// then its parents).
pub fn check(profile: &Profile, chain: &[PathBuf]) -> Result<(), ProfileError> {
    for r in ranges(profile) {
        if !r.holds() {
            let (path, line) = locate(chain, &r.key);
            return Err(ProfileError::OutOfRange {
                path,
                line,
                key: r.key.clone(),
                value: r.value,
                range: r.text(),
            });
        }
    }
    let t = &profile.temperatures;
    for (key, value, limit, limit_key) in [
        (
            "temperatures.nozzle",
            t.nozzle,
            t.nozzle_max,
            "temperatures.nozzle_max",
        ),
        ("temperatures.bed", t.bed, t.bed_max, "temperatures.bed_max"),
    ] {
        if value > limit {
            let (path, line) = locate(chain, key);
            return Err(ProfileError::OutOfRange {
                path,
                line,
                key: key.to_owned(),
                value,
                range: format!("at most the profile's {limit_key} = {limit} °C"),
            });
        }
    }
    Ok(())
}

/// The file (the nearest in the chain that sets `key`) and line of `key`; the first
/// file and no line when no file sets it (a default).
fn locate(chain: &[PathBuf], key: &str) -> (PathBuf, Option<usize>) {
    // `build_volume[1]` is set on the `build_volume` line.
    let key = key.split('[').next().unwrap_or(key);
    let (table, leaf) = match key.rsplit_once('.') {
        Some((t, l)) => (t, l),
        None => ("", key),
    };
    for path in chain {
        if let Some(line) = std::fs::read_to_string(path)
            .ok()
            .and_then(|text| find_line(&text, table, leaf))
        {
            return (path.clone(), Some(line));
        }
    }
    (chain.first().cloned().unwrap_or_default(), None)
}

/// The 1-based line that sets `leaf` in table `table` ("" for the top level): a
/// `leaf =` line under `[table]`, or a `table.leaf =` line at the top.
fn find_line(text: &str, table: &str, leaf: &str) -> Option<usize> {
    let mut current = String::new();
    let mut in_multiline = false;
    for (i, raw) in text.lines().enumerate() {
        let line = raw.trim();
        // Skip the inside of """ strings (G-code snippets).
        if line.matches("\"\"\"").count() % 2 == 1 {
            in_multiline = !in_multiline;
            if !in_multiline {
                continue;
            }
        }
        if in_multiline && !line.contains('=') {
            continue;
        }
        if let Some(header) = line.strip_prefix('[').and_then(|l| l.split(']').next()) {
            current = header.trim().to_owned();
            continue;
        }
        let Some((name, _)) = line.split_once('=') else {
            continue;
        };
        let name = name.trim().trim_matches('"');
        if (current == table && name == leaf)
            || (current.is_empty() && !table.is_empty() && name == format!("{table}.{leaf}"))
        {
            return Some(i + 1);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_key_is_found_in_its_table_and_not_in_a_snippet() {
        let text = "name = \"x\"\n[gcode]\nstart = \"\"\"\nnozzle = 1\n\"\"\"\n[temperatures]\nnozzle = 210\n";
        assert_eq!(find_line(text, "temperatures", "nozzle"), Some(7));
        assert_eq!(find_line(text, "", "name"), Some(1));
        assert_eq!(find_line("speeds.print = 5\n", "speeds", "print"), Some(1));
        assert_eq!(find_line(text, "speeds", "print"), None);
    }
}
