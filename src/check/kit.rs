//! Stage 8: every check on a whole kit (DESIGN.md "Checks"), per piece type and per
//! instance, as the report `tilekit kit` prints and writes into `report.json`.
//!
//! Failures stop the kit (non-zero exit): a piece that is not a closed solid, a
//! partition that does not add up, an instance that is not its type, no assembly
//! order, a piece that fits no build volume, a part that breaks the printability
//! rule (several bodies, too narrow, too little material, thin walls over more than
//! the allowance). Warnings are reported and do not stop it: thin walls within the
//! allowance, zero-area slivers, triangles that touch within rounding.

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::{
    AssemblyOrder, BuildFit, SolidCheck, WallThickness, assembly_order_with_progress,
    fits_build_volume, solid_check,
};
use crate::blocks::{BlockKind, Kit};
use crate::progress::Progress;

/// What the checks need to know about the printer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CheckConfig {
    pub nozzle_diameter: f64,
    /// Printable box, mm.
    pub build_volume: DVec3,
    /// Partition identity tolerance, relative (0.005: the 0.5 %).
    pub volume_tolerance: f64,
    /// Surface samples per piece for the wall-thickness rays.
    pub thickness_samples: usize,
    /// What every printed part must be ([`super::PrintRule`]).
    pub rule: super::PrintRule,
}

impl CheckConfig {
    pub fn for_printer(nozzle_diameter: f64, build_volume: [f64; 3]) -> CheckConfig {
        CheckConfig {
            nozzle_diameter,
            build_volume: DVec3::from_array(build_volume),
            volume_tolerance: 0.005,
            thickness_samples: 1500,
            rule: super::PrintRule::for_nozzle(nozzle_diameter),
        }
    }

    /// The same with another printability rule (a profile's `[parts]`).
    pub fn with_rule(mut self, rule: super::PrintRule) -> CheckConfig {
        self.rule = rule;
        self
    }
}

/// Checks of one printed type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TypeReport {
    pub name: String,
    pub solid: SolidCheck,
    pub walls: Option<WallThickness>,
    pub build: Option<BuildFit>,
    /// Connected bodies of the printed solid.
    pub bodies: usize,
    /// Its narrowest width, mm, and what of the printability rule it breaks.
    #[serde(default)]
    pub narrowest: f64,
    #[serde(default)]
    pub violations: Vec<super::PrintViolation>,
    /// Instances whose exact cut is not the type's solid at their pose.
    pub incongruent: Vec<usize>,
    /// Largest congruence distance over the instances, mm, and its bound.
    pub worst_congruence: f64,
    pub congruence_tolerance: f64,
    pub failures: Vec<String>,
    pub warnings: Vec<String>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PartitionReport {
    /// Σ exact piece volumes against the covered volume, relative.
    pub identity_error: f64,
    /// Σ pairwise overlaps against the covered volume, relative.
    pub overlap_fraction: f64,
    /// Volume lost to clearance, mm³, and the bound clearance × Σ exact areas.
    pub clearance_loss: f64,
    pub clearance_bound: f64,
    /// Covered volume against the model's (tiles mode leaves the deep interior
    /// hollow).
    pub coverage: f64,
    pub holds: bool,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KitReport {
    pub types: Vec<TypeReport>,
    pub partition: PartitionReport,
    /// The order, over the connected bodies of the printed pieces: `steps[k].piece`
    /// indexes `assembly_parts`.
    pub assembly: Option<AssemblyOrder>,
    /// The physical parts the assembly moves: a piece whose solid falls apart into
    /// several bodies is printed as that many parts, and each goes in on its own.
    #[serde(default)]
    pub assembly_parts: Vec<AssemblyPart>,
    /// Every failure, naming the piece: what stops the kit.
    pub failures: Vec<String>,
    pub warnings: Vec<String>,
}

/// One body of one placed piece.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct AssemblyPart {
    pub instance: usize,
    /// Which of the instance's bodies (0 for a piece in one body).
    pub body: usize,
}

impl KitReport {
    pub fn passed(&self) -> bool {
        self.failures.is_empty()
    }
}

/// The kit's printed parts (every body of every instance at its pose, with its
/// clearance gaps) and an order that puts them in by straight motions (`None`
/// when it could not be computed).
pub fn kit_assembly(kit: &Kit, progress: Progress) -> (Vec<AssemblyPart>, Option<AssemblyOrder>) {
    let mut assembly_parts = Vec::new();
    let mut placed = Vec::new();
    for i in 0..kit.instances.len() {
        for (body, mesh) in crate::blocks::split_bodies(&kit.placed(i))
            .into_iter()
            .enumerate()
        {
            assembly_parts.push(AssemblyPart { instance: i, body });
            placed.push(mesh);
        }
    }
    let tolerance = (kit.config.clearance * 0.5).max(kit.epsilon);
    let assembly =
        assembly_order_with_progress(&placed, &kit_insertion_directions(kit), tolerance, progress)
            .ok();
    (assembly_parts, assembly)
}

/// Insertion directions, in order of preference: lowered from above first, then
/// sideways along the axes, then the diagonals (a corner piece sits in the dent of
/// its neighbours and leaves along the corner's diagonal), from below last.
pub fn insertion_directions() -> Vec<DVec3> {
    let mut all: Vec<DVec3> = Vec::with_capacity(26);
    for x in -1..=1 {
        for y in -1..=1 {
            for z in -1..=1 {
                if (x, y, z) != (0, 0, 0) {
                    all.push(DVec3::new(x as f64, y as f64, z as f64).normalize());
                }
            }
        }
    }
    // Downward first, then by how many axes are involved, then upward.
    all.sort_by(|a, b| {
        let key = |d: &DVec3| {
            let axes = [d.x, d.y, d.z].iter().filter(|c| c.abs() > 1e-9).count();
            (d.z > 1e-9, d.z >= -0.99, axes)
        };
        key(a).cmp(&key(b))
    });
    all
}

/// The 26 directions, then the way into its dent of every swept corner ball in the
/// kit (against its sweep; on slanted and curved faces those are not among the 26).
fn kit_insertion_directions(kit: &Kit) -> Vec<DVec3> {
    fn sweeps(shape: &crate::blocks::shape::Shape, out: &mut Vec<DVec3>) {
        use crate::blocks::shape::Shape;
        match shape {
            Shape::Ball { sweep, .. } if *sweep != DVec3::ZERO => out.push(-sweep.normalize()),
            Shape::Union { of } | Shape::Intersection { of } | Shape::Hull { of } => {
                of.iter().for_each(|s| sweeps(s, out))
            }
            Shape::Difference { base, .. } => sweeps(base, out),
            _ => {}
        }
    }
    let mut all = insertion_directions();
    let mut found = Vec::new();
    for inst in kit
        .instances
        .iter()
        .filter(|i| kit.types[i.block_type].kind == BlockKind::Rigid)
    {
        sweeps(&inst.exact_shape, &mut found);
    }
    for d in found {
        if all.iter().all(|a| a.dot(d) < 1.0 - 1e-6) {
            all.push(d);
        }
    }
    all
}

/// Run every check, reporting `"checking types"` per type, then the assembly's
/// `"checking assembly"` ([`super::assembly_order_with_progress`]).
pub fn check_kit(kit: &Kit, config: &CheckConfig, progress: Progress) -> KitReport {
    const TYPES: &str = "checking types";
    let mut failures = Vec::new();
    let mut warnings = Vec::new();
    let mut types = Vec::with_capacity(kit.types.len());
    for (t, ty) in kit.types.iter().enumerate() {
        progress(TYPES, t, kit.types.len());
        // Manifold computes in single precision: the geometric tests use that
        // precision (1e-5 of the model's size, r / 2000), not ε, which would call every
        // sliver of a boolean's output degenerate or intersecting.
        let precision = super::manifold_precision(kit.radius);
        let solid = solid_check(&ty.solid, precision);
        // The rule measures the walls and counts the bodies too.
        let printability = super::assess(&ty.solid, &config.rule, config.thickness_samples).ok();
        let walls = printability.as_ref().map(|p| p.walls.clone());
        let build = fits_build_volume(&ty.solid, config.build_volume).ok();
        let bodies = printability.as_ref().map_or(0, |p| p.bodies);
        let mut report = TypeReport {
            name: ty.name.clone(),
            solid,
            walls,
            build,
            bodies,
            narrowest: printability.as_ref().map_or(0.0, |p| p.narrowest),
            violations: printability
                .as_ref()
                .map(|p| p.violations.clone())
                .unwrap_or_default(),
            incongruent: Vec::new(),
            worst_congruence: 0.0,
            congruence_tolerance: 0.0,
            failures: Vec::new(),
            warnings: Vec::new(),
        };
        for &i in &ty.instances {
            let c = &kit.instances[i].congruence;
            report.worst_congruence = report.worst_congruence.max(c.distance);
            report.congruence_tolerance = report.congruence_tolerance.max(c.tolerance);
            if !c.holds() {
                report.incongruent.push(i);
            }
        }
        // Zero-area slivers along boolean seams do not stop a slicer: a warning. An
        // open, non-manifold, inside-out or self-intersecting piece does: a failure.
        let s = &report.solid;
        for d in &s.defects {
            let line = format!("{d}");
            if d.kind == crate::mesh::validate::DefectKind::DegenerateTriangle {
                report.warnings.push(line);
            } else {
                report
                    .failures
                    .push(format!("not a printable solid: {line}"));
            }
        }
        if s.volume <= 0.0 {
            report
                .failures
                .push(format!("not a printable solid: volume {:.3} mm³", s.volume));
        }
        if s.self_intersecting_pairs > 0 {
            let at = s.first_self_intersection.unwrap_or_default();
            report.failures.push(format!(
                "not a printable solid: {} self-intersecting triangle pairs, first at ({:.3}, {:.3}, {:.3})",
                s.self_intersecting_pairs, at.x, at.y, at.z
            ));
        }
        if s.touching_pairs > 0 {
            report.warnings.push(format!(
                "{} pairs of triangles touch without crossing (parts of the piece that meet within rounding)",
                s.touching_pairs
            ));
        }
        if !report.incongruent.is_empty() {
            report.failures.push(format!(
                "{} of {} instances are not this type (worst {:.3} mm, allowed {:.3} mm), first instance {}",
                report.incongruent.len(),
                ty.instances.len(),
                report.worst_congruence,
                report.congruence_tolerance,
                report.incongruent[0]
            ));
        }
        match &report.build {
            Some(fit) if !fit.fits => report.failures.push(format!(
                "fits the build volume in no orientation ({:.1} × {:.1} × {:.1} mm)",
                fit.extents.x, fit.extents.y, fit.extents.z
            )),
            None => report
                .failures
                .push("its build-volume fit could not be checked".to_owned()),
            _ => {}
        }
        // A part a person cannot print or pick up fails (issue 14): one body, wide
        // and heavy enough, walls thick enough but on a tiny part of the surface.
        for v in &report.violations {
            report.failures.push(format!("not printable: {v}"));
        }
        if printability.is_none() {
            report
                .failures
                .push("its printability could not be checked".to_owned());
        }
        let min_wall = config.rule.min_wall;
        if let Some(w) = report
            .walls
            .as_ref()
            .filter(|w| w.thin_area > 0.0 && w.thin_fraction <= config.rule.thin_allowance)
        {
            report.warnings.push(format!(
                "walls thinner than {min_wall:.2} mm over {:.1} % of its surface (thinnest {:.2} mm)",
                w.thin_fraction * 100.0,
                w.min_found.unwrap_or(0.0)
            ));
        }
        failures.extend(report.failures.iter().map(|f| format!("{}: {f}", ty.name)));
        warnings.extend(report.warnings.iter().map(|w| format!("{}: {w}", ty.name)));
        types.push(report);
    }
    progress(TYPES, kit.types.len(), kit.types.len());

    let v = &kit.volumes;
    let covered = v.covered.max(1e-12);
    let partition = PartitionReport {
        identity_error: (v.pieces_exact - v.covered) / covered,
        overlap_fraction: v.overlaps / covered,
        clearance_loss: v.pieces_exact - v.pieces,
        clearance_bound: kit.config.clearance * v.exact_area,
        coverage: v.covered / v.model.max(1e-12),
        holds: false,
    };
    let holds = partition.identity_error.abs() <= config.volume_tolerance
        && partition.overlap_fraction <= config.volume_tolerance
        && partition.clearance_loss >= -config.volume_tolerance * covered
        && partition.clearance_loss
            <= partition.clearance_bound + config.volume_tolerance * covered;
    let partition = PartitionReport { holds, ..partition };
    if !partition.holds {
        failures.push(format!(
            "partition: pieces add up to {:+.3} % of the covered volume, overlaps {:.3} %, clearance loss {:.1} mm³ (bound {:.1} mm³)",
            partition.identity_error * 100.0,
            partition.overlap_fraction * 100.0,
            partition.clearance_loss,
            partition.clearance_bound
        ));
    }

    let (assembly_parts, assembly) = kit_assembly(kit, progress);
    match &assembly {
        Some(order) if !order.stuck.is_empty() => {
            let first = assembly_parts[order.stuck[0]];
            let mut stuck_instances: Vec<usize> = order
                .stuck
                .iter()
                .map(|&p| assembly_parts[p].instance)
                .collect();
            stuck_instances.dedup();
            failures.push(format!(
                "assembly: {} pieces cannot be put in by a straight motion, first instance {} ({})",
                stuck_instances.len(),
                first.instance,
                kit.types[kit.instances[first.instance].block_type].name
            ))
        }
        None => failures.push("assembly: the order could not be computed".to_owned()),
        _ => {}
    }
    KitReport {
        types,
        partition,
        assembly,
        assembly_parts,
        failures,
        warnings,
    }
}

/// The chosen cut pair whose planes bound the most slippable parts that break the
/// printability rule (ties: the lower pair), with those parts' type names; `None`
/// when no such part lies on a cut plane. A part's surface lies within the
/// clearance of the plane it was cut along.
pub fn pair_to_drop(kit: &Kit, report: &KitReport) -> Option<(u32, Vec<String>)> {
    let touch = kit.config.clearance + 1e-2;
    let mut counts: std::collections::BTreeMap<u32, (usize, Vec<String>)> = Default::default();
    for (t, ty) in kit.types.iter().enumerate() {
        let broken = report
            .types
            .get(t)
            .is_some_and(|r| !r.violations.is_empty());
        if ty.kind == BlockKind::Rigid || !broken {
            continue;
        }
        for &i in &ty.instances {
            let placed = kit.placed(i);
            for plane in &kit.planes {
                let on = placed
                    .positions
                    .iter()
                    .any(|p| (plane.normal.dot(*p) - plane.offset).abs() <= touch);
                let Some(pair) = plane.pair else { continue };
                if on {
                    let entry = counts.entry(pair).or_default();
                    entry.0 += 1;
                    if !entry.1.contains(&ty.name) {
                        entry.1.push(ty.name.clone());
                    }
                }
            }
        }
    }
    counts
        .into_iter()
        .max_by(|a, b| a.1.0.cmp(&b.1.0).then(b.0.cmp(&a.0)))
        .map(|(pair, (_, names))| (pair, names))
}

/// Where to split the slippable parts that fit the printer in no orientation (a
/// corpus tower 301 mm tall, a fence 225 mm long): of the global cut planes that
/// pass by every rigid piece of the kit (none lies on both sides) and are not
/// split along yet, the one nearest the middle of such a part, along the direction
/// in which the part is longest among those that have a plane at least `least` mm
/// from both of its ends; with the names of the parts too big. `None` when every
/// part fits or no plane will do. A split plane need not be one of a symmetric
/// pair: it gives no variant, only parts the printer can take. (Planes that a
/// grammar piece straddles will do where that piece stayed in the slabs: growth
/// kills planes, and the bay-bridge tower's grown grammar had none alive.)
pub fn plane_to_split(
    kit: &Kit,
    report: &KitReport,
    cuts: &crate::cuts::GlobalCuts,
    least: f64,
) -> Option<(u32, Vec<String>)> {
    let tolerance = cuts.length_tolerance.max(1e-9);
    let rigid: Vec<crate::mesh::Mesh> = kit
        .instances
        .iter()
        .enumerate()
        .filter(|(_, i)| kit.types[i.block_type].kind == BlockKind::Rigid)
        .map(|(k, _)| kit.placed(k))
        .collect();
    // Per direction, the rigid pieces' spans along it: computed once, when first
    // needed, for every too-big part.
    let mut rigid_spans: Vec<Option<Vec<(f64, f64)>>> = vec![None; cuts.directions.len()];
    let mut names = Vec::new();
    // (the part's extent along the plane's direction, the plane's distance from the
    // part's middle, the plane).
    let mut best: Option<(f64, f64, u32)> = None;
    for (t, ty) in kit.types.iter().enumerate() {
        let too_big = report
            .types
            .get(t)
            .and_then(|r| r.build.as_ref())
            .is_some_and(|fit| !fit.fits);
        if ty.kind == BlockKind::Rigid || !too_big {
            continue;
        }
        names.push(ty.name.clone());
        for &i in &ty.instances {
            let placed = kit.placed(i);
            for (k, &d) in cuts.directions.iter().enumerate() {
                let (lo, hi) = placed.span_along(d);
                let middle = 0.5 * (lo + hi);
                let nearest = cuts
                    .planes
                    .iter()
                    .enumerate()
                    .filter(|&(_, p)| {
                        p.direction == k as u32
                            && p.offset > lo + least
                            && p.offset < hi - least
                            && !kit
                                .planes
                                .iter()
                                .any(|q| q.normal == d && (q.offset - p.offset).abs() <= tolerance)
                    })
                    .filter(|&(_, p)| {
                        rigid_spans[k]
                            .get_or_insert_with(|| rigid.iter().map(|m| m.span_along(d)).collect())
                            .iter()
                            .all(|&(a, b)| p.offset <= a || p.offset >= b)
                    })
                    .map(|(j, p)| ((p.offset - middle).abs(), j as u32))
                    .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                if let Some((distance, plane)) = nearest {
                    let candidate = (hi - lo, distance, plane);
                    let better = best.is_none_or(|(extent, dist, p)| {
                        candidate
                            .0
                            .total_cmp(&extent)
                            .then(dist.total_cmp(&candidate.1))
                            .then(p.cmp(&candidate.2))
                            .is_gt()
                    });
                    if better {
                        best = Some(candidate);
                    }
                }
            }
        }
    }
    best.map(|(_, _, plane)| (plane, names))
}

/// The grammar types of the rigid pieces the assembly check found stuck.
pub fn stuck_rigid_types(kit: &Kit, report: &KitReport) -> Vec<u32> {
    let Some(order) = &report.assembly else {
        return Vec::new();
    };
    let mut types: Vec<u32> = order
        .stuck
        .iter()
        .filter_map(|&k| report.assembly_parts.get(k))
        .map(|part| &kit.types[kit.instances[part.instance].block_type])
        .filter(|t| t.kind == BlockKind::Rigid)
        .filter_map(|t| t.grammar_type)
        .collect();
    types.sort_unstable();
    types.dedup();
    types
}
