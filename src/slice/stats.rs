//! Reading G-code back: what a job extrudes and where, from the commands alone (so
//! it reads PrusaSlicer's output as well as ours). The reports and the tests use it.

use crate::printer::gcode::{Command, Job, MachineState};

/// Figures of one G-code job.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct GcodeStats {
    /// Net filament fed (mm of filament): retractions that are undone cancel out.
    pub filament_mm: f64,
    /// Distinct heights at which something is extruded.
    pub layers: usize,
    /// Moves in X/Y that extrude.
    pub extruding_moves: usize,
    /// Travel moves (G0) that extrude: a slicer bug when not zero.
    pub extruding_travels: usize,
    /// The largest filament per mm of path of any extruding move.
    pub max_filament_per_mm: f64,
    /// Bounds of every position the nozzle reaches after a move, [min, max] per axis;
    /// empty when nothing moves.
    pub move_bounds: Option<[[f64; 3]; 2]>,
    /// Bounds of the extruding moves.
    pub extrusion_bounds: Option<[[f64; 3]; 2]>,
    /// Index of the first extruding command.
    pub first_extrusion: Option<usize>,
    /// Estimated print time in seconds (the job's own estimate).
    pub seconds: f64,
}

fn grow(bounds: &mut Option<[[f64; 3]; 2]>, p: [f64; 3]) {
    match bounds {
        None => *bounds = Some([p, p]),
        Some([min, max]) => {
            for k in 0..3 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
    }
}

fn is_move(c: &Command) -> bool {
    matches!(c.code(), ('G', g) if g == 0.0 || g == 1.0)
}

/// The figures of `job`. Positions are the machine's logical ones (after G92).
pub fn gcode_stats(job: &Job) -> GcodeStats {
    let mut state = MachineState::default();
    let mut stats = GcodeStats::default();
    let mut heights: Vec<f64> = Vec::new();
    // Retractions are counted back when filament is pushed again.
    let mut fed_total = 0.0;
    for (index, c) in job.commands.iter().enumerate() {
        let before = state.clone();
        // G92 sets E without feeding anything; G28 moves but is homing.
        state.apply(c);
        if !is_move(c) {
            continue;
        }
        let de = state.e - before.e;
        fed_total += de;
        let moved_xy = (state.x - before.x).hypot(state.y - before.y);
        let position = [state.x, state.y, state.z];
        grow(&mut stats.move_bounds, position);
        if de > 1e-9 && moved_xy > 1e-9 {
            if c.code().1 == 0.0 {
                stats.extruding_travels += 1;
            }
            stats.extruding_moves += 1;
            stats.max_filament_per_mm = stats.max_filament_per_mm.max(de / moved_xy);
            grow(&mut stats.extrusion_bounds, position);
            grow(&mut stats.extrusion_bounds, [before.x, before.y, before.z]);
            stats.first_extrusion.get_or_insert(index);
            let z = (state.z * 1000.0).round() / 1000.0;
            if !heights.contains(&z) {
                heights.push(z);
            }
        }
    }
    stats.filament_mm = fed_total;
    stats.layers = heights.len();
    stats.seconds = job.cumulative_seconds.last().copied().unwrap_or(0.0);
    stats
}

/// Filament volume in mm³ for `filament_mm` of filament `diameter` mm thick.
pub fn filament_volume(filament_mm: f64, diameter: f64) -> f64 {
    std::f64::consts::PI * (diameter / 2.0).powi(2) * filament_mm
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::printer::gcode::parse_job;

    #[test]
    fn reads_extrusion_layers_and_travel() {
        let text = "G90\nM82\nG92 E0\nG1 Z0.2\nG0 X10 Y10\nG1 X20 Y10 E1\nG1 E0.2\n\
                    G0 X0 Y0\nG1 E1\nG1 Z0.4\nG1 X5 Y0 E1.5\nG0 X6 Y0 E2\n";
        let job = parse_job("t", text).unwrap();
        let stats = gcode_stats(&job);
        assert_eq!(stats.layers, 2);
        assert_eq!(stats.extruding_moves, 3);
        assert_eq!(stats.extruding_travels, 1);
        assert!((stats.filament_mm - 2.0).abs() < 1e-9);
        assert_eq!(stats.move_bounds.unwrap()[1], [20.0, 10.0, 0.4]);
        assert_eq!(stats.first_extrusion, Some(5));
        assert!((stats.max_filament_per_mm - 0.5).abs() < 1e-9);
    }

    #[test]
    fn relative_extrusion_counts_the_same() {
        let text = "M83\nG1 Z0.2\nG1 X10 Y0 E1\nG1 E-0.8\nG0 X0 Y5\nG1 E0.8\nG1 X0 Y15 E1\n";
        let stats = gcode_stats(&parse_job("t", text).unwrap());
        assert!((stats.filament_mm - 2.0).abs() < 1e-9);
        assert_eq!(stats.layers, 1);
    }
}
