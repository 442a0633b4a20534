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

/// Do edges v→a and v→b continue each other straight through v? Their directions
/// must be opposite within the normal tolerance; returns how opposite.
fn continues(mesh: &Mesh, v: u32, a: u32, b: u32, tolerances: &Tolerances) -> Option<f64> {
    let p = |i: u32| mesh.positions[i as usize];
    let (da, db) = (p(a) - p(v), p(b) - p(v));
    let (la, lb) = (da.length(), db.length());
    if la == 0.0 || lb == 0.0 {
        return None;
    }
    let opposition = -da.dot(db) / (la * lb);
    (opposition >= tolerances.normal_cos).then_some(opposition)
}

/// Scores closer than this are a tie, decided by edge order: rounding differs when
/// the model is turned, the order of edges does not.
fn tie_key(score: f64) -> i64 {
    (score * 1e9).round() as i64
}

/// Distance of `point` from the line through `origin` along unit `direction`.
fn off_line(point: DVec3, origin: DVec3, direction: DVec3) -> f64 {
    let d = point - origin;
    (d - direction * d.dot(direction)).length()
}

/// Chain the feature edges of `mesh` into maximal straight lines.
pub fn find_lines(
    mesh: &Mesh,
    uses: &EdgeUses,
    region_of_triangle: &[u32],
    surface_of_region: &[u32],
    tolerances: &Tolerances,
) -> Vec<FeatureLine> {
    // Two patches of one curved surface meet smoothly, not at a crease: their
    // boundary is no feature edge (a 327 680-triangle sphere had 152 286 corners).
    let surface = |t: u32| surface_of_region[region_of_triangle[t as usize] as usize];
    // Edges in key order, so results do not depend on hashing.
    let mut edges: Vec<FeatureEdge> = uses
        .iter()
        .filter(|(_, u)| {
            // Different surfaces are different regions too.
            u.len() == 2 && surface(u[0].triangle) != surface(u[1].triangle)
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
        pairs.sort_by_key(|&(score, e, f)| (std::cmp::Reverse(tie_key(score)), e, f));
        for (_, e, f) in pairs {
            let (se, sf) = (end_slot(&edges[e], v), end_slot(&edges[f], v));
            if edges[e].next[se].is_none() && edges[f].next[sf].is_none() {
                edges[e].next[se] = Some(f);
                edges[f].next[sf] = Some(e);
            }
        }
    }

    join_short_chains(mesh, &mut edges, &incident, tolerances);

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

/// The far end of the chain that leaves vertex `v` along edge `e`: the vertex where
/// following the links away from `v` stops.
fn far_end(edges: &[FeatureEdge], e: usize, v: u32) -> u32 {
    let (mut edge, mut vertex) = (e, v);
    for _ in 0..edges.len() {
        let ends = edges[edge].ends;
        let next_vertex = if ends[0] == vertex { ends[1] } else { ends[0] };
        let slot = usize::from(ends[0] != next_vertex);
        match edges[edge].next[slot] {
            Some(next) if next != e => {
                edge = next;
                vertex = next_vertex;
            }
            _ => return next_vertex,
        }
    }
    vertex
}

/// A chain shorter than 10ε has a noisy direction (a stub left by a T-junction, a
/// rounded vertex): it continues a long chain when its far end lies within ε of the
/// long chain's line. The rule is applied to whole chains of straight edges, not to
/// single edges, so that splitting an edge (which makes it shorter, not noisier)
/// changes nothing; and never between two short chains, whose repeated small turns
/// would otherwise chain a finely tessellated arc into one "line".
fn join_short_chains(
    mesh: &Mesh,
    edges: &mut [FeatureEdge],
    incident: &HashMap<u32, Vec<usize>>,
    tolerances: &Tolerances,
) {
    let short = 10.0 * tolerances.epsilon;
    let p = |i: u32| mesh.positions[i as usize];
    let mut vertices: Vec<u32> = incident.keys().copied().collect();
    vertices.sort_unstable();
    for v in vertices {
        // Free chain ends at v: (edge, far end of its chain).
        let free: Vec<(usize, u32)> = incident[&v]
            .iter()
            .copied()
            .filter(|&e| edges[e].next[usize::from(edges[e].ends[0] != v)].is_none())
            .map(|e| (e, far_end(edges, e, v)))
            .collect();
        if free.len() < 2 {
            continue;
        }
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for (i, &(e, fe)) in free.iter().enumerate() {
            for &(f, ff) in &free[i + 1..] {
                let (de, df) = (p(fe) - p(v), p(ff) - p(v));
                let (le, lf) = (de.length(), df.length());
                if le == 0.0 || lf == 0.0 || fe == ff {
                    continue;
                }
                let opposition = -de.dot(df) / (le * lf);
                if opposition <= 0.0 {
                    continue;
                }
                let straight = if le < short && lf >= short {
                    off_line(p(fe), p(v), df / lf) <= tolerances.epsilon
                } else if lf < short && le >= short {
                    off_line(p(ff), p(v), de / le) <= tolerances.epsilon
                } else {
                    false
                };
                if straight {
                    pairs.push((opposition, e, f));
                }
            }
        }
        pairs.sort_by_key(|&(score, e, f)| (std::cmp::Reverse(tie_key(score)), e, f));
        for (_, e, f) in pairs {
            let (se, sf) = (
                usize::from(edges[e].ends[0] != v),
                usize::from(edges[f].ends[0] != v),
            );
            if edges[e].next[se].is_some() || edges[f].next[sf].is_some() {
                continue;
            }
            // The joined line must stay straight end to end: v within ε of the line
            // through the two far ends (two long lines joined by a stub need not be).
            let (fe, ff) = (far_end(edges, e, v), far_end(edges, f, v));
            let span = p(ff) - p(fe);
            if span.length() == 0.0
                || off_line(p(v), p(fe), span / span.length()) > tolerances.epsilon
            {
                continue;
            }
            edges[e].next[se] = Some(f);
            edges[f].next[sf] = Some(e);
        }
    }
}
