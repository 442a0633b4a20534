//! tilekit's integration tests: one binary, one module per stage.

// Mesh file readers and writers: valid files, round trips, malformed inputs.
mod loaders;
// Random and mutated inputs to every reader must never panic.
mod fuzz;
// Welding, validation of closed oriented solids, and repair.
mod validation;
// The sliver pass at load: the corpus, OpenSCAD renders, inserted caps and needles.
mod slivers;
// The real third-party models of ../shared/corpus: analysis, search, invariance, kits.
mod corpus;
// Features (regions, lines, corners) and their invariance under re-triangulation.
mod features;
// The bundled fixtures: known structure, committed files, metamorphic invariance.
mod fixtures;
// The tile-graph JSON: round trips, abstract grammars, validation messages, fuzzing.
mod tile_graph;
// Tiles: r-microtiles, tile graph, invariance, JSON round trip of real graphs.
mod tiles;
// Global cuts and grammar simplification: identities, constraints, fixtures.
mod grammar;
// The analysis stages' progress callbacks: results unchanged, counters complete.
mod progress;
// Volumetric blocks and kit checks: partition, congruence, invariance, the kit folder.
mod blocks;
// The command line: exit codes, messages, output.
mod cli;
// The printer link: Marlin and s3g streaming against the simulated printer over
// pseudo-terminals, printer profiles, x3g against GPX.
mod printer;
// The protocol failures that hurt today's hosts, each against a scripted firmware.
mod printer_protocol;
// The printer link against OctoPrint's VirtualPrinter, a Marlin emulator we did not write.
mod printer_peer;
// The symmetry stage: corner classes, poses, self-symmetries and their invariance.
mod symmetry;
// Shape variations of a kit: periods added and removed, swaps, the command.
mod variants;
// Kit exports: assembly.3mf and kit.3mf through trimesh, kit.scad through OpenSCAD.
mod export;
// Build plates: orientation, packing, plate 3MF files through trimesh.
mod plate;

mod instructions;
// The built-in slicer: G-code read back on boxes and a kit's plates, x3g against GPX.
mod slice;
// Slicing through PrusaSlicer's command line: layers, positions, x3g, failures.
mod slice_prusa;
// Shared helpers: small solids built in code.
mod common;
// Shared helpers: mesh files (STL, OBJ, 3MF) built in code.
mod files;
// Output safety: no command destroys a user's files or leaves half-written ones.
mod safety;
#[path = "../peers/virtual_printer.rs"]
mod virtual_printer;
