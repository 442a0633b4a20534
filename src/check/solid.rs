//! Is a piece a printable solid: a closed, consistently oriented 2-manifold with
//! positive volume that does not cross itself (DESIGN.md, "Checks", first item).
//! Manifoldness and orientation come from [`crate::mesh::validate`]; this adds the
//! self-intersection test, which validation (purely combinatorial) cannot see.

use glam::{DVec2, DVec3};
use serde::{Deserialize, Serialize};

use crate::mesh::bvh::Bvh;
use crate::mesh::validate::{ValidationTolerances, validate};
use crate::mesh::{BoundingBox, Defect, DefectKind, Mesh};

/// The result of [`solid_check`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SolidCheck {
    /// Everything [`validate`] found (holes, non-manifold edges, flips, ...).
    pub defects: Vec<Defect>,
    /// No boundary edges, non-manifold edges or non-manifold vertices.
    pub closed_manifold: bool,
    /// Every body oriented consistently and outwards.
    pub consistently_oriented: bool,
    /// Signed volume, mm³ (positive for an outward-oriented solid).
    pub volume: f64,
    /// Pairs of triangles with no common vertex that cross or overlap.
    pub self_intersecting_pairs: usize,
    /// A point where the first such pair (in triangle order) meets.
    pub first_self_intersection: Option<DVec3>,
    /// Pairs that only touch: faces lying in one plane back to back, or an edge
    /// meeting another part of the surface at a crease or on its boundary line. Two
    /// parts of the piece that meet within rounding leave a crack of no width, which
    /// a slicer prints as solid: reported, not failed.
    #[serde(default)]
    pub touching_pairs: usize,
    pub triangle_count: usize,
}

impl SolidCheck {
    pub fn passed(&self) -> bool {
        self.triangle_count > 0
            && self.defects.is_empty()
            && self.volume > 0.0
            && self.self_intersecting_pairs == 0
    }

    /// One human sentence per problem; empty when the check passed.
    pub fn problems(&self) -> Vec<String> {
        if self.triangle_count == 0 {
            return vec!["the mesh has no triangles".to_string()];
        }
        let mut problems: Vec<String> = self.defects.iter().map(|d| d.to_string()).collect();
        let volume_reported = self.defects.iter().any(|d| {
            matches!(
                d.kind,
                DefectKind::InsideOutBody | DefectKind::ZeroVolumeBody
            )
        });
        if self.volume <= 0.0 && !volume_reported {
            problems.push(format!("volume is not positive ({:.4} mm³)", self.volume));
        }
        if self.self_intersecting_pairs > 0 {
            let s = if self.self_intersecting_pairs == 1 {
                ""
            } else {
                "s"
            };
            let mut text = format!(
                "{} self-intersecting triangle pair{s}",
                self.self_intersecting_pairs
            );
            if let Some(p) = self.first_self_intersection {
                text += &format!(", first at ({:.4}, {:.4}, {:.4})", p.x, p.y, p.z);
            }
            problems.push(text);
        }
        problems
    }
}

/// Check that `mesh` (welded, e.g. straight from Manifold or the load stage) is a
/// valid solid. `epsilon` is the model's weld distance: vertices closer than that to
/// another triangle's plane count as touching it, not crossing it.
pub fn solid_check(mesh: &Mesh, epsilon: f64) -> SolidCheck {
    let defects = validate(mesh, &ValidationTolerances { epsilon });
    let has = |kinds: &[DefectKind]| defects.iter().any(|d| kinds.contains(&d.kind));
    let closed_manifold = !has(&[
        DefectKind::BoundaryEdge,
        DefectKind::NonManifoldEdge,
        DefectKind::NonManifoldVertex,
    ]);
    let consistently_oriented = !has(&[
        DefectKind::FlippedTriangle,
        DefectKind::NonOrientableBody,
        DefectKind::InsideOutBody,
    ]);
    // Non-finite coordinates make every geometric test meaningless.
    let contacts = if has(&[DefectKind::NonFiniteVertex]) {
        Contacts::default()
    } else {
        surface_contacts(mesh, epsilon)
    };
    SolidCheck {
        closed_manifold,
        consistently_oriented,
        volume: mesh.signed_volume(),
        self_intersecting_pairs: contacts.crossing,
        first_self_intersection: contacts.first_crossing,
        touching_pairs: contacts.touching,
        triangle_count: mesh.triangles.len(),
        defects,
    }
}

/// Number of intersecting pairs of triangles that share no vertex, and where the first
/// one meets. Pairs sharing a vertex are adjacent on a valid surface and are skipped
/// (so a fold-over at a shared vertex is not detected: the simple, safe choice).
pub fn self_intersections(mesh: &Mesh, epsilon: f64) -> (usize, Option<DVec3>) {
    let c = surface_contacts(mesh, epsilon);
    (c.crossing, c.first_crossing)
}

/// What [`surface_contacts`] found.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Contacts {
    /// Pairs where the surface passes through itself.
    pub crossing: usize,
    pub first_crossing: Option<DVec3>,
    /// Pairs that meet without passing through (see [`SolidCheck::touching_pairs`]).
    pub touching: usize,
}

/// Self-intersections, told apart from places where the surface only touches
/// itself. A pair found by [`triangles_intersect`] crosses when an edge of one passes
/// strictly through the *face* of the other (its interior, or the interior of the
/// flat face it shares an edge with: a crossing on the diagonal of a quad), or when
/// the two overlap in one plane facing the same way (a doubled surface). Otherwise it
/// touches: coplanar back to back, or meeting on a crease or the outline of a face.
pub fn surface_contacts(mesh: &Mesh, epsilon: f64) -> Contacts {
    let edges = crate::mesh::topology::edge_uses(mesh);
    let mut contacts = Contacts::default();
    let (count, first) = candidate_pairs(mesh, epsilon, |t, u| {
        let crosses = pair_crosses(mesh, &edges, t, u, epsilon);
        if !crosses {
            contacts.touching += 1;
        }
        crosses
    });
    contacts.crossing = count;
    contacts.first_crossing = first;
    contacts
}

/// Does the pair (t, u), which [`triangles_intersect`] says meets, pass through?
fn pair_crosses(
    mesh: &Mesh,
    edges: &crate::mesh::topology::EdgeUses,
    t: usize,
    u: usize,
    epsilon: f64,
) -> bool {
    let (pt, pu) = (mesh.corners(t), mesh.corners(u));
    let (nt, nu) = (mesh.triangle_normal(t), mesh.triangle_normal(u));
    let flat = pu.iter().all(|q| (*q - pt[0]).dot(nt).abs() <= epsilon)
        && pt.iter().all(|q| (*q - pu[0]).dot(nu).abs() <= epsilon);
    if flat {
        // Coplanar overlap: doubled if facing the same way, a crack if back to back.
        // Only an overlap with room inside it counts: two small triangles meeting at a
        // T-junction point "overlap" within epsilon along the shared boundary.
        return nt.dot(nu) > 0.0 && overlap_with_room(pt, nt, pu, epsilon);
    }
    let pierces = |edge_owner: [DVec3; 3], face: usize, n: DVec3| {
        let tri = mesh.corners(face);
        (0..3).any(|k| {
            let (a, b) = (edge_owner[k], edge_owner[(k + 1) % 3]);
            let (ha, hb) = ((a - tri[0]).dot(n), (b - tri[0]).dot(n));
            if !((ha > epsilon && hb < -epsilon) || (ha < -epsilon && hb > epsilon)) {
                return false;
            }
            let x = a + (b - a) * (ha / (ha - hb));
            in_face(mesh, edges, face, x, epsilon)
        })
    };
    pierces(pu, t, nt) || pierces(pt, u, nu)
}

/// Do triangles `a` (normal `n`) and `b`, lying in one plane, share more than a
/// boundary: is some of `b` more than `epsilon` inside `a`'s every edge, over an area
/// of more than epsilon²? (`b` projected onto `a`'s plane and clipped by `a`'s edges
/// moved `epsilon` inwards.)
fn overlap_with_room(a: [DVec3; 3], n: DVec3, b: [DVec3; 3], epsilon: f64) -> bool {
    let mut polygon: Vec<DVec3> = b.iter().map(|&q| q - n * (q - a[0]).dot(n)).collect();
    for k in 0..3 {
        let (p, q) = (a[k], a[(k + 1) % 3]);
        let len = (q - p).length();
        if len == 0.0 {
            return false;
        }
        let inside = |x: DVec3| n.cross(q - p).dot(x - p) / len - epsilon;
        let mut clipped = Vec::with_capacity(polygon.len() + 1);
        for (i, &x) in polygon.iter().enumerate() {
            let y = polygon[(i + 1) % polygon.len()];
            let (dx, dy) = (inside(x), inside(y));
            if dx >= 0.0 {
                clipped.push(x);
            }
            if (dx >= 0.0) != (dy >= 0.0) {
                clipped.push(x + (y - x) * (dx / (dx - dy)));
            }
        }
        polygon = clipped;
        if polygon.len() < 3 {
            return false;
        }
    }
    let area: DVec3 = (1..polygon.len() - 1)
        .map(|i| (polygon[i] - polygon[0]).cross(polygon[i + 1] - polygon[0]))
        .sum();
    0.5 * area.length() > epsilon * epsilon
}

/// Is `x` (in the plane of `face`) inside the flat face the triangle belongs to: more
/// than `epsilon` inside the triangle, or on one of its edges whose neighbour lies
/// in the same plane facing the same way (and not near a corner)?
fn in_face(
    mesh: &Mesh,
    edges: &crate::mesh::topology::EdgeUses,
    face: usize,
    x: DVec3,
    epsilon: f64,
) -> bool {
    let tri = mesh.corners(face);
    let n = mesh.triangle_normal(face);
    let inward: Vec<f64> = (0..3)
        .map(|k| {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let len = (b - a).length();
            if len == 0.0 {
                return 0.0;
            }
            n.cross(b - a).dot(x - a) / len
        })
        .collect();
    if inward.iter().all(|&d| d > epsilon) {
        return true;
    }
    if inward.iter().any(|&d| d < -epsilon) {
        return false;
    }
    let near: Vec<usize> = (0..3).filter(|&k| inward[k] <= epsilon).collect();
    if near.len() != 1 {
        return false;
    }
    let k = near[0];
    let ids = mesh.triangles[face];
    let key = crate::mesh::topology::edge_key(ids[k], ids[(k + 1) % 3]);
    edges.get(&key).is_some_and(|uses| {
        uses.iter().any(|e| {
            let other = e.triangle as usize;
            other != face && mesh.triangle_normal(other).dot(n) > 1.0 - 1e-9
        })
    })
}

/// Pairs of triangles with no common (or nearly common) corner that
/// [`triangles_intersect`] says meet; `keep(t, u)` decides which count.
fn candidate_pairs(
    mesh: &Mesh,
    epsilon: f64,
    mut keep: impl FnMut(usize, usize) -> bool,
) -> (usize, Option<DVec3>) {
    let bvh = Bvh::new(mesh);
    let boxes: Vec<Option<BoundingBox>> = (0..mesh.triangles.len())
        .map(|t| BoundingBox::around(mesh.corners(t)))
        .collect();
    // A needle or sliver (smallest height within epsilon) has no meaningful plane:
    // booleans leave such triangles along seams, and their "crossings" are rounding.
    let sliver: Vec<bool> = (0..mesh.triangles.len())
        .map(|t| crate::mesh::validate::smallest_height(mesh, t) <= epsilon)
        .collect();
    let mut count = 0;
    let mut first = None;
    for t in 0..mesh.triangles.len() {
        if sliver[t] {
            continue;
        }
        let Some(bt) = boxes[t] else { continue };
        let tri = mesh.triangles[t];
        let corners = mesh.corners(t);
        // A sphere around the triangle's box finds every triangle whose box it touches.
        let radius = 0.5 * bt.diagonal() + epsilon;
        bvh.for_each_near(bt.center(), radius, |u| {
            let u = u as usize;
            if u <= t || sliver[u] || mesh.triangles[u].iter().any(|v| tri.contains(v)) {
                return;
            }
            // Corners within epsilon are the same point up to rounding (Manifold keeps
            // such points as separate vertices): the pair is adjacent, not crossing.
            let other = mesh.corners(u);
            if corners.iter().any(|a| {
                other
                    .iter()
                    .any(|b| a.distance_squared(*b) <= epsilon * epsilon)
            }) {
                return;
            }
            let Some(bu) = boxes[u] else { return };
            if (bt.min - bu.max).max_element() > epsilon
                || (bu.min - bt.max).max_element() > epsilon
            {
                return;
            }
            if let Some(p) = triangles_intersect(corners, mesh.corners(u), epsilon)
                && keep(t, u)
            {
                count += 1;
                first.get_or_insert(p);
            }
        });
    }
    (count, first)
}

/// A point where two triangles cross or overlap by more than touching, if they do.
/// Crossing triangles: an edge of one passes through the other (every proper crossing
/// has such an edge at each end of its intersection segment). Edge
/// end points within `epsilon` of the other plane touch it and do not count.
/// Coplanar triangles (all within `epsilon` of each other's plane) intersect when
/// their interiors overlap in the plane.
pub fn triangles_intersect(p: [DVec3; 3], q: [DVec3; 3], epsilon: f64) -> Option<DVec3> {
    let np = (p[1] - p[0]).cross(p[2] - p[0]).normalize_or_zero();
    let nq = (q[1] - q[0]).cross(q[2] - q[0]).normalize_or_zero();
    if np == DVec3::ZERO || nq == DVec3::ZERO {
        return None;
    }
    let heights_q = q.map(|x| (x - p[0]).dot(np));
    let heights_p = p.map(|x| (x - q[0]).dot(nq));
    let flat = |h: [f64; 3]| h.iter().all(|d| d.abs() <= epsilon);
    if flat(heights_q) && flat(heights_p) {
        return coplanar_overlap(p, q, np);
    }
    for k in 0..3 {
        let edge_q = (q[k], q[(k + 1) % 3], heights_q[k], heights_q[(k + 1) % 3]);
        if let Some(x) = edge_through_interior(edge_q, p, np, epsilon) {
            return Some(x);
        }
        let edge_p = (p[k], p[(k + 1) % 3], heights_p[k], heights_p[(k + 1) % 3]);
        if let Some(x) = edge_through_interior(edge_p, q, nq, epsilon) {
            return Some(x);
        }
    }
    None
}

/// Where segment (a, b), at heights (ha, hb) over the plane of `tri` (unit normal
/// `n`), passes through `tri`, if it crosses the plane strictly.
fn edge_through_interior(
    (a, b, ha, hb): (DVec3, DVec3, f64, f64),
    tri: [DVec3; 3],
    n: DVec3,
    epsilon: f64,
) -> Option<DVec3> {
    if !((ha > epsilon && hb < -epsilon) || (ha < -epsilon && hb > epsilon)) {
        return None;
    }
    let x = a + (b - a) * (ha / (ha - hb));
    // Closed triangle, up to rounding: a crossing exactly on the diagonal between two
    // triangles of a face must count for one of them.
    let inside = (0..3).all(|k| {
        let (u, v) = (tri[k], tri[(k + 1) % 3]);
        (v - u).cross(x - u).dot(n) >= -1e-12 * (v - u).length_squared()
    });
    inside.then_some(x)
}

/// Overlap of two triangles in one plane (unit normal `n`): an edge of one properly
/// crossing an edge of the other, or a vertex or the centroid of one strictly inside
/// the other (the centroid catches identical triangles).
fn coplanar_overlap(p: [DVec3; 3], q: [DVec3; 3], n: DVec3) -> Option<DVec3> {
    // Project by dropping the normal's dominant axis.
    let axis = n.abs().max_position();
    let flatten = |v: DVec3| match axis {
        0 => DVec2::new(v.y, v.z),
        1 => DVec2::new(v.z, v.x),
        _ => DVec2::new(v.x, v.y),
    };
    let (p2, q2) = (p.map(flatten), q.map(flatten));
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    // Relative tolerance on the 2D orientation tests: points on a shared line do not
    // count as crossing it.
    let scale = p2
        .iter()
        .chain(&q2)
        .map(|v| (*v - p2[0]).length_squared())
        .fold(0.0, f64::max);
    let tiny = 1e-12 * scale;
    for i in 0..3 {
        let (a, b) = (p2[i], p2[(i + 1) % 3]);
        for j in 0..3 {
            let (c, d) = (q2[j], q2[(j + 1) % 3]);
            let (s1, s2) = (cross(a, b, c), cross(a, b, d));
            let (s3, s4) = (cross(c, d, a), cross(c, d, b));
            if s1 * s2 < -tiny * tiny && s3 * s4 < -tiny * tiny {
                let t = s3 / (s3 - s4);
                return Some(p[i] + (p[(i + 1) % 3] - p[i]) * t);
            }
        }
    }
    let strictly_inside = |x: DVec2, tri: [DVec2; 3]| {
        let w: Vec<f64> = (0..3).map(|k| cross(tri[k], tri[(k + 1) % 3], x)).collect();
        w.iter().all(|&s| s > tiny) || w.iter().all(|&s| s < -tiny)
    };
    let centroid = |t: [DVec3; 3]| (t[0] + t[1] + t[2]) / 3.0;
    for (from, from2, into2) in [(p, p2, q2), (q, q2, p2)] {
        let candidates = [from[0], from[1], from[2], centroid(from)];
        let candidates2 = [
            from2[0],
            from2[1],
            from2[2],
            (from2[0] + from2[1] + from2[2]) / 3.0,
        ];
        for (x, x2) in candidates.iter().zip(candidates2) {
            if strictly_inside(x2, into2) {
                return Some(*x);
            }
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csg::Solid;

    fn unit_cube() -> Mesh {
        Solid::cuboid(DVec3::ONE).to_mesh()
    }

    #[test]
    fn a_box_passes_with_its_volume() {
        let mesh = Solid::cuboid(DVec3::new(2.0, 3.0, 4.0)).to_mesh();
        let check = solid_check(&mesh, 1e-6);
        assert!(check.passed(), "{:?}", check.problems());
        assert!(check.problems().is_empty());
        assert!((check.volume - 24.0).abs() < 1e-9);
        assert!(check.closed_manifold && check.consistently_oriented);
    }

    #[test]
    fn a_box_with_a_thin_slot_and_a_curved_solid_pass() {
        // Faces 0.2 apart across the slot: near but separate triangles must not count.
        let slotted = Solid::cuboid(DVec3::new(10.0, 10.0, 10.0))
            .difference(&Solid::box_between(
                DVec3::new(4.9, -1.0, 2.0),
                DVec3::new(5.1, 11.0, 11.0),
            ))
            .to_mesh();
        let check = solid_check(&slotted, 1e-6);
        assert!(check.passed(), "{:?}", check.problems());
        assert!((check.volume - (1000.0 - 0.2 * 10.0 * 8.0)).abs() < 1e-3);
        // Many small, nearly coplanar neighbours at shallow angles.
        let curved = Solid::sphere(5.0, 48)
            .union(&Solid::cylinder(2.0, 2.0, 9.0, 40))
            .to_mesh();
        let check = solid_check(&curved, 1e-6);
        assert!(check.passed(), "{:?}", check.problems());
    }

    #[test]
    fn a_missing_triangle_is_a_boundary_reported_with_its_location() {
        let mut mesh = unit_cube();
        let removed = mesh.triangles.pop().unwrap();
        let check = solid_check(&mesh, 1e-6);
        assert!(!check.passed());
        assert!(!check.closed_manifold);
        let problems = check.problems();
        assert!(problems[0].starts_with("3 boundary edges"), "{problems:?}");
        // The reported location is the midpoint of one of the removed triangle's edges.
        let location = check.defects[0].location.unwrap();
        let corners = removed.map(|v| mesh.positions[v as usize]);
        let on_removed =
            (0..3).any(|k| ((corners[k] + corners[(k + 1) % 3]) * 0.5).distance(location) < 1e-9);
        assert!(on_removed);
    }

    #[test]
    fn an_inside_out_box_fails_on_orientation_and_volume() {
        let mut mesh = unit_cube();
        for t in &mut mesh.triangles {
            t.swap(1, 2);
        }
        let check = solid_check(&mesh, 1e-6);
        assert!(!check.passed() && !check.consistently_oriented && check.closed_manifold);
        assert!((check.volume + 1.0).abs() < 1e-9);
        assert_eq!(check.problems().len(), 1, "{:?}", check.problems());
    }

    #[test]
    fn two_overlapping_boxes_in_one_mesh_self_intersect() {
        // Each box is a valid closed surface, so validation alone sees nothing wrong.
        let mut mesh = unit_cube();
        mesh.append(&unit_cube().translated(DVec3::new(0.5, 0.5, 0.5)));
        let check = solid_check(&mesh, 1e-6);
        assert!(check.defects.is_empty(), "{:?}", check.defects);
        assert!(check.self_intersecting_pairs > 0);
        assert!(!check.passed());
        // The crossing lies where the surfaces meet: inside both boxes' closed hulls.
        let p = check.first_self_intersection.unwrap();
        assert!(p.cmpge(DVec3::splat(0.5 - 1e-9)).all() && p.cmple(DVec3::ONE + 1e-9).all());
        assert!(check.problems()[0].contains("self-intersecting triangle pair"));
        // Apart, they do not intersect.
        let mut apart = unit_cube();
        apart.append(&unit_cube().translated(DVec3::new(2.0, 0.0, 0.0)));
        assert!(solid_check(&apart, 1e-6).passed());
    }

    #[test]
    fn boxes_touching_face_to_face_touch_and_do_not_cross() {
        // The second box against the first one's +x face, shifted so that no corners
        // coincide: the two faces lie in one plane, back to back, and overlap; the
        // side faces meet the other box's face along its outline.
        let mut mesh = unit_cube();
        mesh.append(&unit_cube().translated(DVec3::new(1.0, 0.3, 0.2)));
        let check = solid_check(&mesh, 1e-6);
        assert_eq!(
            check.self_intersecting_pairs, 0,
            "{:?}",
            check.first_self_intersection
        );
        assert!(check.touching_pairs > 0);
        assert!(check.passed());
        // Pushed 0.1 into each other, they cross.
        let mut into = unit_cube();
        into.append(&unit_cube().translated(DVec3::new(0.9, 0.3, 0.2)));
        assert!(solid_check(&into, 1e-6).self_intersecting_pairs > 0);
        // A box poking through a face exactly along the face's diagonal still crosses:
        // a thin slab whose edge runs across the cube's diagonal at x + y = 1, z = 1.
        let slab = Solid::cuboid(DVec3::new(0.2, 0.2, 1.0))
            .to_mesh()
            .transformed(
                glam::DMat3::from_rotation_z(std::f64::consts::FRAC_PI_4),
                DVec3::new(0.5, 0.5 - 0.1 * std::f64::consts::SQRT_2, 0.6),
            );
        let mut through = unit_cube();
        through.append(&slab);
        assert!(solid_check(&through, 1e-6).self_intersecting_pairs > 0);
    }

    #[test]
    fn coplanar_triangles_overlap_only_with_room_inside() {
        let a = [
            DVec3::ZERO,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(0.0, 2.0, 0.0),
        ];
        let n = DVec3::Z;
        // Shifted by half: a real overlap.
        let shifted = a.map(|p| p + DVec3::new(0.5, 0.5, 0.0));
        assert!(overlap_with_room(a, n, shifted, 1e-3));
        // Across the hypotenuse, meeting it at one point (a T-junction): no overlap,
        // even when it reaches a little over the edge.
        let beyond = [
            DVec3::new(1.0, 1.0 - 1e-4, 0.0),
            DVec3::new(2.0, 1.5, 0.0),
            DVec3::new(1.5, 2.0, 0.0),
        ];
        assert!(!overlap_with_room(a, n, beyond, 1e-3));
        // Sharing the hypotenuse from the other side: no overlap.
        let mirror = [DVec3::new(2.0, 2.0, 0.0), a[2], a[1]];
        assert!(!overlap_with_room(a, n, mirror, 1e-3));
    }

    #[test]
    fn a_single_crossing_pair_is_counted_once() {
        // One triangle piercing another.
        let p = [
            DVec3::ZERO,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(0.0, 2.0, 0.0),
        ];
        let q = [
            DVec3::new(0.5, 0.5, -1.0),
            DVec3::new(0.5, 0.5, 1.0),
            DVec3::new(3.0, 3.0, 0.5),
        ];
        let hit = triangles_intersect(p, q, 1e-9).unwrap();
        assert!(hit.z.abs() < 1e-12 && (hit.x - 0.5).abs() < 1e-12);
        let mesh = Mesh::new([p, q].concat(), vec![[0, 1, 2], [3, 4, 5]]);
        assert_eq!(self_intersections(&mesh, 1e-9).0, 1);
        // Lifted just off the plane: q now only touches p's plane at one vertex.
        let touching = [
            DVec3::new(0.5, 0.5, 0.0),
            DVec3::new(0.5, 0.5, 1.0),
            DVec3::new(3.0, 3.0, 0.5),
        ];
        assert!(triangles_intersect(p, touching, 1e-9).is_none());
        // Sharing a vertex index, the pair is adjacent and skipped, although the edge
        // q0–q1 still pierces p.
        let shared_index = Mesh::new(
            vec![p[0], p[1], p[2], q[0], q[1], q[2]],
            vec![[0, 1, 2], [3, 4, 1]],
        );
        assert_eq!(self_intersections(&shared_index, 1e-9).0, 0);
    }

    #[test]
    fn coplanar_overlap_is_found_and_edge_contact_is_not() {
        let p = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let shifted = p.map(|v| v + DVec3::new(0.2, 0.2, 0.0));
        assert!(triangles_intersect(p, shifted, 1e-9).is_some());
        // The same triangle twice (different vertex indices in a mesh).
        assert!(triangles_intersect(p, p, 1e-9).is_some());
        // Neighbours across the edge x + y = 1 only touch.
        let neighbour = [DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        assert!(triangles_intersect(p, neighbour, 1e-9).is_none());
    }
}
