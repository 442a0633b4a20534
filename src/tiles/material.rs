//! How much material each tile's block would hold, estimated without cutting it:
//! the grammar search's printability term C_P (issue 14; our extension of the
//! paper's cost, Sec. 4.1) counts the rigid pieces whose estimate is below the
//! printability rule's least volume.
//!
//! A corner's block is its ball of radius R (the blocks' primitive radius, r/2)
//! within the model, less what lies nearer another corner (the blocks split two
//! corners' balls at their bisector plane): integrated along a fixed set of rays
//! from the corner, each split where it crosses the surface. A line stretch's block is its cylinder of radius R within
//! the model: the fraction of a small ball the model holds at the stretch's middle
//! (its generalized winding number there, the dihedral angle over 2π), times π R²
//! times the stretch's length. A planar part's is its area times R. Where other
//! features come within R of a line the estimate is rougher; it steers the search,
//! and the kit's check still measures every cut piece.

use glam::DVec3;

use super::grid::PointGrid;
use super::{TileGraph, TileSource};
use crate::mesh::Mesh;
use crate::mesh::bvh::Bvh;

/// Rays a corner's ball is measured along.
const BALL_RAYS: usize = 160;

/// Per graph node, its block's material estimate in mm³ (see the module text), with
/// primitives of radius `reach`. Nodes of one tile type are congruent within r (the
/// corners their balls are split with included), so each type is measured once,
/// at its first node.
pub fn node_material(mesh: &Mesh, graph: &TileGraph, reach: f64) -> Vec<f64> {
    let disc = std::f64::consts::PI * reach * reach;
    let scale = mesh
        .bounding_box()
        .map_or(1.0, |b| b.diagonal().max(f64::MIN_POSITIVE));
    let bvh = Bvh::new(mesh);
    let corners: Vec<DVec3> = graph
        .nodes
        .iter()
        .filter_map(|n| match &n.source {
            Some(TileSource::Corner { position, .. }) => Some(*position),
            _ => None,
        })
        .collect();
    let near = PointGrid::new(corners, 2.0 * reach);
    let directions = sphere_directions(BALL_RAYS);
    // One node per type; the corners' balls on both cores (the warehouse's 2 378
    // corner types take most of the time).
    let mut first_of_type: Vec<Option<usize>> = vec![None; graph.types.len()];
    for (n, node) in graph.nodes.iter().enumerate() {
        first_of_type[node.tile_type as usize].get_or_insert(n);
    }
    let firsts: Vec<usize> = first_of_type.iter().flatten().copied().collect();
    let measure = |n: usize| -> (u32, f64) {
        let node = &graph.nodes[n];
        let value = match &node.source {
            Some(TileSource::Corner { position, .. }) => {
                corner_material(mesh, &bvh, &near, *position, reach, &directions)
            }
            Some(TileSource::LineStretch { start, end, .. }) => {
                material_fraction(mesh, (*start + *end) * 0.5, scale)
            }
            Some(TileSource::RegionPart { .. }) | None => 0.0,
        };
        (node.tile_type, value)
    };
    let threads = std::thread::available_parallelism()
        .map_or(1, |n| n.get())
        .clamp(1, 8);
    let chunk = firsts.len().div_ceil(threads).max(1);
    let mut of_type: Vec<f64> = vec![0.0; graph.types.len()];
    std::thread::scope(|scope| {
        let handles: Vec<_> = firsts
            .chunks(chunk)
            .map(|part| scope.spawn(move || part.iter().map(|&n| measure(n)).collect::<Vec<_>>()))
            .collect();
        for handle in handles {
            for (t, value) in handle.join().expect("a material thread") {
                of_type[t as usize] = value;
            }
        }
    });
    graph
        .nodes
        .iter()
        .map(|node| {
            let of = of_type[node.tile_type as usize];
            match &node.source {
                Some(TileSource::Corner { .. }) => of,
                Some(TileSource::LineStretch { start, end, .. }) => {
                    disc * start.distance(*end) * of
                }
                Some(TileSource::RegionPart { .. }) | None => node.area * reach,
            }
        })
        .collect()
}

/// The material of a corner's ball at `center`, radius `reach`, nearer it than any
/// other corner: integrated along rays from the centre in `directions` (evenly
/// spread unit vectors), each ray's stretches inside the model and its cell
/// weighted by t² (the ball's volume element), so that a thin wall's share is
/// measured along its whole depth rather than counted in a few sample points.
fn corner_material(
    mesh: &Mesh,
    bvh: &Bvh,
    near: &PointGrid,
    center: DVec3,
    reach: f64,
    directions: &[DVec3],
) -> f64 {
    // The other corners within 2R: their bisectors can cut the ball.
    let mut others: Vec<DVec3> = Vec::new();
    near.for_each_within(center, 2.0 * reach, |_, o| {
        let d = o - center;
        if d.length_squared() > (1e-9 * reach).powi(2) {
            others.push(d);
        }
    });
    let step = 1e-9 * reach.max(1.0);
    let mut sum = 0.0;
    for &u in directions {
        // Where the ray leaves the corner's cell: the bisector with each other corner.
        let end = others
            .iter()
            .filter(|d| u.dot(**d) > 0.0)
            .map(|d| d.length_squared() / (2.0 * u.dot(*d)))
            .fold(reach, f64::min);
        let mut from = 0.0;
        // Past the first crossing the side is known, and a crossing beyond the end
        // changes nothing: look no further than the end.
        let mut limit = f64::INFINITY;
        // Whether the ray is inside past `from` (known after the first crossing).
        let mut inside_now = false;
        loop {
            let Some(hit) = bvh.first_hit(mesh, center, u, limit, |_, d| d > from + step) else {
                // No crossing before the end (or none at all): the side holds.
                if inside_now && end > from {
                    sum += (end.powi(3) - from.powi(3)) / 3.0;
                }
                break;
            };
            limit = end;
            let [a, b, c] = mesh.corners(hit.triangle as usize);
            // A surface facing along the ray is left there: the stretch before it is
            // inside.
            let leaving = (b - a).cross(c - a).dot(u) > 0.0;
            if leaving {
                let to = hit.distance.min(end);
                if to > from {
                    sum += (to.powi(3) - from.powi(3)) / 3.0;
                }
            }
            if hit.distance >= end {
                break;
            }
            from = hit.distance;
            inside_now = !leaving;
        }
    }
    4.0 * std::f64::consts::PI * sum / directions.len() as f64
}

/// Is `p` inside the closed mesh? The first triangle a ray from it meets faces
/// away from it (no hit: outside).
#[cfg(test)]
fn inside(mesh: &Mesh, bvh: &Bvh, p: DVec3) -> bool {
    let direction = DVec3::new(0.537_7, 0.311_9, 0.783_1).normalize();
    bvh.first_hit(mesh, p, direction, f64::INFINITY, |_, d| d > 0.0)
        .is_some_and(|hit| {
            let [a, b, c] = mesh.corners(hit.triangle as usize);
            (b - a).cross(c - a).dot(direction) > 0.0
        })
}

/// `count` unit vectors spread evenly over the sphere (a Fibonacci lattice, turned
/// off the axes so that no ray runs along a model's faces): the same on every call.
fn sphere_directions(count: usize) -> Vec<DVec3> {
    let golden = std::f64::consts::PI * (3.0 - 5f64.sqrt());
    let turn = glam::DQuat::from_euler(glam::EulerRot::XYZ, 0.271, 0.613, 0.419);
    (0..count)
        .map(|i| {
            let z = 1.0 - (2 * i + 1) as f64 / count as f64;
            let radius = (1.0 - z * z).max(0.0).sqrt();
            let phi = golden * i as f64;
            turn * DVec3::new(radius * phi.cos(), radius * phi.sin(), z)
        })
        .collect()
}

/// The fraction of a small ball around `point` (on the surface) that lies inside the
/// closed mesh: its winding number there, without the triangles whose plane holds
/// the point. `scale` is the model's size, for what "holds" means.
pub fn material_fraction(mesh: &Mesh, point: DVec3, scale: f64) -> f64 {
    let tolerance = 1e-9 * scale;
    let apart = (0..mesh.triangles.len()).filter(|&t| {
        let [a, b, c] = mesh.corners(t);
        let normal = (b - a).cross(c - a);
        let length = normal.length();
        length > 0.0 && (normal.dot(point - a) / length).abs() > tolerance
    });
    crate::mesh::validate::winding_number(mesh, apart, point).clamp(0.0, 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An axis-aligned box from `min` to `max`, outward-wound (Manifold's).
    fn cuboid(min: DVec3, max: DVec3) -> Mesh {
        crate::csg::Solid::box_between(min, max).to_mesh()
    }

    #[test]
    fn a_box_holds_an_eighth_at_a_corner_a_quarter_at_an_edge_a_half_on_a_face() {
        let mesh = cuboid(DVec3::ZERO, DVec3::new(4.0, 3.0, 2.0));
        assert!(mesh.signed_volume() > 0.0, "outward-wound");
        let f = |p: DVec3| material_fraction(&mesh, p, 5.4);
        assert!((f(DVec3::ZERO) - 0.125).abs() < 1e-12, "{}", f(DVec3::ZERO));
        assert!((f(DVec3::new(4.0, 3.0, 2.0)) - 0.125).abs() < 1e-12);
        assert!((f(DVec3::new(2.0, 0.0, 0.0)) - 0.25).abs() < 1e-12);
        assert!((f(DVec3::new(2.0, 1.5, 0.0)) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn a_box_corner_ball_holds_an_eighth_and_two_near_corners_share_their_slab() {
        let mesh = cuboid(DVec3::ZERO, DVec3::new(10.0, 10.0, 10.0));
        let bvh = Bvh::new(&mesh);
        let points = sphere_directions(BALL_RAYS);
        let ball = 4.0 / 3.0 * std::f64::consts::PI;
        let alone = PointGrid::new(vec![DVec3::ZERO], 2.0);
        let m = corner_material(&mesh, &bvh, &alone, DVec3::ZERO, 1.0, &points);
        assert!((m / ball - 0.125).abs() < 0.003, "{}", m / ball);
        // A thin box, 0.6 thick: two corners 0.6 apart split the material between
        // them at their bisector, and together hold what one ball's slab holds
        // (to within what 160 rays resolve of a wedge 0.3 thick).
        let thin = cuboid(DVec3::ZERO, DVec3::new(10.0, 10.0, 0.6));
        let bvh = Bvh::new(&thin);
        let (a, b) = (DVec3::ZERO, DVec3::new(0.0, 0.0, 0.6));
        let both = PointGrid::new(vec![a, b], 2.0);
        let ma = corner_material(&thin, &bvh, &both, a, 1.0, &points);
        let mb = corner_material(&thin, &bvh, &both, b, 1.0, &points);
        let single = corner_material(&thin, &bvh, &PointGrid::new(vec![a], 2.0), a, 1.0, &points);
        assert!((ma - mb).abs() < 0.25 * (ma + mb) / 2.0, "{ma} {mb}");
        assert!(ma < 0.75 * single, "{ma} against {single} alone");
        assert!(inside(&thin, &bvh, DVec3::new(5.0, 5.0, 0.3)));
        assert!(!inside(&thin, &bvh, DVec3::new(5.0, 5.0, 0.7)));
    }

    /// A notch cut into a box's top edge: the notch's inner corners are concave,
    /// and the ball around them holds more than half.
    #[test]
    fn a_concave_corner_holds_more_than_a_convex_one() {
        // An L-shaped prism (two boxes' union, 0..4 × 0..2 × 0..4 less 2..4 × 0..2 ×
        // 2..4), written as a closed mesh through trimesh-free construction: the
        // fraction at the reflex edge's end is 3/8 (three octants of the ball).
        let positions = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(4.0, 0.0, 0.0),
            DVec3::new(4.0, 0.0, 2.0),
            DVec3::new(2.0, 0.0, 2.0),
            DVec3::new(2.0, 0.0, 4.0),
            DVec3::new(0.0, 0.0, 4.0),
            DVec3::new(0.0, 2.0, 0.0),
            DVec3::new(4.0, 2.0, 0.0),
            DVec3::new(4.0, 2.0, 2.0),
            DVec3::new(2.0, 2.0, 2.0),
            DVec3::new(2.0, 2.0, 4.0),
            DVec3::new(0.0, 2.0, 4.0),
        ];
        // Front face (y = 0, normal −y) as a fan of the L, back face mirrored, then
        // the six side quads.
        let mut triangles: Vec<[u32; 3]> = vec![
            [0, 1, 2],
            [0, 2, 3],
            [0, 3, 4],
            [0, 4, 5],
            [6, 8, 7],
            [6, 9, 8],
            [6, 10, 9],
            [6, 11, 10],
        ];
        for k in 0..6u32 {
            let (a, b) = (k, (k + 1) % 6);
            triangles.push([a, a + 6, b]);
            triangles.push([b, a + 6, b + 6]);
        }
        let mesh = Mesh {
            positions,
            triangles,
        };
        assert!(
            (mesh.signed_volume() - 24.0).abs() < 1e-9,
            "{}",
            mesh.signed_volume()
        );
        let f = |p: DVec3| material_fraction(&mesh, p, 6.0);
        // The reflex corner on the front face: three of the ball's four front
        // octants... of eight: 3/8.
        assert!(
            (f(DVec3::new(2.0, 0.0, 2.0)) - 0.375).abs() < 1e-12,
            "{}",
            f(DVec3::new(2.0, 0.0, 2.0))
        );
        // A convex corner: 1/8; the reflex edge's middle: 3/4 of the cylinder.
        assert!((f(DVec3::new(4.0, 0.0, 0.0)) - 0.125).abs() < 1e-12);
        assert!((f(DVec3::new(2.0, 1.0, 2.0)) - 0.75).abs() < 1e-12);
    }
}
