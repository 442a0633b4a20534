//! tilekit's integration tests: one binary, one module per stage.

// Mesh file readers and writers: valid files, round trips, malformed inputs.
mod loaders;
// Random and mutated inputs to every reader must never panic.
mod fuzz;
// Shared helpers: mesh files (STL, OBJ, 3MF) built in code.
mod files;
