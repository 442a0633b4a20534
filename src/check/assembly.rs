//! Assembly order (DESIGN.md, "Checks", assembly): an order in which every piece goes
//! into its final place by one straight motion from far away, without passing through
//! the pieces already placed, bottom-up where there is a choice.
//!
//! Blocking is decided once per (piece, direction, other piece) by casting rays: the
//! insertion of piece i along d, run backwards, is i leaving along −d; it collides
//! with a placed piece j when a ray from i along −d meets j, or a ray from j along d
//! meets i (rays from both sides catch thin features of either piece). Rays start at
//! every vertex and inside every triangle, so only an edge-against-edge collision
//! between features smaller than a triangle can slip between them. The order is then
//! built on these relations alone, so ~500 pieces cost one pass of ray casts.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Duration;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::sampling::surface_samples;
use super::{CheckError, positive};
use crate::mesh::bvh::Bvh;
use crate::mesh::{BoundingBox, Mesh};
use crate::progress::{self, Progress};

/// Area-proportional ray origins per piece, on top of one per vertex and triangle.
const EXTRA_SAMPLES_PER_PIECE: usize = 64;

/// One piece put in place.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AssemblyStep {
    /// Index into the pieces passed to [`assembly_order`].
    pub piece: usize,
    /// The direction of the insertion motion, as passed in (−z: lowered from above).
    pub direction: DVec3,
}

/// The result of [`assembly_order`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AssemblyOrder {
    /// Pieces in the order they are put in. When some pieces are stuck, these steps
    /// assume the stuck ones are already in place (e.g. glued as one part).
    pub steps: Vec<AssemblyStep>,
    /// Pieces that cannot go in by a straight motion in any order (ascending).
    pub stuck: Vec<usize>,
}

impl AssemblyOrder {
    pub fn complete(&self) -> bool {
        self.stuck.is_empty()
    }
}

/// Find an assembly order for `pieces` (meshes in their final places) using insertion
/// motions along `directions` (tried in the order given). Pieces that touch or are
/// separated by a gap do not collide; `clearance_tolerance` is how much overlap still
/// counts as touching (each piece is shrunk by half of it before the test).
///
/// Greedy: at each step, among the pieces that can go in now, take the one lowest in
/// z (ties by index) whose placement still leaves an order for the rest, with the
/// first direction that works. Whether an order for the rest exists is decided by
/// disassembly, which is exact here: a piece that can leave stays able to leave when
/// others are gone first, so removing any removable piece never hurts.
pub fn assembly_order(
    pieces: &[Mesh],
    directions: &[DVec3],
    clearance_tolerance: f64,
) -> Result<AssemblyOrder, CheckError> {
    assembly_order_with_progress(
        pieces,
        directions,
        clearance_tolerance,
        &mut progress::ignore,
    )
}

/// [`assembly_order`], reporting the (piece, direction) pairs whose blockers are
/// known as `"checking assembly"`: the ray casts, nearly all of its time (a minute
/// for the 192 printed parts of the corpus castle keep).
pub fn assembly_order_with_progress(
    pieces: &[Mesh],
    directions: &[DVec3],
    clearance_tolerance: f64,
    progress: Progress,
) -> Result<AssemblyOrder, CheckError> {
    positive("clearance tolerance", clearance_tolerance)?;
    if directions.is_empty() {
        return Err(CheckError::NoDirections);
    }
    let units = directions
        .iter()
        .enumerate()
        .map(|(index, d)| {
            let unit = d.normalize_or_zero();
            if unit == DVec3::ZERO || !unit.is_finite() {
                Err(CheckError::BadDirection { index })
            } else {
                Ok(unit)
            }
        })
        .collect::<Result<Vec<_>, _>>()?;
    let blocking = Blocking::compute(pieces, &units, clearance_tolerance, progress);
    let lowest_z: Vec<f64> = pieces
        .iter()
        .map(|m| m.bounding_box().map_or(f64::INFINITY, |b| b.min.z))
        .collect();
    Ok(blocking.order(&lowest_z, directions))
}

/// What a piece offers to the ray tests.
struct Probe {
    bvh: Bvh,
    /// Bounding box shrunk by the half tolerance; `None` for an empty piece.
    bounds: Option<BoundingBox>,
    /// Ray origins: every vertex and surface samples, moved inwards by the half
    /// tolerance so that rays from faces in contact run just inside, not along, them.
    origins: Vec<DVec3>,
}

impl Probe {
    fn new(mesh: &Mesh, inset: f64) -> Probe {
        // Each vertex is probed from just inside its largest incident triangle,
        // moved in along that triangle's normal: at the tip of a sliver the mean
        // of the incident normals can point anywhere, even out of the piece.
        let mut largest: Vec<Option<(f64, usize)>> = vec![None; mesh.positions.len()];
        for (t, tri) in mesh.triangles.iter().enumerate() {
            let area = mesh.area_vector(t).length();
            for &v in tri {
                let slot = &mut largest[v as usize];
                if slot.is_none_or(|(a, _)| area > a) {
                    *slot = Some((area, t));
                }
            }
        }
        let bvh = Bvh::new(mesh);
        // Moved in by the inset, but never past half the piece's own thickness
        // there: at the tip of a thin wedge a full inset crosses the wedge, and a
        // ray from the neighbour it lands in meets that neighbour's own far side
        // (a window's frame was "blocked" by the wall's 0.01 mm rims around it).
        let inward = |point: DVec3, normal: DVec3| -> DVec3 {
            let direction = -normal;
            if direction == DVec3::ZERO {
                return point;
            }
            let depth = bvh
                .first_hit(mesh, point, direction, 2.0 * inset, |_, d| d > 1e-9)
                .map_or(inset, |hit| (0.5 * hit.distance).min(inset));
            point + direction * depth
        };
        let vertices: Vec<DVec3> = largest
            .iter()
            .enumerate()
            .filter_map(|(v, slot)| slot.map(|(_, t)| (v, t)))
            .map(|(v, t)| {
                let [a, b, c] = mesh.corners(t);
                let corner = mesh.positions[v];
                let start = corner + ((a + b + c) / 3.0 - corner) * 1e-3;
                inward(start, mesh.triangle_normal(t))
            })
            .collect();
        let samples: Vec<DVec3> = surface_samples(mesh, EXTRA_SAMPLES_PER_PIECE)
            .into_iter()
            .map(|s| inward(s.point, mesh.triangle_normal(s.triangle as usize)))
            .collect();
        let origins = vertices.into_iter().chain(samples).collect();
        let bounds = mesh.bounding_box().map(|b| {
            let center = b.center();
            BoundingBox {
                min: (b.min + inset).min(center),
                max: (b.max - inset).max(center),
            }
        });
        Probe {
            bvh,
            bounds,
            origins,
        }
    }

    /// Does some ray from this piece's origins along `direction` meet `other`?
    fn rays_hit(&self, direction: DVec3, other: &Probe, other_mesh: &Mesh) -> bool {
        let mut stack = Vec::with_capacity(64);
        self.origins
            .iter()
            .any(|&o| other.bvh.hits_any(other_mesh, o, direction, &mut stack))
    }
}

/// Can box `moving`, translated by t·`direction` for some t > 0, overlap `fixed` with
/// positive volume? (Boxes that only touch do not.)
fn sweep_overlaps(moving: &BoundingBox, direction: DVec3, fixed: &BoundingBox) -> bool {
    let (mut t_min, mut t_max) = (0.0f64, f64::INFINITY);
    for k in 0..3 {
        // Offsets along axis k at which the two intervals overlap: (low, high), open.
        let low = fixed.min[k] - moving.max[k];
        let high = fixed.max[k] - moving.min[k];
        let d = direction[k];
        if d.abs() < 1e-12 {
            if !(low < 0.0 && 0.0 < high) {
                return false;
            }
            continue;
        }
        let (a, b) = (low / d, high / d);
        t_min = t_min.max(a.min(b));
        t_max = t_max.min(a.max(b));
    }
    t_min < t_max
}

/// Pairwise blocking: `blockers[i][d]` are the pieces that, once placed, stop piece i
/// from going in along direction d; `blocked_by[j]` lists those (i, d) for each j.
struct Blocking {
    blockers: Vec<Vec<Vec<usize>>>,
    blocked_by: Vec<Vec<(usize, usize)>>,
    direction_count: usize,
}

impl Blocking {
    fn compute(
        pieces: &[Mesh],
        directions: &[DVec3],
        tolerance: f64,
        progress: Progress,
    ) -> Blocking {
        const WHAT: &str = "checking assembly";
        let probes: Vec<Probe> = pieces
            .iter()
            .map(|m| Probe::new(m, 0.5 * tolerance))
            .collect();
        let n = pieces.len();
        // (piece, direction) pairs done, counted by the threads below.
        let done = AtomicUsize::new(0);
        let of = n * directions.len();
        progress(WHAT, 0, of);
        // Piece i leaving along −d meets piece j exactly when j leaving along d
        // meets i: the same relative motion, the same boxes and the same rays. So a
        // direction and its opposite (the 26 come in such pairs) are decided
        // together, each pair of pieces once: `rows[0][i]` lists the pieces that
        // block i along d, `rows[1][j]` those that block j along −d.
        let blocking_along = |insertion: DVec3, both: bool| -> [Vec<Vec<usize>>; 2] {
            let removal = -insertion;
            let mut rows = [vec![Vec::new(); n], vec![Vec::new(); n]];
            for i in 0..n {
                if let Some(bi) = probes[i].bounds {
                    for j in (0..n).filter(|&j| j != i) {
                        let blocks = probes[j].bounds.is_some_and(|bj| {
                            sweep_overlaps(&bi, removal, &bj)
                                && (probes[i].rays_hit(removal, &probes[j], &pieces[j])
                                    || probes[j].rays_hit(insertion, &probes[i], &pieces[i]))
                        });
                        if blocks {
                            rows[0][i].push(j);
                            if both {
                                rows[1][j].push(i);
                            }
                        }
                    }
                }
                done.fetch_add(1 + both as usize, Ordering::Relaxed);
            }
            rows
        };
        // Each direction with its opposite, when that is among them too (then only
        // the first of the two is a job).
        let opposite: Vec<Option<usize>> = directions
            .iter()
            .map(|&d| directions.iter().position(|&e| e == -d))
            .collect();
        let jobs: Vec<(usize, Option<usize>)> = (0..directions.len())
            .filter(|&d| opposite[d].is_none_or(|o| o > d))
            .map(|d| (d, opposite[d]))
            .collect();
        // The jobs are independent: spread them over the cores (each thread takes
        // every k-th one), then merge in direction order.
        let threads = std::thread::available_parallelism()
            .map_or(1, |t| t.get())
            .clamp(1, jobs.len().max(1));
        let mut per_direction: Vec<Vec<Vec<usize>>> = vec![Vec::new(); directions.len()];
        std::thread::scope(|scope| {
            let (blocking_along, jobs) = (&blocking_along, &jobs);
            let handles: Vec<_> = (0..threads)
                .map(|k| {
                    scope.spawn(move || {
                        jobs.iter()
                            .skip(k)
                            .step_by(threads)
                            .map(|&(d, o)| (d, o, blocking_along(directions[d], o.is_some())))
                            .collect::<Vec<_>>()
                    })
                })
                .collect();
            // The callback is not shared with the threads: this one reports their
            // count while they work.
            while !handles.iter().all(|h| h.is_finished()) {
                progress(WHAT, done.load(Ordering::Relaxed), of);
                std::thread::sleep(Duration::from_millis(50));
            }
            for handle in handles {
                for (d, o, [rows, opposite_rows]) in
                    handle.join().expect("a blocking thread panicked")
                {
                    per_direction[d] = rows;
                    if let Some(o) = o {
                        per_direction[o] = opposite_rows;
                    }
                }
            }
        });
        progress(WHAT, of, of);
        let mut blockers = vec![vec![Vec::new(); directions.len()]; n];
        let mut blocked_by = vec![Vec::new(); n];
        for (d, rows) in per_direction.into_iter().enumerate() {
            for (i, row) in rows.into_iter().enumerate() {
                for &j in &row {
                    blocked_by[j].push((i, d));
                }
                blockers[i][d] = row;
            }
        }
        Blocking {
            blockers,
            blocked_by,
            direction_count: directions.len(),
        }
    }

    /// Which pieces not `fixed` can be taken out one by one, starting from the full
    /// assembly, with the fixed ones staying in place.
    fn removable(&self, fixed: &[bool]) -> Vec<bool> {
        let n = fixed.len();
        let dirs = self.direction_count;
        // Blockers still present, per (piece, direction).
        let mut present: Vec<usize> = (0..n * dirs)
            .map(|k| self.blockers[k / dirs][k % dirs].len())
            .collect();
        let mut removed = vec![false; n];
        let mut queued = vec![false; n];
        let mut queue: Vec<usize> = Vec::new();
        for i in (0..n).filter(|&i| !fixed[i]) {
            if (0..dirs).any(|d| present[i * dirs + d] == 0) {
                queued[i] = true;
                queue.push(i);
            }
        }
        while let Some(j) = queue.pop() {
            removed[j] = true;
            for &(i, d) in &self.blocked_by[j] {
                present[i * dirs + d] -= 1;
                if present[i * dirs + d] == 0 && !fixed[i] && !queued[i] {
                    queued[i] = true;
                    queue.push(i);
                }
            }
        }
        removed
    }

    fn order(&self, lowest_z: &[f64], directions: &[DVec3]) -> AssemblyOrder {
        let n = lowest_z.len();
        let dirs = self.direction_count;
        let removable = self.removable(&vec![false; n]);
        let mut stuck: Vec<usize> = (0..n).filter(|&i| !removable[i]).collect();
        // Placed pieces, and placed blockers per (piece, direction), kept up to date.
        let mut placed = vec![false; n];
        let mut placed_blockers = vec![0usize; n * dirs];
        let place = |j: usize, placed: &mut [bool], counts: &mut [usize]| {
            placed[j] = true;
            for &(i, d) in &self.blocked_by[j] {
                counts[i * dirs + d] += 1;
            }
        };
        // Stuck pieces are taken as already in place for the rest of the order.
        for &j in &stuck {
            place(j, &mut placed, &mut placed_blockers);
        }
        let mut remaining: Vec<usize> = (0..n).filter(|&i| removable[i]).collect();
        remaining.sort_by(|&a, &b| lowest_z[a].total_cmp(&lowest_z[b]).then(a.cmp(&b)));
        let mut steps = Vec::with_capacity(remaining.len());
        while !remaining.is_empty() {
            let mut chosen = None;
            for (k, &i) in remaining.iter().enumerate() {
                let Some(d) = (0..dirs).find(|&d| placed_blockers[i * dirs + d] == 0) else {
                    continue;
                };
                // Placing i must leave an order for the others.
                placed[i] = true;
                let rest = self.removable(&placed);
                placed[i] = false;
                if remaining.iter().all(|&r| r == i || rest[r]) {
                    chosen = Some((k, i, d));
                    break;
                }
            }
            // Disassembly found an order for these pieces, so some choice always
            // works; stopping here is a guard, not an expected outcome.
            let Some((k, i, d)) = chosen else {
                stuck.append(&mut remaining);
                break;
            };
            remaining.remove(k);
            place(i, &mut placed, &mut placed_blockers);
            steps.push(AssemblyStep {
                piece: i,
                direction: directions[d],
            });
        }
        stuck.sort_unstable();
        AssemblyOrder { steps, stuck }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::csg::Solid;

    const DOWN: DVec3 = DVec3::NEG_Z;
    const SIDEWAYS: [DVec3; 4] = [DVec3::X, DVec3::NEG_X, DVec3::Y, DVec3::NEG_Y];

    fn all_directions() -> Vec<DVec3> {
        [vec![DOWN], SIDEWAYS.to_vec()].concat()
    }

    fn block(min: [f64; 3], max: [f64; 3]) -> Solid {
        Solid::box_between(DVec3::from(min), DVec3::from(max))
    }

    fn steps(order: &AssemblyOrder) -> Vec<(usize, DVec3)> {
        order.steps.iter().map(|s| (s.piece, s.direction)).collect()
    }

    #[test]
    fn a_stack_goes_together_bottom_up() {
        // Listed middle, top, bottom; faces in contact between the layers.
        let pieces: Vec<Mesh> = [1.0, 2.0, 0.0]
            .iter()
            .map(|&z| block([0.0, 0.0, z], [2.0, 2.0, z + 1.0]).to_mesh())
            .collect();
        let order = assembly_order(&pieces, &all_directions(), 0.05).unwrap();
        assert!(order.complete());
        assert_eq!(steps(&order), vec![(2, DOWN), (0, DOWN), (1, DOWN)]);
        // Touching faces do not block a sideways slide either.
        let order = assembly_order(&pieces, &[DVec3::X], 0.05).unwrap();
        assert_eq!(
            steps(&order),
            vec![(2, DVec3::X), (0, DVec3::X), (1, DVec3::X)]
        );
        // Nor does a clearance gap: the same stack with 0.2 mm between the layers.
        let gapped: Vec<Mesh> = pieces
            .iter()
            .enumerate()
            .map(|(i, m)| m.translated(DVec3::new(0.0, 0.0, 0.2 * [1.0, 2.0, 0.0][i])))
            .collect();
        let order = assembly_order(&gapped, &[DVec3::Y], 0.05).unwrap();
        assert_eq!(
            steps(&order),
            vec![(2, DVec3::Y), (0, DVec3::Y), (1, DVec3::Y)]
        );
    }

    fn cup_and_box() -> Vec<Mesh> {
        // An open-top cup (floor and walls 1 mm) and a box standing on its floor.
        let cup = block([0.0, 0.0, 0.0], [10.0, 10.0, 6.0])
            .difference(&block([1.0, 1.0, 1.0], [9.0, 9.0, 7.0]));
        let inner = block([2.0, 2.0, 1.0], [8.0, 8.0, 5.0]);
        vec![inner.to_mesh(), cup.to_mesh()]
    }

    #[test]
    fn a_box_goes_into_its_cup_from_above_after_the_cup() {
        let pieces = cup_and_box();
        let order = assembly_order(&pieces, &all_directions(), 0.05).unwrap();
        assert_eq!(steps(&order), vec![(1, DOWN), (0, DOWN)]);
        // With sideways first, the cup (nothing placed yet) slides in sideways, but the
        // box still has to come from above: its sideways paths cross the cup's walls.
        let order = assembly_order(&pieces, &[DVec3::X, DOWN], 0.05).unwrap();
        assert_eq!(steps(&order), vec![(1, DVec3::X), (0, DOWN)]);
        // Without a vertical motion neither can go in after the other.
        let order = assembly_order(&pieces, &SIDEWAYS, 0.05).unwrap();
        assert_eq!(order.stuck, vec![0, 1]);
        assert!(order.steps.is_empty());
    }

    #[test]
    fn an_interlocked_l_slides_in_sideways() {
        // A hook (base, post on the left, overhang) and an L whose tongue fills the
        // slot under the overhang and whose upright stands at the right end.
        let hook = block([0.0, 0.0, 0.0], [4.0, 2.0, 1.0])
            .union(&block([0.0, 0.0, 1.0], [1.0, 2.0, 3.0]))
            .union(&block([0.0, 0.0, 2.0], [3.0, 2.0, 3.0]));
        let l_shape =
            block([1.0, 0.0, 1.0], [3.0, 2.0, 2.0]).union(&block([3.0, 0.0, 1.0], [4.0, 2.0, 4.0]));
        let pieces = vec![l_shape.to_mesh(), hook.to_mesh()];
        let directions = [DOWN, DVec3::X, DVec3::NEG_X];
        let order = assembly_order(&pieces, &directions, 0.05).unwrap();
        // From above the tongue hits the overhang, moving +x the upright hits the post;
        // moving −x the tongue slides into the slot.
        assert_eq!(steps(&order), vec![(1, DOWN), (0, DVec3::NEG_X)]);
    }

    #[test]
    fn the_greedy_order_avoids_a_dead_end() {
        // A plate, a post on it, and an inverted cup over the post. The cup and the
        // post are equally low and the cup comes first by index, but once the cup is
        // in, the post cannot get under it.
        let plate = block([0.0, 0.0, 0.0], [10.0, 10.0, 1.0]);
        let cover = block([2.0, 2.0, 1.0], [8.0, 8.0, 7.0])
            .difference(&block([3.0, 3.0, 0.0], [7.0, 7.0, 6.0]));
        let post = block([4.0, 4.0, 1.0], [6.0, 6.0, 5.0]);
        let pieces = vec![plate.to_mesh(), cover.to_mesh(), post.to_mesh()];
        let order = assembly_order(&pieces, &all_directions(), 0.05).unwrap();
        assert_eq!(steps(&order), vec![(0, DOWN), (2, DOWN), (1, DOWN)]);
    }

    #[test]
    fn a_box_in_a_closed_cage_is_stuck() {
        let cage = block([0.0; 3], [10.0; 3]).difference(&block([1.0; 3], [9.0; 3]));
        let inside = block([3.0; 3], [7.0; 3]);
        let beside = block([12.0, 0.0, 0.0], [14.0, 2.0, 2.0]);
        let pieces = vec![cage.to_mesh(), inside.to_mesh(), beside.to_mesh()];
        let order = assembly_order(&pieces, &all_directions(), 0.05).unwrap();
        assert!(!order.complete());
        assert_eq!(order.stuck, vec![0, 1]);
        assert_eq!(steps(&order), vec![(2, DOWN)]);
    }

    #[test]
    fn a_grid_of_blocks_goes_in_layer_by_layer() {
        let mut pieces = Vec::new();
        for (x, y, z) in (0..27).map(|k| (k % 3, (k / 3) % 3, 2 - k / 9)) {
            let min = DVec3::new(x as f64, y as f64, z as f64) * 2.0;
            pieces.push(Solid::box_between(min, min + 2.0).to_mesh());
        }
        let order = assembly_order(&pieces, &all_directions(), 0.05).unwrap();
        assert!(order.complete());
        let heights: Vec<f64> = order
            .steps
            .iter()
            .map(|s| pieces[s.piece].bounding_box().unwrap().min.z)
            .collect();
        assert!(heights.windows(2).all(|w| w[0] <= w[1]), "{heights:?}");
        assert!(order.steps.iter().all(|s| s.direction == DOWN));
    }

    #[test]
    fn overlap_within_the_tolerance_is_contact_and_beyond_it_collision() {
        // A block beside another, overlapping it by 0.02 mm in x, slid in along y.
        let left = block([0.0, 0.0, 0.0], [2.0, 2.0, 2.0]).to_mesh();
        let right = block([1.98, 0.0, 0.0], [4.0, 2.0, 2.0]).to_mesh();
        let pieces = vec![left, right];
        let order = assembly_order(&pieces, &[DVec3::Y], 0.05).unwrap();
        assert!(order.complete());
        let order = assembly_order(&pieces, &[DVec3::Y], 0.01).unwrap();
        assert_eq!(order.stuck, vec![0, 1]);
    }

    #[test]
    fn a_needle_too_thin_for_the_plate_samples_is_caught_from_its_side() {
        // A coarse plate slid in along +x past a 0.1 mm needle standing in its path.
        let plate = block([0.0, 0.0, 0.0], [10.0, 10.0, 1.0]).to_mesh();
        let needle = block([-2.0, 5.0, 0.3], [-1.9, 5.1, 0.7]).to_mesh();
        let pieces = vec![plate, needle];
        let probes: Vec<Probe> = pieces.iter().map(|m| Probe::new(m, 0.025)).collect();
        // The plate's own rays (leaving along −x) all miss the needle...
        assert!(!probes[0].rays_hit(DVec3::NEG_X, &probes[1], &pieces[1]));
        // ...but the needle's rays along +x meet the plate, so the needle blocks it.
        let blocking = Blocking::compute(&pieces, &[DVec3::X], 0.05, &mut crate::progress::ignore);
        assert_eq!(blocking.blockers[0], vec![vec![1]]);
        assert_eq!(blocking.blockers[1], vec![Vec::<usize>::new()]);
        // The plate goes first, then the needle, which comes from −x and stops short.
        let order = assembly_order(&pieces, &[DVec3::X], 0.05).unwrap();
        assert_eq!(steps(&order), vec![(0, DVec3::X), (1, DVec3::X)]);
    }

    #[test]
    fn the_progress_counts_every_piece_and_direction_and_changes_nothing() {
        let pieces = cup_and_box();
        let directions = all_directions();
        let plain = assembly_order(&pieces, &directions, 0.05).unwrap();
        let mut calls: Vec<(String, usize, usize)> = Vec::new();
        let recorded =
            assembly_order_with_progress(&pieces, &directions, 0.05, &mut |what, done, of| {
                calls.push((what.to_owned(), done, of))
            })
            .unwrap();
        assert_eq!(recorded, plain);
        let of = pieces.len() * directions.len();
        assert!(
            calls
                .iter()
                .all(|(w, _, o)| w == "checking assembly" && *o == of)
        );
        assert!(calls.windows(2).all(|w| w[0].1 <= w[1].1), "{calls:?}");
        assert_eq!(calls.first().map(|c| c.1), Some(0));
        assert_eq!(calls.last().map(|c| c.1), Some(of));
    }

    #[test]
    fn bad_arguments_are_errors() {
        let pieces = cup_and_box();
        assert_eq!(
            assembly_order(&pieces, &[], 0.05),
            Err(CheckError::NoDirections)
        );
        assert_eq!(
            assembly_order(&pieces, &[DOWN, DVec3::ZERO], 0.05),
            Err(CheckError::BadDirection { index: 1 })
        );
        assert!(assembly_order(&pieces, &[DOWN], -1.0).is_err());
    }

    #[test]
    fn swept_boxes() {
        let unit = BoundingBox {
            min: DVec3::ZERO,
            max: DVec3::ONE,
        };
        let above = BoundingBox {
            min: DVec3::new(0.0, 0.0, 5.0),
            max: DVec3::new(1.0, 1.0, 6.0),
        };
        let beside = BoundingBox {
            min: DVec3::new(1.0, 0.0, 5.0),
            max: DVec3::new(2.0, 1.0, 6.0),
        };
        assert!(sweep_overlaps(&unit, DVec3::Z, &above));
        assert!(!sweep_overlaps(&unit, DVec3::NEG_Z, &above));
        // Touching in x only: no volume overlap on the way up.
        assert!(!sweep_overlaps(&unit, DVec3::Z, &beside));
        assert!(sweep_overlaps(&unit, DVec3::new(1.0, 0.0, 5.0), &beside));
    }
}
