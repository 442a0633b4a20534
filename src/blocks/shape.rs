//! The CSG expression of a piece: the input model and a few primitives (balls,
//! cylinders, extruded planar patches, half-spaces) combined by union, intersection
//! and difference, in world coordinates (paper Sec. 5, Fig. 11).
//!
//! One expression serves two evaluators: Manifold in-process ([`Shape::evaluate`])
//! and the OpenSCAD script written into the kit (`kit.scad`), so that a user can
//! rebuild, inspect and edit the same pieces with the tool the paper used.

use glam::{DMat3, DVec2, DVec3};
use serde::{Deserialize, Serialize};

use crate::csg::Solid;
use crate::mesh::Mesh;
use crate::symmetry::RigidMotion;

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "op", rename_all = "kebab-case")]
pub enum Shape {
    /// The input model's solid.
    Model,
    /// Ball of `radius` around `center`, swept along `sweep` (the convex hull of the
    /// ball and its copy moved by `sweep`; zero: the ball alone). Its tessellation is
    /// turned by `frame`, so that congruent tiles get congruent facets (the tile's
    /// pose).
    Ball {
        center: DVec3,
        radius: f64,
        frame: Option<DMat3>,
        #[serde(default)]
        sweep: DVec3,
    },
    /// Solid cylinder of `radius` around the segment `from`–`to`, with flat caps,
    /// swept along `sweep` like a ball (zero: the cylinder alone). Its polygon is
    /// turned by `frame` (whose third axis is the segment's direction, up to sign),
    /// for the same reason.
    Cylinder {
        from: DVec3,
        to: DVec3,
        radius: f64,
        frame: Option<DMat3>,
        #[serde(default)]
        sweep: DVec3,
    },
    /// Triangles of a planar patch extruded against the patch's outward normal
    /// `u × v` by `depth`: the union of one triangular prism per triangle (points in
    /// world coordinates, counter-clockwise seen from outside).
    Prism {
        triangles: Vec<[DVec3; 3]>,
        normal: DVec3,
        depth: f64,
    },
    /// The points x with `normal · x ≥ offset`.
    HalfSpace {
        normal: DVec3,
        offset: f64,
    },
    Union {
        of: Vec<Shape>,
    },
    Intersection {
        of: Vec<Shape>,
    },
    Difference {
        base: Box<Shape>,
        minus: Vec<Shape>,
    },
    /// The convex hull of the shapes (a filled rigid piece's span: the material
    /// between its corners and lines).
    Hull {
        of: Vec<Shape>,
    },
}

/// The empty union: nothing.
impl Default for Shape {
    fn default() -> Self {
        Shape::Union { of: Vec::new() }
    }
}

/// How finely curved primitives are tessellated, shared by both evaluators.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Resolution {
    /// Segments around a ball's or a cylinder's circumference (OpenSCAD's `$fn`).
    pub segments: u32,
}

impl Resolution {
    /// How far below the true surface of a unit ball or cylinder its facets reach
    /// at this resolution: for the cylinder the sagitta of the regular n-gon, for the
    /// ball (Manifold's subdivided octahedron, vertices on the sphere) its nearest
    /// face plane, measured on the tessellation itself.
    pub fn facet_depth(&self) -> f64 {
        let polygon = 1.0 - (std::f64::consts::PI / self.segments.max(3) as f64).cos();
        let sphere = Solid::sphere(1.0, self.segments).to_mesh();
        let nearest_face = (0..sphere.triangles.len())
            .filter(|&t| sphere.triangle_area(t) > 0.0)
            .map(|t| {
                let [a, ..] = sphere.corners(t);
                sphere.triangle_normal(t).dot(a).abs()
            })
            .fold(1.0f64, f64::min);
        polygon.max(1.0 - nearest_face)
    }
}

impl Default for Resolution {
    /// 16: a cylinder of radius ρ then deviates from the true one by at most
    /// ρ (1 − cos(π/16)) ≈ 0.02 ρ and a ball (Manifold's subdivided octahedron) by
    /// 0.046 ρ ([`Resolution::facet_depth`]), 0.1 mm at the fence's ρ = 2.2 mm,
    /// below what FDM prints; 32 segments cut 3× slower (docs/performance.md).
    fn default() -> Self {
        Resolution { segments: 16 }
    }
}

impl Shape {
    pub fn union(of: Vec<Shape>) -> Shape {
        if of.len() == 1 {
            of.into_iter().next().expect("one")
        } else {
            Shape::Union { of }
        }
    }

    pub fn intersection(of: Vec<Shape>) -> Shape {
        if of.len() == 1 {
            of.into_iter().next().expect("one")
        } else {
            Shape::Intersection { of }
        }
    }

    pub fn difference(base: Shape, minus: Vec<Shape>) -> Shape {
        if minus.is_empty() {
            base
        } else {
            Shape::Difference {
                base: Box::new(base),
                minus,
            }
        }
    }

    /// Number of primitives (leaves) in the expression.
    pub fn primitive_count(&self) -> usize {
        match self {
            Shape::Union { of } | Shape::Intersection { of } | Shape::Hull { of } => {
                of.iter().map(Shape::primitive_count).sum()
            }
            Shape::Difference { base, minus } => {
                base.primitive_count() + minus.iter().map(Shape::primitive_count).sum::<usize>()
            }
            _ => 1,
        }
    }

    /// Evaluate with Manifold. `model` is the input solid; half-spaces are applied
    /// as plane trims where they are intersected, and as boxes of `world` (a box
    /// around everything, with margin) elsewhere.
    pub fn evaluate(&self, model: &Solid, world: &(DVec3, DVec3), res: Resolution) -> Solid {
        match self {
            Shape::Model => model.clone(),
            Shape::Ball {
                center,
                radius,
                frame,
                sweep,
            } => swept_ball(*center, *radius, *frame, *sweep, res),
            Shape::Cylinder {
                from,
                to,
                radius,
                frame,
                sweep,
            } => swept_cylinder(*from, *to, *radius, *frame, *sweep, res),
            Shape::Prism {
                triangles,
                normal,
                depth,
            } => {
                let (triangles, depth) = lifted(triangles, *normal, *depth);
                prism(&triangles, *normal, depth)
            }
            Shape::HalfSpace { normal, offset } => {
                Solid::box_between(world.0, world.1).trim_by_plane(*normal, *offset)
            }
            Shape::Union { of } => {
                Solid::union_all(of.iter().map(|s| s.evaluate(model, world, res)))
            }
            Shape::Hull { of } => {
                Solid::union_all(of.iter().map(|s| s.evaluate(model, world, res))).hull()
            }
            Shape::Intersection { of } => {
                // Solids first, then the half-spaces as trims (cheap and exact).
                let mut solid: Option<Solid> = None;
                let mut planes = Vec::new();
                for s in of {
                    match s {
                        Shape::HalfSpace { normal, offset } => planes.push((*normal, *offset)),
                        _ => {
                            let next = s.evaluate(model, world, res);
                            solid = Some(match solid {
                                None => next,
                                Some(acc) => acc.intersection(&next),
                            });
                        }
                    }
                }
                let mut solid = solid.unwrap_or_else(|| Solid::box_between(world.0, world.1));
                for (normal, offset) in planes {
                    if solid.is_empty() {
                        break;
                    }
                    solid = solid.trim_by_plane(normal, offset);
                }
                solid
            }
            Shape::Difference { base, minus } => {
                let base = base.evaluate(model, world, res);
                if base.is_empty() {
                    return base;
                }
                let cut = Solid::union_all(minus.iter().map(|s| s.evaluate(model, world, res)));
                base.difference(&cut)
            }
        }
    }
}

/// Ball as Manifold builds it (a subdivided octahedron with `segments` around),
/// turned by `frame`.
pub fn ball(center: DVec3, radius: f64, frame: Option<DMat3>, res: Resolution) -> Solid {
    if radius <= 0.0 {
        return Solid::empty();
    }
    let sphere = Solid::sphere(radius, res.segments);
    match frame {
        Some(rotation) if rotation != DMat3::IDENTITY => sphere.transformed(&RigidMotion {
            rotation,
            translation: center,
        }),
        _ => sphere.translate(center),
    }
}

/// [`ball`] swept along `sweep`: the hull of the ball and its moved copy, which is
/// exactly the faceted ball's swept volume (both are convex).
pub fn swept_ball(
    center: DVec3,
    radius: f64,
    frame: Option<DMat3>,
    sweep: DVec3,
    res: Resolution,
) -> Solid {
    let start = ball(center, radius, frame, res);
    if sweep == DVec3::ZERO || start.is_empty() {
        return start;
    }
    start.union(&start.translate(sweep)).hull()
}

/// A cylinder swept along `sweep`: the convex hull of it and its moved copy.
pub fn swept_cylinder(
    from: DVec3,
    to: DVec3,
    radius: f64,
    frame: Option<DMat3>,
    sweep: DVec3,
    res: Resolution,
) -> Solid {
    let start = cylinder(from, to, radius, frame, res);
    if sweep == DVec3::ZERO || start.is_empty() {
        return start;
    }
    start.union(&start.translate(sweep)).hull()
}

/// The frame a cylinder from `from` to `to` is built in: `frame` with its third axis
/// turned to point from the first end to the second, or the default frame.
pub fn cylinder_frame(from: DVec3, to: DVec3, frame: Option<DMat3>) -> DMat3 {
    let axis = (to - from).normalize();
    match frame {
        Some(f) if f.z_axis.dot(axis) >= 0.0 => f,
        // The same polygon seen from the other end: a half turn about its first axis.
        Some(f) => DMat3::from_cols(f.x_axis, -f.y_axis, -f.z_axis),
        None => rotation_onto(axis),
    }
}

/// A rotation taking +z onto `axis` (unit), exact for the coordinate axes.
pub fn rotation_onto(axis: DVec3) -> DMat3 {
    let z = axis.normalize();
    if z.z > 1.0 - 1e-12 {
        return DMat3::IDENTITY;
    }
    if z.z < -1.0 + 1e-12 {
        // Half turn about x.
        return DMat3::from_cols(DVec3::X, -DVec3::Y, -DVec3::Z);
    }
    // Keep the x axis horizontal so that the polygon's first vertex has a fixed,
    // documented place (the OpenSCAD script uses the same frame).
    let x = DVec3::Z.cross(z).normalize();
    let y = z.cross(x);
    DMat3::from_cols(x, y, z)
}

pub fn cylinder(
    from: DVec3,
    to: DVec3,
    radius: f64,
    frame: Option<DMat3>,
    res: Resolution,
) -> Solid {
    let length = from.distance(to);
    if length <= 0.0 || radius <= 0.0 {
        return Solid::empty();
    }
    let motion = RigidMotion {
        rotation: cylinder_frame(from, to, frame),
        translation: from,
    };
    Solid::cylinder(radius, radius, length, res.segments).transformed(&motion)
}

/// The union of the triangles' prisms, built as one extrusion of the patch's outline
/// (outer loops and holes) in its plane. A union of one prism per triangle is the same
/// solid, but after rounding its shared side walls can leave zero-thickness sheets
/// inside; it is the fallback when the outline is ambiguous (loops touching at a
/// vertex).
/// How far a patch's prism reaches out of the model, mm. Its top would otherwise lie
/// in the model's face, and a neighbour's clearance cut (the piece minus the grown
/// prism) kept a sheet of zero thickness there after Manifold's f32 rounding. Far
/// below any gap in a printable model, so the lift never reaches other material.
pub const PRISM_LIFT: f64 = 0.01;

/// A patch and depth as [`Shape::Prism`] is built: moved out by [`PRISM_LIFT`] and
/// that much deeper.
pub fn lifted(triangles: &[[DVec3; 3]], normal: DVec3, depth: f64) -> (Vec<[DVec3; 3]>, f64) {
    let up = normal.normalize() * PRISM_LIFT;
    (
        triangles.iter().map(|t| t.map(|p| p + up)).collect(),
        depth + PRISM_LIFT,
    )
}

pub fn prism(triangles: &[[DVec3; 3]], normal: DVec3, depth: f64) -> Solid {
    let union_of_prisms =
        || Solid::union_all(triangles.iter().map(|t| triangular_prism(t, normal, depth)));
    if triangles.is_empty() || depth <= 0.0 {
        return Solid::empty();
    }
    // Shared corners are bit-identical (they come from one mesh's vertices).
    let mut index: std::collections::HashMap<[u64; 3], u32> = std::collections::HashMap::new();
    let mut positions: Vec<DVec3> = Vec::new();
    let mut faces = Vec::with_capacity(triangles.len());
    for t in triangles {
        faces.push(t.map(|p| {
            *index
                .entry([p.x.to_bits(), p.y.to_bits(), p.z.to_bits()])
                .or_insert_with(|| {
                    positions.push(p);
                    (positions.len() - 1) as u32
                })
        }));
    }
    let patch = Mesh::new(positions, faces);
    let edges = crate::mesh::topology::edge_uses(&patch);
    let boundary = edges.values().filter(|u| u.len() == 1).count();
    let loops = crate::mesh::topology::boundary_loops(&edges);
    if loops.iter().map(Vec::len).sum::<usize>() != boundary || loops.is_empty() {
        return union_of_prisms();
    }
    let frame = rotation_onto(normal);
    let origin = patch.positions[0];
    let (u, v) = (frame.x_axis, frame.y_axis);
    // The loops run as a hole filling would (reversed); the patch's own outline runs
    // the other way: outer loops counter-clockwise seen from outside.
    let outlines: Vec<Vec<DVec2>> = loops
        .iter()
        .map(|l| {
            l.iter()
                .rev()
                .map(|&i| in_plane(patch.positions[i as usize], origin, u, v))
                .collect()
        })
        .collect();
    let solid = Solid::extrude(&outlines, depth);
    let placed = solid.transformed(&RigidMotion {
        rotation: frame,
        translation: origin - frame.z_axis * depth,
    });
    // A wrong outline shows in the volume: fall back then.
    let area: f64 = (0..patch.triangles.len())
        .map(|t| patch.triangle_area(t))
        .sum();
    if (placed.volume() - area * depth).abs() > 1e-6 * (area * depth).max(1e-9) + 1e-9 {
        return union_of_prisms();
    }
    placed
}

/// The prism between triangle `t` and its copy moved by `-depth · normal`.
pub fn triangular_prism(t: &[DVec3; 3], normal: DVec3, depth: f64) -> Solid {
    let down = -normal.normalize() * depth;
    let positions = vec![t[0], t[1], t[2], t[0] + down, t[1] + down, t[2] + down];
    // Top keeps the triangle's (outward) orientation, bottom is reversed, and the
    // three sides close it.
    let triangles = vec![
        [0, 1, 2],
        [3, 5, 4],
        [0, 3, 4],
        [0, 4, 1],
        [1, 4, 5],
        [1, 5, 2],
        [2, 5, 3],
        [2, 3, 0],
    ];
    Solid::from_mesh(&Mesh::new(positions, triangles)).unwrap_or_else(|_| Solid::empty())
}

/// Coordinates of `p` in the frame (`origin`, `u`, `v`).
pub fn in_plane(p: DVec3, origin: DVec3, u: DVec3, v: DVec3) -> DVec2 {
    let d = p - origin;
    DVec2::new(d.dot(u), d.dot(v))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn world() -> (DVec3, DVec3) {
        (DVec3::splat(-100.0), DVec3::splat(100.0))
    }

    #[test]
    fn differently_turned_balls_differ_by_at_most_the_facet_depth() {
        let res = Resolution::default();
        let depth = res.facet_depth();
        assert!(depth > 1.0 - (std::f64::consts::PI / 16.0).cos() - 1e-12);
        let radius = 2.5;
        let plain = ball(DVec3::ZERO, radius, None, res).to_mesh();
        let turned = ball(
            DVec3::ZERO,
            radius,
            Some(DMat3::from_axis_angle(
                DVec3::new(0.3, -1.0, 0.7).normalize(),
                0.37,
            )),
            res,
        )
        .to_mesh();
        let d = crate::check::hausdorff(&plain, &turned, 4000).unwrap();
        assert!(d <= radius * depth + 1e-9, "{d} against {}", radius * depth);
        // And the bound is not loose by much: they do differ by a good part of it.
        assert!(d > 0.3 * radius * depth, "{d}");
    }

    fn cube() -> Solid {
        Solid::box_between(DVec3::ZERO, DVec3::splat(10.0))
    }

    #[test]
    fn half_space_cut_splits_the_volume_exactly() {
        let model = cube();
        let res = Resolution::default();
        let plane = Shape::HalfSpace {
            normal: DVec3::X,
            offset: 3.0,
        };
        let kept = Shape::intersection(vec![Shape::Model, plane.clone()]);
        let rest = Shape::difference(Shape::Model, vec![plane]);
        let a = kept.evaluate(&model, &world(), res).volume();
        let b = rest.evaluate(&model, &world(), res).volume();
        assert!((a - 700.0).abs() < 1e-3, "{a}");
        assert!((b - 300.0).abs() < 1e-3, "{b}");
    }

    #[test]
    fn a_prism_under_a_face_has_its_area_times_depth() {
        let model = cube();
        let top = [
            DVec3::new(0.0, 0.0, 10.0),
            DVec3::new(10.0, 0.0, 10.0),
            DVec3::new(10.0, 10.0, 10.0),
        ];
        let other = [top[0], top[2], DVec3::new(0.0, 10.0, 10.0)];
        let prism = Shape::Prism {
            triangles: vec![top, other],
            normal: DVec3::Z,
            depth: 2.0,
        };
        let v = Shape::intersection(vec![Shape::Model, prism])
            .evaluate(&model, &world(), Resolution::default())
            .volume();
        assert!((v - 200.0).abs() < 1e-3, "{v}");
    }

    #[test]
    fn cylinders_point_along_their_segment() {
        let res = Resolution { segments: 64 };
        let c = cylinder(
            DVec3::new(1.0, 2.0, 3.0),
            DVec3::new(1.0, 12.0, 3.0),
            2.0,
            None,
            res,
        );
        let bb = c.to_mesh().bounding_box().unwrap();
        assert!((bb.max.y - 12.0).abs() < 1e-4 && (bb.min.y - 2.0).abs() < 1e-4);
        assert!((bb.max.x - 3.0).abs() < 0.01 && (bb.min.z - 1.0).abs() < 0.01);
        // A 64-gon's area against the circle's.
        let expected = 0.5 * 64.0 * 4.0 * (std::f64::consts::TAU / 64.0).sin() * 10.0;
        assert!((c.volume() - expected).abs() < 1e-2, "{}", c.volume());
    }

    #[test]
    fn rotation_onto_is_proper_and_maps_z() {
        for axis in [DVec3::X, -DVec3::Z, DVec3::new(1.0, 2.0, -3.0).normalize()] {
            let r = rotation_onto(axis);
            assert!((r.determinant() - 1.0).abs() < 1e-12);
            assert!((r * DVec3::Z - axis).length() < 1e-12);
        }
    }
}
