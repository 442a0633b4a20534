//! Validation: is the welded mesh a closed, consistently oriented 2-manifold with
//! positive volume? Every defect is reported with its count and one location.

use std::collections::VecDeque;
use std::fmt;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::Mesh;
use super::topology::{self, EdgeUses};

/// What is wrong with a mesh.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DefectKind {
    /// A coordinate is NaN or infinite.
    NonFiniteVertex,
    /// A triangle with a repeated vertex (after welding) or all three vertices on one
    /// line.
    DegenerateTriangle,
    /// An edge used by one triangle only: the surface has a hole.
    BoundaryEdge,
    /// An edge used by three or more triangles.
    NonManifoldEdge,
    /// A vertex where separate sheets of the surface touch.
    NonManifoldVertex,
    /// A triangle whose orientation disagrees with its neighbours.
    FlippedTriangle,
    /// A body that cannot be oriented at all (Möbius-like).
    NonOrientableBody,
    /// A closed body whose triangles all face inwards (negative volume).
    InsideOutBody,
    /// A closed body with (near) zero volume, e.g. a double-sided sheet.
    ZeroVolumeBody,
}

impl DefectKind {
    /// Human description of `count` occurrences.
    pub fn describe(self, count: usize) -> String {
        let s = if count == 1 { "" } else { "s" };
        match self {
            DefectKind::NonFiniteVertex => {
                format!("{count} vertex coordinate{s} not finite (NaN or infinite)")
            }
            DefectKind::DegenerateTriangle => format!("{count} degenerate triangle{s} (zero area)"),
            DefectKind::BoundaryEdge => format!("{count} boundary edge{s} (holes)"),
            DefectKind::NonManifoldEdge => {
                format!("{count} non-manifold edge{s} (shared by more than two triangles)")
            }
            DefectKind::NonManifoldVertex => format!(
                "{count} non-manifold vertex{}",
                if count == 1 { "" } else { "es" }
            ),
            DefectKind::FlippedTriangle => {
                format!("{count} flipped triangle{s} (oriented against their neighbours)")
            }
            DefectKind::NonOrientableBody => format!(
                "{count} non-orientable bod{}",
                if count == 1 { "y" } else { "ies" }
            ),
            DefectKind::InsideOutBody => format!(
                "{count} inside-out bod{} (negative volume)",
                if count == 1 { "y" } else { "ies" }
            ),
            DefectKind::ZeroVolumeBody => format!(
                "{count} bod{} with zero volume",
                if count == 1 { "y" } else { "ies" }
            ),
        }
    }
}

/// One kind of defect, how often it occurs, and where the first one is.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Defect {
    pub kind: DefectKind,
    pub count: usize,
    /// Location of the first occurrence (absent only for non-finite coordinates).
    pub location: Option<DVec3>,
}

impl fmt::Display for Defect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.kind.describe(self.count))?;
        if let Some(p) = self.location {
            write!(f, ", first at ({:.4}, {:.4}, {:.4})", p.x, p.y, p.z)?;
        }
        Ok(())
    }
}

/// Thresholds for [`validate`], in model units.
#[derive(Debug, Clone, Copy)]
pub struct ValidationTolerances {
    /// ε, the weld distance.
    pub epsilon: f64,
}

impl ValidationTolerances {
    /// A triangle whose smallest height is below this is degenerate: its vertices are
    /// collinear up to single-precision noise (1e-6 of the diagonal, ε/100).
    pub fn degenerate_height(&self) -> f64 {
        self.epsilon * 1e-2
    }
}

/// Per-triangle orientation flips that would make each body consistent: for each body,
/// the smaller side of the two-colouring of its triangles by relative orientation.
/// Returns the triangles to flip and the bodies (by first triangle) that cannot be
/// oriented. Only edges used by exactly two triangles take part.
pub fn orientation_flips(mesh: &Mesh, edges: &EdgeUses) -> (Vec<u32>, Vec<u32>) {
    let n = mesh.triangles.len();
    // Neighbour list: (other triangle, whether the pair agrees in orientation).
    let mut neighbours: Vec<Vec<(u32, bool)>> = vec![Vec::new(); n];
    for uses in edges.values() {
        if let [a, b] = uses[..] {
            let agree = a.ascending != b.ascending;
            neighbours[a.triangle as usize].push((b.triangle, agree));
            neighbours[b.triangle as usize].push((a.triangle, agree));
        }
    }
    for list in &mut neighbours {
        list.sort_unstable();
    }
    let mut parity: Vec<Option<bool>> = vec![None; n];
    let mut flips = Vec::new();
    let mut non_orientable = Vec::new();
    let mut queue = VecDeque::new();
    for seed in 0..n {
        if parity[seed].is_some() {
            continue;
        }
        parity[seed] = Some(false);
        queue.push_back(seed as u32);
        let mut members = vec![seed as u32];
        let mut contradiction = false;
        while let Some(t) = queue.pop_front() {
            let p = parity[t as usize].unwrap_or(false);
            for &(u, agree) in &neighbours[t as usize] {
                let want = if agree { p } else { !p };
                match parity[u as usize] {
                    None => {
                        parity[u as usize] = Some(want);
                        members.push(u);
                        queue.push_back(u);
                    }
                    Some(have) if have != want => contradiction = true,
                    Some(_) => {}
                }
            }
        }
        if contradiction {
            non_orientable.push(seed as u32);
            continue;
        }
        let flipped: Vec<u32> = members
            .iter()
            .copied()
            .filter(|&t| parity[t as usize] == Some(true))
            .collect();
        if flipped.len() * 2 <= members.len() {
            flips.extend(flipped);
        } else {
            flips.extend(
                members
                    .iter()
                    .copied()
                    .filter(|&t| parity[t as usize] == Some(false)),
            );
        }
    }
    flips.sort_unstable();
    (flips, non_orientable)
}

fn centroid(mesh: &Mesh, t: usize) -> DVec3 {
    let [a, b, c] = mesh.corners(t);
    (a + b + c) / 3.0
}

fn push(defects: &mut Vec<Defect>, kind: DefectKind, count: usize, location: Option<DVec3>) {
    if count > 0 {
        defects.push(Defect {
            kind,
            count,
            location,
        });
    }
}

/// Smallest height of triangle `t` (zero when two vertices coincide).
pub fn smallest_height(mesh: &Mesh, t: usize) -> f64 {
    let [a, b, c] = mesh.corners(t);
    let longest = (b - a).length().max((c - b).length()).max((a - c).length());
    if longest == 0.0 {
        return 0.0;
    }
    (b - a).cross(c - a).length() / longest
}

/// Triangles that are degenerate: a repeated vertex index or collinear vertices.
pub fn degenerate_triangles(mesh: &Mesh, tol: &ValidationTolerances) -> Vec<u32> {
    let limit = tol.degenerate_height();
    (0..mesh.triangles.len())
        .filter(|&t| {
            let [a, b, c] = mesh.triangles[t];
            a == b || b == c || c == a || smallest_height(mesh, t) < limit
        })
        .map(|t| t as u32)
        .collect()
}

/// Every defect of a welded mesh, in a fixed order (cheap structural checks first).
/// An empty result means the mesh is a valid solid.
pub fn validate(mesh: &Mesh, tol: &ValidationTolerances) -> Vec<Defect> {
    let mut defects = Vec::new();
    let non_finite = mesh
        .triangles
        .iter()
        .flatten()
        .filter(|&&v| !mesh.positions[v as usize].is_finite())
        .count();
    if non_finite > 0 {
        // Nothing geometric can be measured on such a mesh.
        push(&mut defects, DefectKind::NonFiniteVertex, non_finite, None);
        return defects;
    }

    let degenerate = degenerate_triangles(mesh, tol);
    push(
        &mut defects,
        DefectKind::DegenerateTriangle,
        degenerate.len(),
        degenerate.first().map(|&t| centroid(mesh, t as usize)),
    );

    let edges = topology::edge_uses(mesh);
    let mut boundary: Vec<(u32, u32)> = Vec::new();
    let mut non_manifold: Vec<(u32, u32)> = Vec::new();
    for (key, uses) in edges.iter() {
        match uses.len() {
            1 => boundary.push(key),
            2 => {}
            _ => non_manifold.push(key),
        }
    }
    let midpoint =
        |(a, b): (u32, u32)| (mesh.positions[a as usize] + mesh.positions[b as usize]) * 0.5;
    push(
        &mut defects,
        DefectKind::BoundaryEdge,
        boundary.len(),
        boundary.first().map(|&e| midpoint(e)),
    );
    push(
        &mut defects,
        DefectKind::NonManifoldEdge,
        non_manifold.len(),
        non_manifold.first().map(|&e| midpoint(e)),
    );

    if boundary.is_empty() && non_manifold.is_empty() {
        let vertices = topology::non_manifold_vertices(mesh, &edges);
        push(
            &mut defects,
            DefectKind::NonManifoldVertex,
            vertices.len(),
            vertices.first().map(|&v| mesh.positions[v as usize]),
        );
    }

    let (flips, non_orientable) = orientation_flips(mesh, &edges);
    push(
        &mut defects,
        DefectKind::FlippedTriangle,
        flips.len(),
        flips.first().map(|&t| centroid(mesh, t as usize)),
    );
    push(
        &mut defects,
        DefectKind::NonOrientableBody,
        non_orientable.len(),
        non_orientable.first().map(|&t| centroid(mesh, t as usize)),
    );

    // Volumes mean something only for closed, consistently oriented bodies.
    if defects.is_empty() {
        let (inside_out, zero) = body_volume_defects(mesh, &edges, tol);
        push(
            &mut defects,
            DefectKind::InsideOutBody,
            inside_out.len(),
            inside_out.first().copied(),
        );
        push(
            &mut defects,
            DefectKind::ZeroVolumeBody,
            zero.len(),
            zero.first().copied(),
        );
    }
    defects
}

/// Signed volume and area of each body, in body order.
pub fn body_measures(mesh: &Mesh, body_of: &[u32], body_count: usize) -> Vec<(f64, f64)> {
    let origin = mesh
        .bounding_box()
        .map(|b| b.center())
        .unwrap_or(DVec3::ZERO);
    let mut measures = vec![(0.0, 0.0); body_count];
    for t in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.corners(t);
        let entry = &mut measures[body_of[t] as usize];
        entry.0 += (a - origin).dot((b - origin).cross(c - origin)) / 6.0;
        entry.1 += 0.5 * (b - a).cross(c - a).length();
    }
    measures
}

/// Locations of inside-out bodies and of bodies thinner than ε (zero volume).
fn body_volume_defects(
    mesh: &Mesh,
    edges: &EdgeUses,
    tol: &ValidationTolerances,
) -> (Vec<DVec3>, Vec<DVec3>) {
    let (body_of, count) = topology::bodies(mesh, edges);
    let measures = body_measures(mesh, &body_of, count);
    let mut first_triangle = vec![usize::MAX; count];
    for (t, &b) in body_of.iter().enumerate() {
        if first_triangle[b as usize] == usize::MAX {
            first_triangle[b as usize] = t;
        }
    }
    let mut inside_out = Vec::new();
    let mut zero = Vec::new();
    for (b, &(volume, area)) in measures.iter().enumerate() {
        let location = centroid(mesh, first_triangle[b]);
        // A slab of thickness below ε has volume below area·ε/2.
        if volume.abs() <= 0.5 * area * tol.epsilon {
            zero.push(location);
        } else if volume < 0.0 && !is_cavity(mesh, &body_of, b as u32) {
            inside_out.push(location);
        }
    }
    (inside_out, zero)
}

/// A negative body is a cavity (valid) when it lies inside the other bodies: the
/// winding number of one of its vertices with respect to the rest is about one.
pub fn is_cavity(mesh: &Mesh, body_of: &[u32], body: u32) -> bool {
    let Some(t) = body_of.iter().position(|&b| b == body) else {
        return false;
    };
    let probe = mesh.positions[mesh.triangles[t][0] as usize];
    let others = (0..mesh.triangles.len()).filter(|&u| body_of[u] != body);
    winding_number(mesh, others, probe) > 0.5
}

/// Generalized winding number of `point` with respect to a set of triangles: the sum
/// of their signed solid angles over 4π (van Oosterom–Strackee).
pub fn winding_number(mesh: &Mesh, triangles: impl Iterator<Item = usize>, point: DVec3) -> f64 {
    let mut total = 0.0;
    for t in triangles {
        let [a, b, c] = mesh.corners(t).map(|p| p - point);
        let (la, lb, lc) = (a.length(), b.length(), c.length());
        let numerator = a.dot(b.cross(c));
        let denominator = la * lb * lc + a.dot(b) * lc + b.dot(c) * la + c.dot(a) * lb;
        total += 2.0 * numerator.atan2(denominator);
    }
    total / (4.0 * std::f64::consts::PI)
}
