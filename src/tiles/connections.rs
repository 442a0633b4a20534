//! Connection classes of tile-graph edges (DESIGN.md, "Tile graph"): two edges are
//! equivalent when they join the same two types in the same relative placement, up to
//! the self-symmetries of both types (Sec. 4.2.1).
//!
//! Rigid–rigid edges compare the relative pose of the two instances; edges with a
//! slippable tile compare how it attaches (a line's direction or a plane's normal in
//! the rigid or profile tile's representative frame), since a slippable tile's
//! position along its free directions does not matter.

use glam::DVec3;

use crate::symmetry::RigidMotion;

/// What an edge looks like from its lower-typed end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Placement {
    /// Pose of b's representative in a's representative frame.
    Pose(RigidMotion),
    /// A line or plane in a's representative frame: the perpendicular from a's element
    /// to it and its direction (a line's) or normal (a plane's).
    Line { offset: DVec3, direction: DVec3 },
    /// Nothing to compare (plane–plane).
    None,
}

/// Tolerances for deciding that two placements are the same.
#[derive(Debug, Clone, Copy)]
pub struct PlacementTolerance {
    /// Largest difference of rotation-matrix entries or unit-vector components.
    pub rotation: f64,
    /// Largest difference of translations, mm.
    pub translation: f64,
}

fn close(a: &Placement, b: &Placement, tol: &PlacementTolerance) -> bool {
    match (a, b) {
        (Placement::Pose(x), Placement::Pose(y)) => {
            x.same_rotation(y, tol.rotation)
                && x.translation.distance(y.translation) <= tol.translation
        }
        (
            Placement::Line {
                offset: o1,
                direction: d1,
            },
            Placement::Line {
                offset: o2,
                direction: d2,
            },
        ) => (*d1 - *d2).abs().max_element() <= tol.rotation && o1.distance(*o2) <= tol.translation,
        (Placement::None, Placement::None) => true,
        _ => false,
    }
}

/// A sort key that picks one variant deterministically as the class's canonical
/// placement (rounded, so noise does not decide).
fn order_key(p: &Placement) -> Vec<i64> {
    let q = |x: f64| (x * 1e4).round() as i64;
    match p {
        Placement::Pose(m) => {
            let r = m.rotation;
            [r.x_axis, r.y_axis, r.z_axis, m.translation]
                .iter()
                .flat_map(|c| [q(c.x), q(c.y), q(c.z)])
                .collect()
        }
        Placement::Line { offset, direction } => [offset, direction]
            .iter()
            .flat_map(|c| [q(c.x), q(c.y), q(c.z)])
            .collect(),
        Placement::None => Vec::new(),
    }
}

/// Groups edges into classes by (type a, type b, placement up to the given variants).
#[derive(Debug, Default)]
pub struct ClassBuilder {
    /// (type a, type b, canonical placement, edge count)
    pub classes: Vec<(u32, u32, Placement, usize)>,
}

impl ClassBuilder {
    /// Class of an edge between types `a` ≤ `b` whose placement can be any of
    /// `variants` (all equivalent descriptions of the same connection).
    pub fn classify(
        &mut self,
        a: u32,
        b: u32,
        variants: &[Placement],
        tol: &PlacementTolerance,
    ) -> u32 {
        for (k, (ta, tb, placement, count)) in self.classes.iter_mut().enumerate() {
            if *ta == a && *tb == b && variants.iter().any(|v| close(v, placement, tol)) {
                *count += 1;
                return k as u32;
            }
        }
        let canonical = variants
            .iter()
            .min_by(|x, y| order_key(x).cmp(&order_key(y)))
            .copied()
            .unwrap_or(Placement::None);
        self.classes.push((a, b, canonical, 1));
        self.classes.len() as u32 - 1
    }
}

/// A self-symmetry group, or the trivial one when none was recorded (planar types).
fn or_identity(symmetries: &[RigidMotion]) -> &[RigidMotion] {
    const TRIVIAL: &[RigidMotion] = &[RigidMotion::IDENTITY];
    if symmetries.is_empty() {
        TRIVIAL
    } else {
        symmetries
    }
}

/// All descriptions of the relative pose `relative` (b's representative seen from
/// a's) under the self-symmetries of both types; when both ends have the same type
/// the edge can also be read from b's side.
pub fn pose_variants(
    relative: &RigidMotion,
    symmetries_a: &[RigidMotion],
    symmetries_b: &[RigidMotion],
    same_type: bool,
) -> Vec<Placement> {
    let (sa, sb) = (or_identity(symmetries_a), or_identity(symmetries_b));
    let mut out = Vec::with_capacity(sa.len() * sb.len() * 2);
    let mut readings = vec![*relative];
    if same_type {
        readings.push(relative.inverse());
    }
    for reading in &readings {
        for s in sa {
            for t in sb {
                out.push(Placement::Pose(s.inverse().after(reading).after(t)));
            }
        }
    }
    out
}

/// All descriptions of a line (or plane) seen from a: `offset` and `direction` in
/// a's representative frame, under a's self-symmetries and both signs of the
/// direction (callers filter the signs for planes, whose normals have one).
pub fn line_variants(
    offset: DVec3,
    direction: DVec3,
    symmetries_a: &[RigidMotion],
) -> Vec<Placement> {
    let sa = or_identity(symmetries_a);
    let mut out = Vec::new();
    for s in sa {
        let inverse = s.inverse();
        let (o, d) = (
            inverse.apply_vector(offset),
            inverse.apply_vector(direction),
        );
        out.push(Placement::Line {
            offset: o,
            direction: d,
        });
        out.push(Placement::Line {
            offset: o,
            direction: -d,
        });
    }
    out
}
