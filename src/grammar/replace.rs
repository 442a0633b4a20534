//! Tile replacement (paper Sec. 4.2.2, DESIGN.md "Operations"): two types that agree
//! approximately under a rigid motion become one, and the largest deviation this
//! introduces is recorded.
//!
//! Approximate agreement uses the paper's tolerances: normals within 10°, surface
//! offsets within 1/512 of the model's diagonal, and at most 10 % of either piece's
//! area left unmatched. On graphs from a mesh the pieces' surfaces are sampled (area
//! samples at spacing r/4 over each member's rigid tile) and each sample, moved by a
//! candidate motion, must find surface of the other piece within the offset with a
//! normal within the angle — both ways. Candidate motions take an anchor corner onto
//! each corner of the other piece, with rotations from their local frames matched at
//! the loose angle. Hand-labelled grammars have no surface: there two pieces agree
//! when their boxes have the same extents within the offset tolerance and their
//! areas differ by at most the area fraction.

use std::collections::HashMap;
use std::sync::Mutex;

use glam::DVec3;
use serde::{Deserialize, Serialize};

use crate::features::Features;
use crate::mesh::{BoundingBox, Mesh};
use crate::symmetry::verify::{MatchTolerances, candidate_rotations};
use crate::symmetry::{ContextGeometry, CornerContext, RigidMotion};
use crate::tiles::grid::PointGrid;
use crate::tiles::{TileGraph, TileSource};

/// Sec. 4.2.2's tolerances.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ApproxTolerances {
    /// Normals agree within this angle, degrees (10).
    pub normal_deg: f64,
    /// Offsets agree within this, mm (diagonal / 512).
    pub offset: f64,
    /// At most this fraction of a piece's area may be unmatched (0.1).
    pub area_fraction: f64,
}

impl ApproxTolerances {
    pub fn for_diagonal(diagonal: f64) -> ApproxTolerances {
        ApproxTolerances {
            normal_deg: 10.0,
            offset: diagonal / 512.0,
            area_fraction: 0.1,
        }
    }
}

/// How far a replacement moves the surface.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Deviation {
    /// Largest distance from a matched sample to the other piece's surface, mm.
    pub distance: f64,
    /// Largest fraction of either piece's area left unmatched.
    pub unmatched_area: f64,
}

/// Compares merged nodes (given by their member tiles) approximately.
pub trait ShapeMatcher: Sync {
    fn matches(&self, graph: &TileGraph, a: &[u32], b: &[u32]) -> Option<Deviation>;
}

fn union_box(graph: &TileGraph, members: &[u32]) -> BoundingBox {
    let mut b = graph.nodes[members[0] as usize].bounds;
    for &m in &members[1..] {
        let n = &graph.nodes[m as usize].bounds;
        b.min = b.min.min(n.min);
        b.max = b.max.max(n.max);
    }
    b
}

fn area_of(graph: &TileGraph, members: &[u32]) -> f64 {
    members.iter().map(|&m| graph.nodes[m as usize].area).sum()
}

/// Hand-labelled grammars: same box extents (within the offset), areas within the
/// fraction, same number of members.
pub struct BoxMatcher {
    pub tolerances: ApproxTolerances,
}

impl ShapeMatcher for BoxMatcher {
    fn matches(&self, graph: &TileGraph, a: &[u32], b: &[u32]) -> Option<Deviation> {
        if a.len() != b.len() {
            return None;
        }
        let (ea, eb) = (union_box(graph, a).size(), union_box(graph, b).size());
        let distance = (ea - eb).abs().max_element();
        let (aa, ab) = (area_of(graph, a), area_of(graph, b));
        let unmatched_area = (aa - ab).abs() / aa.max(ab).max(f64::MIN_POSITIVE);
        (distance <= self.tolerances.offset && unmatched_area <= self.tolerances.area_fraction)
            .then_some(Deviation {
                distance,
                unmatched_area,
            })
    }
}

/// Area samples (point, region normal) of one piece.
type SampleList = Vec<(DVec3, DVec3)>;

/// Area samples (point, region normal) of one member, shared between comparisons.
type Samples = std::sync::Arc<Vec<(DVec3, DVec3)>>;

/// Graphs from a mesh: sampled surfaces compared under candidate motions.
pub struct SurfaceMatcher<'a> {
    geometry: ContextGeometry<'a>,
    corners: PointGrid,
    corner_positions: Vec<DVec3>,
    radius: f64,
    spacing: f64,
    tolerances: ApproxTolerances,
    /// Area samples per member node.
    samples: Mutex<HashMap<u32, Samples>>,
}

impl<'a> SurfaceMatcher<'a> {
    pub fn new(
        mesh: &'a Mesh,
        features: &'a Features,
        radius: f64,
        tolerances: ApproxTolerances,
    ) -> SurfaceMatcher<'a> {
        let corner_positions: Vec<DVec3> = features.corners.iter().map(|c| c.position).collect();
        SurfaceMatcher {
            geometry: ContextGeometry::new(mesh, features),
            corners: PointGrid::new(corner_positions.clone(), radius),
            corner_positions,
            radius,
            spacing: radius / 4.0,
            tolerances,
            samples: Mutex::new(HashMap::new()),
        }
    }

    fn corner_of(graph: &TileGraph, node: u32) -> Option<u32> {
        match graph.nodes[node as usize].source {
            Some(TileSource::Corner { corner, .. }) => Some(corner),
            _ => None,
        }
    }

    /// Area samples (point, normal) of the members' rigid tiles: within r of a member
    /// corner and nearer to it than to any other corner. Each member's samples depend
    /// on that member alone, so they are cached per member and concatenated.
    fn samples(&self, graph: &TileGraph, members: &[u32]) -> SampleList {
        let mut out = Vec::new();
        for &m in members {
            out.extend_from_slice(&self.member_samples(graph, m));
        }
        out
    }

    fn member_samples(&self, graph: &TileGraph, m: u32) -> Samples {
        if let Some(s) = self.samples.lock().expect("sample cache").get(&m) {
            return s.clone();
        }
        let mut out = Vec::new();
        if let Some(corner) = Self::corner_of(graph, m) {
            let centre = self.corner_positions[corner as usize];
            for s in self.geometry.samples(centre, self.radius, self.spacing) {
                let Some(normal) = s.normal else { continue };
                let own = s.point.distance_squared(centre);
                let mut nearest = true;
                self.corners.for_each_within(s.point, self.radius, |c, q| {
                    if c != corner && q.distance_squared(s.point) < own {
                        nearest = false;
                    }
                });
                if nearest {
                    out.push((s.point, normal));
                }
            }
        }
        let out = std::sync::Arc::new(out);
        self.samples
            .lock()
            .expect("sample cache")
            .insert(m, out.clone());
        out
    }

    /// Fraction of `samples` that `motion` does not put on the surface, and the largest
    /// distance of those it does. Stops as soon as more than the allowed fraction is
    /// unmatched (the motion is refused then, and the fraction returned is above it).
    fn one_way(&self, samples: &[(DVec3, DVec3)], motion: &RigidMotion) -> (f64, f64) {
        let cos = self.tolerances.normal_deg.to_radians().cos();
        let allowed = (self.tolerances.area_fraction * samples.len() as f64).floor() as usize;
        let mut unmatched = 0usize;
        let mut worst: f64 = 0.0;
        for &(p, n) in samples {
            if unmatched > allowed {
                break;
            }
            let q = motion.apply(p);
            let normal = motion.apply_vector(n);
            let nearest = self
                .geometry
                .nearest_within(q, self.tolerances.offset, worst, |t| {
                    self.geometry.triangle_normals[t as usize].dot(normal) >= cos
                });
            if let Some(distance) = nearest {
                worst = worst.max(distance);
            } else {
                unmatched += 1;
            }
        }
        (unmatched as f64 / samples.len().max(1) as f64, worst)
    }
}

impl ShapeMatcher for SurfaceMatcher<'_> {
    fn matches(&self, graph: &TileGraph, a: &[u32], b: &[u32]) -> Option<Deviation> {
        let corners_a: Vec<u32> = a
            .iter()
            .filter_map(|&m| Self::corner_of(graph, m))
            .collect();
        let corners_b: Vec<u32> = b
            .iter()
            .filter_map(|&m| Self::corner_of(graph, m))
            .collect();
        if corners_a.len() != corners_b.len() || corners_a.is_empty() || a.len() != b.len() {
            return None;
        }
        let loose = MatchTolerances {
            epsilon: self.tolerances.offset,
            normal_cos: self.tolerances.normal_deg.to_radians().cos(),
        };
        let anchor = corners_a[0];
        let anchor_context: CornerContext = self.geometry.corner_context(anchor as usize);
        // Sampled only once a candidate motion lands every corner: most pairs never
        // get that far.
        let mut sampled: Option<(SampleList, SampleList)> = None;
        for &target in &corners_b {
            let target_context = self.geometry.corner_context(target as usize);
            for rotation in candidate_rotations(&anchor_context, &target_context, &loose) {
                let motion = RigidMotion::mapping_point(
                    rotation,
                    anchor_context.position,
                    target_context.position,
                );
                // Every corner must land near a corner of the other piece.
                let corners_land = corners_a.iter().all(|&c| {
                    let q = motion.apply(self.corner_positions[c as usize]);
                    corners_b.iter().any(|&d| {
                        self.corner_positions[d as usize].distance(q) <= self.tolerances.offset
                    })
                });

                if !corners_land {
                    continue;
                }

                let (samples_a, samples_b) =
                    sampled.get_or_insert_with(|| (self.samples(graph, a), self.samples(graph, b)));
                let (miss_ab, far_ab) = self.one_way(samples_a, &motion);
                if miss_ab > self.tolerances.area_fraction {
                    continue;
                }
                let (miss_ba, far_ba) = self.one_way(samples_b, &motion.inverse());
                if miss_ba > self.tolerances.area_fraction {
                    continue;
                }

                return Some(Deviation {
                    distance: far_ab.max(far_ba),
                    unmatched_area: miss_ab.max(miss_ba),
                });
            }
        }
        None
    }
}
