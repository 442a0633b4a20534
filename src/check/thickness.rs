//! Wall thickness: walls thinner than two nozzle widths print badly or not at all
//! (DESIGN.md, "Checks"). Local thickness at a surface point is the distance along
//! the inward normal to the next surface of the same piece (the ray method), when
//! that surface faces the other way: a wall has two sides. A ray that leaves
//! through a face turned less than [`WALL_OPPOSITION`] towards it has crossed an
//! edge, not a wall (near a box's 90° edge, or where a rounded flange meets a face,
//! every inward ray leaves early through the neighbouring face, yet the edge prints
//! as it is).

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::sampling::surface_samples;
use super::{CheckError, positive};
use crate::mesh::Mesh;
use crate::mesh::bvh::Bvh;

/// A ray's exit face counts as the wall's other side when the two faces make a
/// wedge sharper than φ = 2·atan(1/4) ≈ 28° (cos φ = 15/17), that is when the ray
/// and the exit face's outward normal make at most φ. A slicer drops what is
/// narrower than about one nozzle width d; a wedge of apex φ loses the tip where it
/// is that narrow, d / (2 tan(φ/2)) high: at most 2d, the minimum wall, for a
/// blunter wedge. So a 53° picket tip or a 90° edge prints, blunted by less than a
/// wall's width; a sharper fin loses more and its edge is a thin wall.
pub const WALL_OPPOSITION: f64 = 15.0 / 17.0;

/// The result of [`wall_thickness`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WallThickness {
    /// The smallest thickness measured, mm; `None` when no inward ray met the surface
    /// (no triangles, or an open surface).
    pub min_found: Option<f64>,
    /// Surface area whose local thickness is below the minimum, mm².
    pub thin_area: f64,
    /// `thin_area` over the whole surface area (0 for an empty surface).
    pub thin_fraction: f64,
    /// The first thin sample point, in triangle order.
    pub first_thin_at: Option<DVec3>,
    /// How many surface points were measured.
    pub samples: usize,
}

/// Measure local wall thickness at about `samples` surface points (at least one per
/// triangle), stratified by area and the same on every run; thin means below
/// `min_thickness` (the caller passes two nozzle widths).
pub fn wall_thickness(
    mesh: &Mesh,
    min_thickness: f64,
    samples: usize,
) -> Result<WallThickness, CheckError> {
    positive("min_thickness", min_thickness)?;
    let bvh = Bvh::new(mesh);
    let diagonal = mesh.bounding_box().map_or(0.0, |b| b.diagonal());
    // Hits closer than this are the ray's own start (rounding at shared edges).
    let self_hit = 1e-9 * diagonal.max(1.0);
    let points = surface_samples(mesh, samples);
    let total_area: f64 = points.iter().map(|s| s.area).sum();
    let mut report = WallThickness {
        min_found: None,
        thin_area: 0.0,
        thin_fraction: 0.0,
        first_thin_at: None,
        samples: points.len(),
    };
    for sample in &points {
        let inward = -mesh.triangle_normal(sample.triangle as usize);
        if inward == DVec3::ZERO {
            continue;
        }
        let hit = bvh.first_hit(mesh, sample.point, inward, f64::INFINITY, |t, d| {
            t != sample.triangle && d > self_hit
        });
        let Some(hit) = hit else { continue };
        if mesh.triangle_normal(hit.triangle as usize).dot(inward) < WALL_OPPOSITION {
            continue;
        }
        let thickness = hit.distance;
        report.min_found = Some(report.min_found.map_or(thickness, |m| m.min(thickness)));
        if thickness < min_thickness {
            report.thin_area += sample.area;
            report.first_thin_at.get_or_insert(sample.point);
        }
    }
    if total_area > 0.0 {
        report.thin_fraction = report.thin_area / total_area;
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csg::Solid;

    #[test]
    fn a_plate_is_thin_exactly_on_its_big_faces() {
        let plate = Solid::cuboid(DVec3::new(10.0, 10.0, 1.0)).to_mesh();
        let report = wall_thickness(&plate, 1.5, 2000).unwrap();
        assert!((report.min_found.unwrap() - 1.0).abs() < 1e-9);
        // Big faces 2 × 100 mm² are 1 mm thick; the rims (4 × 10 mm²) are 10 mm.
        assert!(
            (report.thin_area - 200.0).abs() < 1e-6,
            "{}",
            report.thin_area
        );
        assert!((report.thin_fraction - 200.0 / 240.0).abs() < 1e-9);
        let at = report.first_thin_at.unwrap();
        assert!(at.z.abs() < 1e-9 || (at.z - 1.0).abs() < 1e-9);
        // Just below the plate's thickness nothing is thin.
        let report = wall_thickness(&plate, 0.99, 2000).unwrap();
        assert_eq!((report.thin_area, report.first_thin_at), (0.0, None));
    }

    #[test]
    fn a_cube_has_no_thin_area() {
        let cube = Solid::cuboid(DVec3::splat(10.0)).to_mesh();
        let report = wall_thickness(&cube, 2.0, 500).unwrap();
        assert!((report.min_found.unwrap() - 10.0).abs() < 1e-9);
        assert_eq!(report.thin_area, 0.0);
        assert_eq!(report.first_thin_at, None);
    }

    #[test]
    fn a_thin_wall_on_a_base_is_found_and_located() {
        // Base 10 × 10 × 2 with a 0.8 mm wall at x ∈ [0, 0.8] rising to z = 10: the
        // wall's two 8 × 10 mm² faces are 0.8 thick; the base (2 mm) is not thin.
        let piece = Solid::cuboid(DVec3::new(10.0, 10.0, 2.0))
            .union(&Solid::cuboid(DVec3::new(0.8, 10.0, 10.0)))
            .to_mesh();
        let report = wall_thickness(&piece, 1.6, 20_000).unwrap();
        assert!((report.min_found.unwrap() - 0.8).abs() < 1e-6);
        assert!(
            (report.thin_area - 160.0).abs() < 4.0,
            "{}",
            report.thin_area
        );
        let at = report.first_thin_at.unwrap();
        assert!(at.x < 0.8 + 1e-6 && at.z > 2.0 - 1e-6, "{at}");
        // Deterministic: the same report twice.
        assert_eq!(report, wall_thickness(&piece, 1.6, 20_000).unwrap());
    }

    #[test]
    fn edges_are_not_walls_but_sharp_wedges_are() {
        // A quarter cylinder (radius 2) on a block: near where its arc meets the
        // block's face, inward rays from that face leave through the arc within
        // 0.8 mm, but the arc there faces sideways: no wall.
        let block = Solid::cuboid(DVec3::new(10.0, 10.0, 10.0));
        let quarter = Solid::cylinder(2.0, 2.0, 10.0, 64)
            .intersection(&Solid::cuboid(DVec3::new(2.0, 2.0, 10.0)))
            .translate(DVec3::new(10.0, 0.0, 0.0));
        let flanged = block.union(&quarter).to_mesh();
        let report = wall_thickness(&flanged, 0.8, 20_000).unwrap();
        assert_eq!(report.thin_area, 0.0, "{report:?}");
        // A 20° wedge (a fin) is thin near its edge, over the length where its
        // width is under 0.8 mm: 0.8 / (2 tan 10°) = 2.27 mm of each 10 mm face.
        let fin = Mesh::new(
            vec![
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(10.0, -10.0 * 10f64.to_radians().tan(), 0.0),
                DVec3::new(10.0, 10.0 * 10f64.to_radians().tan(), 0.0),
                DVec3::new(0.0, 0.0, 5.0),
                DVec3::new(10.0, -10.0 * 10f64.to_radians().tan(), 5.0),
                DVec3::new(10.0, 10.0 * 10f64.to_radians().tan(), 5.0),
            ],
            vec![
                [0, 2, 1],
                [3, 4, 5],
                [0, 1, 4],
                [0, 4, 3],
                [1, 2, 5],
                [1, 5, 4],
                [2, 0, 3],
                [2, 3, 5],
            ],
        );
        assert!(fin.signed_volume() > 0.0);
        let report = wall_thickness(&fin, 0.8, 50_000).unwrap();
        let side = 5.0 * 10.0 / 10f64.to_radians().cos();
        let expected = 2.0 * 5.0 * 2.27 / 10f64.to_radians().cos();
        assert!(
            (report.thin_area - expected).abs() < 0.05 * expected,
            "{} against {expected} (sides {side})",
            report.thin_area
        );
    }

    /// A picket's pointed top: a ridge of apex 2·atan(1.5 / 3) ≈ 53° on a 3 mm
    /// square post. It prints, blunted by less than a wall's width at the ridge, so
    /// none of it is a thin wall (with the old 60° bound, the band along the ridge
    /// was: 1.7 % of a picket piece, and the kit failed).
    #[test]
    fn a_pointed_picket_top_is_not_a_thin_wall() {
        let post = Solid::cuboid(DVec3::new(3.0, 3.0, 6.0));
        let top = Mesh::new(
            vec![
                DVec3::new(0.0, 0.0, 6.0),
                DVec3::new(3.0, 0.0, 6.0),
                DVec3::new(1.5, 0.0, 9.0),
                DVec3::new(0.0, 3.0, 6.0),
                DVec3::new(3.0, 3.0, 6.0),
                DVec3::new(1.5, 3.0, 9.0),
            ],
            vec![
                [0, 1, 2],
                [3, 5, 4],
                [0, 4, 1],
                [0, 3, 4],
                [1, 5, 2],
                [1, 4, 5],
                [2, 3, 0],
                [2, 5, 3],
            ],
        );
        assert!(top.signed_volume() > 0.0);
        let picket = post.union(&Solid::from_mesh(&top).unwrap());
        let report = wall_thickness(&picket.to_mesh(), 0.8, 50_000).unwrap();
        assert_eq!(report.thin_area, 0.0, "{report:?}");
        // The same picket 0.7 mm thick is a thin wall over its two broad faces.
        let thin = picket.scale(DVec3::new(1.0, 0.7 / 3.0, 1.0)).to_mesh();
        let report = wall_thickness(&thin, 0.8, 50_000).unwrap();
        assert!(report.thin_fraction > 0.5, "{report:?}");
    }

    #[test]
    fn bad_parameters_and_open_surfaces() {
        let cube = Solid::cuboid(DVec3::ONE).to_mesh();
        assert!(matches!(
            wall_thickness(&cube, 0.0, 10),
            Err(CheckError::NotPositive { .. })
        ));
        let single = Mesh::new(vec![DVec3::ZERO, DVec3::X, DVec3::Y], vec![[0, 1, 2]]);
        let report = wall_thickness(&single, 1.0, 10).unwrap();
        assert_eq!(report.min_found, None);
        assert_eq!(report.thin_area, 0.0);
    }
}
