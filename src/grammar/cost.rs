//! The paper's cost model (Sec. 4.1, Eq. 1–6; DESIGN.md "Cost"): redundancy C_R,
//! complexity C_C, bounding-box overlap C_O and the global-cut term C_GC; and our
//! printability term C_P (issue 14), counted only where a material estimate per
//! tile is given (`tilekit kit` gives one; `tilekit simplify` is the paper's).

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
    /// α_P, the weight of the printability term C_P (ours; 0, the default, leaves
    /// it out, as the paper does).
    #[serde(default)]
    pub alpha_p: f64,
    /// The least material a rigid piece may have, mm³ (the printability rule's
    /// `min_volume`): C_P counts the rigid pieces whose estimate is below it.
    #[serde(default)]
    pub min_material: f64,
}

impl Default for CostConfig {
    fn default() -> Self {
        CostConfig {
            alpha_r: 1.0,
            alpha_sa: 1.0 / 20.0,
            n_target: 2,
            overlap: true,
            cuts: true,
            alpha_p: 0.0,
            min_material: 0.0,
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
    /// C_P = rigid pieces whose material estimate is below the rule's least volume,
    /// over the rigid tiles of the initial graph (ours; 0 when not counted).
    #[serde(default)]
    pub printability: f64,
    /// α_R·C_R + C_C + C_O + C_GC + α_P·C_P (terms switched off count 0).
    pub total: f64,
}

impl CostTerms {
    pub fn new(
        config: &CostConfig,
        redundancy: f64,
        complexity: f64,
        overlap: f64,
        cuts: f64,
        printability: f64,
    ) -> Self {
        let overlap = if config.overlap { overlap } else { 0.0 };
        let cuts = if config.cuts { cuts } else { 0.0 };
        let printability = if config.alpha_p > 0.0 {
            printability
        } else {
            0.0
        };
        CostTerms {
            redundancy,
            complexity,
            overlap,
            cuts,
            printability,
            total: config.alpha_r * redundancy
                + complexity
                + overlap
                + cuts
                + config.alpha_p * printability,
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

/// C_P: crumbs among the rigid pieces, over the initial graph's rigid tiles (a
/// constant, so that merging two crumbs into one already lowers it).
pub fn printability(crumbs: usize, initial_rigid_tiles: usize) -> f64 {
    if initial_rigid_tiles == 0 {
        0.0
    } else {
        crumbs as f64 / initial_rigid_tiles as f64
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

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;

    fn cube(min: [f64; 3], max: [f64; 3]) -> BoundingBox {
        BoundingBox {
            min: DVec3::from_array(min),
            max: DVec3::from_array(max),
        }
    }

    #[test]
    fn redundancy_is_the_instance_area_fraction_cut_at_alpha_sa() {
        // Types of 30 and 20 mm² in a model of 200 mm²: 50 / 200 = 0.25.
        assert_eq!(redundancy([30.0, 20.0], 200.0, 0.05), 0.25);
        // 5 / 200 = 0.025 is below α_SA = 1/20.
        assert_eq!(redundancy([5.0], 200.0, 0.05), 0.05);
    }

    #[test]
    fn complexity_and_cut_terms() {
        assert_eq!(complexity(3, 12), 0.25);
        assert_eq!(cut_term(2, 5), 3.0);
        assert_eq!(cut_term(2, 0), 2.0);
        assert_eq!(cut_term(2, 2), 0.0);
    }

    #[test]
    fn overlap_averages_per_piece_then_over_pieces() {
        // Box 0: 2×1×1 (volume 2); box 1: 1×1×1 overlapping box 0 in a 0.5×1×1 slab;
        // box 2 far away, no neighbours.
        let boxes = [
            cube([0.0, 0.0, 0.0], [2.0, 1.0, 1.0]),
            cube([1.5, 0.0, 0.0], [2.5, 1.0, 1.0]),
            cube([10.0, 0.0, 0.0], [11.0, 1.0, 1.0]),
        ];
        // Piece 0: 0.5 / 2 = 0.25; piece 1: 0.5 / 1 = 0.5; piece 2: 0.
        // C_O = (0.25 + 0.5 + 0) / 3 = 0.25.
        let c = overlap(&boxes, &[(0, 1)]);
        assert!((c - 0.25).abs() < 1e-12, "{c}");
        // A second neighbour of piece 1 (box 2, no overlap) halves piece 1's mean and
        // gives piece 2 a neighbour with zero overlap: (0.25 + 0.25 + 0) / 3.
        let c = overlap(&boxes, &[(0, 1), (1, 2)]);
        assert!((c - 0.5 / 3.0).abs() < 1e-12, "{c}");
    }

    #[test]
    fn flat_boxes_get_a_thickness() {
        let flat = cube([0.0, 0.0, 0.0], [4.0, 0.0, 2.0]);
        let p = padded(&flat, 0.5);
        assert_eq!(p.min.y, -0.25);
        assert_eq!(p.max.y, 0.25);
        assert_eq!(volume(&p), 4.0 * 0.5 * 2.0);
        // Thick axes are left alone.
        assert_eq!(p.min.x, 0.0);
        assert_eq!(p.max.x, 4.0);
    }

    #[test]
    fn total_is_eq_6_with_switched_off_terms_zero() {
        let config = CostConfig {
            alpha_r: 2.0,
            ..Default::default()
        };
        let t = CostTerms::new(&config, 0.1, 0.5, 0.2, 1.0, 0.3);
        assert!((t.total - (2.0 * 0.1 + 0.5 + 0.2 + 1.0)).abs() < 1e-12);
        assert_eq!(t.printability, 0.0, "C_P is off without α_P");
        let off = CostConfig {
            overlap: false,
            cuts: false,
            ..Default::default()
        };
        let t = CostTerms::new(&off, 0.1, 0.5, 0.2, 1.0, 0.0);
        assert!((t.total - 0.6).abs() < 1e-12);
        let printable = CostConfig {
            alpha_p: 2.0,
            ..Default::default()
        };
        let t = CostTerms::new(&printable, 0.1, 0.5, 0.2, 1.0, 0.25);
        assert_eq!(t.printability, 0.25);
        assert!((t.total - (0.1 + 0.5 + 0.2 + 1.0 + 2.0 * 0.25)).abs() < 1e-12);
        assert_eq!(printability(3, 12), 0.25);
        assert_eq!(printability(3, 0), 0.0);
    }
}
