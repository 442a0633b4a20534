//! Stage 2, features: planar regions, straight feature lines and corners, exactly as
//! DESIGN.md ("Features") defines them. These are the discrete elements of the
//! paper's Sec. 5 (corners, edges, planar regions) from which r-symmetry is analysed.
//!
//! Everything here depends on the surface only, never on how it is triangulated,
//! ordered or placed: planar regions are grown across edges between coplanar
//! triangles, feature edges are region boundaries, and collinear feature edges are
//! chained into maximal lines, so extra vertices or triangles inside a region or along
//! a line change nothing.

mod corners;
mod lines;
mod regions;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::config::Tolerances;
use crate::mesh::Mesh;
use crate::mesh::topology::edge_uses;

pub use corners::find_corners;
pub use lines::find_lines;
pub use regions::find_regions;

/// A maximal edge-connected set of coplanar triangles.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PlanarRegion {
    /// Outward unit normal (area-weighted mean of the triangles').
    pub normal: DVec3,
    /// Plane offset: points p of the region satisfy normal · p = offset (within ε).
    pub offset: f64,
    pub area: f64,
    pub triangles: Vec<u32>,
}

/// One mesh edge of a feature line, with the regions on either side.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LineEdge {
    /// Mesh vertices at the ends of the edge, in the line's direction.
    pub vertices: [u32; 2],
    /// The two regions the edge separates, lower index first.
    pub regions: [u32; 2],
}

/// A maximal chain of collinear feature edges.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FeatureLine {
    pub start: DVec3,
    pub end: DVec3,
    /// Unit direction from start to end.
    pub direction: DVec3,
    pub length: f64,
    /// Mesh vertices along the line, start to end.
    pub vertices: Vec<u32>,
    pub edges: Vec<LineEdge>,
}

/// Why a point is a corner (DESIGN.md: where the surface stops being a straight
/// extrusion). A corner can have several reasons at once.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct CornerKind {
    /// A straight feature line ends here.
    pub line_end: bool,
    /// Two or more non-collinear lines pass through here.
    pub crossing: bool,
    /// The regions on either side of a line change here (T-junction).
    pub t_junction: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Corner {
    pub position: DVec3,
    /// The mesh vertex at the corner.
    pub vertex: u32,
    pub kind: CornerKind,
    /// Lines that end at or pass through this corner, by index.
    pub lines: Vec<u32>,
}

/// All features of a model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Features {
    pub regions: Vec<PlanarRegion>,
    /// Region index of every triangle.
    pub region_of_triangle: Vec<u32>,
    pub lines: Vec<FeatureLine>,
    pub corners: Vec<Corner>,
}

impl Features {
    /// Region areas sorted ascending: a triangulation-invariant fingerprint.
    pub fn sorted_region_areas(&self) -> Vec<f64> {
        let mut areas: Vec<f64> = self.regions.iter().map(|r| r.area).collect();
        areas.sort_by(f64::total_cmp);
        areas
    }

    pub fn count_corners(&self, pick: impl Fn(&CornerKind) -> bool) -> usize {
        self.corners.iter().filter(|c| pick(&c.kind)).count()
    }
}

/// Compute the features of a closed, welded mesh (a [`crate::mesh::Model`]'s mesh).
pub fn extract(mesh: &Mesh, tolerances: &Tolerances) -> Features {
    let edges = edge_uses(mesh);
    let (regions, region_of_triangle, surface_of_region) = find_regions(mesh, &edges, tolerances);
    let lines = find_lines(
        mesh,
        &edges,
        &region_of_triangle,
        &surface_of_region,
        tolerances,
    );
    let corners = find_corners(mesh, &lines, &surface_of_region);
    Features {
        regions,
        region_of_triangle,
        lines,
        corners,
    }
}

#[cfg(test)]
mod tests {
    use glam::DVec3;

    use super::*;
    use crate::csg::Solid;
    use crate::mesh::{LoadOptions, model_from_mesh};

    fn features_of(solid: &Solid) -> Features {
        let model = model_from_mesh(solid.to_mesh(), &LoadOptions::default()).expect("valid solid");
        extract(&model.mesh, &model.tolerances)
    }

    fn counts(f: &Features) -> (usize, usize, usize) {
        (f.regions.len(), f.lines.len(), f.corners.len())
    }

    #[test]
    fn box_has_six_regions_twelve_lines_eight_corners() {
        let f = features_of(&Solid::cuboid(DVec3::new(10.0, 6.0, 3.0)));
        assert_eq!(counts(&f), (6, 12, 8));
        assert!(f.lines.iter().all(|l| !l.edges.is_empty()));
        let total: f64 = f.regions.iter().map(|r| r.area).sum();
        assert!((total - 2.0 * (60.0 + 30.0 + 18.0)).abs() < 1e-6);
    }

    #[test]
    fn recessed_window_adds_five_regions_twelve_lines_eight_corners() {
        let wall = Solid::cuboid(DVec3::new(20.0, 4.0, 20.0));
        let window = Solid::box_between(DVec3::new(5.0, -1.0, 5.0), DVec3::new(12.0, 1.5, 14.0));
        let f = features_of(&wall.difference(&window));
        assert_eq!(counts(&f), (11, 24, 16));
    }

    #[test]
    fn l_profile_extrusion() {
        let a = Solid::cuboid(DVec3::new(10.0, 10.0, 5.0));
        let b = Solid::cuboid(DVec3::new(10.0, 4.0, 10.0));
        let f = features_of(&a.union(&b));
        // Two L-shaped end faces and six rectangles; 6 profile corners on each end.
        assert_eq!(counts(&f), (8, 18, 12));
    }

    #[test]
    fn block_on_block_flush_front_merges_front_faces() {
        let a = Solid::cuboid(DVec3::new(10.0, 10.0, 5.0));
        let b = Solid::box_between(DVec3::new(3.0, 0.0, 5.0), DVec3::new(7.0, 4.0, 10.0));
        let f = features_of(&a.union(&b));
        // Regions: A's 5 faces other than top... front is shared (T-shaped).
        // front, back(A), left(A), right(A), bottom, top(A, with B's footprint cut out),
        // B: back, left, right, top  => 10.
        assert_eq!(f.regions.len(), 10);
        // Corners: A's 8 box corners, B's 4 top corners, B's 4 footprint corners.
        assert_eq!(f.corners.len(), 16);
    }
}
