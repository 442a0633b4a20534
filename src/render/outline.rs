//! Feature lines: silhouettes, boundaries, creases and colour boundaries, drawn over
//! the shaded frame where the z-buffer says the edge is visible.

use std::collections::HashMap;

use glam::{DVec2, DVec3};

use super::camera::View;
use super::raster::{Facing, Frame, Prepared, corners};
use super::scene::{RenderOptions, SceneMesh};

/// An undirected edge with the triangles that use it.
struct Edge {
    /// Vertex indices of one triangle's use of the edge.
    a: usize,
    b: usize,
    /// First two triangles; `None` second for a boundary edge.
    t0: usize,
    t1: Option<usize>,
    /// More than two triangles meet here.
    nonmanifold: bool,
}

/// Edges of a mesh, keyed by vertex *position* rather than index, so a triangle soup
/// (unwelded STL) gets the same lines as the welded mesh.
fn edges(mesh: &SceneMesh) -> Vec<Edge> {
    let positions = &mesh.mesh.positions;
    let mut canonical = Vec::with_capacity(positions.len());
    let mut first_at: HashMap<[u64; 3], u32> = HashMap::with_capacity(positions.len());
    for (i, p) in positions.iter().enumerate() {
        // +0.0 so that -0.0 and 0.0 are the same place.
        let key = [p.x + 0.0, p.y + 0.0, p.z + 0.0].map(f64::to_bits);
        canonical.push(*first_at.entry(key).or_insert(i as u32));
    }
    let mut uses: Vec<(u64, u32, u32, u32)> = Vec::with_capacity(mesh.mesh.triangles.len() * 3);
    for t in 0..mesh.mesh.triangles.len() {
        let Some(tri) = corners(mesh, t) else {
            continue;
        };
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let (ca, cb) = (canonical[a], canonical[b]);
            if ca == cb {
                continue;
            }
            let key = (u64::from(ca.min(cb)) << 32) | u64::from(ca.max(cb));
            uses.push((key, t as u32, a as u32, b as u32));
        }
    }
    uses.sort_unstable_by_key(|u| (u.0, u.1));
    let mut out = Vec::with_capacity(uses.len() / 2 + 1);
    let mut i = 0;
    while i < uses.len() {
        let mut j = i + 1;
        while j < uses.len() && uses[j].0 == uses[i].0 {
            j += 1;
        }
        let (_, t0, a, b) = uses[i];
        out.push(Edge {
            a: a as usize,
            b: b as usize,
            t0: t0 as usize,
            t1: (j - i >= 2).then(|| uses[i + 1].1 as usize),
            nonmanifold: j - i > 2,
        });
        i = j;
    }
    out
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Feature,
    Colour,
}

fn classify(edge: &Edge, mesh: &SceneMesh, prepared: &Prepared, cos_crease: f64) -> Option<Kind> {
    let drawn = |f: Facing| f == Facing::Front || (mesh.two_sided && f == Facing::Back);
    let f0 = prepared.facing[edge.t0];
    let Some(t1) = edge.t1 else {
        return (mesh.outline && drawn(f0)).then_some(Kind::Feature);
    };
    let f1 = prepared.facing[t1];
    if f0 == Facing::Degenerate || f1 == Facing::Degenerate || !(drawn(f0) || drawn(f1)) {
        return None;
    }
    if mesh.outline {
        if edge.nonmanifold || f0 != f1 {
            return Some(Kind::Feature);
        }
        if prepared.normals[edge.t0].dot(prepared.normals[t1]) < cos_crease {
            return Some(Kind::Feature);
        }
    }
    (mesh.colour_edges && mesh.colours.of(edge.t0) != mesh.colours.of(t1)).then_some(Kind::Colour)
}

/// Draw the lines of one mesh into the frame's overlay.
pub(crate) fn outline_mesh(
    frame: &mut Frame,
    mesh: &SceneMesh,
    prepared: &Prepared,
    view: &View,
    options: &RenderOptions,
) {
    if !mesh.outline && !mesh.colour_edges {
        return;
    }
    if frame.overlay.is_empty() {
        frame.overlay = vec![[0; 4]; frame.colour.len()];
    }
    let cos_crease = options
        .crease_angle_deg
        .clamp(0.0, 180.0)
        .to_radians()
        .cos();
    let ss = frame.ss as f64;
    let fade = 1.0 - mesh.fade.clamp(0.0, 1.0);
    let feature = LineStyle {
        radius: 0.5 * options.outline_width.max(0.0) * ss,
        colour: options.outline_colour,
        opacity: fade,
    };
    let colour = LineStyle {
        radius: 0.5 * options.colour_edge_width.max(0.0) * ss,
        colour: options.colour_edge_colour,
        opacity: options.colour_edge_opacity.clamp(0.0, 1.0) * fade,
    };
    for edge in edges(mesh) {
        let style = match classify(&edge, mesh, prepared, cos_crease) {
            Some(Kind::Feature) => &feature,
            Some(Kind::Colour) => &colour,
            None => continue,
        };
        let (a, b) = (prepared.camera[edge.a], prepared.camera[edge.b]);
        draw_edge(frame, view, a, b, style);
    }
}

struct LineStyle {
    /// Half width in samples.
    radius: f64,
    colour: [u8; 3],
    opacity: f64,
}

/// Draw the visible parts of the segment from `a` to `b` (camera coordinates).
fn draw_edge(frame: &mut Frame, view: &View, mut a: DVec3, mut b: DVec3, style: &LineStyle) {
    if style.radius <= 0.0 || style.opacity <= 0.0 {
        return;
    }
    let perspective = view.focal.is_some();
    if perspective {
        let near = view.near();
        if a.z < near && b.z < near {
            return;
        }
        if a.z < near {
            a += (b - a) * ((near - a.z) / (b.z - a.z));
        } else if b.z < near {
            b += (a - b) * ((near - b.z) / (a.z - b.z));
        }
    }
    let ss = frame.ss as f64;
    let (Some(pa), Some(pb)) = (view.camera_to_pixel(a), view.camera_to_pixel(b)) else {
        return;
    };
    let (p0, p1) = (DVec2::new(pa.x, pa.y) * ss, DVec2::new(pb.x, pb.y) * ss);
    if !p0.is_finite() || !p1.is_finite() {
        return;
    }
    let (w, h) = (frame.width as f64, frame.height as f64);
    let reach = style.radius + 1.0;
    if p0.x.max(p1.x) < -reach
        || p0.x.min(p1.x) > w + reach
        || p0.y.max(p1.y) < -reach
        || p0.y.min(p1.y) > h + reach
    {
        return;
    }
    let depth_at = |t: f64| {
        if perspective {
            1.0 / ((1.0 - t) / a.z + t / b.z)
        } else {
            a.z + (b.z - a.z) * t
        }
    };
    // Visibility along the edge every half sample: the edge point against the
    // farthest depth around it, with a bias of a few samples' world size, so that
    // an edge lying on the surface it bounds always passes and an edge behind
    // another surface fails.
    let length = (p1 - p0).length();
    let steps = ((length / 0.5).ceil() as usize).clamp(1, 1 << 20);
    let visible: Vec<bool> = (0..=steps)
        .map(|k| {
            let t = k as f64 / steps as f64;
            let p = p0 + (p1 - p0) * t;
            let z = depth_at(t);
            let bias = 3.0 * view.pixel_size(z) / ss + 1e-7 * z.abs();
            z <= farthest_around(frame, p) as f64 + bias
        })
        .collect();
    if !visible.iter().any(|&v| v) {
        return;
    }
    let r = style.radius;
    let x0 = (p0.x.min(p1.x) - r - 1.0).floor().max(0.0) as usize;
    let x1 = ((p0.x.max(p1.x) + r + 1.0).ceil().min(w - 1.0)).max(0.0) as usize;
    let y0 = (p0.y.min(p1.y) - r - 1.0).floor().max(0.0) as usize;
    let y1 = ((p0.y.max(p1.y) + r + 1.0).ceil().min(h - 1.0)).max(0.0) as usize;
    let d = p1 - p0;
    let len2 = d.length_squared();
    let reach = r + 1.0;
    for y in y0..=y1 {
        // Only the part of the row near the segment: long diagonal edges would
        // otherwise cost their whole bounding box.
        let qy = y as f64 + 0.5;
        let (t_lo, t_hi) = if d.y.abs() < 1e-9 {
            if (p0.y - qy).abs() > reach {
                continue;
            }
            (0.0, 1.0)
        } else {
            let ta = (qy - reach - p0.y) / d.y;
            let tb = (qy + reach - p0.y) / d.y;
            (ta.min(tb).max(0.0), ta.max(tb).min(1.0))
        };
        if t_lo > t_hi {
            continue;
        }
        let xa = p0.x + d.x * t_lo;
        let xb = p0.x + d.x * t_hi;
        let row_x0 = ((xa.min(xb) - reach).floor().max(x0 as f64)) as usize;
        let row_x1 = ((xa.max(xb) + reach).ceil().min(x1 as f64)) as usize;
        for x in row_x0..=row_x1 {
            let q = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
            let t = if len2 > 0.0 {
                ((q - p0).dot(d) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let dist = (q - (p0 + d * t)).length();
            // Coverage falls off over one sample at the rim: smooth even without
            // supersampling.
            let coverage = (r + 0.5 - dist).clamp(0.0, 1.0);
            if coverage <= 0.0 || !visible[(t * steps as f64).round() as usize] {
                continue;
            }
            let alpha = (coverage * style.opacity * 255.0).round() as u8;
            let slot = &mut frame.overlay[y * frame.width + x];
            if alpha > slot[3] {
                *slot = [style.colour[0], style.colour[1], style.colour[2], alpha];
            }
        }
    }
}

/// Largest depth in the 3×3 samples around `p` (infinity off the frame or where
/// nothing was drawn).
fn farthest_around(frame: &Frame, p: DVec2) -> f32 {
    let (cx, cy) = (p.x.floor() as i64, p.y.floor() as i64);
    let mut far = f32::NEG_INFINITY;
    for y in cy - 1..=cy + 1 {
        for x in cx - 1..=cx + 1 {
            if x < 0 || y < 0 || x >= frame.width as i64 || y >= frame.height as i64 {
                return f32::INFINITY;
            }
            far = far.max(frame.depth[y as usize * frame.width + x as usize]);
        }
    }
    far
}
