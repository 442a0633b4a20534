//! What the slicers are asked for: one set of numbers that the built-in slicer and
//! the PrusaSlicer config are both made from, so that the two can be compared.

use crate::printer::profile::Profile;

/// Slicing parameters. Temperatures, speeds, nozzle and filament come from the
/// printer profile; these are the print's own choices.
#[derive(Debug, Clone, PartialEq)]
pub struct SliceSettings {
    /// Layer height in mm (every layer but the first).
    pub layer_height: f64,
    /// First layer height in mm.
    pub first_layer_height: f64,
    /// Extrusion width in mm.
    pub line_width: f64,
    /// Perimeter loops per layer.
    pub perimeters: usize,
    /// Sparse infill density, 0..=1.
    pub infill: f64,
    /// Solid layers under a top surface.
    pub top_layers: usize,
    /// Solid layers over a bottom surface.
    pub bottom_layers: usize,
    /// Filament pulled back before a long travel, in mm.
    pub retract_length: f64,
    /// Retraction speed in mm/s.
    pub retract_speed: f64,
    /// Travels shorter than this (mm) are not retracted.
    pub retract_min_travel: f64,
    /// Skirt loops around the first layer (0 for none).
    pub skirt_loops: usize,
    /// Gap between the skirt and the pieces, in mm.
    pub skirt_distance: f64,
    /// Fan speed from the second layer on, 0..=1.
    pub fan: f64,
}

/// Extrusion width as a multiple of the nozzle diameter (PrusaSlicer's default
/// for 0.4 mm nozzles is 0.45 mm).
pub const LINE_WIDTH_PER_NOZZLE: f64 = 1.125;

impl SliceSettings {
    /// The defaults for `profile`: 0.2 mm layers, 2 perimeters, 20 % infill, 4 top
    /// and 3 bottom layers, 0.8 mm retraction, one skirt loop 3 mm out.
    pub fn for_profile(profile: &Profile) -> SliceSettings {
        SliceSettings::with_line_width(profile.nozzle_diameter * LINE_WIDTH_PER_NOZZLE)
    }

    /// The defaults of [`SliceSettings::for_profile`] for beads `line_width` wide.
    pub fn with_line_width(line_width: f64) -> SliceSettings {
        SliceSettings {
            layer_height: 0.2,
            first_layer_height: 0.2,
            line_width,
            perimeters: 2,
            infill: 0.2,
            top_layers: 4,
            bottom_layers: 3,
            retract_length: 0.8,
            retract_speed: 35.0,
            retract_min_travel: 2.0,
            skirt_loops: 1,
            skirt_distance: 3.0,
            fan: 1.0,
        }
    }

    /// Problems with the numbers, as sentences naming the setting; empty when fine.
    pub fn problems(&self, profile: &Profile) -> Vec<String> {
        const MIN_LAYER_HEIGHT: f64 = 0.01;
        let mut out = Vec::new();
        let nozzle = profile.nozzle_diameter;
        for (name, value) in [
            ("layer height", self.layer_height),
            ("first layer height", self.first_layer_height),
        ] {
            // Below 0.01 mm a layer is thinner than any printer's Z step, and a tall
            // part would need millions of layers.
            if !(value.is_finite() && value >= MIN_LAYER_HEIGHT && value <= 0.8 * nozzle) {
                out.push(format!(
                    "{name} {value} mm must be from {MIN_LAYER_HEIGHT} mm to 80 % of the {nozzle} mm nozzle"
                ));
            }
        }
        if !(self.line_width.is_finite() && self.line_width >= nozzle * 0.8) {
            out.push(format!(
                "line width {} mm is below the nozzle",
                self.line_width
            ));
        }
        if !(self.infill.is_finite() && (0.0..=1.0).contains(&self.infill)) {
            out.push(format!(
                "infill {} must be a fraction between 0 and 1 (e.g. 0.2 for 20 %)",
                self.infill
            ));
        }
        for (name, value) in [
            ("retraction length", self.retract_length),
            ("retraction speed", self.retract_speed),
            ("skirt distance", self.skirt_distance),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                out.push(format!("{name} {value} must be a number ≥ 0"));
            }
        }
        if self.skirt_distance > 100.0 {
            out.push(format!(
                "skirt distance {} mm must be at most 100 mm",
                self.skirt_distance
            ));
        }
        for (name, value, max) in [
            ("skirt loops", self.skirt_loops, 100),
            ("perimeters", self.perimeters, 100),
            ("top layers", self.top_layers, 1000),
            ("bottom layers", self.bottom_layers, 1000),
        ] {
            if value > max {
                out.push(format!("{name} {value} must be at most {max}"));
            }
        }
        out
    }
}

/// A profile's G-code snippet with `{nozzle}`, `{bed}` and `{first_layer_height}`
/// filled in.
pub fn expand_snippet(text: &str, profile: &Profile, settings: &SliceSettings) -> String {
    use crate::printer::gcode::fmt;
    text.replace("{nozzle}", &fmt(profile.temperatures.nozzle))
        .replace("{bed}", &fmt(profile.temperatures.bed))
        .replace("{first_layer_height}", &fmt(settings.first_layer_height))
}
