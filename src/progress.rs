//! How a long stage reports how far it is, without drawing anything itself: the
//! stage calls `progress(what, done, of)` with a short label naming the stage and
//! what it counts (`"symmetry: corners"`), the units done and the units in all. Only
//! the command line (`src/cli/`) turns these calls into lines on a terminal, so the
//! stages stay plain functions from data to data and tests can record the calls.
//!
//! A stage calls it as often as it likes (once per unit is fine: the command line
//! redraws a few times a second at most), with `done` never decreasing for one label
//! and a last call with `done == of`. The callback must not change what the stage
//! computes; the `_with_progress` entry points and the plain ones give equal results.

/// Progress of a long stage: what, how far, out of how many.
pub type Progress<'a> = &'a mut dyn FnMut(&str, usize, usize);

/// A callback that ignores every report, for the entry points without progress.
pub fn ignore(_what: &str, _done: usize, _of: usize) {}
