//! A bounding-volume hierarchy over a mesh's triangles: "which triangles come within
//! distance d of this point", closest-point queries and first hits along a ray.
//! Symmetry verification (Sec. 3) asks the first two thousands of times per corner
//! pair; the kit checks (wall thickness, assembly motions) cast rays.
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

/// Where a ray first meets a triangle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RayHit {
    pub triangle: u32,
    /// Distance from the ray origin, in the units of the mesh.
    pub distance: f64,
    pub point: DVec3,
}

/// Distance along the unit `direction` from `origin` at which the ray meets triangle
/// (a, b, c), if it does (Möller–Trumbore). Edges count as part of the triangle so a
/// ray through an edge shared by two triangles cannot slip between them; a ray in the
/// triangle's plane never hits it.
pub fn ray_triangle(origin: DVec3, direction: DVec3, a: DVec3, b: DVec3, c: DVec3) -> Option<f64> {
    let ab = b - a;
    let ac = c - a;
    let p = direction.cross(ac);
    let det = ab.dot(p);
    // Relative threshold: parallel up to rounding, whatever the triangle's size.
    if det.abs() <= 1e-12 * ab.length() * ac.length() {
        return None;
    }
    let inv = 1.0 / det;
    let s = origin - a;
    let u = s.dot(p) * inv;
    if !(0.0..=1.0).contains(&u) {
        return None;
    }
    let q = s.cross(ab);
    let v = direction.dot(q) * inv;
    if v < 0.0 || u + v > 1.0 {
        return None;
    }
    let t = ac.dot(q) * inv;
    (t >= 0.0).then_some(t)
}

/// Entry distance of the ray into box `b` if it enters within `[0, max_distance]`.
fn ray_box_entry(
    b: &BoundingBox,
    origin: DVec3,
    direction: DVec3,
    max_distance: f64,
) -> Option<f64> {
    let (mut near, mut far) = (0.0f64, max_distance);
    for k in 0..3 {
        let (o, d) = (origin[k], direction[k]);
        if d == 0.0 {
            // Parallel to this slab: inside it or never.
            if o < b.min[k] || o > b.max[k] {
                return None;
            }
            continue;
        }
        let (t1, t2) = ((b.min[k] - o) / d, (b.max[k] - o) / d);
        near = near.max(t1.min(t2));
        far = far.min(t1.max(t2));
        if near > far {
            return None;
        }
    }
    Some(near)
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

    /// The triangle nearest to `p` and its distance, or `None` for an empty mesh.
    /// Branch and bound: the nearer child first, and no box farther than the best
    /// triangle so far is opened.
    pub fn nearest(&self, mesh: &Mesh, p: DVec3) -> Option<(u32, f64)> {
        if self.order.is_empty() {
            return None;
        }
        let mut best = (u32::MAX, f64::INFINITY);
        let mut stack = vec![(0u32, box_distance_squared(&self.nodes[0].bounds, p))];
        while let Some((i, d2)) = stack.pop() {
            if d2 >= best.1 {
                continue;
            }
            let node = &self.nodes[i as usize];
            if node.count > 0 {
                for &t in &self.order[node.first as usize..(node.first + node.count) as usize] {
                    let [a, b, c] = mesh.corners(t as usize);
                    let q2 = closest_point_on_triangle(p, a, b, c).distance_squared(p);
                    if q2 < best.1 {
                        best = (t, q2);
                    }
                }
            } else {
                let (l, r) = (node.first, node.first + 1);
                let dl = box_distance_squared(&self.nodes[l as usize].bounds, p);
                let dr = box_distance_squared(&self.nodes[r as usize].bounds, p);
                // Pushed last, popped first: the nearer child.
                if dl <= dr {
                    stack.push((r, dr));
                    stack.push((l, dl));
                } else {
                    stack.push((l, dl));
                    stack.push((r, dr));
                }
            }
        }
        Some((best.0, best.1.sqrt()))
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

    /// The nearest hit along the ray from `origin` in `direction` (any length, not
    /// zero) within `max_distance` (may be infinite), among the triangles for which
    /// `accept(triangle, distance)` holds; the filter lets a caller skip the triangle
    /// a ray starts on.
    pub fn first_hit(
        &self,
        mesh: &Mesh,
        origin: DVec3,
        direction: DVec3,
        max_distance: f64,
        mut accept: impl FnMut(u32, f64) -> bool,
    ) -> Option<RayHit> {
        let direction = direction.normalize_or_zero();
        if self.order.is_empty() || direction == DVec3::ZERO {
            return None;
        }
        let mut best: Option<(u32, f64)> = None;
        let mut limit = max_distance;
        let mut stack = vec![0u32];
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            if ray_box_entry(&node.bounds, origin, direction, limit).is_none() {
                continue;
            }
            if node.count > 0 {
                for &t in &self.order[node.first as usize..(node.first + node.count) as usize] {
                    let [a, b, c] = mesh.corners(t as usize);
                    if let Some(d) = ray_triangle(origin, direction, a, b, c)
                        && d <= limit
                        && accept(t, d)
                    {
                        // Ties go to the lower triangle index, independent of tree order.
                        if best.is_none_or(|(bt, bd)| d < bd || (d == bd && t < bt)) {
                            best = Some((t, d));
                            limit = d;
                        }
                    }
                }
            } else {
                // Visit the child the ray enters first first: hits there prune the other.
                let (l, r) = (node.first, node.first + 1);
                let el = ray_box_entry(&self.nodes[l as usize].bounds, origin, direction, limit);
                let er = ray_box_entry(&self.nodes[r as usize].bounds, origin, direction, limit);
                match (el, er) {
                    (Some(x), Some(y)) if x <= y => stack.extend([r, l]),
                    (Some(_), Some(_)) => stack.extend([l, r]),
                    (Some(_), None) => stack.push(l),
                    (None, Some(_)) => stack.push(r),
                    (None, None) => {}
                }
            }
        }
        best.map(|(triangle, distance)| RayHit {
            triangle,
            distance,
            point: origin + direction * distance,
        })
    }

    /// Does the ray from `origin` along `direction` meet any triangle? The same
    /// answer as `first_hit(.., f64::INFINITY, |_, _| true).is_some()`, but it stops
    /// at the first triangle met, in any order, and keeps its traversal stack in
    /// `stack` (cleared here), so that a caller casting many rays allocates once.
    /// The assembly check casts tens of millions of rays.
    pub fn hits_any(
        &self,
        mesh: &Mesh,
        origin: DVec3,
        direction: DVec3,
        stack: &mut Vec<u32>,
    ) -> bool {
        let direction = direction.normalize_or_zero();
        if self.order.is_empty() || direction == DVec3::ZERO {
            return false;
        }
        stack.clear();
        stack.push(0);
        while let Some(i) = stack.pop() {
            let node = &self.nodes[i as usize];
            if ray_box_entry(&node.bounds, origin, direction, f64::INFINITY).is_none() {
                continue;
            }
            if node.count > 0 {
                let hit = self.order[node.first as usize..(node.first + node.count) as usize]
                    .iter()
                    .any(|&t| {
                        let [a, b, c] = mesh.corners(t as usize);
                        ray_triangle(origin, direction, a, b, c).is_some()
                    });
                if hit {
                    return true;
                }
            } else {
                stack.extend([node.first, node.first + 1]);
            }
        }
        false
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
            let nearest = (0..mesh.triangles.len())
                .map(|t| {
                    let [a, b, c] = mesh.corners(t);
                    closest_point_on_triangle(p, a, b, c).distance(p)
                })
                .fold(f64::INFINITY, f64::min);
            let (t, d) = bvh.nearest(&mesh, p).expect("non-empty mesh");
            assert!((d - nearest).abs() < 1e-12, "{d} against {nearest}");
            let [a, b, c] = mesh.corners(t as usize);
            assert!((closest_point_on_triangle(p, a, b, c).distance(p) - d).abs() < 1e-12);
        }
        assert!(
            Bvh::new(&Mesh::default())
                .nearest(&Mesh::default(), DVec3::ZERO)
                .is_none()
        );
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

    #[test]
    fn first_hit_and_hits_any_match_brute_force() {
        let mesh = Solid::sphere(5.0, 24)
            .union(&Solid::cuboid(DVec3::new(4.0, 4.0, 9.0)))
            .to_mesh();
        let bvh = Bvh::new(&mesh);
        let mut seed = 987654321u64;
        let mut next = || {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        };
        let mut hits = 0;
        for round in 0..300 {
            let origin = DVec3::new(next(), next(), next()) * 8.0;
            let direction = DVec3::new(next(), next(), next());
            // Half the rays limited to 3 mm, so the max distance is exercised too.
            let max_distance = if round % 2 == 0 { f64::INFINITY } else { 3.0 };
            let fast = bvh.first_hit(&mesh, origin, direction, max_distance, |_, _| true);
            let unit = direction.normalize();
            let slow = (0..mesh.triangles.len() as u32)
                .filter_map(|t| {
                    let [a, b, c] = mesh.corners(t as usize);
                    ray_triangle(origin, unit, a, b, c).map(|d| (t, d))
                })
                .filter(|&(_, d)| d <= max_distance)
                .min_by(|x, y| x.1.total_cmp(&y.1).then(x.0.cmp(&y.0)));
            assert_eq!(fast.map(|h| (h.triangle, h.distance)), slow);
            if max_distance.is_infinite() {
                let mut stack = Vec::new();
                assert_eq!(
                    bvh.hits_any(&mesh, origin, direction, &mut stack),
                    slow.is_some(),
                    "hits_any disagrees with the brute force at {origin} along {direction}"
                );
            }
            if let Some(hit) = fast {
                hits += 1;
                let [a, b, c] = mesh.corners(hit.triangle as usize);
                assert!(closest_point_on_triangle(hit.point, a, b, c).distance(hit.point) < 1e-9);
            }
        }
        // Both outcomes occur, so the comparison above tested something.
        assert!(hits > 30 && hits < 270, "{hits} hits");
    }

    #[test]
    fn ray_hits_cube_faces_at_known_distances() {
        let mesh = Solid::cuboid(DVec3::splat(2.0)).to_mesh();
        let bvh = Bvh::new(&mesh);
        // From the centre each axis ray meets a face at distance 1.
        for direction in [DVec3::X, -DVec3::Y, DVec3::Z] {
            let hit = bvh
                .first_hit(&mesh, DVec3::ONE, direction * 5.0, f64::INFINITY, |_, _| {
                    true
                })
                .unwrap();
            assert!((hit.distance - 1.0).abs() < 1e-12);
        }
        // From outside the first face met is the near one (distance 2, not 4).
        let outside = DVec3::new(-1.0, 0.5, 1.5);
        let hit = bvh
            .first_hit(&mesh, outside, DVec3::X, f64::INFINITY, |_, _| true)
            .unwrap();
        assert!((hit.distance - 1.0).abs() < 1e-12);
        // Too short a ray, a ray pointing away, and a filter skipping the near face.
        assert!(
            bvh.first_hit(&mesh, outside, DVec3::X, 0.5, |_, _| true)
                .is_none()
        );
        assert!(
            bvh.first_hit(&mesh, outside, -DVec3::X, f64::INFINITY, |_, _| true)
                .is_none()
        );
        let far = bvh
            .first_hit(&mesh, outside, DVec3::X, f64::INFINITY, |_, d| d > 1.5)
            .unwrap();
        assert!((far.distance - 3.0).abs() < 1e-12);
        // A ray sliding along a face plane (y = 0) does not hit that face.
        let grazing = bvh.first_hit(
            &mesh,
            DVec3::new(-1.0, 0.0, 1.0),
            DVec3::X,
            f64::INFINITY,
            |t, _| mesh.triangle_normal(t as usize).y.abs() > 0.5,
        );
        assert!(grazing.is_none());
    }
}
