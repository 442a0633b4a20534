//! Corner contexts: the surface inside the ball of radius 2r around a corner
//! (DESIGN.md, "Symmetry"), described by the directions at the corner (incident
//! feature lines, incident region normals) and by deterministic samples used to
//! verify candidate motions.

use glam::DVec3;
use rustc_hash::FxHashMap;
use std::sync::OnceLock;

use crate::features::Features;
use crate::mesh::Mesh;
use crate::mesh::bvh::{Bvh, closest_point_on_triangle};
use crate::mesh::grid::SurfaceGrid;

/// A point on the surface; area samples carry the normal of their planar region,
/// points on feature lines and mesh vertices do not (their normal is ambiguous).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub point: DVec3,
    pub normal: Option<DVec3>,
}

/// What the symmetry stage knows about one corner.
#[derive(Debug, Clone)]
pub struct CornerContext {
    pub position: DVec3,
    /// Unit directions of the feature lines leaving the corner.
    pub line_directions: Vec<DVec3>,
    /// Unit normals of the planar regions touching the corner.
    pub region_normals: Vec<DVec3>,
    /// The offsets d of those regions' planes n · x = d (fitted over whole regions);
    /// empty where the planes are not known.
    pub region_offsets: Vec<f64>,
}

impl CornerContext {
    /// Where the corner's region planes meet, nearest the vertex (least squares;
    /// along directions the planes leave free it stays at the vertex). The planes
    /// are fitted over whole regions, so under noise below ε this is steadier than
    /// the vertex; a refined motion pins it ([`super::verify::find_match`]). The
    /// vertex itself when the planes are unknown or meet more than `reach` from it.
    pub fn fitted_position(&self, reach: f64) -> DVec3 {
        use glam::DMat3;
        if self.region_offsets.len() != self.region_normals.len() {
            return self.position;
        }
        let mut normal_matrix = DMat3::ZERO;
        let mut rhs = DVec3::ZERO;
        for (&n, &d) in self.region_normals.iter().zip(&self.region_offsets) {
            normal_matrix += DMat3::from_cols(n * n.x, n * n.y, n * n.z);
            rhs += n * (d - n.dot(self.position));
        }
        // A weak pull towards the vertex fixes the directions no plane constrains.
        let regular = normal_matrix + DMat3::from_diagonal(DVec3::splat(1e-6));
        let shift = regular.inverse() * rhs;
        if shift.is_finite() && shift.length() <= reach {
            self.position + shift
        } else {
            self.position
        }
    }
}

/// Shared, read-only geometry for context queries.
pub struct ContextGeometry<'a> {
    pub mesh: &'a Mesh,
    pub features: &'a Features,
    pub bvh: Bvh,
    /// Per triangle, the normal of its planar region (steadier than the triangle's
    /// own normal for thin triangles).
    pub triangle_normals: Vec<DVec3>,
    /// Triangles around each vertex: `vertex_triangles[vertex_start[v]..vertex_start[v+1]]`.
    vertex_start: Vec<u32>,
    vertex_triangles: Vec<u32>,
    /// Feature lines by grid cell (each line in every cell it passes, padded by one),
    /// so a context visits only the lines near it.
    line_cell: f64,
    line_cells: FxHashMap<[i64; 3], Vec<u32>>,
    /// Triangles by grid cell for the verification's point queries, built on the
    /// first query at that query's radius (ε).
    surface_grid: OnceLock<SurfaceGrid>,
}

fn cell_of(p: DVec3, cell: f64) -> [i64; 3] {
    let q = (p / cell).floor();
    [q.x as i64, q.y as i64, q.z as i64]
}

impl<'a> ContextGeometry<'a> {
    /// The surface grid, built on the first call at that call's radius; `None` when
    /// `radius` is larger than the grid was built for (callers use the BVH then).
    fn grid_for(&self, radius: f64) -> Option<&SurfaceGrid> {
        let grid = self
            .surface_grid
            .get_or_init(|| SurfaceGrid::new(self.mesh, radius, 0.0));
        (radius <= grid.radius()).then_some(grid)
    }

    /// The distance from `p` to the nearest triangle within `radius` that passes
    /// `filter`, if any — but a caller that only needs to know whether that distance
    /// exceeds `enough` gets the first passing triangle at or within `enough` instead
    /// of the nearest (a maximum of such minima, as the replacement matcher takes, is
    /// unchanged by that, and most points lie on the surface). From the grid when it
    /// was built for at least `radius` (see [`Self::triangle_within`]), else from the
    /// BVH.
    pub fn nearest_within(
        &self,
        p: DVec3,
        radius: f64,
        enough: f64,
        filter: impl Fn(u32) -> bool,
    ) -> Option<f64> {
        let r2 = radius * radius;
        let enough2 = enough * enough;
        let best2 = if let Some(grid) = self.grid_for(radius) {
            let mut best2 = f64::INFINITY;
            for &t in grid.near(p) {
                if !filter(t) {
                    continue;
                }
                let [a, b, c] = self.mesh.corners(t as usize);
                let d2 = closest_point_on_triangle(p, a, b, c).distance_squared(p);
                if d2 <= r2 && d2 < best2 {
                    best2 = d2;
                    if d2 <= enough2 {
                        // Reported as `enough` itself, so the caller's maximum
                        // stays bit for bit what the nearest would give.
                        return Some(enough);
                    }
                }
            }
            best2
        } else {
            self.bvh
                .triangles_within(self.mesh, p, radius)
                .into_iter()
                .filter(|&(t, _)| filter(t))
                .map(|(_, c)| c.distance_squared(p))
                .fold(f64::INFINITY, f64::min)
        };
        best2.is_finite().then(|| best2.sqrt())
    }

    /// The first triangle (ascending) within `radius` of `p` that passes `filter`,
    /// a cheap pure test that runs before the distance. The answer is the BVH's, from
    /// a grid built for the first radius asked (the verification always asks at ε); a
    /// larger radius falls back to the BVH.
    pub fn triangle_within(
        &self,
        p: DVec3,
        radius: f64,
        filter: impl Fn(u32) -> bool,
    ) -> Option<u32> {
        let r2 = radius * radius;
        let close = |t: u32| {
            let [a, b, c] = self.mesh.corners(t as usize);
            closest_point_on_triangle(p, a, b, c).distance_squared(p) <= r2
        };
        if let Some(grid) = self.grid_for(radius) {
            grid.near(p)
                .iter()
                .copied()
                .find(|&t| filter(t) && close(t))
        } else {
            let mut found = None;
            self.bvh.any_within(self.mesh, p, radius, |t| {
                let ok = filter(t);
                if ok {
                    found = Some(t);
                }
                ok
            });
            found
        }
    }

    pub fn new(mesh: &'a Mesh, features: &'a Features) -> ContextGeometry<'a> {
        let triangle_normals = features
            .region_of_triangle
            .iter()
            .map(|&r| features.regions[r as usize].normal)
            .collect();
        let mut vertex_start = vec![0u32; mesh.positions.len() + 1];
        for tri in &mesh.triangles {
            for &v in tri {
                vertex_start[v as usize + 1] += 1;
            }
        }
        for v in 0..mesh.positions.len() {
            vertex_start[v + 1] += vertex_start[v];
        }
        let mut fill = vertex_start.clone();
        let mut vertex_triangles = vec![0u32; vertex_start[mesh.positions.len()] as usize];
        for (t, tri) in mesh.triangles.iter().enumerate() {
            for &v in tri {
                vertex_triangles[fill[v as usize] as usize] = t as u32;
                fill[v as usize] += 1;
            }
        }
        // Cells of 1/64 of the model's size: a context of 2r (4 % of the diagonal by
        // default) then looks at a few hundred cells, each holding a few lines.
        let line_cell = (mesh.bounding_box().map(|b| b.diagonal()).unwrap_or(1.0) / 64.0)
            .max(f64::MIN_POSITIVE);
        let mut line_cells: FxHashMap<[i64; 3], Vec<u32>> = FxHashMap::default();
        for (index, line) in features.lines.iter().enumerate() {
            let steps = (line.length / (0.5 * line_cell)).ceil().max(1.0) as usize;
            let mut cells: Vec<[i64; 3]> = Vec::new();
            for k in 0..=steps {
                let c = cell_of(
                    line.start + (line.end - line.start) * (k as f64 / steps as f64),
                    line_cell,
                );
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            cells.push([c[0] + dx, c[1] + dy, c[2] + dz]);
                        }
                    }
                }
            }
            cells.sort_unstable();
            cells.dedup();
            for c in cells {
                line_cells.entry(c).or_default().push(index as u32);
            }
        }
        ContextGeometry {
            mesh,
            features,
            bvh: Bvh::new(mesh),
            surface_grid: OnceLock::new(),
            triangle_normals,
            vertex_start,
            vertex_triangles,
            line_cell,
            line_cells,
        }
    }

    pub fn triangles_at_vertex(&self, v: u32) -> &[u32] {
        &self.vertex_triangles
            [self.vertex_start[v as usize] as usize..self.vertex_start[v as usize + 1] as usize]
    }

    /// Directions and normals at corner `index` of the features.
    pub fn corner_context(&self, index: usize) -> CornerContext {
        let corner = &self.features.corners[index];
        let mut line_directions = Vec::new();
        for &l in &corner.lines {
            let line = &self.features.lines[l as usize];
            let first = line.vertices.first() == Some(&corner.vertex);
            let last = line.vertices.last() == Some(&corner.vertex);
            // Directions from the line's end points, which are exact, rather than
            // from the neighbouring mesh vertex.
            if !last {
                line_directions.push(line.direction);
            }
            if !first {
                line_directions.push(-line.direction);
            }
        }
        let mut regions: Vec<u32> = self
            .triangles_at_vertex(corner.vertex)
            .iter()
            .map(|&t| self.features.region_of_triangle[t as usize])
            .collect();
        regions.sort_unstable();
        regions.dedup();
        let planes: Vec<(DVec3, f64)> = regions
            .iter()
            .map(|&r| {
                let region = &self.features.regions[r as usize];
                (region.normal, region.offset)
            })
            .collect();
        CornerContext {
            position: corner.position,
            line_directions,
            region_normals: planes.iter().map(|&(n, _)| n).collect(),
            region_offsets: planes.iter().map(|&(_, d)| d).collect(),
        }
    }

    /// Deterministic samples of the surface within `radius` of `center`, at about
    /// `spacing` apart: mesh vertices and feature-line points first (they reject wrong
    /// motions fastest), then a grid on every planar piece.
    pub fn samples(&self, center: DVec3, radius: f64, spacing: f64) -> Vec<Sample> {
        let mesh = self.mesh;
        let near = self.bvh.triangles_within(mesh, center, radius);
        let r2 = radius * radius;
        let mut points = Vec::new();
        let mut seen_vertices: Vec<u32> = Vec::new();
        for &(t, _) in &near {
            for &v in &mesh.triangles[t as usize] {
                if mesh.positions[v as usize].distance_squared(center) <= r2 {
                    seen_vertices.push(v);
                }
            }
        }
        seen_vertices.sort_unstable();
        seen_vertices.dedup();
        points.extend(seen_vertices.iter().map(|&v| Sample {
            point: mesh.positions[v as usize],
            normal: None,
        }));

        let (lo, hi) = (
            cell_of(center - DVec3::splat(radius), self.line_cell),
            cell_of(center + DVec3::splat(radius), self.line_cell),
        );
        let mut near_lines: Vec<u32> = Vec::new();
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    near_lines.extend(self.line_cells.get(&[x, y, z]).into_iter().flatten());
                }
            }
        }
        near_lines.sort_unstable();
        near_lines.dedup();
        for line in near_lines.iter().map(|&l| &self.features.lines[l as usize]) {
            // The part of the segment start + s·direction inside the ball.
            let offset = line.start - center;
            let b = offset.dot(line.direction);
            let c = offset.length_squared() - r2;
            let disc = b * b - c;
            if disc <= 0.0 {
                continue;
            }
            let root = disc.sqrt();
            let (lo, hi) = ((-b - root).max(0.0), (-b + root).min(line.length));
            if lo > hi {
                continue;
            }
            let first = (lo / spacing).ceil() as i64;
            let last = (hi / spacing).floor() as i64;
            for k in first..=last {
                points.push(Sample {
                    point: line.start + line.direction * (k as f64 * spacing),
                    normal: None,
                });
            }
        }

        let mut area = Vec::new();
        for &(t, _) in &near {
            let n = self.triangle_normals[t as usize];
            if n == DVec3::ZERO {
                continue;
            }
            let [a, b, c] = mesh.corners(t as usize);
            let d = n.dot(center - a);
            let rho2 = r2 - d * d;
            if rho2 <= 0.0 {
                continue;
            }
            let rho = rho2.sqrt();
            let origin = center - n * d;
            let (u, v) = plane_basis(n);
            let to2 = |p: DVec3| ((p - origin).dot(u), (p - origin).dot(v));
            let (pa, pb, pc) = (to2(a), to2(b), to2(c));
            let min_x = pa.0.min(pb.0).min(pc.0).max(-rho);
            let max_x = pa.0.max(pb.0).max(pc.0).min(rho);
            let min_y = pa.1.min(pb.1).min(pc.1).max(-rho);
            let max_y = pa.1.max(pb.1).max(pc.1).min(rho);
            if min_x > max_x || min_y > max_y {
                continue;
            }
            let area2 = cross2(pa, pb, pc);
            if area2.abs() < 1e-300 {
                continue;
            }
            for i in (min_x / spacing).ceil() as i64..=(max_x / spacing).floor() as i64 {
                for j in (min_y / spacing).ceil() as i64..=(max_y / spacing).floor() as i64 {
                    let p = (i as f64 * spacing, j as f64 * spacing);
                    if p.0 * p.0 + p.1 * p.1 > rho2 {
                        continue;
                    }
                    let (w0, w1, w2) = (cross2(pb, pc, p), cross2(pc, pa, p), cross2(pa, pb, p));
                    let inside = if area2 > 0.0 {
                        w0 >= 0.0 && w1 >= 0.0 && w2 >= 0.0
                    } else {
                        w0 <= 0.0 && w1 <= 0.0 && w2 <= 0.0
                    };
                    if inside {
                        area.push(Sample {
                            point: origin + u * p.0 + v * p.1,
                            normal: Some(n),
                        });
                    }
                }
            }
        }
        points.extend(area);
        points
    }
}

fn cross2(a: (f64, f64), b: (f64, f64), p: (f64, f64)) -> f64 {
    (b.0 - a.0) * (p.1 - a.1) - (b.1 - a.1) * (p.0 - a.0)
}

/// A fixed orthonormal basis of the plane with normal `n`.
pub fn plane_basis(n: DVec3) -> (DVec3, DVec3) {
    let a = n.abs();
    let axis = if a.x <= a.y && a.x <= a.z {
        DVec3::X
    } else if a.y <= a.z {
        DVec3::Y
    } else {
        DVec3::Z
    };
    let u = n.cross(axis).normalize();
    (u, n.cross(u))
}
