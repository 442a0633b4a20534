//! Edge adjacency, bodies and boundary loops of an indexed mesh.

use std::collections::HashMap;

use super::Mesh;

/// One use of an undirected edge by a triangle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EdgeUse {
    pub triangle: u32,
    /// True when the triangle runs along the edge from its lower to its higher vertex
    /// index. Two triangles of a consistently oriented surface use an edge in opposite
    /// directions.
    pub ascending: bool,
}

/// Every undirected edge (lower vertex first) with the triangles that use it.
pub type EdgeUses = HashMap<(u32, u32), Vec<EdgeUse>>;

/// Undirected edge key: the two vertex indices, lower first.
pub fn edge_key(a: u32, b: u32) -> (u32, u32) {
    if a < b { (a, b) } else { (b, a) }
}

/// Every undirected edge with the triangles that use it. Triangles with a repeated
/// vertex contribute no edge between the repeated indices.
pub fn edge_uses(mesh: &Mesh) -> EdgeUses {
    let mut map: EdgeUses = HashMap::with_capacity(mesh.triangles.len() * 3 / 2);
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if a == b {
                continue;
            }
            map.entry(edge_key(a, b)).or_default().push(EdgeUse {
                triangle: t as u32,
                ascending: a < b,
            });
        }
    }
    map
}

/// Union-find over indices with path halving.
#[derive(Debug, Clone)]
pub struct UnionFind {
    parent: Vec<u32>,
}

impl UnionFind {
    pub fn new(n: usize) -> UnionFind {
        UnionFind {
            parent: (0..n as u32).collect(),
        }
    }

    pub fn find(&mut self, mut x: u32) -> u32 {
        while self.parent[x as usize] != x {
            let grand = self.parent[self.parent[x as usize] as usize];
            self.parent[x as usize] = grand;
            x = grand;
        }
        x
    }

    pub fn union(&mut self, a: u32, b: u32) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            // Keep the smaller index as root so results do not depend on call order.
            let (lo, hi) = if ra < rb { (ra, rb) } else { (rb, ra) };
            self.parent[hi as usize] = lo;
        }
    }

    /// Dense labels 0..k in order of first appearance, and k.
    pub fn labels(&mut self) -> (Vec<u32>, usize) {
        let n = self.parent.len();
        let mut label_of_root = vec![u32::MAX; n];
        let mut labels = vec![0; n];
        let mut count = 0;
        for (i, label) in labels.iter_mut().enumerate() {
            let root = self.find(i as u32) as usize;
            if label_of_root[root] == u32::MAX {
                label_of_root[root] = count as u32;
                count += 1;
            }
            *label = label_of_root[root];
        }
        (labels, count)
    }
}

/// Bodies: classes of triangles connected through shared edges. Returns the body of
/// each triangle and the number of bodies.
pub fn bodies(mesh: &Mesh, edges: &EdgeUses) -> (Vec<u32>, usize) {
    let mut uf = UnionFind::new(mesh.triangles.len());
    for uses in edges.values() {
        for pair in uses.windows(2) {
            uf.union(pair[0].triangle, pair[1].triangle);
        }
    }
    uf.labels()
}

/// Vertices where the triangles around them form more than one fan (e.g. two solids
/// touching at a point). Only meaningful where every edge is used exactly twice.
pub fn non_manifold_vertices(mesh: &Mesh) -> Vec<u32> {
    // Around each vertex, link the triangles that share an edge at that vertex and
    // count the linked groups; a manifold vertex has exactly one.
    let mut incident: Vec<Vec<u32>> = vec![Vec::new(); mesh.positions.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for &v in tri {
            if incident[v as usize].last() != Some(&(t as u32)) {
                incident[v as usize].push(t as u32);
            }
        }
    }
    let mut result = Vec::new();
    for (v, tris) in incident.iter().enumerate() {
        if tris.len() < 2 {
            continue;
        }
        let v = v as u32;
        // Map each other vertex of the fan to the triangles using edge (v, other).
        let mut by_other: HashMap<u32, Vec<usize>> = HashMap::new();
        for (slot, &t) in tris.iter().enumerate() {
            for &w in &mesh.triangles[t as usize] {
                if w != v {
                    by_other.entry(w).or_default().push(slot);
                }
            }
        }
        let mut uf = UnionFind::new(tris.len());
        for slots in by_other.values() {
            for pair in slots.windows(2) {
                uf.union(pair[0] as u32, pair[1] as u32);
            }
        }
        if uf.labels().1 > 1 {
            result.push(v);
        }
    }
    result
}

/// Closed loops of boundary edges (edges used by one triangle), each oriented so that
/// a triangle fan over it continues the surface's orientation. Boundary vertices with
/// more than one outgoing boundary edge are ambiguous; their loops are not returned.
pub fn boundary_loops(edges: &EdgeUses) -> Vec<Vec<u32>> {
    // For a boundary edge a→b of its triangle, the hole runs b→a.
    let mut next: HashMap<u32, Vec<u32>> = HashMap::new();
    let mut keys: Vec<(u32, u32)> = edges
        .iter()
        .filter(|(_, uses)| uses.len() == 1)
        .map(|(&k, _)| k)
        .collect();
    keys.sort_unstable();
    for (lo, hi) in keys {
        let uses = &edges[&(lo, hi)];
        let (a, b) = if uses[0].ascending {
            (lo, hi)
        } else {
            (hi, lo)
        };
        next.entry(b).or_default().push(a);
    }
    let mut starts: Vec<u32> = next.keys().copied().collect();
    starts.sort_unstable();
    let mut used: HashMap<u32, bool> = HashMap::new();
    let mut loops = Vec::new();
    for start in starts {
        if used.contains_key(&start) || next[&start].len() != 1 {
            continue;
        }
        let mut cycle = vec![start];
        let mut current = start;
        let closed = loop {
            let Some(outs) = next.get(&current) else {
                break false;
            };
            if outs.len() != 1 {
                break false;
            }
            current = outs[0];
            if current == start {
                break true;
            }
            if cycle.len() > next.len() {
                break false;
            }
            cycle.push(current);
        };
        for &v in &cycle {
            used.insert(v, true);
        }
        if closed && cycle.len() >= 3 {
            loops.push(cycle);
        }
    }
    loops
}
