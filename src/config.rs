//! Tolerances shared by every stage (DESIGN.md, "Parameters and tolerances").
//!
//! All lengths are derived from the model's size (`mesh::extent`: the diameter of its
//! smallest enclosing ball, the bounding-box diagonal for a box) so that results do
//! not change under uniform scaling. No stage keeps a private `EPS`: it takes these.

use serde::{Deserialize, Serialize};

/// Relative tolerances; [`Tolerances::for_diagonal`] turns them into lengths.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ToleranceConfig {
    /// Exact-matching distance as a fraction of the model size (ε = 1e-4 ×
    /// diagonal). Absorbs floating-point and triangulation noise, nothing more.
    pub epsilon_rel: f64,
    /// Largest angle between normals that still counts as "the same plane", degrees.
    pub normal_angle_deg: f64,
    /// Neighbourhood radius r as a fraction of the diagonal (the paper uses 1–3 %).
    pub radius_rel: f64,
}

impl Default for ToleranceConfig {
    fn default() -> Self {
        ToleranceConfig {
            epsilon_rel: 1e-4,
            normal_angle_deg: 0.5,
            radius_rel: 0.02,
        }
    }
}

/// Tolerances in model units (mm) for one model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tolerances {
    /// Bounding-box diagonal the lengths below derive from.
    pub diagonal: f64,
    /// ε: positions closer than this are the same point (ε = epsilon_rel × diagonal).
    pub epsilon: f64,
    /// Cosine of the normal tolerance; two unit normals agree when their dot product
    /// is at least this.
    pub normal_cos: f64,
    /// The normal tolerance itself, degrees (kept for messages and reports).
    pub normal_angle_deg: f64,
    /// Default neighbourhood radius r (radius_rel × diagonal).
    pub radius: f64,
}

impl Tolerances {
    /// Derive lengths for a model of size `diagonal` (see `mesh::extent`).
    pub fn for_diagonal(diagonal: f64, config: &ToleranceConfig) -> Tolerances {
        // A zero diagonal (a single point) still needs a usable, non-zero ε.
        let diagonal = if diagonal > 0.0 && diagonal.is_finite() {
            diagonal
        } else {
            1.0
        };
        Tolerances {
            diagonal,
            epsilon: config.epsilon_rel * diagonal,
            normal_cos: config.normal_angle_deg.to_radians().cos(),
            normal_angle_deg: config.normal_angle_deg,
            radius: config.radius_rel * diagonal,
        }
    }
}
