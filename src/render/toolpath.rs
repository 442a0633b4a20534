//! One layer of a G-code job drawn from above: extrusions as beads of the line
//! width, travels as thin lines. It reads the commands alone, so PrusaSlicer's
//! output is drawn the same way as ours (docs/results.md compares the two).

use crate::printer::gcode::{Job, MachineState};

use super::image::Image;

/// A segment at one height: from, to, whether it extrudes.
struct Segment {
    from: [f64; 2],
    to: [f64; 2],
    extrudes: bool,
}

/// The heights at which the job extrudes, lowest first (mm, rounded to µm).
pub fn extrusion_heights(job: &Job) -> Vec<f64> {
    let mut heights: Vec<f64> = segments_by_height(job)
        .into_iter()
        .filter(|(_, s)| s.extrudes)
        .map(|(z, _)| z)
        .collect();
    heights.sort_by(f64::total_cmp);
    heights.dedup();
    heights
}

fn segments_by_height(job: &Job) -> Vec<(f64, Segment)> {
    let mut state = MachineState::default();
    let mut out = Vec::new();
    for c in &job.commands {
        let before = state.clone();
        state.apply(c);
        let (letter, code) = c.code();
        if letter != 'G' || !(code == 0.0 || code == 1.0) {
            continue;
        }
        if (state.x - before.x).hypot(state.y - before.y) < 1e-9 {
            continue;
        }
        let z = (state.z * 1000.0).round() / 1000.0;
        out.push((
            z,
            Segment {
                from: [before.x, before.y],
                to: [state.x, state.y],
                extrudes: state.e > before.e + 1e-9,
            },
        ));
    }
    out
}

/// The layer at height `z` (mm) within the window `[min, max]` (machine
/// coordinates), `width` pixels wide; beads `bead` mm wide in `colour`.
pub fn layer_picture(
    job: &Job,
    z: f64,
    window: [[f64; 2]; 2],
    width: u32,
    bead: f64,
    colour: [u8; 3],
) -> Image {
    let [min, max] = window;
    let span = [(max[0] - min[0]).max(1e-6), (max[1] - min[1]).max(1e-6)];
    let scale = width as f64 / span[0];
    let height = (span[1] * scale).round().max(1.0) as u32;
    let mut image = Image::new(width, height, [250, 250, 250]);
    let to_pixel = |p: [f64; 2]| [(p[0] - min[0]) * scale, (max[1] - p[1]) * scale];
    let z = (z * 1000.0).round() / 1000.0;
    let segments: Vec<Segment> = segments_by_height(job)
        .into_iter()
        .filter(|(h, _)| (*h - z).abs() < 1e-6)
        .map(|(_, s)| s)
        .collect();
    // Travels first, thin and light, so the beads cover them.
    for s in segments.iter().filter(|s| !s.extrudes) {
        stroke(
            &mut image,
            to_pixel(s.from),
            to_pixel(s.to),
            0.6,
            [200, 200, 215],
        );
    }
    let radius = (bead * scale / 2.0).max(0.6);
    for s in segments.iter().filter(|s| s.extrudes) {
        stroke(&mut image, to_pixel(s.from), to_pixel(s.to), radius, colour);
    }
    image
}

/// Paint every pixel within `radius` of the segment a–b (pixel coordinates).
fn stroke(image: &mut Image, a: [f64; 2], b: [f64; 2], radius: f64, colour: [u8; 3]) {
    let (w, h) = (image.width() as f64, image.height() as f64);
    let x0 = (a[0].min(b[0]) - radius).floor().max(0.0);
    let x1 = (a[0].max(b[0]) + radius).ceil().min(w - 1.0);
    let y0 = (a[1].min(b[1]) - radius).floor().max(0.0);
    let y1 = (a[1].max(b[1]) + radius).ceil().min(h - 1.0);
    if x0 > x1 || y0 > y1 {
        return;
    }
    let d = [b[0] - a[0], b[1] - a[1]];
    let length2 = d[0] * d[0] + d[1] * d[1];
    for y in y0 as i64..=y1 as i64 {
        for x in x0 as i64..=x1 as i64 {
            let p = [x as f64 + 0.5, y as f64 + 0.5];
            let t = if length2 > 0.0 {
                (((p[0] - a[0]) * d[0] + (p[1] - a[1]) * d[1]) / length2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = [a[0] + t * d[0] - p[0], a[1] + t * d[1] - p[1]];
            if q[0] * q[0] + q[1] * q[1] <= radius * radius {
                image.set(x, y, colour);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::printer::gcode::parse_job;

    #[test]
    fn draws_only_the_chosen_layer() {
        let text = "G1 Z0.2\nG1 X0 Y5\nG1 X10 Y5 E1\nG1 Z0.4\nG1 X10 Y0 E2\n";
        let job = parse_job("t", text).unwrap();
        assert_eq!(extrusion_heights(&job), vec![0.2, 0.4]);
        let image = layer_picture(&job, 0.2, [[0.0, 0.0], [10.0, 10.0]], 100, 0.5, [0, 0, 0]);
        assert_eq!(image.height(), 100);
        // The bead along y = 5 is drawn, the second layer's line along x = 10 is not.
        assert_eq!(image.get(50, 50), Some([0, 0, 0]));
        assert_eq!(image.get(99, 80), Some([250, 250, 250]));
    }
}
