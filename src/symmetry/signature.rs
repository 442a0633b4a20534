//! Rotation-invariant corner signatures, quantized and hashed so that only corners in
//! the same bucket are verified against each other (DESIGN.md, "Symmetry"): the cost
//! grows with the number of corners times the classes per bucket, not with the
//! square of the number of corners.
//!
//! A value that falls within its slack of a quantization boundary gets both bins,
//! so two symmetric corners always share at least one key.

use glam::DVec3;

use super::context::CornerContext;

/// Bins a value may fall into: one, or two near a boundary.
fn bins(value: f64, width: f64, slack: f64) -> Vec<i64> {
    let scaled = value / width;
    let bin = scaled.floor();
    let mut out = vec![bin as i64];
    let fraction = scaled - bin;
    if fraction * width < slack {
        out.push(bin as i64 - 1);
    } else if (1.0 - fraction) * width < slack {
        out.push(bin as i64 + 1);
    }
    out
}

/// Sorted angles (degrees) between every pair of vectors.
fn pair_angles(vectors: &[DVec3]) -> Vec<f64> {
    let mut angles = Vec::new();
    for (i, a) in vectors.iter().enumerate() {
        for b in &vectors[i + 1..] {
            angles.push(a.dot(*b).clamp(-1.0, 1.0).acos().to_degrees());
        }
    }
    angles.sort_by(f64::total_cmp);
    angles
}

/// Most keys one corner may have; beyond that only the coarse key is used.
const MAX_KEYS: usize = 64;

/// Width of the angle bins, degrees. 4° puts right angles, the commonest, in the
/// middle of a bin.
const ANGLE_BIN_DEG: f64 = 4.0;

/// The keys of a corner and whether they are the coarse key alone.
pub struct Keys {
    pub keys: Vec<Vec<i64>>,
    pub coarse_only: bool,
}

/// The coarse key: the counts of incident lines and regions, which are exact.
pub fn coarse_key(context: &CornerContext) -> Vec<i64> {
    vec![
        context.line_directions.len() as i64,
        context.region_normals.len() as i64,
    ]
}

/// The hash keys of a corner: counts of lines and regions, the number of other
/// corners within 2r, and the sorted angles between its lines and between its
/// regions' normals (4° bins). A corner too ambiguous to hash finely gets the
/// coarse key only; callers must then look at every class with the same coarse key,
/// and file classes with such representatives under it.
pub fn keys(context: &CornerContext, nearby_corners: (usize, usize), angle_slack_deg: f64) -> Keys {
    let counts = coarse_key(context);
    let mut values: Vec<Vec<i64>> = Vec::new();
    for angle in pair_angles(&context.line_directions)
        .into_iter()
        .chain(pair_angles(&context.region_normals))
    {
        values.push(bins(angle, ANGLE_BIN_DEG, angle_slack_deg));
    }
    let nearby: Vec<i64> = (nearby_corners.0..=nearby_corners.1)
        .map(|n| n as i64)
        .collect();
    let mut keys: Vec<Vec<i64>> = vec![counts.clone()];
    for choices in std::iter::once(nearby).chain(values) {
        let mut next = Vec::with_capacity(keys.len() * choices.len());
        for key in &keys {
            for &c in &choices {
                let mut k = key.clone();
                k.push(c);
                next.push(k);
            }
        }
        if next.len() > MAX_KEYS {
            return Keys {
                keys: vec![counts],
                coarse_only: true,
            };
        }
        keys = next;
    }
    Keys {
        keys,
        coarse_only: false,
    }
}
