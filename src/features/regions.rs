//! Planar regions: maximal edge-connected sets of triangles whose normals agree within
//! the normal tolerance and whose vertices lie within ε of one plane.
//!
//! Neighbours are joined pairwise, so on a finely tessellated curved surface (a
//! cylinder of 4096 sides, a sphere) every step agrees and the chain would make the
//! whole surface one "plane". Each region is therefore checked against its own
//! fitted plane afterwards, and one that strays further than ε from it is grown
//! again in patches that each lie within ε of one plane ([`split_curved`]).

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use glam::DVec3;

use super::PlanarRegion;
use crate::config::Tolerances;
use crate::mesh::Mesh;
use crate::mesh::topology::{EdgeUses, UnionFind};
use crate::mesh::validate::smallest_height;

/// Does triangle `b`'s vertex set lie on triangle `a`'s plane within ε?
fn on_plane(mesh: &Mesh, normal: DVec3, point: DVec3, b: usize, epsilon: f64) -> bool {
    mesh.corners(b)
        .iter()
        .all(|&p| normal.dot(p - point).abs() <= epsilon)
}

/// Group triangles into planar regions. Returns the regions, each triangle's region
/// index, and each region's surface: its own index for a planar region, shared by
/// the patches a curved region was cut into.
///
/// Triangles thinner than ε ("slivers", common along boolean seams) have normals too
/// noisy to compare: they never join two regions of different planes, but are
/// attached afterwards to the neighbouring region whose plane holds them and whose
/// normal agrees best; a sliver between two parts of one plane joins them.
pub fn find_regions(
    mesh: &Mesh,
    edges: &EdgeUses,
    tolerances: &Tolerances,
) -> (Vec<PlanarRegion>, Vec<u32>, Vec<u32>) {
    let n = mesh.triangles.len();
    let epsilon = tolerances.epsilon;
    let normals: Vec<DVec3> = (0..n).map(|t| mesh.triangle_normal(t)).collect();
    let heights: Vec<f64> = (0..n).map(|t| smallest_height(mesh, t)).collect();
    let reliable: Vec<bool> = heights.iter().map(|&h| h >= epsilon).collect();
    let mut neighbours: Vec<Vec<u32>> = vec![Vec::new(); n];
    let mut uf = UnionFind::new(n);
    // The plane of the better-shaped triangle (the larger smallest height) must hold
    // the other one: a thin triangle's own plane is tilted by its vertices' rounding,
    // and extrapolated across a big neighbour it would miss the neighbour's far
    // corners, so whether the two join would depend on how a face is triangulated.
    let coplanar = |a: usize, b: usize| {
        let (thick, thin) = if heights[a] >= heights[b] {
            (a, b)
        } else {
            (b, a)
        };
        normals[a].dot(normals[b]) >= tolerances.normal_cos
            && on_plane(mesh, normals[thick], mesh.corners(thick)[0], thin, epsilon)
    };
    for uses in edges.values() {
        if let [a, b] = uses[..] {
            let (a, b) = (a.triangle as usize, b.triangle as usize);
            neighbours[a].push(b as u32);
            neighbours[b].push(a as u32);
            if reliable[a] && reliable[b] && coplanar(a, b) {
                uf.union(a as u32, b as u32);
            }
        }
    }

    // Attach slivers to a neighbouring region whose plane holds them, spreading
    // outwards through chains of slivers, best agreement first (a priority queue, not
    // a plain worklist: a sliver split in three must not let the piece that happens
    // to be reached first take a worse neighbour than its siblings do). Ties are
    // common (a sliver on a crease lies in both planes; one inside a face between two
    // parts of it sees the same plane twice) and must not be decided by rounding,
    // which changes when the model is turned: normal agreements are compared to 1e-9,
    // then the larger reliable part wins, then the lower anchor.
    let reliable_area = {
        let mut area = vec![0.0; n];
        for t in 0..n {
            if reliable[t] {
                area[uf.find(t as u32) as usize] += mesh.triangle_area(t);
            }
        }
        area
    };
    let mut anchor: Vec<Option<u32>> = (0..n).map(|t| reliable[t].then_some(t as u32)).collect();
    // (agreement, reliable area of the anchor's part, lower anchor, lower sliver),
    // the sliver, the neighbour it joins and that neighbour's anchor.
    type Candidate = (i64, u64, Reverse<u32>, Reverse<u32>, u32, u32);
    let mut heap: BinaryHeap<Candidate> = BinaryHeap::new();
    let offer = |heap: &mut BinaryHeap<Candidate>, uf: &mut UnionFind, t: u32, u: u32, a: u32| {
        let a_normal = normals[a as usize];
        if !on_plane(
            mesh,
            a_normal,
            mesh.corners(a as usize)[0],
            t as usize,
            epsilon,
        ) {
            return;
        }
        let score = normals[t as usize].dot(a_normal);
        let area = reliable_area[uf.find(a) as usize];
        heap.push((
            (score * 1e9).round() as i64,
            area.to_bits(),
            Reverse(a),
            Reverse(t),
            u,
            a,
        ));
    };
    for t in 0..n {
        if reliable[t] {
            continue;
        }
        for &u in &neighbours[t] {
            if reliable[u as usize] {
                offer(&mut heap, &mut uf, t as u32, u, u);
            }
        }
    }
    while let Some((_, _, _, Reverse(t), u, a)) = heap.pop() {
        if anchor[t as usize].is_some() {
            continue;
        }
        uf.union(t, u);
        anchor[t as usize] = Some(a);
        for &v in &neighbours[t as usize] {
            if anchor[v as usize].is_none() {
                offer(&mut heap, &mut uf, v, t, a);
            }
        }
    }
    // A strip of slivers inside one plane must not cut that plane's face in two
    // (CGAL leaves such strips along T-junctions): neighbours across a sliver whose
    // anchors are coplanar, and whose planes both hold the sliver, are one region.
    let holds = |a: usize, t: usize| on_plane(mesh, normals[a], mesh.corners(a)[0], t, epsilon);
    for t in 0..n {
        if reliable[t] {
            continue;
        }
        let Some(a) = anchor[t] else {
            continue;
        };
        for &u in &neighbours[t] {
            let Some(b) = anchor[u as usize] else {
                continue;
            };
            if a != b
                && coplanar(a as usize, b as usize)
                && holds(b as usize, t)
                && (reliable[u as usize] || holds(a as usize, u as usize))
            {
                uf.union(t as u32, u);
            }
        }
    }
    // Slivers with no reliable neighbour at all: group them by the plain rule.
    for t in 0..n {
        if anchor[t].is_none() {
            for &u in &neighbours[t] {
                if anchor[u as usize].is_none() && coplanar(t, u as usize) {
                    uf.union(t as u32, u);
                }
            }
        }
    }

    let (labels, count) = uf.labels();
    let (labels, count) = join_noise_splits(mesh, labels, count, &neighbours, tolerances);
    let (labels, count, surface_of_region) = split_curved(
        mesh,
        labels,
        count,
        &neighbours,
        &normals,
        &heights,
        tolerances,
    );
    let mut area_vectors = vec![DVec3::ZERO; count];
    let mut offset_sums = vec![0.0; count];
    let mut areas = vec![0.0; count];
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); count];
    for (t, &label) in labels.iter().enumerate() {
        let r = label as usize;
        let area_vector = mesh.area_vector(t) * 0.5;
        let area = area_vector.length();
        let [a, b, c] = mesh.corners(t);
        area_vectors[r] += area_vector;
        areas[r] += area;
        // Offset along the triangle's own normal, weighted by area; divided by the
        // region's normal length below.
        offset_sums[r] += area_vector.dot((a + b + c) / 3.0);
        members[r].push(t as u32);
    }
    let regions = (0..count)
        .map(|r| {
            let length = area_vectors[r].length();
            let normal = if length > 0.0 {
                area_vectors[r] / length
            } else {
                DVec3::ZERO
            };
            PlanarRegion {
                normal,
                offset: if length > 0.0 {
                    offset_sums[r] / length
                } else {
                    0.0
                },
                area: areas[r],
                triangles: std::mem::take(&mut members[r]),
            }
        })
        .collect();
    (regions, labels, surface_of_region)
}

/// Per region: the sum of its triangles' area vectors (its fitted normal's
/// direction), of their centroids weighted by area, and its area.
struct PlaneSums {
    area_vectors: Vec<DVec3>,
    centroid_sums: Vec<DVec3>,
    areas: Vec<f64>,
}

impl PlaneSums {
    fn of(mesh: &Mesh, labels: &[u32], count: usize) -> PlaneSums {
        let mut sums = PlaneSums {
            area_vectors: vec![DVec3::ZERO; count],
            centroid_sums: vec![DVec3::ZERO; count],
            areas: vec![0.0; count],
        };
        for (t, &r) in labels.iter().enumerate() {
            let r = r as usize;
            let [a, b, c] = mesh.corners(t);
            let area = mesh.triangle_area(t);
            sums.area_vectors[r] += mesh.area_vector(t) * 0.5;
            sums.centroid_sums[r] += (a + b + c) / 3.0 * area;
            sums.areas[r] += area;
        }
        sums
    }
}

/// The vertex noise, in ε, that region growing absorbs ([`join_noise_splits`]): half
/// ε, what collapsing a sliver's edge (shorter than ε) can move a vertex by, and
/// what welding sliver vertices onto the fence's corners did (docs/reliability.md §5).
const NOISE: f64 = 0.5;

/// Join neighbouring regions that noise below ε split: regions whose fitted normals
/// agree within the normal tolerance, or within the tilt that [`NOISE`] ε on their
/// vertices can give them (2 · NOISE · ε / w each, w being a region's width: its
/// area over its diameter; the two added), and all of whose vertices lie within ε
/// of their joint fitted plane. Planarity is measured against ε: the pairwise rule
/// above compares triangles, and noise tilts a thin triangle far past 0.5° (jitter
/// made one 30 µm-high triangle of the fence a region of its own, and welding a
/// sliver's vertex onto a corner moved it by half ε and cut a face in two).
///
/// A region's normal is fitted over its whole width, so its width, not its
/// thinnest triangle, says how far noise can tilt it: the 5.6° between the facets
/// of the corpus' round columns stays a crease. A first version allowed the tilt of
/// each pair's thinner triangle in the pairwise rule; it joined the facets through
/// their T-junction needles, and the temple came out with 4 760 corners of 699
/// types instead of 4 528 of 282. A second took the height of each region's
/// best-shaped triangle, which splitting every triangle at its centroid divides by
/// three: the hex fortress then joined two more regions.
///
/// Pairs are tried closest normals first (then by region index), each against the
/// regions as joined so far.
fn join_noise_splits(
    mesh: &Mesh,
    labels: Vec<u32>,
    count: usize,
    neighbours: &[Vec<u32>],
    tolerances: &Tolerances,
) -> (Vec<u32>, usize) {
    let epsilon = tolerances.epsilon;
    let PlaneSums {
        mut area_vectors,
        mut centroid_sums,
        mut areas,
    } = PlaneSums::of(mesh, &labels, count);
    let mut members: Vec<Vec<u32>> = vec![Vec::new(); count];
    for (t, &r) in labels.iter().enumerate() {
        members[r as usize].push(t as u32);
    }
    // How wide a region is: its area over its diameter (twice the farthest vertex
    // from its centroid). Unlike its triangles' heights, this does not change when
    // the region is triangulated differently, nor when the model is turned.
    let width_of = |members: &[u32], area: f64, centroid_sum: DVec3| -> f64 {
        if area <= 0.0 {
            return 0.0;
        }
        let centre = centroid_sum / area;
        let reach = members
            .iter()
            .flat_map(|&t| mesh.corners(t as usize))
            .map(|p| p.distance(centre))
            .fold(0.0, f64::max);
        if reach > 0.0 {
            area / (2.0 * reach)
        } else {
            0.0
        }
    };
    let mut width: Vec<Option<f64>> = vec![None; count];
    let normal_of = |v: DVec3| v.normalize_or_zero();
    let mut pairs: Vec<(f64, u32, u32)> = Vec::new();
    for (t, around) in neighbours.iter().enumerate() {
        let a = labels[t];
        for &u in around {
            let b = labels[u as usize];
            if a < b {
                let cos =
                    normal_of(area_vectors[a as usize]).dot(normal_of(area_vectors[b as usize]));
                pairs.push((cos, a, b));
            }
        }
    }
    pairs.sort_by(|x, y| y.0.total_cmp(&x.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    pairs.dedup_by(|x, y| x.1 == y.1 && x.2 == y.2);
    let tilt = |h: f64| 2.0 * NOISE * epsilon / h.max(f64::MIN_POSITIVE);
    let mut uf = UnionFind::new(count);
    let mut joined = false;
    for &(_, a, b) in &pairs {
        let (ra, rb) = (uf.find(a) as usize, uf.find(b) as usize);
        if ra == rb {
            continue;
        }
        let (na, nb) = (normal_of(area_vectors[ra]), normal_of(area_vectors[rb]));
        let cos = na.dot(nb);
        if cos < tolerances.normal_cos {
            let mut width_at = |r: usize| {
                *width[r].get_or_insert_with(|| width_of(&members[r], areas[r], centroid_sums[r]))
            };
            let tilt_sin = tilt(width_at(ra)) + tilt(width_at(rb));
            let agrees =
                cos > 0.0 && (tilt_sin >= 1.0 || cos >= (1.0 - tilt_sin * tilt_sin).sqrt());
            if !agrees {
                continue;
            }
        }
        let joint = area_vectors[ra] + area_vectors[rb];
        let normal = normal_of(joint);
        let area = areas[ra] + areas[rb];
        // Not where [`split_curved`] would call the joint region curved (its area
        // vectors cancel by more than the normal tolerance): it would split it again,
        // in patches that need not be the two regions joined.
        if normal == DVec3::ZERO || area <= 0.0 || joint.length() < tolerances.normal_cos * area {
            continue;
        }
        let centre = (centroid_sums[ra] + centroid_sums[rb]) / area;
        let flat = members[ra].iter().chain(&members[rb]).all(|&t| {
            mesh.corners(t as usize)
                .iter()
                .all(|&p| normal.dot(p - centre).abs() <= epsilon)
        });
        if !flat {
            continue;
        }
        uf.union(ra as u32, rb as u32);
        let root = uf.find(ra as u32) as usize;
        let other = if root == ra { rb } else { ra };
        let (vector, sum, other_area) = (area_vectors[other], centroid_sums[other], areas[other]);
        area_vectors[root] += vector;
        centroid_sums[root] += sum;
        areas[root] += other_area;
        width[root] = None;
        width[other] = None;
        let moved = std::mem::take(&mut members[other]);
        members[root].extend(moved);
        joined = true;
    }
    if !joined {
        return (labels, count);
    }
    let (region_labels, joined_count) = uf.labels();
    let labels = labels.iter().map(|&r| region_labels[r as usize]).collect();
    (labels, joined_count)
}

/// Regions whose vertices stray more than [`CURVED_SLACK`] × ε from their fitted plane
/// are curved, not planar: regrow each in patches, every patch within ε of its seed
/// triangle's plane (seeds: the best-shaped triangle first, then the larger, then
/// the lower index). Regions that are planar keep their labels. Also returns, per
/// new region, the region it came from: the patches of one curved region share it.
fn split_curved(
    mesh: &Mesh,
    labels: Vec<u32>,
    count: usize,
    neighbours: &[Vec<u32>],
    normals: &[DVec3],
    heights: &[f64],
    tolerances: &Tolerances,
) -> (Vec<u32>, usize, Vec<u32>) {
    let epsilon = tolerances.epsilon;
    let PlaneSums {
        area_vectors,
        centroid_sums,
        areas,
    } = PlaneSums::of(mesh, &labels, count);
    // On a plane the triangles' area vectors add up to the area; on a curved surface
    // they cancel (around a whole cylinder, to nothing).
    let mut curved: Vec<bool> = (0..count)
        .map(|r| area_vectors[r].length() < tolerances.normal_cos * areas[r])
        .collect();
    for (t, &r) in labels.iter().enumerate() {
        let r = r as usize;
        let length = area_vectors[r].length();
        if curved[r] || length <= 0.0 || areas[r] <= 0.0 {
            continue;
        }
        let normal = area_vectors[r] / length;
        let centre = centroid_sums[r] / areas[r];
        if mesh
            .corners(t)
            .iter()
            .any(|&p| normal.dot(p - centre).abs() > CURVED_SLACK * epsilon)
        {
            curved[r] = true;
        }
    }
    if !curved.iter().any(|&c| c) {
        return (labels, count, (0..count as u32).collect());
    }
    let n = labels.len();
    let mut out = vec![u32::MAX; n];
    let mut next = 0u32;
    let mut surface: Vec<u32> = Vec::new();
    // Planar regions first, keeping their order.
    let mut planar_label = vec![u32::MAX; count];
    for r in 0..count {
        if !curved[r] {
            planar_label[r] = next;
            next += 1;
            surface.push(r as u32);
        }
    }
    for t in 0..n {
        if !curved[labels[t] as usize] {
            out[t] = planar_label[labels[t] as usize];
        }
    }
    let mut seeds: Vec<u32> = (0..n as u32)
        .filter(|&t| curved[labels[t as usize] as usize])
        .collect();
    seeds.sort_by(|&a, &b| {
        let (a, b) = (a as usize, b as usize);
        heights[b]
            .total_cmp(&heights[a])
            .then(mesh.triangle_area(b).total_cmp(&mesh.triangle_area(a)))
            .then(a.cmp(&b))
    });
    let mut queue: Vec<u32> = Vec::new();
    for seed in seeds {
        if out[seed as usize] != u32::MAX {
            continue;
        }
        let label = next;
        next += 1;
        let region = labels[seed as usize];
        surface.push(region);
        let (normal, point) = (normals[seed as usize], mesh.corners(seed as usize)[0]);
        out[seed as usize] = label;
        queue.clear();
        queue.push(seed);
        while let Some(t) = queue.pop() {
            for &u in &neighbours[t as usize] {
                let ui = u as usize;
                if out[ui] != u32::MAX || labels[ui] != region {
                    continue;
                }
                // A sliver's own normal is noise: its vertices decide.
                let agrees =
                    heights[ui] < epsilon || normals[ui].dot(normal) >= tolerances.normal_cos;
                if agrees && on_plane(mesh, normal, point, ui, epsilon) {
                    out[ui] = label;
                    queue.push(u);
                }
            }
        }
    }
    (out, next as usize, surface)
}

/// How far (in ε) a vertex may lie from its region's fitted plane before the region
/// counts as curved: pairwise joining allows ε per step, and a flat face's fit
/// absorbs that, while a curved surface strays by its sagitta, far more.
const CURVED_SLACK: f64 = 2.0;
