//! The surface within r of a cut plane: its exact area (triangles clipped to the
//! slab) and deterministic samples for the symmetry test.

use glam::DVec3;

use crate::symmetry::{ContextGeometry, Sample};

pub struct Slab {
    pub area: f64,
    /// Clipped-polygon vertices first (they reject wrong translations fastest), then
    /// a grid on every clipped piece, carrying its region normal.
    pub samples: Vec<Sample>,
}

impl Slab {
    pub fn new(
        geometry: &ContextGeometry,
        d: DVec3,
        offset: f64,
        radius: f64,
        spacing: f64,
    ) -> Slab {
        let mesh = geometry.mesh;
        let (lo, hi) = (offset - radius, offset + radius);
        let mut area = 0.0;
        let mut vertices = Vec::new();
        let mut grid = Vec::new();
        for t in 0..mesh.triangles.len() {
            let corners = mesh.corners(t);
            let projections = corners.map(|p| p.dot(d));
            let (pmin, pmax) = (
                projections.iter().copied().fold(f64::INFINITY, f64::min),
                projections
                    .iter()
                    .copied()
                    .fold(f64::NEG_INFINITY, f64::max),
            );
            if pmax < lo || pmin > hi {
                continue;
            }
            let polygon = clip(&clip(&corners, d, lo), -d, -hi);
            if polygon.len() < 3 {
                continue;
            }
            let normal = geometry.triangle_normals[t];
            vertices.extend(polygon.iter().map(|&point| Sample {
                point,
                normal: None,
            }));
            for k in 1..polygon.len() - 1 {
                let (a, b, c) = (polygon[0], polygon[k], polygon[k + 1]);
                let piece = 0.5 * (b - a).cross(c - a).length();
                area += piece;
                let longest = a.distance(b).max(b.distance(c)).max(c.distance(a));
                let n = ((longest / spacing).ceil() as usize).clamp(1, 64);
                // Centroids of the n² sub-triangles of a regular subdivision.
                for i in 0..n {
                    for j in 0..n - i {
                        let (u, v) = (
                            (i as f64 + 1.0 / 3.0) / n as f64,
                            (j as f64 + 1.0 / 3.0) / n as f64,
                        );
                        grid.push(Sample {
                            point: a + (b - a) * u + (c - a) * v,
                            normal: Some(normal),
                        });
                    }
                }
            }
        }
        vertices.extend(grid);
        Slab {
            area,
            samples: vertices,
        }
    }
}

/// The part of a convex polygon where `n · p ≥ level`.
fn clip(polygon: &[DVec3], n: DVec3, level: f64) -> Vec<DVec3> {
    let mut out = Vec::with_capacity(polygon.len() + 1);
    for i in 0..polygon.len() {
        let (p, q) = (polygon[i], polygon[(i + 1) % polygon.len()]);
        let (dp, dq) = (p.dot(n) - level, q.dot(n) - level);
        if dp >= 0.0 {
            out.push(p);
        }
        if (dp >= 0.0) != (dq >= 0.0) {
            out.push(p + (q - p) * (dp / (dp - dq)));
        }
    }
    out
}
