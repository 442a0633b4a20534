//! A model's size for its tolerances: the diameter of the smallest ball around its
//! vertices.
//!
//! DESIGN.md derives ε and r from "the bounding-box diagonal", but an axis-aligned
//! box changes when the model is turned (a cube turned 45° about an axis grows its
//! box diagonal by 22 %), so every threshold would move with the model's placement
//! and features would not be invariant under rigid motion (DESIGN.md, "Features").
//! The smallest enclosing ball does not move with the model; it is the same for any
//! re-triangulation (new vertices lie on the old surface, inside the hull); and for a
//! box-shaped model in its own axes its diameter *is* the bounding-box diagonal.
//!
//! The ball is Welzl's, in Gärtner's move-to-front form: recursion only as deep as
//! the support set (at most 4 points), linear expected time on points in an order
//! fixed by a seeded shuffle (so the same input gives the same work every run).

use glam::DVec3;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;

use super::Mesh;

/// A ball: centre and radius.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ball {
    pub center: DVec3,
    pub radius: f64,
}

impl Ball {
    fn contains(&self, p: DVec3) -> bool {
        // Relative slack for rounding: points on the sphere must count as inside, or
        // co-spherical points (a cylinder's rims) would loop through the support set.
        let slack = 1e-12 * self.radius.max(p.abs().max_element());
        p.distance(self.center) <= self.radius + slack
    }
}

/// The diameter of the smallest ball around the vertices used by `mesh`'s triangles
/// (finite ones only), or 0 for a mesh without any.
pub fn model_size(mesh: &Mesh) -> f64 {
    let mut used = vec![false; mesh.positions.len()];
    for tri in &mesh.triangles {
        for &v in tri {
            if let Some(u) = used.get_mut(v as usize) {
                *u = true;
            }
        }
    }
    let points: Vec<DVec3> = mesh
        .positions
        .iter()
        .zip(&used)
        .filter(|&(p, &u)| u && p.is_finite())
        .map(|(&p, _)| p)
        .collect();
    enclosing_ball(&points).map_or(0.0, |b| 2.0 * b.radius)
}

/// The smallest ball containing every point, or `None` for no points.
pub fn enclosing_ball(points: &[DVec3]) -> Option<Ball> {
    let first = *points.first()?;
    // Relative to one of the points, so that far-off models keep their precision
    // (and a translated model computes on the same numbers).
    let mut local: Vec<DVec3> = points.iter().map(|&p| p - first).collect();
    local.sort_by(|a, b| {
        a.x.total_cmp(&b.x)
            .then(a.y.total_cmp(&b.y))
            .then(a.z.total_cmp(&b.z))
    });
    local.dedup();
    local.shuffle(&mut StdRng::seed_from_u64(0x5eed));
    let mut support = Vec::with_capacity(4);
    let end = local.len();
    let ball = move_to_front(&mut local, end, &mut support);
    Some(Ball {
        center: ball.center + first,
        radius: ball.radius,
    })
}

/// The smallest ball around `points[..end]` with every point of `support` on its
/// sphere; points found outside move to the front, where later passes meet them first.
fn move_to_front(points: &mut [DVec3], end: usize, support: &mut Vec<DVec3>) -> Ball {
    let mut ball = ball_on(support);
    if support.len() == 4 {
        return ball;
    }
    for i in 0..end {
        let p = points[i];
        if !ball.contains(p) {
            support.push(p);
            ball = move_to_front(points, i, support);
            support.pop();
            points[..=i].rotate_right(1);
        }
    }
    ball
}

/// The smallest ball with all of `support` (0 to 4 points) on its sphere; for
/// degenerate sets (collinear triples, coplanar quadruples) the smallest ball of a
/// subset that still contains them all.
fn ball_on(support: &[DVec3]) -> Ball {
    match *support {
        [] => Ball {
            center: DVec3::ZERO,
            radius: -1.0,
        },
        [a] => Ball {
            center: a,
            radius: 0.0,
        },
        [a, b] => {
            let center = (a + b) * 0.5;
            Ball {
                center,
                radius: a.distance(center).max(b.distance(center)),
            }
        }
        [a, b, c] => circumball(a, b, c).unwrap_or_else(|| smallest_of_subsets(support)),
        [a, b, c, d] => sphere_through(a, b, c, d).unwrap_or_else(|| smallest_of_subsets(support)),
        _ => unreachable!("a support set has at most 4 points"),
    }
}

fn radius_over(center: DVec3, points: &[DVec3]) -> f64 {
    points
        .iter()
        .map(|p| p.distance(center))
        .fold(0.0, f64::max)
}

/// The circle through three points, as a ball; `None` when they are collinear.
fn circumball(a: DVec3, b: DVec3, c: DVec3) -> Option<Ball> {
    let (u, v) = (b - a, c - a);
    let normal = u.cross(v);
    let n2 = normal.length_squared();
    if n2 <= 1e-24 * u.length_squared() * v.length_squared() {
        return None;
    }
    let center = a
        + (normal.cross(u) * v.length_squared() + v.cross(normal) * u.length_squared())
            / (2.0 * n2);
    center.is_finite().then(|| Ball {
        center,
        radius: radius_over(center, &[a, b, c]),
    })
}

/// The sphere through four points; `None` when they are coplanar.
fn sphere_through(a: DVec3, b: DVec3, c: DVec3, d: DVec3) -> Option<Ball> {
    let (u, v, w) = (b - a, c - a, d - a);
    let det = u.dot(v.cross(w));
    let scale = u.length() * v.length() * w.length();
    if det.abs() <= 1e-12 * scale {
        return None;
    }
    // Solve 2 [u v w]ᵀ x = (|u|², |v|², |w|²) by Cramer's rule.
    let x = (v.cross(w) * u.length_squared()
        + w.cross(u) * v.length_squared()
        + u.cross(v) * w.length_squared())
        / (2.0 * det);
    let center = a + x;
    center.is_finite().then(|| Ball {
        center,
        radius: radius_over(center, &[a, b, c, d]),
    })
}

/// The smallest ball through a proper subset of `support` that contains all of it.
fn smallest_of_subsets(support: &[DVec3]) -> Ball {
    let n = support.len();
    let mut best: Option<Ball> = None;
    for mask in 1u32..(1 << n) - 1 {
        let subset: Vec<DVec3> = (0..n)
            .filter(|&i| mask & (1 << i) != 0)
            .map(|i| support[i])
            .collect();
        let ball = ball_on(&subset);
        let radius = radius_over(ball.center, support);
        if best.is_none_or(|b| radius < b.radius) {
            best = Some(Ball {
                center: ball.center,
                radius,
            });
        }
    }
    best.unwrap_or(Ball {
        center: support[0],
        radius: 0.0,
    })
}

#[cfg(test)]
mod tests {
    use glam::{DMat3, DQuat};
    use rand::RngExt;

    use super::*;
    use crate::csg::Solid;

    #[test]
    fn a_box_has_its_diagonal_as_size() {
        let mesh = Solid::cuboid(DVec3::new(10.0, 6.0, 3.0)).to_mesh();
        let expected = DVec3::new(10.0, 6.0, 3.0).length();
        assert!((model_size(&mesh) - expected).abs() < 1e-9 * expected);
    }

    #[test]
    fn turning_and_moving_the_model_keeps_its_size() {
        let mesh = Solid::cuboid(DVec3::new(10.0, 6.0, 3.0))
            .union(&Solid::cylinder(2.0, 2.0, 9.0, 24))
            .to_mesh();
        let size = model_size(&mesh);
        let mut rng = StdRng::seed_from_u64(7);
        for _ in 0..20 {
            let axis = DVec3::new(
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .normalize_or(DVec3::Z);
            let rotation =
                DMat3::from_quat(DQuat::from_axis_angle(axis, rng.random_range(0.0..6.3)));
            let offset = DVec3::splat(rng.random_range(-500.0..500.0));
            let moved = mesh.transformed(rotation, offset);
            assert!((model_size(&moved) - size).abs() <= 1e-9 * size);
            // The bounding-box diagonal does move: the reason this exists.
        }
    }

    #[test]
    fn the_ball_contains_every_point_and_touches_its_support() {
        let mut rng = StdRng::seed_from_u64(3);
        for n in [1usize, 2, 3, 5, 50, 2000] {
            let points: Vec<DVec3> = (0..n)
                .map(|_| {
                    DVec3::new(
                        rng.random_range(-1.0..1.0),
                        rng.random_range(-3.0..3.0),
                        rng.random_range(-0.5..0.5),
                    )
                })
                .collect();
            let ball = enclosing_ball(&points).unwrap();
            let farthest = radius_over(ball.center, &points);
            assert!(farthest <= ball.radius * (1.0 + 1e-9) + 1e-12, "n = {n}");
            // Smallest: no ball around a nudged centre is smaller by more than rounding.
            for _ in 0..50 {
                let step = DVec3::new(
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                    rng.random_range(-1.0..1.0),
                ) * 1e-3;
                assert!(radius_over(ball.center + step, &points) >= farthest - 1e-12);
            }
        }
    }

    #[test]
    fn co_circular_points_are_handled() {
        // A 64-gon's rim twice: every point lies on one circle per rim.
        let points: Vec<DVec3> = (0..128)
            .map(|i| {
                let a = (i % 64) as f64 * std::f64::consts::TAU / 64.0;
                DVec3::new(5.0 * a.cos(), 5.0 * a.sin(), if i < 64 { 0.0 } else { 4.0 })
            })
            .collect();
        let ball = enclosing_ball(&points).unwrap();
        let expected = (25.0f64 + 4.0).sqrt();
        assert!((ball.radius - expected).abs() < 1e-9, "{}", ball.radius);
    }

    #[test]
    fn no_points_no_ball() {
        assert!(enclosing_ball(&[]).is_none());
    }
}
