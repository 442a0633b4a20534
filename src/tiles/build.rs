//! Building the tile graph of a model from its features and symmetry.

use std::collections::BTreeSet;
use std::time::Instant;

use glam::DVec3;
use rustc_hash::FxHashMap;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::connections::{
    ClassBuilder, Placement, PlacementTolerance, line_variants, pose_variants,
};
use super::graph::{
    ConnectionClass, GraphModel, TileEdge, TileGraph, TileKind, TileNode, TileSource, TileType,
};
use super::grid::PointGrid;
use super::profiles::{self, Profiles};
use super::rigid_area;
use super::sampling::{self, Owner, SurfaceTiles};
use super::stretches::{self, Stretch};
use crate::config::Tolerances;
use crate::features::Features;
use crate::mesh::{BoundingBox, Mesh};
use crate::progress::{self, Progress};
use crate::symmetry::verify::MatchTolerances;
use crate::symmetry::{ContextGeometry, RigidMotion, Symmetry};

/// How to cut the surface into tiles.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TileConfig {
    /// The neighbourhood radius r, mm (the same r the symmetry stage used).
    pub radius: f64,
    /// Spacing of the area samples as a fraction of r.
    pub spacing_rel: f64,
}

impl TileConfig {
    pub fn with_radius(radius: f64) -> TileConfig {
        TileConfig {
            radius,
            spacing_rel: 1.0 / 8.0,
        }
    }
}

#[derive(Debug, Error)]
pub enum TileError {
    #[error(
        "the symmetry was computed with r = {symmetry} mm but tiles were asked for r = {tiles} mm"
    )]
    RadiusMismatch { symmetry: f64, tiles: f64 },
    #[error("the symmetry covers {symmetry} corners but the features have {features}")]
    CornerMismatch { symmetry: usize, features: usize },
}

/// Work done per step, for reports.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TileStats {
    pub samples: usize,
    pub stretches: usize,
    pub seconds: f64,
}

/// The tile graph with what else the stage learned: which tile owns which part of the
/// surface (for pictures) and how much work it was.
pub struct Tiling {
    pub graph: TileGraph,
    pub stats: TileStats,
    map: sampling::TileMap,
    corners: u32,
    stretches: u32,
}

impl Tiling {
    /// The node owning surface point `p` on planar region `region`.
    pub fn node_at(&self, p: DVec3, region: u32) -> Option<u32> {
        Some(match self.map.owner_at(p, region)? {
            Owner::Corner(c) => c,
            Owner::Stretch(s) => self.corners + s,
            Owner::Part(q) => self.corners + self.stretches + q,
        })
    }
}

/// Cut the surface into r-microtiles and record their graph.
pub fn build_tile_graph(
    mesh: &Mesh,
    features: &Features,
    symmetry: &Symmetry,
    tolerances: &Tolerances,
    config: &TileConfig,
) -> Result<Tiling, TileError> {
    build_tile_graph_with_progress(
        mesh,
        features,
        symmetry,
        tolerances,
        config,
        &mut progress::ignore,
    )
}

/// [`build_tile_graph`], reporting its three longest steps in turn:
/// `"tiles: stretch profiles"` (1-slippable tiles typed), `"tiles: corner areas"`
/// (rigid tiles' exact areas) and `"tiles: tile pairs"` (edges put into connection
/// classes).
pub fn build_tile_graph_with_progress(
    mesh: &Mesh,
    features: &Features,
    symmetry: &Symmetry,
    tolerances: &Tolerances,
    config: &TileConfig,
    progress: Progress,
) -> Result<Tiling, TileError> {
    let started = Instant::now();
    if (symmetry.radius - config.radius).abs() > 1e-9 * config.radius.abs().max(1.0) {
        return Err(TileError::RadiusMismatch {
            symmetry: symmetry.radius,
            tiles: config.radius,
        });
    }
    if symmetry.class_of_corner.len() != features.corners.len() {
        return Err(TileError::CornerMismatch {
            symmetry: symmetry.class_of_corner.len(),
            features: features.corners.len(),
        });
    }
    let radius = config.radius;
    let spacing = radius * config.spacing_rel;
    let corner_positions: Vec<DVec3> = features.corners.iter().map(|c| c.position).collect();
    let corners = PointGrid::new(corner_positions.clone(), radius);
    let stretches = stretches::find_stretches(mesh, features, &corners, radius, tolerances.epsilon);
    let geometry = ContextGeometry::new(mesh, features);
    let tol = MatchTolerances {
        epsilon: tolerances.epsilon,
        normal_cos: tolerances.normal_cos,
    };
    let profiles = profiles::classify(&geometry, &stretches, radius, spacing, &tol, progress);
    let rigid = rigid_area::rigid_areas(mesh, features, &geometry.bvh, &corners, radius, progress);
    let surface =
        sampling::sample_tiles(mesh, features, &corners, &stretches, rigid, radius, spacing);

    let layout = Layout::new(symmetry, &profiles, &surface);
    let types = tile_types(symmetry, &profiles, &surface, &layout);
    let nodes = tile_nodes(features, symmetry, &stretches, &profiles, &surface, &layout);

    // Edges where r-neighbourhoods overlap: corners and stretches within 2r of each
    // other (which includes a stretch and the corners that end it), and corners and
    // stretches within 2r of a 2-slippable part.
    let mut pairs: BTreeSet<(u32, u32)> = BTreeSet::new();
    let mut add = |a: u32, b: u32| {
        if a != b {
            pairs.insert((a.min(b), a.max(b)));
        }
    };
    for (c, p) in corner_positions.iter().enumerate() {
        corners.for_each_within(*p, 2.0 * radius, |d, _| add(c as u32, d));
    }
    for (s, stretch) in stretches.iter().enumerate() {
        let node = layout.stretch_node(s as u32);
        for c in [stretch.start_corner, stretch.end_corner]
            .into_iter()
            .flatten()
        {
            add(node, c);
        }
        corners.for_each_near_segment(stretch.start, stretch.end, 2.0 * radius, |c, _| {
            add(node, c)
        });
    }
    for (s, t) in stretches_within(&stretches, 2.0 * radius) {
        add(layout.stretch_node(s), layout.stretch_node(t));
    }
    for &(a, b) in &surface.touching {
        add(layout.node_of(a), layout.node_of(b));
    }

    let placement_tol = PlacementTolerance {
        rotation: 2e-3,
        translation: 4.0 * tolerances.epsilon,
    };
    let mut builder = ClassBuilder::default();
    let mut edges = Vec::with_capacity(pairs.len());
    const PAIRS: &str = "tiles: tile pairs";
    let of = pairs.len();
    for (done, (a, b)) in pairs.into_iter().enumerate() {
        progress(PAIRS, done, of);
        let (a, b) = if nodes[a as usize].tile_type <= nodes[b as usize].tile_type {
            (a, b)
        } else {
            (b, a)
        };
        let variants = placement_variants(
            a, b, &nodes, &types, symmetry, &profiles, &stretches, features, &layout,
        );
        let class = builder.classify(
            nodes[a as usize].tile_type,
            nodes[b as usize].tile_type,
            &variants,
            &placement_tol,
        );
        edges.push(TileEdge { a, b, class });
    }
    progress(PAIRS, of, of);
    let connection_classes = builder
        .classes
        .into_iter()
        .map(|(type_a, type_b, placement, count)| ConnectionClass {
            type_a,
            type_b,
            relative_pose: match placement {
                Placement::Pose(m) => Some(m),
                _ => None,
            },
            attachment: match placement {
                Placement::Line { direction, .. } => Some(direction),
                _ => None,
            },
            offset: match placement {
                Placement::Line { offset, .. } => Some(offset),
                _ => None,
            },
            edges: count,
        })
        .collect();

    let graph = TileGraph {
        model: Some(GraphModel {
            file: None,
            diagonal: tolerances.diagonal,
            epsilon: tolerances.epsilon,
            radius,
            area: features.regions.iter().map(|r| r.area).sum(),
        }),
        types,
        nodes,
        edges,
        connection_classes,
    };
    let stats = TileStats {
        samples: surface.sample_count,
        stretches: stretches.len(),
        seconds: started.elapsed().as_secs_f64(),
    };
    Ok(Tiling {
        graph,
        stats,
        corners: layout.corners,
        stretches: layout.stretches,
        map: surface.map,
    })
}

/// The perpendicular from `point` to the line through `origin` along unit `direction`.
fn line_offset(point: DVec3, origin: DVec3, direction: DVec3) -> DVec3 {
    let v = origin - point;
    v - direction * v.dot(direction)
}

/// The common perpendicular from line a to line b (for parallel lines, the
/// perpendicular from a's origin to b).
fn lines_offset(a: DVec3, da: DVec3, b: DVec3, db: DVec3) -> DVec3 {
    let n = da.cross(db);
    if n.length_squared() < 1e-12 {
        return line_offset(a, b, db);
    }
    let n = n.normalize();
    n * n.dot(b - a)
}

/// Points every at most `step` along the segment a–b, both ends included.
fn points_along(a: DVec3, b: DVec3, step: f64) -> impl Iterator<Item = DVec3> {
    let steps = (a.distance(b) / step).ceil().clamp(1.0, 1e9) as usize;
    (0..=steps).map(move |k| a + (b - a) * (k as f64 / steps as f64))
}

/// Every pair (s, t), s < t, of stretches within `reach` of each other (closest
/// points), found through a grid instead of trying all pairs.
///
/// Cells are 2·reach wide; every stretch is filed in the cells around points at most
/// reach/2 apart along it (padded by one cell) and looks itself up in the cells of
/// its own such points. Two stretches within reach have such points within
/// reach + reach/2 < one cell of each other, so their cells are neighbours and every
/// close pair is a candidate; candidates are then tested exactly.
fn stretches_within(stretches: &[Stretch], reach: f64) -> Vec<(u32, u32)> {
    let cell = (2.0 * reach).max(f64::MIN_POSITIVE);
    let step = 0.5 * reach.max(f64::MIN_POSITIVE);
    let key = |p: DVec3| {
        let q = (p / cell).floor();
        [q.x as i64, q.y as i64, q.z as i64]
    };
    let cells_of = |st: &Stretch| {
        let mut cells: Vec<[i64; 3]> = points_along(st.start, st.end, step).map(key).collect();
        cells.sort_unstable();
        cells.dedup();
        cells
    };
    let mut grid: FxHashMap<[i64; 3], Vec<u32>> = FxHashMap::default();
    for (s, st) in stretches.iter().enumerate() {
        let mut padded: Vec<[i64; 3]> = Vec::new();
        for c in cells_of(st) {
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        padded.push([c[0] + dx, c[1] + dy, c[2] + dz]);
                    }
                }
            }
        }
        padded.sort_unstable();
        padded.dedup();
        for c in padded {
            grid.entry(c).or_default().push(s as u32);
        }
    }
    let mut pairs = Vec::new();
    let mut candidates: Vec<u32> = Vec::new();
    for (t, st) in stretches.iter().enumerate() {
        candidates.clear();
        for c in cells_of(st) {
            if let Some(list) = grid.get(&c) {
                candidates.extend(list.iter().filter(|&&s| (s as usize) < t));
            }
        }
        candidates.sort_unstable();
        candidates.dedup();
        for &s in &candidates {
            if segment_distance(&stretches[s as usize], st) <= reach {
                pairs.push((s, t as u32));
            }
        }
    }
    pairs
}

/// Distance between two stretches' segments (closest points).
fn segment_distance(a: &Stretch, b: &Stretch) -> f64 {
    let (d1, d2) = (a.end - a.start, b.end - b.start);
    let r = a.start - b.start;
    let (aa, ee, ff) = (d1.length_squared(), d2.length_squared(), d2.dot(r));
    let (mut s, mut t);
    if aa <= 1e-300 && ee <= 1e-300 {
        return a.start.distance(b.start);
    }
    if aa <= 1e-300 {
        s = 0.0;
        t = (ff / ee).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(r);
        if ee <= 1e-300 {
            t = 0.0;
            s = (-c / aa).clamp(0.0, 1.0);
        } else {
            let bb = d1.dot(d2);
            let denom = aa * ee - bb * bb;
            s = if denom > 1e-300 {
                ((bb * ff - c * ee) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            t = (bb * s + ff) / ee;
            if t < 0.0 {
                t = 0.0;
                s = (-c / aa).clamp(0.0, 1.0);
            } else if t > 1.0 {
                t = 1.0;
                s = ((bb - c) / aa).clamp(0.0, 1.0);
            }
        }
    }
    (a.start + d1 * s).distance(b.start + d2 * t)
}

/// Node and type numbering: rigid tiles (one per corner) first, then stretches, then
/// planar parts; rigid types (one per corner class), then profiles, then the plane.
struct Layout {
    corners: u32,
    stretches: u32,
    rigid_types: u32,
    profile_types: u32,
    has_plane: bool,
}

impl Layout {
    fn new(symmetry: &Symmetry, profiles: &Profiles, surface: &SurfaceTiles) -> Layout {
        Layout {
            corners: symmetry.class_of_corner.len() as u32,
            stretches: profiles.type_of_stretch.len() as u32,
            rigid_types: symmetry.classes.len() as u32,
            profile_types: profiles.representatives.len() as u32,
            has_plane: !surface.parts.is_empty(),
        }
    }

    fn stretch_node(&self, s: u32) -> u32 {
        self.corners + s
    }

    fn part_node(&self, p: u32) -> u32 {
        self.corners + self.stretches + p
    }

    fn node_of(&self, owner: Owner) -> u32 {
        match owner {
            Owner::Corner(c) => c,
            Owner::Stretch(s) => self.stretch_node(s),
            Owner::Part(p) => self.part_node(p),
        }
    }

    fn profile_type(&self, k: u32) -> u32 {
        self.rigid_types + k
    }

    fn plane_type(&self) -> u32 {
        self.rigid_types + self.profile_types
    }
}

fn tile_types(
    symmetry: &Symmetry,
    profiles: &Profiles,
    surface: &SurfaceTiles,
    layout: &Layout,
) -> Vec<TileType> {
    let mut types = Vec::new();
    let mut profile_instances = vec![0usize; profiles.representatives.len()];
    for &t in &profiles.type_of_stretch {
        profile_instances[t as usize] += 1;
    }
    for (k, class) in symmetry.classes.iter().enumerate() {
        types.push(TileType {
            kind: TileKind::Rigid,
            label: format!("R{k}"),
            area: surface.corner_area[class.representative as usize],
            instances: class.members.len(),
            self_symmetries: class.self_symmetries.clone(),
        });
    }
    for (k, &rep) in profiles.representatives.iter().enumerate() {
        types.push(TileType {
            kind: TileKind::OneSlippable,
            label: format!("L{k}"),
            area: surface.stretch_area[rep as usize],
            instances: profile_instances[k],
            self_symmetries: Vec::new(),
        });
    }
    if layout.has_plane {
        types.push(TileType {
            kind: TileKind::TwoSlippable,
            label: "P".to_owned(),
            area: surface.part_area.first().copied().unwrap_or(0.0),
            instances: surface.parts.len(),
            self_symmetries: Vec::new(),
        });
    }
    types
}

fn point_box(p: DVec3) -> BoundingBox {
    BoundingBox { min: p, max: p }
}

fn with_point(b: Option<BoundingBox>, p: DVec3) -> BoundingBox {
    match b {
        None => point_box(p),
        Some(b) => BoundingBox {
            min: b.min.min(p),
            max: b.max.max(p),
        },
    }
}

fn tile_nodes(
    features: &Features,
    symmetry: &Symmetry,
    stretches: &[Stretch],
    profiles: &Profiles,
    surface: &SurfaceTiles,
    layout: &Layout,
) -> Vec<TileNode> {
    let mut nodes = Vec::new();
    for (c, corner) in features.corners.iter().enumerate() {
        nodes.push(TileNode {
            tile_type: symmetry.class_of_corner[c],
            area: surface.corner_area[c],
            bounds: with_point(surface.corner_bounds[c], corner.position),
            pose: Some(symmetry.pose_of_corner[c]),
            source: Some(TileSource::Corner {
                corner: c as u32,
                position: corner.position,
            }),
        });
    }
    for (s, stretch) in stretches.iter().enumerate() {
        let bounds = with_point(
            Some(with_point(surface.stretch_bounds[s], stretch.start)),
            stretch.end,
        );
        nodes.push(TileNode {
            tile_type: layout.profile_type(profiles.type_of_stretch[s]),
            area: surface.stretch_area[s],
            bounds,
            pose: Some(profiles.pose_of_stretch[s]),
            source: Some(TileSource::LineStretch {
                line: stretch.line,
                start: stretch.start,
                end: stretch.end,
            }),
        });
    }
    for (p, &region) in surface.parts.iter().enumerate() {
        nodes.push(TileNode {
            tile_type: layout.plane_type(),
            area: surface.part_area[p],
            bounds: surface.part_bounds[p].unwrap_or_else(|| point_box(DVec3::ZERO)),
            pose: None,
            source: Some(TileSource::RegionPart { region }),
        });
    }
    nodes
}

/// Every equivalent description of the connection a → b (types ordered a ≤ b).
#[allow(clippy::too_many_arguments)]
fn placement_variants(
    a: u32,
    b: u32,
    nodes: &[TileNode],
    types: &[TileType],
    symmetry: &Symmetry,
    profiles: &Profiles,
    stretches: &[Stretch],
    features: &Features,
    layout: &Layout,
) -> Vec<Placement> {
    let (na, nb) = (&nodes[a as usize], &nodes[b as usize]);
    let (ka, kb) = (
        types[na.tile_type as usize].kind,
        types[nb.tile_type as usize].kind,
    );
    let symmetries = |node: &TileNode| -> &[RigidMotion] {
        let t = node.tile_type;
        if t < layout.rigid_types {
            &symmetry.classes[t as usize].self_symmetries
        } else if t < layout.plane_type() {
            &profiles.self_symmetries[(t - layout.rigid_types) as usize]
        } else {
            &[]
        }
    };
    let frame_of = |node: &TileNode| node.pose.unwrap_or(RigidMotion::IDENTITY).inverse();
    let stretch_of = |n: u32| &stretches[(n - layout.corners) as usize];
    match (ka, kb) {
        (TileKind::Rigid, TileKind::Rigid) => {
            let relative = frame_of(na).after(&nb.pose.unwrap_or(RigidMotion::IDENTITY));
            pose_variants(
                &relative,
                symmetries(na),
                symmetries(nb),
                na.tile_type == nb.tile_type,
            )
        }
        (TileKind::Rigid, TileKind::OneSlippable) => {
            // The stretch's line as seen from the corner: the perpendicular from the
            // corner to the line and the line's direction (its position along the line
            // is free, so only these two matter).
            let corner = match na.source {
                Some(TileSource::Corner { position, .. }) => position,
                _ => DVec3::ZERO,
            };
            let st = stretch_of(b);
            let offset = line_offset(corner, st.start, st.direction);
            let frame = frame_of(na);
            line_variants(
                frame.apply_vector(offset),
                frame.apply_vector(st.direction),
                symmetries(na),
            )
        }
        (TileKind::Rigid, TileKind::TwoSlippable)
        | (TileKind::OneSlippable, TileKind::TwoSlippable) => {
            // The part's plane as seen from a: its normal and the perpendicular from
            // a's element (corner, or the stretch's line) to the plane.
            let (origin, normal) = match nb.source {
                Some(TileSource::RegionPart { region }) => {
                    let rg = &features.regions[region as usize];
                    (rg.normal * rg.offset, rg.normal)
                }
                _ => (DVec3::ZERO, DVec3::Z),
            };
            let anchor = match na.source {
                Some(TileSource::Corner { position, .. }) => position,
                Some(TileSource::LineStretch { start, .. }) => start,
                _ => DVec3::ZERO,
            };
            // From a line, the plane's distance is defined only when the plane is
            // parallel to the line; otherwise sliding along the line changes it.
            let along_line = match na.source {
                Some(TileSource::LineStretch { start, end, .. }) => {
                    (end - start).normalize_or_zero()
                }
                _ => DVec3::ZERO,
            };
            let offset = if normal.dot(along_line).abs() < 1e-6 {
                normal * normal.dot(origin - anchor)
            } else {
                DVec3::ZERO
            };
            let frame = frame_of(na);
            let variants = line_variants(
                frame.apply_vector(offset),
                frame.apply_vector(normal),
                symmetries(na),
            );
            // A normal has a sign, unlike a line: keep the variants that preserve it.
            let image = frame.apply_vector(normal);
            variants
                .into_iter()
                .filter(|v| match v {
                    Placement::Line { direction, .. } => symmetries(na)
                        .iter()
                        .any(|s| s.inverse().apply_vector(image).dot(*direction) > 0.9),
                    _ => true,
                })
                .collect()
        }
        (TileKind::OneSlippable, TileKind::OneSlippable) => {
            // b's line seen from a's line: the common perpendicular and b's direction.
            let (sa, sb) = (stretch_of(a), stretch_of(b));
            let offset = lines_offset(sa.start, sa.direction, sb.start, sb.direction);
            let frame = frame_of(na);
            let mut variants = line_variants(
                frame.apply_vector(offset),
                frame.apply_vector(sb.direction),
                symmetries(na),
            );
            if na.tile_type == nb.tile_type {
                // Same profile at both ends: the edge reads the same from b's side.
                let back = frame_of(nb);
                variants.extend(line_variants(
                    back.apply_vector(-offset),
                    back.apply_vector(sa.direction),
                    symmetries(nb),
                ));
            }
            variants
        }
        _ => vec![Placement::None],
    }
}
