//! Stage 4, tiles: r-microtiles (rigid, 1-slippable, 2-slippable) and the tile graph
//! (paper Sec. 3, 3.1; DESIGN.md "Tiles", "Tile graph").
//!
//! Rigid tiles are the corners' r-balls (each point to its nearest corner), typed by
//! corner class; 1-slippable tiles are the stretches of feature lines outside them,
//! typed by cross-section; 2-slippable tiles are the connected parts of planar regions
//! left over. Areas are measured on surface sample grids (the paper counts voxels).

mod build;
mod connections;
pub mod graph;
pub mod grid;
pub mod json;
pub mod material;
mod profiles;
mod rigid_area;
mod sampling;
mod stretches;

pub use build::{
    TileConfig, TileError, TileStats, Tiling, build_tile_graph, build_tile_graph_with_progress,
};
pub use graph::{
    ConnectionClass, GraphModel, TileEdge, TileGraph, TileKind, TileNode, TileSource, TileType,
};
