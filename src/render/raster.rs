//! Z-buffered triangle filling into a supersampled frame, with flat Lambert shading.

use glam::DVec3;

use super::camera::View;
use super::scene::{Lighting, SceneMesh};

/// Colour, depth and line overlay at sample resolution (`ss`×`ss` samples a pixel).
pub(crate) struct Frame {
    pub width: usize,
    pub height: usize,
    pub ss: u32,
    pub colour: Vec<[u8; 3]>,
    /// Camera depth of the nearest surface; infinity where nothing was drawn.
    pub depth: Vec<f32>,
    /// Line colour and opacity, composited over `colour` when downsampling. Kept
    /// apart so overlapping line pieces do not darken twice.
    pub overlay: Vec<[u8; 4]>,
}

impl Frame {
    pub fn new(width: usize, height: usize, ss: u32, background: [u8; 3]) -> Frame {
        let n = width * height;
        Frame {
            width,
            height,
            ss,
            colour: vec![background; n],
            depth: vec![f32::INFINITY; n],
            overlay: Vec::new(),
        }
    }

    /// Average each `ss`×`ss` block into one output pixel.
    pub fn downsample(&self) -> Vec<[u8; 3]> {
        let ss = self.ss as usize;
        let (w, h) = (self.width / ss, self.height / ss);
        let mut out = Vec::with_capacity(w * h);
        let area = (ss * ss) as u32;
        for y in 0..h {
            for x in 0..w {
                let mut sum = [0u32; 3];
                for sy in 0..ss {
                    let row = (y * ss + sy) * self.width + x * ss;
                    for i in row..row + ss {
                        let mut c = self.colour[i].map(u32::from);
                        if let Some(&[r, g, b, a]) = self.overlay.get(i)
                            && a > 0
                        {
                            let a = u32::from(a);
                            for (ck, lk) in c.iter_mut().zip([r, g, b]) {
                                *ck = (*ck * (255 - a) + u32::from(lk) * a + 127) / 255;
                            }
                        }
                        for k in 0..3 {
                            sum[k] += c[k];
                        }
                    }
                }
                out.push(sum.map(|s| ((s + area / 2) / area) as u8));
            }
        }
        out
    }
}

/// Which way a triangle faces the eye.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Facing {
    Front,
    Back,
    /// Zero area in the world: no normal, never drawn.
    Degenerate,
}

/// Per-mesh data shared by filling and outlining.
pub(crate) struct Prepared {
    /// Camera coordinates of every vertex.
    pub camera: Vec<DVec3>,
    /// Unit world normals (zero for degenerate triangles), outward for the placed
    /// mesh even under a mirroring transform.
    pub normals: Vec<DVec3>,
    pub facing: Vec<Facing>,
}

/// Triangle `t` as three valid vertex indices, or `None` if an index is out of range.
pub(crate) fn corners(mesh: &SceneMesh, t: usize) -> Option<[usize; 3]> {
    let n = mesh.mesh.positions.len();
    let tri = mesh.mesh.triangles[t].map(|i| i as usize);
    tri.iter().all(|&i| i < n).then_some(tri)
}

pub(crate) fn prepare(mesh: &SceneMesh, view: &View) -> Prepared {
    let world: Vec<DVec3> = mesh.mesh.positions.iter().map(|&p| mesh.world(p)).collect();
    let camera = world.iter().map(|&p| view.to_camera(p)).collect();
    let mirrored = mesh
        .transform
        .is_some_and(|t| t.matrix3.determinant() < 0.0);
    let mut normals = Vec::with_capacity(mesh.mesh.triangles.len());
    let mut facing = Vec::with_capacity(mesh.mesh.triangles.len());
    for t in 0..mesh.mesh.triangles.len() {
        let Some([a, b, c]) = corners(mesh, t) else {
            normals.push(DVec3::ZERO);
            facing.push(Facing::Degenerate);
            continue;
        };
        let (pa, pb, pc) = (world[a], world[b], world[c]);
        let mut n = (pb - pa).cross(pc - pa).normalize_or_zero();
        if mirrored {
            n = -n;
        }
        // Facing from the world normal, not the projected winding, so a triangle
        // clipped by the near plane is classified like its neighbours.
        let towards_eye = match view.focal {
            None => view.back,
            Some(_) => view.eye - (pa + pb + pc) / 3.0,
        };
        let f = if n == DVec3::ZERO || !n.is_finite() {
            Facing::Degenerate
        } else if n.dot(towards_eye) > 0.0 {
            Facing::Front
        } else {
            Facing::Back
        };
        normals.push(n);
        facing.push(f);
    }
    Prepared {
        camera,
        normals,
        facing,
    }
}

/// Shaded colour of a triangle: Lambert lighting, then the mesh's fade.
pub(crate) fn shade(
    base: [u8; 3],
    normal_camera: DVec3,
    lighting: &Lighting,
    fade: f64,
    background: [u8; 3],
) -> [u8; 3] {
    let s = lighting.shade(normal_camera);
    let fade = fade.clamp(0.0, 1.0);
    let mut out = [0u8; 3];
    for k in 0..3 {
        let lit = base[k] as f64 * s;
        out[k] = (lit * (1.0 - fade) + background[k] as f64 * fade)
            .round()
            .clamp(0.0, 255.0) as u8;
    }
    out
}

/// Draw every visible triangle of one mesh.
pub(crate) fn fill_mesh(
    frame: &mut Frame,
    mesh: &SceneMesh,
    prepared: &Prepared,
    view: &View,
    lighting: &Lighting,
    background: [u8; 3],
) {
    let ss = frame.ss as f64;
    let near = view.near();
    for t in 0..mesh.mesh.triangles.len() {
        let facing = prepared.facing[t];
        let normal = match facing {
            Facing::Front => prepared.normals[t],
            Facing::Back if mesh.two_sided => -prepared.normals[t],
            _ => continue,
        };
        let Some(idx) = corners(mesh, t) else {
            continue;
        };
        let colour = shade(
            mesh.colours.of(t),
            view.direction_to_camera(normal),
            lighting,
            mesh.fade,
            background,
        );
        let cam = idx.map(|i| prepared.camera[i]);
        let to_sample = |c: DVec3| {
            view.camera_to_pixel(c)
                .map(|p| DVec3::new(p.x * ss, p.y * ss, p.z))
        };
        if view.focal.is_none() || cam.iter().all(|c| c.z > near) {
            if let [Some(a), Some(b), Some(c)] = cam.map(to_sample) {
                fill_triangle(frame, [a, b, c], colour, view.focal.is_some());
            }
        } else {
            // Perspective with a corner behind the near plane: clip, then fan.
            let polygon = clip_near(&cam, near);
            let pts: Vec<DVec3> = polygon.iter().filter_map(|&c| to_sample(c)).collect();
            for k in 1..pts.len().saturating_sub(1) {
                fill_triangle(frame, [pts[0], pts[k], pts[k + 1]], colour, true);
            }
        }
    }
}

/// The part of a triangle (camera coordinates) with depth at least `near`.
fn clip_near(tri: &[DVec3; 3], near: f64) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(4);
    for k in 0..3 {
        let (a, b) = (tri[k], tri[(k + 1) % 3]);
        let (ina, inb) = (a.z >= near, b.z >= near);
        if ina {
            out.push(a);
        }
        if ina != inb {
            let s = (near - a.z) / (b.z - a.z);
            out.push(a + (b - a) * s);
        }
    }
    out
}

/// Fill a triangle given in sample coordinates (x, y, camera depth). Depth is
/// interpolated linearly in screen space for orthographic views and as 1/depth for
/// perspective ones, which is what is linear there.
pub(crate) fn fill_triangle(frame: &mut Frame, v: [DVec3; 3], colour: [u8; 3], perspective: bool) {
    if v.iter().any(|p| !p.is_finite()) {
        return;
    }
    let [a, mut b, mut c] = v;
    let mut area = (b.x - a.x) * (c.y - a.y) - (b.y - a.y) * (c.x - a.x);
    if area < 0.0 {
        std::mem::swap(&mut b, &mut c);
        area = -area;
    }
    if area <= 1e-12 {
        return;
    }
    let (w, h) = (frame.width as f64, frame.height as f64);
    let xmin = a.x.min(b.x).min(c.x).floor().max(0.0);
    let xmax = (a.x.max(b.x).max(c.x).ceil() - 1.0).min(w - 1.0);
    let ymin = a.y.min(b.y).min(c.y).floor().max(0.0);
    let ymax = (a.y.max(b.y).max(c.y).ceil() - 1.0).min(h - 1.0);
    if xmin > xmax || ymin > ymax {
        return;
    }
    let attr = |p: DVec3| if perspective { 1.0 / p.z } else { p.z };
    let (a0, a1, a2) = (attr(a), attr(b), attr(c));
    let (e1, e2) = (b - a, c - a);
    let ddx = ((a1 - a0) * e2.y - (a2 - a0) * e1.y) / area;
    let ddy = ((a2 - a0) * e1.x - (a1 - a0) * e2.x) / area;
    // Edge functions w = A·x + B·y + C, non-negative inside (counter-clockwise in
    // these y-down coordinates after the swap above).
    let edges = [(b, c), (c, a), (a, b)].map(|(p, q)| {
        let ea = -(q.y - p.y);
        let eb = q.x - p.x;
        (ea, eb, -(ea * p.x + eb * p.y))
    });
    let (x0, x1) = (xmin as usize, xmax as usize);
    for y in ymin as usize..=ymax as usize {
        let py = y as f64 + 0.5;
        // Solve each edge for the run of samples on its inner side, so rows of thin
        // triangles cost nothing for the empty part of the box.
        let mut lo = x0 as f64;
        let mut hi = x1 as f64;
        for &(ea, eb, ec) in &edges {
            let at0 = ea * (x0 as f64 + 0.5) + eb * py + ec;
            if ea > 0.0 {
                lo = lo.max(x0 as f64 + (-at0 / ea).ceil());
            } else if ea < 0.0 {
                hi = hi.min(x0 as f64 + (at0 / -ea).floor());
            } else if at0 < 0.0 {
                hi = -1.0;
            }
        }
        if lo > hi {
            continue;
        }
        let row = y * frame.width;
        let base = a0 + ddy * (py - a.y);
        for x in lo as usize..=hi as usize {
            let value = base + ddx * (x as f64 + 0.5 - a.x);
            let depth = if perspective { 1.0 / value } else { value } as f32;
            let i = row + x;
            if depth < frame.depth[i] {
                frame.depth[i] = depth;
                frame.colour[i] = colour;
            }
        }
    }
}
