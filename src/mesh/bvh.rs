//! A bounding-volume hierarchy over a mesh's triangles: "which triangles come within
//! distance d of this point" and closest-point queries. Symmetry verification (Sec. 3)
//! asks these questions thousands of times per corner pair.
//!
//! Written here rather than taken from a crate because we need every triangle within a
//! distance (to test normals at creases, where the closest triangle alone is
//! ambiguous), on our own f64 mesh, with no conversion.

use glam::DVec3;

use super::{BoundingBox, Mesh};

#[derive(Debug, Clone)]
struct Node {
    bounds: BoundingBox,
    /// Leaf: range into `order`; inner: children at `first` and `first + 1`.
    first: u32,
    count: u32,
}

/// Static BVH over the triangles of one mesh (median split on the longest axis).
#[derive(Debug, Clone)]
pub struct Bvh {
    nodes: Vec<Node>,
    order: Vec<u32>,
}

const LEAF_SIZE: usize = 4;

fn box_distance_squared(b: &BoundingBox, p: DVec3) -> f64 {
    let d = (b.min - p).max(p - b.max).max(DVec3::ZERO);
    d.length_squared()
}

/// Closest point to `p` on triangle (a, b, c) (Ericson, Real-Time Collision Detection
/// 5.1.5).
pub fn closest_point_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return a + ab * v;
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return a + ac * w;
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return b + (c - b) * w;
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    a + ab * v + ac * w
}

impl Bvh {
    pub fn new(mesh: &Mesh) -> Bvh {
        let n = mesh.triangles.len();
        let boxes: Vec<BoundingBox> = (0..n)
            .map(|t| {
                BoundingBox::around(mesh.corners(t)).unwrap_or(BoundingBox {
                    min: DVec3::ZERO,
                    max: DVec3::ZERO,
                })
            })
            .collect();
        let centers: Vec<DVec3> = boxes.iter().map(|b| b.center()).collect();
        let mut order: Vec<u32> = (0..n as u32).collect();
        let mut nodes = Vec::with_capacity(2 * n / LEAF_SIZE + 1);
        nodes.push(Node {
            bounds: BoundingBox {
                min: DVec3::ZERO,
                max: DVec3::ZERO,
            },
            first: 0,
            count: n as u32,
        });
        // Iterative build: (node index, start, end).
        let mut stack = vec![(0usize, 0usize, n)];
        while let Some((node, start, end)) = stack.pop() {
            let bounds = BoundingBox::around(order[start..end].iter().flat_map(|&t| {
                let b = &boxes[t as usize];
                [b.min, b.max]
            }))
            .unwrap_or(BoundingBox {
                min: DVec3::ZERO,
                max: DVec3::ZERO,
            });
            nodes[node].bounds = bounds;
            if end - start <= LEAF_SIZE {
                nodes[node].first = start as u32;
                nodes[node].count = (end - start) as u32;
                continue;
            }
            let size = bounds.size();
            let axis = if size.x >= size.y && size.x >= size.z {
                0
            } else if size.y >= size.z {
                1
            } else {
                2
            };
            let mid = start + (end - start) / 2;
            order[start..end].select_nth_unstable_by(mid - start, |&a, &b| {
                centers[a as usize][axis].total_cmp(&centers[b as usize][axis])
            });
            let left = nodes.len();
            let empty = Node {
                bounds,
                first: 0,
                count: 0,
            };
            nodes.push(empty.clone());
            nodes.push(empty);
            nodes[node].first = left as u32;
            nodes[node].count = 0;
            stack.push((left, start, mid));
            stack.push((left + 1, mid, end));
        }
        Bvh { nodes, order }
    }

    /// Call `visit(triangle)` for every triangle whose bounding box comes within
    /// `radius` of `p` (a superset of the triangles within `radius`) until it returns
    /// `false`; returns whether the walk was stopped.
    fn walk_near(&self, p: DVec3, radius: f64, mut visit: impl FnMut(u32) -> bool) -> bool {
        if self.order.is_empty() {
            return false;
        }
        let r2 = radius * radius;
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            if box_distance_squared(&node.bounds, p) > r2 {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.first as usize..(node.first + node.count) as usize] {
                    if !visit(t) {
                        return true;
                    }
                }
            } else {
                stack.push(node.first);
                stack.push(node.first + 1);
            }
        }
        false
    }

    /// Call `visit(triangle)` for every triangle whose bounding box comes within
    /// `radius` of `p` (a superset of the triangles within `radius`).
    pub fn for_each_near(&self, p: DVec3, radius: f64, mut visit: impl FnMut(u32)) {
        self.walk_near(p, radius, |t| {
            visit(t);
            true
        });
    }

    /// Triangles within `radius` of `p` (exact distance), with their closest points.
    pub fn triangles_within(&self, mesh: &Mesh, p: DVec3, radius: f64) -> Vec<(u32, DVec3)> {
        let mut out = Vec::new();
        let r2 = radius * radius;
        self.for_each_near(p, radius, |t| {
            let [a, b, c] = mesh.corners(t as usize);
            let q = closest_point_on_triangle(p, a, b, c);
            if q.distance_squared(p) <= r2 {
                out.push((t, q));
            }
        });
        out
    }

    /// Is there a triangle within `radius` of `p` for which `accept(triangle)` holds?
    pub fn any_within(
        &self,
        mesh: &Mesh,
        p: DVec3,
        radius: f64,
        mut accept: impl FnMut(u32) -> bool,
    ) -> bool {
        let r2 = radius * radius;
        self.walk_near(p, radius, |t| {
            let [a, b, c] = mesh.corners(t as usize);
            // Stop at the first triangle that is close enough and accepted.
            !(closest_point_on_triangle(p, a, b, c).distance_squared(p) <= r2 && accept(t))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csg::Solid;

    #[test]
    fn near_queries_match_brute_force() {
        let mesh = Solid::sphere(5.0, 24)
            .union(&Solid::cuboid(DVec3::new(4.0, 4.0, 9.0)))
            .to_mesh();
        let bvh = Bvh::new(&mesh);
        let mut seed = 12345u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 16.0 - 8.0
        };
        for _ in 0..200 {
            let p = DVec3::new(next(), next(), next());
            let radius = next().abs() * 0.3;
            let mut fast: Vec<u32> = bvh
                .triangles_within(&mesh, p, radius)
                .into_iter()
                .map(|(t, _)| t)
                .collect();
            fast.sort_unstable();
            let slow: Vec<u32> = (0..mesh.triangles.len() as u32)
                .filter(|&t| {
                    let [a, b, c] = mesh.corners(t as usize);
                    closest_point_on_triangle(p, a, b, c).distance(p) <= radius
                })
                .collect();
            assert_eq!(fast, slow);
            assert_eq!(bvh.any_within(&mesh, p, radius, |_| true), !slow.is_empty());
        }
    }

    #[test]
    fn closest_point_regions() {
        let (a, b, c) = (DVec3::ZERO, DVec3::X, DVec3::Y);
        let inside = closest_point_on_triangle(DVec3::new(0.2, 0.2, 3.0), a, b, c);
        assert!(inside.distance(DVec3::new(0.2, 0.2, 0.0)) < 1e-15);
        assert_eq!(
            closest_point_on_triangle(DVec3::new(-1.0, -1.0, 0.0), a, b, c),
            a
        );
        assert_eq!(
            closest_point_on_triangle(DVec3::new(0.5, -2.0, 0.0), a, b, c),
            DVec3::new(0.5, 0.0, 0.0)
        );
        assert_eq!(
            closest_point_on_triangle(DVec3::new(2.0, 2.0, 0.0), a, b, c),
            DVec3::new(0.5, 0.5, 0.0)
        );
    }
}
