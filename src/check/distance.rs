//! Hausdorff distance between two surfaces: how far apart two pieces that should be
//! congruent really are (DESIGN.md, "Checks", congruence of instances).

use glam::DVec3;

use super::CheckError;
use super::sampling::surface_samples;
use crate::mesh::Mesh;
use crate::mesh::bvh::Bvh;

/// Symmetric Hausdorff distance estimate between the surfaces of `a` and `b`: every
/// vertex plus about `samples` area-proportional points of each surface, each measured
/// to the other surface exactly, and the largest of both directions. A lower bound of
/// the true distance that tightens with `samples`; exact when the farthest point is a
/// vertex.
pub fn hausdorff(a: &Mesh, b: &Mesh, samples: usize) -> Result<f64, CheckError> {
    if a.is_empty() || b.is_empty() {
        return Err(CheckError::EmptyMesh);
    }
    Ok(directed_hausdorff(a, b, samples).max(directed_hausdorff(b, a, samples)))
}

/// Largest distance from a point of `from` to the surface of `to`.
fn directed_hausdorff(from: &Mesh, to: &Mesh, samples: usize) -> f64 {
    let bvh = Bvh::new(to);
    let used_vertices = from.used_positions();
    let sample_points = surface_samples(from, samples).into_iter().map(|s| s.point);
    used_vertices
        .chain(sample_points)
        .map(|p| distance_to_surface(&bvh, to, p))
        .fold(0.0, f64::max)
}

/// Exact distance from `p` to the surface of a non-empty `mesh`.
fn distance_to_surface(bvh: &Bvh, mesh: &Mesh, p: DVec3) -> f64 {
    bvh.nearest(mesh, p).map_or(f64::INFINITY, |(_, d)| d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csg::Solid;

    fn unit_cube() -> Mesh {
        Solid::cuboid(DVec3::ONE).to_mesh()
    }

    /// The same surface with every triangle split in four at its edge midpoints.
    fn refined(mesh: &Mesh) -> Mesh {
        let mut out = Mesh::default();
        for t in 0..mesh.triangles.len() {
            let [a, b, c] = mesh.corners(t);
            let (ab, bc, ca) = ((a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5);
            for tri in [[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]] {
                let base = out.positions.len() as u32;
                out.positions.extend(tri);
                out.triangles.push([base, base + 1, base + 2]);
            }
        }
        out
    }

    #[test]
    fn a_moved_cube_is_as_far_as_it_moved() {
        let cube = unit_cube();
        let moved = cube.translated(DVec3::new(0.1, 0.0, 0.0));
        let d = hausdorff(&cube, &moved, 1000).unwrap();
        assert!((d - 0.1).abs() < 1e-9, "{d}");
        // Diagonal move (0.1, 0.1, 0): the corner (0, 0, z) is 0.1·√2 from the copy.
        let diagonal = cube.translated(DVec3::new(0.1, 0.1, 0.0));
        let d = hausdorff(&cube, &diagonal, 1000).unwrap();
        assert!((d - 0.1 * 2f64.sqrt()).abs() < 1e-9, "{d}");
    }

    #[test]
    fn a_retriangulated_copy_is_at_distance_zero() {
        let cube = unit_cube();
        let d = hausdorff(&cube, &refined(&refined(&cube)), 1000).unwrap();
        assert!(d < 1e-12, "{d}");
    }

    #[test]
    fn a_bump_counts_its_height_in_one_direction_only() {
        let cube = Solid::cuboid(DVec3::ONE);
        let bump = Solid::box_between(DVec3::new(0.4, 0.4, 0.9), DVec3::new(0.6, 0.6, 1.3));
        let bumped = cube.union(&bump).to_mesh();
        let plain = cube.to_mesh();
        let d = hausdorff(&plain, &bumped, 2000).unwrap();
        // The bump's top is 0.3 above the cube's top.
        assert!((d - 0.3).abs() < 1e-6, "{d}");
        // The other direction alone: the hidden patch under the bump is at most 0.1
        // from the bump's sides (exactly 0.1 only at its centre, which the samples
        // approach but need not hit: the estimate is a lower bound).
        let back = directed_hausdorff(&plain, &bumped, 2000);
        assert!(back <= 0.1 + 1e-6 && back > 0.05, "{back}");
    }

    #[test]
    fn empty_meshes_are_an_error() {
        assert_eq!(
            hausdorff(&Mesh::default(), &unit_cube(), 10),
            Err(CheckError::EmptyMesh)
        );
    }
}
