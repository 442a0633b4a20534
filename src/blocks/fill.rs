//! Filled rigid pieces (paper Sec. 5, Fig. 11; docs/design-choices.md, "Filled rigid
//! pieces"). As the union of its tiles' regions, a rigid piece whose corners and
//! lines lie further apart than their primitives reach is a skeleton of its edges: a
//! merlon 4 mm thick, whose balls and cylinders have a radius of 0.9 mm, comes out
//! as a frame of rods 0.7–1.4 mm across. The paper merges the r-neighbourhoods of
//! the corners with the edges and planar areas between them, and carves the block
//! out. Here such a piece is instead the model within the convex hull of its
//! corners and its lines' segments: a merlon's hull is the merlon, cut off from the
//! wall below by the plane through its foot corners. A hull is convex, so it holds
//! no hole that would trap a neighbour, and congruent pieces have congruent hulls.
//! The clearance moves the hull's faces back where they cut through the model, not
//! those that lie on its surface.
//!
//! A hull is taken only where it claims nothing of another rigid piece, and for
//! every piece of a type or for none, so that the type's instances stay congruent.

use std::collections::HashSet;

use glam::DVec3;

use super::regions::Elements;
use super::shape::{PRISM_LIFT, Resolution, Shape};
use crate::csg::Solid;
use crate::mesh::Mesh;

/// A filled piece's hull and the piece it makes.
#[derive(Clone)]
pub(super) struct Fill {
    /// The hull, exact and grown by the clearance (the slippable pieces are cut
    /// from what the hulls leave, and kept out of the grown ones).
    pub hull: Shape,
    pub grown: Shape,
    /// The piece's region: the hull less the neighbouring rigid pieces it reaches
    /// into, exact; and the hull with its cut faces moved back by the clearance,
    /// less those pieces' regions grown by it.
    pub exact: Shape,
    pub cleared: Shape,
}

/// One rigid piece as the fill decision sees it.
pub(super) struct RigidSpan<'a> {
    pub members: &'a [u32],
    pub grammar_type: Option<u32>,
    /// The piece without a fill: the model within its members' regions, as a mesh
    /// and as an expression; and its members' regions grown by the clearance.
    pub exact: &'a Mesh,
    pub exact_shape: Shape,
    pub grown_shape: Shape,
}

/// A hull must hold at least this much more material than the piece's own
/// regions (as a fraction of theirs) to be taken.
const MIN_GAIN: f64 = 0.001;

/// Shared volume below this fraction of a hull's material is rounding at a face two
/// solids share, not a claim on the other's material.
const SHARED_ROUNDING: f64 = 1e-4;

/// A convex hull's face: outward normal, offset, and whether it lies on the
/// model's surface.
#[derive(Clone, Copy)]
struct Face {
    normal: DVec3,
    offset: f64,
    on_surface: bool,
}

/// One piece's hull: its faces, the model within it, that material's volume and
/// box.
struct Hull {
    faces: Vec<Face>,
    material: Solid,
    volume: f64,
    bounds: (DVec3, DVec3),
}

/// The hull of every rigid piece, and which types gain from theirs.
pub(super) struct Hulls<'e> {
    elements: &'e Elements<'e>,
    hulls: Vec<Option<Hull>>,
    wanting: HashSet<Option<u32>>,
}

impl<'e> Hulls<'e> {
    pub fn new(
        elements: &'e Elements<'e>,
        pieces: &[RigidSpan],
        model: &Solid,
        world: &(DVec3, DVec3),
        res: Resolution,
    ) -> Hulls<'e> {
        let gains = |volume: f64, piece: &RigidSpan| {
            volume > piece.exact.signed_volume() * (1.0 + MIN_GAIN)
        };
        // The hulls alone first: the material within one is no more than the hull,
        // so a type none of whose hulls is larger than its pieces cannot gain, and
        // the model (the costly operand) is intersected only for the others.
        let shapes: Vec<Option<(Vec<Face>, Solid)>> = pieces
            .iter()
            .map(|piece| {
                let faces = hull_faces(elements, &span_points(elements, piece.members))?;
                let hull = half_spaces(&faces, 0.0).evaluate(model, world, res);
                Some((faces, hull))
            })
            .collect();
        let mut candidates: HashSet<Option<u32>> = HashSet::new();
        for (piece, shape) in pieces.iter().zip(&shapes) {
            if let Some((_, hull)) = shape
                && gains(hull.volume(), piece)
            {
                candidates.insert(piece.grammar_type);
            }
        }
        let hulls: Vec<Option<Hull>> = pieces
            .iter()
            .zip(shapes)
            .map(|(piece, shape)| {
                let (faces, hull) = shape?;
                if !candidates.contains(&piece.grammar_type) {
                    return None;
                }
                let material = model.intersection(&hull);
                let bounds = boxed(&material.to_mesh())?;
                let volume = material.volume();
                Some(Hull {
                    faces,
                    material,
                    volume,
                    bounds,
                })
            })
            .collect();
        let mut wanting = HashSet::new();
        for (piece, hull) in pieces.iter().zip(&hulls) {
            if let Some(hull) = hull
                && gains(hull.volume, piece)
            {
                wanting.insert(piece.grammar_type);
            }
        }
        Hulls {
            elements,
            hulls,
            wanting,
        }
    }

    /// Does some piece of the type gain from its hull.
    pub fn wants(&self, grammar_type: Option<u32>) -> bool {
        self.wanting.contains(&grammar_type)
    }

    /// The fill of each rigid piece (`None`: its members' regions alone). A piece
    /// is filled when its type gains from it and no piece of the type has a hull
    /// that meets another filled piece's hull; the hull gives way to the rigid
    /// pieces that are not filled, except to those that `ignored` says stay in the
    /// slippable pieces anyway (a hull takes their material).
    pub fn fills(
        &self,
        pieces: &[RigidSpan],
        ignored: impl Fn(usize) -> bool,
        clearance: f64,
    ) -> Vec<Option<Fill>> {
        let wants =
            |k: usize| self.hulls[k].is_some() && self.wants(pieces[k].grammar_type) && !ignored(k);
        // Types with a piece whose hull meets another wanting piece's hull.
        let mut refused: HashSet<Option<u32>> = HashSet::new();
        for k in (0..pieces.len()).filter(|&k| wants(k)) {
            let hull = self.hulls[k].as_ref().expect("a hull");
            let rounding = SHARED_ROUNDING * hull.volume.max(f64::MIN_POSITIVE);
            for j in (k + 1..pieces.len()).filter(|&j| wants(j)) {
                let other = self.hulls[j].as_ref().expect("a hull");
                if meets(hull.bounds, other.bounds)
                    && hull.material.intersection(&other.material).volume() > rounding
                {
                    refused.insert(pieces[k].grammar_type);
                    refused.insert(pieces[j].grammar_type);
                }
            }
        }
        let filled = |k: usize| wants(k) && !refused.contains(&pieces[k].grammar_type);
        let exact_boxes: Vec<Option<(DVec3, DVec3)>> =
            pieces.iter().map(|p| boxed(p.exact)).collect();
        (0..pieces.len())
            .map(|k| {
                if !filled(k) {
                    return None;
                }
                let Hull { faces, bounds, .. } = self.hulls[k].as_ref()?;
                // The rigid pieces that stay rigid unfilled and whose material the
                // hull reaches (a neighbour's ball, cut off from this piece's
                // corner by a bisector).
                let grow = DVec3::splat(2.0 * clearance + 1e-3);
                let reach = (bounds.0 - grow, bounds.1 + grow);
                let yielding: Vec<usize> = (0..pieces.len())
                    .filter(|&j| j != k && !filled(j) && !ignored(j))
                    .filter(|&j| exact_boxes[j].is_some_and(|b| meets(reach, b)))
                    .collect();
                // Balls and cylinders of radius c around the corners and segments.
                let grown = balls_hull(self.elements, pieces[k].members, clearance)?;
                Some(Fill {
                    exact: Shape::difference(
                        half_spaces(faces, 0.0),
                        yielding
                            .iter()
                            .map(|&j| pieces[j].exact_shape.clone())
                            .collect(),
                    ),
                    cleared: Shape::difference(
                        half_spaces(faces, clearance),
                        yielding
                            .iter()
                            .map(|&j| pieces[j].grown_shape.clone())
                            .collect(),
                    ),
                    hull: half_spaces(faces, 0.0),
                    grown,
                })
            })
            .collect()
    }
}

/// The corners and the ends of the line segments among `members`.
fn span_points(elements: &Elements, members: &[u32]) -> Vec<DVec3> {
    let mut points = Vec::new();
    for &m in members {
        if let Some(c) = elements.corner_center(m as usize) {
            points.push(c);
        } else if let Some((a, b)) = elements.line_segment(m as usize) {
            // Without the lift past the line's own ends (a cylinder's cap must not
            // lie in the face where the line ends; a hull's face must).
            let lift = (b - a).normalize_or_zero() * PRISM_LIFT;
            if a.distance(b) > 2.0 * PRISM_LIFT {
                points.extend([a + lift, b - lift]);
            }
        }
    }
    points
}

/// The faces of the points' convex hull (`None` when it has no volume, or when a
/// face that cuts through the model grazes its surface). Manifold
/// builds hulls of solids, so each point is a small cube of half-size s; a face
/// of that hull with unit normal n lies s·|n|₁ beyond the points' own supporting
/// plane, which gives the exact offset back. The cubes' corners add supporting
/// planes that only touch the hull at a vertex or an edge; they cut nothing off.
fn hull_faces(elements: &Elements, points: &[DVec3]) -> Option<Vec<Face>> {
    if points.len() < 4 {
        return None;
    }
    let s = 1e-3 * elements.radius;
    let hull = Solid::union_all(
        points
            .iter()
            .map(|&p| Solid::box_between(p - DVec3::splat(s), p + DVec3::splat(s))),
    )
    .hull();
    let mesh = hull.to_mesh();
    // A hull no thicker than the cubes has no volume of its own.
    let size = mesh.bounding_box()?.size();
    if size.min_element() <= 4.0 * s {
        return None;
    }
    let tolerance = 1e-6 * elements.radius.max(1.0);
    let mut faces: Vec<(Face, (DVec3, DVec3), f64)> = Vec::new();
    for t in 0..mesh.triangles.len() {
        let normal = mesh.triangle_normal(t);
        if !normal.is_finite() || normal.length_squared() < 0.5 {
            continue;
        }
        let corners = mesh.corners(t);
        let offset = normal.dot(corners[0]) - s * normal.abs().element_sum();
        let lo = corners[0].min(corners[1]).min(corners[2]);
        let hi = corners[0].max(corners[1]).max(corners[2]);
        let area = mesh.triangle_area(t);
        match faces.iter_mut().find(|(f, _, _)| {
            f.normal.dot(normal) > 1.0 - 1e-12 && (f.offset - offset).abs() <= tolerance
        }) {
            Some((_, bounds, sum)) => {
                *bounds = (bounds.0.min(lo), bounds.1.max(hi));
                *sum += area;
            }
            None => faces.push((
                Face {
                    normal,
                    offset,
                    on_surface: false,
                },
                (lo, hi),
                area,
            )),
        }
    }
    // The cubes' own facets, at the hull's edges and vertices, are strips about
    // 2s wide: supporting planes that touch the points' hull only along an edge or
    // at a vertex. Its true faces (translated copies of them) are what bound it.
    faces.retain(|(_, (lo, hi), area)| *area > STRIP_WIDTHS * s * lo.distance(*hi));
    let mut out = Vec::with_capacity(faces.len());
    for (mut face, bounds, _) in faces {
        face.on_surface = elements.on_surface(face.normal, face.offset, bounds);
        // A face that cuts through the model along a surface at a shallow angle
        // would leave a wedge of it in the slab (a castle's tower: the hull's face
        // from its rim down to where the wall meets it runs along the wall's face).
        if !face.on_surface
            && elements.grazes_surface(face.normal, face.offset, bounds, GRAZING_COS)
        {
            return None;
        }
        out.push(face);
    }
    Some(out)
}

/// A face of the cubes' hull narrower than this many cube sizes is a cube's facet.
const STRIP_WIDTHS: f64 = 10.0;

/// A hull's cut face may meet no planar region of the model at less than 30°.
const GRAZING_COS: f64 = 0.866;

/// The hull as half-spaces, its faces that cut through the model moved back by
/// `clearance`, and those on the model's surface moved out by [`PRISM_LIFT`]:
/// Manifold's difference of the model and a solid that shares its faces exactly
/// came out different from run to run (the castle's slabs kept 7 of its 34
/// merlons in one run, 27 in another), as a prism's top did.
fn half_spaces(faces: &[Face], clearance: f64) -> Shape {
    Shape::intersection(
        faces
            .iter()
            .map(|f| {
                let back = if f.on_surface { -PRISM_LIFT } else { clearance };
                Shape::HalfSpace {
                    normal: -f.normal,
                    offset: -(f.offset - back),
                }
            })
            .collect(),
    )
}

/// The hull of balls and cylinders of `radius` around the members' corners and
/// line segments: the points' hull grown by `radius`.
fn balls_hull(elements: &Elements, members: &[u32], radius: f64) -> Option<Shape> {
    let spans: Vec<Shape> = members
        .iter()
        .filter_map(|&m| elements.span_primitive(m as usize, radius - elements.radius))
        .collect();
    (spans.len() >= 2).then_some(Shape::Hull { of: spans })
}

fn boxed(mesh: &Mesh) -> Option<(DVec3, DVec3)> {
    mesh.bounding_box().map(|b| (b.min, b.max))
}

fn meets(a: (DVec3, DVec3), b: (DVec3, DVec3)) -> bool {
    a.0.cmple(b.1).all() && b.0.cmple(a.1).all()
}
