//! Which cut solids are the same printed piece: grouping by a rigid motion verified on
//! the surfaces (Hausdorff distance within a tolerance).
//!
//! Rigid pieces get their motion from the grammar (member poses). Slippable pieces and
//! the cells of `--pieces cuts` have none, so candidate motions come from each solid's
//! surface frame: the principal axes of its area second moment (triangulation
//! independent), tried under the 24 rotations of the cube group, and the world axes
//! under the same rotations (for axis-aligned models whose pieces have degenerate
//! principal axes, such as square bars).

use glam::{DMat3, DVec3};

use crate::check::hausdorff;
use crate::mesh::Mesh;
use crate::symmetry::RigidMotion;

/// Samples per surface for the distance estimate.
pub const HAUSDORFF_SAMPLES: usize = 600;

/// A cheap description of a solid to bucket candidates before any distance test.
#[derive(Debug, Clone)]
pub struct Signature {
    pub volume: f64,
    pub area: f64,
    pub centroid: DVec3,
    /// Principal axes of the area second moment about the centroid (columns), and
    /// the moments, ascending.
    pub axes: DMat3,
    pub moments: DVec3,
}

impl Signature {
    pub fn of(mesh: &Mesh) -> Signature {
        let area = mesh.surface_area();
        let mut centroid = DVec3::ZERO;
        for t in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(t);
            centroid += (a + b + c) / 3.0 * mesh.triangle_area(t);
        }
        if area > 0.0 {
            centroid /= area;
        }
        // ∫ (p − c)(p − c)ᵀ dA over each triangle, exactly: A/12 (Σ vᵢvᵢᵀ + s sᵀ)
        // with vᵢ the corners relative to c and s their sum.
        let mut m = DMat3::ZERO;
        for t in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(t).map(|p| p - centroid);
            let s = a + b + c;
            let outer = |v: DVec3| DMat3::from_cols(v * v.x, v * v.y, v * v.z);
            m += (outer(a) + outer(b) + outer(c) + outer(s)) * (mesh.triangle_area(t) / 12.0);
        }
        let (moments, axes) = symmetric_eigen(m);
        Signature {
            volume: mesh.signed_volume(),
            area,
            centroid,
            axes,
            moments,
        }
    }

    /// Could the two be congruent, within relative tolerance `rel`?
    pub fn compatible(&self, other: &Signature, rel: f64) -> bool {
        let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= rel * scale.max(1e-9);
        let scale_m = self.moments.max_element().max(other.moments.max_element());
        close(self.volume, other.volume, self.volume.abs())
            && close(self.area, other.area, self.area)
            && (0..3).all(|i| close(self.moments[i], other.moments[i], scale_m))
    }
}

/// Eigenvalues (ascending) and eigenvectors (columns, right-handed) of a symmetric
/// 3×3 matrix, by Jacobi rotations.
pub fn symmetric_eigen(m: DMat3) -> (DVec3, DMat3) {
    let mut a = m.to_cols_array_2d();
    let mut v = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    for _ in 0..50 {
        let off = a[0][1].abs() + a[0][2].abs() + a[1][2].abs();
        let scale = a[0][0].abs() + a[1][1].abs() + a[2][2].abs();
        if off <= 1e-15 * scale.max(1e-300) {
            break;
        }
        for (p, q) in [(0, 1), (0, 2), (1, 2)] {
            if a[p][q].abs() < 1e-300 {
                continue;
            }
            let theta = (a[q][q] - a[p][p]) / (2.0 * a[p][q]);
            let t = theta.signum() / (theta.abs() + (theta * theta + 1.0).sqrt());
            let t = if theta == 0.0 { 1.0 } else { t };
            let c = 1.0 / (t * t + 1.0).sqrt();
            let s = t * c;
            // A ← Jᵀ A J, with J the rotation in the (p, q) plane.
            for row in a.iter_mut() {
                let (akp, akq) = (row[p], row[q]);
                row[p] = c * akp - s * akq;
                row[q] = s * akp + c * akq;
            }
            let (row_p, row_q) = (a[p], a[q]);
            for k in 0..3 {
                a[p][k] = c * row_p[k] - s * row_q[k];
                a[q][k] = s * row_p[k] + c * row_q[k];
            }
            for row in v.iter_mut() {
                let (vp, vq) = (row[p], row[q]);
                row[p] = c * vp - s * vq;
                row[q] = s * vp + c * vq;
            }
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| a[i][i].total_cmp(&a[j][j]));
    // `v` holds eigenvectors in its columns: v[row][col].
    let col = |j: usize| DVec3::new(v[0][j], v[1][j], v[2][j]);
    let x = col(order[0]);
    let y = col(order[1]);
    let z = x.cross(y);
    (
        DVec3::new(
            a[order[0]][order[0]],
            a[order[1]][order[1]],
            a[order[2]][order[2]],
        ),
        DMat3::from_cols(x, y, z),
    )
}

/// Candidate motions taking solid `a` onto solid `b`.
pub fn candidate_motions(a: &Signature, b: &Signature) -> Vec<RigidMotion> {
    let cube = crate::check::build_volume::axis_rotations();
    let mut out = Vec::with_capacity(48);
    for (fa, fb) in [(a.axes, b.axes), (DMat3::IDENTITY, DMat3::IDENTITY)] {
        for s in &cube {
            let rotation = fb * *s * fa.transpose();
            out.push(RigidMotion::mapping_point(rotation, a.centroid, b.centroid));
        }
    }
    out
}

/// A motion taking `a` onto `b` within `tolerance` (Hausdorff), if one of the
/// candidates does; tries `hint` first. Otherwise the smallest distance measured (if
/// any candidate got as far as a distance test), for the report.
pub fn find_motion(
    a: &Mesh,
    sa: &Signature,
    b: &Mesh,
    sb: &Signature,
    hint: Option<RigidMotion>,
    tolerance: f64,
) -> Result<(RigidMotion, f64), Option<f64>> {
    let mut candidates: Vec<RigidMotion> = hint.into_iter().collect();
    candidates.extend(candidate_motions(sa, sb));
    let Some(bb) = b.bounding_box() else {
        return Err(None);
    };
    let mut best: Option<f64> = None;
    for (k, motion) in candidates.into_iter().enumerate() {
        let is_hint = hint.is_some() && k == 0;
        // Cheap rejections (never for the hint, whose distance the report wants):
        // the moved centroid and box must land on the other's.
        if !is_hint && motion.apply(sa.centroid).distance(sb.centroid) > tolerance * 4.0 + 1e-9 {
            continue;
        }
        let moved = a.transformed(motion.rotation, motion.translation);
        let Some(mb) = moved.bounding_box() else {
            continue;
        };
        if !is_hint
            && (mb.min.distance(bb.min) > 2.0 * tolerance
                || mb.max.distance(bb.max) > 2.0 * tolerance)
        {
            continue;
        }
        let Ok(d) = hausdorff(&moved, b, HAUSDORFF_SAMPLES) else {
            continue;
        };
        if d <= tolerance {
            return Ok((motion, d));
        }
        best = Some(best.map_or(d, |x: f64| x.min(d)));
    }
    Err(best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csg::Solid;

    #[test]
    fn eigen_decomposition_reconstructs_the_matrix() {
        let m = DMat3::from_cols(
            DVec3::new(4.0, 1.0, 0.5),
            DVec3::new(1.0, 3.0, -0.2),
            DVec3::new(0.5, -0.2, 1.0),
        );
        let (values, vectors) = symmetric_eigen(m);
        assert!(values.x <= values.y && values.y <= values.z);
        let back = vectors * DMat3::from_diagonal(values) * vectors.transpose();
        for (x, y) in back.to_cols_array().iter().zip(m.to_cols_array()) {
            assert!((x - y).abs() < 1e-9);
        }
        assert!((vectors.determinant() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn finds_the_motion_between_a_solid_and_its_rotated_copy() {
        // Three arms of different lengths along x, y and z: no symmetry but the
        // identity, and chiral (its mirror image is no rotation of it).
        let l = Solid::box_between(DVec3::ZERO, DVec3::new(6.0, 1.0, 1.0))
            .union(&Solid::box_between(DVec3::ZERO, DVec3::new(1.0, 4.0, 1.0)))
            .union(&Solid::box_between(DVec3::ZERO, DVec3::new(1.0, 1.0, 2.5)))
            .to_mesh();
        let turn = RigidMotion::mapping_point(
            DMat3::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), 1.1),
            DVec3::ZERO,
            DVec3::new(30.0, -4.0, 7.0),
        );
        let moved = l.transformed(turn.rotation, turn.translation);
        let (sa, sb) = (Signature::of(&l), Signature::of(&moved));
        assert!(sa.compatible(&sb, 1e-6));
        let (motion, d) = find_motion(&l, &sa, &moved, &sb, None, 1e-3).expect("found");
        assert!(d < 1e-3);
        assert!(motion.same_rotation(&turn, 1e-6));
        // Its mirror image is not congruent.
        let mirror = l.transformed(
            DMat3::from_diagonal(DVec3::new(-1.0, 1.0, 1.0)),
            DVec3::ZERO,
        );
        let sm = Signature::of(&mirror);
        assert!(find_motion(&l, &sa, &mirror, &sm, None, 1e-3).is_err());
    }
}
