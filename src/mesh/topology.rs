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

/// Every undirected edge with the triangles that use it, in increasing key order.
///
/// Stored as flat arrays grouped by the edge's lower vertex (a counting sort), so
/// building it is linear and allocation-free per edge; lookups scan the few edges of
/// one vertex.
#[derive(Debug, Clone, Default)]
pub struct EdgeUses {
    keys: Vec<(u32, u32)>,
    /// Uses of edge k are `uses[starts[k]..starts[k + 1]]`.
    starts: Vec<u32>,
    uses: Vec<EdgeUse>,
    /// Edges whose lower vertex is v are `first_edge[v]..first_edge[v + 1]`.
    first_edge: Vec<u32>,
}

impl EdgeUses {
    pub fn len(&self) -> usize {
        self.keys.len()
    }

    pub fn is_empty(&self) -> bool {
        self.keys.is_empty()
    }

    /// The uses of edge `key` (lower vertex first), if the edge exists.
    pub fn get(&self, key: &(u32, u32)) -> Option<&[EdgeUse]> {
        let v = key.0 as usize;
        if v + 1 >= self.first_edge.len() {
            return None;
        }
        let range = self.first_edge[v] as usize..self.first_edge[v + 1] as usize;
        let k = range.start + self.keys[range].iter().position(|k| k == key)?;
        Some(self.uses_of(k))
    }

    pub fn contains_key(&self, key: &(u32, u32)) -> bool {
        self.get(key).is_some()
    }

    fn uses_of(&self, k: usize) -> &[EdgeUse] {
        &self.uses[self.starts[k] as usize..self.starts[k + 1] as usize]
    }

    /// Every edge with its uses, in increasing key order.
    pub fn iter(&self) -> impl Iterator<Item = ((u32, u32), &[EdgeUse])> {
        (0..self.keys.len()).map(move |k| (self.keys[k], self.uses_of(k)))
    }

    pub fn values(&self) -> impl Iterator<Item = &[EdgeUse]> {
        (0..self.keys.len()).map(move |k| self.uses_of(k))
    }
}

/// Undirected edge key: the two vertex indices, lower first.
pub fn edge_key(a: u32, b: u32) -> (u32, u32) {
    if a < b { (a, b) } else { (b, a) }
}

/// Every undirected edge with the triangles that use it. Triangles with a repeated
/// vertex contribute no edge between the repeated indices.
pub fn edge_uses(mesh: &Mesh) -> EdgeUses {
    let vertex_count = mesh.positions.len();
    // Half-edges bucketed by lower vertex (counting sort).
    let mut bucket_start = vec![0u32; vertex_count + 1];
    for tri in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if a != b {
                bucket_start[a.min(b) as usize + 1] += 1;
            }
        }
    }
    for v in 0..vertex_count {
        bucket_start[v + 1] += bucket_start[v];
    }
    let total = bucket_start[vertex_count] as usize;
    let mut fill = bucket_start.clone();
    let mut half: Vec<(u32, EdgeUse)> = vec![
        (
            0,
            EdgeUse {
                triangle: 0,
                ascending: false
            }
        );
        total
    ];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            if a == b {
                continue;
            }
            let (lo, hi) = edge_key(a, b);
            let slot = &mut fill[lo as usize];
            half[*slot as usize] = (
                hi,
                EdgeUse {
                    triangle: t as u32,
                    ascending: a < b,
                },
            );
            *slot += 1;
        }
    }
    let mut edges = EdgeUses {
        keys: Vec::with_capacity(total / 2 + 1),
        starts: Vec::with_capacity(total / 2 + 2),
        uses: Vec::with_capacity(total),
        first_edge: Vec::with_capacity(vertex_count + 1),
    };
    for lo in 0..vertex_count {
        edges.first_edge.push(edges.keys.len() as u32);
        let bucket = &mut half[bucket_start[lo] as usize..bucket_start[lo + 1] as usize];
        bucket.sort_unstable_by_key(|&(hi, u)| (hi, u.triangle));
        let mut i = 0;
        while i < bucket.len() {
            let hi = bucket[i].0;
            edges.keys.push((lo as u32, hi));
            edges.starts.push(edges.uses.len() as u32);
            while i < bucket.len() && bucket[i].0 == hi {
                edges.uses.push(bucket[i].1);
                i += 1;
            }
        }
    }
    edges.first_edge.push(edges.keys.len() as u32);
    edges.starts.push(edges.uses.len() as u32);
    edges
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
pub fn non_manifold_vertices(mesh: &Mesh, edges: &EdgeUses) -> Vec<u32> {
    // Link the corners (triangle, slot) of triangles that share an edge, at both ends
    // of the edge; a vertex is manifold when all its corners end up linked.
    let corner = |t: u32, v: u32| -> Option<u32> {
        let slot = mesh.triangles[t as usize].iter().position(|&w| w == v)?;
        Some(t * 3 + slot as u32)
    };
    let mut uf = UnionFind::new(mesh.triangles.len() * 3);
    for ((a, b), uses) in edges.iter() {
        for pair in uses.windows(2) {
            for v in [a, b] {
                if let (Some(x), Some(y)) =
                    (corner(pair[0].triangle, v), corner(pair[1].triangle, v))
                {
                    uf.union(x, y);
                }
            }
        }
    }
    let mut fan_of_vertex = vec![u32::MAX; mesh.positions.len()];
    let mut split = vec![false; mesh.positions.len()];
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for (slot, &v) in tri.iter().enumerate() {
            let root = uf.find(t as u32 * 3 + slot as u32);
            let seen = &mut fan_of_vertex[v as usize];
            if *seen == u32::MAX {
                *seen = root;
            } else if *seen != root {
                split[v as usize] = true;
            }
        }
    }
    (0..mesh.positions.len() as u32)
        .filter(|&v| split[v as usize])
        .collect()
}

/// Closed loops of boundary edges (edges used by one triangle), each oriented so that
/// a triangle fan over it continues the surface's orientation. Boundary vertices with
/// more than one outgoing boundary edge are ambiguous; their loops are not returned.
pub fn boundary_loops(edges: &EdgeUses) -> Vec<Vec<u32>> {
    // For a boundary edge a→b of its triangle, the hole runs b→a.
    let mut next: HashMap<u32, Vec<u32>> = HashMap::new();
    for ((lo, hi), uses) in edges.iter().filter(|(_, uses)| uses.len() == 1) {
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
