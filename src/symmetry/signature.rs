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

/// Most keys one corner may have; beyond that the angle lists are left out.
const MAX_KEYS: usize = 32;

/// The hash keys of a corner: counts of lines and regions, the number of other
/// corners within 2r, and the sorted angles between its lines and between its
/// regions' normals (2° bins).
pub fn keys(
    context: &CornerContext,
    nearby_corners: (usize, usize),
    angle_slack_deg: f64,
) -> Vec<Vec<i64>> {
    let counts = vec![
        context.line_directions.len() as i64,
        context.region_normals.len() as i64,
    ];
    let mut values: Vec<Vec<i64>> = Vec::new();
    for angle in pair_angles(&context.line_directions)
        .into_iter()
        .chain(pair_angles(&context.region_normals))
    {
        values.push(bins(angle, 2.0, angle_slack_deg));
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
            // Too ambiguous to hash finely: fall back to the counts alone.
            return vec![counts];
        }
        keys = next;
    }
    keys
}
