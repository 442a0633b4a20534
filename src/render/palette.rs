//! Stable colours: one per tile type, and neutral greys for slippable tiles.
//!
//! Type colours step the hue by the golden angle in OKLCH (a perceptual space), so
//! any prefix of the sequence is spread around the hue circle, and cycle through five
//! lightness levels so that types whose hues happen to be close still differ. The
//! colour of a type never depends on how many types there are, so a type keeps its
//! colour in every picture of a run.

/// Golden angle in degrees: consecutive hues land far apart, and the first n hues are
/// spread nearly evenly for every n.
const GOLDEN_ANGLE_DEG: f64 = 137.507_764;
/// Hue of type 0; chosen so the first types are a warm red, green and violet.
const HUE_OFFSET_DEG: f64 = 25.0;
/// Lightness levels (OKLab L) cycled with period five. Five is coprime with the
/// Fibonacci-like steps at which golden-angle hues come close (8, 13, 21, 34), so
/// near-equal hues get different lightness.
const LIGHTNESS: [f64; 5] = [0.70, 0.60, 0.80, 0.65, 0.85];
/// Target chroma; reduced per colour until it fits in sRGB.
const CHROMA: f64 = 0.12;

/// Distinct, pleasant, stable colour for tile type `index`.
pub fn type_colour(index: usize) -> [u8; 3] {
    let hue = (HUE_OFFSET_DEG + index as f64 * GOLDEN_ANGLE_DEG)
        .rem_euclid(360.0)
        .to_radians();
    let lightness = LIGHTNESS[index % LIGHTNESS.len()];
    let mut chroma = CHROMA;
    loop {
        let rgb = oklab_to_linear_srgb([lightness, chroma * hue.cos(), chroma * hue.sin()]);
        if rgb.iter().all(|&c| (0.0..=1.0).contains(&c)) || chroma <= 0.0 {
            return rgb.map(|c| encode_srgb(c.clamp(0.0, 1.0)));
        }
        chroma -= 0.005;
    }
}

/// Neutral grey number `k` for slippable tiles: light greys, neighbours in the
/// sequence clearly different, all lighter than outlines and darker than white paper.
pub fn neutral_grey(k: usize) -> [u8; 3] {
    const LEVELS: [u8; 6] = [200, 165, 222, 182, 150, 212];
    let v = LEVELS[k % LEVELS.len()];
    [v, v, v]
}

/// Slightly cool dark grey for outlines: reads as black but softer on screen.
pub const OUTLINE: [u8; 3] = [28, 30, 36];
/// Default background: white, as on a printed instruction sheet.
pub const BACKGROUND: [u8; 3] = [255, 255, 255];
/// Default mesh colour when none is given.
pub const DEFAULT_MESH: [u8; 3] = [190, 196, 204];

fn oklab_to_linear_srgb([l, a, b]: [f64; 3]) -> [f64; 3] {
    let l_ = l + 0.396_337_777_4 * a + 0.215_803_757_3 * b;
    let m_ = l - 0.105_561_345_8 * a - 0.063_854_172_8 * b;
    let s_ = l - 0.089_484_177_5 * a - 1.291_485_548_0 * b;
    let (l3, m3, s3) = (l_ * l_ * l_, m_ * m_ * m_, s_ * s_ * s_);
    [
        4.076_741_662_1 * l3 - 3.307_711_591_3 * m3 + 0.230_969_929_2 * s3,
        -1.268_438_004_6 * l3 + 2.609_757_401_1 * m3 - 0.341_319_396_5 * s3,
        -0.004_196_086_3 * l3 - 0.703_418_614_7 * m3 + 1.707_614_701_0 * s3,
    ]
}

fn encode_srgb(c: f64) -> u8 {
    let v = if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    };
    (v * 255.0).round().clamp(0.0, 255.0) as u8
}

/// OKLab coordinates of an sRGB colour; used to measure how different colours look.
pub fn srgb_to_oklab(rgb: [u8; 3]) -> [f64; 3] {
    let lin = rgb.map(|v| {
        let c = v as f64 / 255.0;
        if c <= 0.040_45 {
            c / 12.92
        } else {
            ((c + 0.055) / 1.055).powf(2.4)
        }
    });
    let [r, g, b] = lin;
    let l = 0.412_221_470_8 * r + 0.536_332_536_3 * g + 0.051_445_992_9 * b;
    let m = 0.211_903_498_2 * r + 0.680_699_545_1 * g + 0.107_396_956_6 * b;
    let s = 0.088_302_461_9 * r + 0.281_718_837_6 * g + 0.629_978_700_5 * b;
    let (l_, m_, s_) = (l.cbrt(), m.cbrt(), s.cbrt());
    [
        0.210_454_255_3 * l_ + 0.793_617_785_0 * m_ - 0.004_072_046_8 * s_,
        1.977_998_495_1 * l_ - 2.428_592_205_0 * m_ + 0.450_593_709_9 * s_,
        0.025_904_037_1 * l_ + 0.782_771_766_2 * m_ - 0.808_675_766_0 * s_,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn distance(a: [u8; 3], b: [u8; 3]) -> f64 {
        let (p, q) = (srgb_to_oklab(a), srgb_to_oklab(b));
        ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2) + (p[2] - q[2]).powi(2)).sqrt()
    }

    #[test]
    fn type_colours_are_pairwise_distinct() {
        let colours: Vec<_> = (0..=40).map(type_colour).collect();
        for i in 0..colours.len() {
            for j in i + 1..colours.len() {
                let d = distance(colours[i], colours[j]);
                // 0.04 in OKLab is about twice a just-noticeable difference.
                assert!(
                    d > 0.04,
                    "types {i} and {j}: {:?} {:?} d={d}",
                    colours[i],
                    colours[j]
                );
            }
        }
    }

    #[test]
    fn type_colours_are_stable_and_not_grey() {
        assert_eq!(type_colour(0), type_colour(0));
        for i in 0..40 {
            let lab = srgb_to_oklab(type_colour(i));
            let chroma = lab[1].hypot(lab[2]);
            assert!(chroma > 0.05, "type {i} is nearly grey");
            // Not too dark for black outlines to stay visible, not washed out.
            assert!(
                (0.55..0.9).contains(&lab[0]),
                "type {i} lightness {}",
                lab[0]
            );
        }
    }

    #[test]
    fn greys_are_neutral_and_neighbours_differ() {
        for k in 0..12 {
            let g = neutral_grey(k);
            assert!(g[0] == g[1] && g[1] == g[2]);
            assert!(g[0].abs_diff(neutral_grey(k + 1)[0]) >= 10);
            for i in 0..40 {
                assert!(distance(g, type_colour(i)) > 0.04);
            }
        }
    }

    #[test]
    fn oklab_round_trip() {
        for c in [[0u8, 0, 0], [255, 255, 255], [200, 30, 90], [10, 200, 120]] {
            let back =
                oklab_to_linear_srgb(srgb_to_oklab(c)).map(|v| encode_srgb(v.clamp(0.0, 1.0)));
            for k in 0..3 {
                assert!(c[k].abs_diff(back[k]) <= 1, "{c:?} -> {back:?}");
            }
        }
    }
}
