//! Global cuts and grammar simplification (paper Sec. 4): order independence, area
//! and tile identities, the hard cut constraint, determinism, and the fixtures'
//! expected behaviour.

use std::path::Path;

use rand::rngs::StdRng;
use rand::seq::SliceRandom;
use rand::{RngExt, SeedableRng};
use tilekit::cuts::{self, CutConfig, GlobalCuts};
use tilekit::features::Features;
use tilekit::grammar::partition::Partition;
use tilekit::grammar::state::State;
use tilekit::grammar::{
    ApproxTolerances, CostTerms, GrammarConfig, Operations, SearchKind, Simplifier, SurfaceMatcher,
};
use tilekit::mesh::topology::UnionFind;
use tilekit::mesh::{self, Model};
use tilekit::pipeline;
use tilekit::tiles::{TileGraph, TileKind};

struct Case {
    model: Model,
    features: Features,
    graph: TileGraph,
    cuts: GlobalCuts,
}

fn case(name: &str) -> Case {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("fixtures/{name}.stl"));
    let model = mesh::load_model(&path, &Default::default()).expect("fixture loads");
    let radius = model.tolerances.radius;
    let analysis = pipeline::analyze(&model, radius).expect("analysis");
    let graph = analysis.tiling.graph;
    let cuts = cuts::find_cuts(
        &model.mesh,
        &analysis.features,
        &graph,
        &model.tolerances,
        &CutConfig::with_radius(radius),
    );
    Case {
        model,
        features: analysis.features,
        graph,
        cuts,
    }
}

fn config(search: SearchKind, operations: Operations) -> GrammarConfig {
    GrammarConfig {
        search,
        operations,
        ..Default::default()
    }
}

fn unsafe_ops() -> Operations {
    Operations {
        merge_same_type: true,
        collapse_cycles: true,
        collapse_lines: true,
        collapse_spans: 0.0,
        ..Default::default()
    }
}

fn run(c: &Case, config: GrammarConfig) -> tilekit::grammar::Grammar {
    let matcher = surface_matcher(c);
    let simplifier = Simplifier::new(&c.graph, &c.cuts, Some(&matcher), config).unwrap();
    simplifier.run()
}

/// The replacement's surface matcher for `c`, at the paper's tolerances.
fn surface_matcher(c: &Case) -> SurfaceMatcher<'_> {
    SurfaceMatcher::new(
        &c.model.mesh,
        &c.features,
        c.graph.model.as_ref().unwrap().radius,
        ApproxTolerances::for_diagonal(c.model.tolerances.diagonal),
    )
}

/// A simplifier with every operation allowed, for `search`, with `matcher` or none.
fn unsafe_simplifier<'a>(
    c: &'a Case,
    matcher: Option<&'a SurfaceMatcher<'a>>,
    search: SearchKind,
) -> Simplifier<'a> {
    Simplifier::new(
        &c.graph,
        &c.cuts,
        matcher.map(|m| m as &dyn tilekit::grammar::ShapeMatcher),
        config(search, unsafe_ops()),
    )
    .unwrap()
}

/// A simplifier with every operation allowed and no replacement matcher, for tests
/// of the partition alone.
fn exact_simplifier(c: &Case) -> Simplifier<'_> {
    unsafe_simplifier(c, None, SearchKind::Greedy)
}

/// [`exact_simplifier`] with the printability term on, as `tilekit kit` counts it:
/// the tiles' material estimates at the blocks' primitive radius and the default
/// rule's 30 mm³.
fn printability_simplifier(c: &Case) -> Simplifier<'_> {
    let mut config = config(SearchKind::Greedy, unsafe_ops());
    // Every operation: the incremental state must also follow pieces that span
    // planar parts.
    config.operations.collapse_spans = 4.0;
    config.cost.alpha_p = 1.0;
    config.cost.min_material = 30.0;
    let radius = c.graph.model.as_ref().unwrap().radius;
    let material = tilekit::tiles::material::node_material(
        &c.model.mesh,
        &c.graph,
        tilekit::blocks::primitive_radius(radius),
    );
    Simplifier::new(&c.graph, &c.cuts, None, config)
        .unwrap()
        .with_material(&material)
        .unwrap()
}

#[test]
fn collapse_order_does_not_change_the_partition_or_the_cost() {
    let c = case("castle");
    let simplifier = exact_simplifier(&c);
    let mut rng = StdRng::seed_from_u64(7);
    let eligible = simplifier.eligible_classes().to_vec();
    for _ in 0..5 {
        let mut chosen: Vec<u32> = eligible
            .iter()
            .copied()
            .filter(|_| rng.random::<f64>() < 0.3)
            .collect();
        let mut collapsed = vec![false; simplifier.classes()];
        for &k in &chosen {
            collapsed[k as usize] = true;
        }
        let reference = Partition::new(&c.graph, |k| collapsed[k as usize]);
        let cost = simplifier.evaluate(&collapsed);
        for _ in 0..3 {
            chosen.shuffle(&mut rng);
            let mut sets = UnionFind::new(c.graph.nodes.len());
            for &k in &chosen {
                simplifier.collapse_into(&mut sets, k);
            }
            assert_eq!(
                Partition::from_sets(&mut sets, c.graph.nodes.len()),
                reference
            );
            assert_eq!(simplifier.evaluate(&collapsed), cost);
        }
    }
}

/// Collapse or undo class `k` when that is a legal move; whether it was.
fn toggle_if_legal(state: &mut State, k: u32) -> bool {
    let legal = if state.is_collapsed(k) {
        state.can_remove(k)
    } else {
        state.can_add(k)
    };
    if legal {
        state.toggle(k);
    }
    legal
}

/// The search's incremental state, moved by random collapses and undos, always equals
/// the decomposition evaluated from scratch: the same pieces, cost terms and cuts.
#[test]
fn incremental_state_equals_the_full_evaluation() {
    for name in ["castle", "house", "tower"] {
        let c = case(name);
        let simplifier = printability_simplifier(&c);
        let eligible = simplifier.eligible_classes().to_vec();
        let kind = |t: u32| c.graph.types[t as usize].kind;
        // The tower's small planar parts share their classes with large ones.
        assert!(
            name == "tower"
                || eligible.iter().any(|&k| {
                    let class = &c.graph.connection_classes[k as usize];
                    kind(class.type_a) == TileKind::TwoSlippable
                        || kind(class.type_b) == TileKind::TwoSlippable
                }),
            "{name}: no planar collapse to follow"
        );
        let mut rng = StdRng::seed_from_u64(11);
        // C_P takes values between its extremes on the way (crumbs merge into
        // printable pieces, and undos split them again).
        let mut printability_seen: Vec<f64> = Vec::new();
        let mut state = State::initial(&simplifier);
        let none = simplifier.evaluate_collapses(state.collapsed());
        assert!(
            (state.cost().total - none.summary.cost.total).abs() <= 1e-9,
            "{name} initial: {:?} vs {:?}",
            state.cost(),
            none.summary.cost
        );
        let mut checked = 0;
        for step in 0..600 {
            // After a first phase of collapses, mostly undos: splits of large pieces.
            let k = if step >= 300
                && rng.random::<f64>() < 0.7
                && !state.collapsed_classes().is_empty()
            {
                let collapsed = state.collapsed_classes();
                collapsed[rng.random_range(0..collapsed.len())]
            } else {
                eligible[rng.random_range(0..eligible.len())]
            };
            if !toggle_if_legal(&mut state, k) {
                continue;
            }
            if step % 3 != 0 {
                continue;
            }
            checked += 1;
            if let Err(e) = state.check_invariants() {
                panic!("{name} step {step}: {e}");
            }
            let full = simplifier.evaluate_collapses(state.collapsed());
            let partition = Partition::new(&c.graph, |class| state.collapsed()[class as usize]);
            assert_eq!(state.members(), partition.members, "{name} step {step}");
            // The classes a collapse can use now: eligible, not collapsed, with an edge
            // between two pieces.
            let mut piece_of = vec![0usize; c.graph.nodes.len()];
            for (p, members) in partition.members.iter().enumerate() {
                for &m in members {
                    piece_of[m as usize] = p;
                }
            }
            let mut expected: Vec<u32> = eligible
                .iter()
                .copied()
                .filter(|&k| {
                    !state.is_collapsed(k)
                        && c.graph.edges.iter().any(|e| {
                            e.class == k && piece_of[e.a as usize] != piece_of[e.b as usize]
                        })
                })
                .collect();
            expected.sort_unstable();
            let mut mergeable = state.mergeable().to_vec();
            mergeable.sort_unstable();
            assert_eq!(mergeable, expected, "{name} step {step}: mergeable classes");
            let (pieces, rigid) = state.piece_counts();
            assert_eq!(pieces, full.pieces.len(), "{name} step {step}");
            assert_eq!(rigid, full.summary.rigid_pieces, "{name} step {step}");
            assert_eq!(state.n_cuts(), full.summary.n_cuts, "{name} step {step}");
            let (a, b) = (state.cost(), full.summary.cost);
            for (what, x, y) in [
                ("C_R", a.redundancy, b.redundancy),
                ("C_C", a.complexity, b.complexity),
                ("C_O", a.overlap, b.overlap),
                ("C_GC", a.cuts, b.cuts),
                ("C_P", a.printability, b.printability),
                ("total", a.total, b.total),
            ] {
                assert!(
                    (x - y).abs() <= 1e-9,
                    "{name} step {step} {what}: {x} vs {y}"
                );
            }
            printability_seen.push(a.printability);
        }
        assert!(checked > 10, "{name}: only {checked} states checked");
        let initial_printability = none.summary.cost.printability;
        assert!(initial_printability > 0.0, "{name}: no crumb to start with");
        assert!(
            printability_seen
                .iter()
                .any(|&p| p > 0.0 && p < initial_printability),
            "{name}: C_P never moved: {printability_seen:?}"
        );
        // Undoing every collapse gives back the initial graph, signature included.
        let initial = State::initial(&simplifier);
        for k in state.collapsed_classes() {
            state.remove(k);
        }
        assert_eq!(state.signature(), initial.signature(), "{name}");
        assert_eq!(state.members(), initial.members(), "{name}");
        assert_eq!(state.cost(), initial.cost(), "{name}");
    }
}

/// A state that made trial moves and was restored equals its pristine copy (pieces,
/// signature, cost, the classes it can move), and moves on from there as a state
/// that never made them: the same decomposition as the full evaluation. With and
/// without tile replacement in the search (its links are restored too).
#[test]
fn restored_trial_state_equals_the_pristine_one() {
    for (name, with_matcher) in [("castle", false), ("house", false), ("house", true)] {
        let c = case(name);
        let matcher = surface_matcher(&c);
        let simplifier =
            unsafe_simplifier(&c, with_matcher.then_some(&matcher), SearchKind::Anneal);
        let eligible = simplifier.eligible_classes().to_vec();
        let mut rng = StdRng::seed_from_u64(5);
        let mut pristine = State::initial(&simplifier);
        // Some collapses first, so that trials also split pieces.
        for _ in 0..40 {
            let k = eligible[rng.random_range(0..eligible.len())];
            if !pristine.is_collapsed(k) && pristine.can_add(k) {
                pristine.add(k);
            }
        }
        let mut state = pristine.clone();
        state.start_trials();
        let mut trials = 0;
        for round in 0..30 {
            for _ in 0..1 + round % 4 {
                let k = eligible[rng.random_range(0..eligible.len())];
                if toggle_if_legal(&mut state, k) {
                    trials += 1;
                }
            }
            state.restore(&pristine);
            if let Err(e) = state.check_invariants() {
                panic!("{name} round {round}: {e}");
            }
            assert_eq!(state.members(), pristine.members(), "{name} round {round}");
            assert_eq!(
                state.signature(),
                pristine.signature(),
                "{name} round {round}"
            );
            assert_eq!(state.cost(), pristine.cost(), "{name} round {round}");
            assert_eq!(
                state.mergeable(),
                pristine.mergeable(),
                "{name} round {round}"
            );
            assert_eq!(
                state.collapsed(),
                pristine.collapsed(),
                "{name} round {round}"
            );
            assert_eq!(state.n_cuts(), pristine.n_cuts(), "{name} round {round}");
        }
        assert!(trials > 20, "{name}: only {trials} trial moves");
        // Moving on from the restored state: still the full evaluation's pieces and
        // cost (exact terms, without replacement).
        for _ in 0..60 {
            let k = eligible[rng.random_range(0..eligible.len())];
            toggle_if_legal(&mut state, k);
        }
        if let Err(e) = state.check_invariants() {
            panic!("{name} after the trials: {e}");
        }
        let partition = Partition::new(&c.graph, |class| state.collapsed()[class as usize]);
        assert_eq!(state.members(), partition.members, "{name}");
        if !with_matcher {
            let full = simplifier.evaluate_collapses(state.collapsed());
            assert!(
                (state.cost().total - full.summary.cost.total).abs() <= 1e-9,
                "{name}: {:?} vs {:?}",
                state.cost(),
                full.summary.cost
            );
        } else {
            let mut fresh = State::initial(&simplifier);
            for k in state.collapsed_classes() {
                fresh.add(k);
            }
            assert!(
                (state.cost().total - fresh.cost().total).abs() <= 1e-9,
                "{name}: {:?} vs {:?}",
                state.cost(),
                fresh.cost()
            );
        }
    }
}

/// With C_O deferred, merges leave the neighbour maps and shared volumes alone; the
/// recount when it is tracked again gives exactly what a state that kept it all
/// along has (the random search relies on this to rank the same states). The cost
/// without C_O is known all the while and never above the cost.
#[test]
fn a_state_with_overlap_deferred_recounts_what_tracking_keeps() {
    for (name, with_matcher) in [("castle", false), ("tower", false), ("house", true)] {
        let c = case(name);
        let matcher = surface_matcher(&c);
        let simplifier =
            unsafe_simplifier(&c, with_matcher.then_some(&matcher), SearchKind::Random);
        let eligible = simplifier.eligible_classes().to_vec();
        let mut rng = StdRng::seed_from_u64(23);
        let mut kept = State::initial(&simplifier);
        let mut deferred = kept.clone();
        deferred.defer_overlap();
        let (mut recounts, mut moves) = (0, 0);
        for step in 0..400 {
            // Mostly collapses, as in the random search; now and then an undo, which
            // tracks C_O again before it splits.
            let k = if step % 17 == 16 && !kept.collapsed_classes().is_empty() {
                let collapsed = kept.collapsed_classes();
                collapsed[rng.random_range(0..collapsed.len())]
            } else {
                eligible[rng.random_range(0..eligible.len())]
            };
            if !toggle_if_legal(&mut kept, k) {
                continue;
            }
            moves += 1;
            deferred.toggle(k);
            let bound = deferred.cost_without_overlap();
            assert_eq!(
                bound,
                CostTerms {
                    overlap: 0.0,
                    total: bound.total,
                    ..kept.cost()
                },
                "{name} step {step}"
            );
            assert!(bound.total <= kept.cost().total, "{name} step {step}");
            if step % 5 == 0 || !deferred.overlap_deferred() {
                deferred.track_overlap();
                recounts += 1;
                assert!(!deferred.overlap_deferred());
                if let Err(e) = deferred.check_invariants() {
                    panic!("{name} step {step}: {e}");
                }
                assert_eq!(deferred.cost(), kept.cost(), "{name} step {step}");
                assert_eq!(deferred.signature(), kept.signature(), "{name} step {step}");
                assert_eq!(deferred.members(), kept.members(), "{name} step {step}");
                if step % 3 == 0 {
                    deferred.defer_overlap();
                }
            }
        }
        assert!(
            moves > 40 && recounts > 10,
            "{name}: {moves} moves, {recounts} recounts"
        );
    }
}

/// The replacement's prefilter by corner distances never rules out a pair the
/// matcher would match: every pair of pieces the surface matcher matches passes
/// it, every pair of congruent pieces matches (the matcher's own anchor filter
/// does not lose them), and it does rule out some pairs of equal member counts.
#[test]
fn corner_distances_never_rule_out_a_match() {
    use tilekit::grammar::ShapeMatcher;
    use tilekit::grammar::partition::GraphShapes;
    use tilekit::grammar::replace::CornerDistances;
    let (mut matched, mut congruent, mut ruled_out) = (0, 0, 0);
    for name in ["castle", "house"] {
        let c = case(name);
        let matcher = surface_matcher(&c);
        let tolerance = matcher.corner_tolerance().expect("a corner tolerance");
        let simplifier = exact_simplifier(&c);
        let shapes = GraphShapes::new(&c.graph);
        let eligible = simplifier.eligible_classes().to_vec();
        let mut rng = StdRng::seed_from_u64(31);
        for _ in 0..3 {
            let mut state = State::initial(&simplifier);
            for _ in 0..80 {
                let k = eligible[rng.random_range(0..eligible.len())];
                if state.can_add(k) {
                    state.add(k);
                }
            }
            let pieces: Vec<Vec<u32>> = state
                .members()
                .into_iter()
                .filter(|m| m.len() >= 2)
                .collect();
            let distances: Vec<CornerDistances> = pieces
                .iter()
                .map(|m| CornerDistances::of(&c.graph, m))
                .collect();
            for i in 0..pieces.len() {
                for j in i + 1..pieces.len() {
                    if pieces[i].len() != pieces[j].len() {
                        continue;
                    }
                    let could = distances[i].could_land(&distances[j], tolerance);
                    ruled_out += usize::from(!could);
                    if shapes.congruent(&pieces[i], &pieces[j]) {
                        congruent += 1;
                        assert!(could, "{name}: congruent pieces ruled out");
                        assert!(
                            matcher.matches(&c.graph, &pieces[i], &pieces[j]).is_some(),
                            "{name}: congruent pieces {:?} and {:?} do not match",
                            pieces[i],
                            pieces[j]
                        );
                    }
                    if matcher.matches(&c.graph, &pieces[i], &pieces[j]).is_some() {
                        matched += 1;
                        assert!(could, "{name}: matching pieces ruled out");
                    }
                }
            }
        }
        eprintln!("{name}: {matched} matched, {congruent} congruent, {ruled_out} ruled out");
    }
    assert!(
        matched > 10 && congruent > 5 && ruled_out > 10,
        "{matched} matched, {congruent} congruent, {ruled_out} ruled out"
    );
}

#[test]
fn collapsing_never_changes_area_or_tiles() {
    let c = case("bridge");
    let simplifier = exact_simplifier(&c);
    let total: f64 = c.graph.nodes.iter().map(|n| n.area).sum();
    let mut rng = StdRng::seed_from_u64(3);
    for _ in 0..10 {
        let collapsed: Vec<bool> = (0..simplifier.classes())
            .map(|_| rng.random::<f64>() < 0.5)
            .collect();
        let s = simplifier.evaluate(&collapsed);
        let mut seen = vec![0usize; c.graph.nodes.len()];
        let mut area = 0.0;
        for p in &s.pieces {
            area += p.area;
            for &m in &p.members {
                seen[m as usize] += 1;
                let b = &c.graph.nodes[m as usize].bounds;
                assert!(p.bounds.min.cmple(b.min).all() && p.bounds.max.cmpge(b.max).all());
            }
        }
        assert!(
            seen.iter().all(|&n| n == 1),
            "every tile in exactly one piece"
        );
        assert!((area - total).abs() <= 1e-9 * total, "{area} vs {total}");
        let instances: usize = s.types.iter().map(|t| t.instances).sum();
        assert_eq!(instances, s.pieces.len());
    }
}

#[test]
fn hard_cut_constraint_holds_in_every_search() {
    for name in ["bridge", "castle"] {
        let c = case(name);
        for search in [SearchKind::Greedy, SearchKind::Random, SearchKind::Anneal] {
            for ops in [Operations::default(), unsafe_ops()] {
                let g = run(&c, config(search, ops));
                let floor = g.initial.summary.n_cuts.min(g.config.cost.n_target);
                assert!(g.best.summary.n_cuts >= floor, "{name} {search:?}");
                let simplifier =
                    Simplifier::new(&c.graph, &c.cuts, None, g.config.clone()).unwrap();
                for (classes, _) in &g.alternatives {
                    let mut collapsed = vec![false; simplifier.classes()];
                    for &k in classes {
                        collapsed[k as usize] = true;
                    }
                    assert!(simplifier.n_cuts(&collapsed) >= floor, "{name} {search:?}");
                }
            }
        }
    }
}

#[test]
fn same_seed_same_result() {
    let c = case("castle");
    for search in [SearchKind::Random, SearchKind::Anneal] {
        let a = run(&c, config(search, Operations::default()));
        let b = run(&c, config(search, Operations::default()));
        assert_eq!(a.best, b.best);
        assert_eq!(a.alternatives, b.alternatives);
        assert!(a.best.summary.cost.total <= a.initial.summary.cost.total);
    }
}

#[test]
fn annealing_chains_start_at_the_scale_of_their_moves() {
    // On the castle a move changes the cost by about 0.02: every chain starts
    // below the fixed 0.05 it used to, and never above it; the report lists one
    // temperature per chain (at most three), and none for the random search.
    let c = case("castle");
    let anneal = run(&c, config(SearchKind::Anneal, Operations::default()));
    let temperatures = &anneal.search.chain_temperatures;
    assert!((1..=3).contains(&temperatures.len()), "{temperatures:?}");
    assert!(
        temperatures.iter().all(|&t| t > 0.0 && t < 0.05),
        "{temperatures:?}"
    );
    let random = run(&c, config(SearchKind::Random, Operations::default()));
    assert!(random.search.chain_temperatures.is_empty());
}

#[test]
fn tower_keeps_its_rings() {
    // A ring of tiles joined by one class forms a cycle; collapsing it is unsafe
    // (Sec. 4.4) and fixes the ring's size. By default every cyclic class stays
    // uncollapsed, so the ends of each of its edges stay in different pieces.
    let c = case("tower");
    let g = run(&c, config(SearchKind::Anneal, Operations::default()));
    let mut cyclic_edges = 0;
    for class in 0..c.graph.connection_classes.len() as u32 {
        let edges: Vec<_> = c.graph.edges.iter().filter(|e| e.class == class).collect();
        let mut sets = UnionFind::new(c.graph.nodes.len());
        let cyclic = edges.iter().any(|e| {
            let (a, b) = (sets.find(e.a), sets.find(e.b));
            sets.union(a, b);
            a == b
        });
        if !cyclic {
            continue;
        }
        assert!(!g.best.collapsed_classes.contains(&class));
        let piece_of = |n: u32| g.best.pieces.iter().position(|p| p.members.contains(&n));
        for e in edges {
            cyclic_edges += 1;
            assert_ne!(
                piece_of(e.a),
                piece_of(e.b),
                "ring edge {}–{} merged",
                e.a,
                e.b
            );
        }
    }
    assert!(
        cyclic_edges >= 8,
        "the tower has rings ({cyclic_edges} ring edges)"
    );
}

#[test]
fn house_keeps_exactly_two_cut_pairs_and_the_bridge_its_one() {
    // The house repeats along x (window columns) and z (floors): two non-redundant
    // period pairs, both kept with --cuts 2 whatever the operations.
    let house = case("house");
    for ops in [Operations::default(), unsafe_ops()] {
        let g = run(&house, config(SearchKind::Anneal, ops));
        assert_eq!(g.initial.summary.n_cuts, 2);
        assert_eq!(g.best.summary.n_cuts, 2);
        assert_eq!(g.best.counted_pairs.len(), 2);
    }
    // The bridge repeats along x only (its arches; its other pairs are stretches,
    // which a kit of printed pieces cannot build): one pair, which the hard
    // constraint keeps with --cuts 2 even when the unsafe operations could kill it.
    let bridge = case("bridge");
    let g = run(&bridge, config(SearchKind::Anneal, unsafe_ops()));
    assert_eq!(g.best.summary.n_cuts, 1);
    assert_eq!(g.best.summary.cost.cuts, 1.0);
    let period = bridge.cuts.pairs[g.best.counted_pairs[0] as usize].period();
    assert!(
        (period - 28.0).abs() < 1e-6,
        "arch period 20 + 8 mm, got {period}"
    );
    let mut no_target = config(SearchKind::Greedy, unsafe_ops());
    no_target.cost.n_target = 0;
    let g = run(&bridge, no_target);
    assert_eq!(g.best.summary.n_cuts, 0, "with n_target 0 the pair may go");
}

#[test]
fn replacement_merges_the_flawed_window() {
    let c = case("window-wall-flawed");
    let lines = Operations {
        collapse_lines: true,
        collapse_spans: 0.0,
        ..Default::default()
    };
    let with = run(&c, config(SearchKind::Anneal, lines));
    let without = run(
        &c,
        config(
            SearchKind::Anneal,
            Operations {
                replace: false,
                ..lines
            },
        ),
    );
    assert!(
        with.best.summary.rigid_types < without.best.summary.rigid_types,
        "{} vs {}",
        with.best.summary.rigid_types,
        without.best.summary.rigid_types
    );
    // The flaw is 1 % of the window width; the deviation reports it, within the
    // paper's offset tolerance of diagonal / 512.
    let d = with.best.deviation;
    assert!(
        d.distance > 0.0 && d.distance <= c.model.tolerances.diagonal / 512.0,
        "{d:?}"
    );
    assert!(without.best.types.iter().all(|t| t.replaced.is_empty()));
}

#[test]
fn cut_pairs_are_translations_of_each_other() {
    let c = case("house");
    assert!(!c.cuts.pairs.is_empty());
    for p in &c.cuts.pairs {
        let d = c.cuts.directions[p.direction as usize];
        assert!((p.translation - d * p.period()).length() < 1e-9);
        assert!(p.period() > 0.0);
        let (a, b) = (
            &c.cuts.planes[p.planes[0] as usize],
            &c.cuts.planes[p.planes[1] as usize],
        );
        assert_eq!(a.class, b.class);
        assert!((a.slab_area - b.slab_area).abs() <= 1e-6 * a.slab_area);
    }
    // The house repeats its windows every 30 mm along x and its floors every 35 mm
    // along z (src/fixtures/house.rs): both periods are counted.
    let all: Vec<u32> = (0..c.cuts.pairs.len() as u32).collect();
    let periods: Vec<f64> = c
        .cuts
        .independent_pairs(&all, 0.0)
        .iter()
        .map(|&p| c.cuts.pairs[p as usize].period())
        .collect();
    for expected in [30.0, 35.0] {
        assert!(
            periods.iter().any(|&p| (p - expected).abs() < 1e-6),
            "{periods:?}"
        );
    }
    // With slabs shorter than 32 mm unprintable, the 30 mm period no longer counts,
    // and the multiples it made redundant stand in for it: two windows apart
    // (60 mm) and three (90 mm, not a multiple of 60).
    let mut printable: Vec<f64> = c
        .cuts
        .independent_pairs(&all, 32.0)
        .iter()
        .map(|&p| c.cuts.pairs[p as usize].period())
        .collect();
    printable.sort_by(f64::total_cmp);
    assert_eq!(printable.len(), 3, "{periods:?} → {printable:?}");
    for (got, expected) in printable.iter().zip([35.0, 60.0, 90.0]) {
        assert!((got - expected).abs() < 1e-6, "{periods:?} → {printable:?}");
    }
}

#[test]
fn abstract_fig12_is_reduced_and_further_with_replacement() {
    let graph = tilekit::tiles::json::read_tile_graph(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("fixtures/abstract-fig12.json"),
    )
    .unwrap();
    let cuts = GlobalCuts::default();
    let matcher = tilekit::grammar::BoxMatcher {
        tolerances: ApproxTolerances::for_diagonal(134.0),
    };
    let mut config = GrammarConfig::default();
    config.cost.overlap = false;
    config.cost.cuts = false;
    let plain = Simplifier::new(
        &graph,
        &cuts,
        Some(&matcher),
        GrammarConfig {
            operations: Operations {
                replace: false,
                ..Default::default()
            },
            ..config.clone()
        },
    )
    .unwrap()
    .run();
    let replaced = Simplifier::new(&graph, &cuts, Some(&matcher), config)
        .unwrap()
        .run();
    assert_eq!(plain.initial.summary.rigid_pieces, 18);
    assert_eq!(plain.initial.summary.rigid_types, 5);
    assert!(plain.best.summary.rigid_types < 5);
    assert!(plain.best.summary.rigid_pieces < 18);
    assert!(replaced.best.summary.rigid_types < plain.best.summary.rigid_types);
    assert!(replaced.best.summary.cost.total < plain.best.summary.cost.total);
}

#[test]
fn anneal_does_at_least_as_well_as_random() {
    // The default search must not lose to the paper's (DESIGN.md "Search"); the
    // whole comparison, with times, is `cargo bench --bench simplify`.
    for name in ["fence", "tower", "bridge", "window-wall-flawed"] {
        let c = case(name);
        for ops in [Operations::default(), unsafe_ops()] {
            for seed in 1..=3 {
                let mut random = config(SearchKind::Random, ops);
                random.seed = seed;
                let mut anneal = config(SearchKind::Anneal, ops);
                anneal.seed = seed;
                let (r, a) = (run(&c, random), run(&c, anneal));
                assert!(
                    a.best.summary.cost.total <= r.best.summary.cost.total + 1e-12,
                    "{name} seed {seed}: anneal {} > random {}",
                    a.best.summary.cost.total,
                    r.best.summary.cost.total
                );
            }
        }
    }
}

#[test]
fn search_trajectory_falls_to_the_best_cost() {
    let c = case("bridge");
    for search in [SearchKind::Greedy, SearchKind::Random, SearchKind::Anneal] {
        let g = run(&c, config(search, unsafe_ops()));
        let t = &g.search.trajectory;
        assert!(!t.is_empty(), "{search:?}");
        for w in t.windows(2) {
            assert!(w[0].0 <= w[1].0 && w[1].1 < w[0].1, "{search:?}: {w:?}");
        }
        assert_eq!(t.last().unwrap().1, g.best.summary.cost.total, "{search:?}");
    }
}

/// `collapse_spans`: a class joining rigid tiles to line stretches or planar parts
/// is eligible exactly when every slippable tile on its edges is no larger than
/// the span (its box's diagonal). On the house at 4 r that takes in each window
/// recess's reveal stretches and bottom, and the search's best holds the 24 window
/// recesses directly (rigid pieces of one type with 24 instances; without spans
/// they are 96 corner crumbs, which only the kit stage's growth joins), with
/// fewer crumbs by C_P.
#[test]
fn collapsed_spans_make_the_house_windows_in_the_search() {
    let c = case("house");
    let radius = c.graph.model.as_ref().unwrap().radius;
    let material = tilekit::tiles::material::node_material(
        &c.model.mesh,
        &c.graph,
        tilekit::blocks::primitive_radius(radius),
    );
    let kind = |t: u32| c.graph.types[t as usize].kind;
    let matcher = surface_matcher(&c);
    let mut best = Vec::new();
    for span in [0.0, 4.0] {
        let mut config = config(SearchKind::Anneal, Operations::default());
        config.operations.collapse_spans = span;
        config.cost.alpha_p = 1.0;
        config.cost.min_material = 30.0;
        config.max_evaluations = Some(4000);
        let simplifier = Simplifier::new(&c.graph, &c.cuts, Some(&matcher), config)
            .unwrap()
            .with_material(&material)
            .unwrap();
        // Eligibility, recomputed from the graph.
        for (k, class) in c.graph.connection_classes.iter().enumerate() {
            let kinds = [kind(class.type_a), kind(class.type_b)];
            if !(kinds.contains(&TileKind::Rigid) && kinds.iter().any(|&k| k != TileKind::Rigid)) {
                continue;
            }
            let small = c
                .graph
                .edges
                .iter()
                .filter(|e| e.class as usize == k)
                .flat_map(|e| [e.a, e.b])
                .map(|n| &c.graph.nodes[n as usize])
                .all(|n| {
                    kind(n.tile_type) == TileKind::Rigid || n.bounds.diagonal() <= span * radius
                });
            assert_eq!(
                simplifier.is_eligible(k as u32),
                span > 0.0 && small,
                "span {span}, class {k}"
            );
        }
        best.push(simplifier.run().best);
    }
    let (without, with) = (&best[0], &best[1]);
    assert!(
        with.summary.cost.printability < without.summary.cost.printability,
        "{:?} against {:?}",
        with.summary.cost,
        without.summary.cost
    );
    assert_eq!(with.summary.rigid_pieces, 32, "{:?}", with.summary);
    assert_eq!(without.summary.rigid_pieces, 104, "{:?}", without.summary);
}

/// The printability term steers the search. With the kit's safe operations most
/// fixtures' searches cannot join their crumbs into printable pieces (that takes
/// the kit stage's growth, through line stretches), but on the bridge they merge
/// further: with the paper's cost its 96 rigid pieces are all crumbs by the tiles'
/// material estimates (against the rule's 30 mm³), C_P = 96 / 104 rigid tiles;
/// with C_P counted the anneal's best has 64, merged, at a C_C no worse than
/// twice the paper's.
#[test]
fn the_printability_term_leaves_fewer_crumbs_in_the_searchs_best() {
    let c = case("bridge");
    let judge = printability_simplifier(&c);
    let crumbs_of = |collapsed: &[u32]| {
        let mut mask = vec![false; c.graph.connection_classes.len()];
        for &k in collapsed {
            mask[k as usize] = true;
        }
        judge.evaluate_collapses(&mask).summary.cost.printability
    };
    let mut paper = config(SearchKind::Anneal, Operations::default());
    paper.max_evaluations = Some(4000);
    let mut ours = paper.clone();
    ours.cost.alpha_p = 1.0;
    ours.cost.min_material = 30.0;
    let without = run(&c, paper);
    let matcher = surface_matcher(&c);
    let radius = c.graph.model.as_ref().unwrap().radius;
    let material = tilekit::tiles::material::node_material(
        &c.model.mesh,
        &c.graph,
        tilekit::blocks::primitive_radius(radius),
    );
    let with = Simplifier::new(&c.graph, &c.cuts, Some(&matcher), ours)
        .unwrap()
        .with_material(&material)
        .unwrap()
        .run();
    let (before, after) = (
        crumbs_of(&without.best.collapsed_classes),
        crumbs_of(&with.best.collapsed_classes),
    );
    assert!(before > 0.8, "the paper's best: C_P {before}");
    assert!(after < 0.75 * before, "C_P {after} against {before}");
    assert!((with.best.summary.cost.printability - after).abs() < 1e-12);
    assert!(
        with.best.summary.cost.complexity <= 2.0 * without.best.summary.cost.complexity,
        "{:?} against {:?}",
        with.best.summary.cost,
        without.best.summary.cost
    );
    // Off by default: `tilekit simplify`'s cost is the paper's.
    assert_eq!(without.best.summary.cost.printability, 0.0);
}

/// Material estimates that do not fit the graph are refused, not read past.
#[test]
fn material_estimates_must_fit_the_graph() {
    let c = case("bridge");
    let n = c.graph.nodes.len();
    let fresh = || Simplifier::new(&c.graph, &c.cuts, None, GrammarConfig::default()).unwrap();
    let short = fresh().with_material(&vec![1.0; n - 1]);
    assert!(matches!(
        short,
        Err(tilekit::grammar::GrammarError::MaterialMismatch { .. })
    ));
    let mut bad = vec![1.0; n];
    bad[3] = f64::NAN;
    let err = fresh().with_material(&bad).err().expect("a NaN is refused");
    assert!(err.to_string().contains("node 3"), "{err}");
}
