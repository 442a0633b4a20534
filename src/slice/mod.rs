//! Stage 10, slicing: a build plate (pieces already placed in plate coordinates) to
//! G-code for the chosen printer (DESIGN.md, "Print side"). The paper stops at the
//! pieces; this stage is ordinary FDM practice.
//!
//! - [`settings`]: the numbers both slicers are made from.
//! - [`layers`]: planar layers through Manifold's `slice`, turned into filled regions.
//! - [`paths`]: perimeters by polygon offset, rectilinear infill, solid top and
//!   bottom, skirt (2D work done by `i_overlay`).
//! - [`emit`]: the G-code: profile start/end, travel with retraction, M73 progress.
//! - [`prusa`]: the same plate through PrusaSlicer's command line.
//! - [`stats`]: reading G-code back (filament, layers, bounds) for reports and tests.

pub mod settings;

pub use settings::SliceSettings;
