//! Stage 4, tiles: r-microtiles (rigid, 1-slippable, 2-slippable) and the tile graph
//! (paper Sec. 3, 3.1; DESIGN.md "Tiles", "Tile graph").

pub mod graph;
pub mod json;

pub use graph::{
    ConnectionClass, GraphModel, TileEdge, TileGraph, TileKind, TileNode, TileSource, TileType,
};
