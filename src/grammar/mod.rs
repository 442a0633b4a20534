//! Stage 6, grammar simplification (paper Sec. 4; DESIGN.md "Cost", "Operations",
//! "Search"): from the detailed r-microtile graph to a few easy-to-build block types
//! that keep the model's shape variability.
//!
//! A state of the search is the set of collapsed connection classes (Sec. 4.3: for a
//! fixed set the result does not depend on the order). Evaluating a state merges the
//! tiles joined by those classes ([`partition`]), types the merged nodes canonically,
//! applies tile replacement when it is on ([`replace`]), and computes the four cost
//! terms ([`cost`]) and the alive global cut pairs. Collapsing never moves geometry: a
//! merged node is exactly the union of its member tiles.

pub mod cost;
pub mod json;
pub mod partition;
pub mod replace;
mod search;
pub mod state;

use std::collections::HashMap;
use std::sync::Mutex;

use serde::{Deserialize, Serialize};
use thiserror::Error;

pub use cost::{CostConfig, CostTerms};
pub use replace::{ApproxTolerances, BoxMatcher, Deviation, ShapeMatcher, SurfaceMatcher};
pub use search::{SearchKind, SearchProgress, SearchReport};

use crate::cuts::GlobalCuts;
use crate::mesh::BoundingBox;
use crate::tiles::{TileGraph, TileKind};
use partition::{GraphShapes, Partition, ShapeRegistry};
use replace::CornerDistances;

/// Up to this many rigid types, the search counts replacement among single tiles.
pub const SINGLES_REPLACED_IN_SEARCH: usize = 128;

/// Which operations the search may use (Sec. 4.2, 4.4).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Operations {
    /// Tile replacement with approximate matching (Sec. 4.2.2).
    pub replace: bool,
    /// Unsafe: merge neighbouring tiles of the same type (classes joining a type to
    /// itself), which can remove the size variations of grid-like patterns.
    pub merge_same_type: bool,
    /// Unsafe: collapse classes whose own edges form a cycle (e.g. a tower's ring),
    /// which fixes the size of the cycle.
    pub collapse_cycles: bool,
    /// Unsafe: collapse classes joining rigid tiles to 1-slippable stretches, which
    /// fixes the stretch's length.
    pub collapse_lines: bool,
    /// Ours (issue 14): also collapse classes joining rigid tiles to line stretches
    /// and planar parts no larger than this many r (their boxes' diagonals; 0: none),
    /// so that a block spans the short stretches and small faces between its
    /// corners (a window recess with its reveals and its bottom). A span that small
    /// has no length variation worth keeping, and the cut constraint still keeps
    /// every span a counted pair's planes cross.
    #[serde(default)]
    pub collapse_spans: f64,
}

impl Default for Operations {
    fn default() -> Self {
        Operations {
            replace: true,
            merge_same_type: false,
            collapse_cycles: false,
            collapse_lines: false,
            collapse_spans: 0.0,
        }
    }
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GrammarConfig {
    pub cost: CostConfig,
    pub operations: Operations,
    pub search: SearchKind,
    pub seed: u64,
    /// How many distinct best solutions to keep.
    pub keep: usize,
    /// Random search: number of series (default N_C, the number of rigid types).
    pub series: Option<usize>,
    /// Stop the search after this many seconds and keep the best found so far
    /// (`None`: no limit).
    pub time_limit: Option<f64>,
    /// At most this many evaluations for the annealing search (`None`: its own
    /// budget). Unlike the time limit this keeps a run reproducible; tests use it.
    #[serde(default)]
    pub max_evaluations: Option<usize>,
    /// Cut pairs whose period is shorter than this, mm, are not counted in n_cuts
    /// (see [`crate::cuts::GlobalCuts::independent_pairs`]); 0 counts every one.
    /// `kit` passes the shortest slab it can print.
    #[serde(default)]
    pub min_period: f64,
}

impl Default for GrammarConfig {
    fn default() -> Self {
        GrammarConfig {
            cost: CostConfig::default(),
            operations: Operations::default(),
            search: SearchKind::Anneal,
            seed: 1,
            keep: 5,
            series: None,
            time_limit: Some(60.0),
            max_evaluations: None,
            min_period: 0.0,
        }
    }
}

#[derive(Debug, Error)]
pub enum GrammarError {
    #[error("the tile graph has no nodes")]
    EmptyGraph,
    #[error(
        "the global cuts were computed for a graph with {cuts} edges, but this graph has {graph}"
    )]
    CutsMismatch { cuts: usize, graph: usize },
    #[error("{name} = {value} must be {range}")]
    BadWeight {
        name: &'static str,
        value: f64,
        range: &'static str,
    },
    #[error("{estimates} material estimates were given for a graph of {nodes} nodes")]
    MaterialMismatch { estimates: usize, nodes: usize },
    #[error("the material estimate of node {node} is {value} mm³, not a volume")]
    BadMaterial { node: usize, value: f64 },
}

/// Counts and costs of one decomposition (a Table-1 row half).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub rigid_pieces: usize,
    pub rigid_types: usize,
    pub slippable_pieces: usize,
    pub slippable_types: usize,
    pub cost: CostTerms,
    /// Alive cut pairs (all, then the non-redundant ones counted as n_cuts).
    pub alive_pairs: usize,
    pub n_cuts: usize,
}

/// A merged node of the simplified graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Piece {
    /// Tile-graph nodes it is made of, ascending.
    pub members: Vec<u32>,
    /// Index into [`Simplified::types`].
    pub piece_type: u32,
    pub area: f64,
    pub bounds: BoundingBox,
}

/// A type of the simplified graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PieceType {
    pub kind: TileKind,
    pub label: String,
    pub instances: usize,
    /// Area of one instance (the representative's), mm².
    pub area: f64,
    /// Members of the representative instance (tile-graph nodes).
    pub representative: Vec<u32>,
    /// Shapes that tile replacement made instances of this type, with the deviation
    /// each introduced (empty without replacement).
    pub replaced: Vec<Replacement>,
}

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Replacement {
    /// Members of one replaced instance.
    pub example: Vec<u32>,
    pub instances: usize,
    pub deviation: Deviation,
}

/// A fully evaluated state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Simplified {
    /// The collapsed connection classes, ascending.
    pub collapsed_classes: Vec<u32>,
    pub summary: Summary,
    pub pieces: Vec<Piece>,
    pub types: Vec<PieceType>,
    /// Alive cut pairs (indices into the cuts' pairs) and the non-redundant ones.
    pub alive_pairs: Vec<u32>,
    pub counted_pairs: Vec<u32>,
    /// Largest deviation tile replacement introduced.
    pub deviation: Deviation,
}

/// The result of `simplify`: the initial and the best decompositions, a few
/// alternatives, and what the search did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Grammar {
    pub config: GrammarConfig,
    pub initial: Simplified,
    pub best: Simplified,
    /// Other good, distinct solutions: (collapsed classes, cost).
    pub alternatives: Vec<(Vec<u32>, CostTerms)>,
    pub search: SearchReport,
}

/// Everything fixed about one simplification problem.
pub struct Simplifier<'a> {
    pub graph: &'a TileGraph,
    pub cuts: &'a GlobalCuts,
    pub config: GrammarConfig,
    matcher: Option<&'a dyn ShapeMatcher>,
    shapes: GraphShapes<'a>,
    registry: Mutex<ShapeRegistry>,
    approx: Mutex<rustc_hash::FxHashMap<(u32, u32), Option<Deviation>>>,
    /// Per registered shape, its representative's corner distances (the
    /// replacement's prefilter, [`replace::CornerDistances`]).
    corner_distances: Mutex<rustc_hash::FxHashMap<u32, std::sync::Arc<CornerDistances>>>,
    /// Edges of every class.
    class_edges: Vec<Vec<u32>>,
    /// Planes every class kills (sorted).
    class_kills: Vec<Vec<u32>>,
    /// Classes the search may collapse, largest first, and a mask of them.
    eligible: Vec<u32>,
    eligible_mask: Vec<bool>,
    /// Place of every class in `eligible` (u32::MAX when not eligible).
    eligible_rank: Vec<u32>,
    initial_rigid_types: usize,
    total_area: f64,
    box_thickness: f64,
    /// Per node, the estimate of the material its block holds, fixed point
    /// ([`MATERIAL_SCALE`]); empty: C_P is not counted ([`Self::with_material`]).
    node_material: Vec<i128>,
    /// The cost's `min_material`, fixed point.
    min_material: i128,
    /// Rigid tiles of the graph: C_P's denominator.
    rigid_tiles: usize,
}

/// Material estimates are summed in fixed point (1/2^30 mm³), so that a piece's sum
/// is the same whatever the order of its merges and splits.
const MATERIAL_SCALE: f64 = (1u64 << 30) as f64;

fn fixed_material(mm3: f64) -> i128 {
    (mm3 * MATERIAL_SCALE).round() as i128
}

impl<'a> Simplifier<'a> {
    pub fn new(
        graph: &'a TileGraph,
        cuts: &'a GlobalCuts,
        matcher: Option<&'a dyn ShapeMatcher>,
        config: GrammarConfig,
    ) -> Result<Simplifier<'a>, GrammarError> {
        if graph.nodes.is_empty() {
            return Err(GrammarError::EmptyGraph);
        }
        // A NaN weight makes every cost NaN, and the search would keep an arbitrary
        // state as "best".
        let cost = &config.cost;
        for (name, value, ok, range) in [
            (
                "α_R (--alpha-r)",
                cost.alpha_r,
                cost.alpha_r.is_finite() && (0.0..=1000.0).contains(&cost.alpha_r),
                "a number from 0 to 1000",
            ),
            (
                "α_SA (--alpha-sa)",
                cost.alpha_sa,
                cost.alpha_sa.is_finite() && (0.0..=1.0).contains(&cost.alpha_sa),
                "a fraction from 0 to 1",
            ),
            (
                "α_P",
                cost.alpha_p,
                cost.alpha_p.is_finite() && (0.0..=1000.0).contains(&cost.alpha_p),
                "a number from 0 to 1000",
            ),
            (
                "the largest span collapsed (--collapse-spans)",
                config.operations.collapse_spans,
                config.operations.collapse_spans.is_finite()
                    && config.operations.collapse_spans >= 0.0,
                "a number of r, 0 or more",
            ),
            (
                "the least material of a rigid piece",
                cost.min_material,
                cost.min_material.is_finite() && cost.min_material >= 0.0,
                "a volume of 0 mm³ or more",
            ),
        ] {
            if !ok {
                return Err(GrammarError::BadWeight { name, value, range });
            }
        }
        if let Some(e) = cuts
            .planes
            .iter()
            .flat_map(|p| &p.crossing_edges)
            .find(|&&e| e as usize >= graph.edges.len())
        {
            return Err(GrammarError::CutsMismatch {
                cuts: *e as usize + 1,
                graph: graph.edges.len(),
            });
        }
        let classes = graph.connection_classes.len();
        let mut class_edges = vec![Vec::new(); classes];
        for (k, e) in graph.edges.iter().enumerate() {
            class_edges[e.class as usize].push(k as u32);
        }
        let mut class_kills = vec![Vec::new(); classes];
        for (p, plane) in cuts.planes.iter().enumerate() {
            for &e in &plane.crossing_edges {
                class_kills[graph.edges[e as usize].class as usize].push(p as u32);
            }
        }
        for kills in &mut class_kills {
            kills.sort_unstable();
            kills.dedup();
        }
        let ops = config.operations;
        let kind = |t: u32| graph.types[t as usize].kind;
        // The largest span a rigid tile may be collapsed with, mm (none without a
        // model's r).
        let span = match &graph.model {
            Some(m) if ops.collapse_spans > 0.0 => ops.collapse_spans * m.radius,
            _ => 0.0,
        };
        let mut eligible: Vec<u32> = (0..classes as u32)
            .filter(|&c| {
                let class = &graph.connection_classes[c as usize];
                let kinds = [kind(class.type_a), kind(class.type_b)];
                let with_slippable =
                    kinds.contains(&TileKind::Rigid) && kinds.iter().any(|&k| k != TileKind::Rigid);
                let allowed_kinds = kinds.iter().all(|&k| k == TileKind::Rigid)
                    || (ops.collapse_lines
                        && kinds.contains(&TileKind::Rigid)
                        && kinds.contains(&TileKind::OneSlippable))
                    || (with_slippable && spans_within(graph, &class_edges[c as usize], span));
                allowed_kinds
                    && (ops.merge_same_type || class.type_a != class.type_b)
                    && (ops.collapse_cycles || !has_cycle(graph, &class_edges[c as usize]))
                    && !class_edges[c as usize].is_empty()
            })
            .collect();
        eligible.sort_by_key(|&c| (std::cmp::Reverse(class_edges[c as usize].len()), c));
        let mut eligible_mask = vec![false; classes];
        let mut eligible_rank = vec![u32::MAX; classes];
        for (k, &c) in eligible.iter().enumerate() {
            eligible_mask[c as usize] = true;
            eligible_rank[c as usize] = k as u32;
        }
        let initial_rigid_types = graph.count_types(TileKind::Rigid);
        let min_material = fixed_material(config.cost.min_material);
        let total_area = match &graph.model {
            Some(m) if m.area > 0.0 => m.area,
            _ => graph.total_area(),
        };
        let box_thickness = match &graph.model {
            Some(m) => m.radius / 4.0,
            None => {
                let all = graph
                    .nodes
                    .iter()
                    .fold(graph.nodes[0].bounds, |b, n| BoundingBox {
                        min: b.min.min(n.bounds.min),
                        max: b.max.max(n.bounds.max),
                    });
                (all.diagonal() * 1e-3).max(1e-9)
            }
        };
        Ok(Simplifier {
            graph,
            cuts,
            config,
            matcher,
            shapes: GraphShapes::new(graph),
            registry: Mutex::new(ShapeRegistry::new(graph)),
            approx: Mutex::new(rustc_hash::FxHashMap::default()),
            corner_distances: Mutex::new(rustc_hash::FxHashMap::default()),
            class_edges,
            class_kills,
            eligible,
            eligible_mask,
            eligible_rank,
            initial_rigid_types,
            total_area,
            box_thickness,
            node_material: Vec::new(),
            min_material,
            rigid_tiles: graph
                .nodes
                .iter()
                .filter(|n| graph.types[n.tile_type as usize].kind == TileKind::Rigid)
                .count(),
        })
    }

    /// Count C_P from these per-node material estimates, mm³ (one per graph node:
    /// [`crate::tiles::material::node_material`]), when the cost's α_P is above 0.
    pub fn with_material(mut self, per_node: &[f64]) -> Result<Self, GrammarError> {
        if per_node.len() != self.graph.nodes.len() {
            return Err(GrammarError::MaterialMismatch {
                estimates: per_node.len(),
                nodes: self.graph.nodes.len(),
            });
        }
        if let Some((node, &v)) = per_node
            .iter()
            .enumerate()
            .find(|(_, v)| !(v.is_finite() && **v >= 0.0))
        {
            return Err(GrammarError::BadMaterial { node, value: v });
        }
        self.node_material = per_node.iter().map(|&v| fixed_material(v)).collect();
        Ok(self)
    }

    /// Whether C_P is counted.
    fn counts_printability(&self) -> bool {
        self.config.cost.alpha_p > 0.0 && !self.node_material.is_empty()
    }

    /// A node's material estimate, fixed point (0 without estimates).
    fn material_of(&self, node: u32) -> i128 {
        self.node_material.get(node as usize).copied().unwrap_or(0)
    }

    /// Is a rigid piece with this much material (fixed point) a crumb to C_P?
    fn is_crumb(&self, material: i128) -> bool {
        self.counts_printability() && material < self.min_material
    }

    /// A copy whose shape registry and match cache start as this one's are now and
    /// then grow on their own: a search thread works on a fork, so that what it
    /// finds (and so the representatives, areas and matches it counts) depends on
    /// its own moves only, never on how the threads were scheduled.
    pub fn fork(&self) -> Simplifier<'a> {
        Simplifier {
            graph: self.graph,
            cuts: self.cuts,
            config: self.config.clone(),
            matcher: self.matcher,
            shapes: self.shapes.clone(),
            registry: Mutex::new(self.registry.lock().expect("shape registry").clone()),
            approx: Mutex::new(self.approx.lock().expect("match cache").clone()),
            corner_distances: Mutex::new(
                self.corner_distances
                    .lock()
                    .expect("corner distances")
                    .clone(),
            ),
            class_edges: self.class_edges.clone(),
            class_kills: self.class_kills.clone(),
            eligible: self.eligible.clone(),
            eligible_mask: self.eligible_mask.clone(),
            eligible_rank: self.eligible_rank.clone(),
            initial_rigid_types: self.initial_rigid_types,
            total_area: self.total_area,
            box_thickness: self.box_thickness,
            node_material: self.node_material.clone(),
            min_material: self.min_material,
            rigid_tiles: self.rigid_tiles,
        }
    }

    /// Forget what this fork registered and matched since it was made from `base`
    /// (see [`Self::fork`]): the random search does this before every series, so
    /// that each series depends on its own moves alone, and the shapes of the
    /// large pieces of earlier series, never met again, do not pile up.
    pub fn reset_to(&self, base: &Simplifier) {
        *self.registry.lock().expect("shape registry") =
            base.registry.lock().expect("shape registry").clone();
        *self.approx.lock().expect("match cache") =
            base.approx.lock().expect("match cache").clone();
        *self.corner_distances.lock().expect("corner distances") = base
            .corner_distances
            .lock()
            .expect("corner distances")
            .clone();
    }

    /// Classes the search may collapse, most edges first.
    pub fn eligible_classes(&self) -> &[u32] {
        &self.eligible
    }

    /// Does the search count tile replacement for this shape? Merged shapes always;
    /// single tiles only on graphs with at most [`SINGLES_REPLACED_IN_SEARCH`] rigid
    /// types (every pair of them may be compared, and on real models that is far too
    /// many; there they are replaced on the best states at the end).
    fn replaced_in_search(&self, shape: u32) -> bool {
        shape as usize >= self.graph.types.len()
            || (self.initial_rigid_types <= SINGLES_REPLACED_IN_SEARCH
                && self.graph.types[shape as usize].kind == TileKind::Rigid)
    }

    pub fn eligible_rank(&self) -> &[u32] {
        &self.eligible_rank
    }

    pub fn is_eligible(&self, c: u32) -> bool {
        self.eligible_mask[c as usize]
    }

    /// Single tiles have their type's kind; merged nodes are rigid.
    fn shape_kind(&self, shape: u32) -> TileKind {
        self.graph
            .types
            .get(shape as usize)
            .map_or(TileKind::Rigid, |t| t.kind)
    }

    /// Area of one instance of a single tile's type (the registry's representative).
    fn single_area(&self, tile_type: u32) -> f64 {
        self.registry.lock().expect("shape registry").areas[tile_type as usize]
    }

    /// Shape id and instance area of a merged node whose key and set hash are known.
    fn shape_for(&self, members: &[u32], key: partition::ShapeKey, set_hash: u64) -> (u32, f64) {
        let mut registry = self.registry.lock().expect("shape registry");
        let shape = registry.shape_of_set(&self.shapes, members, key, set_hash);
        (shape, registry.areas[shape as usize])
    }

    /// Member count and instance area of a registered shape.
    fn shape_size(&self, shape: u32) -> (u32, f64) {
        let registry = self.registry.lock().expect("shape registry");
        (
            registry.representatives[shape as usize].len() as u32,
            registry.areas[shape as usize],
        )
    }

    /// Do two registered shapes agree approximately (Sec. 4.2.2; cached per pair)?
    /// Most pairs the search compares are ruled out by their corner distances
    /// (kept per shape) before the representatives are even copied.
    fn shapes_match(&self, s: u32, t: u32) -> bool {
        let Some(matcher) = self.matcher else {
            return false;
        };
        let registry = self.registry.lock().expect("shape registry");
        if let Some(tolerance) = matcher.corner_tolerance() {
            let mut known = self.corner_distances.lock().expect("corner distances");
            let mut of = |shape: u32| {
                known
                    .entry(shape)
                    .or_insert_with(|| {
                        std::sync::Arc::new(CornerDistances::of(
                            self.graph,
                            &registry.representatives[shape as usize],
                        ))
                    })
                    .clone()
            };
            let (da, db) = (of(s), of(t));
            if !da.could_land(&db, tolerance) {
                return false;
            }
        }
        let (a, b) = (
            registry.representatives[s as usize].clone(),
            registry.representatives[t as usize].clone(),
        );
        drop(registry);
        self.approx_match(s, &a, t, &b).is_some()
    }

    /// Alive planes when `collapsed` classes are collapsed.
    fn alive_planes(&self, collapsed: &[bool]) -> Vec<bool> {
        let mut alive = vec![true; self.cuts.planes.len()];
        for (c, &on) in collapsed.iter().enumerate() {
            if on {
                for &p in &self.class_kills[c] {
                    alive[p as usize] = false;
                }
            }
        }
        alive
    }

    fn cut_counts(&self, collapsed: &[bool]) -> (Vec<u32>, Vec<u32>) {
        let alive = self.cuts.alive_pairs(&self.alive_planes(collapsed));
        let counted = self.cuts.independent_pairs(&alive, self.config.min_period);
        (alive, counted)
    }

    pub fn n_cuts(&self, collapsed: &[bool]) -> usize {
        self.cut_counts(collapsed).1.len()
    }

    /// May class `c` be collapsed in state `collapsed` (with `n_cuts` there)? It must be
    /// eligible, not yet collapsed, merge something, and — the hard constraint — not
    /// take n_cuts below min(n_cuts now, n_target).
    pub fn legal(
        &self,
        collapsed: &mut [bool],
        sets: &mut crate::mesh::topology::UnionFind,
        c: u32,
        n_cuts: usize,
    ) -> bool {
        if collapsed[c as usize] {
            return false;
        }
        let merges = self.class_edges[c as usize].iter().any(|&e| {
            let edge = &self.graph.edges[e as usize];
            sets.find(edge.a) != sets.find(edge.b)
        });
        if !merges {
            return false;
        }
        self.keeps_cuts(collapsed, c, n_cuts)
    }

    /// The hard constraint alone.
    pub fn keeps_cuts(&self, collapsed: &mut [bool], c: u32, n_cuts: usize) -> bool {
        if self.class_kills[c as usize].is_empty() {
            return true;
        }
        let floor = n_cuts.min(self.config.cost.n_target);
        collapsed[c as usize] = true;
        let after = self.n_cuts(collapsed);
        collapsed[c as usize] = false;
        after >= floor
    }

    pub fn union_find(&self, collapsed: &[bool]) -> crate::mesh::topology::UnionFind {
        let mut sets = crate::mesh::topology::UnionFind::new(self.graph.nodes.len());
        for (c, &on) in collapsed.iter().enumerate() {
            if on {
                self.collapse_into(&mut sets, c as u32);
            }
        }
        sets
    }

    pub fn collapse_into(&self, sets: &mut crate::mesh::topology::UnionFind, c: u32) {
        for &e in &self.class_edges[c as usize] {
            let edge = &self.graph.edges[e as usize];
            sets.union(edge.a, edge.b);
        }
    }

    pub fn classes(&self) -> usize {
        self.graph.connection_classes.len()
    }

    /// The microtile graph itself: nothing collapsed, nothing replaced.
    pub fn evaluate_initial(&self) -> Simplified {
        self.evaluate_with(&vec![false; self.classes()], false)
    }

    /// The full decomposition of a state from its collapses alone (no tile
    /// replacement): what the search's incremental [`state::State`] keeps.
    pub fn evaluate_collapses(&self, collapsed: &[bool]) -> Simplified {
        self.evaluate_with(collapsed, false)
    }

    /// The full decomposition of a state.
    pub fn evaluate(&self, collapsed: &[bool]) -> Simplified {
        self.evaluate_with(collapsed, self.config.operations.replace)
    }

    fn evaluate_with(&self, collapsed: &[bool], replace: bool) -> Simplified {
        let graph = self.graph;
        let partition = Partition::new(graph, |class| collapsed[class as usize]);
        let (shapes, shape_area): (Vec<u32>, HashMap<u32, f64>) = {
            let mut registry = self.registry.lock().expect("shape registry");
            let shapes: Vec<u32> = partition
                .members
                .iter()
                .map(|m| registry.shape_of(&self.shapes, m))
                .collect();
            let areas = shapes
                .iter()
                .map(|&s| (s, registry.areas[s as usize]))
                .collect();
            (shapes, areas)
        };
        let kind_of = |members: &[u32]| -> TileKind {
            if members.len() == 1 {
                graph.types[graph.nodes[members[0] as usize].tile_type as usize].kind
            } else {
                TileKind::Rigid
            }
        };
        // Shapes present, in order of first appearance, with their instance counts.
        let mut order: Vec<u32> = Vec::new();
        let mut instances: HashMap<u32, usize> = HashMap::new();
        let mut example: HashMap<u32, usize> = HashMap::new();
        for (k, &s) in shapes.iter().enumerate() {
            let count = instances.entry(s).or_insert(0);
            if *count == 0 {
                order.push(s);
                example.insert(s, k);
            }
            *count += 1;
        }
        // Tile replacement: shapes by instance count; each joins the first earlier
        // target it matches approximately, else becomes a target.
        let mut target_of: HashMap<u32, (u32, Option<Deviation>)> = HashMap::new();
        let mut targets: Vec<u32> = Vec::new();
        let mut by_count = order.clone();
        by_count.sort_by_key(|s| (std::cmp::Reverse(instances[s]), example[s]));
        for &s in &by_count {
            let members = &partition.members[example[&s]];
            let kind = kind_of(members);
            let found = if replace && kind == TileKind::Rigid {
                targets.iter().copied().find_map(|t| {
                    let other = &partition.members[example[&t]];
                    if kind_of(other) != kind {
                        return None;
                    }
                    self.approx_match(s, members, t, other).map(|d| (t, d))
                })
            } else {
                None
            };
            match found {
                Some((t, d)) => {
                    target_of.insert(s, (t, Some(d)));
                }
                None => {
                    target_of.insert(s, (s, None));
                    targets.push(s);
                }
            }
        }
        // Types numbered by first appearance among the pieces.
        let mut type_of_target: HashMap<u32, u32> = HashMap::new();
        let mut types: Vec<PieceType> = Vec::new();
        let mut pieces: Vec<Piece> = Vec::with_capacity(partition.members.len());
        let mut deviation = Deviation::default();
        for (k, members) in partition.members.iter().enumerate() {
            let (target, _) = target_of[&shapes[k]];
            let next = types.len() as u32;
            let t = *type_of_target.entry(target).or_insert(next);
            if t == next {
                let rep = &partition.members[example[&target]];
                let kind = kind_of(rep);
                let label = if rep.len() == 1 {
                    graph.types[graph.nodes[rep[0] as usize].tile_type as usize]
                        .label
                        .clone()
                } else {
                    format!("G{}", types.len())
                };
                types.push(PieceType {
                    kind,
                    label,
                    instances: 0,
                    // One instance's area, the same for every instance (the shape
                    // registry's representative), as the search counts it.
                    area: shape_area[&target],
                    representative: rep.clone(),
                    replaced: Vec::new(),
                });
            }
            types[t as usize].instances += 1;
            let bounds =
                members
                    .iter()
                    .skip(1)
                    .fold(graph.nodes[members[0] as usize].bounds, |b, &m| {
                        BoundingBox {
                            min: b.min.min(graph.nodes[m as usize].bounds.min),
                            max: b.max.max(graph.nodes[m as usize].bounds.max),
                        }
                    });
            pieces.push(Piece {
                members: members.clone(),
                piece_type: t,
                area: members.iter().map(|&m| graph.nodes[m as usize].area).sum(),
                bounds,
            });
        }
        for &s in &order {
            if let (target, Some(d)) = target_of[&s] {
                let t = type_of_target[&target] as usize;
                types[t].replaced.push(Replacement {
                    example: partition.members[example[&s]].clone(),
                    instances: instances[&s],
                    deviation: d,
                });
                deviation.distance = deviation.distance.max(d.distance);
                deviation.unmatched_area = deviation.unmatched_area.max(d.unmatched_area);
            }
        }

        // Cost terms.
        let rigid_types = types.iter().filter(|t| t.kind == TileKind::Rigid).count();
        let redundancy = cost::redundancy(
            types
                .iter()
                .filter(|t| t.kind == TileKind::Rigid)
                .map(|t| t.area),
            self.total_area,
            self.config.cost.alpha_sa,
        );
        let complexity = cost::complexity(rigid_types, self.initial_rigid_types);
        let overlap = if self.config.cost.overlap {
            let boxes: Vec<BoundingBox> = pieces
                .iter()
                .map(|p| cost::padded(&p.bounds, self.box_thickness))
                .collect();
            let mut neighbours: Vec<(u32, u32)> = graph
                .edges
                .iter()
                .filter_map(|e| {
                    let (a, b) = (
                        partition.node_of_tile[e.a as usize],
                        partition.node_of_tile[e.b as usize],
                    );
                    (a != b).then_some((a.min(b), a.max(b)))
                })
                .collect();
            neighbours.sort_unstable();
            neighbours.dedup();
            cost::overlap(&boxes, &neighbours)
        } else {
            0.0
        };
        let (alive_pairs, counted_pairs) = self.cut_counts(collapsed);
        let n_cuts = counted_pairs.len();
        let crumbs = if self.counts_printability() {
            pieces
                .iter()
                .filter(|p| {
                    types[p.piece_type as usize].kind == TileKind::Rigid
                        && self.is_crumb(p.members.iter().map(|&m| self.material_of(m)).sum())
                })
                .count()
        } else {
            0
        };
        let cost = CostTerms::new(
            &self.config.cost,
            redundancy,
            complexity,
            overlap,
            cost::cut_term(self.config.cost.n_target, n_cuts),
            cost::printability(crumbs, self.rigid_tiles),
        );
        let rigid_pieces = pieces
            .iter()
            .filter(|p| types[p.piece_type as usize].kind == TileKind::Rigid)
            .count();
        Simplified {
            collapsed_classes: (0..collapsed.len() as u32)
                .filter(|&c| collapsed[c as usize])
                .collect(),
            summary: Summary {
                rigid_pieces,
                rigid_types,
                slippable_pieces: pieces.len() - rigid_pieces,
                slippable_types: types.len() - rigid_types,
                cost,
                alive_pairs: alive_pairs.len(),
                n_cuts,
            },
            pieces,
            types,
            alive_pairs,
            counted_pairs,
            deviation,
        }
    }

    fn approx_match(&self, s: u32, a: &[u32], t: u32, b: &[u32]) -> Option<Deviation> {
        let matcher = self.matcher?;
        let key = (s.min(t), s.max(t));
        if let Some(found) = self.approx.lock().expect("match cache").get(&key) {
            return *found;
        }
        // Cheap prefilter: same number of members, areas within the area fraction.
        let area =
            |m: &[u32]| -> f64 { m.iter().map(|&n| self.graph.nodes[n as usize].area).sum() };
        let (aa, ab) = (area(a), area(b));
        let result = if a.len() == b.len()
            && (aa - ab).abs() <= 0.1 * aa.max(ab)
            && matcher.corner_tolerance().is_none_or(|tolerance| {
                CornerDistances::of(self.graph, a)
                    .could_land(&CornerDistances::of(self.graph, b), tolerance)
            }) {
            matcher.matches(self.graph, a, b)
        } else {
            None
        };
        self.approx.lock().expect("match cache").insert(key, result);
        result
    }

    /// Classes whose collapse would grow every piece of `piece_type` by a neighbour
    /// it touches: a rigid tile, a line stretch, or a planar part that the type's
    /// pieces enclose (every neighbour of the part is in one of them, or planar
    /// itself: a window's recess walls and bottom, never the wall around it, which
    /// would make the piece the slab), and whose surface touches the piece's. A
    /// class that would also merge a planar part not so enclosed, or join one of
    /// the type's tiles to one it does not touch, is left out. Alive cut pairs are kept to the search's floor.
    /// Best first: the class whose neighbour tile touches the most tiles of one of
    /// the pieces (a line that joins two of its corners), then the one whose
    /// neighbour tile is the largest, as a stand-in for the face the two share (the kit stage's growth, issue 14: a window's corners
    /// grow along its frame into one window). Cycles and classes the search may not
    /// touch are allowed: a window's frame is a cycle, and the search's rules
    /// protect shape variations, which a crumb that cannot be printed has none of.
    pub fn growth_classes(&self, simplified: &Simplified, piece_type: u32) -> Vec<u32> {
        let graph = self.graph;
        let mut collapsed = self.collapsed_mask(&simplified.collapsed_classes);
        let mut piece_of = vec![usize::MAX; graph.nodes.len()];
        for (p, piece) in simplified.pieces.iter().enumerate() {
            for &m in &piece.members {
                piece_of[m as usize] = p;
            }
        }
        let of_type = |node: u32| {
            let p = piece_of[node as usize];
            p != usize::MAX && simplified.pieces[p].piece_type == piece_type
        };
        let planar = |node: u32| {
            graph.types[graph.nodes[node as usize].tile_type as usize].kind
                == TileKind::TwoSlippable
        };
        let mut enclosed = vec![true; graph.nodes.len()];
        for e in &graph.edges {
            for (part, other) in [(e.a, e.b), (e.b, e.a)] {
                if planar(part) && !planar(other) && !of_type(other) {
                    enclosed[part as usize] = false;
                }
            }
        }
        // Tiles whose surfaces touch: a graph edge only says that the two
        // r-neighbourhoods overlap, and the pieces' balls and cylinders (radius r/2)
        // of tiles that far apart do not meet, so a piece grown along it falls apart.
        let touch = graph.model.as_ref().map_or(1e-9, |m| m.epsilon.max(1e-9));
        let touching = |a: u32, b: u32| {
            let (p, q) = (
                &graph.nodes[a as usize].bounds,
                &graph.nodes[b as usize].bounds,
            );
            (p.min - q.max).max_element() <= touch && (q.min - p.max).max_element() <= touch
        };
        let mut best_area: HashMap<u32, f64> = HashMap::new();
        let mut joins: Vec<(u32, u32, usize)> = Vec::new();
        let mut refused: Vec<bool> = vec![false; self.classes()];
        for e in &graph.edges {
            let c = e.class as usize;
            if collapsed[c] || piece_of[e.a as usize] == piece_of[e.b as usize] {
                continue;
            }
            if [e.a, e.b]
                .iter()
                .any(|&n| planar(n) && !enclosed[n as usize])
                || ((of_type(e.a) || of_type(e.b)) && !touching(e.a, e.b))
            {
                refused[c] = true;
                continue;
            }
            for (inside, outside) in [(e.a, e.b), (e.b, e.a)] {
                if of_type(inside) && !of_type(outside) {
                    let area = best_area.entry(e.class).or_insert(0.0);
                    *area = area.max(graph.nodes[outside as usize].area);
                    joins.push((e.class, outside, piece_of[inside as usize]));
                }
            }
        }
        // How many of one piece's tiles each outside tile touches: a line between
        // two corners of a piece that falls apart joins its parts, and goes first.
        joins.sort_unstable();
        joins.dedup();
        let mut bridges: HashMap<(u32, usize), usize> = HashMap::new();
        for &(_, outside, piece) in &joins {
            *bridges.entry((outside, piece)).or_insert(0) += 1;
        }
        let mut most_bridged: HashMap<u32, usize> = HashMap::new();
        for &(class, outside, piece) in &joins {
            let b = most_bridged.entry(class).or_insert(0);
            *b = (*b).max(bridges[&(outside, piece)]);
        }
        let n_cuts = self.n_cuts(&collapsed);
        let mut classes: Vec<(u32, usize, f64)> = best_area
            .into_iter()
            .filter(|&(c, _)| !refused[c as usize] && self.keeps_cuts(&mut collapsed, c, n_cuts))
            .map(|(c, area)| (c, most_bridged.get(&c).copied().unwrap_or(0), area))
            .collect();
        classes.sort_by(|a, b| b.1.cmp(&a.1).then(b.2.total_cmp(&a.2)).then(a.0.cmp(&b.0)));
        classes.into_iter().map(|(c, _, _)| c).collect()
    }

    /// `simplified` with `more` classes collapsed too, evaluated in full.
    pub fn grown(&self, simplified: &Simplified, more: &[u32]) -> Simplified {
        let mut collapsed = self.collapsed_mask(&simplified.collapsed_classes);
        for &c in more {
            collapsed[c as usize] = true;
        }
        self.evaluate(&collapsed)
    }

    /// One flag per class: is it among `classes`?
    fn collapsed_mask(&self, classes: &[u32]) -> Vec<bool> {
        let mut collapsed = vec![false; self.classes()];
        for &c in classes {
            collapsed[c as usize] = true;
        }
        collapsed
    }

    /// Run the configured search from the initial graph.
    pub fn run(&self) -> Grammar {
        search::run(self, &|_| {})
    }

    /// [`Self::run`], calling `progress` a few times a second from the search.
    pub fn run_with_progress(&self, progress: &(dyn Fn(&SearchProgress) + Sync)) -> Grammar {
        search::run(self, progress)
    }
}

/// Whether every slippable tile on the edges of a class is a span no larger than
/// `span` mm (its box's diagonal): [`Operations::collapse_spans`].
fn spans_within(graph: &TileGraph, edges: &[u32], span: f64) -> bool {
    span > 0.0
        && edges.iter().all(|&e| {
            let edge = &graph.edges[e as usize];
            [edge.a, edge.b].iter().all(|&n| {
                let node = &graph.nodes[n as usize];
                graph.types[node.tile_type as usize].kind == TileKind::Rigid
                    || node.bounds.diagonal() <= span
            })
        })
}

/// Do the edges of one class, on their own, contain a cycle?
fn has_cycle(graph: &TileGraph, edges: &[u32]) -> bool {
    let mut sets = crate::mesh::topology::UnionFind::new(graph.nodes.len());
    edges.iter().any(|&e| {
        let edge = &graph.edges[e as usize];
        let (a, b) = (sets.find(edge.a), sets.find(edge.b));
        if a == b {
            true
        } else {
            sets.union(a, b);
            false
        }
    })
}
