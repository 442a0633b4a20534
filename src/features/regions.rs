//! Planar regions: maximal edge-connected sets of triangles whose normals agree within
//! the normal tolerance and whose vertices lie within ε of one plane.

use glam::DVec3;

use super::PlanarRegion;
use crate::config::Tolerances;
use crate::mesh::Mesh;
use crate::mesh::topology::{EdgeUses, UnionFind};
use crate::mesh::validate::smallest_height;

/// Does triangle `b`'s vertex set lie on triangle `a`'s plane within ε?
fn on_plane(mesh: &Mesh, normal: DVec3, point: DVec3, b: usize, epsilon: f64) -> bool {
    mesh.corners(b)
        .iter()
        .all(|&p| normal.dot(p - point).abs() <= epsilon)
}

/// Group triangles into planar regions. Returns the regions and each triangle's
/// region index.
///
/// Triangles thinner than ε ("slivers", common along boolean seams) have normals too
/// noisy to compare: they never join two regions, but are attached afterwards to the
/// neighbouring region whose plane holds them and whose normal agrees best.
pub fn find_regions(
    mesh: &Mesh,
    edges: &EdgeUses,
    tolerances: &Tolerances,
) -> (Vec<PlanarRegion>, Vec<u32>) {
    let n = mesh.triangles.len();
    let epsilon = tolerances.epsilon;
    let normals: Vec<DVec3> = (0..n).map(|t| mesh.triangle_normal(t)).collect();
    let reliable: Vec<bool> = (0..n)
        .map(|t| smallest_height(mesh, t) >= epsilon)
        .collect();
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut uf = UnionFind::new(n);
    let coplanar = |a: usize, b: usize| {
        normals[a].dot(normals[b]) >= tolerances.normal_cos
            && on_plane(mesh, normals[a], mesh.corners(a)[0], b, epsilon)
            && on_plane(mesh, normals[b], mesh.corners(b)[0], a, epsilon)
    };
    for uses in edges.values() {
        if let [a, b] = uses[..] {
            let (a, b) = (a.triangle as usize, b.triangle as usize);
            neighbours[a].push(b as u32);
            neighbours[b].push(a as u32);
            if reliable[a] && reliable[b] && coplanar(a, b) {
                uf.union(a as u32, b as u32);
            }
        }
    }

    // Attach slivers to a neighbouring reliable triangle's region, spreading outwards
    // through chains of slivers: a worklist keeps this linear in the sliver count.
    let mut anchor: Vec<Option<u32>> = (0..n).map(|t| reliable[t].then_some(t as u32)).collect();
    let mut queue: std::collections::VecDeque<u32> = (0..n as u32)
        .filter(|&t| {
            anchor[t as usize].is_none()
                && neighbours[t as usize].iter().any(|&u| reliable[u as usize])
        })
        .collect();
    while let Some(t) = queue.pop_front() {
        let t = t as usize;
        if anchor[t].is_some() {
            continue;
        }
        let mut best: Option<(f64, u32, u32)> = None;
        for &u in &neighbours[t] {
            let Some(a) = anchor[u as usize] else {
                continue;
            };
            let a_normal = normals[a as usize];
            if !on_plane(mesh, a_normal, mesh.corners(a as usize)[0], t, epsilon) {
                continue;
            }
            let score = normals[t].dot(a_normal);
            if best.is_none_or(|(s, _, _)| score > s) {
                best = Some((score, u, a));
            }
        }
        if let Some((_, u, a)) = best {
            uf.union(t as u32, u);
            anchor[t] = Some(a);
            queue.extend(
                neighbours[t]
                    .iter()
                    .copied()
                    .filter(|&v| anchor[v as usize].is_none()),
            );
        }
    }
    // Slivers with no reliable neighbour at all: group them by the plain rule.
    for t in 0..n {
        if anchor[t].is_none() {
            for &u in &neighbours[t] {
                if anchor[u as usize].is_none() && coplanar(t, u as usize) {
                    uf.union(t as u32, u);
                }
            }
        }
    }

    let (labels, count) = uf.labels();
    let mut area_vectors = vec![DVec3::ZERO; count];
    let mut offset_sums = vec![0.0; count];
    let mut areas = vec![0.0; count];
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); count];
    for (t, &label) in labels.iter().enumerate() {
        let r = label as usize;
        let area_vector = mesh.area_vector(t) * 0.5;
        let area = area_vector.length();
        let [a, b, c] = mesh.corners(t);
        area_vectors[r] += area_vector;
        areas[r] += area;
        // Offset along the triangle's own normal, weighted by area; divided by the
        // region's normal length below.
        offset_sums[r] += area_vector.dot((a + b + c) / 3.0);
        members[r].push(t as u32);
    }
    let regions = (0..count)
        .map(|r| {
            let length = area_vectors[r].length();
            let normal = if length > 0.0 {
                area_vectors[r] / length
            } else {
                DVec3::ZERO
            };
            PlanarRegion {
                normal,
                offset: if length > 0.0 {
                    offset_sums[r] / length
                } else {
                    0.0
                },
                area: areas[r],
                triangles: std::mem::take(&mut members[r]),
            }
        })
        .collect();
    (regions, labels)
}
