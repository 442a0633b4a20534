//! Building the tile graph of a model from its features and symmetry.

use std::collections::BTreeSet;
use std::time::Instant;

use glam::DVec3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::connections::{
    ClassBuilder, Placement, PlacementTolerance, direction_variants, pose_variants,
};
use super::graph::{
    ConnectionClass, GraphModel, TileEdge, TileGraph, TileKind, TileNode, TileSource, TileType,
};
use super::grid::PointGrid;
use super::profiles::{self, Profiles};
use super::sampling::{self, Owner, SurfaceTiles};
use super::stretches::{self, Stretch};
use crate::config::Tolerances;
use crate::features::Features;
use crate::mesh::{BoundingBox, Mesh};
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
    let profiles = profiles::classify(&geometry, &stretches, radius, spacing, &tol);
    let surface = sampling::sample_tiles(
        mesh,
        features,
        &corners,
        features.corners.len(),
        &stretches,
        radius,
        spacing,
    );

    let layout = Layout::new(symmetry, &profiles, &surface);
    let types = tile_types(symmetry, &profiles, &surface, &layout);
    let nodes = tile_nodes(features, symmetry, &stretches, &profiles, &surface, &layout);

    // Edges: corners closer than 2r, stretches to the corners that end them, and
    // tiles whose samples touch.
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
        for c in [stretch.start_corner, stretch.end_corner]
            .into_iter()
            .flatten()
        {
            add(layout.stretch_node(s as u32), c);
        }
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
    for (a, b) in pairs {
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
                Placement::Direction(d) => Some(d),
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
    for (k, class) in symmetry.classes.iter().enumerate() {
        types.push(TileType {
            kind: TileKind::Rigid,
            label: format!("R{k}"),
            area: surface.corner_area[class.representative as usize],
            instances: class.members.len(),
        });
    }
    for (k, &rep) in profiles.representatives.iter().enumerate() {
        types.push(TileType {
            kind: TileKind::OneSlippable,
            label: format!("L{k}"),
            area: surface.stretch_area[rep as usize],
            instances: profiles
                .type_of_stretch
                .iter()
                .filter(|&&t| t == k as u32)
                .count(),
        });
    }
    if layout.has_plane {
        types.push(TileType {
            kind: TileKind::TwoSlippable,
            label: "P".to_owned(),
            area: surface.part_area.first().copied().unwrap_or(0.0),
            instances: surface.parts.len(),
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
    let region_normal = |node: &TileNode| match node.source {
        Some(TileSource::RegionPart { region }) => features.regions[region as usize].normal,
        _ => DVec3::Z,
    };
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
            // Direction from the corner towards the stretch, in the rigid frame.
            let corner = match na.source {
                Some(TileSource::Corner { position, .. }) => position,
                _ => DVec3::ZERO,
            };
            let st = stretch_of(b);
            let target = if st.start.distance(corner) <= st.end.distance(corner) {
                st.start
            } else {
                st.end
            };
            let towards = (target - corner).normalize_or(st.direction);
            direction_variants(frame_of(na).apply_vector(towards), symmetries(na), false)
        }
        (TileKind::Rigid, TileKind::TwoSlippable)
        | (TileKind::OneSlippable, TileKind::TwoSlippable) => direction_variants(
            frame_of(na).apply_vector(region_normal(nb)),
            symmetries(na),
            false,
        ),
        (TileKind::OneSlippable, TileKind::OneSlippable) => {
            let d = stretch_of(b).direction;
            direction_variants(frame_of(na).apply_vector(d), symmetries(na), true)
        }
        _ => vec![Placement::None],
    }
}
