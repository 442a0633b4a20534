//! Integration test suite: one binary, one module per area.

// Mesh file readers and writers: valid files, round trips, malformed inputs.
mod loaders;
// Random and mutated inputs to every reader must never panic.
mod fuzz;
// Shared builders for test meshes and files.
mod common;
