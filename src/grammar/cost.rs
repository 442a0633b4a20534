//! The paper's cost model (Sec. 4.1, Eq. 1–6; DESIGN.md "Cost"): redundancy C_R,
//! complexity C_C, bounding-box overlap C_O and the global-cut term C_GC.

use serde::{Deserialize, Serialize};

use crate::mesh::BoundingBox;

/// Weights and which terms count.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CostConfig {
    /// α_R, the weight of the redundancy term (1 in the paper).
    pub alpha_r: f64,
    /// α_SA: C_R is never counted below this (1/20 in the paper).
    pub alpha_sa: f64,
    /// n_target, the number of non-redundant global cut pairs wanted (2 by default).
    pub n_target: usize,
    /// Count C_O (the paper leaves it out for hand-labelled grammars, Fig. 12).
    pub overlap: bool,
    /// Count C_GC (likewise).
    pub cuts: bool,
}

impl Default for CostConfig {
    fn default() -> Self {
        CostConfig {
            alpha_r: 1.0,
            alpha_sa: 1.0 / 20.0,
            n_target: 2,
            overlap: true,
            cuts: true,
        }
    }
}

/// The four terms and the total, Eq. 6.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct CostTerms {
    /// C_R = max(Σ_i n_i / N_V, α_SA).
    pub redundancy: f64,
    /// C_C = |types now| / |types initially|.
    pub complexity: f64,
    /// C_O: mean over pieces of the mean box overlap with their neighbours.
    pub overlap: f64,
    /// C_GC = |n_target − n_cuts|.
    pub cuts: f64,
    /// α_R·C_R + C_C + C_O + C_GC (terms switched off count 0).
    pub total: f64,
}

impl CostTerms {
    pub fn new(
        config: &CostConfig,
        redundancy: f64,
        complexity: f64,
        overlap: f64,
        cuts: f64,
    ) -> Self {
        let overlap = if config.overlap { overlap } else { 0.0 };
        let cuts = if config.cuts { cuts } else { 0.0 };
        CostTerms {
            redundancy,
            complexity,
            overlap,
            cuts,
            total: config.alpha_r * redundancy + complexity + overlap + cuts,
        }
    }
}

/// C_R from the area of one instance per type and the total area N_V.
pub fn redundancy(
    instance_areas: impl IntoIterator<Item = f64>,
    total_area: f64,
    alpha_sa: f64,
) -> f64 {
    let sum: f64 = instance_areas.into_iter().sum();
    if total_area > 0.0 {
        (sum / total_area).max(alpha_sa)
    } else {
        alpha_sa
    }
}

/// C_C.
pub fn complexity(types_now: usize, types_initially: usize) -> f64 {
    if types_initially == 0 {
        0.0
    } else {
        types_now as f64 / types_initially as f64
    }
}

/// C_GC.
pub fn cut_term(n_target: usize, n_cuts: usize) -> f64 {
    (n_target as f64 - n_cuts as f64).abs()
}

/// A box grown, where it is thinner, to at least `thickness` along every axis (a
/// planar tile's box is flat; its piece has a thickness).
pub fn padded(b: &BoundingBox, thickness: f64) -> BoundingBox {
    let mut out = *b;
    for axis in 0..3 {
        let extent = b.max[axis] - b.min[axis];
        if extent < thickness {
            let grow = 0.5 * (thickness - extent);
            out.min[axis] -= grow;
            out.max[axis] += grow;
        }
    }
    out
}

pub fn volume(b: &BoundingBox) -> f64 {
    let s = b.max - b.min;
    s.x.max(0.0) * s.y.max(0.0) * s.z.max(0.0)
}

pub fn intersection_volume(a: &BoundingBox, b: &BoundingBox) -> f64 {
    let lo = a.min.max(b.min);
    let hi = a.max.min(b.max);
    let s = hi - lo;
    s.x.max(0.0) * s.y.max(0.0) * s.z.max(0.0)
}

/// C_O, Eq. 3: `boxes` per piece, `neighbours` as (i, j) pairs listed once each.
/// A piece without neighbours adds 0 (its overlap sum and count are both empty).
pub fn overlap(boxes: &[BoundingBox], neighbours: &[(u32, u32)]) -> f64 {
    if boxes.is_empty() {
        return 0.0;
    }
    let volumes: Vec<f64> = boxes.iter().map(volume).collect();
    let mut sum = vec![0.0; boxes.len()];
    let mut count = vec![0usize; boxes.len()];
    for &(i, j) in neighbours {
        let v = intersection_volume(&boxes[i as usize], &boxes[j as usize]);
        for (k, _) in [(i, j), (j, i)] {
            let k = k as usize;
            if volumes[k] > 0.0 {
                sum[k] += v / volumes[k];
            }
            count[k] += 1;
        }
    }
    let total: f64 = (0..boxes.len())
        .filter(|&k| count[k] > 0)
        .map(|k| sum[k] / count[k] as f64)
        .sum();
    total / boxes.len() as f64
}
