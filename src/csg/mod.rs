//! Solid modelling through the Manifold library (crate `manifold-rs`).
//!
//! The rest of tilekit sees only [`Solid`] and our own [`Mesh`]; the binding stays in
//! this file. Manifold guarantees closed, oriented 2-manifold results for booleans,
//! which is why the paper's Sec. 7 complaint about CSG robustness is answered here by
//! the choice of library rather than by code of ours.

use glam::{DVec2, DVec3};
use manifold_rs::Manifold;
use thiserror::Error;

use crate::mesh::Mesh;
use crate::symmetry::RigidMotion;

#[derive(Debug, Error)]
pub enum CsgError {
    #[error(
        "Manifold refused the mesh ({triangles} triangles) as not a closed, oriented 2-manifold"
    )]
    NotManifold { triangles: usize },
    #[error("mesh has {vertices} vertices; Manifold takes at most {max}")]
    TooLarge { vertices: usize, max: usize },
}

/// Every call into Manifold holds this lock. Manifold numbers its meshes from one
/// process-wide counter and reads it more than once in an operation (combining
/// disjoint parts offsets each part's numbers by `part × counter`, read once for the
/// triangles and again for their relations), so an operation running while another
/// thread makes meshes mixes the numbers up, and which edges it then merges changes:
/// the same kit came out with exact pieces 0.01–10 mm³ apart from run to run when
/// two threads cut at once. One call at a time, the results depend on the inputs
/// only.
static MANIFOLD: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Run `call` (one call into Manifold) under [`MANIFOLD`]. A panic elsewhere while
/// the lock was held leaves no Manifold state half-changed that the lock guards (it
/// guards the order of calls, not data), so a poisoned lock is taken as it is.
fn manifold<T>(call: impl FnOnce() -> T) -> T {
    let _one_at_a_time = MANIFOLD
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner);
    call()
}

/// A closed solid held by Manifold.
pub struct Solid {
    inner: Manifold,
}

impl std::fmt::Debug for Solid {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Solid")
            .field("empty", &self.is_empty())
            .finish()
    }
}

impl Clone for Solid {
    fn clone(&self) -> Self {
        // Manifold shares geometry internally; a zero translation is a cheap copy.
        Solid {
            inner: manifold(|| self.inner.translate(0.0, 0.0, 0.0)),
        }
    }
}

impl Solid {
    pub fn empty() -> Solid {
        Solid {
            inner: manifold(Manifold::empty),
        }
    }

    /// Box with one corner at the origin and the opposite one at `size`.
    pub fn cuboid(size: DVec3) -> Solid {
        Solid {
            inner: manifold(|| Manifold::cube(size.x, size.y, size.z)),
        }
    }

    /// Box spanning `min`..`max`.
    pub fn box_between(min: DVec3, max: DVec3) -> Solid {
        Solid::cuboid(max - min).translate(min)
    }

    /// Prism (or frustum) along +z from z = 0 to `height` over a regular `segments`-gon
    /// whose first vertex lies on +x.
    pub fn cylinder(radius_low: f64, radius_high: f64, height: f64, segments: u32) -> Solid {
        Solid {
            inner: manifold(|| {
                Manifold::cylinder(radius_low, radius_high, height, segments.max(3))
            }),
        }
    }

    pub fn sphere(radius: f64, segments: u32) -> Solid {
        Solid {
            inner: manifold(|| Manifold::sphere(radius, segments.max(4))),
        }
    }

    /// Extrude polygons in the xy plane (outer boundaries counter-clockwise, holes
    /// clockwise) along +z by `height`.
    pub fn extrude(polygons: &[Vec<DVec2>], height: f64) -> Solid {
        let flat: Vec<Vec<f64>> = polygons
            .iter()
            .map(|poly| poly.iter().flat_map(|p| [p.x, p.y]).collect())
            .collect();
        let slices: Vec<&[f64]> = flat.iter().map(|v| v.as_slice()).collect();
        Solid {
            inner: manifold(|| Manifold::extrude(&slices, height, 0, 0.0, 1.0, 1.0)),
        }
    }

    pub fn is_empty(&self) -> bool {
        manifold(|| self.inner.is_empty())
    }

    pub fn union(&self, other: &Solid) -> Solid {
        Solid {
            inner: manifold(|| self.inner.union(&other.inner)),
        }
    }

    pub fn intersection(&self, other: &Solid) -> Solid {
        Solid {
            inner: manifold(|| self.inner.intersection(&other.inner)),
        }
    }

    pub fn difference(&self, other: &Solid) -> Solid {
        Solid {
            inner: manifold(|| self.inner.difference(&other.inner)),
        }
    }

    /// This solid minus each of `others` in turn, every step evaluated, stopping
    /// once nothing is left. For a small solid and many large, overlapping ones
    /// (a piece and its neighbours' regions), this keeps every boolean small:
    /// uniting the others first meets all their mutual overlaps, and Manifold
    /// unites a lazy chain of differences on its own unless each step is forced.
    pub fn subtract_each(&self, others: impl IntoIterator<Item = Solid>) -> Solid {
        let mut left = self.clone();
        for other in others {
            if left.is_empty() {
                break;
            }
            left = left.difference(&other);
        }
        left
    }

    /// Union of many solids, combined pairwise so that each boolean stays small.
    pub fn union_all(solids: impl IntoIterator<Item = Solid>) -> Solid {
        let mut layer: Vec<Solid> = solids.into_iter().collect();
        if layer.is_empty() {
            return Solid::empty();
        }
        while layer.len() > 1 {
            let mut next = Vec::with_capacity(layer.len().div_ceil(2));
            let mut iter = layer.into_iter();
            while let Some(a) = iter.next() {
                match iter.next() {
                    Some(b) => next.push(a.union(&b)),
                    None => next.push(a),
                }
            }
            layer = next;
        }
        layer.pop().unwrap_or_else(Solid::empty)
    }

    /// Convex hull.
    pub fn hull(&self) -> Solid {
        Solid {
            inner: manifold(|| self.inner.hull()),
        }
    }

    pub fn translate(&self, offset: DVec3) -> Solid {
        Solid {
            inner: manifold(|| self.inner.translate(offset.x, offset.y, offset.z)),
        }
    }

    /// Rotate about the x, then y, then z axis through the origin, in degrees
    /// (Manifold's convention; multiples of 90° are exact).
    pub fn rotate_degrees(&self, angles: DVec3) -> Solid {
        Solid {
            inner: manifold(|| self.inner.rotate(angles.x, angles.y, angles.z)),
        }
    }

    pub fn scale(&self, factors: DVec3) -> Solid {
        Solid {
            inner: manifold(|| self.inner.scale(factors.x, factors.y, factors.z)),
        }
    }

    /// Keep the part on the side of the plane `normal · p ≥ offset`.
    ///
    /// An empty solid stays empty. (Manifold trims with a box made from the solid's
    /// bounding box, which for an empty solid is inverted: the trim then comes out
    /// *invalid*, and any boolean with an invalid operand is invalid too, so a
    /// piece minus such a trimmed nothing vanished.)
    pub fn trim_by_plane(&self, normal: DVec3, offset: f64) -> Solid {
        if self.is_empty() {
            return Solid::empty();
        }
        Solid {
            inner: manifold(|| {
                self.inner
                    .trim_by_plane(normal.x, normal.y, normal.z, offset)
            }),
        }
    }

    /// The solid moved by a rigid motion. Manifold's own rotation takes Euler angles;
    /// going through our f64 mesh applies the exact matrix instead.
    pub fn transformed(&self, motion: &RigidMotion) -> Solid {
        if self.is_empty() {
            return Solid::empty();
        }
        let mesh = self
            .to_mesh()
            .transformed(motion.rotation, motion.translation);
        // A rigid motion keeps the topology Manifold already accepted.
        Solid::from_mesh(&mesh).unwrap_or_else(|_| Solid::empty())
    }

    /// Enclosed volume, mm³.
    pub fn volume(&self) -> f64 {
        self.to_mesh().signed_volume()
    }

    /// The cross-section by the plane z = `height`: closed polygons, outer ones
    /// counter-clockwise and holes clockwise (Manifold's convention).
    pub fn slice(&self, height: f64) -> Vec<Vec<DVec2>> {
        let polygons = manifold(|| self.inner.slice(height));
        (0..polygons.size())
            .map(|i| {
                polygons
                    .get_as_slice(i)
                    .chunks_exact(2)
                    .map(|p| DVec2::new(p[0], p[1]))
                    .collect()
            })
            .collect()
    }

    /// The solid's boundary as our mesh type (shared vertices, outward triangles).
    pub fn to_mesh(&self) -> Mesh {
        let mesh = manifold(|| self.inner.to_mesh());
        let stride = mesh.num_props().max(3) as usize;
        let positions = mesh
            .vertices()
            .chunks_exact(stride)
            .map(|v| DVec3::new(v[0] as f64, v[1] as f64, v[2] as f64))
            .collect();
        let triangles = mesh
            .indices()
            .chunks_exact(3)
            .map(|t| [t[0], t[1], t[2]])
            .collect();
        Mesh {
            positions,
            triangles,
        }
    }

    /// Hand a closed, oriented mesh to Manifold. Manifold stores single precision.
    pub fn from_mesh(mesh: &Mesh) -> Result<Solid, CsgError> {
        let max = u32::MAX as usize / 3;
        if mesh.positions.len() > max {
            return Err(CsgError::TooLarge {
                vertices: mesh.positions.len(),
                max,
            });
        }
        let vertices: Vec<f32> = mesh
            .positions
            .iter()
            .flat_map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect();
        let indices: Vec<u32> = mesh.triangles.iter().flatten().copied().collect();
        let inner = manifold(|| manifold_rs::Mesh::new(&vertices, &indices).to_manifold());
        if manifold(|| inner.is_empty()) && !mesh.triangles.is_empty() {
            return Err(CsgError::NotManifold {
                triangles: mesh.triangles.len(),
            });
        }
        Ok(Solid { inner })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trimming_nothing_leaves_a_nothing_that_subtracts_nothing() {
        let cube = Solid::box_between(DVec3::ZERO, DVec3::ONE);
        let nothing = cube.trim_by_plane(DVec3::X, 5.0);
        assert!(nothing.is_empty());
        // Trimmed again, it must stay a valid empty solid: an invalid one made
        // every boolean it took part in come out empty.
        let still_nothing = nothing.trim_by_plane(DVec3::Z, 0.5);
        assert!(still_nothing.is_empty());
        let left = cube.difference(&still_nothing);
        assert!((left.volume() - 1.0).abs() < 1e-9, "{}", left.volume());
        let joined = cube.union(&still_nothing);
        assert!((joined.volume() - 1.0).abs() < 1e-9, "{}", joined.volume());
    }
}
