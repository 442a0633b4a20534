//! Planar layers: the heights where each layer's top lies, and the filled region of
//! the plate at each layer's middle, from Manifold's cross-section. A region is
//! `i_overlay` shapes: each shape an outer contour (counter-clockwise) followed by
//! its holes (clockwise).

use glam::DVec2;
use i_overlay::core::fill_rule::FillRule;
use i_overlay::float::simplify::SimplifyShape;

use super::settings::SliceSettings;
use crate::csg::Solid;

/// A point in the plate's plane, in mm.
pub type Point = [f64; 2];
/// Filled area: shapes, each an outer contour then its holes.
pub type Region = Vec<Vec<Vec<Point>>>;

/// One layer: its top height, its thickness, and what is solid at its middle.
#[derive(Debug, Clone)]
pub struct Layer {
    pub top: f64,
    pub height: f64,
    pub region: Region,
}

/// The tops of the layers for a part `height` mm tall: the first layer, then
/// layer after layer while the layer's middle is still inside the part. So a
/// 20 mm part at 0.2 mm has 100 layers.
pub fn layer_tops(height: f64, settings: &SliceSettings) -> Vec<f64> {
    let mut tops = Vec::new();
    if height <= 0.0 {
        return tops;
    }
    let first = settings.first_layer_height;
    let step = settings.layer_height;
    // Count, not accumulate: adding 0.2 a thousand times drifts.
    let beyond_first = ((height - first) / step + 0.5 - 1e-9).ceil().max(0.0) as usize;
    tops.push(first);
    for i in 1..beyond_first {
        tops.push(first + i as f64 * step);
    }
    tops
}

/// Each layer's region: the solid's section halfway up the layer, cleaned into
/// non-overlapping shapes.
pub fn slice_solid(solid: &Solid, tops: &[f64], settings: &SliceSettings) -> Vec<Layer> {
    tops.iter()
        .enumerate()
        .map(|(i, &top)| {
            let height = if i == 0 {
                settings.first_layer_height
            } else {
                settings.layer_height
            };
            let contours: Vec<Vec<Point>> = solid
                .slice(top - height / 2.0)
                .into_iter()
                .filter(|c| c.len() >= 3)
                .map(|c| c.into_iter().map(|p: DVec2| [p.x, p.y]).collect())
                .collect();
            let region = if contours.is_empty() {
                Vec::new()
            } else {
                contours.simplify_shape(FillRule::NonZero)
            };
            Layer {
                top,
                height,
                region,
            }
        })
        .collect()
}

/// The area of a region in mm² (holes subtracted).
pub fn region_area(region: &Region) -> f64 {
    region
        .iter()
        .flatten()
        .map(|contour| {
            let n = contour.len();
            (0..n)
                .map(|i| {
                    let [ax, ay] = contour[i];
                    let [bx, by] = contour[(i + 1) % n];
                    ax * by - ay * bx
                })
                .sum::<f64>()
                / 2.0
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn settings() -> SliceSettings {
        SliceSettings::with_line_width(0.45)
    }

    #[test]
    fn layer_count_is_height_over_layer_height() {
        let s = settings();
        assert_eq!(layer_tops(20.0, &s).len(), 100);
        assert_eq!(layer_tops(0.2, &s).len(), 1);
        assert_eq!(layer_tops(10.15, &s).len(), 51);
        assert_eq!(layer_tops(10.05, &s).len(), 50);
        let mut thick = s.clone();
        thick.first_layer_height = 0.3;
        // 0.3 + 98 × 0.2 = 19.9, whose next layer's middle (20.0) is the top.
        assert_eq!(layer_tops(20.0, &thick).len(), 99);
        assert!((layer_tops(20.0, &thick)[98] - 19.9).abs() < 1e-9);
    }

    #[test]
    fn a_box_with_a_hole_slices_to_a_ring() {
        let outer = Solid::box_between(DVec3::ZERO, DVec3::new(20.0, 10.0, 5.0));
        let hole = Solid::box_between(DVec3::new(5.0, 2.0, -1.0), DVec3::new(15.0, 8.0, 6.0));
        let ring = outer.difference(&hole);
        let s = settings();
        let layers = slice_solid(&ring, &layer_tops(5.0, &s), &s);
        assert_eq!(layers.len(), 25);
        for layer in &layers {
            assert_eq!(layer.region.len(), 1, "one shape");
            assert_eq!(layer.region[0].len(), 2, "outer contour and one hole");
            assert!((region_area(&layer.region) - (200.0 - 60.0)).abs() < 1e-3);
        }
    }
}
