//! Printability of one printed part (issue 14; our extension of the paper, whose
//! pieces were printed and assembled by hand, Sec. 6): a part a person can print on
//! the profile's nozzle and pick up is one connected body, at least a few
//! millimetres across in every direction, holds some material, and has no walls
//! thinner than two nozzle widths over more than a tiny part of its surface.
//!
//! The rule's numbers come from the printer profile (`[parts]`, with defaults from
//! the nozzle); [`assess`] measures a part against them and lists what it breaks.

use glam::DVec3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::{CheckError, WallThickness, positive, wall_thickness};
use crate::mesh::Mesh;
use crate::mesh::topology::{bodies, edge_uses};

/// The printability rule's thresholds.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PrintRule {
    /// Smallest width a part may have in any direction, mm.
    pub min_extent: f64,
    /// Least volume of a part, mm³.
    pub min_volume: f64,
    /// Walls thinner than this are thin, mm.
    pub min_wall: f64,
    /// At most this fraction of a part's surface may be thin (a chamfer's edge, the
    /// clearance's step at a seam).
    pub thin_allowance: f64,
}

impl PrintRule {
    /// The defaults for a nozzle: widths ≥ max(3 mm, 6 nozzles), volume ≥ 30 mm³,
    /// walls ≥ 2 nozzles except on at most 1 % of the surface.
    pub fn for_nozzle(nozzle: f64) -> PrintRule {
        PrintRule {
            min_extent: (6.0 * nozzle).max(3.0),
            min_volume: 30.0,
            min_wall: 2.0 * nozzle,
            thin_allowance: 0.01,
        }
    }
}

/// One way a part breaks the rule.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Error)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum PrintViolation {
    #[error("falls apart into {bodies} bodies (a printed part must be one)")]
    SeveralBodies { bodies: usize },
    #[error("only {extent:.2} mm across at its narrowest (at least {min:.2} mm)")]
    TooNarrow { extent: f64, min: f64 },
    #[error("only {volume:.1} mm³ of material (at least {min:.1} mm³)")]
    TooLittle { volume: f64, min: f64 },
    #[error(
        "walls thinner than {min:.2} mm over {percent:.1} % of its surface (thinnest {thinnest:.2} mm; at most {allowed:.1} % allowed)",
        percent = fraction * 100.0,
        allowed = allowance * 100.0
    )]
    ThinWalls {
        fraction: f64,
        thinnest: f64,
        min: f64,
        allowance: f64,
    },
    /// Found before cutting: the part lies within a box too small for the rule, so
    /// it was not cut (see `blocks`' bound screen).
    #[error(
        "lies within a box {extent:.2} mm across at its narrowest and {volume:.1} mm³ in all, before it is cut (a part needs at least {min_extent:.2} mm and {min_volume:.1} mm³)"
    )]
    BoxTooSmall {
        extent: f64,
        volume: f64,
        min_extent: f64,
        min_volume: f64,
    },
}

impl PrintRule {
    /// The thinnest slab a cut may leave: the smallest extent, and the clearance
    /// taken off both cut faces.
    pub fn least_slab(&self, clearance: f64) -> f64 {
        self.min_extent + 2.0 * clearance
    }

    /// What a part that the cutting left empty breaks: it holds no material.
    pub fn nothing_left(&self) -> PrintViolation {
        PrintViolation::TooLittle {
            volume: 0.0,
            min: self.min_volume,
        }
    }

    /// The violation a part within the box `size` (mm, x y z) cannot escape: every
    /// part inside is at most that narrow and that large. `None` when such a box
    /// can hold a part that keeps the rule.
    pub fn box_too_small(&self, size: DVec3) -> Option<PrintViolation> {
        let extent = size.min_element().max(0.0);
        let volume = size.max(DVec3::ZERO).element_product();
        (extent < self.min_extent || volume < self.min_volume).then_some(
            PrintViolation::BoxTooSmall {
                extent,
                volume,
                min_extent: self.min_extent,
                min_volume: self.min_volume,
            },
        )
    }
}

/// What [`assess`] measured.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Printability {
    pub bodies: usize,
    /// Narrowest width found, mm (see [`narrowest_width`]).
    pub narrowest: f64,
    pub volume: f64,
    pub walls: WallThickness,
    pub violations: Vec<PrintViolation>,
}

impl Printability {
    pub fn holds(&self) -> bool {
        self.violations.is_empty()
    }
}

/// Measure `mesh` (one printed part) against `rule`, with about `samples` surface
/// points for the wall thickness.
pub fn assess(mesh: &Mesh, rule: &PrintRule, samples: usize) -> Result<Printability, CheckError> {
    positive("min_extent", rule.min_extent)?;
    positive("min_volume", rule.min_volume)?;
    if mesh.is_empty() {
        return Err(CheckError::EmptyMesh);
    }
    let walls = wall_thickness(mesh, rule.min_wall, samples)?;
    let body_count = bodies(mesh, &edge_uses(mesh)).1;
    let narrowest = narrowest_width(mesh);
    let volume = mesh.signed_volume();
    let mut violations = Vec::new();
    if body_count > 1 {
        violations.push(PrintViolation::SeveralBodies { bodies: body_count });
    }
    if narrowest < rule.min_extent {
        violations.push(PrintViolation::TooNarrow {
            extent: narrowest,
            min: rule.min_extent,
        });
    }
    if volume < rule.min_volume {
        violations.push(PrintViolation::TooLittle {
            volume,
            min: rule.min_volume,
        });
    }
    if walls.thin_fraction > rule.thin_allowance {
        violations.push(PrintViolation::ThinWalls {
            fraction: walls.thin_fraction,
            thinnest: walls.min_found.unwrap_or(0.0),
            min: rule.min_wall,
            allowance: rule.thin_allowance,
        });
    }
    Ok(Printability {
        bodies: body_count,
        narrowest,
        volume,
        walls,
        violations,
    })
}

/// How many face normals (the largest faces' first) the width is measured along.
const WIDTH_DIRECTIONS: usize = 96;

/// What the whole model breaks of the rule at its own size, and the least of a few
/// round scale factors at which it would not: a model that is itself 1 mm across
/// (the corpus' N-scale fence) gives no kit whose parts keep the rule, whatever
/// the cutting does, and the person should hear so and what to do.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ScaleHint {
    /// The model's own violations of the rule (falling apart excepted: scaling
    /// does not join bodies).
    pub violations: Vec<PrintViolation>,
    /// The least factor of [`SCALES`] at which the model keeps width, volume and
    /// walls; `None` when even the largest does not.
    pub scale: Option<f64>,
}

/// The factors [`scale_hint`] tries, in order.
pub const SCALES: [f64; 14] = [
    1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 12.0, 15.0, 20.0, 25.0,
];

/// The whole `mesh` against `rule` ([`ScaleHint`]); `None` when it keeps the rule
/// at its own size (apart from falling apart). Widths and walls grow with the
/// scale, the volume with its cube: the walls at scale s are measured on the mesh
/// as it is, against the minimum divided by s.
pub fn scale_hint(
    mesh: &Mesh,
    rule: &PrintRule,
    samples: usize,
) -> Result<Option<ScaleHint>, CheckError> {
    let found = assess(mesh, rule, samples)?;
    let violations: Vec<PrintViolation> = found
        .violations
        .into_iter()
        .filter(|v| !matches!(v, PrintViolation::SeveralBodies { .. }))
        .collect();
    if violations.is_empty() {
        return Ok(None);
    }
    let mut scale = None;
    for s in SCALES {
        if found.narrowest * s < rule.min_extent || found.volume * s * s * s < rule.min_volume {
            continue;
        }
        let walls = wall_thickness(mesh, rule.min_wall / s, samples)?;
        if walls.thin_fraction <= rule.thin_allowance {
            scale = Some(s);
            break;
        }
    }
    Ok(Some(ScaleHint { violations, scale }))
}

/// The narrowest width of `mesh`: the least extent of its vertices along the world
/// axes and its largest faces' normals. A convex part's narrowest width lies along
/// one of its faces' normals or across two of its edges; so this is the width
/// itself for boxes, prisms and slabs (the crumbs and shards the rule is for), and
/// otherwise at most a little more.
pub fn narrowest_width(mesh: &Mesh) -> f64 {
    let mut faces: Vec<(f64, DVec3)> = (0..mesh.triangles.len())
        .filter_map(|t| {
            let [a, b, c] = mesh.triangles[t].map(|v| mesh.positions[v as usize]);
            let cross = (b - a).cross(c - a);
            let area = cross.length();
            (area > 0.0).then(|| (area, cross / area))
        })
        .collect();
    faces.sort_by(|a, b| b.0.total_cmp(&a.0));
    let mut directions: Vec<DVec3> = vec![DVec3::X, DVec3::Y, DVec3::Z];
    for (_, n) in faces {
        if directions.len() >= WIDTH_DIRECTIONS + 3 {
            break;
        }
        // Opposite faces measure the same width.
        if directions.iter().all(|d| d.dot(n).abs() < 1.0 - 1e-9) {
            directions.push(n);
        }
    }
    directions
        .iter()
        .map(|&d| {
            let (lo, hi) = mesh.span_along(d);
            hi - lo
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use glam::{DMat3, DVec3};

    use super::*;

    fn cuboid(size: DVec3) -> Mesh {
        crate::csg::Solid::cuboid(size).to_mesh()
    }

    fn rule() -> PrintRule {
        PrintRule::for_nozzle(0.4)
    }

    #[test]
    fn a_ten_millimetre_cube_is_printable() {
        let p = assess(&cuboid(DVec3::splat(10.0)), &rule(), 1500).unwrap();
        assert!(p.holds(), "{:?}", p.violations);
        assert!((p.narrowest - 10.0).abs() < 1e-9);
        assert!((p.volume - 1000.0).abs() < 1e-6);
    }

    #[test]
    fn a_crumb_and_a_needle_are_not() {
        // 3 × 3 × 3 mm: wide enough, but 27 mm³.
        let crumb = assess(&cuboid(DVec3::splat(3.0)), &rule(), 1500).unwrap();
        assert!(matches!(
            crumb.violations.as_slice(),
            [PrintViolation::TooLittle { .. }]
        ));
        // 2 × 20 × 20 mm: 800 mm³, but 2 mm across.
        let plate = assess(&cuboid(DVec3::new(2.0, 20.0, 20.0)), &rule(), 1500).unwrap();
        assert!(matches!(
            plate.violations.as_slice(),
            [PrintViolation::TooNarrow { extent, .. }] if (extent - 2.0).abs() < 1e-9
        ));
    }

    #[test]
    fn the_box_screen_refuses_a_box_exactly_when_the_box_itself_fails() {
        // What fits in a box is no wider and holds no more than the box: the screen
        // must refuse a box just when the box, as a part, is too narrow or too small.
        for size in [
            DVec3::splat(10.0),
            DVec3::splat(3.0),
            DVec3::new(2.9, 20.0, 20.0),
            DVec3::new(3.1, 3.1, 3.2),
            DVec3::new(3.0, 3.0, 3.4),
            DVec3::new(40.0, 40.0, 0.5),
        ] {
            let part = assess(&cuboid(size), &rule(), 1500).unwrap();
            let fails = part.violations.iter().any(|v| {
                matches!(
                    v,
                    PrintViolation::TooNarrow { .. } | PrintViolation::TooLittle { .. }
                )
            });
            let screened = rule().box_too_small(size);
            assert_eq!(
                screened.is_some(),
                fails,
                "{size}: {screened:?} against {part:?}"
            );
            if let Some(PrintViolation::BoxTooSmall { extent, volume, .. }) = screened {
                assert!((extent - size.min_element()).abs() < 1e-12);
                assert!((volume - size.element_product()).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn a_thin_model_is_told_the_least_scale_that_prints_it() {
        // 1 × 20 × 20 mm: too narrow until scaled by 3 (3 mm); its walls, 1 mm,
        // want 0.8 mm, so the width decides. Scaled by 3 it keeps the rule.
        let sheet = cuboid(DVec3::new(1.0, 20.0, 20.0));
        let hint = scale_hint(&sheet, &rule(), 1500).unwrap().expect("a hint");
        assert_eq!(hint.scale, Some(3.0));
        assert!(
            hint.violations
                .iter()
                .any(|v| matches!(v, PrintViolation::TooNarrow { .. }))
        );
        let mut scaled = sheet.clone();
        for p in &mut scaled.positions {
            *p *= 3.0;
        }
        assert!(assess(&scaled, &rule(), 1500).unwrap().holds());
        // At 2.5 it would not: the hint is the least factor tried.
        let mut less = sheet.clone();
        for p in &mut less.positions {
            *p *= 2.5;
        }
        assert!(!assess(&less, &rule(), 1500).unwrap().holds());
        // A 2 mm cube: 8 mm³; the volume wants 30 mm³ (×1.55) and the width 3 mm
        // (×1.5): 2 is the least factor tried that gives both.
        let crumb = cuboid(DVec3::splat(2.0));
        assert_eq!(
            scale_hint(&crumb, &rule(), 1500).unwrap().unwrap().scale,
            Some(2.0)
        );
        // A model that keeps the rule gets no hint.
        assert_eq!(
            scale_hint(&cuboid(DVec3::splat(10.0)), &rule(), 1500).unwrap(),
            None
        );
    }

    #[test]
    fn the_width_does_not_depend_on_the_pose() {
        // A 2 mm slab turned off the axes is still 2 mm across, not its box's width.
        let slab = cuboid(DVec3::new(2.0, 20.0, 20.0));
        let turn = DMat3::from_euler(glam::EulerRot::XYZ, 0.3, 0.7, 1.1);
        let mut moved = slab.clone();
        for p in &mut moved.positions {
            *p = turn * *p + DVec3::new(5.0, -3.0, 7.0);
        }
        assert!((narrowest_width(&moved) - 2.0).abs() < 1e-9);
        let p = assess(&moved, &rule(), 1500).unwrap();
        assert!(matches!(
            p.violations.as_slice(),
            [PrintViolation::TooNarrow { .. }]
        ));
    }

    #[test]
    fn two_cubes_apart_are_two_bodies() {
        let mut two = cuboid(DVec3::splat(10.0));
        let mut other = cuboid(DVec3::splat(10.0));
        for p in &mut other.positions {
            *p += DVec3::new(20.0, 0.0, 0.0);
        }
        two.append(&other);
        let p = assess(&two, &rule(), 1500).unwrap();
        assert_eq!(p.bodies, 2);
        assert!(matches!(
            p.violations.as_slice(),
            [PrintViolation::SeveralBodies { bodies: 2 }]
        ));
    }

    #[test]
    fn thin_walls_over_much_of_the_surface_break_the_rule() {
        // A 0.5 mm sheet of 40 × 40 mm: thin nearly everywhere (and too narrow).
        let sheet = assess(&cuboid(DVec3::new(40.0, 40.0, 0.5)), &rule(), 1500).unwrap();
        assert!(
            sheet.violations.iter().any(
                |v| matches!(v, PrintViolation::ThinWalls { fraction, .. } if *fraction > 0.9)
            )
        );
        // The same rule with a 0.2 mm nozzle (walls ≥ 0.4 mm) finds no thin walls.
        let fine = assess(
            &cuboid(DVec3::new(40.0, 40.0, 0.5)),
            &PrintRule::for_nozzle(0.2),
            1500,
        )
        .unwrap();
        assert!(
            !fine
                .violations
                .iter()
                .any(|v| matches!(v, PrintViolation::ThinWalls { .. }))
        );
    }
}
