//! Re-triangulations that keep the surface: used to test that features do not depend
//! on triangulation, and by the benchmark to make large inputs. None of them moves
//! the surface by more than rounding.

use std::collections::BinaryHeap;

use rand::seq::SliceRandom;
use rand::{Rng, RngExt};

use super::Mesh;
use super::topology::{self, edge_key};

/// Split every triangle into three at its centroid.
pub fn split_at_centroids(mesh: &Mesh) -> Mesh {
    let mut out = Mesh {
        positions: mesh.positions.clone(),
        triangles: Vec::with_capacity(mesh.triangles.len() * 3),
    };
    for t in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.triangles[t];
        let [pa, pb, pc] = mesh.corners(t);
        let m = out.positions.len() as u32;
        out.positions.push((pa + pb + pc) / 3.0);
        out.triangles.extend([[a, b, m], [b, c, m], [c, a, m]]);
    }
    out
}

/// [`split_at_centroids`], except for triangles so small that their centroid would
/// lie within `gap` of a corner: the loader welds points closer than ε, so such a
/// "split" would not re-triangulate the surface but move it (which vertex survives
/// the weld depends on the vertex order).
pub fn split_at_centroids_apart(mesh: &Mesh, gap: f64) -> Mesh {
    let mut out = Mesh {
        positions: mesh.positions.clone(),
        triangles: Vec::with_capacity(mesh.triangles.len() * 3),
    };
    for t in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.triangles[t];
        let corners = mesh.corners(t);
        let centroid = (corners[0] + corners[1] + corners[2]) / 3.0;
        if corners.iter().any(|p| p.distance(centroid) <= gap) {
            out.triangles.push([a, b, c]);
            continue;
        }
        let m = out.positions.len() as u32;
        out.positions.push(centroid);
        out.triangles.extend([[a, b, m], [b, c, m], [c, a, m]]);
    }
    out
}

/// Split every triangle into four at its edge midpoints (shared between the two
/// triangles of an edge, so the mesh stays closed). Unlike centroid splits, this puts
/// new vertices on every edge, feature lines included, and keeps triangle shapes.
pub fn split_at_midpoints(mesh: &Mesh) -> Mesh {
    let mut out = Mesh {
        positions: mesh.positions.clone(),
        triangles: Vec::with_capacity(mesh.triangles.len() * 4),
    };
    let mut midpoint_of: std::collections::HashMap<(u32, u32), u32> =
        std::collections::HashMap::new();
    let mut midpoint = |out: &mut Mesh, a: u32, b: u32| -> u32 {
        *midpoint_of
            .entry(topology::edge_key(a, b))
            .or_insert_with(|| {
                out.positions
                    .push((out.positions[a as usize] + out.positions[b as usize]) * 0.5);
                out.positions.len() as u32 - 1
            })
    };
    for &[a, b, c] in &mesh.triangles {
        let ab = midpoint(&mut out, a, b);
        let bc = midpoint(&mut out, b, c);
        let ca = midpoint(&mut out, c, a);
        out.triangles
            .extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    out
}

/// Split every triangle into n² similar pieces, n chosen per triangle so that no
/// edge is longer than `max_edge`. Neighbouring triangles may get different n, so the
/// result has T-junctions: it is for pictures (colouring finer than the model's
/// triangles), not for geometry. Returns the mesh and each new triangle's parent.
pub fn split_for_display(mesh: &Mesh, max_edge: f64) -> (Mesh, Vec<u32>) {
    let mut out = Mesh::default();
    let mut parent = Vec::new();
    for t in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.corners(t);
        let longest = a.distance(b).max(b.distance(c)).max(c.distance(a));
        let n = ((longest / max_edge.max(f64::MIN_POSITIVE)).ceil() as usize).clamp(1, 64);
        // Barycentric lattice: point (i, j) = a + (b − a)·i/n + (c − a)·j/n, i + j ≤ n.
        let mut ids = vec![vec![0u32; n + 1]; n + 1];
        for (i, row) in ids.iter_mut().enumerate() {
            for (j, id) in row.iter_mut().take(n + 1 - i).enumerate() {
                *id = out.positions.len() as u32;
                out.positions
                    .push(a + (b - a) * (i as f64 / n as f64) + (c - a) * (j as f64 / n as f64));
            }
        }
        for i in 0..n {
            for j in 0..(n - i) {
                out.triangles
                    .push([ids[i][j], ids[i + 1][j], ids[i][j + 1]]);
                parent.push(t as u32);
                if i + j + 1 < n {
                    out.triangles
                        .push([ids[i + 1][j], ids[i + 1][j + 1], ids[i][j + 1]]);
                    parent.push(t as u32);
                }
            }
        }
    }
    (out, parent)
}

/// Split the largest triangle at its centroid until there are at least `target`
/// triangles: a denser, uneven re-triangulation of the same surface.
pub fn refine_to(mesh: &Mesh, target: usize) -> Mesh {
    #[derive(PartialEq)]
    struct ByArea(f64, usize);
    impl Eq for ByArea {}
    impl PartialOrd for ByArea {
        fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
            Some(self.cmp(other))
        }
    }
    impl Ord for ByArea {
        fn cmp(&self, other: &Self) -> std::cmp::Ordering {
            self.0.total_cmp(&other.0).then(other.1.cmp(&self.1))
        }
    }
    let mut out = mesh.clone();
    let mut heap: BinaryHeap<ByArea> = (0..out.triangles.len())
        .map(|t| ByArea(out.triangle_area(t), t))
        .collect();
    while out.triangles.len() < target {
        let Some(ByArea(_, t)) = heap.pop() else {
            break;
        };
        let [a, b, c] = out.triangles[t];
        let [pa, pb, pc] = out.corners(t);
        let m = out.positions.len() as u32;
        out.positions.push((pa + pb + pc) / 3.0);
        out.triangles[t] = [a, b, m];
        let first = out.triangles.len();
        out.triangles.push([b, c, m]);
        out.triangles.push([c, a, m]);
        for u in [t, first, first + 1] {
            heap.push(ByArea(out.triangle_area(u), u));
        }
    }
    out
}

/// Flip every diagonal shared by two coplanar triangles whose quadrilateral is
/// strictly convex and planar (each apex within double-precision rounding of the
/// other triangle's plane), each triangle taking part in at most one flip. `cos_tol` is the cosine of
/// the largest normal angle that counts as coplanar.
pub fn flip_planar_diagonals(mesh: &Mesh, cos_tol: f64) -> Mesh {
    let mut out = mesh.clone();
    let edges = topology::edge_uses(mesh);
    let mut touched = vec![false; mesh.triangles.len()];
    for ((a, b), uses) in edges.iter().filter(|(_, u)| u.len() == 2) {
        let (t1, t2) = (uses[0].triangle as usize, uses[1].triangle as usize);
        if touched[t1] || touched[t2] {
            continue;
        }
        let n1 = mesh.triangle_normal(t1);
        let n2 = mesh.triangle_normal(t2);
        if n1.dot(n2) < cos_tol {
            continue;
        }
        let apex = |t: usize| mesh.triangles[t].into_iter().find(|&v| v != a && v != b);
        let (Some(c), Some(d)) = (apex(t1), apex(t2)) else {
            continue;
        };
        // Only a planar quadrilateral is re-triangulated: each apex on the other
        // triangle's plane up to double-precision rounding (1e-9 of its size; faces
        // read from single-precision files are exactly planar only where a
        // coordinate is constant, and only those are flipped). Flipping across a
        // real, if tiny, fold would change the surface, which this morph must not.
        let p = |v: u32| mesh.positions[v as usize];
        let rounding = 1e-9 * p(a).distance(p(b)).max(p(c).distance(p(d)));
        if n1.dot(p(d) - p(a)).abs() > rounding || n2.dot(p(c) - p(a)).abs() > rounding {
            continue;
        }
        // Orient the edge as triangle t1 runs it: x → y, apex c on the left.
        let tri = mesh.triangles[t1];
        let k = (0..3).find(|&k| tri[k] != a && tri[k] != b).unwrap_or(0);
        let (x, y) = (tri[(k + 1) % 3], tri[(k + 2) % 3]);
        // New triangles (c, x, d) and (d, y, c) must both face along n1.
        let new1 = (p(x) - p(c)).cross(p(d) - p(c));
        let new2 = (p(y) - p(d)).cross(p(c) - p(d));
        let min_area = 1e-6 * (new1.length() + new2.length());
        if new1.dot(n1) <= min_area || new2.dot(n1) <= min_area {
            continue;
        }
        if edges.contains_key(&edge_key(c, d)) {
            continue;
        }
        out.triangles[t1] = [c, x, d];
        out.triangles[t2] = [d, y, c];
        touched[t1] = true;
        touched[t2] = true;
    }
    out
}

/// Permute vertices and triangles and rotate each triangle's corner order.
pub fn shuffle(mesh: &Mesh, rng: &mut impl Rng) -> Mesh {
    let mut order: Vec<u32> = (0..mesh.positions.len() as u32).collect();
    order.shuffle(rng);
    let mut new_index = vec![0u32; order.len()];
    for (new, &old) in order.iter().enumerate() {
        new_index[old as usize] = new as u32;
    }
    let positions = order
        .iter()
        .map(|&old| mesh.positions[old as usize])
        .collect();
    let mut triangles: Vec<[u32; 3]> = mesh
        .triangles
        .iter()
        .map(|t| {
            let t = t.map(|v| new_index[v as usize]);
            let r = rng.random_range(0..3);
            [t[r], t[(r + 1) % 3], t[(r + 2) % 3]]
        })
        .collect();
    triangles.shuffle(rng);
    Mesh {
        positions,
        triangles,
    }
}
