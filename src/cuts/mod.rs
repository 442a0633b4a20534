//! Stage 5, global cuts (paper Sec. 4.5, DESIGN.md "Global cuts"): planes x·d = s
//! that pass only between mirrored pairs of rigid tiles or across slippable tiles, and
//! the pairs of such planes that a translation along d maps onto each other. Removing
//! the slab between the two planes of a pair, or inserting more copies of it, gives a
//! valid variant of the model built only from known tiles; the number of such pairs
//! that survive simplification is the paper's lower bound on shape variability.
//!
//! Directions are the distinct directions of straight feature lines. Candidate
//! offsets lie half-way between consecutive corner projections (so a cut through a
//! rigid edge splits it 1:1, as the paper chooses); a candidate is valid when every
//! corner closer than r to the plane has its mirror image across the plane among the
//! corners, which makes the plane the Voronoi boundary of those rigid tiles — so it
//! never passes through the inside of one. Two planes are symmetric when the
//! translation between them maps the surface within r of one onto the surface within
//! r of the other, checked both ways on deterministic samples through the BVH.

mod slab;

use std::time::Instant;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::config::Tolerances;
use crate::features::Features;
use crate::mesh::Mesh;
use crate::progress::{self, Progress};
use crate::symmetry::verify::{MatchTolerances, maps_both_ways};
use crate::symmetry::{ContextGeometry, RigidMotion};
use crate::tiles::grid::PointGrid;
use crate::tiles::{TileGraph, TileSource};

/// Two pair directions are perpendicular when the cosine of their angle is at most
/// this (0.5°, DESIGN.md's normal tolerance).
const PERPENDICULAR_COS: f64 = 0.008_726_535_498_373_935;

/// A valid cut plane: the points x with `direction · x = offset`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CutPlane {
    /// Index into [`GlobalCuts::directions`].
    pub direction: u32,
    pub offset: f64,
    /// Area of the surface within r of the plane, mm².
    pub slab_area: f64,
    /// Tile-graph edges whose two tiles lie on different sides of the plane (or one
    /// of which the plane crosses): collapsing any of them makes a merged node
    /// straddle the plane and kills it.
    pub crossing_edges: Vec<u32>,
    /// Symmetry class of the plane among the planes of its direction: planes of one
    /// class are translates of each other.
    pub class: u32,
}

/// Where a candidate plane sits between two consecutive corner projections.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Half-way between them.
    Middle,
    /// A quarter into a gap longer than 4r, and a quarter before its end.
    StretchStart,
    StretchEnd,
}

/// What removing or repeating the slab between a pair's planes does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PairKind {
    /// Both planes cross one stretch of slippable geometry: the model can be made
    /// longer or shorter there by any amount (reported, not counted in n_cuts).
    Stretch,
    /// The planes lie in different gaps: the slab between them is one period of a
    /// repetition, which can be removed or repeated.
    Period,
}

/// Two symmetric planes of one direction, `offsets[0] < offsets[1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CutPair {
    pub kind: PairKind,
    pub direction: u32,
    /// Indices into [`GlobalCuts::planes`].
    pub planes: [u32; 2],
    pub offsets: [f64; 2],
    /// The translation taking the surface near the first plane onto the surface near
    /// the second: `(offsets[1] − offsets[0]) · direction`.
    pub translation: DVec3,
}

impl CutPair {
    /// Length of the slab between the planes, mm.
    pub fn period(&self) -> f64 {
        self.offsets[1] - self.offsets[0]
    }
}

/// All global cut candidates of a model and their symmetric pairs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct GlobalCuts {
    /// Unit directions, one per distinct feature-line direction (up to sign).
    pub directions: Vec<DVec3>,
    pub planes: Vec<CutPlane>,
    pub pairs: Vec<CutPair>,
    /// Lengths within this are the same (pair periods), mm.
    pub length_tolerance: f64,
    /// Candidate planes considered before the validity test, and seconds spent.
    pub candidates: usize,
    pub seconds: f64,
}

/// How to look for cuts.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CutConfig {
    /// Neighbourhood radius r, mm.
    pub radius: f64,
    /// Spacing of the area samples on a slab, as a fraction of r.
    pub spacing_rel: f64,
}

impl CutConfig {
    pub fn with_radius(radius: f64) -> CutConfig {
        CutConfig {
            radius,
            spacing_rel: 0.5,
        }
    }
}

/// Find the valid cut planes of a model and their symmetric pairs. `graph` must be the
/// tile graph of `mesh` (its rigid nodes give the corners and its edges the
/// crossings).
pub fn find_cuts(
    mesh: &Mesh,
    features: &Features,
    graph: &TileGraph,
    tolerances: &Tolerances,
    config: &CutConfig,
) -> GlobalCuts {
    find_cuts_with_progress(
        mesh,
        features,
        graph,
        tolerances,
        config,
        &mut progress::ignore,
    )
}

/// [`find_cuts`], reporting the feature-line directions done as `"cuts: directions"`.
pub fn find_cuts_with_progress(
    mesh: &Mesh,
    features: &Features,
    graph: &TileGraph,
    tolerances: &Tolerances,
    config: &CutConfig,
    progress: Progress,
) -> GlobalCuts {
    const WHAT: &str = "cuts: directions";
    let started = Instant::now();
    let radius = config.radius;
    let epsilon = tolerances.epsilon;
    let directions = line_directions(features, tolerances.normal_cos);
    let corners: Vec<DVec3> = graph
        .nodes
        .iter()
        .filter_map(|n| match n.source {
            Some(TileSource::Corner { position, .. }) => Some(position),
            _ => None,
        })
        .collect();
    let corner_grid = PointGrid::new(corners.clone(), radius);
    let geometry = ContextGeometry::new(mesh, features);
    let tol = MatchTolerances {
        epsilon,
        normal_cos: tolerances.normal_cos,
    };
    let mut planes = Vec::new();
    let mut pairs = Vec::new();
    let mut candidates = 0;
    for (k, &d) in directions.iter().enumerate() {
        progress(WHAT, k, directions.len());
        let mut projections: Vec<f64> = corners.iter().map(|c| c.dot(d)).collect();
        projections.sort_by(f64::total_cmp);
        projections.dedup_by(|b, a| (*b - *a).abs() <= 2.0 * epsilon);
        let mut direction_planes: Vec<(f64, slab::Slab, Role)> = Vec::new();
        for w in projections.windows(2) {
            let gap = w[1] - w[0];
            // Half-way between consecutive corners: through a rigid edge 1:1, or
            // across slippable tiles. A gap longer than 4r holds only slippable
            // geometry near its middle; two planes a quarter in from its ends sample
            // it (the paper's "sample along the remaining edges"), so a stretch that
            // can be lengthened yields a pair of its own.
            let offsets = if gap > 4.0 * radius {
                vec![
                    (w[0] + 0.25 * gap, Role::StretchStart),
                    (w[1] - 0.25 * gap, Role::StretchEnd),
                ]
            } else {
                vec![(0.5 * (w[0] + w[1]), Role::Middle)]
            };
            for (offset, role) in offsets {
                candidates += 1;
                if !mirrored(&corners, &corner_grid, d, offset, radius, epsilon) {
                    continue;
                }
                let slab =
                    slab::Slab::new(&geometry, d, offset, radius, radius * config.spacing_rel);
                direction_planes.push((offset, slab, role));
            }
        }
        // Classes of mutually symmetric planes: compare each plane with one
        // representative per class (translations compose, so that is enough).
        let mut representatives: Vec<usize> = Vec::new();
        let mut class_of = Vec::with_capacity(direction_planes.len());
        for i in 0..direction_planes.len() {
            let (offset, ref slab, _) = direction_planes[i];
            let found = representatives.iter().position(|&j| {
                let (other_offset, ref other, _) = direction_planes[j];
                if (slab.area - other.area).abs()
                    > 1e-6 * slab.area.max(other.area) + epsilon * radius
                {
                    return false;
                }
                let motion = RigidMotion {
                    rotation: glam::DMat3::IDENTITY,
                    translation: d * (offset - other_offset),
                };
                maps_both_ways(&geometry, &other.samples, &slab.samples, &motion, &tol)
            });
            class_of.push(match found {
                Some(c) => c as u32,
                None => {
                    representatives.push(i);
                    (representatives.len() - 1) as u32
                }
            });
        }
        let base = planes.len() as u32;
        for (i, (offset, slab, _)) in direction_planes.iter().enumerate() {
            planes.push(CutPlane {
                direction: k as u32,
                offset: *offset,
                slab_area: slab.area,
                crossing_edges: crossing_edges(graph, d, *offset),
                class: class_of[i],
            });
        }
        for i in 0..direction_planes.len() {
            for j in i + 1..direction_planes.len() {
                if class_of[i] != class_of[j] {
                    continue;
                }
                let (ri, rj) = (direction_planes[i].2, direction_planes[j].2);
                // A stretch pair spans one long gap; period pairs join planes of
                // different gaps, using the first plane of each long gap only (the
                // second would repeat every period shifted by the stretch).
                let kind = if ri == Role::StretchStart && rj == Role::StretchEnd && j == i + 1 {
                    PairKind::Stretch
                } else if ri != Role::StretchEnd && rj != Role::StretchEnd {
                    PairKind::Period
                } else {
                    continue;
                };
                let offsets = [direction_planes[i].0, direction_planes[j].0];
                pairs.push(CutPair {
                    kind,
                    direction: k as u32,
                    planes: [base + i as u32, base + j as u32],
                    offsets,
                    translation: d * (offsets[1] - offsets[0]),
                });
            }
        }
    }
    progress(WHAT, directions.len(), directions.len());
    GlobalCuts {
        directions,
        planes,
        pairs,
        length_tolerance: 4.0 * epsilon,
        candidates,
        seconds: started.elapsed().as_secs_f64(),
    }
}

/// Distinct feature-line directions up to sign, in a canonical orientation (first
/// clearly non-zero component positive), longest total line length first.
fn line_directions(features: &Features, normal_cos: f64) -> Vec<DVec3> {
    let mut found: Vec<(DVec3, f64)> = Vec::new();
    for line in &features.lines {
        let d = canonical_sign(line.direction);
        match found.iter_mut().find(|(e, _)| e.dot(d).abs() >= normal_cos) {
            Some((_, length)) => *length += line.length,
            None => found.push((d, line.length)),
        }
    }
    found.sort_by(|a, b| b.1.total_cmp(&a.1).then(a.0.x.total_cmp(&b.0.x)));
    found.into_iter().map(|(d, _)| d).collect()
}

fn canonical_sign(d: DVec3) -> DVec3 {
    for c in [d.x, d.y, d.z] {
        if c.abs() > 1e-9 {
            return if c > 0.0 { d } else { -d };
        }
    }
    d
}

/// Does every corner closer than r to the plane have its mirror image across the
/// plane among the corners?
fn mirrored(
    corners: &[DVec3],
    grid: &PointGrid,
    d: DVec3,
    offset: f64,
    radius: f64,
    epsilon: f64,
) -> bool {
    corners.iter().all(|&c| {
        let distance = c.dot(d) - offset;
        if distance.abs() >= radius {
            return true;
        }
        let mirror = c - 2.0 * distance * d;
        let mut found = false;
        grid.for_each_within(mirror, 4.0 * epsilon, |_, _| found = true);
        found
    })
}

/// Which side of the plane a tile lies on: −1, +1, or 0 when the plane crosses it.
fn side(graph: &TileGraph, node: usize, d: DVec3, offset: f64) -> i8 {
    let n = &graph.nodes[node];
    let (lo, hi) = match n.source {
        Some(TileSource::Corner { position, .. }) => {
            let p = position.dot(d);
            (p, p)
        }
        Some(TileSource::LineStretch { start, end, .. }) => {
            let (a, b) = (start.dot(d), end.dot(d));
            (a.min(b), a.max(b))
        }
        _ => {
            // Planar parts (and abstract nodes): the projection of their box.
            let (min, max) = (n.bounds.min, n.bounds.max);
            let mut lo = f64::INFINITY;
            let mut hi = f64::NEG_INFINITY;
            for corner in 0..8 {
                let p = DVec3::new(
                    if corner & 1 == 0 { min.x } else { max.x },
                    if corner & 2 == 0 { min.y } else { max.y },
                    if corner & 4 == 0 { min.z } else { max.z },
                );
                lo = lo.min(p.dot(d));
                hi = hi.max(p.dot(d));
            }
            (lo, hi)
        }
    };
    if hi < offset {
        -1
    } else if lo > offset {
        1
    } else {
        0
    }
}

fn crossing_edges(graph: &TileGraph, d: DVec3, offset: f64) -> Vec<u32> {
    let sides: Vec<i8> = (0..graph.nodes.len())
        .map(|n| side(graph, n, d, offset))
        .collect();
    graph
        .edges
        .iter()
        .enumerate()
        .filter(|(_, e)| {
            let (a, b) = (sides[e.a as usize], sides[e.b as usize]);
            a != b || a == 0
        })
        .map(|(k, _)| k as u32)
        .collect()
}

impl GlobalCuts {
    /// Which planes are alive when the edges for which `collapsed` is true are
    /// collapsed: a plane dies as soon as one collapsed edge crosses it.
    pub fn alive_planes(&self, collapsed: impl Fn(u32) -> bool) -> Vec<bool> {
        self.planes
            .iter()
            .map(|p| !p.crossing_edges.iter().any(|&e| collapsed(e)))
            .collect()
    }

    /// The pairs both of whose planes are alive.
    pub fn alive_pairs(&self, alive_planes: &[bool]) -> Vec<u32> {
        self.pairs
            .iter()
            .enumerate()
            .filter(|(_, p)| {
                alive_planes[p.planes[0] as usize] && alive_planes[p.planes[1] as usize]
            })
            .map(|(k, _)| k as u32)
            .collect()
    }

    /// The non-redundant pairs among `pairs` (DESIGN.md: `n_cuts` counts alive pairs
    /// that are not redundant with each other): period pairs only, per direction,
    /// without those whose period is an integer multiple of a shorter counted period
    /// (removing two periods is removing one twice). Stretch pairs do not count: the
    /// paper's global cuts change the number of tiles (Sec. 4.1), and a kit of
    /// printed pieces can repeat a period with more copies of its pieces but cannot
    /// lengthen a stretch without printing longer ones. Of the pairs a counted one
    /// stands for, the one nearest the middle of the model represents it. Periods
    /// shorter than `min_period` do not count either, and so do not make their
    /// multiples redundant: the kit passes the smallest slab it can print (the
    /// print rule's smallest extent plus the clearance on both faces), and then a
    /// pair two crenels apart stands in for one whose slab would be a crumb.
    ///
    /// Pairs of two directions count together only when the directions are
    /// perpendicular: inserting a period of one pair then moves the other's slab
    /// within its own planes. Along oblique directions (a hexagon's 60°) it shears
    /// the other slab apart, and the kit cut along both builds neither variant (the
    /// corpus fortress: two 6.4 mm pairs at ±60°, whose longer variants fell into 3
    /// and 4 bodies). Directions are taken most counted pairs first (then in order),
    /// each when it is perpendicular to every one taken before it.
    pub fn independent_pairs(&self, pairs: &[u32], min_period: f64) -> Vec<u32> {
        let tolerance = self.length_tolerance;
        let middles = self.direction_middles();
        let mut per_direction: Vec<(u32, Vec<u32>)> = Vec::new();
        for k in 0..self.directions.len() as u32 {
            let mut chosen: Vec<u32> = Vec::new();
            let mut of_direction: Vec<u32> = pairs
                .iter()
                .copied()
                .filter(|&p| {
                    let pair = &self.pairs[p as usize];
                    pair.direction == k
                        && pair.kind == PairKind::Period
                        && pair.period() >= min_period
                })
                .collect();
            of_direction.sort_by(|&a, &b| {
                self.pairs[a as usize]
                    .period()
                    .total_cmp(&self.pairs[b as usize].period())
                    .then(
                        self.distance_from_middle(a, &middles)
                            .total_cmp(&self.distance_from_middle(b, &middles)),
                    )
                    .then(a.cmp(&b))
            });
            let mut generators: Vec<f64> = Vec::new();
            for p in of_direction {
                let period = self.pairs[p as usize].period();
                let redundant = generators.iter().any(|&g| {
                    let multiple = (period / g).round();
                    multiple >= 1.0 && (period - multiple * g).abs() <= tolerance * multiple
                });
                if !redundant {
                    generators.push(period);
                    chosen.push(p);
                }
            }
            if !chosen.is_empty() {
                per_direction.push((k, chosen));
            }
        }
        per_direction.sort_by(|a, b| b.1.len().cmp(&a.1.len()).then(a.0.cmp(&b.0)));
        let mut taken: Vec<DVec3> = Vec::new();
        let mut counted: Vec<u32> = Vec::new();
        for (k, chosen) in per_direction {
            let d = self.directions[k as usize];
            if taken.iter().all(|t| t.dot(d).abs() <= PERPENDICULAR_COS) {
                taken.push(d);
                counted.extend(chosen);
            }
        }
        counted.sort_unstable();
        counted
    }

    /// Per direction, the middle of its planes' offsets (computed once per count:
    /// the count runs for every state the search evaluates).
    fn direction_middles(&self) -> Vec<f64> {
        let mut range = vec![(f64::INFINITY, f64::NEG_INFINITY); self.directions.len()];
        for q in &self.planes {
            let r = &mut range[q.direction as usize];
            *r = (r.0.min(q.offset), r.1.max(q.offset));
        }
        range.into_iter().map(|(lo, hi)| 0.5 * (lo + hi)).collect()
    }

    fn distance_from_middle(&self, pair: u32, middles: &[f64]) -> f64 {
        let p = &self.pairs[pair as usize];
        (0.5 * (p.offsets[0] + p.offsets[1]) - middles[p.direction as usize]).abs()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Cuts with the given directions and, per pair, its direction and period (each
    /// pair on planes of its own, starting at 0).
    fn cuts_with(directions: &[DVec3], pairs: &[(u32, f64)]) -> GlobalCuts {
        let mut cuts = GlobalCuts {
            directions: directions.iter().map(|d| d.normalize()).collect(),
            length_tolerance: 1e-3,
            ..Default::default()
        };
        for &(direction, period) in pairs {
            let first = cuts.planes.len() as u32;
            for offset in [0.0, period] {
                cuts.planes.push(CutPlane {
                    direction,
                    offset,
                    slab_area: 1.0,
                    crossing_edges: Vec::new(),
                    class: 0,
                });
            }
            let d = cuts.directions[direction as usize];
            cuts.pairs.push(CutPair {
                kind: PairKind::Period,
                direction,
                planes: [first, first + 1],
                offsets: [0.0, period],
                translation: d * period,
            });
        }
        cuts
    }

    fn all(cuts: &GlobalCuts) -> Vec<u32> {
        (0..cuts.pairs.len() as u32).collect()
    }

    #[test]
    fn only_pairs_of_perpendicular_directions_count_together() {
        let sixty = DVec3::new(0.5, 0.75f64.sqrt(), 0.0);
        let hundred_fifty = DVec3::new(-(0.75f64.sqrt()), 0.5, 0.0);
        // x has two independent periods, y one, 60° one: x and y count, 60° does not
        // (it is oblique to x, which has more pairs).
        let cuts = cuts_with(
            &[DVec3::X, DVec3::Y, sixty],
            &[(0, 10.0), (0, 25.0), (1, 12.0), (2, 7.0)],
        );
        assert_eq!(cuts.independent_pairs(&all(&cuts), 0.0), vec![0, 1, 2]);
        // With more pairs at 60°, 60° and its perpendicular 150° count, x does not.
        let cuts = cuts_with(
            &[DVec3::X, sixty, hundred_fifty],
            &[(0, 10.0), (1, 7.0), (1, 11.0), (2, 9.0)],
        );
        assert_eq!(cuts.independent_pairs(&all(&cuts), 0.0), vec![1, 2, 3]);
        // z is perpendicular to every direction in the plane: x, y and z all count.
        let cuts = cuts_with(
            &[DVec3::X, DVec3::Y, DVec3::Z],
            &[(0, 10.0), (1, 12.0), (2, 30.0)],
        );
        assert_eq!(cuts.independent_pairs(&all(&cuts), 0.0), vec![0, 1, 2]);
        // A multiple of a counted period stays redundant, and a period below the
        // least one counts neither itself nor against its multiples.
        let cuts = cuts_with(&[DVec3::X], &[(0, 10.0), (0, 20.0), (0, 3.0), (0, 6.0)]);
        assert_eq!(cuts.independent_pairs(&all(&cuts), 0.0), vec![0, 2]);
        assert_eq!(cuts.independent_pairs(&all(&cuts), 5.0), vec![0, 3]);
    }
}
