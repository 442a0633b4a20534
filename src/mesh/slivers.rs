//! The sliver pass: remove zero-area triangles *topologically*, so that a closed mesh
//! whose only flaw is slivers loads without `--repair` (DESIGN.md, "Load"; issue 13).
//!
//! CGAL (OpenSCAD) output is watertight and consistently wound, but it closes every
//! T-junction with slivers: *caps*, whose vertex T lies on the opposite long edge, and
//! *needles*, with one edge shorter than the noise. Welding within ε turns each edge
//! shorter than ε into a repeated vertex, which makes needles of its two triangles
//! (and, since a collapsed triangle still uses its long edge both ways, a
//! "non-manifold" edge there). Deleting such triangles would open holes; this pass
//! instead edits the surface so it stays closed and oriented and encloses the same
//! volume:
//!
//! - A *needle* (a repeated vertex, or an edge shorter than the degenerate height)
//!   is collapsed: its short edge becomes one vertex and the triangles on that edge
//!   disappear. A collapsed triangle uses its remaining edge once in each direction,
//!   so removing it leaves every other edge as it was. A collapse that would pinch the
//!   surface (the two ends share a neighbour other than across the edge, the link
//!   condition) is not made.
//! - A *cap* (a, T, b) with long edge a–b is dropped and the triangle (b, a, x) across
//!   a–b is split at T into (b, T, x) and (T, a, x). The edges a–T and T–b that the
//!   cap closed are now closed by the two halves. The volume changes by the
//!   tetrahedron (a, b, T, x), at most the cap's area times the neighbour's size, i.e.
//!   floating-point noise. When the triangle across is the cap itself turned round
//!   (x = T) the pair encloses nothing and both go.
//!
//! - Where the weld itself pinched the surface (the two ends of a short edge share a
//!   further neighbour, or two sheets less than ε apart touch), the pass cannot help:
//!   the input vertices at each such non-manifold edge or vertex are welded again,
//!   kept apart this time, which restores the input's own (manifold) topology there.
//!   The note says how many vertices stayed closer than ε.
//!
//! The pass repeats until no sliver is left or none can be removed; whatever remains is
//! refused by validation as before, so a real hole or a genuinely non-manifold input
//! is not hidden. A sliver is what validation calls degenerate: smallest height below
//! [`ValidationTolerances::degenerate_height`] (ε/100), i.e. its vertices are collinear
//! up to single-precision noise, and the same notion decides what is left over.

use rustc_hash::{FxHashMap, FxHashSet};

use super::Mesh;
use super::topology::{self, UnionFind};
use super::validate::{ValidationTolerances, smallest_height};
use super::weld;

/// What the sliver pass removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct SliverReport {
    /// Triangles removed because an edge of theirs collapsed (needles).
    pub needles: usize,
    /// Caps removed by splitting the triangle across their long edge.
    pub caps: usize,
    /// Caps removed together with their reversed twin (a double-sided sliver).
    pub pairs: usize,
    /// Input vertices that stay apart although within ε, because welding them would
    /// pinch the surface.
    pub kept_apart: usize,
}

impl SliverReport {
    /// Slivers removed in all.
    pub fn total(&self) -> usize {
        self.needles + self.caps + 2 * self.pairs
    }

    /// The note for the user, when anything was removed.
    pub fn note(&self) -> Option<String> {
        let apart = (self.kept_apart > 0).then(|| {
            format!(
                "kept {} vertices apart that welding within ε would have pinched together",
                self.kept_apart
            )
        });
        if self.total() == 0 {
            return apart;
        }
        let mut parts = Vec::new();
        if self.needles > 0 {
            parts.push(format!("{} needles collapsed", self.needles));
        }
        if self.caps > 0 {
            parts.push(format!("{} caps split into their neighbours", self.caps));
        }
        if self.pairs > 0 {
            parts.push(format!("{} double-sided pairs dropped", self.pairs));
        }
        let mut note = format!(
            "removed {} sliver{} (zero-area triangles: {})",
            self.total(),
            if self.total() == 1 { "" } else { "s" },
            parts.join(", ")
        );
        if let Some(apart) = apart {
            note = format!("{note}; {apart}");
        }
        Some(note)
    }

    pub fn add(&mut self, other: SliverReport) {
        self.needles += other.needles;
        self.caps += other.caps;
        self.pairs += other.pairs;
        self.kept_apart += other.kept_apart;
    }
}

/// A mesh welded within ε with its slivers removed.
#[derive(Debug, Clone)]
pub struct Welded {
    pub mesh: Mesh,
    /// Vertices at a different position merged away by the weld.
    pub merged: usize,
    pub slivers: SliverReport,
}

/// Weld within ε ([`weld::weld`]), remove slivers, and where a non-manifold edge or
/// vertex is left at a vertex the weld made out of several input vertices, weld again
/// with those input vertices kept apart. An input that is non-manifold by itself stays
/// so, for validation to report.
pub fn weld_and_remove_slivers(mesh: &Mesh, tol: &ValidationTolerances) -> Welded {
    let mut apart = vec![false; mesh.positions.len()];
    let mut kept_apart = 0;
    loop {
        let (mut welded, merged, remap) = weld::weld_apart(mesh, tol.epsilon, &apart);
        let mut slivers = remove_slivers(&mut welded, tol);
        slivers.kept_apart = kept_apart;
        let pinched = pinched_vertices(&welded);
        // Welded vertices made of input vertices at more than one position: exact
        // copies are one point, and a pinch there is the input's own.
        let mut first = vec![None; welded.positions.len()];
        let mut several = vec![false; welded.positions.len()];
        for (i, &w) in remap.iter().enumerate() {
            if w == u32::MAX {
                continue;
            }
            let p = mesh.positions[i];
            match first[w as usize] {
                None => first[w as usize] = Some(p),
                Some(q) if q != p => several[w as usize] = true,
                Some(_) => {}
            }
        }
        let mut more = 0;
        for (i, &w) in remap.iter().enumerate() {
            if w != u32::MAX && pinched[w as usize] && several[w as usize] && !apart[i] {
                apart[i] = true;
                more += 1;
            }
        }
        if more == 0 {
            return Welded {
                mesh: welded,
                merged,
                slivers,
            };
        }
        kept_apart += more;
    }
}

/// Vertices on an edge used more than twice, or (when every edge is fine) where the
/// surface forms more than one fan.
fn pinched_vertices(mesh: &Mesh) -> Vec<bool> {
    let mut pinched = vec![false; mesh.positions.len()];
    let edges = topology::edge_uses(mesh);
    let mut any_edge = false;
    for ((a, b), uses) in edges.iter() {
        if uses.len() > 2 {
            pinched[a as usize] = true;
            pinched[b as usize] = true;
            any_edge = true;
        }
    }
    if !any_edge && edges.values().all(|u| u.len() == 2) {
        for v in topology::non_manifold_vertices(mesh, &edges) {
            pinched[v as usize] = true;
        }
    }
    pinched
}

/// Rounds of the pass; each removes every sliver it can, so a handful suffices (a
/// chain of k caps on one long edge needs k rounds at most).
const MAX_ROUNDS: usize = 64;

fn is_sliver(mesh: &Mesh, t: usize, limit: f64) -> bool {
    let [a, b, c] = mesh.triangles[t];
    a == b || b == c || c == a || smallest_height(mesh, t) < limit
}

/// Remove every sliver that can be removed without opening or pinching the surface.
/// Triangles that are not slivers are kept in order; new triangles (split halves) go
/// at the end.
pub fn remove_slivers(mesh: &mut Mesh, tol: &ValidationTolerances) -> SliverReport {
    let limit = tol.degenerate_height();
    let mut report = SliverReport::default();
    for _ in 0..MAX_ROUNDS {
        if !(0..mesh.triangles.len()).any(|t| is_sliver(mesh, t, limit)) {
            break;
        }
        let mut round = collapse_needles(mesh, limit);
        round.add(split_caps(mesh, limit));
        if round.total() == 0 {
            // Caps whose neighbours across their long edges are caps too wait for
            // each other for ever: zip such clusters as a whole.
            round.add(zip_collinear_clusters(mesh, limit));
        }
        if round.total() == 0 {
            break;
        }
        report.add(round);
    }
    report
}

/// Collapse edges shorter than `limit` (when the link condition allows it), then drop
/// every triangle with a repeated vertex.
fn collapse_needles(mesh: &mut Mesh, limit: f64) -> SliverReport {
    let short: Vec<(u32, u32)> = mesh
        .triangles
        .iter()
        .flat_map(|t| (0..3).map(move |k| (t[k], t[(k + 1) % 3])))
        .filter(|&(a, b)| {
            a < b && mesh.positions[a as usize].distance(mesh.positions[b as usize]) < limit
        })
        .collect::<FxHashSet<_>>()
        .into_iter()
        .collect();
    if !short.is_empty() {
        let mut short = short;
        short.sort_unstable();
        let neighbours = vertex_neighbours(mesh);
        let mut uf = UnionFind::new(mesh.positions.len());
        let mut touched = vec![false; mesh.positions.len()];
        for (a, b) in short {
            // One collapse per vertex per round keeps the link test valid.
            if touched[a as usize]
                || touched[b as usize]
                || !link_condition(mesh, &neighbours, a, b)
            {
                continue;
            }
            touched[a as usize] = true;
            touched[b as usize] = true;
            uf.union(a, b);
        }
        for tri in &mut mesh.triangles {
            *tri = tri.map(|v| uf.find(v));
        }
    }
    let before = mesh.triangles.len();
    mesh.triangles
        .retain(|&[a, b, c]| a != b && b != c && c != a);
    SliverReport {
        needles: before - mesh.triangles.len(),
        ..Default::default()
    }
}

fn vertex_neighbours(mesh: &Mesh) -> FxHashMap<u32, Vec<u32>> {
    let mut out: FxHashMap<u32, Vec<u32>> = FxHashMap::default();
    for t in &mesh.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            if a != b {
                out.entry(a).or_default().push(b);
                out.entry(b).or_default().push(a);
            }
        }
    }
    for list in out.values_mut() {
        list.sort_unstable();
        list.dedup();
    }
    out
}

/// Collapsing a–b keeps the surface a manifold when the vertices adjacent to both are
/// exactly the apexes of the triangles on a–b.
fn link_condition(mesh: &Mesh, neighbours: &FxHashMap<u32, Vec<u32>>, a: u32, b: u32) -> bool {
    let empty = Vec::new();
    let na = neighbours.get(&a).unwrap_or(&empty);
    let nb = neighbours.get(&b).unwrap_or(&empty);
    let common: Vec<u32> = na
        .iter()
        .copied()
        .filter(|v| nb.binary_search(v).is_ok())
        .collect();
    let mut apexes: Vec<u32> = mesh
        .triangles
        .iter()
        .filter(|t| t.contains(&a) && t.contains(&b))
        .filter_map(|t| t.iter().copied().find(|&v| v != a && v != b))
        .collect();
    apexes.sort_unstable();
    apexes.dedup();
    common == apexes
}

/// Split the triangle across each cap's long edge at the cap's T-vertex and drop the
/// cap. Caps whose neighbour is itself a sliver wait for a later round, so that splits
/// always land on real triangles first.
fn split_caps(mesh: &mut Mesh, limit: f64) -> SliverReport {
    let mut report = SliverReport::default();
    // Directed half-edge → triangles using it (more than one only on broken input).
    let mut half: FxHashMap<(u32, u32), Vec<u32>> = FxHashMap::default();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            half.entry((tri[k], tri[(k + 1) % 3]))
                .or_default()
                .push(t as u32);
        }
    }
    let caps: Vec<usize> = (0..mesh.triangles.len())
        .filter(|&t| is_sliver(mesh, t, limit))
        .collect();
    let mut dead = vec![false; mesh.triangles.len()];
    let mut changed = vec![false; mesh.triangles.len()];
    let mut added: Vec<[u32; 3]> = Vec::new();
    for cap in caps {
        if dead[cap] || changed[cap] {
            continue;
        }
        let tri = mesh.triangles[cap];
        let [p0, p1, p2] = mesh.corners(cap);
        let lengths = [
            (p2 - p1).length_squared(),
            (p0 - p2).length_squared(),
            (p1 - p0).length_squared(),
        ];
        // The long edge is opposite vertex k: the cap runs t → p → q.
        let k = (0..3)
            .max_by(|&i, &j| lengths[i].total_cmp(&lengths[j]))
            .unwrap_or(0);
        let (t, p, q) = (tri[k], tri[(k + 1) % 3], tri[(k + 2) % 3]);
        // The cap must close its two short edges against one triangle each; on an
        // open or broken surface it is left for validation to report.
        let single = |key: (u32, u32)| half.get(&key).is_some_and(|u| u.len() == 1);
        if !single((p, t)) || !single((t, q)) {
            continue;
        }
        let Some(across) = half.get(&(q, p)) else {
            continue;
        };
        let twin = across
            .iter()
            .map(|&n| n as usize)
            .find(|&n| n != cap && !dead[n] && !changed[n] && mesh.triangles[n].contains(&t));
        if let Some(n) = twin {
            // The same three vertices the other way round: nothing is enclosed.
            dead[cap] = true;
            dead[n] = true;
            report.pairs += 1;
            continue;
        }
        let &[n] = &across[..] else {
            continue;
        };
        let n = n as usize;
        if n == cap || dead[n] || changed[n] {
            continue;
        }
        let nt = mesh.triangles[n];
        let m = (0..3).find(|&i| nt[i] == q).unwrap_or(0);
        let x = nt[(m + 2) % 3];
        if is_sliver(mesh, n, limit) || half.contains_key(&(t, x)) || half.contains_key(&(x, t)) {
            // Splitting would land on another sliver, or t–x is already an edge and
            // would be used four times.
            continue;
        }
        dead[cap] = true;
        changed[n] = true;
        mesh.triangles[n] = [q, t, x];
        added.push([t, p, x]);
        // t–x now exists; keep the edge test honest for later caps this round.
        half.insert((t, x), Vec::new());
        half.insert((x, t), Vec::new());
        report.caps += 1;
    }
    let mut i = 0;
    mesh.triangles.retain(|_| {
        i += 1;
        !dead[i - 1]
    });
    mesh.triangles.extend(added);
    report
}

/// Clusters of slivers larger than this are left for validation to report.
const MAX_CLUSTER: usize = 64;

/// Remove each cluster of slivers (joined through shared edges) whose vertices all
/// lie on one line, when splitting one cap at a time cannot: every cap's neighbour
/// across its long edge is another cap of the cluster (a fan of caps on a vertical
/// edge where a boolean met two copies of one wall, say). Such a cluster encloses
/// nothing, and its boundary runs along the line both ways: split into the line's
/// elementary pieces between consecutive cluster vertices, every piece is used once
/// in each direction. So the cluster is dropped and each real triangle along its
/// boundary is split, as a fan from its apex, at the cluster vertices that lie
/// within its edge; the pieces then close against each other. A cluster where that
/// would not close exactly (a piece used twice one way, an apex already joined to a
/// new vertex, a neighbour that is a sliver or borders the cluster twice) is left as
/// it is.
fn zip_collinear_clusters(mesh: &mut Mesh, limit: f64) -> SliverReport {
    let mut report = SliverReport::default();
    let n = mesh.triangles.len();
    let sliver: Vec<bool> = (0..n).map(|t| is_sliver(mesh, t, limit)).collect();
    let mut half: FxHashMap<(u32, u32), Vec<u32>> = FxHashMap::default();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        for k in 0..3 {
            half.entry((tri[k], tri[(k + 1) % 3]))
                .or_default()
                .push(t as u32);
        }
    }
    let mut seen = vec![false; n];
    let mut dead = vec![false; n];
    let mut replaced: FxHashMap<usize, Vec<[u32; 3]>> = FxHashMap::default();
    for start in 0..n {
        if !sliver[start] || seen[start] {
            continue;
        }
        // The cluster: slivers joined to `start` through edges, either direction.
        let mut cluster = vec![start];
        seen[start] = true;
        let mut head = 0;
        while head < cluster.len() {
            let tri = mesh.triangles[cluster[head]];
            head += 1;
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                for key in [(a, b), (b, a)] {
                    for &u in half.get(&key).into_iter().flatten() {
                        let u = u as usize;
                        if sliver[u] && !seen[u] {
                            seen[u] = true;
                            cluster.push(u);
                        }
                    }
                }
            }
        }
        if cluster.len() > MAX_CLUSTER {
            continue;
        }
        if let Some(zipped) = zip_cluster(mesh, &cluster, &half, &sliver, &replaced, limit) {
            for &t in &cluster {
                dead[t] = true;
            }
            report.caps += cluster.len();
            replaced.extend(zipped);
        }
    }
    if report.caps == 0 {
        return report;
    }
    let mut added = Vec::new();
    let mut kept = Vec::with_capacity(n);
    for (t, tri) in mesh.triangles.iter().enumerate() {
        if dead[t] {
            continue;
        }
        match replaced.remove(&t) {
            Some(fan) => added.extend(fan),
            None => kept.push(*tri),
        }
    }
    kept.extend(added);
    mesh.triangles = kept;
    report
}

/// The fans that replace the real triangles around one collinear cluster, or `None`
/// when the cluster cannot be zipped exactly (see [`zip_collinear_clusters`]).
fn zip_cluster(
    mesh: &Mesh,
    cluster: &[usize],
    half: &FxHashMap<(u32, u32), Vec<u32>>,
    sliver: &[bool],
    taken: &FxHashMap<usize, Vec<[u32; 3]>>,
    limit: f64,
) -> Option<Vec<(usize, Vec<[u32; 3]>)>> {
    let mut vertices: Vec<u32> = cluster.iter().flat_map(|&t| mesh.triangles[t]).collect();
    vertices.sort_unstable();
    vertices.dedup();
    if vertices.len() < 3 {
        return None;
    }
    let at = |v: u32| mesh.positions[v as usize];
    // The line through the two vertices farthest apart.
    let (mut from, mut to, mut longest) = (vertices[0], vertices[1], -1.0);
    for (i, &a) in vertices.iter().enumerate() {
        for &b in &vertices[i + 1..] {
            let d = at(a).distance_squared(at(b));
            if d > longest {
                (from, to, longest) = (a, b, d);
            }
        }
    }
    let origin = at(from);
    let direction = (at(to) - origin).try_normalize()?;
    let mut along: Vec<(f64, u32)> = Vec::with_capacity(vertices.len());
    for &v in &vertices {
        let offset = at(v) - origin;
        let s = offset.dot(direction);
        if (offset - direction * s).length() > limit {
            return None;
        }
        along.push((s, v));
    }
    along.sort_by(|a, b| a.0.total_cmp(&b.0));
    if along.windows(2).any(|w| w[1].0 - w[0].0 < limit) {
        // Two vertices at one point: a needle's business, not this.
        return None;
    }
    let position: FxHashMap<u32, usize> = along
        .iter()
        .enumerate()
        .map(|(i, &(_, v))| (v, i))
        .collect();
    let in_cluster = |t: u32| cluster.contains(&(t as usize));
    let mut fans: Vec<(usize, Vec<[u32; 3]>)> = Vec::new();
    // Directed elementary pieces (i → i + 1 or back) the fans use along the line.
    let mut pieces: FxHashMap<(usize, usize), u32> = FxHashMap::default();
    for &t in cluster {
        let tri = mesh.triangles[t];
        for k in 0..3 {
            let (a, b) = (tri[k], tri[(k + 1) % 3]);
            let inner = half
                .get(&(b, a))
                .is_some_and(|users| users.iter().any(|&u| in_cluster(u)));
            if inner {
                continue;
            }
            // A boundary edge: one real triangle across it, (b, a, x).
            let across = half.get(&(b, a))?;
            let &[real] = &across[..] else {
                return None;
            };
            let real = real as usize;
            if sliver[real] || taken.contains_key(&real) || fans.iter().any(|f| f.0 == real) {
                return None;
            }
            let rt = mesh.triangles[real];
            let m = (0..3).find(|&i| rt[i] == b)?;
            if rt[(m + 1) % 3] != a {
                return None;
            }
            let x = rt[(m + 2) % 3];
            let (ib, ia) = (position[&b], position[&a]);
            let chain: Vec<u32> = if ib < ia {
                (ib..=ia).map(|i| along[i].1).collect()
            } else {
                (ia..=ib).rev().map(|i| along[i].1).collect()
            };
            for &c in &chain[1..chain.len() - 1] {
                if half.contains_key(&(c, x)) || half.contains_key(&(x, c)) {
                    return None;
                }
            }
            let mut fan = Vec::with_capacity(chain.len() - 1);
            for w in chain.windows(2) {
                fan.push([w[0], w[1], x]);
                *pieces
                    .entry((position[&w[0]], position[&w[1]]))
                    .or_default() += 1;
            }
            fans.push((real, fan));
        }
    }
    // Closed only if every elementary piece is used exactly once each way.
    let closed = (0..along.len() - 1).all(|i| {
        pieces.get(&(i, i + 1)).copied().unwrap_or(0) == 1
            && pieces.get(&(i + 1, i)).copied().unwrap_or(0) == 1
    }) && pieces.len() == 2 * (along.len() - 1);
    closed.then_some(fans)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DVec3;

    fn tol() -> ValidationTolerances {
        ValidationTolerances { epsilon: 1e-4 }
    }

    /// A tetrahedron whose edge 0–1 carries an extra vertex 4 in its middle, closed by
    /// a zero-area cap (0, 4, 1) on one side: the mesh is closed and oriented.
    fn capped_tetrahedron() -> Mesh {
        let positions = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(0.5, 0.0, 0.0),
        ];
        // Outward tetrahedron [0,2,1], [0,1,3], [1,2,3], [0,3,2] with face [0,1,3]
        // split at 4 into [0,4,3], [4,1,3]; the cap [4,0,1] closes 0–4–1 against the
        // unsplit [0,2,1].
        let triangles = vec![
            [0, 2, 1],
            [0, 4, 3],
            [4, 1, 3],
            [1, 2, 3],
            [0, 3, 2],
            [4, 0, 1],
        ];
        Mesh::new(positions, triangles)
    }

    fn closed_and_oriented(mesh: &Mesh) -> bool {
        let mut half: FxHashMap<(u32, u32), usize> = FxHashMap::default();
        for t in &mesh.triangles {
            for k in 0..3 {
                *half.entry((t[k], t[(k + 1) % 3])).or_default() += 1;
            }
        }
        half.iter()
            .all(|(&(a, b), &n)| n == 1 && half.get(&(b, a)) == Some(&1))
    }

    #[test]
    fn cap_is_split_into_its_neighbour() {
        let mut mesh = capped_tetrahedron();
        assert!(closed_and_oriented(&mesh));
        let volume = mesh.signed_volume();
        let report = remove_slivers(&mut mesh, &tol());
        assert_eq!(report.caps, 1, "{report:?}");
        assert_eq!(mesh.triangles.len(), 6);
        assert!(closed_and_oriented(&mesh));
        assert!((mesh.signed_volume() - volume).abs() < 1e-15);
        assert!((0..6).all(|t| !is_sliver(&mesh, t, tol().degenerate_height())));
    }

    #[test]
    fn collapsed_triangle_is_dropped() {
        // The tetrahedron plus a triangle whose edge 0–0 collapsed in the weld.
        let positions = capped_tetrahedron().positions;
        let mut mesh = Mesh::new(
            positions,
            vec![[0, 2, 1], [0, 1, 3], [1, 2, 3], [0, 3, 2], [0, 0, 1]],
        );
        let report = remove_slivers(&mut mesh, &tol());
        assert_eq!(report.needles, 1);
        assert_eq!(mesh.triangles.len(), 4);
        assert!(closed_and_oriented(&mesh));
    }

    #[test]
    fn short_edge_is_collapsed() {
        // The same, with vertex 4 a hair from vertex 0: edge 0–4 is a needle's.
        let mut mesh = capped_tetrahedron();
        mesh.positions[4] = DVec3::new(1e-9, 0.0, 0.0);
        let volume = mesh.signed_volume();
        let report = remove_slivers(&mut mesh, &tol());
        assert!(report.total() >= 2, "{report:?}");
        assert!(closed_and_oriented(&mesh));
        assert_eq!(mesh.triangles.len(), 4);
        assert!((mesh.signed_volume() - volume).abs() < 1e-12);
    }

    #[test]
    fn double_sided_sliver_pair_is_dropped() {
        // A zero-area fin, both sides, hanging on edge 0–1 of the tetrahedron.
        let positions = capped_tetrahedron().positions;
        let mut mesh = Mesh::new(
            positions,
            vec![
                [0, 2, 1],
                [0, 1, 3],
                [1, 2, 3],
                [0, 3, 2],
                [0, 4, 1],
                [1, 4, 0],
            ],
        );
        let report = remove_slivers(&mut mesh, &tol());
        assert_eq!(report.pairs, 1, "{report:?}");
        assert_eq!(mesh.triangles.len(), 4);
        assert!(closed_and_oriented(&mesh));
    }

    /// The tetrahedron's edge 0–1 carries vertices 4, 5 (x = 0.3, 0.5) on the face
    /// [0, 2, 1] and 6 (x = 0.8) on the face [0, 1, 3]; three zero-area caps close the
    /// two chains against each other, each with another cap across its long edge (as
    /// a boolean left them on the corpus keep's variant). Split one at a time, they
    /// would wait for each other for ever; zipped as a cluster, they go.
    fn fan_of_caps() -> Mesh {
        let mut positions = capped_tetrahedron().positions;
        positions[4] = DVec3::new(0.3, 0.0, 0.0);
        positions.push(DVec3::new(0.5, 0.0, 0.0));
        positions.push(DVec3::new(0.8, 0.0, 0.0));
        let triangles = vec![
            // [0, 2, 1] split along 1 → 5 → 4 → 0.
            [2, 1, 5],
            [2, 5, 4],
            [2, 4, 0],
            // [0, 1, 3] split along 0 → 6 → 1.
            [0, 6, 3],
            [6, 1, 3],
            [1, 2, 3],
            [0, 3, 2],
            // The caps: long edges 0–5, 1–0 and 0–1.
            [0, 4, 5],
            [5, 1, 0],
            [1, 6, 0],
        ];
        Mesh::new(positions, triangles)
    }

    #[test]
    fn a_fan_of_caps_on_one_line_is_zipped() {
        let mut mesh = fan_of_caps();
        assert!(closed_and_oriented(&mesh));
        let volume = mesh.signed_volume();
        assert!((volume - 1.0 / 6.0).abs() < 1e-12);
        let limit = tol().degenerate_height();
        // One cap at a time cannot: every cap's neighbour is a cap.
        let mut alone = mesh.clone();
        assert_eq!(split_caps(&mut alone, limit).total(), 0);
        let report = remove_slivers(&mut mesh, &tol());
        assert_eq!(report.caps, 3, "{report:?}");
        assert!(closed_and_oriented(&mesh));
        assert_eq!(mesh.triangles.len(), 10);
        assert!((mesh.signed_volume() - volume).abs() < 1e-15);
        assert!((0..mesh.triangles.len()).all(|t| !is_sliver(&mesh, t, limit)));
    }

    #[test]
    fn a_cluster_on_an_open_surface_is_left_alone() {
        // Without the triangle across the cap edge 1 → 6 the fans cannot close.
        let mut mesh = fan_of_caps();
        mesh.triangles.retain(|t| *t != [6, 1, 3]);
        let before = mesh.triangles.clone();
        let report = zip_collinear_clusters(&mut mesh, tol().degenerate_height());
        assert_eq!(report.total(), 0);
        assert_eq!(mesh.triangles, before);
    }

    #[test]
    fn note_counts_every_sliver() {
        let report = SliverReport {
            needles: 2,
            caps: 3,
            pairs: 1,
            kept_apart: 0,
        };
        assert_eq!(report.total(), 7);
        let note = report.note().unwrap();
        assert!(note.starts_with("removed 7 slivers"), "{note}");
        assert_eq!(SliverReport::default().note(), None);
    }
}
