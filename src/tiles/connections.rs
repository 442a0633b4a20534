//! Connection classes of tile-graph edges (DESIGN.md, "Tile graph"): two edges are
//! equivalent when they join the same two types in the same relative placement, up to
//! the self-symmetries of both types (Sec. 4.2.1).
//!
//! Rigid–rigid edges compare the relative pose of the two instances; edges with a
//! slippable tile compare how it attaches (a line's direction or a plane's normal in
//! the rigid or profile tile's representative frame), since a slippable tile's
//! position along its free directions does not matter.

use glam::DVec3;
use rustc_hash::FxHashMap;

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
/// placement (rounded, so noise does not decide). Variants of one edge are all of one
/// kind, so padding the shorter keys with zeros does not change their order.
fn order_key(p: &Placement) -> [i64; 12] {
    let q = |x: f64| (x * 1e4).round() as i64;
    let mut key = [0; 12];
    let (columns, used) = match p {
        Placement::Pose(m) => (
            [
                m.rotation.x_axis,
                m.rotation.y_axis,
                m.rotation.z_axis,
                m.translation,
            ],
            4,
        ),
        Placement::Line { offset, direction } => {
            ([*offset, *direction, DVec3::ZERO, DVec3::ZERO], 2)
        }
        Placement::None => ([DVec3::ZERO; 4], 0),
    };
    for (k, c) in columns[..used].iter().enumerate() {
        key[3 * k..3 * k + 3].copy_from_slice(&[q(c.x), q(c.y), q(c.z)]);
    }
    key
}

/// Groups edges into classes by (type a, type b, placement up to the given variants).
///
/// Only classes of the same type pair can match, so they are looked up through the
/// pair: a model with a hundred thousand classes has a handful per pair, and a linear
/// scan over all classes made building the tile graph quadratic in its edges.
#[derive(Debug, Default)]
pub struct ClassBuilder {
    /// (type a, type b, canonical placement, edge count)
    pub classes: Vec<(u32, u32, Placement, usize)>,
    /// Indices into `classes` of each type pair's classes, in creation order.
    by_types: FxHashMap<(u32, u32), Vec<u32>>,
}

impl ClassBuilder {
    /// Class of an edge between types `a` ≤ `b` whose placement can be any of
    /// `variants` (all equivalent descriptions of the same connection): the first
    /// class of that type pair, in creation order, that one of them is close to.
    pub fn classify(
        &mut self,
        a: u32,
        b: u32,
        variants: &[Placement],
        tol: &PlacementTolerance,
    ) -> u32 {
        let of_pair = self.by_types.entry((a, b)).or_default();
        for &k in of_pair.iter() {
            let (_, _, placement, count) = &mut self.classes[k as usize];
            if variants.iter().any(|v| close(v, placement, tol)) {
                *count += 1;
                return k;
            }
        }
        let canonical = variants
            .iter()
            .min_by_key(|v| order_key(v))
            .copied()
            .unwrap_or(Placement::None);
        let k = self.classes.len() as u32;
        self.classes.push((a, b, canonical, 1));
        of_pair.push(k);
        k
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
