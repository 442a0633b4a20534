//! Straight feature lines: feature edges (mesh edges between two different planar
//! regions) chained through vertices where they continue in a straight line.

use std::collections::HashMap;

use glam::DVec3;

use super::{FeatureLine, LineEdge};
use crate::config::Tolerances;
use crate::mesh::Mesh;
use crate::mesh::topology::EdgeUses;

struct FeatureEdge {
    ends: [u32; 2],
    regions: [u32; 2],
    /// The edge continuing this one straight on at each end, if any.
    next: [Option<usize>; 2],
}

/// Do edges v→a and v→b continue each other straight through v? Directions must be
/// opposite within the normal tolerance; for an edge shorter than 10ε, whose direction
/// is noisy, it is enough that its far end lies within ε of the other edge's line.
fn continues(mesh: &Mesh, v: u32, a: u32, b: u32, tolerances: &Tolerances) -> Option<f64> {
    let p = |i: u32| mesh.positions[i as usize];
    let (da, db) = (p(a) - p(v), p(b) - p(v));
    let (la, lb) = (da.length(), db.length());
    if la == 0.0 || lb == 0.0 {
        return None;
    }
    let opposition = -da.dot(db) / (la * lb);
    if opposition <= 0.0 {
        return None;
    }
    if opposition >= tolerances.normal_cos {
        return Some(opposition);
    }
    let short = 10.0 * tolerances.epsilon;
    let off_line = |point: DVec3, dir: DVec3| (point - dir * point.dot(dir)).length();
    let straight = if la < short && la <= lb {
        off_line(da, db / lb) <= tolerances.epsilon
    } else if lb < short {
        off_line(db, da / la) <= tolerances.epsilon
    } else {
        false
    };
    straight.then_some(opposition)
}

/// Chain the feature edges of `mesh` into maximal straight lines.
pub fn find_lines(
    mesh: &Mesh,
    uses: &EdgeUses,
    region_of_triangle: &[u32],
    tolerances: &Tolerances,
) -> Vec<FeatureLine> {
    // Edges in key order, so results do not depend on hashing.
    let mut edges: Vec<FeatureEdge> = uses
        .iter()
        .filter(|(_, u)| {
            u.len() == 2
                && region_of_triangle[u[0].triangle as usize]
                    != region_of_triangle[u[1].triangle as usize]
        })
        .map(|((a, b), u)| {
            let r0 = region_of_triangle[u[0].triangle as usize];
            let r1 = region_of_triangle[u[1].triangle as usize];
            FeatureEdge {
                ends: [a, b],
                regions: [r0.min(r1), r0.max(r1)],
                next: [None, None],
            }
        })
        .collect();

    let mut incident: HashMap<u32, Vec<usize>> = HashMap::new();
    for (e, edge) in edges.iter().enumerate() {
        incident.entry(edge.ends[0]).or_default().push(e);
        incident.entry(edge.ends[1]).or_default().push(e);
    }
    let other = |edge: &FeatureEdge, v: u32| {
        if edge.ends[0] == v {
            edge.ends[1]
        } else {
            edge.ends[0]
        }
    };
    let end_slot = |edge: &FeatureEdge, v: u32| usize::from(edge.ends[0] != v);

    let mut vertices: Vec<u32> = incident.keys().copied().collect();
    vertices.sort_unstable();
    for v in vertices {
        let list = &incident[&v];
        if list.len() < 2 {
            continue;
        }
        // Pair the straightest continuations first; each edge pairs at most once.
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, &e) in list.iter().enumerate() {
            for &f in &list[i + 1..] {
                let (a, b) = (other(&edges[e], v), other(&edges[f], v));
                if let Some(score) = continues(mesh, v, a, b, tolerances) {
                    pairs.push((score, e, f));
                }
            }
        }
        pairs.sort_by(|x, y| y.0.total_cmp(&x.0).then((x.1, x.2).cmp(&(y.1, y.2))));
        for (_, e, f) in pairs {
            let (se, sf) = (end_slot(&edges[e], v), end_slot(&edges[f], v));
            if edges[e].next[se].is_none() && edges[f].next[sf].is_none() {
                edges[e].next[se] = Some(f);
                edges[f].next[sf] = Some(e);
            }
        }
    }

    let mut visited = vec![false; edges.len()];
    let mut lines = Vec::new();
    // Start chains at edges with a free end; straight chains cannot close on
    // themselves, but any left over (numerical corner cases) start anywhere.
    let starts: Vec<(usize, usize)> = (0..edges.len())
        .flat_map(|e| (0..2).map(move |s| (e, s)))
        .filter(|&(e, s)| edges[e].next[s].is_none())
        .chain((0..edges.len()).map(|e| (e, 0)))
        .collect();
    for (first, slot) in starts {
        if visited[first] {
            continue;
        }
        let mut vertex = edges[first].ends[slot];
        let mut chain_vertices = vec![vertex];
        let mut chain_edges = Vec::new();
        let mut current = Some(first);
        while let Some(e) = current {
            if visited[e] {
                break;
            }
            visited[e] = true;
            let next_vertex = other(&edges[e], vertex);
            chain_edges.push(LineEdge {
                vertices: [vertex, next_vertex],
                regions: edges[e].regions,
            });
            chain_vertices.push(next_vertex);
            vertex = next_vertex;
            current = edges[e].next[end_slot(&edges[e], vertex)];
        }
        let start = mesh.positions[chain_vertices[0] as usize];
        let end = mesh.positions[*chain_vertices.last().unwrap_or(&chain_vertices[0]) as usize];
        let length = start.distance(end);
        lines.push(FeatureLine {
            start,
            end,
            direction: (end - start).normalize_or_zero(),
            length,
            vertices: chain_vertices,
            edges: chain_edges,
        });
    }
    lines
}
