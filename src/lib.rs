//! tilekit: turn a 3D model into a print-ready construction kit.
//!
//! The method follows Kalojanov, Wand and Slusallek, *Building Construction Sets by
//! Tiling Grammar Simplification* (2016). Each pipeline stage is one module taking and
//! returning plain data; the command line in [`cli`] only parses arguments and composes
//! stages. See `docs/` for the user guide and the design choices.

pub mod blocks;
pub mod check;
pub mod cli;
pub mod config;
pub mod csg;
pub mod cuts;
pub mod features;
pub mod files;
pub mod fixtures;
pub mod grammar;
pub mod instructions;
pub mod mesh;
pub mod output;
pub mod pipeline;
pub mod plate;
pub mod printer;
pub mod progress;
pub mod render;
pub mod slice;
pub mod symmetry;
pub mod tiles;
