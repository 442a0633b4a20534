//! Shape variations a finished kit can build (paper Sec. 4.4, 4.5 and 6; DESIGN.md
//! "Blocks", variants).
//!
//! **Periods.** Each chosen pair of global cuts (Sec. 4.5) has planes o1 < o2 along
//! a normal n and a translation T taking the model's slab at o1 onto the one at o2.
//! The model is A (n·x ≤ o1) ∪ M (o1 ≤ n·x ≤ o2) ∪ B (n·x ≥ o2). Lengthened by k
//! periods it is A ∪ M ∪ (M+T) ∪ … ∪ (M+kT) ∪ (B+kT); shortened by one it is
//! A ∪ (B−T). A variant is built twice, independently:
//!
//! - from the kit's own types only: every instance is classified by its exact piece
//!   at its pose (its extent along n must lie in A, M or B within a small tolerance;
//!   an instance that straddles a plane is an error naming it); A's instances stay,
//!   M's are repeated at their pose translated by jT (j = 0…k), B's are moved by kT
//!   (by −T, dropping M, for the shorter one);
//! - geometrically: the model trimmed into its slabs by Manifold, translated, united.
//!
//! The checks then compare the two: the geometric variant must be one closed,
//! oriented, positive-volume solid of volume vol(A) + (k+1)·vol(M) + vol(B) (0.1 %),
//! and the placed exact pieces must not overlap each other nor stick out of it (by
//! more than their area times ε, what congruence within ε allows), with a total the
//! kit's covered volume plus k times M's share.
//!
//! **Swaps** (Sec. 6, "individual rigid pieces can also be swapped, e.g. the tower
//! tops"). Two rigid types fit the same socket when the parts of their exact solids'
//! boundaries that are not on the model's surface (the mating faces: triangles whose
//! centroid is farther than ε from it) are congruent under a rigid motion M, within ε
//! (Hausdorff). The swapped variant puts type B at every instance of A, at pose_A ∘ M;
//! its solid is (model − A's exact pieces) ∪ B's exact pieces, checked the same way.
//! Types whose mating faces differ cannot be swapped after printing (Sec. 6: "only
//! possible if both pieces have the same silhouette"); finding no pair is a result.
//! Two types whose exact solids are congruent as a whole (the kit tells them apart by
//! their clearance cuts) swap without changing the shape: that variant's solid is
//! the model itself, since the boolean of surfaces that agree only within ε leaves
//! degenerate fins.

use std::time::Instant;

use glam::DVec3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use super::congruence::{HAUSDORFF_SAMPLES, Signature, candidate_motions};
use super::{BlockKind, Kit, KitCutPair};
use crate::check::{hausdorff, solid_check};
use crate::csg::{CsgError, Solid};
use crate::mesh::Mesh;
use crate::mesh::bvh::Bvh;
use crate::mesh::topology::{bodies, edge_uses};
use crate::symmetry::RigidMotion;

/// Relative volume error a variant may have.
pub const VOLUME_TOLERANCE: f64 = 1e-3;
/// Exact pieces below this volume (mm³) that Manifold refuses are slivers, taken as
/// empty.
pub const DEGENERATE_VOLUME: f64 = 1e-3;
/// How far past a pair's planes the geometric variant's slabs reach into each other,
/// as a fraction of r ([`period_solid`]).
pub const PERIOD_OVERLAP: f64 = 0.125;

#[derive(Debug, Error)]
pub enum VariantError {
    #[error(
        "instance {instance} (type {type_name}) straddles cut plane pair {pair}: it spans \
         {min:.4} … {max:.4} mm along the normal, the planes are at {o1:.4} and {o2:.4} mm"
    )]
    Straddles {
        instance: usize,
        type_name: String,
        pair: usize,
        min: f64,
        max: f64,
        o1: f64,
        o2: f64,
    },
    #[error("type {type_name}: its exact solid cannot be handed to Manifold: {source}")]
    Piece {
        type_name: String,
        #[source]
        source: CsgError,
    },
    #[error("the model cannot be handed to Manifold: {0}")]
    Model(#[source] CsgError),
    #[error("cut pair {0} has a translation that does not move along its normal")]
    NoPeriod(usize),
}

/// Which slab of a cut pair an instance lies in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Side {
    /// n·x ≤ o1.
    Below,
    /// o1 ≤ n·x ≤ o2: one period.
    Between,
    /// n·x ≥ o2.
    Above,
}

/// One piece of a variant: a kit type at a pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Placement {
    /// Index into [`Kit::types`].
    pub block_type: usize,
    /// Type frame → world.
    pub pose: RigidMotion,
    /// The kit instance it is a copy of.
    pub instance: usize,
}

/// What a variant does to the kit's model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case")]
pub enum VariantKind {
    /// `periods` = k ≥ 1 periods added (lengthened), or −1 (shortened by one).
    Period {
        /// Index into [`Kit::pairs`].
        pair: usize,
        periods: i32,
        normal: DVec3,
        offsets: [f64; 2],
        translation: DVec3,
        /// |T|, mm.
        period: f64,
    },
    /// Type `to` put at every instance of type `from`, at pose ∘ `motion`.
    Swap {
        from: String,
        to: String,
        motion: RigidMotion,
        /// Hausdorff distance between the moved mating faces, mm.
        distance: f64,
        /// The two types' exact solids are congruent as a whole: no change of shape.
        same_shape: bool,
    },
}

/// Pieces of one type: in the kit, in the variant, and what must be printed extra.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TypeCount {
    pub name: String,
    pub kit: usize,
    pub variant: usize,
    /// variant − kit: pieces to print beyond one kit (negative: left over).
    pub extra: i64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantVolumes {
    /// vol(A) + (k+1)·vol(M) + vol(B), or model − n·vol(A) + n·vol(B) for a swap.
    pub expected: f64,
    /// The geometric variant's volume.
    pub solid: f64,
    /// (solid − expected) / expected.
    pub error: f64,
    /// Σ exact volumes of the placed pieces.
    pub pieces_exact: f64,
    /// The kit's covered volume plus k times M's share (swaps: minus A's pieces, plus
    /// B's).
    pub covered_expected: f64,
    /// Volume of the union of the placed exact pieces.
    pub pieces_union: f64,
    /// Volume of the placed exact pieces outside the geometric variant.
    pub pieces_outside: f64,
    /// What congruence within ε allows for overlaps and the part outside: Σ placed
    /// exact areas × ε.
    pub allowance: f64,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VariantChecks {
    /// Bodies thinner than ε dropped from the boolean result ([`drop_slivers`]).
    pub slivers_dropped: usize,
    pub sliver_volume: f64,
    /// Zero-area triangles removed from the boolean result (needles collapsed, caps
    /// split into their neighbours), as the loader removes them.
    #[serde(default)]
    pub degenerate_removed: usize,
    pub closed_manifold: bool,
    pub consistently_oriented: bool,
    pub self_intersecting_pairs: usize,
    pub bodies: usize,
    pub volume_matches: bool,
    /// Placed pieces overlap by at most the allowance.
    pub pieces_disjoint: bool,
    /// Placed pieces lie inside the geometric variant up to the allowance.
    pub pieces_inside: bool,
    pub problems: Vec<String>,
}

impl VariantChecks {
    pub fn passed(&self) -> bool {
        self.problems.is_empty()
    }
}

/// One variant: the placements from the kit's types, the geometric solid, checks.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Variant {
    /// `pair0-longer-1`, `pair0-shorter-1`, `swap-R3-R5`.
    pub name: String,
    #[serde(flatten)]
    pub kind: VariantKind,
    pub placements: Vec<Placement>,
    pub counts: Vec<TypeCount>,
    pub volumes: VariantVolumes,
    pub checks: VariantChecks,
    pub seconds: f64,
    /// The geometric variant (written as `<name>.stl`).
    #[serde(skip)]
    pub solid: Mesh,
}

/// Two rigid types whose mating faces are congruent.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwapPair {
    pub from: usize,
    pub to: usize,
    /// `to`'s type frame → `from`'s type frame.
    pub motion: RigidMotion,
    pub distance: f64,
    /// The whole exact solids are congruent too: the swap changes no shape (the kit
    /// tells the types apart by their neighbours or their clearance cuts).
    pub same_shape: bool,
}

/// What the swap search looked at.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SwapSearch {
    pub rigid_types: usize,
    /// Pairs whose mating areas and moments agreed, so that motions were tried.
    pub pairs_tried: usize,
    pub pairs: Vec<SwapPair>,
    /// Mating area per rigid type, mm² (name, area).
    pub mating_areas: Vec<(String, f64)>,
    pub seconds: f64,
}

/// Everything [`variants`] found.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Variants {
    pub variants: Vec<Variant>,
    pub swaps: SwapSearch,
    pub seconds: f64,
}

/// A kit with the solids the variants are built from: the model and every type's
/// exact solid as Manifold solids.
pub struct Prepared<'a> {
    pub kit: &'a Kit,
    pub model: &'a Mesh,
    model_solid: Solid,
    exact: Vec<Solid>,
    exact_area: Vec<f64>,
    exact_volume: Vec<f64>,
}

impl<'a> Prepared<'a> {
    /// `model` and the types' exact meshes must be welded closed solids.
    pub fn new(kit: &'a Kit, model: &'a Mesh) -> Result<Prepared<'a>, VariantError> {
        let model_solid = Solid::from_mesh(model).map_err(VariantError::Model)?;
        let mut exact = Vec::with_capacity(kit.types.len());
        for t in &kit.types {
            match Solid::from_mesh(&t.exact) {
                Ok(s) => exact.push(s),
                // A sliver the cutting left without volume adds nothing to a union.
                Err(_) if t.exact.signed_volume().abs() < DEGENERATE_VOLUME => {
                    exact.push(Solid::empty())
                }
                Err(source) => {
                    return Err(VariantError::Piece {
                        type_name: t.name.clone(),
                        source,
                    });
                }
            }
        }
        Ok(Prepared {
            kit,
            model,
            model_solid,
            exact_area: kit.types.iter().map(|t| t.exact.surface_area()).collect(),
            exact_volume: kit.types.iter().map(|t| t.exact.signed_volume()).collect(),
            exact,
        })
    }

    fn placed_exact(&self, p: &Placement) -> Solid {
        self.exact[p.block_type].transformed(&p.pose)
    }
}

/// The slab of every instance for cut pair `pair`.
pub fn classify(kit: &Kit, pair: usize) -> Result<Vec<Side>, VariantError> {
    let p = &kit.pairs[pair];
    let [o1, o2] = p.offsets;
    let tol = kit.epsilon.max(1e-6);
    kit.instances
        .iter()
        .enumerate()
        .map(|(i, inst)| {
            let t = &kit.types[inst.block_type];
            let (mut min, mut max) = (f64::INFINITY, f64::NEG_INFINITY);
            for &v in t.exact.triangles.iter().flatten() {
                let d = p.normal.dot(inst.pose.apply(t.exact.positions[v as usize]));
                min = min.min(d);
                max = max.max(d);
            }
            if max <= o1 + tol {
                Ok(Side::Below)
            } else if min >= o2 - tol {
                Ok(Side::Above)
            } else if min >= o1 - tol && max <= o2 + tol {
                Ok(Side::Between)
            } else {
                Err(VariantError::Straddles {
                    instance: i,
                    type_name: t.name.clone(),
                    pair,
                    min,
                    max,
                    o1,
                    o2,
                })
            }
        })
        .collect()
}

/// The placements of the model changed by `periods` (k ≥ 1 added, or −1 removed)
/// along cut pair `pair`, from the kit's types only.
pub fn period_placements(
    kit: &Kit,
    sides: &[Side],
    pair: &KitCutPair,
    periods: i32,
) -> Vec<Placement> {
    let moved = |i: usize, shift: DVec3| {
        let inst = &kit.instances[i];
        Placement {
            block_type: inst.block_type,
            pose: RigidMotion {
                rotation: inst.pose.rotation,
                translation: inst.pose.translation + shift,
            },
            instance: i,
        }
    };
    let mut out = Vec::new();
    for (i, side) in sides.iter().enumerate() {
        match side {
            Side::Below => out.push(moved(i, DVec3::ZERO)),
            Side::Between => {
                for j in 0..=periods.max(-1) {
                    out.push(moved(i, pair.translation * j as f64));
                }
            }
            Side::Above => out.push(moved(i, pair.translation * periods as f64)),
        }
    }
    out
}

/// The geometric variant: the model's slabs, translated and united. Returns the solid
/// and vol(A), vol(M), vol(B).
///
/// The slabs are united with `overlap` (less than r) of the model on each side of the
/// planes they meet at, not as slabs that only touch: Manifold 3.0, which manifold-rs
/// 0.7 vendors, leaves the two faces of solids that only touch in the union, and
/// whether it does changes with the plane's offset by 0.1 mm (the corpus keep's
/// lengthened variants came out as two bodies; PyPI's manifold3d 3.0.1–3.3.2 does the
/// same on them, 4.0 does not). Within r of its planes the model is the same on both
/// sides of a pair (that is how the pair was found), so the overlaps agree; where
/// they do not, the volume check below tells.
pub fn period_solid(
    model: &Solid,
    pair: &KitCutPair,
    periods: i32,
    overlap: f64,
) -> (Solid, [f64; 3]) {
    let n = pair.normal;
    let [o1, o2] = pair.offsets;
    let h = overlap;
    let below = |offset: f64| model.trim_by_plane(-n, -offset);
    let above = |offset: f64| model.trim_by_plane(n, offset);
    let volumes = [
        below(o1).volume(),
        above(o1).trim_by_plane(-n, -o2).volume(),
        above(o2).volume(),
    ];
    let t = pair.translation;
    let parts = if periods < 0 {
        // A ∪ (B − T), which meet at o1.
        vec![below(o1 + h), above(o2 - h).translate(-t)]
    } else {
        // A ∪ M, then M + jT (j = 1 … k − 1), then (M ∪ B) + kT.
        let middle = above(o1 - h).trim_by_plane(-n, -(o2 + h));
        let mut parts = vec![below(o2 + h)];
        for j in 1..periods {
            parts.push(middle.translate(t * j as f64));
        }
        parts.push(above(o1 - h).translate(t * periods as f64));
        parts
    };
    (Solid::union_all(parts), volumes)
}

/// Per-type counts of a set of placements against the kit's own.
pub fn type_counts(kit: &Kit, placements: &[Placement]) -> Vec<TypeCount> {
    let mut variant = vec![0usize; kit.types.len()];
    for p in placements {
        variant[p.block_type] += 1;
    }
    kit.types
        .iter()
        .zip(variant)
        .map(|(t, v)| TypeCount {
            name: t.name.clone(),
            kit: t.instances.len(),
            variant: v,
            extra: v as i64 - t.instances.len() as i64,
        })
        .collect()
}

/// Drop the bodies of `mesh` thinner than `epsilon` (volume below area × ε / 2): the
/// slivers a boolean leaves between surfaces that agree only within ε (a swapped
/// piece against its neighbours' cuts). Returns the mesh, how many bodies went and
/// their total volume.
pub fn drop_slivers(mesh: &Mesh, epsilon: f64) -> (Mesh, usize, f64) {
    let (body_of, count) = bodies(mesh, &edge_uses(mesh));
    if count <= 1 {
        return (mesh.clone(), 0, 0.0);
    }
    let mut volume = vec![0.0; count];
    let mut area = vec![0.0; count];
    let origin = mesh.bounding_box().map_or(DVec3::ZERO, |b| b.center());
    for (t, &b) in body_of.iter().enumerate() {
        volume[b as usize] += mesh.signed_volume_of([t], origin);
        area[b as usize] += mesh.triangle_area(t);
    }
    let sliver: Vec<bool> = (0..count)
        .map(|b| volume[b].abs() < area[b] * epsilon * 0.5)
        .collect();
    let triangles = mesh
        .triangles
        .iter()
        .zip(&body_of)
        .filter(|(_, b)| !sliver[**b as usize])
        .map(|(t, _)| *t)
        .collect();
    let dropped = sliver.iter().filter(|s| **s).count();
    let dropped_volume = (0..count).filter(|&b| sliver[b]).map(|b| volume[b]).sum();
    (
        Mesh::new(mesh.positions.clone(), triangles).compacted(),
        dropped,
        dropped_volume,
    )
}

/// The checks shared by every variant.
fn check_variant(
    prepared: &Prepared,
    solid: &Solid,
    placements: &[Placement],
    expected: f64,
    covered_expected: f64,
) -> (Mesh, VariantVolumes, VariantChecks) {
    let kit = prepared.kit;
    let (mut mesh, slivers, sliver_volume) = drop_slivers(&solid.to_mesh(), kit.epsilon);
    // The model's weld distance ε, as every other solid check uses.
    let weld = mesh.bounding_box().map_or(1e-6, |b| {
        b.diagonal() * crate::config::ToleranceConfig::default().epsilon_rel
    });
    // The booleans leave zero-area triangles where the slabs' faces meet (needles
    // and caps at T-junctions, like OpenSCAD's renders), and vertices a hair apart
    // where a slab's copy meets the model's own surface: welded within ε and removed
    // the way the loader does it, which keeps the surface closed and its volume. The
    // corpus fortress's variants failed on nothing else, and the hex tower's shorter
    // one on a needle 0.0003 mm long once the slabs overlap (`period_solid`).
    let welded = crate::mesh::slivers::weld_and_remove_slivers(
        &mesh,
        &crate::mesh::validate::ValidationTolerances { epsilon: weld },
    );
    let degenerate_removed = welded.slivers.total();
    mesh = welded.mesh;
    let check = solid_check(&mesh, weld);
    let (_, body_count) = bodies(&mesh, &edge_uses(&mesh));
    let volume = mesh.signed_volume();
    let error = (volume - expected) / expected;

    let pieces_exact: f64 = placements
        .iter()
        .map(|p| prepared.exact_volume[p.block_type])
        .sum();
    let allowance: f64 = placements
        .iter()
        .map(|p| prepared.exact_area[p.block_type])
        .sum::<f64>()
        * kit.epsilon;
    let union = Solid::union_all(placements.iter().map(|p| prepared.placed_exact(p)));
    let pieces_union = union.volume();
    let pieces_outside = union.difference(solid).volume();

    let mut problems = check.problems();
    if body_count != 1 {
        problems.push(format!("the variant has {body_count} bodies, not 1"));
    }
    let volume_matches = error.abs() <= VOLUME_TOLERANCE;
    if !volume_matches {
        problems.push(format!(
            "volume {volume:.2} mm³, expected {expected:.2} mm³ ({:+.3} %)",
            error * 100.0
        ));
    }
    let pieces_disjoint = pieces_exact - pieces_union <= allowance;
    if !pieces_disjoint {
        problems.push(format!(
            "placed pieces overlap by {:.3} mm³ (allowed {allowance:.3})",
            pieces_exact - pieces_union
        ));
    }
    let pieces_inside = pieces_outside <= allowance;
    if !pieces_inside {
        problems.push(format!(
            "{pieces_outside:.3} mm³ of the placed pieces lie outside the variant (allowed {allowance:.3})"
        ));
    }
    let checks = VariantChecks {
        slivers_dropped: slivers,
        sliver_volume,
        degenerate_removed,
        closed_manifold: check.closed_manifold,
        consistently_oriented: check.consistently_oriented,
        self_intersecting_pairs: check.self_intersecting_pairs,
        bodies: body_count,
        volume_matches,
        pieces_disjoint,
        pieces_inside,
        problems,
    };
    let volumes = VariantVolumes {
        expected,
        solid: volume,
        error,
        pieces_exact,
        covered_expected,
        pieces_union,
        pieces_outside,
        allowance,
    };
    (mesh, volumes, checks)
}

/// The variant of cut pair `pair` changed by `periods` (k ≥ 1, or −1).
pub fn period_variant(
    prepared: &Prepared,
    pair: usize,
    periods: i32,
) -> Result<Variant, VariantError> {
    let started = Instant::now();
    let kit = prepared.kit;
    let p = &kit.pairs[pair];
    if p.translation.dot(p.normal) <= 0.0 {
        return Err(VariantError::NoPeriod(pair));
    }
    let sides = classify(kit, pair)?;
    let placements = period_placements(kit, &sides, p, periods);
    let (solid, [va, vm, vb]) = period_solid(
        &prepared.model_solid,
        p,
        periods,
        kit.radius * PERIOD_OVERLAP,
    );
    let expected = va + (periods + 1) as f64 * vm + vb;
    let m_share: f64 = sides
        .iter()
        .zip(&kit.instances)
        .filter(|(s, _)| **s == Side::Between)
        .map(|(_, i)| i.exact_volume)
        .sum();
    let covered_expected = kit.volumes.covered + periods as f64 * m_share;
    let (mesh, volumes, checks) =
        check_variant(prepared, &solid, &placements, expected, covered_expected);
    let name = if periods < 0 {
        format!("pair{pair}-shorter-{}", -periods)
    } else {
        format!("pair{pair}-longer-{periods}")
    };
    Ok(Variant {
        name,
        kind: VariantKind::Period {
            pair,
            periods,
            normal: p.normal,
            offsets: p.offsets,
            translation: p.translation,
            period: p.translation.length(),
        },
        counts: type_counts(kit, &placements),
        placements,
        volumes,
        checks,
        seconds: started.elapsed().as_secs_f64(),
        solid: mesh,
    })
}

/// Triangles of `exact` (type frame) that are mating faces at `pose`: their centroid
/// is farther than `epsilon` from the model's surface.
pub fn mating_faces(
    exact: &Mesh,
    pose: &RigidMotion,
    model: &Mesh,
    bvh: &Bvh,
    epsilon: f64,
) -> Mesh {
    let triangles = exact
        .triangles
        .iter()
        .enumerate()
        .filter(|&(t, _)| {
            let [a, b, c] = exact.corners(t);
            let centroid = pose.apply((a + b + c) / 3.0);
            !bvh.any_within(model, centroid, epsilon, |_| true)
        })
        .map(|(_, &tri)| tri)
        .collect();
    Mesh::new(exact.positions.clone(), triangles).compacted()
}

/// Of the candidate motions taking `a` onto `b`, the one with the smallest Hausdorff
/// distance, if that is within `tolerance`. Not the first within tolerance (as
/// [`find_motion`](super::congruence::find_motion) returns): mating faces of small, nearly symmetric pieces have
/// nearly degenerate principal axes, and a motion tilted by a degree can pass ε while
/// leaving slivers where the swapped piece meets its neighbours.
pub fn best_motion(
    a: &Mesh,
    sa: &Signature,
    b: &Mesh,
    sb: &Signature,
    tolerance: f64,
) -> Option<(RigidMotion, f64)> {
    let mut best: Option<(RigidMotion, f64)> = None;
    for motion in candidate_motions(sa, sb) {
        if motion.apply(sa.centroid).distance(sb.centroid) > tolerance * 4.0 + 1e-9 {
            continue;
        }
        let moved = a.transformed(motion.rotation, motion.translation);
        let Ok(d) = hausdorff(&moved, b, HAUSDORFF_SAMPLES) else {
            continue;
        };
        if d <= tolerance && best.is_none_or(|(_, e)| d < e) {
            best = Some((motion, d));
        }
    }
    best
}

/// Pairs of rigid types with congruent mating faces (both orders).
pub fn swappable_pairs(kit: &Kit, model: &Mesh) -> SwapSearch {
    let started = Instant::now();
    let bvh = Bvh::new(model);
    let eps = kit.epsilon;
    let rigid: Vec<usize> = (0..kit.types.len())
        .filter(|&t| kit.types[t].kind == BlockKind::Rigid && !kit.types[t].instances.is_empty())
        .collect();
    let mating: Vec<(Mesh, Signature)> = rigid
        .iter()
        .map(|&t| {
            let ty = &kit.types[t];
            let pose = kit.instances[ty.instances[0]].pose;
            let m = mating_faces(&ty.exact, &pose, model, &bvh, eps);
            let s = Signature::of(&m);
            (m, s)
        })
        .collect();
    let mut pairs = Vec::new();
    let mut tried = 0;
    for (ia, &a) in rigid.iter().enumerate() {
        for (ib, &b) in rigid.iter().enumerate() {
            if ia == ib {
                continue;
            }
            let ((ma, sa), (mb, sb)) = (&mating[ia], &mating[ib]);
            if ma.is_empty() || mb.is_empty() {
                continue;
            }
            // Mating faces are open surfaces: compare area and moments only.
            let rel = 0.02;
            let close = |x: f64, y: f64, s: f64| (x - y).abs() <= rel * s.max(1e-9);
            let scale_m = sa.moments.max_element().max(sb.moments.max_element());
            if !close(sa.area, sb.area, sa.area.max(sb.area))
                || !(0..3).all(|i| close(sa.moments[i], sb.moments[i], scale_m))
            {
                continue;
            }
            tried += 1;
            // The motion taking b's mating faces closest onto a's, in the type frames.
            if let Some((motion, distance)) = best_motion(mb, sb, ma, sa, eps) {
                let whole = hausdorff(
                    &kit.types[b]
                        .exact
                        .transformed(motion.rotation, motion.translation),
                    &kit.types[a].exact,
                    HAUSDORFF_SAMPLES,
                )
                .unwrap_or(f64::INFINITY);
                pairs.push(SwapPair {
                    from: a,
                    to: b,
                    motion,
                    distance,
                    same_shape: whole <= eps,
                });
            }
        }
    }
    SwapSearch {
        rigid_types: rigid.len(),
        pairs_tried: tried,
        pairs,
        mating_areas: rigid
            .iter()
            .zip(&mating)
            .map(|(&t, (m, _))| (kit.types[t].name.clone(), m.surface_area()))
            .collect(),
        seconds: started.elapsed().as_secs_f64(),
    }
}

/// The variant with type `swap.to` at every instance of `swap.from`.
pub fn swap_variant(prepared: &Prepared, swap: &SwapPair) -> Variant {
    let started = Instant::now();
    let kit = prepared.kit;
    let (from, to) = (&kit.types[swap.from], &kit.types[swap.to]);
    let mut placements = Vec::with_capacity(kit.instances.len());
    for (i, inst) in kit.instances.iter().enumerate() {
        placements.push(if inst.block_type == swap.from {
            Placement {
                block_type: swap.to,
                pose: inst.pose.after(&swap.motion),
                instance: i,
            }
        } else {
            Placement {
                block_type: inst.block_type,
                pose: inst.pose,
                instance: i,
            }
        });
    }
    let removed = Solid::union_all(from.instances.iter().map(|&i| {
        prepared.placed_exact(&Placement {
            block_type: swap.from,
            pose: kit.instances[i].pose,
            instance: i,
        })
    }));
    let added = Solid::union_all(
        placements
            .iter()
            .filter(|p| {
                p.block_type == swap.to && kit.instances[p.instance].block_type == swap.from
            })
            .map(|p| prepared.placed_exact(p)),
    );
    // Types congruent as a whole change no shape: the variant is the model. The
    // boolean would only add fins where surfaces agree within ε but not exactly
    // (on the bridge: hundreds of degenerate and crossing triangles).
    let solid = if swap.same_shape {
        prepared.model_solid.clone()
    } else {
        prepared.model_solid.difference(&removed).union(&added)
    };
    let n = from.instances.len() as f64;
    let delta = n * (prepared.exact_volume[swap.to] - prepared.exact_volume[swap.from]);
    let expected = prepared.model_solid.volume() + delta;
    let covered_expected = kit.volumes.covered + delta;
    let (mesh, volumes, checks) =
        check_variant(prepared, &solid, &placements, expected, covered_expected);
    Variant {
        name: format!("swap-{}-{}", from.name, to.name),
        kind: VariantKind::Swap {
            from: from.name.clone(),
            to: to.name.clone(),
            motion: swap.motion,
            distance: swap.distance,
            same_shape: swap.same_shape,
        },
        counts: type_counts(kit, &placements),
        placements,
        volumes,
        checks,
        seconds: started.elapsed().as_secs_f64(),
        solid: mesh,
    }
}

/// Every variant of the kit: for each cut pair shorter by one and longer by 1 …
/// `max_periods`; then every swap of rigid types. `progress` hears each name first.
/// The kit a variant is: the kit's types, with an instance per placement (a copy
/// of the kit instance it repeats, at the placement's pose), so that what reads a
/// kit through its types' solids at the instances' poses ([`Kit::placed`]: the
/// assembly order, the booklet) reads the variant. The instances' own cut meshes
/// are the copied instance's, where it was.
pub fn as_kit(kit: &Kit, variant: &Variant) -> Kit {
    let mut out = kit.clone();
    out.instances = variant
        .placements
        .iter()
        .map(|p| {
            let mut instance = kit.instances[p.instance].clone();
            instance.block_type = p.block_type;
            instance.pose = p.pose;
            instance
        })
        .collect();
    for (t, ty) in out.types.iter_mut().enumerate() {
        ty.instances = (0..out.instances.len())
            .filter(|&i| out.instances[i].block_type == t)
            .collect();
    }
    out
}

pub fn variants(
    kit: &Kit,
    model: &Mesh,
    max_periods: u32,
    progress: &mut dyn FnMut(&str),
) -> Result<Variants, VariantError> {
    let started = Instant::now();
    let prepared = Prepared::new(kit, model)?;
    let mut out = Vec::new();
    for pair in 0..kit.pairs.len() {
        let periods = std::iter::once(-1).chain(1..=max_periods as i32);
        for k in periods {
            progress(&format!("pair {pair}, {k:+} periods"));
            out.push(period_variant(&prepared, pair, k)?);
        }
    }
    progress("swappable rigid types");
    let swaps = swappable_pairs(kit, model);
    for s in &swaps.pairs {
        progress(&format!(
            "swap {} → {}",
            kit.types[s.from].name, kit.types[s.to].name
        ));
        out.push(swap_variant(&prepared, s));
    }
    Ok(Variants {
        variants: out,
        swaps,
        seconds: started.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::blocks::{BlockConfig, BlockType, Congruence, Instance, KitVolumes};

    /// A comb along x: a base 40 × 5 × 2 with four teeth 4 × 5 × 2 at x = 3…7, 13…17,
    /// 23…27, 33…37, as one solid.
    fn comb() -> Solid {
        let mut s = Solid::box_between(DVec3::ZERO, DVec3::new(40.0, 5.0, 2.0));
        for i in 0..4 {
            let x = 10.0 * i as f64;
            s = s.union(&Solid::box_between(
                DVec3::new(x + 3.0, 4.0, 0.0),
                DVec3::new(x + 7.0, 10.0, 2.0),
            ));
        }
        s
    }

    /// The comb cut into its four 10 mm cells: one type, four instances.
    fn comb_kit() -> (Kit, Mesh) {
        let model = comb();
        let cell = model
            .trim_by_plane(DVec3::X, 0.0)
            .trim_by_plane(-DVec3::X, -10.0)
            .to_mesh();
        let frame = cell.translated(-DVec3::new(5.0, 5.0, 1.0));
        let instances = (0..4)
            .map(|i| Instance {
                block_type: 0,
                members: vec![],
                grammar_piece: None,
                pose: RigidMotion {
                    rotation: glam::DMat3::IDENTITY,
                    translation: DVec3::new(5.0 + 10.0 * i as f64, 5.0, 1.0),
                },
                exact_shape: Default::default(),
                shape: Default::default(),
                solid: Mesh::default(),
                exact_volume: frame.signed_volume(),
                exact: Mesh::default(),
                volume: frame.signed_volume(),
                congruence: Congruence {
                    distance: 0.0,
                    tolerance: 1e-3,
                    replaced: false,
                },
                fit_distance: 0.0,
                bodies: 1,
            })
            .collect();
        let kit = Kit {
            config: BlockConfig::default(),
            radius: 1.0,
            thickness: 1.0,
            epsilon: 1e-3,
            replacement_tolerance: 1e-3,
            types: vec![BlockType {
                name: "C1".into(),
                kind: BlockKind::Cell,
                grammar_type: None,
                solid: frame.clone(),
                exact: frame.clone(),
                volume: frame.signed_volume(),
                area: frame.surface_area(),
                size: DVec3::new(10.0, 10.0, 2.0),
                instances: vec![0, 1, 2, 3],
            }],
            instances,
            planes: vec![],
            pairs: vec![KitCutPair {
                pair: 0,
                normal: DVec3::X,
                offsets: [10.0, 20.0],
                translation: DVec3::new(10.0, 0.0, 0.0),
            }],
            volumes: KitVolumes {
                model: model.volume(),
                covered: model.volume(),
                pieces_exact: model.volume(),
                pieces: model.volume(),
                overlaps: 0.0,
                exact_area: 0.0,
            },
            slippable_variants: 2,
            absorbed: Vec::new(),
            seconds: 0.0,
        };
        (kit, model.to_mesh())
    }

    #[test]
    fn comb_slabs_add_and_remove_exactly_one_period() {
        let model = comb();
        // Cell: base 10·5·2 = 100 plus the tooth's part above the base 4·5·2 = 40.
        assert!((model.volume() - 560.0).abs() < 1e-3);
        let (kit, _) = comb_kit();
        let pair = &kit.pairs[0];
        for (k, volume, length) in [(-1, 420.0, 30.0), (1, 700.0, 50.0), (2, 840.0, 60.0)] {
            let (solid, [a, m, b]) = period_solid(&model, pair, k, kit.radius * PERIOD_OVERLAP);
            assert!(
                (a - 140.0).abs() < 1e-3 && (m - 140.0).abs() < 1e-3,
                "{a} {m}"
            );
            assert!((b - 280.0).abs() < 1e-3, "{b}");
            let mesh = solid.to_mesh();
            assert!((mesh.signed_volume() - volume).abs() < 1e-3, "k = {k}");
            let bb = mesh.bounding_box().unwrap();
            assert!(
                (bb.size().x - length).abs() < 1e-5,
                "k = {k}: {:?}",
                bb.size()
            );
            assert!(solid_check(&mesh, 1e-6).passed(), "k = {k}");
            assert_eq!(bodies(&mesh, &edge_uses(&mesh)).1, 1);
        }
    }

    #[test]
    fn comb_variants_repeat_the_middle_cell() {
        let (kit, model) = comb_kit();
        assert_eq!(
            classify(&kit, 0).unwrap(),
            vec![Side::Below, Side::Between, Side::Above, Side::Above]
        );
        let found = variants(&kit, &model, 2, &mut |_| {}).unwrap();
        let names: Vec<_> = found.variants.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            names,
            ["pair0-shorter-1", "pair0-longer-1", "pair0-longer-2"]
        );
        for (v, n) in found.variants.iter().zip([3usize, 5, 6]) {
            assert_eq!(v.placements.len(), n, "{}", v.name);
            assert_eq!(v.counts[0].extra, n as i64 - 4);
            assert!(v.checks.passed(), "{}: {:?}", v.name, v.checks.problems);
            assert!((v.volumes.pieces_union - 140.0 * n as f64).abs() < 1e-2);
            assert!((v.volumes.covered_expected - 140.0 * n as f64).abs() < 1e-2);
        }
        // One type only: nothing to swap.
        assert!(found.swaps.pairs.is_empty());
    }

    #[test]
    fn a_piece_across_a_plane_is_named() {
        let (mut kit, _) = comb_kit();
        kit.pairs[0].offsets = [15.0, 25.0];
        let e = classify(&kit, 0).unwrap_err();
        assert!(e.to_string().contains("instance 1 (type C1)"), "{e}");
    }
}
