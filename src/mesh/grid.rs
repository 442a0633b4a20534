//! A uniform grid over a mesh's surface for "is a triangle within ε of this point?"
//! queries at one fixed, small radius.
//!
//! The symmetry check asks this for every sample of every compared context, millions
//! of times on a real model. A BVH over triangles answers badly there: CAD exports cut
//! large faces with holes into long fans of thin triangles whose boxes overlap, and a
//! point query then opens a hundred boxes and tests dozens of triangles (measured on
//! the corpus temple: 135 nodes and 49 triangles per query). Here each triangle is
//! listed in exactly the cells its ε-neighbourhood can reach (an exact triangle–box
//! overlap test, so a long triangle is in the cells along it, not in its whole
//! bounding box), and a query looks at the one cell that holds the point.

use glam::DVec3;
use rustc_hash::FxHashMap;

use super::Mesh;

/// Triangles by grid cell, each in every cell that its points within `radius` reach.
#[derive(Debug, Clone)]
pub struct SurfaceGrid {
    cell: f64,
    radius: f64,
    /// Cell → range into `triangles`.
    cells: FxHashMap<[i64; 3], (u32, u32)>,
    triangles: Vec<u32>,
}

/// At most this many cells along the model's longest side, so memory stays bounded
/// whatever the radius.
const MAX_CELLS_PER_SIDE: f64 = 256.0;

impl SurfaceGrid {
    /// A grid for queries of radius up to `radius` (> 0), with cells of about
    /// `cell_hint` (raised so the model is at most 256 cells across).
    pub fn new(mesh: &Mesh, radius: f64, cell_hint: f64) -> SurfaceGrid {
        let (lo, hi) = bounds(mesh);
        let longest = (hi - lo).max_element();
        let cell = cell_hint
            .max(longest / MAX_CELLS_PER_SIDE)
            .max(4.0 * radius)
            .max(f64::MIN_POSITIVE);
        // Slack against rounding in the overlap test: a triangle is listed in a cell
        // when it comes within radius + slack of it.
        let reach = radius + 1e-9 * longest.max(1.0);
        let half = DVec3::splat(0.5 * cell + reach);
        let mut pairs: Vec<([i64; 3], u32)> = Vec::new();
        for t in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(t);
            let tlo = a.min(b).min(c) - DVec3::splat(reach);
            let thi = a.max(b).max(c) + DVec3::splat(reach);
            let (k0, k1) = (cell_of(tlo, cell), cell_of(thi, cell));
            for x in k0[0]..=k1[0] {
                for y in k0[1]..=k1[1] {
                    for z in k0[2]..=k1[2] {
                        let centre = (DVec3::new(x as f64, y as f64, z as f64) + 0.5) * cell;
                        if triangle_overlaps_box(a - centre, b - centre, c - centre, half) {
                            pairs.push(([x, y, z], t as u32));
                        }
                    }
                }
            }
        }
        pairs.sort_unstable();
        let mut cells = FxHashMap::default();
        let mut triangles = Vec::with_capacity(pairs.len());
        let mut i = 0;
        while i < pairs.len() {
            let key = pairs[i].0;
            let start = triangles.len() as u32;
            while i < pairs.len() && pairs[i].0 == key {
                triangles.push(pairs[i].1);
                i += 1;
            }
            cells.insert(key, (start, triangles.len() as u32));
        }
        SurfaceGrid {
            cell,
            radius,
            cells,
            triangles,
        }
    }

    /// The radius the grid was built for.
    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// The triangles that may come within the grid's radius of `p` (those listed in
    /// its cell), ascending; a superset of the answer, for callers with cheaper
    /// tests to run first.
    pub fn near(&self, p: DVec3) -> &[u32] {
        match self.cells.get(&cell_of(p, self.cell)) {
            Some(&(start, end)) => &self.triangles[start as usize..end as usize],
            None => &[],
        }
    }
}

fn bounds(mesh: &Mesh) -> (DVec3, DVec3) {
    mesh.positions.iter().fold(
        (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
        |(lo, hi), &p| (lo.min(p), hi.max(p)),
    )
}

fn cell_of(p: DVec3, cell: f64) -> [i64; 3] {
    let q = (p / cell).floor();
    [q.x as i64, q.y as i64, q.z as i64]
}

/// Does the triangle (a, b, c) meet the box centred at the origin with half-sizes
/// `half`? The separating-axis test on the box's 3 axes, the triangle's normal and the
/// 9 cross products of box axes and triangle edges (Akenine-Möller's formulation).
fn triangle_overlaps_box(a: DVec3, b: DVec3, c: DVec3, half: DVec3) -> bool {
    // Box axes: the triangle's bounding box against the box.
    let (lo, hi) = (a.min(b).min(c), a.max(b).max(c));
    if lo.cmpgt(half).any() || hi.cmplt(-half).any() {
        return false;
    }
    let separated = |axis: DVec3| {
        let (pa, pb, pc) = (axis.dot(a), axis.dot(b), axis.dot(c));
        let r = half.dot(axis.abs());
        pa.min(pb).min(pc) > r || pa.max(pb).max(pc) < -r
    };
    let edges = [b - a, c - b, a - c];
    if separated(edges[0].cross(edges[1])) {
        return false;
    }
    for e in edges {
        for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
            if separated(axis.cross(e)) {
                return false;
            }
        }
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::bvh::{Bvh, closest_point_on_triangle};
    use rand::{RngExt, SeedableRng, rngs::StdRng};

    #[test]
    fn overlap_test_agrees_with_sampling_the_triangle() {
        // A box and triangles around it: whenever a sampled point of the triangle lies
        // inside the box, the test must say they overlap (it may never miss).
        let mut rng = StdRng::seed_from_u64(7);
        let half = DVec3::new(1.0, 0.5, 2.0);
        for _ in 0..2000 {
            let mut v = || {
                DVec3::new(
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-3.0..3.0),
                    rng.random_range(-4.0..4.0),
                )
            };
            let (a, b, c) = (v(), v(), v());
            let overlaps = triangle_overlaps_box(a, b, c, half);
            for i in 0..=20 {
                for j in 0..=(20 - i) {
                    let (s, t) = (i as f64 / 20.0, j as f64 / 20.0);
                    let p = a + (b - a) * s + (c - a) * t;
                    if p.abs().cmple(half).all() {
                        assert!(overlaps, "missed {a} {b} {c}");
                    }
                }
            }
        }
        // And it separates what is clearly apart.
        let far = DVec3::new(5.0, 0.0, 0.0);
        assert!(!triangle_overlaps_box(
            far,
            far + DVec3::Y,
            far + DVec3::Z,
            half
        ));
        // A long thin triangle passing beside the box's corner, whose bounding box
        // contains the whole box.
        let (a, b, c) = (
            DVec3::new(-10.0, 10.0, 0.0),
            DVec3::new(10.0, -10.0, 0.0),
            DVec3::new(10.0, -9.9, 0.0),
        );
        assert!(!triangle_overlaps_box(
            a + DVec3::splat(2.0),
            b + DVec3::splat(2.0),
            c + DVec3::splat(2.0),
            half
        ));
    }

    #[test]
    fn queries_agree_with_the_bvh() {
        // A mesh of long thin triangles (a fan) and random points near it: the grid's
        // answer equals the BVH's.
        let mut mesh = Mesh::default();
        let n = 40;
        mesh.positions.push(DVec3::ZERO);
        for i in 0..=n {
            let angle = i as f64 / n as f64 * std::f64::consts::FRAC_PI_2;
            mesh.positions
                .push(DVec3::new(50.0 * angle.cos(), 50.0 * angle.sin(), 0.0));
        }
        for i in 0..n as u32 {
            mesh.triangles.push([0, i + 1, i + 2]);
        }
        let bvh = Bvh::new(&mesh);
        let eps = 0.01;
        let grid = SurfaceGrid::new(&mesh, eps, 0.5);
        let mut rng = StdRng::seed_from_u64(11);
        let mut hits = 0;
        for _ in 0..20000 {
            let p = DVec3::new(
                rng.random_range(-1.0..51.0),
                rng.random_range(-1.0..51.0),
                rng.random_range(-0.02..0.02),
            );
            let accept = |t: u32| !t.is_multiple_of(3);
            let want = bvh.any_within(&mesh, p, eps, accept);
            let got = grid.near(p).iter().any(|&t| {
                let [a, b, c] = mesh.corners(t as usize);
                closest_point_on_triangle(p, a, b, c).distance(p) <= eps && accept(t)
            });
            assert_eq!(got, want, "{p}");
            hits += want as usize;
        }
        assert!(hits > 1000 && hits < 19000, "{hits}");
    }
}
