//! Deterministic surface samples: stratified by area, the same on every run, so that
//! check reports are reproducible.

use glam::DVec3;

use crate::mesh::Mesh;

/// A point on the surface, the triangle it lies on, and the area it stands for.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SurfaceSample {
    pub point: DVec3,
    pub triangle: u32,
    pub area: f64,
}

/// About `count` samples spread over the surface in proportion to area, plus at least
/// one per triangle (its centroid) so that small triangles, often on thin features,
/// are never skipped. Every point lies strictly inside its triangle. Within a triangle the points follow the R2 low-discrepancy
/// sequence (Roberts 2018), folded into the triangle.
pub(crate) fn surface_samples(mesh: &Mesh, count: usize) -> Vec<SurfaceSample> {
    let areas: Vec<f64> = (0..mesh.triangles.len())
        .map(|t| mesh.triangle_area(t))
        .collect();
    let total: f64 = areas.iter().sum();
    let per_area = if total > 0.0 {
        count as f64 / total
    } else {
        0.0
    };
    let mut samples = Vec::with_capacity(count + mesh.triangles.len());
    // Running total, so rounding never loses or gains samples over the whole surface.
    let mut cumulative = 0.0;
    for (t, &area) in areas.iter().enumerate() {
        let before = (cumulative * per_area).floor() as usize;
        cumulative += area;
        let after = (cumulative * per_area).floor() as usize;
        let n = (after - before).max(1);
        let [a, b, c] = mesh.corners(t);
        for k in 0..n {
            let (u, v) = if n == 1 {
                (1.0 / 3.0, 1.0 / 3.0)
            } else {
                // From k = 1: irrational multiples are never 0 and never sum to 1,
                // so no point falls on an edge (where rays would start on a neighbour).
                let j = (k + 1) as f64;
                let u = (j * 0.754_877_666_246_692_7).fract();
                let v = (j * 0.569_840_290_998_053_2).fract();
                if u + v > 1.0 {
                    (1.0 - u, 1.0 - v)
                } else {
                    (u, v)
                }
            };
            samples.push(SurfaceSample {
                point: a + (b - a) * u + (c - a) * v,
                triangle: t as u32,
                area: area / n as f64,
            });
        }
    }
    samples
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csg::Solid;

    #[test]
    fn samples_cover_the_area_and_lie_on_their_triangles() {
        let mesh = Solid::cuboid(DVec3::new(1.0, 2.0, 3.0)).to_mesh();
        let samples = surface_samples(&mesh, 500);
        let area: f64 = samples.iter().map(|s| s.area).sum();
        assert!((area - mesh.surface_area()).abs() < 1e-9);
        assert!(samples.len() >= 500 && samples.len() <= 500 + mesh.triangles.len());
        for s in &samples {
            let [a, b, c] = mesh.corners(s.triangle as usize);
            let q = crate::mesh::bvh::closest_point_on_triangle(s.point, a, b, c);
            assert!(q.distance(s.point) < 1e-12);
            // Strictly inside: off every edge line.
            let n = mesh.triangle_normal(s.triangle as usize);
            for (u, v) in [(a, b), (b, c), (c, a)] {
                assert!((v - u).cross(s.point - u).dot(n) > 1e-9);
            }
        }
        // The same input gives the same samples.
        let again = surface_samples(&mesh, 500);
        assert!(samples.iter().zip(&again).all(|(x, y)| x.point == y.point));
    }
}
