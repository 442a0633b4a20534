//! Rotation-invariant corner signatures, quantized and hashed so that only corners in
//! the same bucket are verified against each other (DESIGN.md, "Symmetry"): the cost
//! grows with the number of corners times the classes per bucket, not with the
//! square of the number of corners.
//!
//! A value that falls within its slack of a quantization boundary gets both bins,
//! so two symmetric corners always share at least one key.

use std::collections::HashMap;
use std::hash::Hash;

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

/// How many of the sorted angles go into the keys (at most 2^5 = 32 bin combinations
/// per nearby count). The cut depends only on the counts, which symmetric corners
/// share, never on how many angles happen to fall near a bin boundary: a cut that
/// did (falling back to the counts alone when there were too many ambiguous
/// angles) gave two symmetric corners keys of different shapes, so they never met.
const MAX_ANGLES: usize = 5;

/// The hash keys of a corner: counts of lines and regions, the number of other
/// corners within 2r, and the first [`MAX_ANGLES`] of the sorted angles between its
/// lines and then between its regions' normals (2° bins).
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
    let mut keys: Vec<Vec<i64>> = vec![counts];
    for choices in std::iter::once(nearby).chain(values.into_iter().take(MAX_ANGLES)) {
        let mut next = Vec::with_capacity(keys.len() * choices.len());
        for key in &keys {
            for &c in &choices {
                let mut k = key.clone();
                k.push(c);
                next.push(k);
            }
        }
        keys = next;
    }
    keys
}

/// Classes filed by hash key: a new element looks at the classes under any of its
/// keys, and a class is filed under every key of every element that joined it, so an
/// element whose ambiguous bins differ from the representative's still finds it.
#[derive(Debug)]
pub struct Buckets<K> {
    classes: HashMap<K, Vec<u32>>,
}

impl<K: Hash + Eq> Default for Buckets<K> {
    fn default() -> Self {
        Buckets {
            classes: HashMap::new(),
        }
    }
}

impl<K: Hash + Eq> Buckets<K> {
    /// Classes filed under any of `keys`, ascending, each once.
    pub fn candidates(&self, keys: &[K]) -> Vec<u32> {
        let mut found: Vec<u32> = keys
            .iter()
            .filter_map(|k| self.classes.get(k))
            .flatten()
            .copied()
            .collect();
        found.sort_unstable();
        found.dedup();
        found
    }

    pub fn file(&mut self, keys: impl IntoIterator<Item = K>, class: u32) {
        for key in keys {
            let list = self.classes.entry(key).or_default();
            if !list.contains(&class) {
                list.push(class);
            }
        }
    }

    pub fn len(&self) -> usize {
        self.classes.len()
    }

    pub fn is_empty(&self) -> bool {
        self.classes.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use glam::{DQuat, DVec3};

    use super::*;

    /// A corner of a prism over a polygon with a 135° angle, like the tower's outer
    /// vertices: lines at 90°, 90° and 135°, normals at 90°, 90° and 135°. Exactly
    /// 135° is the middle of a 2° bin (one bin); 90° is a boundary (two bins).
    fn prism_corner(tilt: f64) -> CornerContext {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        // Turning one side a little moves both 135° angles off the middle of their
        // bins, as rounding does on a real mesh: then every angle has two bins.
        let turn = DQuat::from_rotation_z(tilt);
        CornerContext {
            position: DVec3::ZERO,
            line_directions: vec![DVec3::X, turn * DVec3::new(-s, s, 0.0), DVec3::Z],
            region_normals: vec![DVec3::NEG_Y, turn * DVec3::new(s, s, 0.0), DVec3::NEG_Z],
            region_offsets: Vec::new(),
        }
    }

    #[test]
    fn symmetric_corners_share_a_key_however_many_angles_are_ambiguous() {
        let exact = keys(&prism_corner(0.0), (0, 0), 1.0);
        for tilt in [1e-9, -1e-9, 1e-7, -1e-7, 1e-4, -1e-4] {
            let noisy = keys(&prism_corner(tilt), (0, 0), 1.0);
            assert!(
                noisy.iter().any(|k| exact.contains(k)),
                "tilt {tilt}: {} keys vs {} keys, none shared",
                noisy.len(),
                exact.len()
            );
        }
    }

    #[test]
    fn keys_separate_different_nearby_counts() {
        let a = keys(&prism_corner(0.0), (0, 0), 1.0);
        let b = keys(&prism_corner(0.0), (3, 3), 1.0);
        assert!(a.iter().all(|k| !b.contains(k)));
        assert!(a.len() <= 1 << MAX_ANGLES);
    }
}
