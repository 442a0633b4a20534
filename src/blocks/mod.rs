//! Stage 7, blocks: the simplified grammar made physical (paper Sec. 5; DESIGN.md
//! "Blocks"). Every piece of the simplified graph becomes a solid: the union of its
//! tiles' regions ([`regions`]) intersected with the model, cut in-process by
//! Manifold. Slippable pieces (bars, plates) are split by the chosen global cuts.
//! Mating surfaces are moved back by the printer's clearance. Pieces that are the same
//! up to a rigid motion form one printed type, with a pose per instance.
//!
//! `--pieces cuts` (the paper's church and asylum mode) instead splits the whole
//! model along the global cuts only.

pub mod congruence;
pub mod export;
mod fill;
pub mod folder;
pub mod period_planes;
pub mod regions;
pub mod shape;
pub mod variants;

use std::time::Instant;

use glam::DVec3;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::csg::{CsgError, Solid};
use crate::cuts::GlobalCuts;
use crate::features::Features;
use crate::grammar::Simplified;
use crate::grammar::partition::GraphShapes;
use crate::mesh::topology::{bodies, edge_uses};
use crate::mesh::{BoundingBox, Mesh};
use crate::symmetry::RigidMotion;
use crate::tiles::{TileGraph, TileKind};
use congruence::{Signature, find_motion};
use regions::{Element, ElementError, Elements};
use shape::{Resolution, Shape};

/// Progress of a long stage (what, how far, out of how many): the crate's own.
pub use crate::progress::Progress;

/// How the model is divided into pieces.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum PieceMode {
    /// One piece per piece of the simplified grammar (Sec. 5).
    Tiles,
    /// Split the model along its global cuts only (the paper's Fig. 16 and 18).
    Cuts,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockConfig {
    pub mode: PieceMode,
    /// Plate thickness t: how deep planar patches reach into the solid, mm. `None`:
    /// the neighbourhood radius r, so that corners, lines and faces reach equally deep.
    pub thickness: Option<f64>,
    /// Gap per side at mating surfaces, mm (the printer profile's).
    pub clearance: f64,
    pub resolution: Resolution,
    /// Rigid grammar types any of whose pieces breaks this rule are not cut out
    /// but stay in the slippable pieces around them; `None` cuts every rigid piece.
    #[serde(default)]
    pub print_rule: Option<crate::check::PrintRule>,
    /// Rigid grammar types kept in the slippable pieces whatever they come out as:
    /// the kit stage puts here the types whose pieces the assembly check found stuck.
    #[serde(default)]
    pub absorb: Vec<u32>,
    /// Rigid grammar types kept in the slippable pieces as nubs: printable, but so
    /// small that the kit without them passed with fewer parts (the kit stage's
    /// `pipeline::cut_and_check` fills it; [`NUB_VOLUME_FACTOR`]).
    #[serde(default)]
    pub nubs: Vec<u32>,
    /// Chosen cut pairs (indices into the cuts' pairs) not to cut along: the kit
    /// stage drops a pair whose planes leave slippable parts that cannot be printed.
    #[serde(default)]
    pub skip_pairs: Vec<u32>,
    /// Global cut planes (indices into the cuts' planes), not of a chosen pair, to
    /// split the slippable pieces along as well: the kit stage adds one where a part
    /// fits the printer in no orientation. They give no variant.
    #[serde(default)]
    pub print_splits: Vec<u32>,
    /// Cut along at most this many of the grammar's counted pairs (`kit --cuts N`):
    /// the search may leave more alive than its target when nothing kills them (the
    /// house keeps its x and its z period whatever the target). `None`: all of
    /// them.
    #[serde(default)]
    pub max_pairs: Option<usize>,
    /// Cut also one period beyond each chosen pair's planes, as far as the model
    /// repeats ([`period_planes`]): the periods become slabs of one type.
    #[serde(default = "on_by_default")]
    pub period_slabs: bool,
    /// Once the kit passes, leave out each cut pair whose planes only add printed
    /// parts: `pipeline::cut_and_check` cuts the kit again without it and keeps that
    /// kit when it passes too, with fewer printed parts and no more types, as long
    /// as one pair stays (the picket fence's rails cut each picket in three).
    /// `false` (`kit --every-pair`): cut along every pair the grammar counts.
    #[serde(default = "on_by_default")]
    pub pairs_by_parts: bool,
    /// Once the kit passes, keep its nub types ([`NUB_VOLUME_FACTOR`]) in the slabs
    /// when the kit without them passes too with fewer printed parts and no more
    /// types (`pipeline::cut_and_check`). `false` (`kit --keep-nubs`): cut them out.
    #[serde(default = "on_by_default")]
    pub nubs_by_parts: bool,
}

fn on_by_default() -> bool {
    true
}

impl Default for BlockConfig {
    fn default() -> Self {
        BlockConfig {
            mode: PieceMode::Tiles,
            thickness: None,
            clearance: 0.15,
            resolution: Resolution::default(),
            // The generic Marlin profile's 0.4 mm nozzle.
            print_rule: Some(crate::check::PrintRule::for_nozzle(0.4)),
            absorb: Vec::new(),
            nubs: Vec::new(),
            skip_pairs: Vec::new(),
            print_splits: Vec::new(),
            max_pairs: None,
            period_slabs: true,
            pairs_by_parts: true,
            nubs_by_parts: true,
        }
    }
}

#[derive(Debug, Error)]
pub enum BlockError {
    #[error(transparent)]
    Elements(#[from] ElementError),
    #[error("the model cannot be handed to Manifold: {0}")]
    Csg(#[from] CsgError),
    #[error(
        "the grammar has no geometry (abstract graph): blocks need a graph from `tilekit analyze`"
    )]
    Abstract,
    #[error("plate thickness {0} mm: must be positive and finite")]
    Thickness(f64),
    #[error("clearance {0} mm: must be at least 0 and below the balls' radius r/2 = {1} mm")]
    Clearance(f64, f64),
}

/// What a printed type is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum BlockKind {
    /// Built from rigid tiles: its shape is fixed by the grammar.
    Rigid,
    /// A slippable piece along a feature line (1-slippable tiles only).
    Bar,
    /// A slippable piece containing planar (2-slippable) tiles.
    Plate,
    /// A cell of the model between global cuts (`--pieces cuts`).
    Cell,
}

impl BlockKind {
    pub fn prefix(self) -> &'static str {
        match self {
            BlockKind::Rigid => "R",
            BlockKind::Bar => "B",
            BlockKind::Plate => "P",
            BlockKind::Cell => "C",
        }
    }
}

/// One printed type.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BlockType {
    /// `R1`, `B2`, `P3`, `C1`: kind prefix and a number per kind.
    pub name: String,
    pub kind: BlockKind,
    /// The simplified grammar's type this comes from (rigid types).
    pub grammar_type: Option<u32>,
    /// The printed solid in the type's own frame (its representative's box centred
    /// on the origin): the representative's clearance cut.
    #[serde(skip)]
    pub solid: Mesh,
    /// The representative's exact cut (no clearance) in the same frame.
    #[serde(skip)]
    pub exact: Mesh,
    pub volume: f64,
    pub area: f64,
    /// Size of the solid's axis-aligned box in its frame, mm.
    pub size: DVec3,
    /// Indices into [`Kit::instances`], the representative first.
    pub instances: Vec<usize>,
}

/// How an instance was found to be its type's solid at its pose.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Congruence {
    /// Hausdorff distance between the instance's own cut and its type's solid at its
    /// pose, mm.
    pub distance: f64,
    /// The bound it was held to: ε, or the replacement tolerance for instances that
    /// tile replacement made of this type.
    pub tolerance: f64,
    pub replaced: bool,
}

impl Congruence {
    pub fn holds(&self) -> bool {
        self.distance <= self.tolerance
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Instance {
    /// Index into [`Kit::types`].
    pub block_type: usize,
    /// Tile-graph nodes it was cut from (empty for `--pieces cuts`).
    pub members: Vec<u32>,
    /// Index into the grammar's pieces (none for `--pieces cuts`).
    pub grammar_piece: Option<usize>,
    /// Type frame → world.
    pub pose: RigidMotion,
    /// The CSG expression of this instance (world coordinates, with clearance).
    #[serde(skip)]
    pub shape: Shape,
    /// The same without clearance (the exact cut; `kit.scad` with `exact = true`).
    #[serde(skip)]
    pub exact_shape: Shape,
    /// Its own cut, with clearance, in world coordinates.
    #[serde(skip)]
    pub solid: Mesh,
    /// Volume of its cut without clearance, mm³ (the partition identity).
    pub exact_volume: f64,
    #[serde(skip)]
    pub exact: Mesh,
    pub volume: f64,
    /// Exact cut against its type's exact solid at its pose.
    pub congruence: Congruence,
    /// Hausdorff distance between the printed solid at its pose and this instance's
    /// own clearance cut, mm: up to the clearance where a neighbour of another
    /// instance needed a gap that this one does not.
    /// Infinite where no distance could be measured (a piece with no surface left),
    /// which JSON writes as `null`.
    #[serde(deserialize_with = "null_as_infinity")]
    pub fit_distance: f64,
    /// Connected bodies of its own clearance cut (1 unless it falls apart).
    pub bodies: usize,
}

/// JSON has no infinity: serde_json writes it as `null`; read that back as infinite.
fn null_as_infinity<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(f64::INFINITY))
}

/// Volumes for the partition identity.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KitVolumes {
    pub model: f64,
    /// The part of the model the pieces are cut from: the whole model in both modes
    /// (the rigid regions and the slippable rest, or the cut cells). Kept apart from
    /// `model` so that kit.json written by earlier versions still reads.
    pub covered: f64,
    /// Σ piece volumes without clearance.
    pub pieces_exact: f64,
    /// Σ piece volumes with clearance.
    pub pieces: f64,
    /// Σ pairwise intersection volumes of the pieces without clearance.
    pub overlaps: f64,
    /// Σ piece surface areas without clearance (bounds the clearance loss).
    pub exact_area: f64,
}

/// A chosen pair of global cuts (Sec. 4.5): the model between its two planes is one
/// period that can be removed or repeated.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KitCutPair {
    /// Index into the cuts' pairs.
    pub pair: u32,
    /// Unit normal of both planes.
    pub normal: DVec3,
    /// Plane offsets along the normal, ascending.
    pub offsets: [f64; 2],
    /// The translation taking the first plane's neighbourhood onto the second's.
    pub translation: DVec3,
}

/// The global cut planes pieces were split along.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SplitPlane {
    pub normal: DVec3,
    pub offset: f64,
    /// Index into the cuts' pairs it belongs to; `None` for a plane split along only
    /// so that the parts fit the printer ([`BlockConfig::print_splits`]).
    pub pair: Option<u32>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Kit {
    pub config: BlockConfig,
    pub radius: f64,
    pub thickness: f64,
    pub epsilon: f64,
    /// The replacement tolerance instances of replaced shapes are held to, mm.
    pub replacement_tolerance: f64,
    pub types: Vec<BlockType>,
    pub instances: Vec<Instance>,
    pub planes: Vec<SplitPlane>,
    pub pairs: Vec<KitCutPair>,
    pub volumes: KitVolumes,
    /// Slippable variants the chosen cut pairs allow: 2^n for n pairs (Sec. 6).
    pub slippable_variants: u64,
    /// Rigid grammar types left in the slippable pieces because their pieces break
    /// the printability rule ([`BlockConfig::print_rule`]).
    #[serde(default)]
    pub absorbed: Vec<AbsorbedType>,
    pub seconds: f64,
}

/// A rigid grammar type whose pieces are not cut out: they break the printability
/// rule, so their material stays in the slippable piece around them (the paper's
/// "do not separate", Figs. 16–18).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AbsorbedType {
    /// Index into the grammar's types, and its label there.
    pub grammar_type: u32,
    pub name: String,
    /// Pieces of the type.
    pub pieces: usize,
    /// What the first offending piece breaks.
    pub violations: Vec<crate::check::PrintViolation>,
    /// Kept in because its pieces could not be put in by a straight motion
    /// ([`BlockConfig::absorb`]).
    #[serde(default)]
    pub stuck: bool,
    /// Kept in as a nub ([`BlockConfig::nubs`]).
    #[serde(default)]
    pub nub: bool,
}

/// A rigid type whose printed pieces are each below this many times the
/// printability rule's least volume is a nub (90 mm³ by default: a 4 × 7 × 4 mm
/// ball of a brick fence's mortar crossing, a Tudor house's 36 mm³ corner), which
/// the kit keeps in its slabs when that leaves fewer parts
/// (`pipeline::cut_and_check`). The tower's merlons, 116 mm³, are not.
pub const NUB_VOLUME_FACTOR: f64 = 3.0;

impl Kit {
    pub fn count_types(&self, kind: BlockKind) -> usize {
        self.types.iter().filter(|t| t.kind == kind).count()
    }

    pub fn count_instances(&self, kind: BlockKind) -> usize {
        self.types
            .iter()
            .filter(|t| t.kind == kind)
            .map(|t| t.instances.len())
            .sum()
    }

    /// The instance's type solid at its pose (what is printed, where it goes).
    pub fn placed(&self, instance: usize) -> Mesh {
        let i = &self.instances[instance];
        self.types[i.block_type]
            .solid
            .transformed(i.pose.rotation, i.pose.translation)
    }
}

/// Everything the blocks stage reads.
pub struct KitInput<'a> {
    pub mesh: &'a Mesh,
    pub features: &'a Features,
    pub graph: &'a TileGraph,
    pub cuts: &'a GlobalCuts,
    pub simplified: &'a Simplified,
}

/// A piece before typing: its shapes and solids.
#[derive(Clone)]
struct Cut {
    kind: BlockKind,
    members: Vec<u32>,
    grammar_piece: Option<usize>,
    grammar_type: Option<u32>,
    shape: Shape,
    /// The expression without clearance.
    exact_shape: Shape,
    /// Connected bodies of the solid with clearance (1 unless it falls apart).
    bodies: usize,
    exact: Mesh,
    solid: Mesh,
}

pub fn build_kit(
    input: &KitInput,
    config: &BlockConfig,
    progress: Progress,
) -> Result<Kit, BlockError> {
    build_kit_reusing(input, config, progress, &mut RigidCache::default())
}

/// The rigid pieces of one cut of a kit, for the next cut of the same input
/// ([`build_kit_reusing`]): they depend on the input and on the thickness, the
/// clearance, the resolution and the grammar's pieces, not on the cut planes or the
/// absorbed types.
#[derive(Default)]
pub struct RigidCache {
    key: Option<(u64, u64, u32, u64)>,
    cuts: Vec<Cut>,
    /// Per cut, its fill's hull, exact and grown by the clearance ([`fill`]).
    fills: Vec<Option<(Shape, Shape)>>,
    /// Per cut, its printability violations where they were measured (the rule is
    /// the kit stage's, the same in every round).
    assessed: Vec<Option<Vec<crate::check::PrintViolation>>>,
    /// The types settled before cutting, with what they break.
    screened: Vec<(u32, Vec<crate::check::PrintViolation>)>,
}

/// [`build_kit`], taking the rigid pieces from `cache` when it holds them for the
/// same settings (the caller keeps the input the same), and leaving them there.
pub fn build_kit_reusing(
    input: &KitInput,
    config: &BlockConfig,
    progress: Progress,
    cache: &mut RigidCache,
) -> Result<Kit, BlockError> {
    let started = Instant::now();
    let model_info = input.graph.model.as_ref().ok_or(BlockError::Abstract)?;
    let radius = model_info.radius;
    let reach = primitive_radius(radius);
    let thickness = config.thickness.unwrap_or(radius);
    if !(thickness.is_finite() && thickness > 0.0) {
        return Err(BlockError::Thickness(thickness));
    }
    if !(config.clearance >= 0.0 && config.clearance < reach) {
        return Err(BlockError::Clearance(config.clearance, reach));
    }
    let model = Solid::from_mesh(input.mesh)?;
    let bbox = input.mesh.bounding_box().ok_or(BlockError::Abstract)?;
    let margin = DVec3::splat(bbox.diagonal() + 1.0);
    let world = (bbox.min - margin, bbox.max + margin);
    let res = config.resolution;
    let planes = split_planes(input, config);

    let trace = std::env::var_os("TILEKIT_TRACE").is_some();
    let mut lap = Instant::now();
    let mut mark = |what: &str| {
        if trace {
            eprintln!("\n  blocks: {what} {:.2} s", lap.elapsed().as_secs_f64());
        }
        lap = Instant::now();
    };
    let (cuts, absorbed) = match config.mode {
        PieceMode::Tiles => tile_pieces(
            input, config, thickness, &model, &world, &planes, progress, cache,
        )?,
        PieceMode::Cuts => (
            cut_cells(
                config,
                &model,
                &planes,
                crate::check::manifold_precision(radius),
            ),
            Vec::new(),
        ),
    };

    mark("pieces");
    // Rigid regions and the slippable rest (or the cut cells) cover the whole model.
    let covered = model.volume();
    // A piece the clearance (or the cut planes) left empty is no piece at all.
    let cuts: Vec<Cut> = cuts
        .into_iter()
        .filter(|c| !c.solid.triangles.is_empty() && c.solid.signed_volume() > 0.0)
        .collect();
    progress("types", 0, cuts.len());
    // Congruent pieces agree within ε plus what tessellating their curved
    // primitives can move a surface: the depth of the facets under the true sphere or
    // cylinder. (A piece's dents come from its neighbours' balls, whose facets are
    // turned by the neighbours' poses: where those differ by a self-symmetry of the
    // corner, the same dent is faceted another way, the fence's end posts.)
    let sagitta = reach * res.facet_depth();
    let tolerances = Tolerances {
        epsilon: model_info.epsilon.max(1e-3) + sagitta,
        replacement: crate::grammar::replace::ApproxTolerances::for_diagonal(model_info.diagonal)
            .offset,
    };
    let (types, instances) = group_types(input, &cuts, &tolerances, progress);

    let pieces_exact = instances.iter().map(|i| i.exact_volume).sum();
    let pieces = instances.iter().map(|i| i.volume).sum();
    let exact_area = cuts.iter().map(|c| c.exact.surface_area()).sum();
    mark("types");
    let overlaps = overlap_volume(&cuts);
    mark("overlaps");
    let counted = kept_pairs(input, config).len() as u32;
    Ok(Kit {
        config: config.clone(),
        radius,
        thickness,
        epsilon: tolerances.epsilon,
        replacement_tolerance: tolerances.replacement,
        types,
        instances,
        planes,
        pairs: kept_pairs(input, config)
            .into_iter()
            .map(|pair| {
                let p = &input.cuts.pairs[pair as usize];
                let normal = input.cuts.directions[p.direction as usize];
                let (a, b) = (
                    p.offsets[0].min(p.offsets[1]),
                    p.offsets[0].max(p.offsets[1]),
                );
                let mut translation = p.translation;
                if translation.dot(normal) < 0.0 {
                    translation = -translation;
                }
                KitCutPair {
                    pair,
                    normal,
                    offsets: [a, b],
                    translation,
                }
            })
            .collect(),
        volumes: KitVolumes {
            model: covered,
            covered,
            pieces_exact,
            pieces,
            overlaps,
            exact_area,
        },
        slippable_variants: 1u64 << counted.min(63),
        absorbed,
        seconds: started.elapsed().as_secs_f64(),
    })
}

/// The radius of the balls and cylinders: half the neighbourhood radius r.
///
/// DESIGN.md says balls of radius r. But two corners 1–2 r apart then have balls
/// that overlap, and splitting the overlap needs to know the other corner, which lies
/// outside either corner's r-neighbourhood: instances that r-symmetry makes
/// congruent got different pieces (on the fence, by up to 1.5 mm). With r/2 every
/// rule involves only elements within r of the tile, which r-symmetry makes equal.
pub fn primitive_radius(r: f64) -> f64 {
    r * 0.5
}

struct Tolerances {
    epsilon: f64,
    replacement: f64,
}

/// The planes of the chosen (counted) cut pairs, then the print splits, without
/// repeats.
fn split_planes(input: &KitInput, config: &BlockConfig) -> Vec<SplitPlane> {
    let cuts = input.cuts;
    let tol = cuts.length_tolerance.max(1e-9);
    let mut out: Vec<SplitPlane> = Vec::new();
    let mut add = |normal: DVec3, offset: f64, pair: Option<u32>| {
        if !out
            .iter()
            .any(|q| q.normal == normal && (q.offset - offset).abs() <= tol)
        {
            out.push(SplitPlane {
                normal,
                offset,
                pair,
            });
        }
    };
    for pair in kept_pairs(input, config) {
        let p = &cuts.pairs[pair as usize];
        for offset in p.offsets {
            add(cuts.directions[p.direction as usize], offset, Some(pair));
        }
        if config.period_slabs {
            for offset in period_planes::period_offsets(input.graph, cuts, input.simplified, p, tol)
            {
                add(cuts.directions[p.direction as usize], offset, Some(pair));
            }
        }
    }
    for &plane in &config.print_splits {
        if let Some(p) = cuts.planes.get(plane as usize) {
            add(cuts.directions[p.direction as usize], p.offset, None);
        }
    }
    out
}

/// The grammar's counted cut pairs less those the config skips, and of those the
/// first [`BlockConfig::max_pairs`] in the grammar's order (by direction, then
/// period). A skipped pair lets the next one in (a pair whose planes leave a slab
/// too thin to print is skipped, and the kit cut again).
fn kept_pairs(input: &KitInput, config: &BlockConfig) -> Vec<u32> {
    let mut kept: Vec<u32> = input
        .simplified
        .counted_pairs
        .iter()
        .copied()
        .filter(|p| !config.skip_pairs.contains(p))
        .collect();
    drop_sums_of_periods(input.cuts, &mut kept);
    if let Some(max) = config.max_pairs {
        kept.truncate(max);
    }
    kept
}

/// Drops each pair whose slab is the slabs of other kept pairs of its direction
/// laid end to end: the fence's rails give pairs 7.5–25.75 and 25.75–53 mm, and
/// 7.5–53 besides, whose shorter variant (both rails gone) falls apart into its
/// posts. Removing its period is removing the other two; DESIGN.md's redundancy
/// (a multiple of a shorter period) does not catch a sum of different ones.
/// Longest period first, so that of two equal pairs one stays.
fn drop_sums_of_periods(cuts: &GlobalCuts, kept: &mut Vec<u32>) {
    let tol = cuts.length_tolerance.max(1e-9);
    let mut by_length: Vec<u32> = kept.clone();
    by_length.sort_by(|&a, &b| {
        let period = |p: u32| cuts.pairs[p as usize].period();
        period(b).total_cmp(&period(a)).then(a.cmp(&b))
    });
    for p in by_length {
        let pair = &cuts.pairs[p as usize];
        let others: Vec<[f64; 2]> = kept
            .iter()
            .filter(|&&q| q != p && cuts.pairs[q as usize].direction == pair.direction)
            .map(|&q| cuts.pairs[q as usize].offsets)
            .collect();
        // Offsets reachable from the pair's first plane by other slabs end to end.
        let mut reached = vec![pair.offsets[0]];
        let mut k = 0;
        while k < reached.len() {
            let at = reached[k];
            for o in &others {
                if (o[0] - at).abs() <= tol && !reached.iter().any(|r| (r - o[1]).abs() <= tol) {
                    reached.push(o[1]);
                }
            }
            k += 1;
        }
        if reached[1..]
            .iter()
            .any(|r| (r - pair.offsets[1]).abs() <= tol)
        {
            kept.retain(|&q| q != p);
        }
    }
}

/// Nodes whose boxes overlap, per node (a sweep along x).
fn neighbours(elements: &Elements, count: usize) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..count).collect();
    order.sort_by(|&a, &b| elements.bounds(a).0.x.total_cmp(&elements.bounds(b).0.x));
    let mut near = vec![Vec::new(); count];
    for (i, &a) in order.iter().enumerate() {
        let max_x = elements.bounds(a).1.x;
        for &b in &order[i + 1..] {
            if elements.bounds(b).0.x > max_x {
                break;
            }
            if elements.boxes_overlap(a, b) {
                near[a].push(b);
                near[b].push(a);
            }
        }
    }
    for list in &mut near {
        list.sort_unstable();
    }
    near
}

/// The side of `a` of a plane between boxes `a` and `b`: across the axis with the
/// widest gap between them, half-way. `None` when the boxes overlap on every axis.
fn separating_side(
    a: &crate::mesh::BoundingBox,
    b: &crate::mesh::BoundingBox,
) -> Option<(DVec3, f64)> {
    let mut best: Option<(f64, DVec3, f64)> = None;
    for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
        let (a_lo, a_hi) = (axis.dot(a.min), axis.dot(a.max));
        let (b_lo, b_hi) = (axis.dot(b.min), axis.dot(b.max));
        let (gap, normal, middle) = if b_lo - a_hi >= a_lo - b_hi {
            (b_lo - a_hi, -axis, (a_hi + b_lo) * 0.5)
        } else {
            (a_lo - b_hi, axis, (b_hi + a_lo) * 0.5)
        };
        if gap > 0.0 && best.is_none_or(|(g, _, _)| gap > g) {
            best = Some((gap, normal, normal.dot(axis) * middle));
        }
    }
    best.map(|(_, normal, offset)| (normal, offset))
}

/// Half-spaces keeping the box `lo`..`hi` grown by `grow`.
fn box_clip(lo: DVec3, hi: DVec3, grow: f64) -> Vec<Shape> {
    let mut out = Vec::with_capacity(6);
    for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
        out.push(Shape::HalfSpace {
            normal: axis,
            offset: axis.dot(lo) - grow,
        });
        out.push(Shape::HalfSpace {
            normal: -axis,
            offset: -axis.dot(hi) - grow,
        });
    }
    out
}

/// Split a mesh into its connected bodies (cavity shells stay with the body around
/// them).
pub fn split_bodies(mesh: &Mesh) -> Vec<Mesh> {
    if mesh.triangles.is_empty() {
        return Vec::new();
    }
    let edges = edge_uses(mesh);
    let (body_of, count) = bodies(mesh, &edges);
    if count <= 1 {
        return vec![mesh.clone()];
    }
    let mut parts: Vec<Mesh> = (0..count)
        .map(|b| {
            let triangles = mesh
                .triangles
                .iter()
                .zip(&body_of)
                .filter(|(_, o)| **o == b as u32)
                .map(|(t, _)| *t)
                .collect();
            Mesh::new(mesh.positions.clone(), triangles).compacted()
        })
        .collect();
    // Inside-out shells are cavities: give each to the smallest outer body whose box
    // holds it.
    let (mut outer, cavities): (Vec<Mesh>, Vec<Mesh>) =
        parts.drain(..).partition(|m| m.signed_volume() >= 0.0);
    for cavity in cavities {
        let cb = cavity.bounding_box().expect("non-empty");
        let host = outer
            .iter_mut()
            .filter(|m| {
                let b = m.bounding_box().expect("non-empty");
                b.min.cmple(cb.min).all() && cb.max.cmple(b.max).all()
            })
            .min_by(|a, b| a.signed_volume().total_cmp(&b.signed_volume()));
        match host {
            Some(m) => m.append(&cavity),
            None => outer.push(cavity),
        }
    }
    outer
}

#[allow(clippy::too_many_arguments)]
fn tile_pieces(
    input: &KitInput,
    config: &BlockConfig,
    thickness: f64,
    model: &Solid,
    world: &(DVec3, DVec3),
    planes: &[SplitPlane],
    progress: Progress,
    rigid_cache: &mut RigidCache,
) -> Result<(Vec<Cut>, Vec<AbsorbedType>), BlockError> {
    let graph = input.graph;
    let radius = primitive_radius(graph.model.as_ref().ok_or(BlockError::Abstract)?.radius);
    let clearance = config.clearance;
    let res = config.resolution;
    let mut elements = Elements::new(
        graph,
        input.features,
        input.mesh,
        radius,
        thickness,
        clearance,
    )?;
    let n = graph.nodes.len();
    let pieces = &input.simplified.pieces;
    let mut piece_of = vec![usize::MAX; n];
    for (p, piece) in pieces.iter().enumerate() {
        for &m in &piece.members {
            piece_of[m as usize] = p;
        }
    }
    // Corners and lines of one piece whose primitives overlap end up in one body:
    // one sweep. Overlap before the sweep: swept copies that meet only outside the
    // model join no material (the castle's crenel between a merlon and a tower:
    // grouped by their swept capsules, the tower's corner took the merlon's sweep,
    // along the tower's face, and stuck in it).
    let mut groups = Vec::new();
    for piece in pieces {
        let axes: Vec<(usize, (DVec3, DVec3))> = piece
            .members
            .iter()
            .map(|&m| m as usize)
            .filter_map(|m| {
                elements
                    .corner_center(m)
                    .map(|c| (c, c))
                    .or_else(|| elements.line_segment(m))
                    .map(|axis| (m, axis))
            })
            .collect();
        let mut sets = crate::mesh::topology::UnionFind::new(axes.len());
        for a in 0..axes.len() {
            for b in a + 1..axes.len() {
                let (p, q) = regions::closest_points(axes[a].1, axes[b].1);
                if p.distance(q) < 2.0 * radius {
                    sets.union(a as u32, b as u32);
                }
            }
        }
        let mut by_root: std::collections::BTreeMap<u32, Vec<usize>> = Default::default();
        for (k, &(m, _)) in axes.iter().enumerate() {
            by_root.entry(sets.find(k as u32)).or_default().push(m);
        }
        groups.extend(by_root.into_values());
    }
    elements.unify_sweeps(&groups);
    // The rules only split regions between pieces: inside one piece the members'
    // primitives are simply united. (Splitting them too gave the same union, but
    // with hairline gaps or fins along the bisectors after rounding.)
    let near: Vec<Vec<usize>> = neighbours(&elements, n)
        .into_iter()
        .enumerate()
        .map(|(node, list)| {
            list.into_iter()
                .filter(|&q| {
                    q == node || piece_of[q] == usize::MAX || piece_of[q] != piece_of[node]
                })
                .collect()
        })
        .collect();

    // Regions whose parts belong to different pieces: the parts are separate on the
    // surface, but the prism under them is one solid (it reaches deeper than the
    // balls and cylinders that separate them). Each part keeps its side of a plane
    // between its surface box and each other part's: across the widest gap between
    // the boxes, half-way.
    let mut parts_of_region: Vec<Vec<usize>> = vec![Vec::new(); input.features.regions.len()];
    for (node, e) in elements.elements.iter().enumerate() {
        if let Element::Part { region } = e {
            parts_of_region[*region as usize].push(node);
        }
    }
    let mut part_sides: Vec<Vec<(DVec3, f64)>> = vec![Vec::new(); n];
    for parts in parts_of_region.iter().filter(|p| p.len() > 1) {
        for &a in parts {
            for &b in parts {
                if a == b || piece_of[a] == piece_of[b] {
                    continue;
                }
                if let Some(side) = separating_side(&graph.nodes[a].bounds, &graph.nodes[b].bounds)
                {
                    part_sides[a].push(side);
                }
            }
        }
    }
    let source = RegionSource {
        elements: &elements,
        near: &near,
        part_sides: &part_sides,
        clearance,
        precision: crate::check::manifold_precision(
            input.graph.model.as_ref().map_or(0.0, |m| m.radius),
        ),
        res,
    };
    let is_rigid = |piece: &crate::grammar::Piece| {
        input.simplified.types[piece.piece_type as usize].kind == TileKind::Rigid
    };
    let trace = std::env::var_os("TILEKIT_TRACE").is_some();
    // First the rigid pieces, on this thread: which of their types stay rigid
    // depends on what they come out as.
    let t = Instant::now();
    let mut cache = RegionCache::new(n);
    let mut rigid: Vec<Cut> = Vec::new();
    // A piece's region depends on its neighbours, so any change of the grammar's
    // pieces (the kit stage's growth rounds) cuts every rigid piece again.
    let key = (
        thickness.to_bits(),
        clearance.to_bits(),
        config.resolution.segments,
        {
            use std::hash::{Hash, Hasher};
            let mut h = rustc_hash::FxHasher::default();
            input.simplified.collapsed_classes.hash(&mut h);
            for piece in pieces {
                piece.members.hash(&mut h);
            }
            h.finish()
        },
    );
    let cached = rigid_cache.key == Some(key);
    // Types the printability rule settles before their pieces are cut: those too
    // small for it whatever their cut, and those whose first piece breaks it (a type
    // is settled by its first offending piece). On the corpus' temple, 12 × 24 mm,
    // every rigid piece, 466 of them, took 150 s a round to cut and came out a
    // crumb; on its pyramid roof 293 pieces took 290 s, and all of 22 types failed.
    // Each screened type's first piece, kept for the cutting below: its parts, and
    // its cut without a fill with what the rule found (none where a hull may gain).
    type FirstCut = Option<(Cut, Vec<crate::check::PrintViolation>)>;
    let mut first_parts: rustc_hash::FxHashMap<usize, (RigidParts, FirstCut)> = Default::default();
    let screened: Vec<(u32, Vec<crate::check::PrintViolation>)> = match &config.print_rule {
        _ if cached => rigid_cache.screened.clone(),
        Some(rule) => {
            let mut out: Vec<(u32, Vec<crate::check::PrintViolation>)> =
                boxed_out_types(&elements, pieces, &is_rigid, input.mesh, rule)
                    .into_iter()
                    .map(|(t, v)| (t, vec![v]))
                    .collect();
            let firsts: Vec<usize> = {
                let mut seen: Vec<u32> = out.iter().map(|(t, _)| *t).collect();
                (0..pieces.len())
                    .filter(|&p| {
                        let piece = &pieces[p];
                        let new = is_rigid(piece) && !seen.contains(&piece.piece_type);
                        if new {
                            seen.push(piece.piece_type);
                        }
                        new
                    })
                    .collect()
            };
            for (k, &p) in firsts.iter().enumerate() {
                progress("screening rigid types", k, firsts.len());
                let piece = &pieces[p];
                // Whether a hull of the piece would gain (then a fill may make it
                // whole, and the type is decided after all its pieces are cut).
                let base = RigidBase::new(&source, &mut cache, model, piece);
                let wants_hull =
                    fill::Hulls::new(&elements, &[base.span(piece)], model, world, res)
                        .wants(Some(piece.piece_type));
                let verdict = if wants_hull {
                    None
                } else {
                    unclear_breaks(&base.mesh, rule)
                };
                if let Some(violations) = verdict {
                    out.push((piece.piece_type, violations));
                    continue;
                }
                let parts = rigid_cleared(&source, &mut cache, base, p, piece, &piece_of);
                if wants_hull {
                    first_parts.insert(p, (parts, None));
                    continue;
                }
                let cut = rigid_cut(parts.clone(), None, model, world, &source);
                let violations = if cut.solid.triangles.is_empty() {
                    vec![rule.nothing_left()]
                } else {
                    match crate::check::assess(&cut.solid, rule, PRINTABILITY_SAMPLES) {
                        Ok(found) => found.violations,
                        // Not measurable: cut them all and let the check decide.
                        Err(_) => {
                            first_parts.insert(p, (parts, None));
                            continue;
                        }
                    }
                };
                if violations.is_empty() {
                    first_parts.insert(p, (parts, Some((cut, violations))));
                } else {
                    out.push((piece.piece_type, violations));
                }
            }
            progress("screening rigid types", firsts.len(), firsts.len());
            out
        }
        None => Vec::new(),
    };
    let is_screened = |t: u32| screened.iter().any(|(b, _)| *b == t);
    let is_cut_rigid =
        |piece: &crate::grammar::Piece| is_rigid(piece) && !is_screened(piece.piece_type);
    // Counted over the rigid pieces alone, so the count's rate gives an ETA.
    let of = pieces.iter().filter(|piece| is_cut_rigid(piece)).count();
    let mut fills: Vec<Option<(Shape, Shape)>>;
    // Per rigid cut, its printability violations where the fill decision already
    // measured them (the rule's check below takes them instead of measuring again).
    let mut assessed: Vec<Option<Vec<crate::check::PrintViolation>>>;
    if cached && rigid_cache.cuts.len() == of {
        rigid = rigid_cache.cuts.clone();
        fills = rigid_cache.fills.clone();
        assessed = rigid_cache.assessed.clone();
    } else {
        let mut parts = Vec::new();
        let mut first_cuts: rustc_hash::FxHashMap<usize, (Cut, Vec<crate::check::PrintViolation>)> =
            Default::default();
        for (p, piece) in pieces.iter().enumerate() {
            // Slippable tiles are not cut one by one: see `slippable_cuts`.
            if is_cut_rigid(piece) {
                progress("cutting rigid pieces", parts.len(), of);
                parts.push(match first_parts.remove(&p) {
                    Some((known, first_cut)) => {
                        if let Some(first_cut) = first_cut {
                            first_cuts.insert(p, first_cut);
                        }
                        known
                    }
                    None => rigid_parts(&source, &mut cache, model, p, piece, &piece_of),
                });
            }
        }
        progress("cutting rigid pieces", of, of);
        progress("filling rigid pieces", 0, 1);
        let spans: Vec<fill::RigidSpan> = parts
            .iter()
            .map(|p| fill::RigidSpan {
                members: &p.members,
                grammar_type: Some(p.piece_type),
                exact: &p.exact,
                exact_shape: Shape::intersection(p.spec.base.clone()),
                grown_shape: p.grown_shape.clone(),
            })
            .collect();
        let hulls = fill::Hulls::new(&elements, &spans, model, world, res);
        // Types that do not gain from a hull are cut now; those whose pieces break
        // the printability rule stay in the slippable pieces whatever happens, so no
        // hull gives way to them.
        let mut done: Vec<Option<Cut>> = Vec::with_capacity(parts.len());
        let mut doomed: Vec<u32> = Vec::new();
        assessed = vec![None; parts.len()];
        for (k, p) in parts.iter().enumerate() {
            if hulls.wants(Some(p.piece_type)) {
                done.push(None);
                continue;
            }
            progress("filling rigid pieces", k, of);
            // A type's first piece was cut and found to keep the rule while screening.
            if let Some((cut, violations)) = first_cuts.remove(&p.piece) {
                assessed[k] = Some(violations);
                done.push(Some(cut));
                continue;
            }
            let cut = rigid_cut(p.clone(), None, model, world, &source);
            if let Some(rule) = &config.print_rule
                && !doomed.contains(&p.piece_type)
                && !cut.solid.triangles.is_empty()
                && let Ok(found) = crate::check::assess(&cut.solid, rule, PRINTABILITY_SAMPLES)
            {
                if !found.holds() {
                    doomed.push(p.piece_type);
                }
                assessed[k] = Some(found.violations);
            }
            done.push(Some(cut));
        }
        let found = hulls.fills(&spans, |k| doomed.contains(&parts[k].piece_type), clearance);
        drop(spans);
        if trace {
            eprintln!(
                "\n  filled rigid pieces: {} of {}",
                found.iter().filter(|f| f.is_some()).count(),
                found.len()
            );
        }
        fills = found
            .iter()
            .map(|f| f.as_ref().map(|f| (f.hull.clone(), f.grown.clone())))
            .collect();
        for (k, ((parts, fill), cut)) in parts.into_iter().zip(&found).zip(done).enumerate() {
            progress("filling rigid pieces", k, of);
            rigid.push(
                cut.unwrap_or_else(|| rigid_cut(parts, fill.as_ref(), model, world, &source)),
            );
        }
        *rigid_cache = RigidCache {
            key: Some(key),
            cuts: rigid.clone(),
            fills: fills.clone(),
            assessed: assessed.clone(),
            screened: screened.clone(),
        };
    }
    progress("filling rigid pieces", of, of);
    // The screen's premise, checked on every kit the tests cut: each rigid piece
    // lies within its box.
    #[cfg(debug_assertions)]
    if let Some(model_box) = input.mesh.bounding_box() {
        for cut in &rigid {
            let (lo, hi) = screen_box(&elements, &cut.members, &model_box);
            // Manifold rounds its vertices to f32.
            let slack = DVec3::splat(1e-3 + 1e-5 * model_box.diagonal());
            for &p in &cut.solid.positions {
                debug_assert!(
                    p.cmpge(lo - slack).all() && p.cmple(hi + slack).all(),
                    "a rigid piece reaches {p} outside its screen box {lo}..{hi}"
                );
            }
        }
    }
    if trace {
        eprintln!(
            "\n  rigid pieces {:.2} s (regions {:.2} s)",
            t.elapsed().as_secs_f64(),
            cache.seconds
        );
    }
    // Rigid types whose pieces a person could not print or pick up are not cut
    // out: they stay in the slippable piece around them (DESIGN.md "Blocks").
    let mut absorbed = match &config.print_rule {
        Some(rule) => unprintable_types(&rigid, &assessed, rule, &input.simplified.types, progress),
        None => Vec::new(),
    };
    for (t, violations) in screened {
        absorbed.push(AbsorbedType {
            grammar_type: t,
            name: input.simplified.types[t as usize].label.clone(),
            pieces: pieces.iter().filter(|piece| piece.piece_type == t).count(),
            violations,
            stuck: false,
            nub: false,
        });
    }
    for (list, stuck) in [(&config.absorb, true), (&config.nubs, false)] {
        for &t in list {
            if (t as usize) < input.simplified.types.len()
                && !absorbed.iter().any(|a| a.grammar_type == t)
            {
                let types = &input.simplified.types;
                let mut a = absorbed_type(&rigid, types, t, Vec::new(), stuck);
                a.nub = !stuck;
                absorbed.push(a);
            }
        }
    }
    let is_absorbed = |t: u32| absorbed.iter().any(|a| a.grammar_type == t);
    // The hulls of the filled pieces that stay rigid: the slippable pieces are cut
    // from what they leave too.
    let mut filled_pieces: Vec<usize> = Vec::new();
    let kept_fills: Vec<(Shape, Shape)> = rigid
        .iter()
        .zip(&mut fills)
        .filter(|(c, _)| c.grammar_type.is_none_or(|t| !is_absorbed(t)))
        .filter_map(|(c, f)| {
            filled_pieces.extend(c.grammar_piece.filter(|_| f.is_some()));
            f.take()
        })
        .collect();
    rigid.retain(|c| c.grammar_type.is_none_or(|t| !is_absorbed(t)));
    let stays_rigid =
        |piece: &crate::grammar::Piece| is_rigid(piece) && !is_absorbed(piece.piece_type);
    // A filled piece's members do not cut it: its hull does (in `kept_fills`).
    let rigid_members: Vec<usize> = pieces
        .iter()
        .enumerate()
        .filter(|(p, piece)| stays_rigid(piece) && !filled_pieces.contains(p))
        .flat_map(|(_, piece)| piece.members.iter().map(|&m| m as usize))
        .collect();
    let slippable_nodes: Vec<usize> = (0..n)
        .filter(|&m| piece_of[m] == usize::MAX || !stays_rigid(&pieces[piece_of[m]]))
        .collect();
    // One thread: Manifold numbers every mesh it makes from one global counter, and
    // its booleans' results depend on those numbers, so two threads cutting at once
    // gave a different kit on each run (the house's exact pieces missed the model's
    // volume by 0.01–10 mm³ from run to run; one after the other, never). On the
    // castle the two threads had saved nothing measurable.
    progress("cutting slippable pieces", 0, 1);
    let t = Instant::now();
    let model = Solid::from_mesh(input.mesh)?;
    let mut cache = RegionCache::new(n);
    let slippable = slippable_cuts(
        graph,
        &source,
        &mut cache,
        &model,
        (planes, world),
        (&rigid_members, &kept_fills),
        &slippable_nodes,
        || rigid_grown(&source, &rigid_members, &kept_fills, clearance, n),
    );
    if trace {
        eprintln!(
            "\n  slippable pieces {:.2} s (regions {:.2} s)",
            t.elapsed().as_secs_f64(),
            cache.seconds
        );
    }
    progress("cutting slippable pieces", 1, 1);
    let mut out = rigid;
    out.extend(slippable);
    Ok((out, absorbed))
}

/// The union of the rigid regions grown by the clearance, which the slippable pieces
/// are cleared of (empty without clearance). A hull of balls and cylinders needs no
/// model or world box.
fn rigid_grown(
    source: &RegionSource,
    rigid_members: &[usize],
    kept_fills: &[(Shape, Shape)],
    clearance: f64,
    nodes: usize,
) -> Solid {
    if clearance <= 0.0 {
        return Solid::empty();
    }
    let mut cache = RegionCache::new(nodes);
    let (no_model, world) = (Solid::empty(), (DVec3::ZERO, DVec3::ZERO));
    Solid::union_all(
        rigid_members
            .iter()
            .map(|&m| source.solid(&mut cache, m, true))
            .chain(
                kept_fills
                    .iter()
                    .map(|(_, grown)| grown.evaluate(&no_model, &world, source.res)),
            )
            .collect::<Vec<_>>(),
    )
}

/// The rigid grammar types one of whose pieces lies within a box that no part
/// keeping `rule` fits in, with what that box breaks. A piece is the model within
/// its members' regions, or within the convex hull of their corners and segments
/// (a fill), less its neighbours: so it lies within the model's box and the union
/// of its members' element boxes (each holds its ball or cylinder swept and grown,
/// padded here for the polygons' corners outside the true ball). The piece's
/// narrowest width is at most the box's least side, its volume at most the box's.
fn boxed_out_types(
    elements: &Elements,
    pieces: &[crate::grammar::Piece],
    is_rigid: &dyn Fn(&crate::grammar::Piece) -> bool,
    mesh: &crate::mesh::Mesh,
    rule: &crate::check::PrintRule,
) -> Vec<(u32, crate::check::PrintViolation)> {
    let Some(model_box) = mesh.bounding_box() else {
        return Vec::new();
    };
    let mut out: Vec<(u32, crate::check::PrintViolation)> = Vec::new();
    for piece in pieces.iter().filter(|piece| is_rigid(piece)) {
        if out.iter().any(|(t, _)| *t == piece.piece_type) {
            continue;
        }
        let (lo, hi) = screen_box(elements, &piece.members, &model_box);
        if let Some(violation) = rule.box_too_small(hi - lo) {
            out.push((piece.piece_type, violation));
        }
    }
    out
}

/// What a rigid piece breaks before its clearance that the clearance cannot mend:
/// it only takes material away, so bodies only split, the box only shrinks (the
/// narrowest width is at most the box's least side) and the volume only falls.
/// The walls are left to the cut piece: removing material changes which fraction
/// of the surface is thin both ways. (The warehouse's facade trim is one piece of
/// 1392 members and 97 792 triangles, whose clearance alone takes minutes.)
fn unclear_breaks(
    exact: &Mesh,
    rule: &crate::check::PrintRule,
) -> Option<Vec<crate::check::PrintViolation>> {
    use crate::check::PrintViolation;
    if exact.triangles.is_empty() {
        return Some(vec![rule.nothing_left()]);
    }
    let mut violations = Vec::new();
    let bodies = crate::mesh::topology::bodies(exact, &crate::mesh::topology::edge_uses(exact)).1;
    if bodies > 1 {
        violations.push(PrintViolation::SeveralBodies { bodies });
    }
    let size = exact.bounding_box()?.size();
    if size.min_element() < rule.min_extent {
        violations.push(PrintViolation::TooNarrow {
            extent: size.min_element(),
            min: rule.min_extent,
        });
    }
    let volume = exact.signed_volume();
    if volume < rule.min_volume {
        violations.push(PrintViolation::TooLittle {
            volume,
            min: rule.min_volume,
        });
    }
    (!violations.is_empty()).then_some(violations)
}

/// The box a rigid piece of these members lies within ([`boxed_out_types`]).
fn screen_box(
    elements: &Elements,
    members: &[u32],
    model_box: &crate::mesh::BoundingBox,
) -> (DVec3, DVec3) {
    let pad = DVec3::splat(BOX_SCREEN_PAD * elements.radius);
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for &m in members {
        let (a, b) = elements.bounds(m as usize);
        lo = lo.min(a - pad);
        hi = hi.max(b + pad);
    }
    (
        lo.max(model_box.min),
        hi.min(model_box.max).max(lo.max(model_box.min)),
    )
}

/// What a ball's or cylinder's polygon may reach past its true radius, as a
/// fraction of the radius (16 segments circumscribed: 2 %; kept well above).
const BOX_SCREEN_PAD: f64 = 0.25;

/// The rigid grammar types any of whose pieces breaks `rule`, with the first
/// offending piece's violations and the type's piece count. A type is settled by
/// its first offending piece: the others are not assessed.
fn unprintable_types(
    rigid: &[Cut],
    assessed: &[Option<Vec<crate::check::PrintViolation>>],
    rule: &crate::check::PrintRule,
    types: &[crate::grammar::PieceType],
    progress: Progress,
) -> Vec<AbsorbedType> {
    let mut out: Vec<AbsorbedType> = Vec::new();
    for (k, cut) in rigid.iter().enumerate() {
        progress("checking rigid pieces", k, rigid.len());
        let Some(t) = cut.grammar_type else { continue };
        if out.iter().any(|a| a.grammar_type == t) {
            continue;
        }
        // A piece the clearance left empty is no part; its material stays in the
        // slabs (dropped, it left a hole there: the temple's pieces missed 1.4 % of
        // the model).
        let violations = if cut.solid.triangles.is_empty() {
            Some(vec![rule.nothing_left()])
        } else {
            match assessed.get(k) {
                Some(Some(known)) => Some(known.clone()),
                _ => crate::check::assess(&cut.solid, rule, PRINTABILITY_SAMPLES)
                    .ok()
                    .map(|found| found.violations),
            }
        };
        if let Some(violations) = violations.filter(|v| !v.is_empty()) {
            out.push(absorbed_type(rigid, types, t, violations, false));
        }
    }
    progress("checking rigid pieces", rigid.len(), rigid.len());
    out
}

/// Grammar type `t` kept in the slabs, with its pieces among `rigid`.
fn absorbed_type(
    rigid: &[Cut],
    types: &[crate::grammar::PieceType],
    t: u32,
    violations: Vec<crate::check::PrintViolation>,
    stuck: bool,
) -> AbsorbedType {
    AbsorbedType {
        grammar_type: t,
        name: types[t as usize].label.clone(),
        pieces: rigid.iter().filter(|c| c.grammar_type == Some(t)).count(),
        violations,
        stuck,
        nub: false,
    }
}

/// Surface samples per piece for the printability rule's wall thickness (the
/// check's own count: the same piece gets the same verdict here and there).
const PRINTABILITY_SAMPLES: usize = 1500;

/// How a node's region is built: its element, the neighbours the rules split it
/// against, and the half-spaces that keep a shared planar region's part on its side.
struct RegionSource<'a> {
    elements: &'a Elements<'a>,
    near: &'a [Vec<usize>],
    part_sides: &'a [Vec<(DVec3, f64)>],
    clearance: f64,
    /// Manifold's working precision, [`crate::check::manifold_precision`].
    precision: f64,
    res: Resolution,
}

/// Region solids evaluated so far (exact and grown by the clearance), per thread.
struct RegionCache {
    primitives: regions::PrimitiveCache,
    solids: Vec<[Option<Solid>; 2]>,
    seconds: f64,
}

impl RegionCache {
    fn new(nodes: usize) -> RegionCache {
        RegionCache {
            primitives: regions::PrimitiveCache::default(),
            solids: vec![[None, None]; nodes],
            seconds: 0.0,
        }
    }
}

impl RegionSource<'_> {
    /// The region of `node` as an expression (grown by `delta`), for kit.scad and
    /// the report.
    fn shape(&self, node: usize, delta: f64) -> Shape {
        let region = self.elements.region(node, &self.near[node], delta);
        if self.part_sides[node].is_empty() {
            return region;
        }
        let mut clip = vec![region];
        clip.extend(
            self.part_sides[node]
                .iter()
                .map(|&(normal, offset)| Shape::HalfSpace {
                    normal,
                    offset: offset - delta,
                }),
        );
        Shape::intersection(clip)
    }

    /// A part's region kept on its side of the planes between it and the other
    /// parts of its planar region (grown by `delta`); other regions as they are.
    fn on_its_side(&self, node: usize, region: Solid, delta: f64) -> Solid {
        self.part_sides[node]
            .iter()
            .fold(region, |s, &(normal, offset)| {
                s.trim_by_plane(normal, offset - delta)
            })
    }

    /// The region of `node` as a solid, exact or grown by the clearance; each is
    /// evaluated once per cache, however many pieces use it.
    fn solid(&self, cache: &mut RegionCache, node: usize, grown: bool) -> Solid {
        if cache.solids[node][grown as usize].is_none() {
            let t = Instant::now();
            let delta = if grown { self.clearance } else { 0.0 };
            let region = self.elements.region_solid(
                node,
                &self.near[node],
                delta,
                &mut cache.primitives,
                self.res,
            );
            let solid = self.on_its_side(node, region, delta);
            // Force the evaluation (Manifold is lazy) so the time lands here.
            let _ = solid.is_empty();
            cache.solids[node][grown as usize] = Some(solid);
            cache.seconds += t.elapsed().as_secs_f64();
        }
        cache.solids[node][grown as usize]
            .clone()
            .expect("just filled")
    }

    /// `piece` (an exact piece's solid, `mesh` its mesh, `members` its nodes) minus
    /// the regions of `nodes` grown by the clearance.
    ///
    /// Only the parts of each region within a few boxes are built: the piece's
    /// material near a member lies inside that member's box (by the clearance at
    /// least), so the boxes of the members, merged where they overlap and cut to the
    /// piece's box (grown by [`CLIP_MARGIN`]), hold all of it. The regions are then
    /// subtracted one box at a time, until nothing is left. The result is the same
    /// as subtracting the union of the whole regions; but a line's or a planar
    /// part's region can run the length of a column or across the model, and
    /// uniting dozens of those whole, overlapping each other, was most of a big
    /// kit's time (the temple's 466 rigid pieces: 2 s per piece for the union, now
    /// 0.1 s on average).
    fn clear_of(
        &self,
        cache: &mut RegionCache,
        members: &[usize],
        nodes: &[usize],
        piece: &Solid,
        mesh: &Mesh,
    ) -> Solid {
        let Some(bounds) = mesh.bounding_box() else {
            return Solid::empty();
        };
        let piece_box = (
            bounds.min - DVec3::splat(CLIP_MARGIN),
            bounds.max + DVec3::splat(CLIP_MARGIN),
        );
        let clips: Vec<((DVec3, DVec3), Solid)> = member_boxes(self.elements, members)
            .into_iter()
            .filter_map(|b| overlap(b, piece_box))
            .map(|b| (b, Solid::box_between(b.0, b.1)))
            .collect();
        let mut regions = Vec::new();
        for &q in nodes {
            for (clip, clip_solid) in &clips {
                if overlap(self.elements.bounds(q), *clip).is_some() {
                    regions.push((q, *clip, clip_solid));
                }
            }
        }
        piece.subtract_each(
            regions
                .into_iter()
                .map(|(q, clip, clip_solid)| self.solid_within(cache, q, true, clip, clip_solid)),
        )
    }

    /// The region of `node` within the box `clip` (`clip_solid`). A line's or a
    /// planar part's region is built within the box alone (see
    /// [`regions::Elements::region_solid_within`]) unless the whole one is at hand:
    /// a temple column's flutes are lines 6 mm long, each losing to some 170
    /// neighbours (0.2 s each, whole). A corner's ball is small and shared by many
    /// pieces: whole, cached.
    fn solid_within(
        &self,
        cache: &mut RegionCache,
        node: usize,
        grown: bool,
        clip: (DVec3, DVec3),
        clip_solid: &Solid,
    ) -> Solid {
        let is_corner = matches!(self.elements.elements[node], Element::Corner { .. });
        if is_corner || cache.solids[node][grown as usize].is_some() {
            return self.solid(cache, node, grown).intersection(clip_solid);
        }
        let t = Instant::now();
        let delta = if grown { self.clearance } else { 0.0 };
        let region = self.elements.region_solid_within(
            node,
            &self.near[node],
            delta,
            &mut cache.primitives,
            self.res,
            clip,
        );
        let solid = self.on_its_side(node, region, delta);
        let _ = solid.is_empty();
        cache.seconds += t.elapsed().as_secs_f64();
        solid
    }

    /// Nodes standing for distinct solids: parts that share a planar region without
    /// a selection box all stand for the same (whole-region) solid, kept once.
    fn distinct(&self, nodes: impl IntoIterator<Item = usize>) -> Vec<usize> {
        let mut out = Vec::new();
        let mut regions_done: Vec<u32> = Vec::new();
        for m in nodes {
            if let Element::Part { region } = self.elements.elements[m]
                && self.part_sides[m].is_empty()
            {
                if regions_done.contains(&region) {
                    continue;
                }
                regions_done.push(region);
            }
            out.push(m);
        }
        out
    }
}

/// A rigid grammar piece before its fill is decided: the model within its members'
/// regions (`exact`), that kept back by the clearance from its neighbours' regions
/// (`cleared`), and the expression of both.
#[derive(Clone)]
struct RigidParts {
    members: Vec<u32>,
    piece: usize,
    piece_type: u32,
    spec: CutSpec,
    exact: Mesh,
    cleared: Solid,
    /// Its members' regions grown by the clearance.
    grown_shape: Shape,
}

/// A rigid piece before its clearance: the model within its members' regions.
struct RigidBase {
    /// Its members' regions' shapes, and those grown by the clearance.
    shapes: Vec<Shape>,
    grown_shape: Shape,
    solid: Solid,
    mesh: Mesh,
}

impl RigidBase {
    fn new(
        source: &RegionSource,
        cache: &mut RegionCache,
        model: &Solid,
        piece: &crate::grammar::Piece,
    ) -> RigidBase {
        let members = source.distinct(piece.members.iter().map(|&m| m as usize));
        let shapes: Vec<Shape> = members.iter().map(|&m| source.shape(m, 0.0)).collect();
        let member_solids: Vec<Solid> = members
            .iter()
            .map(|&m| source.solid(cache, m, false))
            .collect();
        let solid = model.intersection(&Solid::union_all(member_solids));
        let grown_shape = Shape::union(
            members
                .iter()
                .map(|&m| source.shape(m, source.clearance))
                .collect(),
        );
        let mesh = solid.to_mesh();
        RigidBase {
            shapes,
            grown_shape,
            solid,
            mesh,
        }
    }

    /// As the fill decision sees it.
    fn span<'b>(&'b self, piece: &'b crate::grammar::Piece) -> fill::RigidSpan<'b> {
        fill::RigidSpan {
            members: &piece.members,
            grammar_type: Some(piece.piece_type),
            exact: &self.mesh,
            exact_shape: Shape::intersection(vec![Shape::Model, Shape::union(self.shapes.clone())]),
            grown_shape: self.grown_shape.clone(),
        }
    }
}

fn rigid_parts(
    source: &RegionSource,
    cache: &mut RegionCache,
    model: &Solid,
    p: usize,
    piece: &crate::grammar::Piece,
    piece_of: &[usize],
) -> RigidParts {
    let base = RigidBase::new(source, cache, model, piece);
    rigid_cleared(source, cache, base, p, piece, piece_of)
}

/// The piece's parts from its base: its clearance, the costly step on big pieces.
fn rigid_cleared(
    source: &RegionSource,
    cache: &mut RegionCache,
    base: RigidBase,
    p: usize,
    piece: &crate::grammar::Piece,
    piece_of: &[usize],
) -> RigidParts {
    let RigidBase {
        shapes,
        grown_shape,
        solid: base_solid,
        mesh: whole_mesh,
    } = base;
    // Neighbours' grown regions, subtracted for clearance.
    let others = if source.clearance > 0.0 {
        let mut near_others: Vec<usize> = piece
            .members
            .iter()
            .flat_map(|&m| source.near[m as usize].iter().copied())
            .filter(|&q| piece_of[q] != p)
            .collect();
        near_others.sort_unstable();
        near_others.dedup();
        source.distinct(near_others)
    } else {
        Vec::new()
    };
    let member_nodes: Vec<usize> = piece.members.iter().map(|&m| m as usize).collect();
    let cleared = source.clear_of(cache, &member_nodes, &others, &base_solid, &whole_mesh);
    let spec = CutSpec {
        base: vec![Shape::Model, Shape::union(shapes)],
        cell: Vec::new(),
        selection: None,
        grown: others
            .iter()
            .map(|&q| source.shape(q, source.clearance))
            .collect(),
        fill: None,
    };
    RigidParts {
        grown_shape,
        members: piece.members.clone(),
        piece: p,
        piece_type: piece.piece_type,
        spec,
        exact: whole_mesh,
        cleared,
    }
}

/// The rigid piece's cut; with a fill, the piece is the model within the fill's
/// hull instead of within its members' regions ([`fill`]).
fn rigid_cut(
    mut parts: RigidParts,
    fill: Option<&fill::Fill>,
    model: &Solid,
    world: &(DVec3, DVec3),
    source: &RegionSource,
) -> Cut {
    if let Some(fill) = fill {
        parts.exact = model
            .intersection(&fill.exact.evaluate(model, world, source.res))
            .to_mesh();
        parts.cleared = model.intersection(&fill.cleared.evaluate(model, world, source.res));
        parts.spec.fill = Some((fill.exact.clone(), fill.cleared.clone()));
    }
    // A rigid piece stays one piece even if it falls apart (reported).
    make_cut(
        BlockKind::Rigid,
        parts.members,
        Some(parts.piece),
        Some(parts.piece_type),
        parts.spec,
        parts.exact,
        (&parts.cleared, &Solid::empty()),
        (source.clearance, source.precision),
    )
}

/// The slippable geometry is what the rigid pieces leave of the model, split only
/// along the chosen cut planes (paper Sec. 4.5: the global cuts "presegment the
/// slippable geometry"; Sec. 6: the bridge's 5 slippable elements of 3 types).
/// Cutting every bar and plate tile on its own instead gave dozens of types of
/// slivers. Each connected body of a cell is one piece; its clearance keeps it back
/// from the rigid regions grown by c and from the cut planes by c.
#[allow(clippy::too_many_arguments)]
fn slippable_cuts(
    graph: &TileGraph,
    source: &RegionSource,
    cache: &mut RegionCache,
    model: &Solid,
    (planes, world): (&[SplitPlane], &(DVec3, DVec3)),
    (rigid_members, fills): (&[usize], &[(Shape, Shape)]),
    slippable_nodes: &[usize],
    rigid_grown: impl FnOnce() -> Solid,
) -> Vec<Cut> {
    let clearance = source.clearance;
    let rigid_shapes: Vec<Shape> = rigid_members
        .iter()
        .map(|&m| source.shape(m, 0.0))
        .chain(fills.iter().map(|(exact, _)| exact.clone()))
        .collect();
    let rigid_grown_shapes: Vec<Shape> = rigid_members
        .iter()
        .map(|&m| source.shape(m, clearance))
        .chain(fills.iter().map(|(_, grown)| grown.clone()))
        .collect();
    let rigid_exact = Solid::union_all(
        rigid_members
            .iter()
            .map(|&m| source.solid(cache, m, false))
            .chain(
                fills
                    .iter()
                    .map(|(exact, _)| exact.evaluate(model, world, source.res)),
            )
            .collect::<Vec<_>>(),
    );
    let remainder = model.difference(&rigid_exact);
    let remainder_mesh = remainder.to_mesh();
    let rigid_grown = rigid_grown();
    let slippable = CutSpec {
        base: vec![Shape::difference(Shape::Model, rigid_shapes)],
        cell: Vec::new(),
        selection: None,
        grown: rigid_grown_shapes,
        fill: None,
    };
    let mut bodies: Vec<(CutSpec, Mesh)> = Vec::new();
    for cell in cells_crossing(&remainder_mesh, planes) {
        let spec = CutSpec {
            cell,
            ..slippable.clone()
        };
        let mesh = spec.solid(&remainder, &rigid_grown, 0.0).to_mesh();
        bodies.extend(spec.per_body(mesh));
    }
    let members = slippable_members(graph, slippable_nodes, &bodies);
    let mut out = Vec::new();
    for ((spec, exact), members) in bodies.into_iter().zip(members) {
        let kind = if !members.is_empty()
            && members
                .iter()
                .all(|&m| matches!(source.elements.elements[m as usize], Element::Line { .. }))
        {
            BlockKind::Bar
        } else {
            BlockKind::Plate
        };
        out.push(make_cut(
            kind,
            members,
            None,
            None,
            spec,
            exact,
            (&remainder, &rigid_grown),
            (clearance, source.precision),
        ));
    }
    out
}

/// The slippable tiles in each slippable piece: a tile belongs to the smallest piece
/// whose box holds the tile's surface box (the tile graph keeps no finer geometry of
/// a planar part). Listed in kit.json and used to tell bars from plates.
fn slippable_members(
    graph: &TileGraph,
    nodes: &[usize],
    bodies: &[(CutSpec, Mesh)],
) -> Vec<Vec<u32>> {
    let boxes: Vec<Option<BoundingBox>> = bodies.iter().map(|(_, m)| m.bounding_box()).collect();
    let mut members = vec![Vec::new(); bodies.len()];
    for &node in nodes {
        let tile = &graph.nodes[node].bounds;
        let margin = 1e-3 + 1e-6 * tile.diagonal();
        let holder = boxes
            .iter()
            .enumerate()
            .filter_map(|(b, bb)| bb.map(|bb| (b, bb)))
            .filter(|(_, bb)| {
                (tile.min - bb.min).min_element() >= -margin
                    && (bb.max - tile.max).min_element() >= -margin
            })
            .min_by(|a, b| {
                let volume = |bb: &BoundingBox| bb.size().x * bb.size().y * bb.size().z;
                volume(&a.1).total_cmp(&volume(&b.1))
            });
        if let Some((b, _)) = holder {
            members[b].push(node as u32);
        }
    }
    members
}

/// A piece's CSG, kept in parts so that clearance moves only mating surfaces.
#[derive(Clone)]
struct CutSpec {
    /// The model and the union of the members' regions (or the model alone).
    base: Vec<Shape>,
    /// Sides of the cut planes the piece lies on: (normal, offset), normal · x ≥ offset.
    cell: Vec<(DVec3, f64)>,
    /// A box selecting one body where the cut falls apart into several.
    selection: Option<(DVec3, DVec3)>,
    /// Neighbours' regions grown by the clearance.
    grown: Vec<Shape>,
    /// A filled rigid piece's region, exact and cleared ([`fill`]): the piece is
    /// the model within it, whatever `base` and `grown` say.
    fill: Option<(Shape, Shape)>,
}

impl CutSpec {
    fn shape(&self, clearance: f64) -> Shape {
        let mut of = self.base.clone();
        for &(normal, offset) in &self.cell {
            // A cut plane is a mating surface: each side moves back by the clearance.
            of.push(Shape::HalfSpace {
                normal,
                offset: offset + clearance,
            });
        }
        if let Some((lo, hi)) = self.selection {
            of.extend(box_clip(lo, hi, SELECTION_MARGIN));
        }
        if let Some((exact, cleared)) = &self.fill {
            let hull = if clearance > 0.0 { cleared } else { exact };
            return Shape::intersection(vec![Shape::Model, hull.clone()]);
        }
        let cut = Shape::intersection(of);
        if clearance > 0.0 {
            Shape::difference(cut, self.grown.clone())
        } else {
            cut
        }
    }

    /// The same cut from evaluated parts: `base` is the model ∩ the members' union,
    /// `grown` the union of the neighbours' grown regions.
    fn solid(&self, base: &Solid, grown: &Solid, clearance: f64) -> Solid {
        let mut solid = base.clone();
        for &(normal, offset) in &self.cell {
            solid = solid.trim_by_plane(normal, offset + clearance);
        }
        if let Some((lo, hi)) = self.selection {
            for axis in [DVec3::X, DVec3::Y, DVec3::Z] {
                solid = solid
                    .trim_by_plane(axis, axis.dot(lo) - SELECTION_MARGIN)
                    .trim_by_plane(-axis, -axis.dot(hi) - SELECTION_MARGIN);
            }
        }
        if clearance > 0.0 && !grown.is_empty() {
            solid = solid.difference(grown);
        }
        solid
    }

    /// Split into one spec per body of `mesh` (the spec's exact solid).
    fn per_body(&self, mesh: Mesh) -> Vec<(CutSpec, Mesh)> {
        let bodies = split_bodies(&mesh);
        if bodies.len() <= 1 {
            return bodies.into_iter().map(|b| (self.clone(), b)).collect();
        }
        bodies
            .into_iter()
            .map(|b| {
                let bb = b.bounding_box().expect("non-empty body");
                let mut spec = self.clone();
                spec.selection = Some((bb.min, bb.max));
                (spec, b)
            })
            .collect()
    }
}

/// The common part of two boxes, if they meet.
fn overlap(a: (DVec3, DVec3), b: (DVec3, DVec3)) -> Option<(DVec3, DVec3)> {
    let (lo, hi) = (a.0.max(b.0), a.1.min(b.1));
    lo.cmple(hi).all().then_some((lo, hi))
}

/// The boxes of `members`' regions, those that overlap merged into one (their
/// bounding box): a few boxes that hold all of a piece's material.
fn member_boxes(elements: &regions::Elements, members: &[usize]) -> Vec<(DVec3, DVec3)> {
    let boxes: Vec<(DVec3, DVec3)> = members.iter().map(|&m| elements.bounds(m)).collect();
    let mut sets = crate::mesh::topology::UnionFind::new(boxes.len());
    for a in 0..boxes.len() {
        for b in a + 1..boxes.len() {
            if overlap(boxes[a], boxes[b]).is_some() {
                sets.union(a as u32, b as u32);
            }
        }
    }
    let mut merged: std::collections::BTreeMap<u32, (DVec3, DVec3)> = Default::default();
    for (k, b) in boxes.iter().enumerate() {
        merged
            .entry(sets.find(k as u32))
            .and_modify(|m| *m = (m.0.min(b.0), m.1.max(b.1)))
            .or_insert(*b);
    }
    merged.into_values().collect()
}

/// How far the box that clips neighbours' grown regions reaches beyond a piece, mm:
/// any margin above Manifold's rounding keeps the box's faces off the piece.
const CLIP_MARGIN: f64 = 0.05;

/// How far a selection box reaches beyond the body it selects, mm: enough for
/// rounding, far less than any gap between bodies.
const SELECTION_MARGIN: f64 = 1e-3;

/// The cells of `planes` that a piece's solid reaches into: for every plane that
/// crosses it, one side or the other (each cell a list of half-spaces).
fn cells_crossing(mesh: &Mesh, planes: &[SplitPlane]) -> Vec<Vec<(DVec3, f64)>> {
    let crossing: Vec<&SplitPlane> = planes
        .iter()
        .filter(|pl| {
            let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
            for p in &mesh.positions {
                let h = pl.normal.dot(*p) - pl.offset;
                lo = lo.min(h);
                hi = hi.max(h);
            }
            lo < -SELECTION_MARGIN && hi > SELECTION_MARGIN
        })
        .collect();
    // Parallel planes cut a direction into intervals: k planes give k + 1 cells
    // (every combination of sides would give 2^k, most of them empty).
    let mut directions: Vec<(DVec3, Vec<f64>)> = Vec::new();
    for pl in crossing {
        match directions.iter_mut().find(|(n, _)| *n == pl.normal) {
            Some((_, offsets)) => offsets.push(pl.offset),
            None => directions.push((pl.normal, vec![pl.offset])),
        }
    }
    let mut cells = vec![Vec::new()];
    for (normal, mut offsets) in directions {
        offsets.sort_by(f64::total_cmp);
        let mut next = Vec::with_capacity(cells.len() * (offsets.len() + 1));
        for cell in cells {
            for i in 0..=offsets.len() {
                let mut interval: Vec<(DVec3, f64)> = cell.clone();
                if i > 0 {
                    interval.push((normal, offsets[i - 1]));
                }
                if i < offsets.len() {
                    interval.push((-normal, -offsets[i]));
                }
                next.push(interval);
            }
        }
        cells = next;
    }
    cells
}

/// `--pieces cuts`: the model split along every chosen cut plane.
fn cut_cells(
    config: &BlockConfig,
    model: &Solid,
    planes: &[SplitPlane],
    precision: f64,
) -> Vec<Cut> {
    let mesh = model.to_mesh();
    let nothing = Solid::empty();
    let mut out = Vec::new();
    for cell in cells_crossing(&mesh, planes) {
        let spec = CutSpec {
            base: vec![Shape::Model],
            cell,
            selection: None,
            grown: Vec::new(),
            fill: None,
        };
        let cell_mesh = spec.solid(model, &nothing, 0.0).to_mesh();
        for (spec, body) in spec.per_body(cell_mesh) {
            out.push(make_cut(
                BlockKind::Cell,
                Vec::new(),
                None,
                None,
                spec,
                body,
                (model, &nothing),
                (config.clearance, precision),
            ));
        }
    }
    out
}

#[allow(clippy::too_many_arguments)]
fn make_cut(
    kind: BlockKind,
    members: Vec<u32>,
    grammar_piece: Option<usize>,
    grammar_type: Option<u32>,
    spec: CutSpec,
    exact: Mesh,
    (base, grown): (&Solid, &Solid),
    (clearance, precision): (f64, f64),
) -> Cut {
    let solid = if clearance > 0.0 {
        let mesh = spec.solid(base, grown, clearance).to_mesh();
        let cut_mesh = if spec.selection.is_some() {
            // A selection box may reach into another body of the same cut: keep only
            // the parts that lie inside this body. Decided by volume (most of the part
            // inside the exact body), not by a probe point: the part's outer faces
            // coincide with the body's, and Manifold's f32 rounding (~1e-3 mm at
            // 100 mm) puts a point just inside one of them on either side.
            let exact_solid = Solid::from_mesh(&exact).ok();
            let inside = |m: &Mesh| {
                let (Some(body), Ok(part)) = (&exact_solid, Solid::from_mesh(m)) else {
                    return false;
                };
                let volume = part.volume();
                volume > 0.0 && part.intersection(body).volume() > 0.5 * volume
            };
            let mut kept = Mesh::default();
            for part in split_bodies(&mesh).iter().filter(|m| inside(m)) {
                kept.append(part);
            }
            kept
        } else {
            mesh
        };
        // Subtracting the neighbours' grown regions can leave sheets of no volume
        // where two of their faces coincide within Manifold's rounding: no material,
        // nothing to print, but the solid check rightly refuses a piece that has
        // them. They are dropped here, by the check's own definition of a
        // zero-volume body (|V| ≤ precision · area / 2).
        variants::drop_slivers(&cut_mesh, precision).0
    } else {
        exact.clone()
    };
    Cut {
        kind,
        members,
        grammar_piece,
        grammar_type,
        shape: spec.shape(clearance),
        exact_shape: spec.shape(0.0),
        bodies: split_bodies(&solid).len(),
        exact,
        solid,
    }
}

/// Σ pairwise intersection volumes of the exact cuts whose boxes overlap.
fn overlap_volume(cuts: &[Cut]) -> f64 {
    let boxes: Vec<_> = cuts.iter().map(|c| c.exact.bounding_box()).collect();
    let solids: Vec<Option<Solid>> = cuts
        .iter()
        .map(|c| Solid::from_mesh(&c.exact).ok())
        .collect();
    let mut total = 0.0;
    for i in 0..cuts.len() {
        for j in i + 1..cuts.len() {
            let (Some(a), Some(b)) = (boxes[i], boxes[j]) else {
                continue;
            };
            if !(a.min.cmplt(b.max).all() && b.min.cmplt(a.max).all()) {
                continue;
            }
            if let (Some(x), Some(y)) = (&solids[i], &solids[j]) {
                let v = x.intersection(y).volume().max(0.0);
                if v > 1.0 && std::env::var_os("TILEKIT_TRACE").is_some() {
                    eprintln!(
                        "  overlap {v:.2} mm³: {:?} {:?} / {:?} {:?}",
                        cuts[i].kind, cuts[i].members, cuts[j].kind, cuts[j].members
                    );
                }
                total += v;
            }
        }
    }
    total
}

/// Printed types and instance poses.
fn group_types(
    input: &KitInput,
    cuts: &[Cut],
    tolerances: &Tolerances,
    progress: Progress,
) -> (Vec<BlockType>, Vec<Instance>) {
    let shapes = GraphShapes::new(input.graph);
    // Congruence is decided on the exact cuts: with clearance, an instance at the end
    // of a row has one mating face fewer than one in the middle.
    let signatures: Vec<Signature> = cuts.iter().map(|c| Signature::of(&c.exact)).collect();
    let mut types: Vec<BlockType> = Vec::new();
    let mut instances: Vec<Option<Instance>> = vec![None; cuts.len()];
    // Representatives of the types so far: (type, cut index).
    let mut representatives: Vec<usize> = Vec::new();

    // Rigid cuts by grammar type, the grammar's representative first.
    let mut order: Vec<usize> = (0..cuts.len()).collect();
    let is_rep = |c: &Cut| {
        c.grammar_type
            .map(|t| input.simplified.types[t as usize].representative == c.members)
            .unwrap_or(false)
    };
    order.sort_by_key(|&i| (cuts[i].kind != BlockKind::Rigid, !is_rep(&cuts[i]), i));

    for (done, &i) in order.iter().enumerate() {
        progress("types", done, cuts.len());
        let cut = &cuts[i];
        let mut placed = None;
        for (t, &rep) in representatives.iter().enumerate() {
            let rc = &cuts[rep];
            if types[t].kind != cut.kind {
                continue;
            }
            let rigid = cut.kind == BlockKind::Rigid;
            if rigid && rc.grammar_type != cut.grammar_type {
                continue;
            }
            // The grammar's motion, for rigid pieces; none for replaced shapes.
            let hint = if rigid {
                shapes.motion_between(&rc.members, &cut.members)
            } else {
                None
            };
            let replaced = rigid && hint.is_none();
            let tolerance = if replaced {
                tolerances.replacement
            } else {
                tolerances.epsilon
            };
            if !rigid && !signatures[rep].compatible(&signatures[i], 1e-3) {
                continue;
            }
            match find_motion(
                &rc.exact,
                &signatures[rep],
                &cut.exact,
                &signatures[i],
                hint,
                tolerance,
            ) {
                Ok((motion, distance)) => {
                    placed = Some((
                        t,
                        motion,
                        Congruence {
                            distance,
                            tolerance,
                            replaced,
                        },
                    ));
                    break;
                }
                // Same grammar type, but the solids disagree: a failed check, kept
                // in its type so that the report names it.
                Err(best) if rigid => {
                    placed = Some((
                        t,
                        hint.unwrap_or(RigidMotion::IDENTITY),
                        Congruence {
                            distance: best.unwrap_or(f64::INFINITY),
                            tolerance,
                            replaced,
                        },
                    ));
                    break;
                }
                Err(_) => {}
            }
        }
        let (t, motion, congruence) = match placed {
            Some(p) => p,
            None => {
                let t = types.len();
                let number = types.iter().filter(|x| x.kind == cut.kind).count() + 1;
                let bb = cut.exact.bounding_box().expect("non-empty piece");
                let centre = bb.center();
                types.push(BlockType {
                    name: format!("{}{number}", cut.kind.prefix()),
                    kind: cut.kind,
                    grammar_type: cut.grammar_type,
                    // Filled in below, from all instances.
                    solid: Mesh::default(),
                    exact: cut.exact.translated(-centre),
                    volume: signatures[i].volume,
                    area: signatures[i].area,
                    size: bb.size(),
                    instances: Vec::new(),
                });
                representatives.push(i);
                (
                    t,
                    RigidMotion::IDENTITY,
                    Congruence {
                        distance: 0.0,
                        tolerance: tolerances.epsilon,
                        replaced: false,
                    },
                )
            }
        };
        // Type frame → world: the representative's centring, then its motion.
        let rep_centre = cuts[representatives[t]]
            .exact
            .bounding_box()
            .expect("non-empty")
            .center();
        let pose = motion.after(&RigidMotion {
            rotation: glam::DMat3::IDENTITY,
            translation: rep_centre,
        });
        types[t].instances.push(i);
        instances[i] = Some(Instance {
            block_type: t,
            members: cut.members.clone(),
            grammar_piece: cut.grammar_piece,
            pose,
            shape: cut.shape.clone(),
            exact_shape: cut.exact_shape.clone(),
            solid: cut.solid.clone(),
            exact_volume: cut.exact.signed_volume(),
            exact: cut.exact.clone(),
            volume: cut.solid.signed_volume(),
            congruence,
            fit_distance: 0.0,
            bodies: cut.bodies,
        });
    }
    // Instances in cut order; types list instance indices in that order.
    let mut instances: Vec<Instance> = instances
        .into_iter()
        .map(|i| i.expect("every cut typed"))
        .collect();
    // The printed solid is the representative's clearance cut. At an instance whose
    // neighbours differ (the end of a row), its own cut has clearance where the
    // representative has none, or the other way round; the printed piece still lies
    // inside that instance's exact region (the exact cuts are congruent), so it never
    // overlaps a neighbour, it only fits tighter there (`fit_distance`). Intersecting
    // the instances' cuts instead would intersect copies that coincide up to rounding
    // after a rotation, which leaves slivers and crumbs.
    for t in &mut types {
        let rep = &instances[t.instances[0]];
        let back = rep.pose.inverse();
        t.solid = rep.solid.transformed(back.rotation, back.translation);
        t.volume = t.solid.signed_volume();
        t.area = t.solid.surface_area();
    }
    for inst in &mut instances {
        let placed = types[inst.block_type]
            .solid
            .transformed(inst.pose.rotation, inst.pose.translation);
        inst.fit_distance =
            crate::check::hausdorff(&placed, &inst.solid, 300).unwrap_or(f64::INFINITY);
    }
    (types, instances)
}
