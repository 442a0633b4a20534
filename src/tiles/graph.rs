//! The tile graph (paper Sec. 3.1, DESIGN.md "Tile graph"): a node per tile, an edge
//! where two tiles' r-neighbourhoods overlap, and a connection class per edge. The
//! graph implicitly is the tiling grammar: any assembly of copies of the tile types
//! whose connections all occur among the example's classes.
//!
//! The same types describe abstract, non-rigid grammars (Sec. 3.2, Fig. 12), where
//! type labels, areas and boxes are given directly and there is no mesh: poses,
//! corners and geometry references are then absent.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::mesh::BoundingBox;
use crate::symmetry::RigidMotion;

/// What kind of r-microtile a node or type is (Sec. 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TileKind {
    /// A finite piece around a corner: its shape is fixed.
    Rigid,
    /// A stretch of a straight feature line with the surface within r of it; its
    /// cross-section is fixed, its length is free.
    OneSlippable,
    /// A part of a planar region away from corners and lines; free in the plane.
    TwoSlippable,
}

/// A tile type: the symmetry class of its tiles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TileType {
    pub kind: TileKind,
    /// Human label, e.g. "R3" for rigid type 3, "L1" for line profile 1, "P" for the
    /// planar type; abstract grammars give their own.
    pub label: String,
    /// Surface area of one instance, mm² (for slippable types: of the representative
    /// instance, which has no fixed size).
    pub area: f64,
    /// Number of tiles of this type.
    pub instances: usize,
    /// Rigid types from a mesh: the rotations about the representative's corner that
    /// map its context onto itself, identity first (poses are defined up to these).
    /// Empty for slippable and abstract types.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub self_symmetries: Vec<RigidMotion>,
}

/// Where a tile comes from in the model (absent for abstract grammars).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "element", rename_all = "kebab-case")]
pub enum TileSource {
    /// The rigid tile around corner `corner` (index into the features' corners).
    Corner { corner: u32, position: DVec3 },
    /// A stretch of feature line `line` from `start` to `end` (the part outside the
    /// rigid tiles).
    LineStretch { line: u32, start: DVec3, end: DVec3 },
    /// A connected part of planar region `region` outside all other tiles.
    RegionPart { region: u32 },
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TileNode {
    /// Index of the node's type in `TileGraph::types`.
    pub tile_type: u32,
    /// Surface area of this tile, mm².
    pub area: f64,
    /// Axis-aligned box of the tile's surface in world coordinates.
    pub bounds: BoundingBox,
    /// Motion taking the type's representative onto this tile (rigid tiles from a
    /// mesh; for line stretches, the representative profile onto this one).
    pub pose: Option<RigidMotion>,
    pub source: Option<TileSource>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TileEdge {
    pub a: u32,
    pub b: u32,
    /// Index into `TileGraph::connection_classes`.
    pub class: u32,
}

/// How two types connect. Edges of one class are equivalent (Sec. 4.2.1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConnectionClass {
    pub type_a: u32,
    pub type_b: u32,
    /// For rigid–rigid connections: the pose of b's representative seen from a's
    /// representative, canonicalized over both types' self-symmetries.
    pub relative_pose: Option<RigidMotion>,
    /// For connections with a slippable tile b: b's direction in the frame of a's
    /// representative (a line's direction, a plane's normal), canonicalized.
    pub attachment: Option<DVec3>,
    /// With `attachment`: the perpendicular from a's element (corner or line) to b's
    /// line or plane, in the same frame, mm.
    pub offset: Option<DVec3>,
    /// Number of edges in the class.
    pub edges: usize,
}

/// Facts about the model the graph was computed from (absent for abstract graphs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraphModel {
    /// The model file, as given on the command line.
    pub file: Option<String>,
    pub diagonal: f64,
    pub epsilon: f64,
    pub radius: f64,
    /// Total surface area, mm² (N_V in the paper's Eq. 1).
    pub area: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TileGraph {
    pub model: Option<GraphModel>,
    pub types: Vec<TileType>,
    pub nodes: Vec<TileNode>,
    pub edges: Vec<TileEdge>,
    pub connection_classes: Vec<ConnectionClass>,
}

impl TileGraph {
    pub fn count_nodes(&self, kind: TileKind) -> usize {
        self.nodes
            .iter()
            .filter(|n| self.types[n.tile_type as usize].kind == kind)
            .count()
    }

    pub fn count_types(&self, kind: TileKind) -> usize {
        self.types.iter().filter(|t| t.kind == kind).count()
    }

    /// Total area of all tiles (N_V when computed from a mesh).
    pub fn total_area(&self) -> f64 {
        self.nodes.iter().map(|n| n.area).sum()
    }

    /// Sizes of the connection classes, sorted descending.
    pub fn connection_class_sizes(&self) -> Vec<usize> {
        let mut sizes: Vec<usize> = self.connection_classes.iter().map(|c| c.edges).collect();
        sizes.sort_unstable_by(|a, b| b.cmp(a));
        sizes
    }
}
