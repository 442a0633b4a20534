//! Kit checks (paper Sec. 5–6; DESIGN.md, "Checks"): is each piece a printable solid
//! (closed, oriented, positive volume, no self-intersections, no walls thinner than
//! two nozzle widths), does it fit the build volume in some orientation, how far is
//! one surface from another (Hausdorff distance, for congruence of instances), and in
//! which order can the pieces be put together by straight motions.
//!
//! Every function takes plain [`Mesh`](crate::mesh::Mesh) data and returns a plain
//! report, so the kit stage can call it per piece and write the reports as they are.

pub mod assembly;
pub mod build_volume;
pub mod distance;
pub mod kit;
pub mod printability;
mod sampling;
pub mod solid;
pub mod thickness;

pub use assembly::{AssemblyOrder, AssemblyStep, assembly_order, assembly_order_with_progress};
pub use build_volume::{BuildFit, Orientation, fits_build_volume};
pub use distance::hausdorff;
pub use kit::{CheckConfig, KitReport, check_kit};
pub use printability::{PrintRule, PrintViolation, Printability, ScaleHint, assess, scale_hint};
pub use solid::{SolidCheck, solid_check};
pub use thickness::{WallThickness, wall_thickness};

use thiserror::Error;

/// Why a check could not be run at all (as opposed to a check that ran and failed).
#[derive(Debug, Clone, PartialEq, Error)]
pub enum CheckError {
    #[error("the mesh has no triangles")]
    EmptyMesh,
    #[error("{name} must be positive and finite, got {value}")]
    NotPositive { name: &'static str, value: f64 },
    #[error("no insertion directions given")]
    NoDirections,
    #[error("insertion direction {index} is zero or not finite")]
    BadDirection { index: usize },
}

/// `value` if it is positive and finite.
fn positive(name: &'static str, value: f64) -> Result<f64, CheckError> {
    if value > 0.0 && value.is_finite() {
        Ok(value)
    } else {
        Err(CheckError::NotPositive { name, value })
    }
}

/// Manifold computes in single precision: geometric tests on its output use that
/// precision, 1e-5 of the model's size (r / 2000), not ε, which would call every
/// sliver of a boolean's output degenerate or intersecting.
pub fn manifold_precision(radius: f64) -> f64 {
    radius / 2000.0
}
