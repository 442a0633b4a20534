//! G-code from planned layers: the profile's start and end snippets around the
//! layers, absolute extrusion, travel as G0 with retraction before long travels,
//! the fan from the second layer on, and progress as `M73 P` (percent of layers)
//! with `M117` naming the layer for the printer's display.

use std::fmt::Write;

use super::paths::{LayerPaths, PathKind, ToolPath, dist, spacing};
use super::settings::{SliceSettings, expand_snippet};
use crate::printer::gcode::{fmt, fmt_places};
use crate::printer::profile::{Profile, Protocol};

/// Shortest extrusion move written, in mm.
const MIN_SEGMENT: f64 = 0.02;

/// Z moves between layers, in mm/s (slow enough for every profile's Z axis).
const Z_SPEED: f64 = 10.0;

/// What the writer needs besides the layers.
pub struct EmitContext<'a> {
    pub profile: &'a Profile,
    pub settings: &'a SliceSettings,
    /// Added to plate coordinates to get machine coordinates (the bed origin).
    pub offset: [f64; 2],
    pub objects: usize,
    /// Written into the header, e.g. the input file.
    pub source: &'a str,
}

/// The written G-code and what went into it.
pub struct Emitted {
    pub gcode: String,
    /// Filament pushed through the nozzle, in mm of filament.
    pub filament_mm: f64,
}

struct Writer<'a> {
    out: String,
    ctx: &'a EmitContext<'a>,
    e: f64,
    retracted: bool,
    at: Option<[f64; 2]>,
    feedrate: f64,
    filament_area: f64,
}

/// X, Y and Z to the µm: finer means nothing to a printer and only lengthens the file.
fn coordinate(v: f64) -> String {
    fmt_places(v, 3)
}

impl Writer<'_> {
    fn line(&mut self, text: &str) {
        self.out.push_str(text);
        self.out.push('\n');
    }

    fn feed(&mut self, mm_per_s: f64) -> String {
        let f = (mm_per_s * 60.0).round();
        if (f - self.feedrate).abs() < 0.5 {
            String::new()
        } else {
            self.feedrate = f;
            format!(" F{}", fmt(f))
        }
    }

    fn retract(&mut self) {
        let s = self.ctx.settings;
        if self.retracted || s.retract_length <= 0.0 {
            return;
        }
        self.e -= s.retract_length;
        let feed = self.feed(s.retract_speed);
        let line = format!("G1 E{}{feed}", fmt(self.e));
        self.line(&line);
        self.retracted = true;
    }

    fn unretract(&mut self) {
        let s = self.ctx.settings;
        if !self.retracted {
            return;
        }
        self.e += s.retract_length;
        let feed = self.feed(s.retract_speed);
        let line = format!("G1 E{}{feed}", fmt(self.e));
        self.line(&line);
        self.retracted = false;
    }

    fn travel(&mut self, to: [f64; 2]) {
        let long = self
            .at
            .is_none_or(|at| dist(at, to) >= self.ctx.settings.retract_min_travel);
        if self.at.is_some_and(|at| dist(at, to) < 1e-4) {
            return;
        }
        if long {
            self.retract();
        }
        let [ox, oy] = self.ctx.offset;
        let feed = self.feed(self.ctx.profile.speeds.travel);
        let line = format!(
            "G0 X{} Y{}{feed}",
            coordinate(to[0] + ox),
            coordinate(to[1] + oy)
        );
        self.line(&line);
        self.at = Some(to);
    }

    fn extrude_path(&mut self, path: &ToolPath, height: f64, speed: f64) {
        let mut points = path.points.clone();
        if path.closed {
            // Start a loop at the vertex nearest to where the nozzle is.
            if let Some(at) = self.at {
                let start = (0..points.len())
                    .min_by(|&a, &b| dist(points[a], at).total_cmp(&dist(points[b], at)))
                    .unwrap_or(0);
                points.rotate_left(start);
            }
            points.push(points[0]);
        }
        self.travel(points[0]);
        self.unretract();
        let section = spacing(self.ctx.settings, height) * height;
        let [ox, oy] = self.ctx.offset;
        for p in &points[1..] {
            let from = self.at.unwrap_or(points[0]);
            let length = dist(from, *p);
            // Skip points crowding the last one: G-code rounds to µm, and the
            // printer gains nothing from moves shorter than the bead is wide / 20.
            if length < MIN_SEGMENT {
                continue;
            }
            self.e += length * section / self.filament_area;
            let feed = self.feed(speed);
            let line = format!(
                "G1 X{} Y{} E{}{feed}",
                coordinate(p[0] + ox),
                coordinate(p[1] + oy),
                fmt(self.e)
            );
            self.line(&line);
            self.at = Some(*p);
        }
    }
}

/// Order open paths greedily by nearest end, reversing a line when its far end is
/// nearer; loops keep their order (inner perimeters before the outer one).
fn order_paths(paths: &[ToolPath], mut at: Option<[f64; 2]>) -> Vec<ToolPath> {
    let mut out = Vec::with_capacity(paths.len());
    let mut open: Vec<ToolPath> = Vec::new();
    for path in paths {
        if path.closed {
            out.push(path.clone());
            at = path.points.first().copied();
        } else {
            open.push(path.clone());
        }
    }
    // Solid before sparse, each group nearest-first.
    for kind in [
        PathKind::Skirt,
        PathKind::SolidInfill,
        PathKind::SparseInfill,
    ] {
        let mut group: Vec<ToolPath> = open.iter().filter(|p| p.kind == kind).cloned().collect();
        while !group.is_empty() {
            let here = at.unwrap_or(group[0].points[0]);
            let (index, reverse) = (0..group.len())
                .flat_map(|i| [(i, false), (i, true)])
                .min_by(|a, b| {
                    let end = |(i, rev): (usize, bool)| {
                        let p = &group[i].points;
                        dist(here, if rev { p[p.len() - 1] } else { p[0] })
                    };
                    end(*a).total_cmp(&end(*b))
                })
                .unwrap_or((0, false));
            let mut path = group.swap_remove(index);
            if reverse {
                path.points.reverse();
            }
            at = path.points.last().copied();
            out.push(path);
        }
    }
    out
}

/// The whole job as G-code text.
pub fn emit(layers: &[LayerPaths], ctx: &EmitContext) -> Emitted {
    let profile = ctx.profile;
    let settings = ctx.settings;
    let radius = profile.filament_diameter / 2.0;
    let mut w = Writer {
        out: String::new(),
        ctx,
        e: 0.0,
        retracted: false,
        at: None,
        feedrate: -1.0,
        filament_area: std::f64::consts::PI * radius * radius,
    };
    let count = layers.len();
    let _ = writeln!(
        w.out,
        "; generated by tilekit {} (built-in slicer)",
        env!("CARGO_PKG_VERSION")
    );
    let _ = writeln!(w.out, "; source = {}", ctx.source);
    let _ = writeln!(w.out, "; printer = {}", profile.name);
    let _ = writeln!(w.out, "; objects = {}", ctx.objects);
    let _ = writeln!(w.out, "; layers = {count}");
    let _ = writeln!(w.out, "; layer_height = {}", fmt(settings.layer_height));
    let _ = writeln!(w.out, "; infill = {}", fmt(settings.infill));
    let _ = writeln!(w.out, "; perimeters = {}", settings.perimeters);
    let start = expand_snippet(&profile.gcode.start, profile, settings);
    w.out.push_str(start.trim_end());
    w.out.push('\n');
    w.line("G90");
    // x3g has no M82; absolute extrusion is its only mode.
    if profile.protocol == Protocol::Marlin {
        w.line("M82");
    }
    w.line("G92 E0");
    w.line("M107");
    for (k, layer) in layers.iter().enumerate() {
        let _ = writeln!(w.out, ";LAYER:{k} Z={}", coordinate(layer.top));
        let percent = (100 * k / count.max(1)).min(99);
        let _ = writeln!(w.out, "M73 P{percent}");
        // MakerBots show M73 themselves; GPX would read M117's text as words.
        if profile.protocol == Protocol::Marlin {
            let _ = writeln!(w.out, "M117 Layer {} of {count}", k + 1);
        }
        if k == 1 && settings.fan > 0.0 {
            let pwm = (255.0 * settings.fan.min(1.0)).round();
            let _ = writeln!(w.out, "M106 S{}", fmt(pwm));
        }
        w.retract();
        let feed = w.feed(Z_SPEED);
        let line = format!("G1 Z{}{feed}", coordinate(layer.top));
        w.line(&line);
        let speed = if k == 0 {
            profile.speeds.first_layer
        } else {
            profile.speeds.print
        };
        for path in order_paths(&layer.skirt, w.at) {
            w.extrude_path(&path, layer.height, speed);
        }
        // Islands nearest-first.
        let mut left: Vec<&Vec<ToolPath>> = layer.islands.iter().collect();
        while !left.is_empty() {
            let here = w.at.unwrap_or([0.0, 0.0]);
            let index = (0..left.len())
                .min_by(|&a, &b| {
                    let d = |i: usize| dist(here, left[i][0].points[0]);
                    d(a).total_cmp(&d(b))
                })
                .unwrap_or(0);
            let island = left.swap_remove(index);
            for path in order_paths(island, w.at) {
                w.extrude_path(&path, layer.height, speed);
            }
        }
    }
    w.retract();
    let end = expand_snippet(&profile.gcode.end, profile, settings);
    w.out.push_str(end.trim_end());
    w.out.push('\n');
    if !end.contains("M73 P100") {
        w.line("M73 P100");
    }
    // The filament fed is the last E less the retraction left at the end.
    let filament_mm = w.e
        + if w.retracted {
            settings.retract_length
        } else {
            0.0
        };
    Emitted {
        gcode: w.out,
        filament_mm,
    }
}
