//! Incremental evaluation of one search state (paper Sec. 4.3; DESIGN.md "Search":
//! "incremental cost updates").
//!
//! A state is a set of collapsed connection classes. [`Simplifier::evaluate`] builds
//! its whole decomposition from scratch, which costs the size of the graph; the
//! search instead keeps one [`State`] and changes it one class at a time. Collapsing
//! a class merges only the pieces its edges join (smaller into larger), and undoing
//! one splits only the pieces that held its edges, searching from the edges' ends
//! so that a split costs about the size of the parts it cuts off; where a piece
//! keeps its box, its other neighbours are not visited. So a move costs the size of
//! what it changes, not the size of the graph. A move that is tried and thrown away
//! need not be undone: [`State::restore`] copies back what it changed from a copy
//! of the state before it (trial moves). Kept up to date
//! per piece: members, shape (looked up once per new piece, [`ShapeKey`] updated as
//! pieces merge), padded box and its C_O term; per class: how many of its edges still
//! join two pieces (a class with none cannot merge anything); per cut plane: how many
//! collapsed classes kill it, with n_cuts cached per set of dead planes.
//!
//! The cost it gives is the paper's Eq. 6. Tile replacement (Sec. 4.2.2) is counted
//! among merged shapes (the paper matches tiles "after merging them"), and among
//! single tiles too when the graph has few rigid types: a shape that appears is
//! compared with the present ones of its member count, once per pair, where one of
//! the two has two or more instances; the greedy of [`super::Simplifier::evaluate`]
//! then runs over the few shapes with a match. On graphs with many rigid types single
//! tiles are replaced at the end, on the best states (`search.rs`).

use std::collections::BTreeSet;

use rustc_hash::FxHashMap;

use super::Simplifier;
use super::cost::{self, CostTerms};
use super::partition::{ShapeKey, mix};
use crate::mesh::BoundingBox;
use crate::tiles::TileKind;

/// C_O terms are summed in fixed point, so that the sum does not drift over millions
/// of updates and equal states give equal costs whatever the path to them.
const TERM_SCALE: f64 = (1u64 << 40) as f64;

struct Piece {
    /// Tile-graph nodes, ascending.
    members: Vec<u32>,
    key: ShapeKey,
    shape: u32,
    /// Area of one instance of its shape, fixed point.
    shape_area: i128,
    /// Sum of the members' hashes: identifies the member set.
    member_hash: u64,
    /// Union of the members' boxes, and that padded to the piece thickness.
    raw: BoundingBox,
    bounds: BoundingBox,
    volume: f64,
    /// Σ of its members' material estimates, fixed point (C_P).
    material: i128,
    /// Neighbouring pieces and the number of graph edges to each.
    neighbours: FxHashMap<u32, u32>,
    /// Σ over its neighbours of the volume its box shares with theirs, fixed point.
    overlap: i128,
    /// Its C_O term (mean overlap ratio with its neighbours), fixed point.
    term: i64,
}

impl Clone for Piece {
    fn clone(&self) -> Piece {
        Piece {
            members: self.members.clone(),
            key: self.key,
            shape: self.shape,
            shape_area: self.shape_area,
            member_hash: self.member_hash,
            raw: self.raw,
            bounds: self.bounds,
            volume: self.volume,
            material: self.material,
            neighbours: self.neighbours.clone(),
            overlap: self.overlap,
            term: self.term,
        }
    }

    /// Keeps the allocations: [`State::restore`] copies many pieces back.
    fn clone_from(&mut self, source: &Piece) {
        self.members.clone_from(&source.members);
        self.key = source.key;
        self.shape = source.shape;
        self.shape_area = source.shape_area;
        self.member_hash = source.member_hash;
        self.raw = source.raw;
        self.bounds = source.bounds;
        self.volume = source.volume;
        self.material = source.material;
        self.neighbours.clone_from(&source.neighbours);
        self.overlap = source.overlap;
        self.term = source.term;
    }
}

impl Piece {
    /// Take in the members of `taken` (merged into this piece): its members, the
    /// joined key, the member hash, and the merged box, raw and padded.
    fn absorb(&mut self, taken: &Piece, key: ShapeKey, raw: BoundingBox, bounds: BoundingBox) {
        self.members = merge_sorted(&self.members, &taken.members);
        self.key = key;
        self.member_hash = self.member_hash.wrapping_add(taken.member_hash);
        self.raw = raw;
        self.bounds = bounds;
        self.volume = cost::volume(&bounds);
        self.material += taken.material;
    }
}

/// The decomposition of one set of collapsed classes, kept up to date move by move.
#[derive(Clone)]
pub struct State<'s, 'a> {
    simplifier: &'s Simplifier<'a>,
    collapsed: Vec<bool>,
    piece_of: Vec<u32>,
    /// Piece slots; `None` for free ones.
    pieces: Vec<Option<Piece>>,
    free: Vec<u32>,
    live: usize,
    /// Per class: edges whose ends are in different pieces.
    crossing: Vec<u32>,
    /// Eligible, uncollapsed classes with crossing edges, and each one's place there.
    mergeable: Vec<u32>,
    place: Vec<u32>,
    /// Collapsed classes, and each one's place there.
    collapsed_list: Vec<u32>,
    collapsed_place: Vec<u32>,
    /// Present shapes and their piece counts.
    shape_count: FxHashMap<u32, u32>,
    rigid_shapes: usize,
    /// Σ area of one instance per rigid shape, fixed point.
    rigid_area: i128,
    rigid_pieces: usize,
    /// Rigid pieces whose material is below the rule's least (C_P).
    crumbs: usize,
    term_sum: i64,
    signature: u64,
    /// Per plane: collapsed classes that kill it; the dead planes' hash; n_cuts.
    plane_kills: Vec<u32>,
    /// Tile replacement among merged shapes (when it is on): see [`Replacement`].
    replacement: Option<Replacement>,
    /// Scratch for splits: the side of each node in [`Self::cut_off_side`] (0
    /// between calls) and the part it was cut off into ([`UNLABELLED`] between calls).
    side: Vec<u8>,
    label: Vec<u32>,
    dead_hash: u64,
    n_cuts: usize,
    cut_cache: FxHashMap<u64, usize>,
    /// Trial moves ([`Self::start_trials`], [`Self::restore`]): the piece slots
    /// changed since the state last equalled its pristine copy, each once.
    journaling: bool,
    /// C_O not kept ([`Self::defer_overlap`]): pieces keep no neighbour maps, shared
    /// volumes or terms, so a merge costs its members' edges only.
    overlap_deferred: bool,
    journal: Vec<u32>,
    journaled: Vec<bool>,
    /// Also noted while journaling: classes whose entries in the per-class arrays
    /// changed, positions in `mergeable` written or emptied, nodes that changed
    /// piece (repeats allowed: restoring one twice does no harm).
    class_log: Vec<u32>,
    mergeable_log: Vec<u32>,
    node_log: Vec<u32>,
    /// Pieces of which only the overlap, term, shape or shape area changed (a
    /// neighbour's shared volume and term, mostly): restored without copying their
    /// maps.
    figures_log: Vec<u32>,
}

const NOT_MERGEABLE: u32 = u32::MAX;

/// The search over the part known to hold a split's representative end: the nodes
/// found so far (marked in [`State::side`]) and how many of them were expanded.
struct KnownSearch {
    nodes: Vec<u32>,
    head: usize,
}

/// A node in no part cut off during the current split.
const UNLABELLED: u32 = u32::MAX;

/// Areas are summed in fixed point too (mm² × 2^40).
const AREA_SCALE: f64 = (1u64 << 40) as f64;

fn fixed_area(area: f64) -> i128 {
    (area * AREA_SCALE).round() as i128
}

impl<'s, 'a> State<'s, 'a> {
    /// Look shapes up in `simplifier` from now on: a fork of the one this state was
    /// built with ([`Simplifier::fork`]), made when this state's shapes were all in
    /// the registry already, so their ids mean the same there.
    pub fn rebind(&mut self, simplifier: &'s Simplifier<'a>) {
        self.simplifier = simplifier;
    }

    /// Nothing collapsed: every tile its own piece.
    pub fn initial(simplifier: &'s Simplifier<'a>) -> State<'s, 'a> {
        let graph = simplifier.graph;
        let classes = simplifier.classes();
        let nodes = graph.nodes.len();
        let mut state = State {
            simplifier,
            collapsed: vec![false; classes],
            piece_of: (0..nodes as u32).collect(),
            pieces: Vec::with_capacity(nodes),
            free: Vec::new(),
            live: nodes,
            crossing: vec![0; classes],
            mergeable: Vec::new(),
            place: vec![NOT_MERGEABLE; classes],
            collapsed_list: Vec::new(),
            collapsed_place: vec![NOT_MERGEABLE; classes],
            shape_count: FxHashMap::default(),
            rigid_shapes: 0,
            rigid_area: 0,
            rigid_pieces: 0,
            crumbs: 0,
            term_sum: 0,
            signature: 0,
            plane_kills: vec![0; simplifier.cuts.planes.len()],
            replacement: (simplifier.matcher.is_some() && simplifier.config.operations.replace)
                .then(Replacement::default),
            side: vec![0; nodes],
            label: vec![UNLABELLED; nodes],
            dead_hash: 0,
            n_cuts: 0,
            cut_cache: FxHashMap::default(),
            journaling: false,
            overlap_deferred: false,
            journal: Vec::new(),
            journaled: Vec::new(),
            class_log: Vec::new(),
            mergeable_log: Vec::new(),
            node_log: Vec::new(),
            figures_log: Vec::new(),
        };
        for (n, node) in graph.nodes.iter().enumerate() {
            let mut key = ShapeKey::default();
            key.add_member(node.tile_type);
            let bounds = cost::padded(&node.bounds, simplifier.box_thickness);
            state.pieces.push(Some(Piece {
                members: vec![n as u32],
                key,
                shape: node.tile_type,
                shape_area: fixed_area(simplifier.single_area(node.tile_type)),
                member_hash: node_hash(n as u32),
                volume: cost::volume(&bounds),
                material: simplifier.material_of(n as u32),
                raw: node.bounds,
                bounds,
                neighbours: FxHashMap::default(),
                overlap: 0,
                term: 0,
            }));
        }
        for e in &graph.edges {
            if e.a != e.b {
                state.crossing[e.class as usize] += 1;
                for (x, y) in [(e.a, e.b), (e.b, e.a)] {
                    *state.piece_mut(x).neighbours.entry(y).or_insert(0) += 1;
                }
            }
        }
        for p in 0..nodes as u32 {
            state.enter(p);
            let piece = state.piece(p);
            let overlap: i128 = piece
                .neighbours
                .keys()
                .map(|&q| shared_volume(&piece.bounds, &state.piece(q).bounds))
                .sum();
            state.piece_mut(p).overlap = overlap;
            state.set_term(p);
        }
        for &c in simplifier.eligible_classes() {
            if state.crossing[c as usize] > 0 {
                state.set_mergeable(c, true);
            }
        }
        state.n_cuts = simplifier.n_cuts(&state.collapsed);
        state.cut_cache.insert(0, state.n_cuts);
        state.sync_replacement();
        state
    }

    fn piece(&self, p: u32) -> &Piece {
        self.pieces[p as usize].as_ref().expect("a live piece")
    }

    fn piece_mut(&mut self, p: u32) -> &mut Piece {
        self.log_slot(p);
        self.pieces[p as usize].as_mut().expect("a live piece")
    }

    /// Piece `p`, of which only its overlap, term, shape or shape area will change.
    fn piece_figures_mut(&mut self, p: u32) -> &mut Piece {
        if self.journaling {
            self.figures_log.push(p);
        }
        self.pieces[p as usize].as_mut().expect("a live piece")
    }

    /// Note that slot `p` changes (when trial moves are on).
    fn log_slot(&mut self, p: u32) {
        if !self.journaling {
            return;
        }
        let p = p as usize;
        if p >= self.journaled.len() {
            self.journaled.resize(p + 1, false);
        }
        if !self.journaled[p] {
            self.journaled[p] = true;
            self.journal.push(p as u32);
        }
    }

    fn log_class(&mut self, c: u32) {
        if self.journaling {
            self.class_log.push(c);
        }
    }

    fn log_node(&mut self, n: u32) {
        if self.journaling {
            self.node_log.push(n);
        }
    }

    fn log_mergeable_position(&mut self, i: usize) {
        if self.journaling {
            self.mergeable_log.push(i as u32);
        }
    }

    /// From now on, note what moves change, so that [`Self::restore`] can bring the
    /// state back to `self` as it is now (its pristine copy) at the cost of what
    /// changed: cheaper than undoing a move, which splits what it merged.
    pub fn start_trials(&mut self) {
        debug_assert!(!self.overlap_deferred, "trial moves with C_O deferred");
        self.journaling = true;
        self.journal.clear();
        self.journaled.clear();
        self.journaled.resize(self.pieces.len(), false);
    }

    /// The moves since [`Self::start_trials`] (or the last commit or restore) are
    /// kept: the caller has made the same moves on the pristine copy, so the two
    /// are equal again.
    pub fn commit(&mut self) {
        for p in std::mem::take(&mut self.journal) {
            self.journaled[p as usize] = false;
        }
        self.class_log.clear();
        self.mergeable_log.clear();
        self.node_log.clear();
        self.figures_log.clear();
    }

    /// Make the state equal to `pristine`, a copy that equals this state as it was
    /// at the last [`Self::start_trials`], [`Self::commit`] or restore: the changed
    /// pieces, classes and nodes are copied back from it.
    pub fn restore(&mut self, pristine: &State<'s, 'a>) {
        debug_assert!(self.journaling, "restore without start_trials");
        for &p in &self.figures_log {
            if let (Some(Some(piece)), Some(Some(before))) = (
                self.pieces.get_mut(p as usize),
                pristine.pieces.get(p as usize),
            ) {
                piece.overlap = before.overlap;
                piece.term = before.term;
                piece.shape = before.shape;
                piece.shape_area = before.shape_area;
            }
        }
        self.figures_log.clear();
        for p in std::mem::take(&mut self.journal) {
            let p = p as usize;
            self.journaled[p] = false;
            if p < pristine.pieces.len() {
                self.pieces[p].clone_from(&pristine.pieces[p]);
            }
        }
        self.pieces.truncate(pristine.pieces.len());
        // Per class, per node and in `mergeable`, only what was noted (on the
        // largest graphs a whole copy of these is a megabyte per trial).
        for &c in &self.class_log {
            let c = c as usize;
            self.collapsed[c] = pristine.collapsed[c];
            self.collapsed_place[c] = pristine.collapsed_place[c];
            self.crossing[c] = pristine.crossing[c];
            self.place[c] = pristine.place[c];
        }
        self.class_log.clear();
        self.mergeable.resize(pristine.mergeable.len(), 0);
        for &i in &self.mergeable_log {
            if let Some(&c) = pristine.mergeable.get(i as usize) {
                self.mergeable[i as usize] = c;
            }
        }
        self.mergeable_log.clear();
        for &n in &self.node_log {
            self.piece_of[n as usize] = pristine.piece_of[n as usize];
        }
        self.node_log.clear();
        self.free.clone_from(&pristine.free);
        self.live = pristine.live;
        self.collapsed_list.clone_from(&pristine.collapsed_list);
        self.shape_count.clone_from(&pristine.shape_count);
        self.rigid_shapes = pristine.rigid_shapes;
        self.rigid_area = pristine.rigid_area;
        self.rigid_pieces = pristine.rigid_pieces;
        self.crumbs = pristine.crumbs;
        self.term_sum = pristine.term_sum;
        self.signature = pristine.signature;
        self.plane_kills.clone_from(&pristine.plane_kills);
        self.replacement.clone_from(&pristine.replacement);
        self.dead_hash = pristine.dead_hash;
        self.n_cuts = pristine.n_cuts;
        debug_assert!(
            self.collapsed == pristine.collapsed
                && self.collapsed_place == pristine.collapsed_place
                && self.crossing == pristine.crossing
                && self.place == pristine.place
                && self.mergeable == pristine.mergeable
                && self.piece_of == pristine.piece_of,
            "a restored state differs from its copy"
        );
    }

    pub fn is_collapsed(&self, c: u32) -> bool {
        self.collapsed[c as usize]
    }

    pub fn collapsed(&self) -> &[bool] {
        &self.collapsed
    }

    /// The collapsed classes, ascending.
    pub fn collapsed_classes(&self) -> Vec<u32> {
        let mut classes = self.collapsed_list.clone();
        classes.sort_unstable();
        classes
    }

    pub fn n_cuts(&self) -> usize {
        self.n_cuts
    }

    /// Identifies the partition (equal partitions, equal signatures).
    pub fn signature(&self) -> u64 {
        self.signature
    }

    /// Eligible classes that would merge something now (cut constraint not checked).
    pub fn mergeable(&self) -> &[u32] {
        &self.mergeable
    }

    pub fn mergeable_contains(&self, c: u32) -> bool {
        self.place[c as usize] != NOT_MERGEABLE
    }

    /// Classes a move can toggle now: the mergeable ones, then the collapsed ones
    /// (cut constraint not checked).
    pub fn movable_count(&self) -> usize {
        self.mergeable.len() + self.collapsed_list.len()
    }

    pub fn movable(&self, i: usize) -> u32 {
        if i < self.mergeable.len() {
            self.mergeable[i]
        } else {
            self.collapsed_list[i - self.mergeable.len()]
        }
    }

    /// Swap two entries of [`Self::mergeable`] (the random search parks refused
    /// classes at its end).
    pub fn swap_mergeable(&mut self, i: usize, j: usize) {
        self.log_mergeable_position(i);
        self.log_mergeable_position(j);
        self.log_class(self.mergeable[i]);
        self.log_class(self.mergeable[j]);
        self.mergeable.swap(i, j);
        self.place[self.mergeable[i] as usize] = i as u32;
        self.place[self.mergeable[j] as usize] = j as u32;
    }

    fn set_mergeable(&mut self, c: u32, on: bool) {
        let at = self.place[c as usize];
        if on && at == NOT_MERGEABLE {
            self.log_class(c);
            self.log_mergeable_position(self.mergeable.len());
            self.place[c as usize] = self.mergeable.len() as u32;
            self.mergeable.push(c);
        } else if !on && at != NOT_MERGEABLE {
            let last = *self.mergeable.last().expect("non-empty");
            self.log_class(c);
            self.log_class(last);
            self.log_mergeable_position(at as usize);
            self.log_mergeable_position(self.mergeable.len() - 1);
            self.mergeable.swap_remove(at as usize);
            if last != c {
                self.place[last as usize] = at;
            }
            self.place[c as usize] = NOT_MERGEABLE;
        }
    }

    fn update_mergeable(&mut self, c: u32) {
        let on = self.simplifier.is_eligible(c)
            && !self.collapsed[c as usize]
            && self.crossing[c as usize] > 0;
        self.set_mergeable(c, on);
    }

    /// n_cuts if the planes in `kills` had `delta` more collapsed classes killing them.
    fn n_cuts_after(&mut self, c: u32, delta: i32) -> usize {
        let kills = &self.simplifier.class_kills[c as usize];
        let mut hash = self.dead_hash;
        for &p in kills {
            let now = self.plane_kills[p as usize];
            let after = (now as i64 + delta as i64) as u32;
            if (now == 0) != (after == 0) {
                hash ^= plane_hash(p);
            }
        }
        if hash == self.dead_hash {
            return self.n_cuts;
        }
        if let Some(&n) = self.cut_cache.get(&hash) {
            return n;
        }
        let mut collapsed_alive = vec![true; self.plane_kills.len()];
        for (p, &k) in self.plane_kills.iter().enumerate() {
            collapsed_alive[p] = k == 0;
        }
        for &p in kills {
            let after = (self.plane_kills[p as usize] as i64 + delta as i64) as u32;
            collapsed_alive[p as usize] = after == 0;
        }
        let cuts = self.simplifier.cuts;
        let n = cuts
            .independent_pairs(
                &cuts.alive_pairs(&collapsed_alive),
                self.simplifier.config.min_period,
            )
            .len();
        self.cut_cache.insert(hash, n);
        n
    }

    /// Collapsing `c` keeps the hard constraint (n_cuts ≥ min(now, n_target)).
    pub fn add_keeps_cuts(&mut self, c: u32) -> bool {
        if self.simplifier.class_kills[c as usize].is_empty() {
            return true;
        }
        let floor = self.n_cuts.min(self.simplifier.config.cost.n_target);
        self.n_cuts_after(c, 1) >= floor
    }

    /// May `c` be collapsed now: eligible, merges something, keeps the cuts.
    pub fn can_add(&mut self, c: u32) -> bool {
        self.place[c as usize] != NOT_MERGEABLE && self.add_keeps_cuts(c)
    }

    /// May collapsed `c` be undone now (the count is checked, as for a collapse)?
    pub fn can_remove(&mut self, c: u32) -> bool {
        if !self.collapsed[c as usize] {
            return false;
        }
        if self.simplifier.class_kills[c as usize].is_empty() {
            return true;
        }
        let floor = self.n_cuts.min(self.simplifier.config.cost.n_target);
        self.n_cuts_after(c, -1) >= floor
    }

    fn set_kills(&mut self, c: u32, delta: i32) {
        let after = self.n_cuts_after(c, delta);
        let simplifier = self.simplifier;
        for &p in &simplifier.class_kills[c as usize] {
            let now = self.plane_kills[p as usize];
            let next = (now as i64 + delta as i64) as u32;
            if (now == 0) != (next == 0) {
                self.dead_hash ^= plane_hash(p);
            }
            self.plane_kills[p as usize] = next;
        }
        self.n_cuts = after;
    }

    /// Toggle class `c` (legality is the caller's: see `can_add`, `can_remove`).
    pub fn toggle(&mut self, c: u32) {
        if self.collapsed[c as usize] {
            self.remove(c)
        } else {
            self.add(c)
        }
    }

    /// Collapse class `c`: merge the pieces its edges join.
    pub fn add(&mut self, c: u32) {
        debug_assert!(!self.collapsed[c as usize]);
        self.set_kills(c, 1);
        self.log_class(c);
        self.collapsed[c as usize] = true;
        self.collapsed_place[c as usize] = self.collapsed_list.len() as u32;
        self.collapsed_list.push(c);
        self.set_mergeable(c, false);
        let simplifier = self.simplifier;
        let mut touched: Vec<u32> = Vec::new();
        for &e in &simplifier.class_edges[c as usize] {
            let edge = &simplifier.graph.edges[e as usize];
            let (pa, pb) = (
                self.piece_of[edge.a as usize],
                self.piece_of[edge.b as usize],
            );
            if pa != pb {
                touched.push(self.merge(pa, pb));
            }
        }
        touched.retain(|&p| self.pieces[p as usize].is_some());
        touched.sort_unstable();
        touched.dedup();
        self.settle(&touched);
        self.sync_replacement();
    }

    /// Undo the collapse of class `c`: split the pieces that held its edges.
    pub fn remove(&mut self, c: u32) {
        debug_assert!(self.collapsed[c as usize]);
        // A split rebuilds its parts' neighbour maps from the piece's.
        if self.overlap_deferred {
            self.track_overlap();
        }
        self.set_kills(c, -1);
        self.log_class(c);
        self.collapsed[c as usize] = false;
        let at = self.collapsed_place[c as usize] as usize;
        let last = *self.collapsed_list.last().expect("a collapsed class");
        self.log_class(last);
        self.collapsed_list.swap_remove(at);
        if last != c {
            self.collapsed_place[last as usize] = at as u32;
        }
        self.collapsed_place[c as usize] = NOT_MERGEABLE;
        let mut touched = self.split_class(c);
        self.update_mergeable(c);
        touched.sort_unstable();
        touched.dedup();
        self.settle(&touched);
        self.sync_replacement();
    }

    /// Bring the replacement links up to date with the shapes whose counts changed in
    /// this move: a merged shape that appears is compared (approximately, cached per
    /// pair) with the present merged shapes of its member count when one of the two
    /// has at least two instances, and so is one that reaches two instances.
    fn sync_replacement(&mut self) {
        let Some(mut r) = self.replacement.take() else {
            return;
        };
        let mut dirty = std::mem::take(&mut r.dirty);
        dirty.sort_unstable();
        dirty.dedup();
        // Whether what the replacement removes may have changed: a linked shape's
        // count or first piece, or the links.
        let mut changed = false;
        for s in dirty {
            changed |= r.links.contains_key(&s);
            let now = self.shape_count.get(&s).copied().unwrap_or(0);
            let before = r.present.get(&s).map_or(0, |p| p.count);
            if now == before {
                continue;
            }
            if now == 0 {
                let gone = r.present.remove(&s).expect("a present shape");
                if let Some(list) = r.bucket.get_mut(&gone.members) {
                    list.retain(|&t| t != s);
                }
                for t in r.links.remove(&s).unwrap_or_default() {
                    if let Some(list) = r.links.get_mut(&t) {
                        list.retain(|&u| u != s);
                    }
                }
                continue;
            }
            if before == 0 {
                let (members, area) = self.simplifier.shape_size(s);
                r.present.insert(
                    s,
                    Present {
                        count: now,
                        members,
                        area,
                    },
                );
                r.bucket.entry(members).or_default().push(s);
            } else {
                r.present.get_mut(&s).expect("a present shape").count = now;
            }
            // New pairs to compare: on appearing, or on reaching two instances.
            if before == 0 || (before < 2 && now >= 2) {
                let me = r.present[&s];
                let others: Vec<u32> = r.bucket[&me.members]
                    .iter()
                    .copied()
                    .filter(|&t| t != s)
                    .filter(|&t| now >= 2 || r.present[&t].count >= 2)
                    .filter(|&t| !r.links.get(&s).is_some_and(|l| l.contains(&t)))
                    .collect();
                for t in others {
                    let other = r.present[&t];
                    let (aa, ab) = (me.area, other.area);
                    if (aa - ab).abs() > 0.1 * aa.max(ab) {
                        continue;
                    }
                    if self.simplifier.shapes_match(s, t) {
                        r.links.entry(s).or_default().push(t);
                        r.links.entry(t).or_default().push(s);
                        changed = true;
                    }
                }
            }
        }
        if changed {
            r.removed = removed_by(&r);
        }
        self.replacement = Some(r);
    }

    /// Rigid types and Σ instance area that tile replacement among the present merged
    /// shapes removes: shapes by instance count (then first piece), each joining the
    /// first earlier target it matches, as [`Simplifier::evaluate`] does.
    fn replaced(&self) -> (usize, f64) {
        self.replacement.as_ref().map_or((0, 0.0), |r| r.removed)
    }

    /// What [`Self::enter`] and [`Self::leave`] count of piece `p`: its shape, the
    /// shape's instance area, its member hash and its first member.
    fn counted_figures(&self, p: u32) -> (u32, i128, u64, u32) {
        let piece = self.piece(p);
        (
            piece.shape,
            piece.shape_area,
            piece.member_hash,
            piece.members[0],
        )
    }

    /// Take piece `p` out of the shape counts and the sums (before it changes).
    fn leave(&mut self, p: u32) {
        let (shape, area, hash, first) = self.counted_figures(p);
        let rigid = self.simplifier.shape_kind(shape) == TileKind::Rigid;
        let count = self.shape_count.get_mut(&shape).expect("a counted shape");
        *count -= 1;
        if *count == 0 {
            self.shape_count.remove(&shape);
            if rigid {
                self.rigid_shapes -= 1;
                self.rigid_area -= area;
            }
        }
        if rigid {
            self.rigid_pieces -= 1;
            if self.simplifier.is_crumb(self.piece(p).material) {
                self.crumbs -= 1;
            }
        }
        if let Some(r) = self
            .replacement
            .as_mut()
            .filter(|_| self.simplifier.replaced_in_search(shape))
        {
            let set = r.first_members.get_mut(&shape).expect("a tracked shape");
            set.remove(&first);
            if set.is_empty() {
                r.first_members.remove(&shape);
            }
            r.dirty.push(shape);
        }
        self.signature = self.signature.wrapping_sub(mix(hash));
    }

    /// Count piece `p` in (after it changed).
    fn enter(&mut self, p: u32) {
        let (shape, area, hash, first) = self.counted_figures(p);
        let rigid = self.simplifier.shape_kind(shape) == TileKind::Rigid;
        let count = self.shape_count.entry(shape).or_insert(0);
        *count += 1;
        if *count == 1 && rigid {
            self.rigid_shapes += 1;
            self.rigid_area += area;
        }
        if rigid {
            self.rigid_pieces += 1;
            if self.simplifier.is_crumb(self.piece(p).material) {
                self.crumbs += 1;
            }
        }
        if let Some(r) = self
            .replacement
            .as_mut()
            .filter(|_| self.simplifier.replaced_in_search(shape))
        {
            r.first_members.entry(shape).or_default().insert(first);
            r.dirty.push(shape);
        }
        self.signature = self.signature.wrapping_add(mix(hash));
    }

    /// Merge pieces `a` and `b` (the smaller into the larger); returns the survivor.
    /// Its shape is settled later, once per move; the C_O sums are kept here: each
    /// neighbour's shared volume loses the two old boxes and gains the new one.
    fn merge(&mut self, a: u32, b: u32) -> u32 {
        let (big, small) = if self.piece(a).members.len() >= self.piece(b).members.len() {
            (a, b)
        } else {
            (b, a)
        };
        self.leave(big);
        self.leave(small);
        self.log_slot(small);
        let taken = self.pieces[small as usize].take().expect("a live piece");
        self.term_sum -= taken.term;
        self.free.push(small);
        self.live -= 1;
        let simplifier = self.simplifier;
        let adjacency = &simplifier.shapes.adjacency;
        // Edges between the two become internal.
        let mut joined_key = self.piece(big).key.joined(taken.key);
        for &m in &taken.members {
            for &(n, class) in &adjacency[m as usize] {
                if self.piece_of[n as usize] == big {
                    self.log_class(class);
                    self.crossing[class as usize] -= 1;
                    joined_key.add_edge(class);
                    if self.crossing[class as usize] == 0 {
                        self.set_mergeable(class, false);
                    }
                }
            }
        }
        for &m in &taken.members {
            self.log_node(m);
            self.piece_of[m as usize] = big;
        }
        let old_bounds = self.piece(big).bounds;
        let old_raw = self.piece(big).raw;
        let raw = BoundingBox {
            min: old_raw.min.min(taken.raw.min),
            max: old_raw.max.max(taken.raw.max),
        };
        let bounds = cost::padded(&raw, simplifier.box_thickness);
        if self.overlap_deferred {
            self.piece_mut(big).absorb(&taken, joined_key, raw, bounds);
            self.enter(big);
            return big;
        }
        // Where the big piece's box does not grow (a small piece merged into a big
        // one, usually), its old neighbours' shared volumes with it stay as they
        // are: only the small piece's neighbours are visited. Sums are fixed point,
        // so this gives what recounting every neighbour would.
        let same_box = bounds == old_bounds;
        if !same_box {
            // The big piece's neighbours lose its old box.
            let big_neighbours: Vec<u32> = self.piece(big).neighbours.keys().copied().collect();
            for &q in &big_neighbours {
                if q != small {
                    let other = self.piece_figures_mut(q);
                    other.overlap -= shared_volume(&other.bounds, &old_bounds);
                }
            }
        }
        // The small piece's neighbours lose its box and become the big one's.
        let mut own: i128 = if same_box {
            self.piece(big).overlap - shared_volume(&old_bounds, &taken.bounds)
        } else {
            0
        };
        for (&q, &count) in &taken.neighbours {
            if q == big {
                continue;
            }
            let new_neighbour = !self.piece(big).neighbours.contains_key(&q);
            let other = self.piece_mut(q);
            other.overlap -= shared_volume(&other.bounds, &taken.bounds);
            other.neighbours.remove(&small);
            *other.neighbours.entry(big).or_insert(0) += count;
            if same_box && new_neighbour {
                let shared = shared_volume(&other.bounds, &bounds);
                other.overlap += shared;
                own += shared;
            }
        }
        let piece = self.piece_mut(big);
        piece.neighbours.remove(&small);
        for (&q, &count) in &taken.neighbours {
            if q != big {
                *piece.neighbours.entry(q).or_insert(0) += count;
            }
        }
        piece.absorb(&taken, joined_key, raw, bounds);
        if same_box {
            // Only the small piece's neighbours changed (count or shared volume).
            for &q in taken.neighbours.keys() {
                if q != big {
                    self.set_term(q);
                }
            }
        } else {
            // Every neighbour now gains the new box; the merged piece's sum is new.
            let neighbours: Vec<u32> = piece.neighbours.keys().copied().collect();
            for &q in &neighbours {
                let other = self.piece_figures_mut(q);
                let shared = shared_volume(&other.bounds, &bounds);
                other.overlap += shared;
                own += shared;
                self.set_term(q);
            }
        }
        self.piece_mut(big).overlap = own;
        self.set_term(big);
        // Counted in again with a provisional shape; `settle` gives the real one.
        self.enter(big);
        big
    }

    /// After the edges of an undone class stopped being collapsed: is `end` still
    /// joined by collapsed edges to the representative's part, whose search `known`
    /// has found so far? A search from `end` and the representative's search advance
    /// one node at a time in turn. They stop when they meet, or when `end`'s side
    /// reaches a node already known to be joined (usually within a few steps, as the
    /// other edges around a tile close the loop): joined, and `end`'s side joins the
    /// known nodes. Or one side runs out and is a part of its own, returned (when it
    /// is the representative's, `end`'s side becomes the known search). So a split
    /// costs about the size of the smaller parts, and the representative's side is
    /// searched once per piece, not once per end.
    fn cut_off_side(&mut self, known: &mut KnownSearch, end: u32) -> Option<Vec<u32>> {
        const KNOWN: u8 = 1;
        const MINE: u8 = 2;
        if self.side[end as usize] == KNOWN {
            return None;
        }
        let adjacency = &self.simplifier.shapes.adjacency;
        let mut mine = vec![end];
        let mut head = 0usize;
        self.side[end as usize] = MINE;
        let joined = loop {
            // One step from `end`'s side.
            if head == mine.len() {
                break false;
            }
            let m = mine[head];
            head += 1;
            let mut met = false;
            for &(n, class) in &adjacency[m as usize] {
                if !self.collapsed[class as usize] {
                    continue;
                }
                match self.side[n as usize] {
                    0 => {
                        self.side[n as usize] = MINE;
                        mine.push(n);
                    }
                    KNOWN => {
                        met = true;
                        break;
                    }
                    _ => {}
                }
            }
            if met {
                break true;
            }
            // One step from the representative's side.
            if known.head == known.nodes.len() {
                // The representative's part is closed: it is cut off, and `end`'s
                // side, half searched, carries on as the known search.
                for &k in &known.nodes {
                    self.side[k as usize] = 0;
                }
                for &k in &mine {
                    self.side[k as usize] = KNOWN;
                }
                let part = std::mem::replace(&mut known.nodes, mine);
                known.head = head;
                return Some(part);
            }
            let k = known.nodes[known.head];
            known.head += 1;
            for &(n, class) in &adjacency[k as usize] {
                if !self.collapsed[class as usize] {
                    continue;
                }
                match self.side[n as usize] {
                    0 => {
                        self.side[n as usize] = KNOWN;
                        known.nodes.push(n);
                    }
                    MINE => met = true,
                    _ => {}
                }
            }
            if met {
                break true;
            }
        };
        if joined {
            for &m in &mine {
                self.side[m as usize] = KNOWN;
            }
            known.nodes.extend_from_slice(&mine);
            None
        } else {
            for &m in &mine {
                self.side[m as usize] = 0;
            }
            Some(mine)
        }
    }

    /// Split the pieces that held the edges of class `c`, just undone, into the
    /// connected parts their collapsed edges leave; returns the changed pieces.
    ///
    /// Per piece, the ends of the class's edges are checked in turn against the
    /// part of the first one (the representative) by [`Self::cut_off_side`]; parts
    /// cut off are labelled in a scratch array, and the remainder, never cut off,
    /// keeps no label. The parts are those a search over the whole piece would
    /// give; the remainder keeps the piece's slot (so its neighbours' maps, which
    /// name it by slot, stay as they are) and the cut-off parts take free slots in
    /// the order of their lowest members. The cut-off parts are built afresh; the
    /// remainder, usually most of the piece, is updated by what left it.
    fn split_class(&mut self, c: u32) -> Vec<u32> {
        let simplifier = self.simplifier;
        // The ends of the class's edges, by piece. Every part a piece falls into
        // holds one of them.
        let mut ends: Vec<(u32, u32)> = Vec::new();
        for &e in &simplifier.class_edges[c as usize] {
            let edge = &simplifier.graph.edges[e as usize];
            if edge.a != edge.b {
                let piece = self.piece_of[edge.a as usize];
                ends.push((piece, edge.a));
                ends.push((piece, edge.b));
            }
        }
        ends.sort_unstable();
        ends.dedup();
        let mut cut_off: Vec<Vec<u32>> = Vec::new();
        // Per affected piece, the labels of its cut-off parts.
        let mut affected: Vec<(u32, Vec<u32>)> = Vec::new();
        for group in ends.chunk_by(|x, y| x.0 == y.0) {
            let (piece, representative) = group[0];
            self.side[representative as usize] = 1;
            let mut known = KnownSearch {
                nodes: vec![representative],
                head: 0,
            };
            let mut labels = Vec::new();
            for &(_, end) in &group[1..] {
                if self.label[end as usize] != UNLABELLED {
                    continue;
                }
                if let Some(mut part) = self.cut_off_side(&mut known, end) {
                    let label = cut_off.len() as u32;
                    for &m in &part {
                        self.label[m as usize] = label;
                    }
                    part.sort_unstable();
                    cut_off.push(part);
                    labels.push(label);
                }
            }
            for &k in &known.nodes {
                self.side[k as usize] = 0;
            }
            if !labels.is_empty() {
                affected.push((piece, labels));
            }
        }
        let mut touched = Vec::new();
        for (p, labels) in affected {
            let parts: Vec<(u32, Vec<u32>)> = labels
                .into_iter()
                .map(|l| (l, std::mem::take(&mut cut_off[l as usize])))
                .collect();
            touched.extend(self.split_piece(p, parts));
        }
        touched
    }

    /// Split piece `p` into the given cut-off parts (label, members ascending; the
    /// members carry the label) and the remainder, what keeps no label (see
    /// [`Self::split_class`]). The labels are cleared again.
    fn split_piece(&mut self, p: u32, cut_off: Vec<(u32, Vec<u32>)>) -> Vec<u32> {
        let simplifier = self.simplifier;
        let adjacency = &simplifier.shapes.adjacency;
        let graph = simplifier.graph;
        self.leave(p);
        self.log_slot(p);
        let mut old = self.pieces[p as usize].take().expect("a live piece");
        self.term_sum -= old.term;
        let mut remainder_members = std::mem::take(&mut old.members);
        {
            let label = &self.label;
            remainder_members.retain(|&m| label[m as usize] == UNLABELLED);
        }
        // The remainder, usually most of the piece, keeps its slot (and so its
        // many neighbours' maps stay as they are); the cut-off parts follow in the
        // order of their lowest members and take free slots. The remainder is
        // labelled UNLABELLED.
        let mut parts: Vec<(u32, Vec<u32>)> = cut_off;
        parts.sort_unstable_by_key(|(_, members)| members[0]);
        parts.insert(0, (UNLABELLED, remainder_members));
        let remainder = 0;
        let (labels, parts): (Vec<u32>, Vec<Vec<u32>>) = parts.into_iter().unzip();
        let mut slots = vec![p];
        for _ in 1..parts.len() {
            let slot = match self.free.pop() {
                Some(s) => s,
                None => {
                    self.pieces.push(None);
                    (self.pieces.len() - 1) as u32
                }
            };
            slots.push(slot);
        }
        // Slot by label: cut-off labels are this split's indices, small and dense.
        let mut slot_by_label: FxHashMap<u32, u32> = FxHashMap::default();
        for (k, &label) in labels.iter().enumerate() {
            slot_by_label.insert(label, slots[k]);
        }
        let slot_of = |label: u32| slot_by_label[&label];
        self.live += parts.len() - 1;
        let raws: Vec<BoundingBox> = parts
            .iter()
            .map(|part| {
                let mut raw = graph.nodes[part[0] as usize].bounds;
                for &m in &part[1..] {
                    let b = &graph.nodes[m as usize].bounds;
                    raw.min = raw.min.min(b.min);
                    raw.max = raw.max.max(b.max);
                }
                raw
            })
            .collect();
        // Outside pieces the remainder no longer touches.
        let mut remainder_lost: Vec<u32> = Vec::new();
        let mut built: Vec<Piece> = Vec::with_capacity(parts.len());
        for (k, part) in parts.iter().enumerate() {
            let label = labels[k];
            let mut key = ShapeKey::default();
            let mut hash = 0u64;
            let mut material: i128 = 0;
            let mut neighbours: FxHashMap<u32, u32> = FxHashMap::default();
            if k == remainder {
                // What the cut-off members took with them.
                key = old.key;
                hash = old.member_hash;
                material = old.material;
                neighbours = std::mem::take(&mut old.neighbours);
                for (j, other) in parts.iter().enumerate() {
                    if j == k {
                        continue;
                    }
                    for &m in other {
                        let node = &graph.nodes[m as usize];
                        key.remove_member(node.tile_type);
                        hash = hash.wrapping_sub(node_hash(m));
                        material -= simplifier.material_of(m);
                        for &(n, class) in &adjacency[m as usize] {
                            if self.piece_of[n as usize] != p {
                                let count = neighbours
                                    .get_mut(&self.piece_of[n as usize])
                                    .expect("a counted neighbour");
                                *count -= 1;
                                if *count == 0 {
                                    neighbours.remove(&self.piece_of[n as usize]);
                                    remainder_lost.push(self.piece_of[n as usize]);
                                }
                            } else if self.label[n as usize] == UNLABELLED {
                                key.remove_edge(class);
                                *neighbours.entry(slots[j]).or_insert(0) += 1;
                            } else if m < n {
                                // Between cut-off members: once, from the lower end.
                                key.remove_edge(class);
                            }
                        }
                    }
                }
            } else {
                for &m in part {
                    key.add_member(graph.nodes[m as usize].tile_type);
                    hash = hash.wrapping_add(node_hash(m));
                    material += simplifier.material_of(m);
                    for &(n, class) in &adjacency[m as usize] {
                        let q = self.piece_of[n as usize];
                        if q != p {
                            *neighbours.entry(q).or_insert(0) += 1;
                            continue;
                        }
                        let other = self.label[n as usize];
                        if other == label {
                            if m < n {
                                key.add_edge(class);
                            }
                            continue;
                        }
                        *neighbours.entry(slot_of(other)).or_insert(0) += 1;
                        // An edge between two parts was internal and now crosses;
                        // counted once: from the cut-off end when the other is the
                        // remainder, else from the lower end.
                        if other == UNLABELLED || m < n {
                            self.log_class(class);
                            self.crossing[class as usize] += 1;
                            if self.crossing[class as usize] == 1 {
                                self.update_mergeable(class);
                            }
                        }
                    }
                }
            }
            let raw = raws[k];
            let bounds = cost::padded(&raw, simplifier.box_thickness);
            built.push(Piece {
                members: Vec::new(),
                key,
                // Provisionally the old piece's shape: `settle` gives the real one.
                shape: old.shape,
                shape_area: old.shape_area,
                member_hash: hash,
                volume: cost::volume(&bounds),
                material,
                raw,
                bounds,
                neighbours,
                overlap: 0,
                term: 0,
            });
        }
        for (k, (part, mut piece)) in parts.into_iter().zip(built).enumerate() {
            let slot = slots[k];
            for &m in &part {
                self.log_node(m);
                self.piece_of[m as usize] = slot;
                self.label[m as usize] = UNLABELLED;
            }
            piece.members = part;
            self.log_slot(slot);
            self.pieces[slot as usize] = Some(piece);
        }
        let mut outside: Vec<u32> = Vec::new();
        // Outside pieces: the edges to a cut-off part were the piece's; they gain
        // the part's box, and lose the piece's where no edge to it is left.
        for (k, &slot) in slots.iter().enumerate() {
            if k == remainder {
                continue;
            }
            let piece = self.piece(slot);
            let bounds = piece.bounds;
            let neighbours: Vec<(u32, u32)> =
                piece.neighbours.iter().map(|(&q, &n)| (q, n)).collect();
            let mut own: i128 = 0;
            for (q, count) in neighbours {
                let other = self.piece_mut(q);
                let shared = shared_volume(&other.bounds, &bounds);
                own += shared;
                if !slots.contains(&q) {
                    let to_piece = other.neighbours.get_mut(&p).expect("a counted neighbour");
                    *to_piece -= count;
                    if *to_piece == 0 {
                        other.neighbours.remove(&p);
                        other.overlap -= shared_volume(&other.bounds, &old.bounds);
                    }
                    *other.neighbours.entry(slot).or_insert(0) += count;
                    other.overlap += shared;
                    outside.push(q);
                }
            }
            self.piece_mut(slot).overlap = own;
        }
        let new_bounds = self.piece(p).bounds;
        if new_bounds == old.bounds {
            // The remainder keeps its box: the old sum, less the pieces it lost,
            // plus its new neighbours among the cut-off parts; its other
            // neighbours are not visited (sums are fixed point, so this gives what
            // recounting them would).
            let mut own = old.overlap;
            for &q in &remainder_lost {
                own -= shared_volume(&self.piece(q).bounds, &old.bounds);
            }
            for (k, &slot) in slots.iter().enumerate() {
                if k != remainder && self.piece(p).neighbours.contains_key(&slot) {
                    own += shared_volume(&self.piece(slot).bounds, &old.bounds);
                }
            }
            self.piece_mut(p).overlap = own;
        } else {
            // Its box shrank: every neighbour it keeps trades the old box for the
            // new one (those it lost were settled above).
            let neighbours: Vec<u32> = self.piece(p).neighbours.keys().copied().collect();
            let mut own: i128 = 0;
            for q in neighbours {
                let other = self.piece_figures_mut(q);
                let shared = shared_volume(&other.bounds, &new_bounds);
                own += shared;
                if !slots.contains(&q) {
                    other.overlap += shared - shared_volume(&other.bounds, &old.bounds);
                    outside.push(q);
                }
            }
            self.piece_mut(p).overlap = own;
        }
        outside.sort_unstable();
        outside.dedup();
        for q in outside {
            self.set_term(q);
        }
        for &slot in &slots {
            self.set_term(slot);
            self.enter(slot);
        }
        slots
    }

    /// Give the changed pieces their shapes.
    fn settle(&mut self, changed: &[u32]) {
        for &p in changed {
            self.leave(p);
            let piece = self.piece(p);
            let (shape, area) =
                self.simplifier
                    .shape_for(&piece.members, piece.key, piece.member_hash);
            let piece = self.piece_mut(p);
            piece.shape = shape;
            piece.shape_area = fixed_area(area);
            self.enter(p);
        }
    }

    /// Piece `p`'s C_O term from its shared volume, box and neighbour count.
    fn set_term(&mut self, p: u32) {
        let piece = self.piece(p);
        let fixed = term_of(piece);
        let old = piece.term;
        self.term_sum += fixed - old;
        self.piece_figures_mut(p).term = fixed;
    }

    /// Stop keeping C_O: merges from now on leave the neighbour maps, shared volumes
    /// and terms alone, and cost a piece's members' edges only. The random search
    /// does this while its states' other terms alone rule them out of the best
    /// list ([`Self::cost_without_overlap`]); [`Self::track_overlap`] recounts.
    pub fn defer_overlap(&mut self) {
        debug_assert!(!self.journaling, "C_O deferred during trial moves");
        if self.overlap_deferred {
            return;
        }
        self.overlap_deferred = true;
        for piece in self.pieces.iter_mut().flatten() {
            // Freed, not cleared: a state copied per series then copies no maps.
            piece.neighbours = FxHashMap::default();
            piece.overlap = 0;
            piece.term = 0;
        }
        self.term_sum = 0;
    }

    /// Keep C_O again: every piece's neighbour counts, shared volume and term are
    /// recounted from the graph (its edges once each way), as [`Self::initial`]
    /// and the merges since would have left them (the sums are fixed point, so a
    /// recount gives exactly what the updates give).
    pub fn track_overlap(&mut self) {
        debug_assert!(!self.journaling, "C_O recounted during trial moves");
        if !self.overlap_deferred {
            return;
        }
        self.overlap_deferred = false;
        let adjacency = &self.simplifier.shapes.adjacency;
        let mut term_sum = 0i64;
        for slot in 0..self.pieces.len() {
            let Some(piece) = &self.pieces[slot] else {
                continue;
            };
            let mut counts: FxHashMap<u32, u32> = FxHashMap::default();
            for &m in &piece.members {
                for &(n, _) in &adjacency[m as usize] {
                    let q = self.piece_of[n as usize];
                    if q != slot as u32 {
                        *counts.entry(q).or_insert(0) += 1;
                    }
                }
            }
            let overlap: i128 = counts
                .keys()
                .map(|&q| shared_volume(&piece.bounds, &self.piece(q).bounds))
                .sum();
            let piece = self.pieces[slot].as_mut().expect("a live piece");
            piece.neighbours = counts;
            piece.overlap = overlap;
            piece.term = term_of(piece);
            term_sum += piece.term;
        }
        self.term_sum = term_sum;
    }

    pub fn overlap_deferred(&self) -> bool {
        self.overlap_deferred
    }

    /// The cost with C_O counted 0: a lower bound of [`Self::cost`]'s total (C_O is
    /// never negative, and adding it cannot lower a rounded sum), known also while
    /// C_O is deferred.
    pub fn cost_without_overlap(&self) -> CostTerms {
        self.cost_with_overlap(0.0)
    }

    /// The cost of the state (collapses only, no tile replacement).
    pub fn cost(&self) -> CostTerms {
        debug_assert!(!self.overlap_deferred, "C_O asked for while deferred");
        let overlap = if self.live == 0 {
            0.0
        } else {
            self.term_sum as f64 / TERM_SCALE / self.live as f64
        };
        self.cost_with_overlap(overlap)
    }

    fn cost_with_overlap(&self, overlap: f64) -> CostTerms {
        let s = self.simplifier;
        let config = &s.config.cost;
        let (replaced_types, replaced_area) = self.replaced();
        let area = (self.rigid_area.max(0) as f64 / AREA_SCALE - replaced_area).max(0.0);
        let redundancy = cost::redundancy([area], s.total_area, config.alpha_sa);
        let complexity =
            cost::complexity(self.rigid_shapes - replaced_types, s.initial_rigid_types);
        CostTerms::new(
            config,
            redundancy,
            complexity,
            overlap,
            cost::cut_term(config.n_target, self.n_cuts),
            cost::printability(self.crumbs, s.rigid_tiles),
        )
    }

    /// Pieces and rigid pieces now.
    pub fn piece_counts(&self) -> (usize, usize) {
        (self.live, self.rigid_pieces)
    }

    /// Check what the state keeps per piece against a recount (for tests): each
    /// piece's members point to it, its neighbour counts are the graph edges to
    /// other pieces, both ways, its shared volume is the sum over its neighbours,
    /// and its term and the sum of terms agree with those. The first disagreement.
    pub fn check_invariants(&self) -> Result<(), String> {
        if self.overlap_deferred {
            return Err("C_O is deferred: nothing to check against".into());
        }
        let graph = self.simplifier.graph;
        let mut term_sum: i64 = 0;
        for (slot, piece) in self.pieces.iter().enumerate() {
            let Some(piece) = piece else { continue };
            let slot = slot as u32;
            let mut counts: FxHashMap<u32, u32> = FxHashMap::default();
            for &m in &piece.members {
                if self.piece_of[m as usize] != slot {
                    return Err(format!("node {m} of piece {slot} points elsewhere"));
                }
                for &(n, _) in &self.simplifier.shapes.adjacency[m as usize] {
                    let q = self.piece_of[n as usize];
                    if q != slot {
                        *counts.entry(q).or_insert(0) += 1;
                    }
                }
            }
            if counts != piece.neighbours {
                return Err(format!(
                    "piece {slot}: neighbour counts differ from the graph"
                ));
            }
            let overlap: i128 = counts
                .keys()
                .map(|&q| shared_volume(&piece.bounds, &self.piece(q).bounds))
                .sum();
            if overlap != piece.overlap {
                return Err(format!(
                    "piece {slot}: shared volume {} kept, {overlap} recounted",
                    piece.overlap
                ));
            }
            let mut raw = graph.nodes[piece.members[0] as usize].bounds;
            for &m in &piece.members {
                let b = &graph.nodes[m as usize].bounds;
                raw.min = raw.min.min(b.min);
                raw.max = raw.max.max(b.max);
            }
            if raw != piece.raw {
                return Err(format!("piece {slot}: box differs from its members'"));
            }
            if term_of(piece) != piece.term {
                return Err(format!(
                    "piece {slot}: term {} kept, {} recounted",
                    piece.term,
                    term_of(piece)
                ));
            }
            term_sum += piece.term;
        }
        if term_sum != self.term_sum {
            return Err(format!(
                "sum of terms {} kept, {term_sum} recounted",
                self.term_sum
            ));
        }
        Ok(())
    }

    /// Members of every piece, pieces ordered by first member (as [`super::partition::Partition`]).
    pub fn members(&self) -> Vec<Vec<u32>> {
        let mut out: Vec<Vec<u32>> = self
            .pieces
            .iter()
            .flatten()
            .map(|p| p.members.clone())
            .collect();
        out.sort_unstable_by_key(|m| m[0]);
        out
    }
}

/// A piece's C_O term (its mean overlap ratio with its neighbours), fixed point.
fn term_of(piece: &Piece) -> i64 {
    let term = if piece.neighbours.is_empty() || piece.volume <= 0.0 {
        0.0
    } else {
        piece.overlap.max(0) as f64 / VOLUME_SCALE / piece.volume / piece.neighbours.len() as f64
    };
    (term * TERM_SCALE).round() as i64
}

/// Shared volumes are summed in fixed point (mm³ × 2^40): exact sums and differences.
const VOLUME_SCALE: f64 = (1u64 << 40) as f64;

fn shared_volume(a: &BoundingBox, b: &BoundingBox) -> i128 {
    (cost::intersection_volume(a, b) * VOLUME_SCALE).round() as i128
}

/// Tile replacement's bookkeeping in a state: the present merged shapes, by member
/// count, and the pairs among them found to agree approximately.
#[derive(Clone, Default)]
struct Replacement {
    present: FxHashMap<u32, Present>,
    bucket: FxHashMap<u32, Vec<u32>>,
    links: FxHashMap<u32, Vec<u32>>,
    /// First member of every piece of each merged shape (the order of the greedy).
    first_members: FxHashMap<u32, BTreeSet<u32>>,
    /// Shapes whose counts changed in the current move.
    dirty: Vec<u32>,
    /// What the replacement removes ([`State::replaced`]), counted again only when
    /// a move changes a linked shape or the links.
    removed: (usize, f64),
}

#[derive(Clone, Copy)]
struct Present {
    count: u32,
    members: u32,
    area: f64,
}

fn node_hash(n: u32) -> u64 {
    mix(0x5851_f42d_4c95_7f2d ^ n as u64)
}

fn plane_hash(p: u32) -> u64 {
    mix(0x1405_7b7e_f767_814f ^ p as u64)
}

fn merge_sorted(a: &[u32], b: &[u32]) -> Vec<u32> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] < b[j] {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

/// Rigid types and Σ instance area that tile replacement among the present merged
/// shapes removes (see [`State::replaced`]).
fn removed_by(r: &Replacement) -> (usize, f64) {
    if r.links.is_empty() {
        return (0, 0.0);
    }
    let valid = |s: u32, t: u32| r.present[&s].count >= 2 || r.present[&t].count >= 2;
    let mut involved: Vec<(std::cmp::Reverse<u32>, u32, u32)> = r
        .links
        .iter()
        .filter(|(s, list)| list.iter().any(|&t| valid(**s, t)))
        .map(|(&s, _)| {
            let first = *r.first_members[&s].first().expect("a present shape");
            (std::cmp::Reverse(r.present[&s].count), first, s)
        })
        .collect();
    if involved.is_empty() {
        return (0, 0.0);
    }
    involved.sort_unstable();
    let mut targets: Vec<u32> = Vec::new();
    let (mut types, mut area) = (0, 0.0);
    for &(_, _, s) in &involved {
        let links = &r.links[&s];
        if targets.iter().any(|&t| links.contains(&t) && valid(s, t)) {
            types += 1;
            area += r.present[&s].area;
        } else {
            targets.push(s);
        }
    }
    (types, area)
}
