//! Exact areas of rigid tiles: for each corner, the surface inside its r-ball and
//! closer to it than to any other corner (DESIGN.md, "Tiles"), by clipping each
//! nearby triangle against the ball's cross-section and the Voronoi half-planes.
//!
//! The section of the ball by a triangle's plane is a disk, replaced here by the
//! regular 96-gon of the same area; everything else is exact. Tiles of one corner
//! class therefore get the same area (up to rounding), which sampled counts cannot
//! promise for small tiles.

use glam::{DVec2, DVec3};

use super::grid::PointGrid;
use crate::features::Features;
use crate::mesh::Mesh;
use crate::mesh::bvh::Bvh;
use crate::progress::Progress;
use crate::symmetry::context::plane_basis;

const DISK_SIDES: usize = 96;

/// Keep the part of a convex polygon where `normal · p ≤ offset`, written into `out`
/// (a reused buffer: this runs about a hundred times per triangle near a corner).
fn clip_into(polygon: &[DVec2], normal: DVec2, offset: f64, out: &mut Vec<DVec2>) {
    out.clear();
    for k in 0..polygon.len() {
        let (a, b) = (polygon[k], polygon[(k + 1) % polygon.len()]);
        let (da, db) = (normal.dot(a) - offset, normal.dot(b) - offset);
        if da <= 0.0 {
            out.push(a);
        }
        if (da < 0.0 && db > 0.0) || (da > 0.0 && db < 0.0) {
            out.push(a + (b - a) * (da / (da - db)));
        }
    }
}

/// Clip `polygon` in place (through the scratch buffer `spare`). A half-plane that
/// holds every vertex leaves the polygon exactly as it is, so it is skipped: most of
/// the disk's sides miss a small triangle.
fn clip(polygon: &mut Vec<DVec2>, spare: &mut Vec<DVec2>, normal: DVec2, offset: f64) {
    if polygon.iter().all(|&p| normal.dot(p) - offset <= 0.0) {
        return;
    }
    clip_into(polygon, normal, offset, spare);
    std::mem::swap(polygon, spare);
}

fn polygon_area(polygon: &[DVec2]) -> f64 {
    let mut twice = 0.0;
    for k in 0..polygon.len() {
        let (a, b) = (polygon[k], polygon[(k + 1) % polygon.len()]);
        twice += a.perp_dot(b);
    }
    0.5 * twice.abs()
}

/// Area of every corner's rigid tile, and of each (corner, region) piece of it.
pub fn rigid_areas(
    mesh: &Mesh,
    features: &Features,
    bvh: &Bvh,
    corners: &PointGrid,
    radius: f64,
    progress: Progress,
) -> (Vec<f64>, Vec<Vec<(u32, f64)>>) {
    const WHAT: &str = "tiles: corner areas";
    let n = features.corners.len();
    let mut total = vec![0.0; n];
    let mut per_region: Vec<Vec<(u32, f64)>> = vec![Vec::new(); n];
    // Radius of the regular polygon with the disk's area.
    let step = std::f64::consts::TAU / DISK_SIDES as f64;
    let equal_area = (std::f64::consts::PI / (DISK_SIDES as f64 * 0.5 * step.sin())).sqrt();
    let sides: Vec<DVec2> = (0..DISK_SIDES)
        .map(|k| {
            let angle = (k as f64 + 0.5) * step;
            DVec2::new(angle.cos(), angle.sin())
        })
        .collect();
    let (mut polygon, mut spare) = (Vec::new(), Vec::new());
    for (c, corner) in features.corners.iter().enumerate() {
        progress(WHAT, c, n);
        let center = corner.position;
        let mut neighbours: Vec<DVec3> = Vec::new();
        corners.for_each_within(center, 2.0 * radius, |d, q| {
            if d as usize != c {
                neighbours.push(q);
            }
        });
        for (t, _) in bvh.triangles_within(mesh, center, radius) {
            let region = features.region_of_triangle[t as usize];
            let normal = features.regions[region as usize].normal;
            if normal == DVec3::ZERO {
                continue;
            }
            let [a, b, cc] = mesh.corners(t as usize);
            let depth = normal.dot(center - a);
            let rho2 = radius * radius - depth * depth;
            if rho2 <= 0.0 {
                continue;
            }
            let origin = center - normal * depth;
            let (u, v) = plane_basis(normal);
            let to2 = |p: DVec3| DVec2::new((p - origin).dot(u), (p - origin).dot(v));
            polygon.clear();
            polygon.extend([to2(a), to2(b), to2(cc)]);
            if (polygon[1] - polygon[0]).perp_dot(polygon[2] - polygon[0]) < 0.0 {
                polygon.swap(1, 2);
            }
            // The disk as an equal-area regular polygon: one half-plane per side.
            let apothem = rho2.sqrt() * equal_area * (0.5 * step).cos();
            for &side in &sides {
                clip(&mut polygon, &mut spare, side, apothem);
                if polygon.len() < 3 {
                    break;
                }
            }
            // Voronoi: |p − c| ≤ |p − q|  ⇔  (q − c)·p ≤ (|q|² − |c|²)/2, in the plane.
            for &q in &neighbours {
                if polygon.len() < 3 {
                    break;
                }
                let w = q - center;
                let w2 = DVec2::new(w.dot(u), w.dot(v));
                // p = origin + x u + y v; (q − c)·p = w·origin + w2·(x, y).
                let bound = 0.5 * (q.length_squared() - center.length_squared()) - w.dot(origin);
                if w2.length_squared() < 1e-24 {
                    // The bisector is parallel to the plane: all in or all out.
                    if bound < 0.0 {
                        polygon.clear();
                    }
                    continue;
                }
                clip(&mut polygon, &mut spare, w2, bound);
            }
            if polygon.len() >= 3 {
                let area = polygon_area(&polygon);
                total[c] += area;
                match per_region[c].iter_mut().find(|(r, _)| *r == region) {
                    Some(entry) => entry.1 += area,
                    None => per_region[c].push((region, area)),
                }
            }
        }
    }
    progress(WHAT, n, n);
    (total, per_region)
}
