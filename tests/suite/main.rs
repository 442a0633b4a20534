//! tilekit's integration tests: one binary, one module per stage.

// Welding, validation of closed oriented solids, and repair.
mod validation;
// Features (regions, lines, corners) and their invariance under re-triangulation.
mod features;
// Shared helpers: small solids built in code.
mod common;
