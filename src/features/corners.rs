//! Corners: ends of straight feature lines, crossings of lines, and T-junctions where
//! the regions on either side of a line change.

use std::collections::BTreeMap;

use super::{Corner, CornerKind, FeatureLine};
use crate::mesh::Mesh;

/// `surface_of_region` names the surface each region belongs to (the patches of
/// one curved surface share it, [`super::regions::find_regions`]): moving along a
/// line from one patch to the next is no T-junction.
pub fn find_corners(mesh: &Mesh, lines: &[FeatureLine], surface_of_region: &[u32]) -> Vec<Corner> {
    let surfaces = |regions: [u32; 2]| {
        let of = |r: u32| surface_of_region[r as usize];
        let (a, b) = (of(regions[0]), of(regions[1]));
        [a.min(b), a.max(b)]
    };
    // Keyed by vertex so that a point with several reasons is one corner.
    let mut corners: BTreeMap<u32, (CornerKind, Vec<u32>)> = BTreeMap::new();
    let mut passing: BTreeMap<u32, Vec<u32>> = BTreeMap::new();
    for (index, line) in lines.iter().enumerate() {
        let index = index as u32;
        let (Some(&first), Some(&last)) = (line.vertices.first(), line.vertices.last()) else {
            continue;
        };
        for v in [first, last] {
            let entry = corners.entry(v).or_default();
            entry.0.line_end = true;
            entry.1.push(index);
        }
        for (k, pair) in line.edges.windows(2).enumerate() {
            let v = line.vertices[k + 1];
            passing.entry(v).or_default().push(index);
            if surfaces(pair[0].regions) != surfaces(pair[1].regions) {
                let entry = corners.entry(v).or_default();
                entry.0.t_junction = true;
                entry.1.push(index);
            }
        }
    }
    for (v, through) in passing {
        let ends_here = corners.get(&v).is_some_and(|c| c.0.line_end);
        if through.len() >= 2 || (ends_here && !through.is_empty()) {
            let entry = corners.entry(v).or_default();
            entry.0.crossing |= through.len() >= 2;
            entry.1.extend(through);
        }
    }
    corners
        .into_iter()
        .map(|(vertex, (kind, mut lines))| {
            lines.sort_unstable();
            lines.dedup();
            Corner {
                position: mesh.positions[vertex as usize],
                vertex,
                kind,
                lines,
            }
        })
        .collect()
}
