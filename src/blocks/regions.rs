//! The volumetric region of every tile (paper Sec. 5, Fig. 11; DESIGN.md "Blocks"):
//! a ball of radius r around a corner, a cylinder of radius r along a line stretch,
//! the planar patch extruded inward by the plate thickness t. Overlaps are resolved
//! by fixed rules, so that a tile's region depends only on the elements near it and
//! congruent tiles get congruent regions:
//!
//! - corner before line before face: a line's region loses the balls, a face's
//!   region loses the balls and the cylinders;
//! - between two elements of the same rank, the bisector plane: the mid-plane of two
//!   corners (this splits a rigid edge 1:1), of two lines (through their crossing
//!   point, or half-way along their common perpendicular), of two planes (the plane
//!   of points equally deep below both).
//!
//! Regions are built with a growth δ: δ = 0 gives the exact partition; δ = the
//! clearance gives the slightly larger region that is subtracted from every
//! neighbouring piece, which moves each mating surface back by the clearance.

use glam::{DMat3, DVec3};

use super::shape::{Resolution, Shape, rotation_onto};
use crate::csg::Solid;
use crate::features::Features;
use crate::mesh::Mesh;
use crate::tiles::{TileGraph, TileSource};

/// What a tile is, geometrically.
#[derive(Debug, Clone)]
pub enum Element {
    Corner {
        center: DVec3,
    },
    /// The cylinder's segment: the stretch extended by the neighbourhood radius r
    /// (twice the primitives' radius) at both ends, clipped to the line, so that it
    /// reaches the centres of the balls that end it.
    Line {
        from: DVec3,
        to: DVec3,
    },
    /// A part of planar region `region` (several parts may share one region).
    Part {
        region: u32,
    },
}

/// The elements of every tile-graph node and what the rules need to know about them.
pub struct Elements<'a> {
    pub elements: Vec<Element>,
    pub radius: f64,
    pub thickness: f64,
    features: &'a Features,
    mesh: &'a Mesh,
    /// Axis-aligned box of each element's largest region (grown by the largest δ).
    boxes: Vec<(DVec3, DVec3)>,
    /// Axis-aligned box of each planar region's prism (depth t, not grown).
    region_boxes: Vec<(DVec3, DVec3)>,
    /// Region planes: outward normal and offset.
    planes: Vec<(DVec3, f64)>,
    /// The frame each ball or cylinder is tessellated in, from the tile's pose.
    frames: Vec<Option<DMat3>>,
    /// How far each corner's ball is swept out of the model (zero for other nodes).
    sweeps: Vec<DVec3>,
    /// The largest growth regions are built with (boxes are grown by it).
    growth: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum ElementError {
    #[error("tile-graph node {node} has no geometry (an abstract graph cannot be cut into blocks)")]
    Abstract { node: usize },
    #[error(
        "tile-graph node {node} refers to {what} {index}, which the model's features do not have (was the graph computed from another model or radius?)"
    )]
    Missing {
        node: usize,
        what: &'static str,
        index: u32,
    },
}

impl<'a> Elements<'a> {
    pub fn new(
        graph: &TileGraph,
        features: &'a Features,
        mesh: &'a Mesh,
        radius: f64,
        thickness: f64,
        max_growth: f64,
    ) -> Result<Elements<'a>, ElementError> {
        let mut elements = Vec::with_capacity(graph.nodes.len());
        for (node, n) in graph.nodes.iter().enumerate() {
            let element = match &n.source {
                None => return Err(ElementError::Abstract { node }),
                Some(TileSource::Corner { position, .. }) => Element::Corner { center: *position },
                Some(TileSource::LineStretch { line, start, end }) => {
                    let l = features
                        .lines
                        .get(*line as usize)
                        .ok_or(ElementError::Missing {
                            node,
                            what: "feature line",
                            index: *line,
                        })?;
                    let d = l.direction;
                    let clamp = |p: DVec3| {
                        let along = (p - l.start).dot(d).clamp(0.0, l.length);
                        l.start + d * along
                    };
                    let (a, b) = if (*end - *start).dot(d) >= 0.0 {
                        (*start, *end)
                    } else {
                        (*end, *start)
                    };
                    // Past the line's own ends by the prisms' lift: a flat cap lying
                    // in the face where the line ends left zero-thickness sheets
                    // in neighbours' clearance cuts, as a prism's top did. The
                    // ball at that end takes the extra bit.
                    let lift = super::shape::PRISM_LIFT;
                    // Past the stretch's ends by the neighbourhood radius r = 2ρ, so
                    // that it reaches the centres of the balls that end it: by ρ
                    // only, a ring between the ball and the cylinder's cap stayed
                    // outside both (stretches end about r from their corners), and
                    // a piece holding both kept a 0.01 mm rim of its neighbour
                    // there (the house's whole windows, in the wall around them).
                    Element::Line {
                        from: clamp(a - d * 2.0 * radius) - d * lift,
                        to: clamp(b + d * 2.0 * radius) + d * lift,
                    }
                }
                Some(TileSource::RegionPart { region }) => {
                    if features.regions.get(*region as usize).is_none() {
                        return Err(ElementError::Missing {
                            node,
                            what: "planar region",
                            index: *region,
                        });
                    }
                    Element::Part { region: *region }
                }
            };
            elements.push(element);
        }
        let planes: Vec<(DVec3, f64)> = features
            .regions
            .iter()
            .map(|r| (r.normal, r.offset))
            .collect();
        let region_boxes: Vec<(DVec3, DVec3)> = features
            .regions
            .iter()
            .map(|r| {
                let mut lo = DVec3::splat(f64::INFINITY);
                let mut hi = DVec3::splat(f64::NEG_INFINITY);
                for &t in &r.triangles {
                    for p in mesh.corners(t as usize) {
                        for q in [p, p - r.normal * thickness] {
                            lo = lo.min(q);
                            hi = hi.max(q);
                        }
                    }
                }
                (lo, hi)
            })
            .collect();
        let (sweeps, corner_frames) = corner_sweeps(graph, features, mesh, radius);
        // Each tile type's representative: the node whose pose is the identity.
        let mut representative: Vec<Option<usize>> = vec![None; graph.types.len()];
        for (node, tile) in graph.nodes.iter().enumerate() {
            if let Some(pose) = tile.pose
                && pose.translation.length() < 1e-9
                && (pose.rotation - DMat3::IDENTITY)
                    .abs()
                    .to_cols_array()
                    .iter()
                    .all(|v| *v < 1e-9)
                && let Some(slot) = representative.get_mut(tile.tile_type as usize)
                && slot.is_none()
            {
                *slot = Some(node);
            }
        }
        let grow = DVec3::splat(radius + max_growth);
        let boxes = elements
            .iter()
            .zip(&sweeps)
            .map(|(e, sweep)| match e {
                Element::Corner { center } => swept_box(*center, *sweep, grow),
                Element::Line { from, to } => (from.min(*to) - grow, from.max(*to) + grow),
                Element::Part { region } => {
                    let (lo, hi) = region_boxes[*region as usize];
                    (lo - DVec3::splat(max_growth), hi + DVec3::splat(max_growth))
                }
            })
            .collect();
        let frames = graph
            .nodes
            .iter()
            .zip(&elements)
            .enumerate()
            .map(|(node, (_, e))| match (e, &graph.nodes[node].source) {
                // The corner's own frame (from its regions and lines), so that
                // congruent corners get congruent balls wherever the model stands;
                // turned by a fixed odd rotation in that frame, so that no facet or
                // vertex of the ball lies in one of the model's face planes (the
                // coincidence left folded, self-touching triangles after Manifold's
                // f32 rounding).
                (Element::Corner { .. }, _) => {
                    let tile = &graph.nodes[node];
                    // The representative's own frame, carried to this corner by its
                    // pose: congruent instances get exactly congruent balls.
                    let frame = match (tile.pose, representative[tile.tile_type as usize]) {
                        (Some(pose), Some(rep)) => corner_frames[rep].map(|f| pose.rotation * f),
                        _ => corner_frames[node],
                    };
                    frame.map(|f| {
                        f * DMat3::from_axis_angle(DVec3::new(1.0, 2.0, 3.0).normalize(), 0.2)
                    })
                }
                // The polygon turned off the bisector of the line's two faces by an
                // odd angle, for the same reason (with 16 segments a vertex lay in
                // each face of a right-angled edge).
                (Element::Line { from, to }, Some(TileSource::LineStretch { line, .. })) => {
                    line_frame(features, mesh, *line, (*from + *to) * 0.5)
                        .map(|f| f * DMat3::from_rotation_z(0.123))
                }
                _ => None,
            })
            .collect();
        Ok(Elements {
            frames,
            sweeps,
            growth: max_growth,
            elements,
            radius,
            thickness,
            features,
            mesh,
            boxes,
            region_boxes,
            planes,
        })
    }

    fn prism(&self, region: u32, delta: f64) -> Shape {
        let (normal, _) = self.planes[region as usize];
        Shape::Prism {
            triangles: self.features.regions[region as usize]
                .triangles
                .iter()
                .map(|&t| self.mesh.corners(t as usize))
                .collect(),
            normal,
            depth: self.thickness + delta,
        }
    }

    /// Give the corners and lines of each group one sweep: the mean of its corners'
    /// sweep directions, at the same length. A piece's body that joins several
    /// corners moves as one, so its balls must leave the same way (the castle's
    /// battlements: corners swept up and out in three directions locked each
    /// other); its lines' cylinders are swept the same way, so that what lies in
    /// front of them (a window's frame between its face edge and its recess edge,
    /// 1.5 mm apart, left a ridge of the wall in a waist of the frame) comes out
    /// with them. The mean of congruent corners' directions is congruent too. A
    /// group without a swept corner keeps its primitives as they are.
    pub fn unify_sweeps(&mut self, groups: &[Vec<usize>]) {
        for group in groups.iter().filter(|g| g.len() > 1) {
            let sum: DVec3 = group
                .iter()
                .filter(|&&c| matches!(self.elements[c], Element::Corner { .. }))
                .map(|&c| self.sweeps[c].normalize_or_zero())
                .sum();
            if sum.length() < 1e-6 {
                continue;
            }
            let sweep = sum.normalize() * (2.0 * self.radius);
            let grow = DVec3::splat(self.radius + self.growth);
            for &c in group {
                match self.elements[c] {
                    Element::Corner { center } => {
                        self.sweeps[c] = sweep;
                        self.boxes[c] = swept_box(center, sweep, grow);
                    }
                    Element::Line { from, to } => {
                        self.sweeps[c] = sweep;
                        let (lo, hi) = (from.min(to), from.max(to));
                        self.boxes[c] = (lo.min(lo + sweep) - grow, hi.max(hi + sweep) + grow);
                    }
                    _ => {}
                }
            }
        }
    }

    /// A line's segment (`None` for other nodes).
    pub fn line_segment(&self, node: usize) -> Option<(DVec3, DVec3)> {
        match self.elements[node] {
            Element::Line { from, to } => Some((from, to)),
            _ => None,
        }
    }

    /// A corner's ball or a line's cylinder, not swept, with its radius grown by
    /// `delta` (`None` for planar parts): what a filled rigid piece's hull spans
    /// ([`super::fill`]).
    pub fn span_primitive(&self, node: usize, delta: f64) -> Option<Shape> {
        let radius = self.radius + delta;
        match self.elements[node] {
            Element::Corner { center } => Some(Shape::Ball {
                center,
                radius,
                frame: self.frames[node],
                sweep: DVec3::ZERO,
            }),
            Element::Line { from, to } => Some(Shape::Cylinder {
                from,
                to,
                radius,
                frame: self.frames[node],
                sweep: DVec3::ZERO,
            }),
            Element::Part { .. } => None,
        }
    }

    /// Does the plane `normal · x = offset` (outward `normal`) hold a planar region
    /// of the model, facing the same way, whose box meets `bounds`: is a face there
    /// part of the model's surface rather than a cut through it.
    pub fn on_surface(&self, normal: DVec3, offset: f64, bounds: (DVec3, DVec3)) -> bool {
        let tolerance = 1e-3 * self.radius;
        self.planes
            .iter()
            .zip(&self.region_boxes)
            .any(|(&(n, d), &(lo, hi))| {
                n.dot(normal) > 1.0 - 1e-9
                    && (d - offset).abs() <= tolerance
                    && lo.cmple(bounds.1 + tolerance).all()
                    && (bounds.0 - tolerance).cmple(hi).all()
            })
    }

    /// Does a cut along the plane `normal · x = offset`, within `bounds`, meet a
    /// planar region of the model at less than the angle whose cosine is
    /// `min_cos`, where both reach (the two planes' line of intersection runs
    /// through the common part of their boxes): such a cut leaves a wedge of the
    /// region's material along that line, thinner than anything prints. A region in
    /// the plane itself continues the cut, and a parallel one leaves a slab of
    /// their distance: neither is a wedge.
    pub fn grazes_surface(
        &self,
        normal: DVec3,
        offset: f64,
        bounds: (DVec3, DVec3),
        min_cos: f64,
    ) -> bool {
        let tolerance = 1e-3 * self.radius;
        let grow = DVec3::splat(tolerance);
        self.planes
            .iter()
            .zip(&self.region_boxes)
            .any(|(&(n, d), &(lo, hi))| {
                let cos = n.dot(normal);
                let direction = normal.cross(n);
                if cos.abs() <= min_cos || direction.length_squared() < 1e-12 {
                    return false;
                }
                let common = (bounds.0.max(lo) - grow, bounds.1.min(hi) + grow);
                if !common.0.cmple(common.1).all() {
                    return false;
                }
                // A point of both planes, then the line through the box (slabs).
                let point = (offset * n.cross(direction) + d * direction.cross(normal))
                    / direction.length_squared();
                line_meets_box(point, direction, common)
            })
    }

    /// A corner's centre (`None` for other nodes).
    pub fn corner_center(&self, node: usize) -> Option<DVec3> {
        match self.elements[node] {
            Element::Corner { center } => Some(center),
            _ => None,
        }
    }

    pub fn bounds(&self, node: usize) -> (DVec3, DVec3) {
        self.boxes[node]
    }

    pub fn boxes_overlap(&self, a: usize, b: usize) -> bool {
        let (a, b) = (self.boxes[a], self.boxes[b]);
        a.0.cmple(b.1).all() && b.0.cmple(a.1).all()
    }

    /// The region of `node` with growth `delta`, before intersecting with the model.
    /// `near` lists the nodes whose boxes overlap this one's (the only ones whose
    /// rules can matter).
    pub fn region(&self, node: usize, near: &[usize], delta: f64) -> Shape {
        let recipe = self.recipe(node, near, delta);
        let minus = recipe
            .minus
            .iter()
            .map(|(key, plane)| {
                let prim = self.key_shape(*key);
                match plane {
                    Some(h) => Shape::intersection(vec![prim, h.clone()]),
                    None => prim,
                }
            })
            .collect();
        Shape::difference(self.key_shape(recipe.own), minus)
    }

    /// The same region evaluated with Manifold, every primitive built once across
    /// calls (`cache`). Equal to `region(..).evaluate(..)`: the same operations.
    pub fn region_solid(
        &self,
        node: usize,
        near: &[usize],
        delta: f64,
        cache: &mut PrimitiveCache,
        res: Resolution,
    ) -> Solid {
        let recipe = self.recipe(node, near, delta);
        let own = cache.get(self, recipe.own, res);
        let minus: Vec<Solid> = recipe
            .minus
            .iter()
            .map(|(key, plane)| {
                let prim = cache.get(self, *key, res);
                match plane {
                    Some(Shape::HalfSpace { normal, offset }) => {
                        prim.trim_by_plane(*normal, *offset)
                    }
                    _ => prim,
                }
            })
            .collect();
        if minus.is_empty() {
            own
        } else {
            own.difference(&Solid::union_all(minus))
        }
    }

    /// The same region within the box `clip` only: the own primitive clipped to the
    /// box, minus those of the others' primitives that reach into it. Equal to
    /// `region_solid(..) ∩ box`, but a planar part's whole region can span the model
    /// and lose hundreds of balls and cylinders, of which a box around one piece
    /// meets a few.
    pub fn region_solid_within(
        &self,
        node: usize,
        near: &[usize],
        delta: f64,
        cache: &mut PrimitiveCache,
        res: Resolution,
        clip: (DVec3, DVec3),
    ) -> Solid {
        let recipe = self.recipe(node, near, delta);
        let clip_solid = Solid::box_between(clip.0, clip.1);
        let own = cache.get(self, recipe.own, res).intersection(&clip_solid);
        // What is left of the own primitive lies in its box too.
        let own_box = self.key_box(recipe.own);
        let clip = (clip.0.max(own_box.0), clip.1.min(own_box.1));
        if clip.0.cmpgt(clip.1).any() {
            return Solid::empty();
        }
        let minus = recipe
            .minus
            .iter()
            .filter(|(key, _)| {
                let (lo, hi) = self.key_box(*key);
                lo.cmple(clip.1).all() && clip.0.cmple(hi).all()
            })
            .filter_map(|(key, plane)| {
                let prim = cache.get(self, *key, res);
                match plane {
                    Some(Shape::HalfSpace { normal, offset }) => {
                        // Within the box only: a plane that misses it either keeps
                        // all of the primitive there or none of it (no boolean).
                        let (low, high) = plane_range(*normal, clip);
                        if low >= *offset {
                            Some(prim)
                        } else if high < *offset {
                            None
                        } else {
                            Some(prim.trim_by_plane(*normal, *offset))
                        }
                    }
                    _ => Some(prim),
                }
            });
        own.subtract_each(minus)
    }

    /// A box holding a primitive (grown by the largest growth, so by any delta).
    fn key_box(&self, key: PrimitiveKey) -> (DVec3, DVec3) {
        match key.element {
            KeyElement::Node(n) => self.boxes[n],
            KeyElement::Region(g) => {
                let (lo, hi) = self.region_boxes[g as usize];
                let grow = DVec3::splat(self.growth);
                (lo - grow, hi + grow)
            }
        }
    }

    fn key_shape(&self, key: PrimitiveKey) -> Shape {
        match key.element {
            KeyElement::Node(n) => self.grown_primitive(n, key.delta()),
            KeyElement::Region(g) => self.prism(g, key.delta()),
        }
    }

    fn recipe(&self, node: usize, near: &[usize], delta: f64) -> Recipe {
        let r = self.radius;
        let key = |element: KeyElement, d: f64| PrimitiveKey {
            element,
            delta_bits: d.to_bits(),
        };
        let own = match &self.elements[node] {
            Element::Part { region } => key(KeyElement::Region(*region), delta),
            _ => key(KeyElement::Node(node), delta),
        };
        // What higher-rank elements own (all of their primitives) and what
        // same-rank elements win (their primitive on their side of the bisector),
        // both shrunk by delta so that the grown region reaches past them.
        let mut minus = Vec::new();
        let mut seen_regions = Vec::new();
        if let Element::Part { region } = &self.elements[node] {
            seen_regions.push(*region);
        }
        for &other in near {
            if other == node {
                continue;
            }
            let this = &self.elements[node];
            let that = &self.elements[other];
            let theirs = key(KeyElement::Node(other), -delta);
            match (this, that) {
                (Element::Corner { center: a }, Element::Corner { center: b }) => {
                    let (p, q) =
                        closest_points((*a, *a + self.sweeps[node]), (*b, *b + self.sweeps[other]));
                    if p.distance(q) < 2.0 * r && a.distance(*b) > 0.0 {
                        minus.push((theirs, Some(bisector(*b, *a, -delta))));
                    }
                }
                (Element::Line { from, to }, Element::Corner { center })
                    if {
                        let (p, q) =
                            closest_points((*from, *to), (*center, *center + self.sweeps[other]));
                        p.distance_squared(q) < (2.0 * r).powi(2)
                    } =>
                {
                    minus.push((theirs, None));
                }
                (Element::Line { from, to }, Element::Line { from: f2, to: t2 }) => {
                    if let Some(plane) = line_bisector((*f2, *t2), (*from, *to), r, -delta) {
                        minus.push((theirs, Some(plane)));
                    }
                }
                (Element::Part { .. }, Element::Corner { .. } | Element::Line { .. }) => {
                    minus.push((theirs, None));
                }
                (Element::Part { region: f }, Element::Part { region: g }) => {
                    if seen_regions.contains(g) {
                        continue;
                    }
                    seen_regions.push(*g);
                    let prism = key(KeyElement::Region(*g), -delta);
                    let (a, b) = (self.planes[*f as usize], self.planes[*g as usize]);
                    match face_bisector(b, a, -delta) {
                        Some(plane) => minus.push((prism, Some(plane))),
                        // Parallel planes facing the same way: the shallower face
                        // (the one nearer any point below both) wins outright.
                        None if b.1 < a.1 => minus.push((prism, None)),
                        None => {}
                    }
                }
                // Lower ranks never take from higher ones.
                _ => {}
            }
        }
        Recipe { own, minus }
    }

    /// The node's primitive with its radius (or depth) grown by `delta`.
    fn grown_primitive(&self, node: usize, delta: f64) -> Shape {
        let r = self.radius + delta;
        match &self.elements[node] {
            Element::Corner { center } => Shape::Ball {
                center: *center,
                radius: r,
                frame: self.frames[node],
                sweep: self.sweeps[node],
            },
            Element::Line { from, to } => Shape::Cylinder {
                from: *from,
                to: *to,
                radius: r,
                frame: self.frames[node],
                sweep: self.sweeps[node],
            },
            Element::Part { region } => self.prism(*region, delta),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
enum KeyElement {
    /// A corner's ball or a line's cylinder.
    Node(usize),
    /// A planar region's prism (shared by all its parts).
    Region(u32),
}

/// A primitive: which element, grown by how much.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct PrimitiveKey {
    element: KeyElement,
    delta_bits: u64,
}

impl PrimitiveKey {
    fn delta(self) -> f64 {
        f64::from_bits(self.delta_bits)
    }
}

/// A region as its own primitive minus others' (each optionally on one side of a
/// plane).
struct Recipe {
    own: PrimitiveKey,
    minus: Vec<(PrimitiveKey, Option<Shape>)>,
}

/// Evaluated primitives, so that each ball, cylinder and prism is built once.
#[derive(Default)]
pub struct PrimitiveCache {
    solids: std::collections::HashMap<PrimitiveKey, Solid>,
    world: Option<(DVec3, DVec3)>,
}

impl PrimitiveCache {
    fn get(&mut self, elements: &Elements, key: PrimitiveKey, res: Resolution) -> Solid {
        if let Some(s) = self.solids.get(&key) {
            return s.clone();
        }
        let world = *self
            .world
            .get_or_insert((DVec3::splat(-1e6), DVec3::splat(1e6)));
        // Primitives never refer to the model, so any solid stands in for it.
        let solid = elements
            .key_shape(key)
            .evaluate(&Solid::empty(), &world, res);
        self.solids.insert(key, solid.clone());
        solid
    }
}

/// A cylinder's frame from the geometry around its line: the third axis along the
/// line, the first half-way between the normals of the two regions the line
/// separates (at `at`). A regular polygon with a vertex there is symmetric under the
/// flips that map such a stretch onto a congruent one, so congruent stretches get
/// congruent cylinders whatever their poses.
fn line_frame(features: &Features, mesh: &Mesh, line: u32, at: DVec3) -> Option<DMat3> {
    let l = features.lines.get(line as usize)?;
    let edge = l.edges.iter().min_by(|a, b| {
        let mid = |e: &crate::features::LineEdge| {
            (mesh.positions[e.vertices[0] as usize] + mesh.positions[e.vertices[1] as usize]) * 0.5
        };
        mid(a).distance(at).total_cmp(&mid(b).distance(at))
    })?;
    let z = l.direction;
    let n1 = features.regions.get(edge.regions[0] as usize)?.normal;
    let n2 = features.regions.get(edge.regions[1] as usize)?.normal;
    let x = n1 + n2;
    let x = x - z * z.dot(x);
    if x.length() < 1e-6 {
        return Some(rotation_onto(z));
    }
    let x = x.normalize();
    Some(DMat3::from_cols(x, z.cross(x), z))
}

/// How far each corner's ball is swept: by twice its radius, along the mean of the
/// outward normals of the planar regions that meet at the corner.
///
/// A plain ball around a concave corner (a rail meeting a post, the inside of a
/// window) sits in a dent that wraps more than half of it, so no straight motion
/// takes it out (DESIGN.md "Checks", assembly). Swept outwards it takes the material
/// in front of it too, and leaves along the sweep: at a 90° concave edge the walls
/// leave a cylinder of radius ρ around the sweep axis within √2 ρ, at the inside
/// corner of a box within √3 ρ, both short of 2ρ. Around a convex corner the sweep
/// runs into empty space and the piece stays the ball's. The direction comes from
/// the corner's own regions, so r-symmetric corners get congruent sweeps.
///
/// Also each corner's own frame: third axis the sweep direction (or its first
/// region's normal), first axis along the incident line that leaves the corner
/// steepest against it (ties by the line's dihedral angle, then its index). Only
/// the corner's geometry enters, so the frame turns with the model; where a tie
/// remains the corner is usually symmetric, and either choice cuts the same piece.
#[allow(clippy::type_complexity)]
fn corner_sweeps(
    graph: &TileGraph,
    features: &Features,
    mesh: &Mesh,
    radius: f64,
) -> (Vec<DVec3>, Vec<Option<DMat3>>) {
    let corner_of = |node: &crate::tiles::TileNode| match node.source {
        Some(TileSource::Corner { corner, .. }) => features.corners.get(corner as usize),
        _ => None,
    };
    // Regions meeting at each corner vertex, each once.
    let mut regions_at: std::collections::BTreeMap<u32, Vec<u32>> = graph
        .nodes
        .iter()
        .filter_map(corner_of)
        .map(|c| (c.vertex, Vec::new()))
        .collect();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for v in tri {
            if let Some(list) = regions_at.get_mut(v) {
                let region = features.region_of_triangle[t];
                if !list.contains(&region) {
                    list.push(region);
                }
            }
        }
    }
    graph
        .nodes
        .iter()
        .map(|node| {
            let Some(corner) = corner_of(node) else {
                return (DVec3::ZERO, None);
            };
            let regions = &regions_at[&corner.vertex];
            let sum: DVec3 = regions
                .iter()
                .map(|&g| features.regions[g as usize].normal)
                .sum();
            // Normals that nearly cancel give no clear way out: a plain ball.
            let sweep = if sum.length() < 0.5 {
                DVec3::ZERO
            } else {
                sum.normalize() * (2.0 * radius)
            };
            let z = if sweep != DVec3::ZERO {
                sweep.normalize()
            } else {
                match regions.first() {
                    Some(&g) => features.regions[g as usize].normal,
                    None => return (sweep, None),
                }
            };
            let mut best: Option<((i64, i64, u32, bool), DVec3)> = None;
            for &l in &corner.lines {
                let Some(line) = features.lines.get(l as usize) else {
                    continue;
                };
                let dihedral = line.edges.first().map_or(0.0, |e| {
                    let n = |g: u32| {
                        features
                            .regions
                            .get(g as usize)
                            .map_or(DVec3::ZERO, |r| r.normal)
                    };
                    n(e.regions[0]).dot(n(e.regions[1]))
                });
                let tol = 1e-6 * (1.0 + line.length);
                let leaves = [
                    // Towards the end and towards the start, where the line goes on.
                    (
                        line.end.distance(corner.position) > tol,
                        line.direction,
                        false,
                    ),
                    (
                        line.start.distance(corner.position) > tol,
                        -line.direction,
                        true,
                    ),
                ];
                for (goes, d, back) in leaves {
                    let across = d - z * z.dot(d);
                    if !goes || across.length() < 1e-6 {
                        continue;
                    }
                    let key = (
                        (d.dot(z) * 1e6).round() as i64,
                        (dihedral * 1e6).round() as i64,
                        l,
                        back,
                    );
                    if best.as_ref().is_none_or(|(k, _)| key < *k) {
                        best = Some((key, across.normalize()));
                    }
                }
            }
            let x = match best {
                Some((_, x)) => x,
                None => rotation_onto(z).x_axis,
            };
            (sweep, Some(DMat3::from_cols(x, z.cross(x), z)))
        })
        .unzip()
}

/// The box around a ball of `center` swept by `sweep`, grown by `grow` on each side.
/// Does the line `point + t · direction` pass through the box (slab test).
fn line_meets_box(point: DVec3, direction: DVec3, (lo, hi): (DVec3, DVec3)) -> bool {
    let (mut enter, mut leave) = (f64::NEG_INFINITY, f64::INFINITY);
    for k in 0..3 {
        let (p, u) = (point[k], direction[k]);
        if u.abs() < 1e-15 {
            if p < lo[k] || p > hi[k] {
                return false;
            }
            continue;
        }
        let (a, b) = ((lo[k] - p) / u, (hi[k] - p) / u);
        enter = enter.max(a.min(b));
        leave = leave.min(a.max(b));
    }
    enter <= leave
}

fn swept_box(center: DVec3, sweep: DVec3, grow: DVec3) -> (DVec3, DVec3) {
    (
        center.min(center + sweep) - grow,
        center.max(center + sweep) + grow,
    )
}

/// Points nearer `a` than `b`, grown by `delta`.
/// The least and greatest `normal · p` over the box's corners.
fn plane_range(normal: DVec3, (lo, hi): (DVec3, DVec3)) -> (f64, f64) {
    let low = normal.dot(DVec3::select(normal.cmpge(DVec3::ZERO), lo, hi));
    let high = normal.dot(DVec3::select(normal.cmpge(DVec3::ZERO), hi, lo));
    (low, high)
}

fn bisector(a: DVec3, b: DVec3, delta: f64) -> Shape {
    let normal = (a - b).normalize();
    Shape::HalfSpace {
        normal,
        offset: normal.dot((a + b) * 0.5) - delta,
    }
}

/// Closest points of segments (a0, a1) and (b0, b1) (Ericson 5.1.9).
pub(crate) fn closest_points(a: (DVec3, DVec3), b: (DVec3, DVec3)) -> (DVec3, DVec3) {
    let (d1, d2) = (a.1 - a.0, b.1 - b.0);
    let r = a.0 - b.0;
    let (aa, ee, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    let (s, t);
    if aa <= 1e-18 && ee <= 1e-18 {
        return (a.0, b.0);
    }
    if aa <= 1e-18 {
        s = 0.0;
        t = (f / ee).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(r);
        if ee <= 1e-18 {
            t = 0.0;
            s = (-c / aa).clamp(0.0, 1.0);
        } else {
            let bb = d1.dot(d2);
            let denom = aa * ee - bb * bb;
            let mut s0 = if denom > 1e-12 * aa * ee {
                ((bb * f - c * ee) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let mut t0 = (bb * s0 + f) / ee;
            if t0 < 0.0 {
                t0 = 0.0;
                s0 = (-c / aa).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t0 = 1.0;
                s0 = ((bb - c) / aa).clamp(0.0, 1.0);
            }
            s = s0;
            t = t0;
        }
    }
    (a.0 + d1 * s, b.0 + d2 * t)
}

/// The plane between two line segments whose cylinders of radius `r` (grown by
/// `delta`) overlap, as the half-space on `a`'s side; `None` when they do not.
fn line_bisector(a: (DVec3, DVec3), b: (DVec3, DVec3), r: f64, delta: f64) -> Option<Shape> {
    let (p, q) = closest_points(a, b);
    let gap = p.distance(q);
    if gap >= 2.0 * (r + delta.abs()) {
        return None;
    }
    let (da, db) = ((a.1 - a.0).normalize(), (b.1 - b.0).normalize());
    let tiny = 1e-9 * (1.0 + a.0.length() + b.0.length());
    let normal = if gap > tiny {
        let mut n = p - q;
        if da.cross(db).length() < 1e-6 {
            // Parallel: the plane half-way between the axes, unless they are
            // collinear (then half-way along the line).
            let across = n - da * n.dot(da);
            if across.length() > tiny {
                n = across;
            }
        }
        n.normalize()
    } else {
        // Crossing at p: the plane bisecting the angle between the two halves that
        // carry each segment's middle.
        let ua = ((a.0 + a.1) * 0.5 - p).normalize_or_zero();
        let ub = ((b.0 + b.1) * 0.5 - p).normalize_or_zero();
        let n = ua - ub;
        if n.length() < 1e-9 {
            return None;
        }
        n.normalize()
    };
    let middle = (p + q) * 0.5;
    Some(Shape::HalfSpace {
        normal,
        offset: normal.dot(middle) - delta,
    })
}

/// Among points below both planes, those nearer plane `a` than plane `b`, grown by
/// `delta`. Signed heights s_i = n_i·x − d_i
/// are negative inside; nearer plane 1 means s1 ≥ s2, i.e. (n1 − n2)·x ≥ d1 − d2.
/// Parallel planes facing the same way have no such plane (`None`).
fn face_bisector(a: (DVec3, f64), b: (DVec3, f64), delta: f64) -> Option<Shape> {
    let m = a.0 - b.0;
    let len = m.length();
    if len < 1e-6 {
        return None;
    }
    Some(Shape::HalfSpace {
        normal: m / len,
        offset: (a.1 - b.1) / len - delta,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn side(shape: &Shape, p: DVec3) -> bool {
        match shape {
            Shape::HalfSpace { normal, offset } => normal.dot(p) >= *offset,
            _ => panic!("not a half-space"),
        }
    }

    #[test]
    fn corner_bisector_is_the_mid_plane() {
        let (a, b) = (DVec3::ZERO, DVec3::new(4.0, 0.0, 0.0));
        let h = bisector(a, b, 0.0);
        assert!(side(&h, DVec3::new(1.99, 5.0, 1.0)));
        assert!(!side(&h, DVec3::new(2.01, -3.0, 0.0)));
        // Grown by 0.5 it reaches 0.5 past the middle.
        assert!(side(&bisector(a, b, 0.5), DVec3::new(2.45, 0.0, 0.0)));
    }

    #[test]
    fn crossing_lines_split_at_the_angle_bisector() {
        // Two lines leaving the origin along +x and +y.
        let a = (DVec3::ZERO, DVec3::new(10.0, 0.0, 0.0));
        let b = (DVec3::ZERO, DVec3::new(0.0, 10.0, 0.0));
        let h = line_bisector(a, b, 2.0, 0.0).unwrap();
        assert!(side(&h, DVec3::new(3.0, 2.9, 0.0)));
        assert!(!side(&h, DVec3::new(2.9, 3.0, 0.0)));
        let g = line_bisector(b, a, 2.0, 0.0).unwrap();
        assert!(side(&g, DVec3::new(2.9, 3.0, 0.0)));
    }

    #[test]
    fn parallel_lines_split_half_way_between_the_axes() {
        // Offset along their length too: the plane must still be the mid-plane.
        let a = (DVec3::ZERO, DVec3::new(10.0, 0.0, 0.0));
        let b = (DVec3::new(14.0, 3.0, 0.0), DVec3::new(20.0, 3.0, 0.0));
        assert!(line_bisector(a, b, 2.0, 0.0).is_none(), "too far apart");
        let b = (DVec3::new(8.0, 3.0, 0.0), DVec3::new(20.0, 3.0, 0.0));
        let h = line_bisector(a, b, 2.0, 0.0).unwrap();
        assert!(side(&h, DVec3::new(100.0, 1.49, 7.0)));
        assert!(!side(&h, DVec3::new(-100.0, 1.51, 7.0)));
        // Collinear stretches split half-way along the line.
        let c = (DVec3::new(12.0, 0.0, 0.0), DVec3::new(20.0, 0.0, 0.0));
        let h = line_bisector(a, c, 2.0, 0.0).unwrap();
        assert!(side(&h, DVec3::new(10.99, 1.0, 1.0)));
        assert!(!side(&h, DVec3::new(11.01, 1.0, 1.0)));
    }

    #[test]
    fn face_bisector_of_a_convex_edge_and_of_a_thin_wall() {
        // Top face z = 10 (normal +z) and side face x = 10 (normal +x) of a box.
        let top = (DVec3::Z, 10.0);
        let side_face = (DVec3::X, 10.0);
        let h = face_bisector(top, side_face, 0.0).unwrap();
        // Just below the top, far from the side: the top's.
        assert!(side(&h, DVec3::new(5.0, 0.0, 9.5)));
        assert!(!side(&h, DVec3::new(9.5, 0.0, 5.0)));
        // Opposite faces of a wall 0 ≤ y ≤ 4: the mid-plane.
        let front = (-DVec3::Y, 0.0);
        let back = (DVec3::Y, 4.0);
        let h = face_bisector(front, back, 0.0).unwrap();
        assert!(side(&h, DVec3::new(0.0, 1.99, 0.0)));
        assert!(!side(&h, DVec3::new(0.0, 2.01, 0.0)));
        assert!(face_bisector(top, (DVec3::Z, 3.0), 0.0).is_none());
    }
}
