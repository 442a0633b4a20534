//! A uniform grid over points (corners) for "which points lie near here" queries.

use glam::DVec3;
use rustc_hash::FxHashMap;

pub struct PointGrid {
    cell: f64,
    cells: FxHashMap<[i64; 3], Vec<u32>>,
    points: Vec<DVec3>,
}

impl PointGrid {
    pub fn new(points: Vec<DVec3>, cell: f64) -> PointGrid {
        let cell = cell.max(f64::MIN_POSITIVE);
        let mut cells: FxHashMap<[i64; 3], Vec<u32>> = FxHashMap::default();
        for (i, &p) in points.iter().enumerate() {
            cells
                .entry(Self::key_of(p, cell))
                .or_default()
                .push(i as u32);
        }
        PointGrid {
            cell,
            cells,
            points,
        }
    }

    fn key_of(p: DVec3, cell: f64) -> [i64; 3] {
        let q = (p / cell).floor();
        [q.x as i64, q.y as i64, q.z as i64]
    }

    /// The range of cells `for_each_within(p, radius, …)` looks at.
    pub fn cell_range(&self, p: DVec3, radius: f64) -> ([i64; 3], [i64; 3]) {
        (
            Self::key_of(p - DVec3::splat(radius), self.cell),
            Self::key_of(p + DVec3::splat(radius), self.cell),
        )
    }

    /// Append the points of the cells from `lo` to `hi` (inclusive) to `out`, in the
    /// order `for_each_within` visits them: for many queries in one range (samples
    /// near each other), collect once and test each query against the list.
    pub fn points_in_range(&self, lo: [i64; 3], hi: [i64; 3], out: &mut Vec<u32>) {
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    out.extend(self.cells.get(&[x, y, z]).into_iter().flatten());
                }
            }
        }
    }

    pub fn point(&self, i: u32) -> DVec3 {
        self.points[i as usize]
    }

    /// Visit every point within `radius` of `p` (exact distance test).
    pub fn for_each_within(&self, p: DVec3, radius: f64, mut visit: impl FnMut(u32, DVec3)) {
        let lo = Self::key_of(p - DVec3::splat(radius), self.cell);
        let hi = Self::key_of(p + DVec3::splat(radius), self.cell);
        let r2 = radius * radius;
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    for &i in self.cells.get(&[x, y, z]).into_iter().flatten() {
                        let q = self.points[i as usize];
                        if q.distance_squared(p) <= r2 {
                            visit(i, q);
                        }
                    }
                }
            }
        }
    }

    /// Visit every point within `radius` of the segment a–b, each once.
    pub fn for_each_near_segment(
        &self,
        a: DVec3,
        b: DVec3,
        radius: f64,
        mut visit: impl FnMut(u32, DVec3),
    ) {
        let lo = Self::key_of(a.min(b) - DVec3::splat(radius), self.cell);
        let hi = Self::key_of(a.max(b) + DVec3::splat(radius), self.cell);
        let cells = (hi[0] - lo[0] + 1) * (hi[1] - lo[1] + 1) * (hi[2] - lo[2] + 1);
        let r2 = radius * radius;
        let near = |q: DVec3| segment_distance_squared(q, a, b) <= r2;
        if cells as usize > self.cells.len() {
            // A long diagonal segment: scanning the occupied cells is cheaper.
            for list in self.cells.values() {
                for &i in list {
                    let q = self.points[i as usize];
                    if near(q) {
                        visit(i, q);
                    }
                }
            }
            return;
        }
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    for &i in self.cells.get(&[x, y, z]).into_iter().flatten() {
                        let q = self.points[i as usize];
                        if near(q) {
                            visit(i, q);
                        }
                    }
                }
            }
        }
    }
}

/// Squared distance from `p` to the segment a–b.
pub fn segment_distance_squared(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t).distance_squared(p)
}
