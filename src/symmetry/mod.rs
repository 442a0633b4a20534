//! Stage 3, symmetry: which corners of the model are r-symmetric (paper Sec. 3,
//! DESIGN.md "Symmetry").
//!
//! Two corners are r-symmetric when a proper rigid motion taking one to the other maps
//! the surface within 2r of the first onto the surface within 2r of the second, and
//! back. Candidate motions come from local frames (incident lines and region normals);
//! a hashed rotation-invariant signature limits which pairs are tried; each candidate
//! is verified on deterministic samples of both contexts through a BVH. Verified
//! matches join corners into classes, each with a representative, a pose per member
//! (representative → member) and the representative's self-symmetry group.

pub mod context;
pub mod motion;
pub mod signature;
pub mod verify;

use std::collections::HashMap;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::config::Tolerances;
use crate::features::Features;
use crate::mesh::Mesh;
use crate::progress::{self, Progress};
pub use context::{ContextGeometry, CornerContext, Sample};
pub use motion::RigidMotion;
use verify::MatchTolerances;

/// How to look for symmetry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SymmetryConfig {
    /// The neighbourhood radius r in mm; contexts reach 2r.
    pub radius: f64,
    /// Sample spacing as a fraction of r (DESIGN.md: about r/8).
    pub spacing_rel: f64,
}

impl SymmetryConfig {
    pub fn with_radius(radius: f64) -> SymmetryConfig {
        SymmetryConfig {
            radius,
            spacing_rel: 1.0 / 8.0,
        }
    }
}

#[derive(Debug, Error)]
pub enum SymmetryError {
    #[error("the radius r must be positive and finite, got {radius} mm")]
    BadRadius { radius: f64 },
}

/// Corners that are r-symmetric to each other.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CornerClass {
    /// Corner index (into `Features::corners`) of the class representative.
    pub representative: u32,
    /// All corners of the class, representative first, then ascending.
    pub members: Vec<u32>,
    /// Rotations about the representative that map its context onto itself,
    /// identity first (as motions fixing the representative's position).
    pub self_symmetries: Vec<RigidMotion>,
}

/// Counters that show how much work the analysis did.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct SymmetryStats {
    pub corners: usize,
    pub buckets: usize,
    /// Corner-against-representative comparisons tried.
    pub comparisons: usize,
    pub samples: usize,
    pub seconds: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Symmetry {
    pub radius: f64,
    pub classes: Vec<CornerClass>,
    /// Class index of every corner.
    pub class_of_corner: Vec<u32>,
    /// For every corner, the motion taking its class representative onto it.
    pub pose_of_corner: Vec<RigidMotion>,
    pub stats: SymmetryStats,
}

impl Symmetry {
    /// Class sizes, sorted descending: an invariant fingerprint of the analysis.
    pub fn class_sizes(&self) -> Vec<usize> {
        let mut sizes: Vec<usize> = self.classes.iter().map(|c| c.members.len()).collect();
        sizes.sort_unstable_by(|a, b| b.cmp(a));
        sizes
    }
}

/// Find the corner classes of a model.
pub fn analyze(
    mesh: &Mesh,
    features: &Features,
    tolerances: &Tolerances,
    config: &SymmetryConfig,
) -> Result<Symmetry, SymmetryError> {
    analyze_with_progress(mesh, features, tolerances, config, &mut progress::ignore)
}

/// [`analyze`], reporting the corners compared so far as `"symmetry: corners"`.
pub fn analyze_with_progress(
    mesh: &Mesh,
    features: &Features,
    tolerances: &Tolerances,
    config: &SymmetryConfig,
    progress: Progress,
) -> Result<Symmetry, SymmetryError> {
    const WHAT: &str = "symmetry: corners";
    let started = Instant::now();
    if !(config.radius > 0.0 && config.radius.is_finite()) {
        return Err(SymmetryError::BadRadius {
            radius: config.radius,
        });
    }
    let geometry = ContextGeometry::new(mesh, features);
    let tol = MatchTolerances {
        epsilon: tolerances.epsilon,
        normal_cos: tolerances.normal_cos,
    };
    let context_radius = 2.0 * config.radius;
    let spacing = config.radius * config.spacing_rel;
    let n = features.corners.len();
    let contexts: Vec<CornerContext> = (0..n).map(|c| geometry.corner_context(c)).collect();
    let nearby = nearby_corner_counts(features, context_radius, tolerances.epsilon);

    let mut stats = SymmetryStats {
        corners: n,
        ..Default::default()
    };
    let mut classes: Vec<CornerClass> = Vec::new();
    let mut class_samples: Vec<Vec<Sample>> = Vec::new();
    let mut class_of_corner = vec![0u32; n];
    let mut pose_of_corner = vec![RigidMotion::IDENTITY; n];
    let mut buckets: signature::Buckets<Vec<i64>> = signature::Buckets::default();
    let angle_slack = tolerances.normal_angle_deg * 2.0;
    for c in 0..n {
        progress(WHAT, c, n);
        let keys = signature::keys(&contexts[c], nearby[c], angle_slack);
        let candidates = buckets.candidates(&keys);
        let samples = geometry.samples(contexts[c].position, context_radius, spacing);
        stats.samples += samples.len();
        let mut joined = None;
        for &k in &candidates {
            stats.comparisons += 1;
            let rep = classes[k as usize].representative as usize;
            if let Some(pose) = verify::find_match(
                &geometry,
                (&contexts[rep], &class_samples[k as usize]),
                (&contexts[c], &samples),
                &tol,
            ) {
                joined = Some((k, pose));
                break;
            }
        }
        let class = match joined {
            Some((k, pose)) => {
                classes[k as usize].members.push(c as u32);
                pose_of_corner[c] = pose;
                k
            }
            None => {
                let k = classes.len() as u32;
                let self_symmetries =
                    verify::self_symmetries(&geometry, (&contexts[c], &samples), &tol);
                classes.push(CornerClass {
                    representative: c as u32,
                    members: vec![c as u32],
                    self_symmetries,
                });
                class_samples.push(samples);
                k
            }
        };
        class_of_corner[c] = class;
        buckets.file(keys, class);
    }
    progress(WHAT, n, n);
    stats.buckets = buckets.len();
    stats.seconds = started.elapsed().as_secs_f64();
    Ok(Symmetry {
        radius: config.radius,
        classes,
        class_of_corner,
        pose_of_corner,
        stats,
    })
}

/// For each corner, the range of how many other corners lie within `radius`:
/// (certainly inside, possibly inside) given the position tolerance.
fn nearby_corner_counts(features: &Features, radius: f64, epsilon: f64) -> Vec<(usize, usize)> {
    let cell = radius.max(f64::MIN_POSITIVE);
    let key = |p: glam::DVec3| {
        let q = (p / cell).floor();
        [q.x as i64, q.y as i64, q.z as i64]
    };
    let mut grid: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    for (i, c) in features.corners.iter().enumerate() {
        grid.entry(key(c.position)).or_default().push(i);
    }
    let (inner, outer) = ((radius - epsilon).max(0.0), radius + epsilon);
    features
        .corners
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let k = key(c.position);
            let (mut sure, mut maybe) = (0, 0);
            for dx in -1..=1 {
                for dy in -1..=1 {
                    for dz in -1..=1 {
                        for &j in grid
                            .get(&[k[0] + dx, k[1] + dy, k[2] + dz])
                            .into_iter()
                            .flatten()
                        {
                            if j == i {
                                continue;
                            }
                            let d = features.corners[j].position.distance(c.position);
                            if d < inner {
                                sure += 1;
                            } else if d <= outer {
                                maybe += 1;
                            }
                        }
                    }
                }
            }
            (sure, sure + maybe)
        })
        .collect()
}
