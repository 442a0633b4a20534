//! `--repair`: drop degenerate and duplicated triangles, make orientation consistent,
//! turn inside-out bodies outward and fill simple holes. Every change is reported.

use std::collections::HashMap;

use glam::DVec3;

use super::Mesh;
use super::topology;
use super::validate::{self, ValidationTolerances};

/// What a repair changed, for the user.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RepairReport {
    pub welded_vertices: usize,
    pub removed_degenerate: usize,
    pub removed_duplicates: usize,
    pub flipped_triangles: usize,
    pub reversed_bodies: usize,
    pub filled_holes: usize,
    pub fill_triangles: usize,
}

impl RepairReport {
    /// One line per change made; empty when nothing changed.
    pub fn lines(&self) -> Vec<String> {
        let mut out = Vec::new();
        let mut add = |n: usize, text: String| {
            if n > 0 {
                out.push(text);
            }
        };
        add(
            self.welded_vertices,
            format!("welded {} vertices within ε", self.welded_vertices),
        );
        add(
            self.removed_degenerate,
            format!("removed {} degenerate triangles", self.removed_degenerate),
        );
        add(
            self.removed_duplicates,
            format!("removed {} duplicated triangles", self.removed_duplicates),
        );
        add(
            self.flipped_triangles,
            format!(
                "flipped {} triangles to agree with their neighbours",
                self.flipped_triangles
            ),
        );
        add(
            self.reversed_bodies,
            format!("turned {} inside-out bodies outward", self.reversed_bodies),
        );
        add(
            self.filled_holes,
            format!(
                "filled {} holes with {} triangles",
                self.filled_holes, self.fill_triangles
            ),
        );
        out
    }
}

/// Repair a welded mesh in place. Holes whose boundary is not a simple loop stay, and
/// validation afterwards reports them.
pub fn repair(mesh: &mut Mesh, tol: &ValidationTolerances, report: &mut RepairReport) {
    remove_degenerate(mesh, tol, report);
    remove_duplicates(mesh, report);
    // Orientation first: a hole's boundary loop is only a consistent cycle once its
    // neighbours agree; the fill then continues their orientation.
    orient(mesh, report);
    fill_holes(mesh, report);
    orient(mesh, report);
}

fn remove_degenerate(mesh: &mut Mesh, tol: &ValidationTolerances, report: &mut RepairReport) {
    let degenerate = validate::degenerate_triangles(mesh, tol);
    report.removed_degenerate += degenerate.len();
    let mut drop = vec![false; mesh.triangles.len()];
    for t in degenerate {
        drop[t as usize] = true;
    }
    let mut i = 0;
    mesh.triangles.retain(|_| {
        i += 1;
        !drop[i - 1]
    });
}

/// Two triangles on the same three vertices: same orientation, keep one; opposite
/// orientation (an internal double wall), drop both.
fn remove_duplicates(mesh: &mut Mesh, report: &mut RepairReport) {
    let mut seen: HashMap<[u32; 3], Vec<usize>> = HashMap::new();
    for (t, tri) in mesh.triangles.iter().enumerate() {
        let mut key = *tri;
        key.sort_unstable();
        seen.entry(key).or_default().push(t);
    }
    let mut drop = vec![false; mesh.triangles.len()];
    for list in seen.values().filter(|l| l.len() > 1) {
        let canonical = |t: usize| {
            let tri = mesh.triangles[t];
            let m = (0..3).min_by_key(|&k| tri[k]).unwrap_or(0);
            [tri[m], tri[(m + 1) % 3], tri[(m + 2) % 3]]
        };
        let first = canonical(list[0]);
        let same: Vec<usize> = list
            .iter()
            .copied()
            .filter(|&t| canonical(t) == first)
            .collect();
        let opposite: Vec<usize> = list
            .iter()
            .copied()
            .filter(|&t| canonical(t) != first)
            .collect();
        let pairs = same.len().min(opposite.len());
        for &t in same.iter().take(pairs).chain(opposite.iter().take(pairs)) {
            drop[t] = true;
        }
        // Of what is left, one copy stays.
        let rest: Vec<usize> = if same.len() > pairs {
            same[pairs..].to_vec()
        } else {
            opposite[pairs..].to_vec()
        };
        for &t in rest.iter().skip(1) {
            drop[t] = true;
        }
    }
    let removed = drop.iter().filter(|&&d| d).count();
    report.removed_duplicates += removed;
    let mut i = 0;
    mesh.triangles.retain(|_| {
        i += 1;
        !drop[i - 1]
    });
}

fn fill_holes(mesh: &mut Mesh, report: &mut RepairReport) {
    let edges = topology::edge_uses(mesh);
    for hole in topology::boundary_loops(&edges) {
        report.filled_holes += 1;
        if hole.len() == 3 {
            mesh.triangles.push([hole[0], hole[1], hole[2]]);
            report.fill_triangles += 1;
            continue;
        }
        // A fan from the loop's centroid: valid topology for any simple loop, and flat
        // for planar holes.
        let center = hole
            .iter()
            .map(|&v| mesh.positions[v as usize])
            .sum::<DVec3>()
            / hole.len() as f64;
        let c = mesh.positions.len() as u32;
        mesh.positions.push(center);
        for k in 0..hole.len() {
            mesh.triangles
                .push([hole[k], hole[(k + 1) % hole.len()], c]);
            report.fill_triangles += 1;
        }
    }
}

fn orient(mesh: &mut Mesh, report: &mut RepairReport) {
    let edges = topology::edge_uses(mesh);
    let (flips, _) = validate::orientation_flips(mesh, &edges);
    report.flipped_triangles += flips.len();
    for t in flips {
        mesh.triangles[t as usize].swap(1, 2);
    }
    let edges = topology::edge_uses(mesh);
    let (body_of, count) = topology::bodies(mesh, &edges);
    let measures = validate::body_measures(mesh, &body_of, count);
    let reverse: Vec<bool> = (0..count)
        .map(|b| measures[b].0 < 0.0 && !validate::is_cavity(mesh, &body_of, b as u32))
        .collect();
    report.reversed_bodies += reverse.iter().filter(|&&r| r).count();
    for (t, tri) in mesh.triangles.iter_mut().enumerate() {
        if reverse[body_of[t] as usize] {
            tri.swap(1, 2);
        }
    }
}
