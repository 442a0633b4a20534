//! Welding: vertices closer than ε become one vertex (DESIGN.md, "Load").

use glam::DVec3;
use rustc_hash::FxHashMap;

use super::Mesh;

/// Merge vertices within `epsilon` of an earlier kept vertex. Returns the welded mesh
/// (unused vertices dropped) and how many vertices at a *different* position were
/// merged away (exact copies, as in STL's triangle soup, are not counted). Triangles
/// that collapse keep their repeated indices so validation can report them.
pub fn weld(mesh: &Mesh, epsilon: f64) -> (Mesh, usize) {
    let (welded, merged, _) = weld_apart(mesh, epsilon, &[]);
    (welded, merged)
}

/// [`weld`], except that the vertices marked in `apart` (by input index; missing
/// entries count as unmarked) are neither merged nor merged into. Also returns the
/// welded index of every input vertex (`u32::MAX` for unused ones).
pub fn weld_apart(mesh: &Mesh, epsilon: f64, apart: &[bool]) -> (Mesh, usize, Vec<u32>) {
    let cell = epsilon.max(f64::MIN_POSITIVE);
    let key = |p: DVec3| -> [i64; 3] {
        let q = (p / cell).floor();
        [q.x as i64, q.y as i64, q.z as i64]
    };
    // Grid cells hold a chain of kept vertices: the head here, the rest in `next`.
    let mut grid: FxHashMap<[i64; 3], u32> = FxHashMap::default();
    let mut next: Vec<u32> = Vec::new();
    let mut kept: Vec<DVec3> = Vec::new();
    let mut remap = vec![u32::MAX; mesh.positions.len()];
    let mut used = vec![false; mesh.positions.len()];
    for tri in &mesh.triangles {
        for &v in tri {
            used[v as usize] = true;
        }
    }
    let mut exact: FxHashMap<[u64; 3], u32> = FxHashMap::default();
    let eps2 = epsilon * epsilon;
    let mut merged = 0;
    for (i, &p) in mesh.positions.iter().enumerate() {
        if !used[i] {
            continue;
        }
        if apart.get(i).copied().unwrap_or(false) {
            // Merged with exact copies only; never in the grid, so never merged into.
            let bits = [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
            remap[i] = *exact.entry(bits).or_insert_with(|| {
                kept.push(p);
                next.push(u32::MAX);
                kept.len() as u32 - 1
            });
            continue;
        }
        let k = key(p);
        // The earliest kept vertex within ε, not the first one the cell scan meets:
        // which cells a point's neighbours fall in changes with rotation and
        // translation, the input order does not.
        let mut found: Option<u32> = None;
        for dx in -1..=1 {
            for dy in -1..=1 {
                for dz in -1..=1 {
                    let mut j = grid
                        .get(&[k[0] + dx, k[1] + dy, k[2] + dz])
                        .copied()
                        .unwrap_or(u32::MAX);
                    while j != u32::MAX {
                        if found.is_none_or(|f| j < f)
                            && kept[j as usize].distance_squared(p) <= eps2
                        {
                            found = Some(j);
                        }
                        j = next[j as usize];
                    }
                }
            }
        }
        remap[i] = match found {
            Some(j) => {
                if kept[j as usize] != p {
                    merged += 1;
                }
                j
            }
            None => {
                let j = kept.len() as u32;
                kept.push(p);
                next.push(grid.insert(k, j).unwrap_or(u32::MAX));
                j
            }
        };
    }
    let triangles = mesh
        .triangles
        .iter()
        .map(|t| t.map(|v| remap[v as usize]))
        .collect();
    (
        Mesh {
            positions: kept,
            triangles,
        },
        merged,
        remap,
    )
}
